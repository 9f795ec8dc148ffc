"""The maneuvers of the comparison: robot, start and goal at rest, duration, boxes, gravity.

The robot scenarios shipped in ``config/scenarios`` (``paper_two_link``, ``ur5_box``,
``panda_box``) each give two maneuvers: the scenario as written (with its boxes) and the same
motion without boxes. The double pendulum (example-robot-data) has no scenario file and is
defined here, without a box.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from peakforce_ros.robot import ManeuverOptions, RobotModel
from peakforce_ros.scenarios.files import load_scenario_file, scenario_folder
from peakforce_ros.scenarios.robot import RobotScenario

#: Scenario files compared by default, in table order.
DEFAULT_SCENARIOS = ("paper_two_link.yaml", "ur5_box.yaml", "panda_box.yaml")


@dataclass(frozen=True)
class Maneuver:
    """One rest-to-rest maneuver: ``q_start``/``q_goal`` (rad, ``robot.joint_names`` order),
    ``duration`` (s), obstacle ``boxes`` (base frame), ``gravity`` (3,) m/s^2 base frame,
    the planner's ``options`` (their gravity is the maneuver's), ``source`` (file or "built-in")."""

    name: str
    robot: RobotModel
    q_start: np.ndarray
    q_goal: np.ndarray
    duration: float
    boxes: tuple = ()
    gravity: tuple = (0.0, 0.0, 0.0)
    options: ManeuverOptions = field(default_factory=ManeuverOptions)
    source: str = "built-in"


def maneuvers_from_scenario(path) -> list[Maneuver]:
    """The maneuvers of one robot scenario file: without its boxes (``<name> (no box)``, named
    after the robot) and, when it has boxes, as written (``<name>``)."""
    path = Path(path)
    scenario = RobotScenario(load_scenario_file(path), path, default_name=path.stem)
    options = scenario.options()
    common = dict(robot=scenario.robot, q_start=scenario.q_start, q_goal=scenario.q_goal,
                  duration=float(scenario.duration), gravity=scenario.gravity, options=options, source=str(path))
    robot_name = scenario.robot.name
    maneuvers = [Maneuver(f"{robot_name} (no box)", boxes=(), **common)]
    if scenario.boxes:
        maneuvers.append(Maneuver(f"{scenario.name} ({len(scenario.boxes)} box)", boxes=scenario.boxes, **common))
    return maneuvers


def double_pendulum() -> Maneuver:
    """example-robot-data's double pendulum, planar, no gravity: (0.3, 0.6) -> (1.2, 1.4) rad in 2 s
    (one elbow branch throughout)."""
    return Maneuver("double_pendulum (no box)", RobotModel.from_example_robot_data("double_pendulum"),
                    np.array([0.3, 0.6]), np.array([1.2, 1.4]), 2.0)


def default_maneuvers() -> list[Maneuver]:
    """Every maneuver of the comparison, in table order (loaded once per process: the robot
    models are immutable)."""
    return list(_default_maneuvers())


@functools.lru_cache(maxsize=1)
def _default_maneuvers() -> tuple:
    folder = scenario_folder()
    maneuvers = maneuvers_from_scenario(folder / DEFAULT_SCENARIOS[0])
    maneuvers.append(double_pendulum())
    for name in DEFAULT_SCENARIOS[1:]:
        maneuvers += maneuvers_from_scenario(folder / name)
    return tuple(maneuvers)
