"""The planner's result: a CM trajectory with its peak acceleration and force."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class CMPlan:
    """A planned CM trajectory (base frame, metres, seconds).

    ``peak_accel`` is the minimal bound M (m/s^2) on ``|a|`` (``|a - g|`` with gravity) the
    method found; for the polygon methods it is the circumradius of the polygon, so the
    controls' own peak ``achieved_peak_accel`` may be slightly lower. ``peak_force = mass * M`` (N).
    ``times`` (K+1,), ``positions`` and ``velocities`` (K+1, dim) on the time grid, in the
    plan's discretisation; ``accelerations`` (K, dim) is constant on each step.
    ``via_times`` one time (s) per via; ``via_curve_times`` / ``via_curve_peak_accel`` the
    minimal M at each sampled time of the first via (inf where infeasible), computed with
    ``via_curve_time_steps`` time steps (the exact method samples it in its coarse pass).
    When ``feasible`` is False, ``reason`` says why and the arrays may be empty.
    """

    feasible: bool
    reason: str
    method: str
    duration: float
    mass: float
    peak_accel: float
    peak_force: float
    via_times: tuple
    via_curve_times: np.ndarray
    via_curve_peak_accel: np.ndarray
    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    solve_time_s: float
    solver_calls: int
    via_curve_time_steps: int = 0
    discretisation: str = "zoh"
    time_steps: int = 0
    circle_segments: int | None = None
    achieved_peak_accel: float = float("nan")
    start_position: np.ndarray = field(default_factory=lambda: np.zeros(0))
    start_velocity: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def sample(self, t):
        """Positions, velocities, accelerations at times t (s; array), shapes ``(len(t), dim)``.

        Integrates the piecewise-constant accelerations exactly (zero-order hold) from the start
        state; accelerations are right-continuous (the last step's value holds at t = T).
        Times are clipped to ``[0, duration]``. For a plan made with the Euler discretisation
        this is the exact motion under its controls, which meets the goal only to O(dt).
        """
        if not self.feasible:
            raise ValueError(f"cannot sample an infeasible plan: {self.reason}")
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=np.float64)), 0.0, self.duration)
        K = self.accelerations.shape[0]
        dt = self.duration / K
        u = self.accelerations
        grid_v = np.vstack([self.start_velocity, self.start_velocity + dt * np.cumsum(u, axis=0)])
        grid_c = np.vstack(
            [self.start_position, self.start_position + np.cumsum(dt * grid_v[:-1] + 0.5 * dt**2 * u, axis=0)]
        )
        grid = np.arange(K + 1, dtype=np.float64) * self.duration / K
        step = np.clip(np.searchsorted(grid, t, side="right") - 1, 0, K - 1)
        s = (t - grid[step])[:, None]
        a = u[step]
        v = grid_v[step] + a * s
        c = grid_c[step] + grid_v[step] * s + 0.5 * a * s**2
        return c, v, a
