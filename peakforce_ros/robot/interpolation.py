"""Dense joint trajectories and their interpolation between samples.

A joint trajectory controller that receives positions, velocities and accelerations per point
interpolates each segment with the quintic polynomial matching all three at both ends;
:func:`quintic_resample` does the same, so tests and the checker node see what the arm executes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline, PPoly
from scipy.linalg import lapack

from peakforce_ros.errors import InvalidRequestError

#: Rate (Hz) at which the joint limits are checked on the quintic interpolation between the
#: output samples: a joint trajectory controller's update rate (1 kHz, as on UR and Franka arms).
CONTROLLER_RATE_HZ = 1000.0


@dataclass(frozen=True)
class JointTrajectorySamples:
    """``t`` (N,) s from the start; ``positions``/``velocities``/``accelerations`` (N, nq), rad, rad/s, rad/s^2."""

    t: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray

    def resample(self, rate_hz: float):
        """Quintic resampling at ``rate_hz`` (see :func:`quintic_resample`)."""
        return JointTrajectorySamples(*quintic_resample(self.t, self.positions, self.velocities, self.accelerations, rate_hz))


def quintic_resample(t, q, qd, qdd, rate_hz, derivatives: bool = True):
    """Evaluate the piecewise quintic (Hermite in q, qd, qdd) through the samples at ``rate_hz``.

    Returns ``(t_new, q_new, qd_new, qdd_new)`` with ``t_new`` uniform from t[0] to t[-1]
    (the last sample included, the final step may be shorter). Arrays (N, nq); t strictly increasing.
    ``derivatives=False`` skips the velocities and accelerations (returned as None).
    """
    t = _sample_times(t)
    return quintic_at(t, q, qd, qdd, quintic_sample_times(t, rate_hz), derivatives)


def quintic_sample_times(t, rate_hz) -> np.ndarray:
    """The times (s) :func:`quintic_resample` evaluates at: uniform at ``rate_hz`` from t[0] (s,
    strictly increasing), the last sample's time included."""
    t = _sample_times(t)
    if not rate_hz > 0.0:
        raise InvalidRequestError(f"rate_hz must be > 0, got {rate_hz}")
    step = 1.0 / float(rate_hz)
    count = int(np.floor((t[-1] - t[0]) / step + 1e-9))
    t_new = t[0] + step * np.arange(count + 1)
    if t[-1] - t_new[-1] > 1e-9:
        t_new = np.append(t_new, t[-1])
    else:
        t_new[-1] = t[-1]
    return t_new


def _sample_times(t) -> np.ndarray:
    t = np.asarray(t, dtype=float).reshape(-1)
    if len(t) < 2 or np.any(np.diff(t) <= 0.0):
        raise InvalidRequestError("quintic interpolation needs at least two samples with strictly increasing times")
    return t


def quintic_at(t, q, qd, qdd, t_new, derivatives: bool = True):
    """The piecewise quintic of :func:`quintic_resample` evaluated at the times ``t_new`` (s, any order;
    clamped onto the first and last segment outside [t[0], t[-1]]): ``(t_new, q_new, qd_new, qdd_new)``.
    At a sample's own time it gives that sample's q, qd and qdd."""
    t = _sample_times(t)
    t_new = np.asarray(t_new, dtype=float).reshape(-1)
    q = np.asarray(q, dtype=float)
    qd = np.asarray(qd, dtype=float)
    qdd = np.asarray(qdd, dtype=float)
    if q.ndim == 1:
        q, qd, qdd = q[:, None], qd[:, None], qdd[:, None]
    seg = np.clip(np.searchsorted(t, t_new, side="right") - 1, 0, len(t) - 2)
    h = (t[seg + 1] - t[seg])[:, None]
    s = (t_new - t[seg])[:, None] / h
    p0, v0, a0 = q[seg], qd[seg] * h, qdd[seg] * h**2
    p1, v1, a1 = q[seg + 1], qd[seg + 1] * h, qdd[seg + 1] * h**2
    # Quintic coefficients on s in [0, 1] (scaled derivatives).
    c0 = p0
    c1 = v0
    c2 = 0.5 * a0
    c3 = 10 * (p1 - p0) - 6 * v0 - 4 * v1 - 1.5 * a0 + 0.5 * a1
    c4 = -15 * (p1 - p0) + 8 * v0 + 7 * v1 + 1.5 * a0 - a1
    c5 = 6 * (p1 - p0) - 3 * v0 - 3 * v1 - 0.5 * a0 + 0.5 * a1
    pos = c0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * c5))))
    if not derivatives:
        return t_new, pos, None, None
    vel = (c1 + s * (2 * c2 + s * (3 * c3 + s * (4 * c4 + s * 5 * c5)))) / h
    acc = (2 * c2 + s * (6 * c3 + s * (12 * c4 + s * 20 * c5))) / h**2
    return t_new, pos, vel, acc


