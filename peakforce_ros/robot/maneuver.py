"""Robot maneuvers: joint start/goal + boxes -> CM plan -> joint trajectory and base wrench."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from peakforce_ros.errors import InvalidRequestError


@dataclass(frozen=True)
class ManeuverOptions:
    """Options of :func:`plan_maneuver` (units: s, Hz, m, m/s^2, N)."""

    method: str = "exact"
    circle_segments: int = 5
    time_steps: int | None = None
    via_samples: int | None = None
    gravity: tuple = (0.0, 0.0, 0.0)
    output_rate_hz: float = 100.0
    collision_margin: float = 0.01
    timeout_s: float = 10.0
    max_iterations: int = 8
    cm_vias: tuple | None = None
    minimum_time: bool = False
    peak_force_limit: float | None = None
    jerk_limit: float | None = None


@dataclass
class ManeuverResult:
    joint_names: list
    trajectory: object
    cm_plan: object
    base_wrench: object
    peak_base_force: float
    peak_base_torque: float
    via_times: tuple
    via_curve_times: np.ndarray
    via_curve_peak_force: np.ndarray
    cm_vias: tuple
    duration: float
    timings: dict = field(default_factory=dict)
    diagnostics: dict = field(default_factory=dict)


def plan_maneuver(robot, q_start, q_goal, duration, boxes=(), options=ManeuverOptions()):
    raise InvalidRequestError("plan_maneuver is not implemented yet")
