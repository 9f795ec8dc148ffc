"""The three ways to find the minimal peak bound M for *fixed* via times.

Each method combines a peak bound (:mod:`peak_bounds`) with a backend (:mod:`backends`) and
a way of using it; the via-time search (:mod:`via_search`) is shared. Each takes any backend
with the same ``solve(program)`` interface (the exact method needs one that returns duals).

- :class:`ExactMethod`: true circle/sphere (second-order cones), M minimised directly (Clarabel).
- :class:`LinearProgramMethod`: inscribed polygon, M minimised directly, one LP (HiGHS).
- :class:`PaperMethod`: inscribed polygon, bisection on M over LP feasibility problems (objective
  all zeros), as the paper describes: grow M until feasible, then halve the bracket.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from peakforce_ros.cm_planner.backends import ClarabelBackend, HighsBackend
from peakforce_ros.cm_planner.peak_bounds import ConeBound, PolygonBound
from peakforce_ros.errors import PlanningInterruptedError, PlanningTimeoutError

# Relative width of the final bisection bracket on M in the paper method.
BISECTION_RELATIVE_TOLERANCE = 1e-6
# Growth steps allowed while looking for a feasible M before declaring the problem infeasible.
BISECTION_MAX_DOUBLINGS = 60


class SolverCallBudget:
    """The solver calls of one planning run against its deadline (``time.monotonic()``, or None) and
    its cancellation (``cancelled``: anything with ``is_set()``, e.g. a threading.Event, or None):
    counts the calls, refuses one that would start past the deadline, hands the solver the time
    left, and turns a solve that ends past the deadline into a PlanningTimeoutError. Once
    ``cancelled`` is set the solver stops at its next iteration (its interrupt check) and the call
    raises PlanningInterruptedError: one large program cannot keep a cancelled request running."""

    def __init__(self, deadline: float | None, cancelled=None):
        self.deadline = deadline
        self.cancelled = cancelled
        self.count = 0

    def solve(self, backend, program, **options):
        """``backend.solve(program, **options)``, counted and within the deadline."""
        return self.run(lambda time_limit, interrupt: backend.solve(program, time_limit=time_limit, interrupt=interrupt,
                                                                    **options))

    def _check_cancelled(self, when: str) -> None:
        if self.cancelled is not None and self.cancelled.is_set():
            raise PlanningInterruptedError(f"planning was cancelled ({when} CM solver call {self.count})")

    def run(self, solve):
        """``solve(time_limit, interrupt)`` (seconds left, None without a deadline; a callable that
        returns True once the run is cancelled, None without a cancellation), counted as one solver call."""
        self._check_cancelled("before")
        interrupt = None if self.cancelled is None else self.cancelled.is_set
        if self.deadline is None:
            self.count += 1
            solution = solve(None, interrupt)
            self._check_cancelled("during")
            return solution
        remaining = self.deadline - time.monotonic()
        if remaining <= 0.0:
            raise PlanningTimeoutError(
                f"CM planning passed its deadline after {self.count} solver calls"
            )
        self.count += 1
        # One large LP can run for minutes: the solver itself stops at the deadline, and a solve that
        # ended past it (stopped or not) is a timeout, not an infeasible problem.
        solution = solve(remaining, interrupt)
        self._check_cancelled("during")
        if time.monotonic() > self.deadline:
            raise PlanningTimeoutError(
                f"CM planning passed its deadline during solver call {self.count} (time limit {remaining:.3g} s)"
            )
        return solution


@dataclass
class FixedViaSolution:
    """Minimal M (m/s^2; inf when infeasible) and the decision vector for fixed via times."""

    peak_accel: float
    x: np.ndarray | None
    status: str
    gradient: np.ndarray | None = None  # dM/d(via time), m/s^3, one per via (exact method only)

    @property
    def feasible(self) -> bool:
        return self.x is not None


class ExactMethod:
    name = "exact"

    def __init__(self, backend=None):
        self.bound = ConeBound()
        self.backend = backend or ClarabelBackend()

    def solve(self, transcription, via_times, calls: SolverCallBudget, tolerance=None) -> FixedViaSolution:
        """M and dM/d(via time) for fixed ``via_times``; ``tolerance``: Clarabel's stopping tolerances for
        this solve (None: the backend's, 1e-9)."""
        program = transcription.build(via_times, self.bound)
        solution = calls.solve(self.backend, program, tolerance=tolerance)
        if not solution.optimal:
            return FixedViaSolution(np.inf, None, solution.status)
        gradient = transcription.via_time_gradient(
            via_times, solution.x, solution.eq_duals, solution.ub_duals, program.via_rows
        )
        return FixedViaSolution(float(solution.x[transcription.peak_index]), solution.x, "optimal", gradient)


class LinearProgramMethod:
    name = "lp"

    def __init__(self, circle_segments: int, backend=None):
        self.bound = PolygonBound(circle_segments)
        self.backend = backend or HighsBackend()

    def solve(self, transcription, via_times, calls: SolverCallBudget) -> FixedViaSolution:
        program = transcription.build(via_times, self.bound)
        solution = calls.solve(self.backend, program)
        if not solution.optimal:
            return FixedViaSolution(np.inf, None, solution.status)
        return FixedViaSolution(float(solution.x[transcription.peak_index]), solution.x, "optimal")


class PaperMethod:
    """Bisection on M; every step is an LP feasibility problem with M fixed and zero objective.

    The program for one set of via times is loaded into the backend once (:meth:`load`); the
    steps change only the bounds of M, so HiGHS re-solves each from the previous basis.
    """

    name = "paper"

    def __init__(self, circle_segments: int, relative_tolerance: float = BISECTION_RELATIVE_TOLERANCE, backend=None):
        self.bound = PolygonBound(circle_segments)
        self.backend = backend or HighsBackend()
        self.relative_tolerance = relative_tolerance

    def solve(self, transcription, via_times, calls: SolverCallBudget) -> FixedViaSolution:
        program = transcription.build(via_times, self.bound)
        program.c = np.zeros_like(program.c)
        index = transcription.peak_index
        # loaded once per via time; each bisection step only fixes M and starts from the last basis
        model = self.backend.load(program)

        def feasible(peak):
            model.set_variable_bounds(index, peak, peak)
            solution = calls.run(model.solve)
            return solution.x if solution.optimal else None

        problem = transcription.problem
        guess = max(problem.rest_to_rest_peak_accel(), float(np.linalg.norm(problem.gravity_vector)), 1e-6)
        x_hi = feasible(guess)
        if x_hi is not None:
            high, low = guess, guess / 2.0
            for _ in range(BISECTION_MAX_DOUBLINGS):
                x_low = feasible(low)
                if x_low is None:
                    break
                high, x_hi, low = low, x_low, low / 2.0
            else:
                return FixedViaSolution(0.0, x_hi, "optimal")
        else:
            low, high = guess, guess * 2.0
            for _ in range(BISECTION_MAX_DOUBLINGS):
                x_hi = feasible(high)
                if x_hi is not None:
                    break
                low, high = high, high * 2.0
            else:
                return FixedViaSolution(np.inf, None, "infeasible")
        while high - low > self.relative_tolerance * high:
            middle = 0.5 * (low + high)
            x_middle = feasible(middle)
            if x_middle is None:
                low = middle
            else:
                high, x_hi = middle, x_middle
        return FixedViaSolution(high, x_hi, "optimal")


def make_backend(options):
    """A new solver backend for ``options.method`` (Clarabel for exact, HiGHS for paper and lp)."""
    return ClarabelBackend() if options.method == "exact" else HighsBackend()


def make_method(options, backend=None):
    """The fixed-via-time method object for ``options.method``.

    ``backend``: the solver backend to use (default: a new one, :func:`make_backend`); one backend
    shared by several plans lets Clarabel reuse the solvers it has set up for a sparsity pattern.
    """
    if options.method == "exact":
        return ExactMethod(backend)
    if options.method == "lp":
        return LinearProgramMethod(options.circle_segments, backend)
    return PaperMethod(options.circle_segments, backend=backend)
