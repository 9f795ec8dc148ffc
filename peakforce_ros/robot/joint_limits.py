"""Joint limits of a robot: position and velocity from the URDF, acceleration from a joint-limits file.

All vectors are in ``RobotModel.joint_names`` order; rad, rad/s, rad/s^2 (m, m/s, m/s^2 for
prismatic joints). ``inf`` means unlimited.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class JointLimits:
    """Position (``lower``, ``upper``), ``velocity`` and ``acceleration`` limits per joint.

    Velocity and acceleration limits are magnitudes (> 0, ``inf`` when the joint has none).
    """

    joint_names: tuple
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray

    @classmethod
    def from_robot(cls, robot) -> "JointLimits":
        """The URDF's limits of ``robot`` (a ``RobotModel``); no acceleration limits."""
        n = len(robot.joint_names)
        return cls(tuple(robot.joint_names), np.array(robot.lower_limits, dtype=float),
                   np.array(robot.upper_limits, dtype=float), np.array(robot.velocity_limits, dtype=float),
                   np.full(n, np.inf))

    @property
    def has_acceleration_limits(self) -> bool:
        return bool(np.any(np.isfinite(self.acceleration)))
