"""Search over the via times.

Grid mode (paper, lp): the via time on a grid of ``intervals`` equal intervals of its window,
the best grid point wins (the paper's outer loop).

Continuous mode (exact): for each via,

1. a coarse grid, solved on a coarse time grid (cheap; the paper's remark that a cheap pass
   locates T_obs), giving M and dM/dt (from the duals) at every grid time;
2. the best grid time and the sign of dM/dt give a bracket, refined by a safeguarded secant
   search for dM/dt = 0 on the coarse time grid;
3. the same search at the full resolution, started from the coarse answer with the coarse
   curvature, until the predicted further decrease of M is below ``PEAK_RELATIVE_TOLERANCE * M``.

``evaluate(via_times) -> FixedViaSolution`` (with ``gradient`` in continuous mode) is any
fixed-via-time method. Several vias are improved one at a time (coordinate descent) inside the
window left by their neighbours, so they stay in order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

# The full-resolution search stops when the predicted further decrease of M is below this
# fraction of M (100 times below the transcription error at the default resolution).
PEAK_RELATIVE_TOLERANCE = 1e-6
# The same for the coarse pass, which only has to bring the via time close.
COARSE_PEAK_RELATIVE_TOLERANCE = 1e-5
# Clarabel's stopping tolerances (gap and feasibility) on the coarse time grid: 100 times below what the
# coarse pass resolves (the full-resolution programs keep the backend's 1e-9). About a third fewer
# interior-point iterations on the coarse programs; the answers move by ~1e-9 relative (the via time is
# refined at full resolution all the same).
COARSE_SOLVER_TOLERANCE = 1e-7
MAX_SECANT_STEPS = 12
MAX_SWEEPS = 4


@dataclass
class ViaSearchResult:
    via_times: tuple
    best: object  # FixedViaSolution
    curve_times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    curve_peak_accel: np.ndarray = field(default_factory=lambda: np.zeros(0))


def via_time_grid(low: float, high: float, intervals: int, duration: float) -> np.ndarray:
    """``intervals + 1`` equally spaced times on ``[low, high]``, without the fixed instants 0 and T.

    At t = 0 and t = T the CM state is prescribed, so a via there is met only by coincidence;
    when nothing else is left the window's midpoint is used.
    """
    grid = np.linspace(low, high, intervals + 1)
    epsilon = 1e-12 * duration
    grid = grid[(grid > epsilon) & (grid < duration - epsilon)]
    if grid.size == 0:
        grid = np.array([0.5 * (low + high)])
    return np.unique(grid)


class _Memo:
    """Evaluations of one via's time with the others held fixed, remembered by time."""

    def __init__(self, evaluate, times, index):
        self.evaluate, self.times, self.index = evaluate, list(times), index
        self.values = {}

    def __call__(self, t):
        t = float(t)
        if t not in self.values:
            trial = list(self.times)
            trial[self.index] = t
            self.values[t] = self.evaluate(tuple(trial))
        return self.values[t]

    def best(self):
        t = min(self.values, key=lambda key: self.values[key].peak_accel)
        return t, self.values[t]


def _gradient(solution, index):
    gradient = getattr(solution, "gradient", None)
    if gradient is None or not solution.feasible:
        return None
    return float(gradient[index])


def _cubic_minimiser(left, right):
    """Minimiser of the cubic Hermite interpolant of M between two ``(t, M, dM/dt)`` points.

    ``left`` has dM/dt < 0 and ``right`` dM/dt > 0, so the interpolant has exactly one local
    minimum between them (the line-search step of More and Thuente).
    """
    (t0, m0, g0), (t1, m1, g1) = left, right
    d1 = g0 + g1 - 3.0 * (m0 - m1) / (t0 - t1)
    d2 = math.sqrt(max(d1 * d1 - g0 * g1, 0.0))
    return t1 - (t1 - t0) * (g1 + d2 - d1) / (g1 - g0 + 2.0 * d2)


