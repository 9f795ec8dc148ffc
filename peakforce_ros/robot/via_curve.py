"""The paper's via-time curve of a robot maneuver (Figs 6, 7): minimal peak base force over the
time of one via, the others held at their chosen times.

The planner's own curve (``ManeuverResult.via_curve_times`` / ``via_curve_peak_force``) is the
one its via search sampled, on the coarse grid for the exact method; :func:`maneuver_via_curve`
re-solves the CM problem of a result on a finer grid, for figures.
"""

from __future__ import annotations

import numpy as np

from peakforce_ros.cm_planner import CMProblem, PlannerOptions, via_time_curve

#: Sampled via times of the robot's via curve (interior points of the via's window).
VIA_CURVE_SAMPLES = 39


def maneuver_via_curve(result, robot, options=None, samples=VIA_CURVE_SAMPLES):
    """The paper's curve for a robot maneuver: ``(times, peak_force, index)`` with the minimal peak
    base force (N) when via ``index`` (the one with the widest free window; the others held at
    their chosen times) is placed at each of ``times`` (s, output time), or None without vias.

    Re-solves the CM problem of ``result.cm_plan`` (same method and resolution) ``samples`` times.
    ``options`` (ManeuverOptions) supplies gravity and jerk limit (default: none).
    """
    plan = result.cm_plan
    vias = tuple(result.cm_vias or ())
    if not vias or not plan.feasible:
        return None
    gravity = np.zeros(3) if options is None else np.asarray(options.gravity, dtype=float)
    gravity_cm = np.asarray(robot.cm_basis, dtype=float).T @ gravity if np.any(gravity != 0.0) else None
    chosen = [float(t) for t in plan.via_times]
    windows = []
    for k, via in enumerate(vias):
        low, high = via.window(plan.duration)
        if k > 0:
            low = max(low, chosen[k - 1])
        if k + 1 < len(vias):
            high = min(high, chosen[k + 1])
        windows.append((low, high))
    index = int(np.argmax([high - low for low, high in windows]))
    low, high = windows[index]
    if not high - low > 1e-9:
        return None
    order = [index] + [k for k in range(len(vias)) if k != index]
    problem = CMProblem(
        start=plan.positions[0], goal=plan.positions[-1], duration=plan.duration,
        vias=tuple(vias[k] for k in order), mass=plan.mass, gravity=gravity_cm,
        jerk_limit=None if options is None else options.jerk_limit,
    )
    planner_options = PlannerOptions(method=plan.method, circle_segments=plan.circle_segments or 5,
                                     time_steps=plan.time_steps or None, discretisation=plan.discretisation)
    plan_times = np.linspace(low, high, samples + 2)[1:-1]
    accel = via_time_curve(problem, planner_options, plan_times, [chosen[k] for k in order[1:]])
    output_offset = float(result.via_times[index]) - chosen[index]
    return plan_times + output_offset, plan.mass * accel, index
