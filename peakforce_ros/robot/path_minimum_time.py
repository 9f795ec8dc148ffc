"""The shortest timing of a fixed joint path whose peak base force stays within a limit.

A minimum-time request (``ManeuverOptions.minimum_time`` with ``peak_force_limit``) asks for the
shortest rest-to-rest maneuver within a force limit. Along a fixed joint path, the smallest peak
base force that a timing of duration T can have, P(T) (:func:`.retiming.retime_min_peak_force`),
falls as T grows; the answer is the shortest T with P(T) <= limit. Without gravity and with the
joint limits inactive, the path's dynamics scale with time exactly (every term of the base force
goes as 1/T^2 over the timed part ``T - w``, ``w`` the output averaging window), so the first
step is that scaling; then a root search on ``log(P(T) / limit)`` (scipy's Brent method) brackets
the duration to :data:`RELATIVE_TOLERANCE`, and the feasible end of the bracket is returned: the
plan's peak is at most the limit, its duration at most that fraction above the shortest within
the limit along this path. Below the time-optimal duration under the joint limits
(:func:`.retiming.shortest_duration`) no timing exists at all.

The path is the caller's (the re-timing strategies' fixed paths); the result is as good as the
path: the CM-optimal strategy's minimum-time plan, when it exists, is shorter.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from peakforce_ros.cm_planner.problem import as_positive_float
from peakforce_ros.errors import InfeasibleError
from peakforce_ros.robot.retiming import Retiming, retime_min_peak_force, shortest_duration
from peakforce_ros.robot.geometric_path import as_joint_path

#: The returned duration lies at most this fraction above the shortest one within the force limit
#: along the path (the search's bracket; the peak is then within a few tenths of a per cent of the limit).
RELATIVE_TOLERANCE = 1e-3
#: At most this many re-timings (each one cone program, ~10-20 ms) in the search.
MAX_RETIMINGS = 24
#: The first duration tried, as a multiple of the time-optimal one under the joint limits.
FIRST_GUESS_FACTOR = 2.0


def minimum_time_retiming(robot, path, force_limit, gravity=(0.0, 0.0, 0.0), limits=None, output_rate_hz=100.0,
                          first_guess=None, check=None) -> Retiming:
    """The shortest timing of ``path`` (joint waypoints (K, nq) rad or a toppra geometric path) whose
    peak base force (RNEA on the output samples, ``gravity`` (3,) m/s^2 in the base frame) is at most
    ``force_limit`` (N), within ``limits`` (:class:`.joint_limits.JointLimits`, default the URDF's).

    ``first_guess`` (s): a duration to start from (default :data:`FIRST_GUESS_FACTOR` times the
    time-optimal duration under the joint limits). ``check``: called with no argument before each
    re-timing (a budget or cancel check that raises to stop the search), or None.

    Raises InfeasibleError when no duration keeps the force within the limit (with gravity the arm
    at rest already needs more; or the search ends without one), InvalidRequestError for a bad limit
    or a path outside the position limits.
    """
    limit = as_positive_float(force_limit, "peak force limit (N)")
    path = as_joint_path(path)
    gravity = np.asarray(gravity, dtype=float)
    resting = robot.total_mass * float(np.linalg.norm(gravity))
    if resting >= limit:
        raise InfeasibleError(
            f"the peak force limit {limit:.6g} N does not hold the arm at rest: its weight alone is {resting:.6g} N")
    fastest = shortest_duration(robot, path, limits, output_rate_hz=output_rate_hz)
    window = 1.0 / float(output_rate_hz)
    timings = {}

    def retimed(duration):
        if duration not in timings:
            if len(timings) >= MAX_RETIMINGS:
                raise _SearchExhausted()
            if check is not None:
                check()
            try:
                timings[duration] = retime_min_peak_force(robot, path, duration, gravity, limits, output_rate_hz)
            except InfeasibleError:
                timings[duration] = None
        return timings[duration]

    def excess(duration):
        timing = retimed(duration)
        return 50.0 if timing is None else math.log(timing.peak_base_force / limit)

    def scaled(duration):
        """The duration at which P reaches the limit if the dynamic part of the force scales as 1/(T - w)^2."""
        timing = retimed(duration)
        if timing is None:
            return duration * 1.5
        dynamic = max(timing.peak_base_force - resting, 1e-12)
        return window + (duration - window) * math.sqrt(dynamic / (limit - resting))

    lowest = fastest * (1.0 + 1e-4)  # at the time-optimal duration itself the force grows without bound
    try:
        first = max(lowest, float(first_guess) if first_guess else FIRST_GUESS_FACTOR * fastest)
        excess(first)
        excess(max(lowest, scaled(first)))
        high = min((d for d in timings if excess(d) <= 0.0), default=None)
        while high is None:  # every duration tried is too strong: longer
            longest = max(timings)
            high = longest * 1.5 if excess(longest * 1.5) <= 0.0 else None
        low = max((d for d in timings if d < high and excess(d) > 0.0), default=None)
        if low is None:  # within the limit at every duration tried: is it at the joint limits' fastest?
            if excess(lowest) <= 0.0:
                return timings[lowest]
            low = lowest
        brentq(excess, low, high, xtol=RELATIVE_TOLERANCE * low, rtol=1e-12)
    except _SearchExhausted:
        pass
    feasible = [d for d, t in timings.items() if t is not None and t.peak_base_force <= limit * (1.0 + 1e-9)]
    if not feasible:
        best = min((t.peak_base_force for t in timings.values() if t is not None), default=math.inf)
        raise InfeasibleError(
            f"no timing of the joint path keeps the peak base force within {limit:.6g} N "
            f"(lowest found {best:.6g} N in {len(timings)} re-timings)")
    return timings[min(feasible)]


class _SearchExhausted(Exception):
    """The search used its MAX_RETIMINGS."""