def quintic_coefficients(t, q, qd, qdd):
    """The piecewise quintic of :func:`quintic_resample` segment by segment: ``(t, h, c)`` with the
    sample times ``t`` (N,; s), the segment durations ``h`` (N-1, 1; s) and the coefficients ``c``
    (6, N-1, nq) of each segment's quintic in ``s = (t_new - t_k) / h_k``, lowest power first, from the
    scaled end derivatives (``qd h``, ``qdd h^2``). :func:`quintic_positions` evaluates them; the
    numbers are :func:`quintic_at`'s (the same operations on the same inputs, once per segment instead
    of once per evaluated time)."""
    t = _sample_times(t)
    q, qd, qdd = (np.asarray(a, dtype=float).reshape(len(t), -1) for a in (q, qd, qdd))
    h = np.diff(t)[:, None]
    p0, v0, a0 = q[:-1], qd[:-1] * h, qdd[:-1] * h**2
    p1, v1, a1 = q[1:], qd[1:] * h, qdd[1:] * h**2
    c = np.stack([
        p0,
        v0,
        0.5 * a0,
        10 * (p1 - p0) - 6 * v0 - 4 * v1 - 1.5 * a0 + 0.5 * a1,
        -15 * (p1 - p0) + 8 * v0 + 7 * v1 + 1.5 * a0 - a1,
        6 * (p1 - p0) - 3 * v0 - 3 * v1 - 0.5 * a0 + 0.5 * a1,
    ])
    return t, h, c


def quintic_positions(coefficients, segment, t_new) -> np.ndarray:
    """Positions (rad, (len(t_new), nq)) at the times ``t_new`` (s) of the segments ``segment`` (indices,
    one per time) of :func:`quintic_coefficients`' ``(t, h, c)``: :func:`quintic_at`'s positions there."""
    t, h, c = coefficients
    h = h[segment]
    s = (np.asarray(t_new, dtype=float) - t[segment])[:, None] / h
    c0, c1, c2, c3, c4, c5 = c[:, segment]
    return c0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * c5))))


def quintic_states(coefficients, t_new):
    """``(q, qd, qdd)`` (rad, rad/s, rad/s^2; (len(t_new), nq) each) at the times ``t_new`` (s; clamped onto
    the first and last segment outside the samples) of :func:`quintic_coefficients`' ``(t, h, c)``:
    :func:`quintic_at`'s numbers there, for searches that evaluate one interpolation many times."""
    t, h, c = coefficients
    t_new = np.asarray(t_new, dtype=float).reshape(-1)
    segment = np.clip(np.searchsorted(t, t_new, side="right") - 1, 0, len(t) - 2)
    h = h[segment]
    s = (t_new - t[segment])[:, None] / h
    c0, c1, c2, c3, c4, c5 = c[:, segment]
    pos = c0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * c5))))
    vel = (c1 + s * (2 * c2 + s * (3 * c3 + s * (4 * c4 + s * 5 * c5)))) / h
    acc = (2 * c2 + s * (6 * c3 + s * (12 * c4 + s * 20 * c5))) / h**2
    return pos, vel, acc


def quintic_rate_bounds(t, q, qd, qdd):
    """Upper bounds (nq,) of ``|qd|`` (rad/s) and ``|qdd|`` (rad/s^2) of each joint over the whole
    piecewise quintic through the samples (as :func:`quintic_resample` interpolates them; arrays
    (N, nq), t strictly increasing), from the Bernstein form of each segment: a polynomial stays
    within the hull of its Bernstein coefficients. With the scaled derivatives ``V = qd h`` and
    ``A = qdd h^2`` the quintic's control points are ``p0, p0 + V0/5, p0 + 2 V0/5 + A0/20,
    p1 - 2 V1/5 + A1/20, p1 - V1/5, p1``; the velocity's are ``5/h`` times their differences, the
    acceleration's ``20/h^2`` times their second differences. At the samples the bounds are exact.
    """
    h, v0, v1, a0, a1, q = _scaled_segments(t, q, qd, qdd)
    # differences of the control points, (segment, joint) each
    d0 = v0 / 5.0
    d1 = v0 / 5.0 + a0 / 20.0
    d4 = v1 / 5.0
    d3 = v1 / 5.0 - a1 / 20.0
    d2 = (q[1:] - q[:-1]) - d0 - d1 - d3 - d4
    velocity = 5.0 / h * np.max(np.abs([d0, d1, d2, d3, d4]), axis=0)
    acceleration = 20.0 / h**2 * np.max(np.abs([d1 - d0, d2 - d1, d3 - d2, d4 - d3]), axis=0)
    return velocity.max(axis=0), acceleration.max(axis=0)


