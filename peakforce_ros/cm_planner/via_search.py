"""Search over the via times.

Grid mode (paper, lp): the via time on a grid of ``intervals`` equal intervals of its window,
the best grid point wins (the paper's outer loop).

Continuous mode (exact): for each via,

1. a coarse grid, solved on a coarse time grid (cheap; the paper's remark that a cheap pass
   locates T_obs), giving M and dM/dt (from the duals) at every grid time;
2. the best grid time and the sign of dM/dt give a bracket, refined by a safeguarded secant
   search for dM/dt = 0 on the coarse time grid;
3. the same safeguarded secant search at the full resolution, started from the coarse answer,
   until the via time moves by less than ``VIA_TIME_RELATIVE_TOLERANCE * T``.

``evaluate(via_times) -> FixedViaSolution`` (with ``gradient`` in continuous mode) is any
fixed-via-time method. Several vias are improved one at a time (coordinate descent) inside the
window left by their neighbours, so they stay in order.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# The full-resolution search stops when the via time moves less than this fraction of T.
VIA_TIME_RELATIVE_TOLERANCE = 1e-5
# The coarse search stops at this fraction of T.
COARSE_RELATIVE_TOLERANCE = 1e-3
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


def _secant_search(memo, index, low, high, start, tolerance, curvature=None):
    """Find dM/dt = 0 in ``[low, high]`` from ``start``: secant steps kept inside a shrinking bracket.

    Returns the curvature estimate (s^-2 * m/s^2) of the last secant for the next stage.
    """
    a, b = low, high
    points = []  # (t, g)
    t = start
    for _ in range(MAX_SECANT_STEPS):
        solution = memo(t)
        g = _gradient(solution, index)
        if g is None:  # infeasible here: step back toward the best point seen
            best_t, _ = memo.best()
            if best_t < t:
                b = t
            else:
                a = t
            t = 0.5 * (a + b)
            continue
        if g > 0:
            b = min(b, t)
        elif g < 0:
            a = max(a, t)
        else:
            break
        points.append((t, g))
        if len(points) >= 2 and points[-1][0] != points[-2][0]:
            (t1, g1), (t2, g2) = points[-2], points[-1]
            slope = (g2 - g1) / (t2 - t1)
            if slope > 0:
                curvature = slope
        if curvature is not None and curvature > 0:
            candidate = t - g / curvature
        else:
            candidate = 0.5 * (a + b)
        if not (a < candidate < b):
            candidate = 0.5 * (a + b)
        if abs(candidate - t) < tolerance or b - a < tolerance:
            if abs(candidate - t) >= 0.5 * tolerance:
                memo(candidate)
            break
        t = candidate
    return curvature


def _refine_continuous(memo, coarse_memo, index, grid, values, low, high, T):
    """Coarse secant then fine secant around the best grid time; returns the best fine time."""
    position = int(np.argmin(values))
    left = grid[position - 1] if position > 0 else low
    right = grid[position + 1] if position + 1 < grid.size else high
    g = _gradient(coarse_memo(grid[position]), index)
    if g is not None and g > 0:
        right = grid[position]
    elif g is not None and g < 0:
        left = grid[position]
    start = grid[position]
    curvature = None
    if coarse_memo is not memo:
        curvature = _secant_search(coarse_memo, index, left, right, start, COARSE_RELATIVE_TOLERANCE * T)
        start, _ = coarse_memo.best()
    # the fine optimum lies near the coarse one; allow the whole neighbourhood of the grid point
    fine_left = grid[position - 1] if position > 0 else low
    fine_right = grid[position + 1] if position + 1 < grid.size else high
    _secant_search(memo, index, fine_left, fine_right, start, VIA_TIME_RELATIVE_TOLERANCE * T, curvature)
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
                chosen_t, chosen = _refine_continuous(memo, coarse_memo, index, grid, values, low, high, T)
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
