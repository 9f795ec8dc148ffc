"""The CM trajectory the robot executes: the planner's plan, made acceleration-continuous.

The planner's CM acceleration is piecewise constant (zero-order hold, K steps). A joint
trajectory controller interpolates between points with quintics, which overshoot badly at an
acceleration jump. So the executed CM trajectory is the plan averaged over a sliding window of
``w`` seconds (one output period):

    c_out(t) = (1/w) * integral_{t-w}^{t} c_plan(tau) dtau,   t in [0, T' + w],

with the plan held at rest before 0 and after its duration T'. Averaging commutes with
differentiation, so ``a_out`` is the window average of the planned accelerations: continuous,
piecewise linear, and ``|a_out - g| <= M`` (an average of vectors inside a ball stays inside it),
so the peak base force never exceeds the plan's. The start and goal rest states are kept
exactly. The plan is therefore made for ``T' = T - w``. ``c_out`` is piecewise cubic with knots
at the plan's step times and those times plus ``w``; the output grid contains every knot, so
the quintic interpolation of a controller reproduces the CM motion between samples.
"""

from __future__ import annotations

import numpy as np


class SmoothedCMTrajectory:
    """Window-averaged CM trajectory of a ZOH ``CMPlan`` (CM coordinates, m, s).

    The plan's controls are first corrected by the minimum-norm change (of the order of the
    solver tolerance) that makes the ZOH motion end exactly at ``goal`` at rest.
    """

    def __init__(self, cm_plan, start, goal, window: float):
        self.window = float(window)
        self.plan_duration = float(cm_plan.duration)
        u = np.array(cm_plan.accelerations, dtype=float)
        K, dim = u.shape
        dt = self.plan_duration / K
        self.dt = dt
        self.start = np.asarray(start, dtype=float)
        self.goal = np.asarray(goal, dtype=float)
        # End state of a ZOH motion from rest: v_K = dt sum u_k, c_K = c_0 + dt^2 sum (K - k - 1/2) u_k.
        weights_v = np.full(K, dt)
        weights_c = dt * dt * (K - np.arange(K) - 0.5)
        err_v = -(weights_v @ u)
        err_c = self.goal - self.start - weights_c @ u
        basis = np.vstack([weights_v, weights_c])  # (2, K)
        gram = basis @ basis.T
        coeffs = np.linalg.solve(gram, np.vstack([err_v, err_c]))  # (2, dim)
        self.correction = float(np.abs(basis.T @ coeffs).max())
        u = u + basis.T @ coeffs
        self.accelerations = u
        self.knot_times = dt * np.arange(K + 1)
        v = np.vstack([np.zeros(dim), dt * np.cumsum(u, axis=0)])
        c = np.vstack([self.start, self.start + np.cumsum(dt * v[:-1] + 0.5 * dt * dt * u, axis=0)])
        # primitive P(t) = integral_0^t c
        increments = dt * c[:-1] + 0.5 * dt * dt * v[:-1] + dt**3 / 6.0 * u
        p = np.vstack([np.zeros(dim), np.cumsum(increments, axis=0)])
        self._v, self._c, self._p = v, c, p
        self.duration = self.plan_duration + self.window

    def _raw(self, tau):
        """Planned (c, v, P) at plan times tau (extended at rest outside [0, T'])."""
        tau = np.asarray(tau, dtype=float)
        K = len(self.accelerations)
        dt = self.dt
        before = tau < 0.0
        after = tau > self.plan_duration
        clipped = np.clip(tau, 0.0, self.plan_duration)
        step = np.clip(np.floor(clipped / dt).astype(int), 0, K - 1)
        s = (clipped - step * dt)[:, None]
        a = self.accelerations[step]
        v0, c0, p0 = self._v[step], self._c[step], self._p[step]
        v = v0 + a * s
        c = c0 + v0 * s + 0.5 * a * s**2
        p = p0 + c0 * s + 0.5 * v0 * s**2 + a * s**3 / 6.0
        if np.any(before):
            c[before] = self.start
            v[before] = 0.0
            p[before] = self.start * tau[before][:, None]
        if np.any(after):
            extra = (tau[after] - self.plan_duration)[:, None]
            c[after] = self._c[-1]
            v[after] = 0.0
            p[after] = self._p[-1] + self._c[-1] * extra
        return c, v, p

    def sample(self, t):
        """Executed CM position, velocity, acceleration at output times t (s, from the start)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        w = self.window
        n = len(t)
        c, v, p = self._raw(np.concatenate([t, t - w]))  # the window's ends in one pass
        return (p[:n] - p[n:]) / w, (c[:n] - c[n:]) / w, (v[:n] - v[n:]) / w

    def output_times(self, rate_hz: float) -> np.ndarray:
        """Sample times (s): every knot, and uniform subdivision so no gap exceeds 1/rate_hz."""
        knots = np.concatenate([self.knot_times, self.knot_times + self.window, [0.0, self.duration]])
        knots = np.unique(np.clip(knots, 0.0, self.duration))
        keep = np.concatenate([[True], np.diff(knots) > 1e-9])
        knots = knots[keep]
        knots[-1] = self.duration
        a, b = knots[:-1], knots[1:]
        counts = np.maximum(1, np.ceil((b - a) * rate_hz - 1e-9).astype(int))  # subdivisions of each gap
        gap = np.repeat(np.arange(len(a)), counts)
        k = np.arange(1, len(gap) + 1) - np.repeat(np.cumsum(counts) - counts, counts)  # 1..n within each gap
        times = np.concatenate([knots[:1], a[gap] + (b - a)[gap] * k / counts[gap]])
        times[-1] = self.duration
        return times

    def plan_to_output_time(self, tau):
        """An instant of the plan (s) as output time: the centre of the averaging window."""
        return np.asarray(tau, dtype=float) + 0.5 * self.window
