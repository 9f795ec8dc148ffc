"""``plan`` (fixed duration) and ``minimum_time`` (fixed peak-force limit): the public entry points."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from scipy.optimize import brentq

from peakforce_ros.cm_planner.cm_plan import CMPlan
from peakforce_ros.cm_planner.methods import FixedViaSolution, SolverCallBudget, make_backend, make_method
from peakforce_ros.cm_planner.options import PlannerOptions
from peakforce_ros.cm_planner.problem import CMProblem, as_positive_float
from peakforce_ros.cm_planner.transcription import Transcription
from peakforce_ros.cm_planner.via_search import COARSE_SOLVER_TOLERANCE, search_via_times
from peakforce_ros.errors import InvalidRequestError


# Largest transcription accepted (non-zeros of the constraint matrix). HiGHS holds about 450 bytes
# per non-zero (measured: lp, 2-D, 5000 steps x 64 segments, 3.9e6 non-zeros, 1.8 GB), so this
# keeps one request under about 1 GB.
MAX_NONZEROS = 2_000_000


def estimated_nonzeros(problem: CMProblem, options: PlannerOptions) -> int:
    """Non-zeros of the constraint matrix the method would build (an upper estimate)."""
    K, dim = options.resolved_time_steps, problem.dim
    n = options.circle_segments
    via_rows = dim * len(problem.vias)  # equality: dim rows; at_least: dim - 1 equalities + 1 inequality
    dense = (2 * dim + via_rows) * (K * dim + 1)
    if options.method == "exact":
        bound = K * (dim + 1)
    else:
        facets = 4 * n if dim == 2 else 8 * n * n
        bound = K * facets * (dim + 1)
    jerk = 4 * K * dim if problem.jerk_limit is not None else 0
    return dense + bound + jerk


def _check_size(problem, options):
    nonzeros = estimated_nonzeros(problem, options)
    if nonzeros > MAX_NONZEROS:
        raise InvalidRequestError(
            f"the {options.method} transcription would hold about {nonzeros:.3g} non-zeros (limit {MAX_NONZEROS:.0e}):"
            f" reduce time_steps ({options.resolved_time_steps}), circle_segments ({options.circle_segments})"
            f" or the number of vias ({len(problem.vias)})"
        )


def _check_inputs(problem, options):
    if not isinstance(problem, CMProblem):
        raise InvalidRequestError(f"problem must be a CMProblem, got {type(problem).__name__}")
    if options is None:
        options = PlannerOptions()
    if not isinstance(options, PlannerOptions):
        raise InvalidRequestError(f"options must be PlannerOptions, got {type(options).__name__}")
    _check_size(problem, options)
    return options


def bang_bang_applies(problem: CMProblem, options: PlannerOptions) -> bool:
    """True when ``problem`` has the closed-form optimum of :func:`bang_bang_solution` for ``options``: the
    exact method on the zero-order hold, rest to rest, without vias, gravity or jerk limit."""
    return (options.method == "exact" and options.resolved_discretisation == "zoh" and not problem.vias
            and problem.gravity is None and problem.jerk_limit is None
            and not np.any(problem.start_velocity) and not np.any(problem.goal_velocity))


def bang_bang_solution(transcription: Transcription) -> FixedViaSolution:
    """The optimum of a rest-to-rest transcription without vias, gravity or jerk limit, in closed form.

    Along the chord ``L = goal - start`` the zero-order hold reaches ``dt^2 sum_k (K - k - 1/2) u_k`` at
    rest (``sum_k u_k = 0``); with ``|u_k| <= M`` that is largest, for the strictly decreasing weights, when
    ``u_k = +M`` on the first half of the K steps and ``-M`` on the second (0 on the middle step of an odd
    K), so ``M = |L| / (dt^2 sum_k s_k (K - k - 1/2))`` with those signs ``s_k``. Every other control (a part
    across the chord, or less than full thrust on a step) reaches less, so this is the one optimum, which
    the cone program finds to its tolerance (1e-9): the controls (m/s^2, CM coordinates) and M as the
    exact method's solution (``x = [u_0, ..., u_{K-1}, M]``), no solver call.
    """
    problem = transcription.problem
    K, dt = transcription.time_steps, transcription.dt
    chord = problem.goal - problem.start
    length = float(np.linalg.norm(chord))
    x = np.zeros(transcription.num_variables)
    if length > 0.0:
        steps = np.arange(K)
        signs = np.sign(0.5 * (K - 1) - steps)
        reach = dt * dt * float(signs @ (K - steps - 0.5))
        peak = length / reach
        x[: transcription.num_controls] = ((peak * signs)[:, None] * (chord / length)[None, :]).reshape(-1)
        x[transcription.peak_index] = peak
    return FixedViaSolution(float(x[transcription.peak_index]), x, "optimal")


def _plan(problem: CMProblem, options: PlannerOptions, calls: SolverCallBudget, backend=None) -> CMPlan:
    started = time.perf_counter()
    transcription = Transcription(problem, options.resolved_time_steps, options.resolved_discretisation)
    method = make_method(options, backend)

    def evaluate(via_times):
        return method.solve(transcription, via_times, calls)

    continuous = options.method == "exact"
    coarse_evaluate = None
    if continuous and options.resolved_coarse_time_steps < transcription.time_steps:
        coarse = Transcription(problem, options.resolved_coarse_time_steps, transcription.discretisation)

        def coarse_evaluate(via_times):
            return method.solve(coarse, via_times, calls, tolerance=COARSE_SOLVER_TOLERANCE)

    if problem.vias:
        search = search_via_times(
            problem, evaluate, options.resolved_via_samples, continuous=continuous, coarse_evaluate=coarse_evaluate
        )
        best, via_times = search.best, search.via_times
        curve_times, curve_values = search.curve_times, search.curve_peak_accel
    else:
        best = bang_bang_solution(transcription) if bang_bang_applies(problem, options) else evaluate(())
        via_times = ()
        curve_times, curve_values = np.zeros(0), np.zeros(0)
    K, dim = transcription.time_steps, transcription.dim
    common = dict(
        method=options.method,
        duration=problem.duration,
        mass=problem.mass,
        via_curve_times=curve_times,
        via_curve_peak_accel=curve_values,
        via_curve_time_steps=(options.resolved_coarse_time_steps if coarse_evaluate is not None else transcription.time_steps),
        discretisation=transcription.discretisation,
        time_steps=K,
        circle_segments=None if options.method == "exact" else options.circle_segments,
        start_position=problem.start.copy(),
        start_velocity=problem.start_velocity.copy(),
    )
    if best is None or not best.feasible:
        reason = "no trajectory meets the start, goal"
        reason += ", via constraints" if problem.vias else ""
        reason += " and jerk limit" if problem.jerk_limit is not None else ""
        reason += f" in {problem.duration} s (solver status: {None if best is None else best.status})"
        return CMPlan(
            feasible=False, reason=reason, peak_accel=np.inf, peak_force=np.inf, via_times=tuple(via_times),
            times=transcription.times, positions=np.zeros((0, dim)), velocities=np.zeros((0, dim)),
            accelerations=np.zeros((0, dim)), solve_time_s=time.perf_counter() - started,
            solver_calls=calls.count, **common,
        )
    controls = best.x[: transcription.num_controls].reshape(K, dim)
    positions, velocities = transcription.grid_states(controls)
    peak = float(best.peak_accel)
    achieved = float(np.max(np.linalg.norm(controls - problem.gravity_vector[None, :], axis=1)))
    return CMPlan(
        feasible=True, reason="", peak_accel=peak, peak_force=problem.mass * peak, via_times=tuple(via_times),
        times=transcription.times, positions=positions, velocities=velocities, accelerations=controls,
        solve_time_s=time.perf_counter() - started, solver_calls=calls.count, achieved_peak_accel=achieved,
        **common,
    )


def plan(problem: CMProblem, options: PlannerOptions | None = None, backend=None) -> CMPlan:
    """Minimal-peak-force CM trajectory for ``problem`` (fixed duration) with ``options``.

    Returns a :class:`CMPlan`; an infeasible problem gives ``feasible=False`` and a reason. The exact
    method's rest-to-rest problems without vias, gravity or jerk limit take their closed-form optimum
    (:func:`bang_bang_solution`, ``solver_calls`` 0).
    Raises InvalidRequestError for malformed input, PlanningTimeoutError past ``options.deadline``.
    ``backend``: a solver backend for ``options.method`` (``methods.make_backend(options)``) to
    share between plans, e.g. the re-plans of one maneuver (not between threads); default a new one.
    """
    options = _check_inputs(problem, options)
    return _plan(problem, options, SolverCallBudget(options.deadline, options.cancelled), backend)


def via_time_curve(problem: CMProblem, options: PlannerOptions | None, times, other_via_times=()) -> np.ndarray:
    """Minimal M (m/s^2; inf where infeasible) with the first via at each of ``times`` (s).

    The other vias, if any, are held at ``other_via_times`` (one per remaining via, s). Uses the
    method and resolution of ``options`` (for the exact method its full time grid), so this is
    the paper's curve of M over T_obs (Figs 6, 7).
    """
    options = _check_inputs(problem, options)
    if not problem.vias:
        raise InvalidRequestError("the problem has no via constraint to sample")
    other = tuple(float(t) for t in other_via_times)
    if len(other) != len(problem.vias) - 1:
        raise InvalidRequestError(f"need {len(problem.vias) - 1} other via times, got {len(other)}")
    transcription = Transcription(problem, options.resolved_time_steps, options.resolved_discretisation)
    method = make_method(options)
    calls = SolverCallBudget(options.deadline, options.cancelled)
    return np.array([method.solve(transcription, (float(t),) + other, calls).peak_accel for t in np.atleast_1d(times)])


def rescaled_problem(problem: CMProblem, duration: float) -> CMProblem:
    """``problem`` with a new duration; via windows scaled in proportion (s)."""
    scale = duration / problem.duration
    vias = tuple(
        dataclasses.replace(
            via,
            earliest=None if via.earliest is None else via.earliest * scale,
            latest=None if via.latest is None else via.latest * scale,
        )
        for via in problem.vias
    )
    return dataclasses.replace(problem, duration=duration, vias=vias)


# Minimum-time mode: relative tolerance on the duration.
MINIMUM_TIME_RELATIVE_TOLERANCE = 1e-6


def minimum_time(
    problem: CMProblem, peak_force_limit: float, options: PlannerOptions | None = None, backend=None
) -> CMPlan:
    """The shortest maneuver whose peak base force ``mass * M`` stays within ``peak_force_limit`` (N).

    ``problem.duration`` serves as the first guess; via windows, if given, are scaled with the
    duration. Uses the fixed-duration planner in a 1-D root search on the duration
    (M*(T) decreases with T; rest to rest without gravity M* scales as 1/T^2 exactly, which
    gives the first step). Infeasible (feasible=False) when no duration reaches the limit.
    ``backend``: as in :func:`plan`; by default one new backend serves all the durations tried.
    """
    options = _check_inputs(problem, options)
    limit = as_positive_float(peak_force_limit, "peak force limit (N)")
    started = time.perf_counter()
    calls = SolverCallBudget(options.deadline, options.cancelled)
    backend = make_backend(options) if backend is None else backend
    target = limit / problem.mass
    plans = {}

    def excess(duration):
        if duration not in plans:
            plans[duration] = _plan(rescaled_problem(problem, duration), options, calls, backend)
        result = plans[duration]
        peak = result.peak_accel if result.feasible else np.inf
        return np.log(peak / target) if np.isfinite(peak) else 50.0

    T0 = problem.duration
    first = excess(T0)
    peak0 = plans[T0].peak_accel
    guess = T0 * np.sqrt(peak0 / target) if np.isfinite(peak0) and peak0 > 0 else T0
    guess = float(np.clip(guess, T0 * 1e-3, T0 * 1e3))
    low, high = (T0, guess) if guess > T0 else (guess, T0)
    f_low, f_high = excess(low), excess(high)
    for _ in range(60):
        if f_low > 0 >= f_high:
            break
        if f_high > 0:  # still too strong: longer
            low, f_low = high, f_high
            high *= 1.5
            f_high = excess(high)
        else:  # both within the limit: shorter
            high, f_high = low, f_low
            low /= 1.5
            f_low = excess(low)
        if high > 1e6 * T0:
            break
    if not (f_low > 0 >= f_high):
        result = plans[high]
        reason = (
            f"no duration up to {high:.6g} s keeps the peak base force within {limit} N"
            f" (mass {problem.mass} kg; best {problem.mass * (result.peak_accel if result.feasible else np.inf):.6g} N)"
        )
        return dataclasses.replace(
            result, feasible=False, reason=reason, solve_time_s=time.perf_counter() - started, solver_calls=calls.count
        )
    del first
    duration = brentq(excess, low, high, xtol=MINIMUM_TIME_RELATIVE_TOLERANCE * low, rtol=1e-12)
    excess(duration)
    # the feasible side of the bracket: the shortest duration known to respect the limit
    candidates = [d for d, p in plans.items() if p.feasible and p.peak_force <= limit * (1 + 1e-9)]
    best = min(candidates, key=lambda d: d) if candidates else duration
    result = plans[best]
    return dataclasses.replace(result, solve_time_s=time.perf_counter() - started, solver_calls=calls.count)
