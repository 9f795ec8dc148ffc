"""Timing along a fixed joint path that minimises the peak base force in a given duration.

By default the timing is one second-order cone program over the squared path speeds
(:mod:`.cone_timing`, the force ball exactly, Clarabel); ``method="toppra"`` gives TOPP-RA's
time-optimal timing under a force polytope with the smallest bound that takes the duration
(:mod:`.toppra_timing`, a secant search, 1-11 TOPP-RA runs). Both use TOPP-RA's discretisation
(:data:`DEFAULT_GRIDPOINTS` stages, constant path acceleration per stage, the constraints at
both ends of every stage). The output is then made acceleration-continuous for the controller's
quintic interpolation (:func:`.path_timing.averaged_path_samples`), and it gets a sample where the
base force of that interpolation peaks between samples (:func:`with_peak_sample`). The reported peak
is RNEA on the output samples, which is then the peak of what the arm executes, not the bound. The geometric paths are
:mod:`.geometric_path`'s; the shortest duration is the time-optimal one under the joint limits
(:func:`.toppra_timing.time_optimal_duration`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from peakforce_ros.cm_planner.problem import as_positive_float
from peakforce_ros.errors import InfeasibleError, InvalidRequestError
from peakforce_ros.robot.geometric_path import (as_joint_path, joint_path, joint_path_from_samples,
                                                path_limit_violation)
from peakforce_ros.robot.interpolation import JointTrajectorySamples, quintic_coefficients, quintic_states
from peakforce_ros.robot.joint_limits import JointLimits
from peakforce_ros.robot.path_timing import (PathTiming, averaged_path_samples, joint_samples,
                                            knot_intervals, sample_step, timing_grid)
from peakforce_ros.robot.cone_timing import ConeSolverError, min_force_timing_cone
from peakforce_ros.robot.path_dynamics import CONDITIONING_SPEED, LIMIT_SAFETY, imposed_joint_bounds
from peakforce_ros.robot.toppra_timing import (DEFAULT_GRIDPOINTS, POLYGON_EDGES, SPHERE_DIRECTIONS, force_directions,
                                               min_force_timing, time_optimal_duration)
from peakforce_ros.robot.wrench import base_force_norms

__all__ = ["CONDITIONING_SPEED", "DEFAULT_GRIDPOINTS", "LIMIT_SAFETY", "POLYGON_EDGES", "SPHERE_DIRECTIONS",
           "PathTiming", "Retiming", "as_joint_path", "averaged_path_samples", "force_directions", "joint_path",
           "joint_path_from_samples", "min_force_timing", "path_limit_violation", "retime_min_peak_force",
           "sample_step", "shortest_duration", "force_minimal_timing", "METHODS", "DEFAULT_METHOD"]

#: Ways to find the force-minimal timing: one second-order cone program (:mod:`.cone_timing`), or
#: TOPP-RA under a force polytope with a secant search on its bound (:mod:`.toppra_timing`).
METHODS = ("cone", "toppra")
DEFAULT_METHOD = "cone"


@dataclass(frozen=True)
class Retiming:
    """Result of :func:`retime_min_peak_force`.

    ``trajectory``: joint samples (rest to rest, ``duration`` s). ``peak_base_force`` (N): RNEA
    on those samples, with the given gravity (with :func:`with_peak_sample`'s sample where the
    interpolation peaks between them; ``peak_searched`` False: the samples' peak was at least the
    caller's ``peak_bar`` and that search was left out, so it is a lower bound of the executed peak). ``force_bound`` (N): the TOPP-RA bound that gave
    them. ``max_velocity_ratio`` / ``max_acceleration_ratio``: largest ``|qd_j| / v_max_j`` and
    ``|qdd_j| / a_max_j`` over the samples (0 where no joint is limited). ``toppra_runs``.
    """

    trajectory: JointTrajectorySamples
    peak_base_force: float
    force_bound: float
    duration: float
    max_velocity_ratio: float
    max_acceleration_ratio: float
    toppra_runs: int
    peak_searched: bool = True


def _largest_ratio(values, limits):
    limited = np.isfinite(limits)
    if not limited.any():
        return 0.0
    return float(np.max(np.abs(values[:, limited]) / limits[limited]))



def force_minimal_timing(robot, path, duration, gravity, limits, gridpoints=DEFAULT_GRIDPOINTS, rel_tol=1e-4,
                         velocity_scale=LIMIT_SAFETY, acceleration_scale=LIMIT_SAFETY, method=DEFAULT_METHOD) -> PathTiming:
    """The timing of ``path`` (toppra geometric path) in ``duration`` s with the smallest peak base
    force, under ``limits`` scaled by ``velocity_scale`` / ``acceleration_scale``, on the grid
    :func:`.path_timing.timing_grid` (``gridpoints`` uniform stages plus the path's knots): by ``method``
    (see :data:`METHODS`); the cone program falls back to the TOPP-RA search when Clarabel ends
    without an answer. InfeasibleError when no timing within the limits takes ``duration``."""
    if method not in METHODS:
        raise InvalidRequestError(f"the re-timing method must be one of {', '.join(METHODS)}, got {method!r}")
    grid = timing_grid(path, gridpoints)
    if method == "cone":
        velocity, acceleration = imposed_joint_bounds(limits, velocity_scale, acceleration_scale)
        try:
            return min_force_timing_cone(robot, path, duration, gravity, velocity, acceleration, grid)
        except ConeSolverError:
            pass
    return min_force_timing(robot, path, duration, gravity, limits, grid, rel_tol,
                            velocity_scale=velocity_scale, acceleration_scale=acceleration_scale)


def retime_min_peak_force(robot, path, duration, gravity=(0.0, 0.0, 0.0), limits=None, output_rate_hz=100.0,
                          gridpoints=DEFAULT_GRIDPOINTS, rel_tol=1e-4, method=DEFAULT_METHOD, peak_bar=None) -> Retiming:
    """The timing of the fixed joint ``path`` that minimises the peak base force in ``duration`` s.

    ``path``: joint waypoints (K, nq) rad, joined by :func:`joint_path`, or a toppra geometric
    path; it runs from the start to the goal configuration. ``gravity`` (3,) m/s^2, base frame.
    ``limits``: :class:`JointLimits` (default: the robot's URDF limits, no acceleration limits);
    the path must stay inside the position limits. The output (rest to rest, samples at least
    every ``1 / output_rate_hz`` s) meets the velocity and acceleration limits at every sample.

    ``method``: "cone" (default, one second-order cone program) or "toppra" (TOPP-RA under a
    force polytope, secant on its bound); see :func:`force_minimal_timing`.

    ``peak_bar`` (N) or None: a caller that refuses a timing whose peak is not below this (a
    smoothing step that does not gain) gets, when the output samples' own peak already reaches it,
    that peak without the search between the samples (:func:`with_peak_sample`, which can only
    raise it): ``peak_searched`` False, the samples as they are.

    Raises InfeasibleError when ``duration`` is shorter than the limits allow (the message gives
    :func:`shortest_duration`), InvalidRequestError for a bad path or duration.
    """
    if limits is None:
        limits = JointLimits.from_robot(robot)
    duration = as_positive_float(duration, "duration (s)")
    path = as_joint_path(path)
    if path.dof != robot.nq:
        raise InvalidRequestError(f"the joint path has {path.dof} joints, robot '{robot.name}' has {robot.nq}")
    violation = path_limit_violation(path, limits)
    if violation is not None:
        j, s, value = violation
        raise InvalidRequestError(
            f"the joint path leaves the position limit [{limits.lower[j]:.6g}, {limits.upper[j]:.6g}] of joint "
            f"'{robot.joint_names[j]}' (value {value:.6g} at path parameter {s:.4g})"
        )
    window = sample_step(duration, float(output_rate_hz))
    grid = timing_grid(path, gridpoints)
    shortest = shortest_duration(robot, path, limits, output_rate_hz=output_rate_hz, gridpoints=grid)
    if duration < shortest:
        raise InfeasibleError(
            f"duration {duration:.6g} s is too short for the joint limits along this path; "
            f"the shortest that fits is {math.ceil(shortest * 1000.0) / 1000.0:.3f} s"
        )
    velocity_scale = acceleration_scale = LIMIT_SAFETY
    runs = 0
    for _ in range(4):
        timing = force_minimal_timing(robot, path, duration - window, gravity, limits, grid, rel_tol,
                                      velocity_scale, acceleration_scale, method)
        runs += timing.runs
        t, s, sd, sdd = averaged_path_samples(path, timing, duration, output_rate_hz)
        q, qd, qdd = joint_samples(path, s, sd, sdd)
        v_ratio = _largest_ratio(qd, limits.velocity)
        a_ratio = _largest_ratio(qdd, limits.acceleration)
        conditioning = np.abs(qd[:, ~np.isfinite(limits.velocity)])
        if conditioning.size and conditioning.max() > 0.9 * CONDITIONING_SPEED:
            raise InfeasibleError(
                f"the timing reaches the conditioning joint speed {CONDITIONING_SPEED} rad/s on joints without a limit"
            )
        if v_ratio <= 1.0 and a_ratio <= 1.0:
            break
        if v_ratio > 1.0:
            velocity_scale *= 0.995 / v_ratio
        if a_ratio > 1.0:
            acceleration_scale *= 0.995 / a_ratio
    else:
        raise InfeasibleError(
            f"the re-timed path keeps exceeding the joint limits after averaging (velocity ratio {v_ratio:.4g}, "
            f"acceleration ratio {a_ratio:.4g}); a longer duration than {duration:.6g} s may fit"
        )
    force_norm = base_force_norms(robot, q, qd, qdd, gravity)  # base_wrench's |F|, without the torque
    top = float(np.max(force_norm))
    if peak_bar is not None and top >= peak_bar:  # refused whatever the search between the samples finds
        return Retiming(JointTrajectorySamples(t, q, qd, qdd), top, timing.force_bound, duration, v_ratio, a_ratio,
                        runs, peak_searched=False)
    t, q, qd, qdd, peak = with_peak_sample(robot, t, q, qd, qdd, force_norm, gravity, knot_intervals(path, s))
    return Retiming(JointTrajectorySamples(t, q, qd, qdd), peak, timing.force_bound, duration, v_ratio, a_ratio, runs)


#: Suspect intervals (a spline knot inside) are probed at these fractions of their length; a probe within
#: SUSPECT_SEARCH_FRACTION of the largest force (samples and probes) starts a search there.
SUSPECT_PROBES = np.array([0.25, 0.5, 0.75])
SUSPECT_SEARCH_FRACTION = 0.02
#: Rounds of the parabola search (each quarters its spacing, from a quarter or an eighth of a sample period).
PEAK_SEARCH_ROUNDS = 3
#: A peak found closer than this (s) to a sample gets no sample of its own.
PEAK_SAMPLE_SEPARATION = 1e-6


def _parabola_vertex(x0, y0, x1, y1, x2, y2):
    """(x, y) of the vertex of the parabola through three points (x0 < x1 < x2) where it opens downward, else
    (x1, y1)."""
    d0, d2 = x0 - x1, x2 - x1
    s0, s2 = (y0 - y1) / d0, (y2 - y1) / d2  # slopes from the middle point
    curvature = (s2 - s0) / (d2 - d0)  # half the second derivative
    down = curvature < 0.0
    safe = np.where(down, curvature, -1.0)
    slope = s0 - curvature * d0  # the derivative at x1
    offset = np.where(down, -slope / (2.0 * safe), 0.0)
    return x1 + offset, y1 + np.where(down, -slope**2 / (4.0 * safe), 0.0)


def with_peak_sample(robot, t, q, qd, qdd, force_norm, gravity=(0.0, 0.0, 0.0), suspects=()):
    """The samples (t, q, qd, qdd) with one more where the base force of their quintic interpolation
    (what a joint trajectory controller executes) peaks between two samples above the sampled peak,
    and that peak (N): ``(t, q, qd, qdd, peak)``; the samples unchanged when it peaks at a sample.

    ``force_norm`` (N,) N: the base force at the samples (``gravity`` (3,) m/s^2, base frame).
    ``suspects``: indices k of sample intervals [t_k, t_k+1] on which the interpolation may depart from
    a smooth motion (:func:`.path_timing.knot_intervals`). Searched: each local maximum of the sampled
    force whose parabola through it and its neighbours rises above the largest sample (a smooth peak
    between samples), and each suspect interval whose force at :data:`SUSPECT_PROBES` comes within
    :data:`SUSPECT_SEARCH_FRACTION` of the largest (there the interpolation's force rose 18 % above
    both ends of an interval on a Panda box plan). From each start, :data:`PEAK_SEARCH_ROUNDS` rounds
    of a parabola through the point and two neighbours, a quarter of the spacing apart each round, climb
    to the peak (to about 1e-6 of it). The highest point becomes a sample, with the interpolation's own
    position, velocity and acceleration there: that leaves the interpolation as it was (a quintic through
    its own values and two derivatives is itself), and the reported peak is the peak of the executed
    motion, not only of the samples (on re-timed box plans the interpolation peaked up to 3 % above them).
    """
    t = np.asarray(t, dtype=float)
    top = float(np.max(force_norm)) if len(force_norm) else 0.0
    if len(t) < 3:
        return t, q, qd, qdd, top

    data = robot.model.createData()
    segments = []  # the interpolation's coefficients, computed once at the first look (8-10 per search)

    def states_at(times):
        if not segments:
            segments.append(quintic_coefficients(t, q, qd, qdd))
        return quintic_states(segments[0], times)

    def force_at(times):
        return base_force_norms(robot, *states_at(times), gravity, data)

    inner = np.arange(1, len(t) - 1)
    value = force_norm[inner]
    local = inner[(value >= force_norm[inner - 1]) & (value >= force_norm[inner + 1])]
    x, y = _parabola_vertex(t[local - 1], force_norm[local - 1], t[local], force_norm[local], t[local + 1],
                            force_norm[local + 1])
    rising = y > top
    centres, spacing = x[rising], 0.25 * (t[local + 1] - t[local - 1])[rising]
    suspects = np.unique(np.asarray(suspects, dtype=int).reshape(-1))
    if len(suspects):  # a first look at each suspect interval, at its quarter points
        step = t[suspects + 1] - t[suspects]
        probes = t[suspects, None] + SUSPECT_PROBES[None, :] * step[:, None]
        probed = force_at(probes.reshape(-1)).reshape(probes.shape)
        best = np.argmax(probed, axis=1)
        high = probed[np.arange(len(suspects)), best]
        strong = high >= (1.0 - SUSPECT_SEARCH_FRACTION) * max(top, float(high.max()))
        centres = np.concatenate([centres, probes[np.arange(len(suspects)), best][strong]])
        spacing = np.concatenate([spacing, 0.125 * step[strong]])
    if not len(centres):
        return t, q, qd, qdd, top
    centres = np.clip(centres, t[0], t[-1])
    values = force_at(centres)
    for _ in range(PEAK_SEARCH_ROUNDS):
        left, right = np.maximum(centres - spacing, t[0]), np.minimum(centres + spacing, t[-1])
        sides = force_at(np.concatenate([left, right]))
        f_left, f_right = sides[: len(centres)], sides[len(centres):]
        vertex, _ = _parabola_vertex(left, f_left, centres, values, right, f_right)
        vertex = np.clip(vertex, left, right)
        f_vertex = force_at(vertex)
        candidates = np.stack([left, centres, right, vertex])
        scores = np.stack([f_left, values, f_right, f_vertex])
        pick = np.argmax(scores, axis=0)
        columns = np.arange(len(centres))
        centres, values = candidates[pick, columns], scores[pick, columns]
        spacing = 0.25 * spacing
    best = int(np.argmax(values))
    t_peak = float(centres[best])
    if values[best] <= top or np.min(np.abs(t - t_peak)) < PEAK_SAMPLE_SEPARATION:
        return t, q, qd, qdd, top
    q_at, qd_at, qdd_at = states_at(np.array([t_peak]))
    at = int(np.searchsorted(t, t_peak))
    q, qd, qdd = (np.insert(x, at, y[0], axis=0) for x, y in ((q, q_at), (qd, qd_at), (qdd, qdd_at)))
    return np.insert(t, at, t_peak), q, qd, qdd, float(values[best])


def shortest_duration(robot, path, limits=None, output_rate_hz=100.0, gridpoints=DEFAULT_GRIDPOINTS) -> float:
    """The shortest duration (s) in which :func:`retime_min_peak_force` can time ``path`` within ``limits``.

    Time-optimal under the joint velocity and acceleration limits alone (no force bound, so
    gravity plays no part), plus the averaging window ``1 / output_rate_hz``; 0.1 % added for
    the discretisation. Without acceleration limits it is TOPP-RA's time at the velocity limit
    everywhere (the first and last stage take twice their time at the limit); it is approached
    only as the force bound grows without limit.
    """
    if limits is None:
        limits = JointLimits.from_robot(robot)
    path = as_joint_path(path)
    window = 1.0 / float(output_rate_hz)
    return time_optimal_duration(robot, path, limits, timing_grid(path, gridpoints)) * 1.001 + window
