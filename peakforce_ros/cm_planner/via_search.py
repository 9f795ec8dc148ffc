"""Search over the via times: a grid, then (continuous mode) a bounded 1-D search per via.

``evaluate(via_times) -> FixedViaSolution`` is any fixed-via-time method. With several vias the
times are improved one via at a time (coordinate descent) inside the window left by its
neighbours, so the vias stay in order.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize_scalar

# Bounded 1-D search stops when the via-time bracket is narrower than this fraction of T.
VIA_TIME_RELATIVE_TOLERANCE = 1e-5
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


def search_via_times(problem, evaluate, intervals: int, continuous: bool) -> ViaSearchResult:
    """Minimise M over the via times. ``continuous`` adds a bounded Brent search after the grid."""
    T = problem.duration
    vias = problem.vias
    windows = [via.window(T) for via in vias]
    count = len(vias)
    # first guess: evenly spaced, clipped into each window, kept in order
    guess = []
    previous = 0.0
    for index, (low, high) in enumerate(windows):
        value = min(max(T * (index + 1) / (count + 1), low, previous), high)
        guess.append(value)
        previous = value
    times = list(guess)
    best = None
    curve_times, curve_values = np.zeros(0), np.zeros(0)
    cache = {}

    def value_at(index, t):
        trial = list(times)
        trial[index] = float(t)
        key = tuple(trial)
        if key not in cache:
            cache[key] = evaluate(key)
        return cache[key]

    for sweep in range(MAX_SWEEPS if count > 1 else 1):
        before = None if best is None else best.peak_accel
        for index in range(count):
            low = max([windows[index][0]] + times[:index])
            high = min([windows[index][1]] + times[index + 1 :])
            grid = via_time_grid(low, high, intervals, T)
            solutions = [value_at(index, t) for t in grid]
            values = np.array([s.peak_accel for s in solutions])
            if index == 0:
                curve_times, curve_values = grid, values
            position = int(np.argmin(values))
            chosen_t, chosen = grid[position], solutions[position]
            if continuous and np.isfinite(values[position]) and high > low:
                left = grid[position - 1] if position > 0 else low
                right = grid[position + 1] if position + 1 < grid.size else high
                if right > left:
                    finite_cap = 10.0 * float(np.max(values[np.isfinite(values)]))

                    def objective(t, index=index):
                        peak = value_at(index, t).peak_accel
                        return peak if np.isfinite(peak) else finite_cap

                    found = minimize_scalar(
                        objective,
                        bounds=(left, right),
                        method="bounded",
                        options={"xatol": VIA_TIME_RELATIVE_TOLERANCE * T},
                    )
                    candidate = value_at(index, found.x)
                    if candidate.peak_accel < chosen.peak_accel:
                        chosen_t, chosen = float(found.x), candidate
            if sweep > 0:
                current = value_at(index, times[index])
                if current.peak_accel <= chosen.peak_accel:
                    chosen_t, chosen = times[index], current
            times[index] = float(chosen_t)
            best = chosen
        if before is not None and best.peak_accel >= before * (1.0 - 1e-9):
            break
    return ViaSearchResult(tuple(times), best, np.asarray(curve_times, dtype=float), np.asarray(curve_values, dtype=float))
