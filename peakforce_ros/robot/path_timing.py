"""A timing of a fixed joint path, and its acceleration-continuous output samples.

A timing is path speeds ``sd`` at grid points of the path parameter, with constant path
acceleration per stage (TOPP-RA's discretisation). The output is made acceleration-continuous,
as a joint trajectory controller's quintic interpolation needs (a step in acceleration between
two samples overshoots by up to 75 %): the timing ``s*(t)`` is planned for ``T - h`` (h: the
output sample period), put on the sample grid (path speed joined linearly between the samples)
and averaged over a window h (see :func:`averaged_path_samples`). The averaged motion takes ``T``,
starts and ends at rest, and its path parameter is a cubic in t between samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PathTiming:
    """The time-optimal timing of a path under the force bound ``force_bound`` (N).

    ``gridpoints`` (N+1,) path parameters, ``speeds`` (N+1,) path speeds ``sd`` at them (constant
    path acceleration per stage), ``duration`` (s) of that timing. ``runs``: solver runs.
    """

    gridpoints: np.ndarray
    speeds: np.ndarray
    force_bound: float
    duration: float
    runs: int
    discretization: str


#: Path knots closer than this fraction of the uniform spacing to a uniform grid point are not added.
KNOT_MERGE_FRACTION = 0.05


def uniform_grid(path, gridpoints) -> np.ndarray:
    """``gridpoints`` (an int) stages uniform in the path parameter of ``path``; an array is the grid itself."""
    if np.ndim(gridpoints) != 0:
        return np.asarray(gridpoints, dtype=float)
    s0, s1 = path.path_interval
    return np.linspace(s0, s1, int(gridpoints) + 1)


def timing_grid(path, gridpoints) -> np.ndarray:
    """The grid points (path parameters, increasing) of a timing of ``path``: ``gridpoints`` stages
    uniform in the path parameter (an int), plus the path's spline knots (``path.ss_waypoints``,
    where the curvature of a cubic spline peaks; those within :data:`KNOT_MERGE_FRACTION` of a
    stage of a uniform point are left out). An array ``gridpoints`` is the grid itself."""
    uniform = uniform_grid(path, gridpoints)
    if np.ndim(gridpoints) != 0:
        return uniform
    s0, s1 = path.path_interval
    knots = np.asarray(getattr(path, "ss_waypoints", ()), dtype=float).reshape(-1)
    if not len(knots):
        return uniform
    spacing = (s1 - s0) / int(gridpoints)
    nearest = np.abs(knots[:, None] - uniform[None, :]).min(axis=1)
    return np.union1d(uniform, knots[(nearest > KNOT_MERGE_FRACTION * spacing) & (knots > s0) & (knots < s1)])


def timing_duration(grid, speeds) -> float:
    """Duration (s) of the constant-path-acceleration timing with path ``speeds`` (N+1,) at ``grid``
    (N+1,): ``sum 2 ds_i / (sd_i + sd_{i+1})`` (inf if it stops on the way)."""
    return float(np.sum(2.0 * np.diff(grid) / np.maximum(speeds[1:] + speeds[:-1], 1e-300)))


def _stage_profile(grid, speeds, stretch=1.0):
    """Knot times (s) and per-stage (s_i, sd_i, sdd_i, P_i) of a constant-acceleration timing,
    slowed down uniformly by ``stretch`` >= 1; ``P(t) = int_0^t (s(tau) - s_0) dtau``."""
    ds = np.diff(grid)
    sd = speeds / stretch
    dt = 2.0 * ds / np.maximum(sd[1:] + sd[:-1], 1e-300)
    sdd = (sd[1:] ** 2 - sd[:-1] ** 2) / (2.0 * ds)
    knots = np.concatenate([[0.0], np.cumsum(dt)])
    rel = grid[:-1] - grid[0]
    p_increments = rel * dt + sd[:-1] * dt**2 / 2.0 + sdd * dt**3 / 6.0
    P = np.concatenate([[0.0], np.cumsum(p_increments)])
    return knots, rel, sd[:-1], sdd, P


def _evaluate_profile(profile, span, t):
    """(s - s_0, sd, P) of the timing at times t (extended at rest before 0 and after the end)."""
    knots, rel, sd, sdd, P = profile
    end = knots[-1]
    t = np.asarray(t, dtype=float)
    stage = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(rel) - 1)
    tau = np.clip(t, 0.0, end) - knots[stage]
    s = rel[stage] + sd[stage] * tau + 0.5 * sdd[stage] * tau**2
    v = sd[stage] + sdd[stage] * tau
    p = P[stage] + rel[stage] * tau + sd[stage] * tau**2 / 2.0 + sdd[stage] * tau**3 / 6.0
    before, after = t <= 0.0, t >= end
    s = np.where(before, 0.0, np.where(after, span, s))
    v = np.where(before | after, 0.0, v)
    p = np.where(before, 0.0, np.where(after, P[-1] + span * (t - end), p))
    return s, v, p


def sample_step(duration, rate_hz) -> float:
    """The output sample period (s): ``duration`` split into ``ceil(duration * rate_hz)`` (>= 2) equal steps."""
    return duration / max(2, int(math.ceil(duration * rate_hz - 1e-9)))


def joint_samples(path, s, sd, sdd):
    """(q, qd, qdd) (N, nq) rad, rad/s, rad/s^2 along ``path`` at path parameters ``s`` (N,) moving at
    rates ``sd``, ``sdd`` (the chain rule)."""
    dq = path(s, 1)
    return path(s), dq * sd[:, None], path(s, 2) * (sd**2)[:, None] + dq * sdd[:, None]


def averaged_path_samples(path, timing: PathTiming, duration, rate_hz):
    """Path samples of ``timing``, made acceleration-continuous and aligned with the samples.

    With ``h = duration / ceil(duration * rate_hz)`` (at most ``1 / rate_hz``): the timing is
    slowed down to ``duration - h``; its path speed at the multiples of h is joined linearly
    (constant path acceleration on each sample interval, the interval's mean of the timing's;
    the path parameter rescaled by about 1e-5 so that it ends exactly at the goal) and the
    result is averaged over a window h. The path parameter is then a cubic in t on every sample
    interval, so a controller's quintic interpolation of the joint samples follows it, except
    on an interval where the path has a spline knot (:func:`knot_intervals`). Returns
    (t, s, sd, sdd): ``t`` = multiples of h on [0, duration], the path parameter and its first
    two rates there; rest at both ends.
    """
    h = sample_step(duration, rate_hz)
    steps = int(round(duration / h))
    profile = _stage_profile(timing.gridpoints, timing.speeds, (duration - h) / timing.duration)
    s0, s1 = path.path_interval
    span = s1 - s0
    knots = h * np.arange(steps)  # 0 .. duration - h
    _, speed, _ = _evaluate_profile(profile, span, knots)
    speed[0] = speed[-1] = 0.0
    position = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * h)])
    scale = span / position[-1]
    speed = speed * scale
    position = position * scale
    # knot -1 (before the start) and knot `steps` (after the end): at rest
    position = np.concatenate([[0.0], position, [span]])
    speed = np.concatenate([[0.0], speed, [0.0]])
    acceleration = np.diff(speed) / h  # on the intervals between the extended knots
    integral = position[:-1] * h + speed[:-1] * h**2 / 2.0 + acceleration * h**3 / 6.0
    s = np.clip(integral / h, 0.0, span) + s0
    sd = np.diff(position) / h
    sdd = np.diff(speed) / h
    s[0], s[-1] = s0, s1
    t = h * np.arange(steps + 1)
    t[-1] = duration
    return t, s, sd, sdd


def knot_intervals(path, s) -> np.ndarray:
    """Indices k (increasing) of the sample intervals [t_k, t_k+1] on which the motion with path
    parameters ``s`` (N,) at the samples (non-decreasing) passes an interior spline knot of
    ``path`` (``ss_waypoints``). There the third derivative of the cubic spline jumps, which a
    controller's quintic interpolation of the joint samples smooths over: its base force departs
    from the motion's, up to a few per cent above the samples' on a re-timed path."""
    knots = np.asarray(getattr(path, "ss_waypoints", ()), dtype=float).reshape(-1)
    inner = knots[(knots > s[0]) & (knots < s[-1])]
    if not len(inner):
        return np.empty(0, dtype=int)
    return np.unique(np.clip(np.searchsorted(s, inner, side="right") - 1, 0, len(s) - 2))
