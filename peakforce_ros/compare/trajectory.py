"""Joint trajectory samples produced by a peer (or the project's planner) for the comparison."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class PeerTrajectory:
    """Dense joint samples of one method's motion.

    ``t`` (N,) seconds from the start; ``positions``, ``velocities``, ``accelerations`` (N, nq)
    in rad, rad/s, rad/s^2 (m, m/s, m/s^2 for prismatic joints), in the robot's joint order.
    ``planning_time_s`` is the wall-clock time the method took to produce the motion
    (bisections included). ``info`` holds method-specific numbers (final limit scale,
    force bound, bisection steps) for the report.
    """

    t: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    planning_time_s: float
    info: dict = field(default_factory=dict)

    @property
    def duration(self) -> float:
        """Duration of the motion (s)."""
        return float(self.t[-1] - self.t[0])


def sample_times(duration: float, sample_rate_hz: float) -> np.ndarray:
    """Uniform sample times (s) on ``[0, duration]`` at about ``sample_rate_hz``, both ends included."""
    if not np.isfinite(duration) or duration <= 0.0:
        raise ValueError(f"duration must be a positive number of seconds, got {duration!r}")
    if not np.isfinite(sample_rate_hz) or sample_rate_hz <= 0.0:
        raise ValueError(f"sample rate must be a positive number of Hz, got {sample_rate_hz!r}")
    n_steps = max(1, int(np.ceil(duration * sample_rate_hz - 1e-9)))
    return np.linspace(0.0, duration, n_steps + 1)