def quintic_position_hulls(t, q, qd, qdd):
    """Lower and upper bounds (each (N-1, nq), rad) of every joint over each segment of the piecewise
    quintic through the samples (as :func:`quintic_resample` interpolates them): the hull of the
    segment's Bernstein control points (see :func:`quintic_rate_bounds`), which holds the whole
    segment, not only its samples."""
    h, v0, v1, a0, a1, q = _scaled_segments(t, q, qd, qdd)
    p0, p1 = q[:-1], q[1:]
    points = np.array([p0, p0 + v0 / 5.0, p0 + 2.0 * v0 / 5.0 + a0 / 20.0,
                       p1 - 2.0 * v1 / 5.0 + a1 / 20.0, p1 - v1 / 5.0, p1])
    return points.min(axis=0), points.max(axis=0)


def _scaled_segments(t, q, qd, qdd):
    """``(h, V0, V1, A0, A1, q)`` of the segments: durations (N-1, 1), the scaled end derivatives
    ``V = qd h`` and ``A = qdd h^2`` at their starts and ends (N-1, nq), and q as (N, nq)."""
    t = np.asarray(t, dtype=float).reshape(-1)
    q, qd, qdd = (np.asarray(a, dtype=float).reshape(len(t), -1) for a in (q, qd, qdd))
    h = np.diff(t)[:, None]
    return h, qd[:-1] * h, qd[1:] * h, qdd[:-1] * h**2, qdd[1:] * h**2, q


def cubic_spline(t, y, ends="clamped"):
    """The cubic spline through the rows of ``y`` (n, dim) at the strictly increasing, finite times
    ``t`` (n,; s): zero first derivative at both ends (``ends="clamped"``) or the third derivative
    continuous across the second and last-but-one knots (``"not-a-knot"``). The same piecewise
    polynomial (:class:`scipy.interpolate.PPoly`, evaluated as ``spline(times, derivative)``) as
    ``CubicSpline(t, y, axis=0, bc_type=ends)``, its coefficients the same bit for bit, without that
    class's input checks and conversions: these cost several times the arithmetic for the few
    way-points or the output samples of a maneuver (about 0.15 ms a spline)."""
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    n = len(t)
    if y.ndim != 2 or n < (2 if ends == "clamped" else 4) or ends not in ("clamped", "not-a-knot"):
        return CubicSpline(t, y, axis=0, bc_type=ends)  # the special cases (a parabola for 3 not-a-knot knots)
    dx = np.diff(t)
    dxr = dx.reshape(-1, 1)
    slope = np.diff(y, axis=0) / dxr
    # the tridiagonal system of the knots' first derivatives, as CubicSpline sets it up
    diagonal, upper, lower = np.empty(n), np.empty(n - 1), np.empty(n - 1)
    b = np.empty((n, y.shape[1]))
    diagonal[1:-1] = 2 * (dx[:-1] + dx[1:])
    upper[1:] = dx[:-1]
    lower[:-1] = dx[1:]
    b[1:-1] = 3 * (dxr[1:] * slope[:-1] + dxr[:-1] * slope[1:])
    if ends == "clamped":
        diagonal[0] = diagonal[-1] = 1.0
        upper[0] = lower[-1] = 0.0
        b[0] = b[-1] = 0.0
    else:
        diagonal[0] = dx[1]
        d = t[2] - t[0]
        upper[0] = d
        b[0] = ((dxr[0] + 2 * d) * dxr[1] * slope[0] + dxr[0] ** 2 * slope[1]) / d
        diagonal[-1] = dx[-2]
        d = t[-1] - t[-3]
        lower[-1] = d
        b[-1] = (dxr[-1] ** 2 * slope[-2] + (2 * d + dxr[-1]) * dxr[-2] * slope[-1]) / d
    _, _, _, s, info = lapack.dgtsv(lower, diagonal, upper, b, 1, 1, 1, 1)
    if info != 0:
        raise np.linalg.LinAlgError(f"the spline's knot system is singular (LAPACK dgtsv info {info})")
    s = np.ascontiguousarray(s)  # LAPACK's answer is column-major: the arithmetic below runs faster on rows
    # the Hermite form's coefficients, as CubicHermiteSpline computes them from the knots' derivatives
    step = (s[:-1] + s[1:] - 2 * slope) / dxr
    coefficients = np.stack((step / dxr, (slope - s[:-1]) / dxr - step, s[:-1], y[:-1]))
    return PPoly.construct_fast(coefficients, t, extrapolate=True, axis=0)
