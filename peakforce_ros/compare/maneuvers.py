"""The maneuvers of the comparison: robot, start and goal at rest, duration, boxes, gravity."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from peakforce_ros.robot import ObstacleBox, RobotModel


@dataclass(frozen=True)
class Maneuver:
    """One rest-to-rest maneuver: ``q_start``/``q_goal`` (rad, ``robot.joint_names`` order),
    ``duration`` (s), obstacle ``boxes`` (base frame), ``gravity`` (3,) m/s^2 base frame."""

    name: str
    robot: RobotModel
    q_start: np.ndarray
    q_goal: np.ndarray
    duration: float
    boxes: tuple = ()
    gravity: tuple = (0.0, 0.0, 0.0)
    source: str = "built-in"
    notes: dict = field(default_factory=dict)

    def without_boxes(self) -> "Maneuver":
        """The same maneuver with no obstacle."""
        return Maneuver(f"{self.name}", self.robot, self.q_start, self.q_goal, self.duration, (), self.gravity,
                        self.source, dict(self.notes))


#: The paper's two-link maneuver (method.md): CM (2.5, -0.2) -> (3.45, 1.2) in 5 s, no gravity.
PAPER_Q_START = (0.2389, -2.2374)
PAPER_Q_GOAL = (0.5641, -0.9799)
PAPER_DURATION = 5.0


def paper_two_link() -> Maneuver:
    """The paper's two-link arm maneuver without the obstacle."""
    return Maneuver("two_link", RobotModel.paper_two_link(), np.array(PAPER_Q_START), np.array(PAPER_Q_GOAL),
                    PAPER_DURATION)


def double_pendulum() -> Maneuver:
    """example-robot-data's double pendulum, planar, no gravity: (0.3, 0.6) -> (1.2, 1.4) rad in 2 s
    (one elbow branch throughout)."""
    return Maneuver("double_pendulum", RobotModel.from_example_robot_data("double_pendulum"),
                    np.array([0.3, 0.6]), np.array([1.2, 1.4]), 2.0)


def ur5() -> Maneuver:
    """UR5, spatial, no gravity: a 1 rad pan swing with shoulder, elbow and wrist motion in 3 s."""
    return Maneuver("ur5", RobotModel.from_example_robot_data("ur5"),
                    np.array([-0.5, -1.3, 1.2, -1.5, -1.57, 0.0]),
                    np.array([0.5, -1.0, 0.8, -1.5, -1.57, 0.3]), 3.0)


def builtin_maneuvers() -> list[Maneuver]:
    """The maneuvers compared when no scenario file is given."""
    return [paper_two_link(), double_pendulum(), ur5()]


def box(id, center, size, quaternion=(0.0, 0.0, 0.0, 1.0)) -> ObstacleBox:
    """An obstacle box in the base frame (m)."""
    return ObstacleBox(id, tuple(center), tuple(quaternion), tuple(size), "")