def _secant_search(memo, index, low, high, start, gain_tolerance, curvature=None, known=()):
    """Find dM/dt = 0 in ``[low, high]`` from ``start``: Newton/secant steps inside a shrinking bracket.

    Stops when the predicted further decrease of M, ``g^2 / (2 h)`` (h the secant curvature),
    is below ``gain_tolerance * M``. ``known``: earlier ``(t, dM/dt, M)`` triples at this
    resolution (grid neighbours) for the first secant. Once points with dM/dt < 0 and > 0 bound
    the bracket, the next time is the minimiser of the cubic through their M and dM/dt (fewer
    steps than the secant where dM/dt is far from linear). Returns the last curvature estimate
    (m/s^2 per s^2).
    """
    a, b = low, high
    points = [point for point in known if point[1] is not None]
    # (t, M, dM/dt) of the bracket's ends where known: dM/dt < 0 on the left, > 0 on the right
    left = right = None
    for t_known, g_known, m_known in points:
        if g_known < 0 and a <= t_known and (left is None or t_known > left[0]):
            left = (t_known, m_known, g_known)
        if g_known > 0 and t_known <= b and (right is None or t_known < right[0]):
            right = (t_known, m_known, g_known)
    t = start
    for _ in range(MAX_SECANT_STEPS):
        solution = memo(t)
        g = _gradient(solution, index)
        if g is None:  # infeasible here: step back toward the best point seen
            best_t, _ = memo.best()
            if best_t < t:
                b = t
                right = None
            else:
                a = t
                left = None
            t = 0.5 * (a + b)
            continue
        if g > 0:
            if t <= b:
                b, right = t, (t, solution.peak_accel, g)
        elif g < 0:
            if t >= a:
                a, left = t, (t, solution.peak_accel, g)
        else:
            break
        # secant curvature from the nearest earlier point
        others = [point for point in points if point[0] != t]
        points.append((t, g, solution.peak_accel))
        if others:
            t_other, g_other, _ = min(others, key=lambda point: abs(point[0] - t))
            slope = (g - g_other) / (t - t_other)
            if slope > 0:
                curvature = slope
        if curvature is not None and curvature > 0:
            if g * g / (2.0 * curvature) <= gain_tolerance * solution.peak_accel:
                break
            candidate = t - g / curvature
        else:
            candidate = 0.5 * (a + b)
        same_side = len(points) >= 2 and points[-2][1] * g > 0
        if left is not None and right is not None and left[0] < right[0] and not (same_side and a < candidate < b):
            # the cubic through the bracket's ends; after two steps on one side the secant
            # through them instead (the cubic alone then closes in from that side only)
            candidate = _cubic_minimiser(left, right)
        if not (a < candidate < b):
            candidate = 0.5 * (a + b)
        if abs(candidate - t) <= 1e-12 * max(abs(t), 1.0):
            break
        t = candidate
    return curvature


def _refine_continuous(memo, coarse_memo, index, grid, values, low, high):
    """Coarse search then full-resolution search around the best grid time; returns (t, solution)."""
    position = int(np.argmin(values))
    left = grid[position - 1] if position > 0 else low
    right = grid[position + 1] if position + 1 < grid.size else high
    g = _gradient(coarse_memo(grid[position]), index)
    if g is not None and g > 0:
        right = grid[position]
        neighbour = position - 1
    else:
        if g is not None and g < 0:
            left = grid[position]
        neighbour = position + 1
    known = []
    if 0 <= neighbour < grid.size:
        neighbour_solution = coarse_memo(grid[neighbour])
        known.append((grid[neighbour], _gradient(neighbour_solution, index), neighbour_solution.peak_accel))
    fine_tolerance = PEAK_RELATIVE_TOLERANCE
    coarse_tolerance = COARSE_PEAK_RELATIVE_TOLERANCE if coarse_memo is not memo else fine_tolerance
    curvature = _secant_search(coarse_memo, index, left, right, grid[position], coarse_tolerance, known=known)
    if coarse_memo is memo:
        return memo.best()
    start, _ = coarse_memo.best()
    # the fine optimum lies near the coarse one; allow the whole neighbourhood of the grid point
    fine_left = grid[position - 1] if position > 0 else low
    fine_right = grid[position + 1] if position + 1 < grid.size else high
    _secant_search(memo, index, fine_left, fine_right, start, fine_tolerance, curvature)
    return memo.best()


def search_via_times(problem, evaluate, intervals: int, continuous: bool, coarse_evaluate=None) -> ViaSearchResult:
    """Minimise M over the via times (see the module docstring).

    ``coarse_evaluate`` (continuous mode) evaluates on the coarse time grid; defaults to ``evaluate``.
    """
    T = problem.duration
    vias = problem.vias
    windows = [via.window(T) for via in vias]
    count = len(vias)
    coarse_evaluate = coarse_evaluate or evaluate
    guess, previous = [], 0.0
    for index, (low, high) in enumerate(windows):
        value = min(max(T * (index + 1) / (count + 1), low, previous), high)
        guess.append(value)
        previous = value
    times = list(guess)
    best = None
    curve_times, curve_values = np.zeros(0), np.zeros(0)
    for sweep in range(MAX_SWEEPS if count > 1 else 1):
        before = None if best is None else best.peak_accel
        for index in range(count):
            low = max([windows[index][0]] + times[:index])
            high = min([windows[index][1]] + times[index + 1 :])
            memo = _Memo(evaluate, times, index)
            coarse_memo = memo if coarse_evaluate is evaluate else _Memo(coarse_evaluate, times, index)
            grid = via_time_grid(low, high, intervals, T)
            values = np.array([coarse_memo(t).peak_accel for t in grid])
            if index == 0:
                curve_times, curve_values = grid, values
            if continuous and np.any(np.isfinite(values)) and high > low:
                chosen_t, chosen = _refine_continuous(memo, coarse_memo, index, grid, values, low, high)
            else:
                position = int(np.argmin(values))
                chosen_t, chosen = grid[position], memo(grid[position])
            if sweep > 0:
                current = memo(times[index])
                if current.peak_accel <= chosen.peak_accel:
                    chosen_t, chosen = times[index], current
            times[index] = float(chosen_t)
            best = chosen
        if before is not None and best.peak_accel >= before * (1.0 - 1e-9):
            break
    return ViaSearchResult(tuple(times), best, np.asarray(curve_times, dtype=float), np.asarray(curve_values, dtype=float))
