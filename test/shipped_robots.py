"""Robots as the shipped scenarios configure them (for tests that load a robot by name)."""

from peakforce_ros.scenarios.files import load_scenario_file, scenario_folder
from peakforce_ros.scenarios.robot import load_robot


def shipped_panda():
    """The Panda arm of config/scenarios/panda_box.yaml: its finger joints locked, seven planning joints."""
    return load_robot(load_scenario_file(scenario_folder() / "panda_box.yaml")["robot"])
