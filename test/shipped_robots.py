"""Robots as the shipped scenarios configure them (for tests that load a robot by name)."""

from peakforce_ros.scenarios.robot import shipped_robot


def shipped_panda():
    """The Panda arm of config/scenarios/panda_box.yaml: its finger joints locked, seven planning joints."""
    return shipped_robot("panda")
