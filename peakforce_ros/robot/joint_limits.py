"""Joint limits of a robot: position and velocity from the URDF, acceleration from a joint-limits file.

All vectors are in ``RobotModel.joint_names`` order; rad, rad/s, rad/s^2 (m, m/s, m/s^2 for
prismatic joints). ``inf`` means unlimited.

The file is MoveIt's ``joint_limits.yaml``::

    joint_limits:
      shoulder_pan_joint:
        has_velocity_limits: true
        max_velocity: 3.15          # rad/s, replaces the URDF's
        has_acceleration_limits: true
        max_acceleration: 5.0       # rad/s^2
        has_position_limits: true   # optional: min_position / max_position replace the URDF's
        min_position: -3.0
        max_position: 3.0

A ``has_*`` flag that is false (or absent) keeps the URDF's limit (the URDF has no
acceleration limits). MoveIt's other keys (``has_jerk_limits``, ``max_jerk``,
``has_effort_limits``, ``max_effort``, and the top-level ``default_velocity_scaling_factor`` and
``default_acceleration_scaling_factor``) are accepted and not used. Joints locked in the model
(e.g. the Panda fingers) may appear and are ignored.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np
import yaml

from peakforce_ros.errors import InvalidRequestError

#: Per-joint keys of MoveIt's joint_limits.yaml that are read, and the ones accepted but not used.
_USED_KEYS = {"has_velocity_limits", "max_velocity", "has_acceleration_limits", "max_acceleration",
              "has_position_limits", "min_position", "max_position"}
_IGNORED_KEYS = {"has_jerk_limits", "max_jerk", "has_effort_limits", "max_effort", "angle_wraparound"}
_IGNORED_TOP_KEYS = {"default_velocity_scaling_factor", "default_acceleration_scaling_factor"}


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

    @classmethod
    def from_yaml_file(cls, robot, path) -> "JointLimits":
        """The URDF's limits of ``robot`` overridden by MoveIt's ``joint_limits.yaml`` at ``path``."""
        path = os.fspath(path)
        try:
            with open(path, encoding="utf-8") as stream:
                document = yaml.safe_load(stream)
        except OSError as exc:
            raise InvalidRequestError(f"cannot read the joint limits file {path}: {exc}") from exc
        except yaml.YAMLError as exc:
            raise InvalidRequestError(f"the joint limits file {path} is not valid YAML: {exc}") from exc
        return cls.from_mapping(robot, document, source=path)

    @classmethod
    def from_mapping(cls, robot, document, source="joint limits") -> "JointLimits":
        """The URDF's limits of ``robot`` overridden by a parsed joint_limits.yaml (``{"joint_limits": {...}}``).

        InvalidRequestError naming ``source``, the joint, the key and the value for anything malformed.
        """
        limits = cls.from_robot(robot)
        if not isinstance(document, dict) or not isinstance(document.get("joint_limits"), dict):
            raise InvalidRequestError(f"{source}: expected a mapping with a 'joint_limits' mapping of joints")
        unknown_top = sorted(set(document) - {"joint_limits"} - _IGNORED_TOP_KEYS)
        if unknown_top:
            raise InvalidRequestError(f"{source}: unknown top-level keys {unknown_top}")
        lower, upper = limits.lower.copy(), limits.upper.copy()
        velocity, acceleration = limits.velocity.copy(), limits.acceleration.copy()
        for joint, entry in document["joint_limits"].items():
            if joint in robot.locked_joint_names:
                continue
            if joint not in robot.joint_names:
                raise InvalidRequestError(
                    f"{source}: joint {joint!r} is not a joint of robot '{robot.name}' (joints: {robot.joint_names})")
            if entry is None:
                continue
            if not isinstance(entry, dict):
                raise InvalidRequestError(f"{source}: the limits of joint {joint!r} must be a mapping, got {entry!r}")
            unknown = sorted(set(entry) - _USED_KEYS - _IGNORED_KEYS)
            if unknown:
                raise InvalidRequestError(f"{source}: joint {joint!r} has unknown keys {unknown}")
            k = robot.joint_names.index(joint)

            def flag(key):
                value = entry.get(key, False)
                if not isinstance(value, bool):
                    raise InvalidRequestError(f"{source}: joint {joint!r} {key} must be true or false, got {value!r}")
                return value

            def number(key, positive):
                if key not in entry:
                    raise InvalidRequestError(f"{source}: joint {joint!r} sets has_{key.split('_', 1)[1]}_limits "
                                              f"but gives no {key}")
                value = entry[key]
                ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
                if not ok or (positive and value <= 0.0):
                    raise InvalidRequestError(f"{source}: joint {joint!r} {key} must be a finite number"
                                              f"{' > 0' if positive else ''}, got {value!r}")
                return float(value)

            if flag("has_velocity_limits"):
                velocity[k] = number("max_velocity", True)
            if flag("has_acceleration_limits"):
                acceleration[k] = number("max_acceleration", True)
            if flag("has_position_limits"):
                low, high = number("min_position", False), number("max_position", False)
                if not low < high:
                    raise InvalidRequestError(
                        f"{source}: joint {joint!r} min_position {low!r} must be below max_position {high!r}")
                lower[k], upper[k] = low, high
        return cls(limits.joint_names, lower, upper, velocity, acceleration)

    @property
    def has_acceleration_limits(self) -> bool:
        return bool(np.any(np.isfinite(self.acceleration)))
