"""Run the project's planner and every peer on the maneuvers, measure them alike, tabulate.

Every method gets the same start, goal, duration and gravity; its samples (at the planner's
output rate) are measured by :func:`peakforce_ros.compare.yardstick.measure`. The peers do not
know about the boxes (except ``toppra (own path)``, which re-times the planner's own joint path),
so "collision-free" says whether a user of that peer would have hit the box. TOPP-RA's solution
is turned into a joint trajectory both ways toppra offers (cubic spline, constant acceleration
per stage) and the one the arm executes with the lower peak is kept (the kinder choice for the
peer; ``MethodResult.info["parametrizer"]`` says which).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from peakforce_ros.compare.maneuvers import Maneuver
from peakforce_ros.compare.min_jerk import min_jerk_trajectory
from peakforce_ros.compare.ruckig_peer import ruckig_trajectory
from peakforce_ros.compare.toppra_peer import joint_path_from_samples, toppra_trajectories
from peakforce_ros.compare.trajectory import PeerTrajectory
from peakforce_ros.compare.yardstick import YARDSTICK_RATE_HZ, Measurement, measure
from peakforce_ros.robot import ManeuverOptions, plan_maneuver

OURS = "peakforce"
#: Rows of the table, in order (the planner first).
METHODS = (OURS, "min-jerk", "ruckig", "ruckig (phase)", "toppra", "toppra (own path)")


#: TOPP-RA stages on the planner's own path: its force-relevant part (the CM motion) can be
#: concentrated in a short stretch of the joint arc length (null-space motion elsewhere), and
#: 200 uniform stages gave TOPP-RA a bound 9 % above the planner's peak on panda_box, 500 gave 3 %.
OWN_PATH_GRIDPOINTS = 500


#: Relative difference in peak force below which two methods count as tied in the verdicts.
TIE_TOLERANCE = 1e-3


@dataclass
class MethodResult:
    """One row: ``method`` on ``maneuver`` (with ``boxes`` obstacle boxes); ``measurement`` is None
    when the method failed (``error``)."""

    maneuver: str
    method: str
    measurement: Measurement | None
    planning_time_s: float
    error: str | None = None
    info: dict | None = None
    boxes: int = 0
    trajectory: PeerTrajectory | None = None


def _ours(maneuver: Maneuver, options: ManeuverOptions):
    started = time.perf_counter()
    result = plan_maneuver(maneuver.robot, maneuver.q_start, maneuver.q_goal, maneuver.duration,
                           boxes=maneuver.boxes, options=options)
    elapsed = time.perf_counter() - started
    samples = result.trajectory
    trajectory = PeerTrajectory(np.asarray(samples.t), np.asarray(samples.positions),
                                np.asarray(samples.velocities), np.asarray(samples.accelerations), elapsed,
                                info={"planner_peak_base_force": float(result.peak_base_force)})
    return trajectory


def run_maneuver(maneuver: Maneuver, options: ManeuverOptions | None = None, methods=METHODS,
                 rate_hz: float = YARDSTICK_RATE_HZ, progress=None) -> list[MethodResult]:
    """Plan ``maneuver`` with every method in ``methods``, measure each; one :class:`MethodResult` each.

    ``options`` are the planner's (default: the maneuver's; their ``gravity`` is replaced by the
    maneuver's); peers sample at the planner's ``output_rate_hz``. A method that raises gets a row with its error message.
    ``progress`` (optional) is called with the method name before each method runs.
    """
    if options is None:
        options = maneuver.options
    options = _with_gravity(options, maneuver.gravity)
    rate = options.output_rate_hz
    robot, q0, q1, T = maneuver.robot, maneuver.q_start, maneuver.q_goal, maneuver.duration
    ours_trajectory = None
    ours_error = None
    results = []
    for method in methods:
        if progress is not None:
            progress(method)
        try:
            if method == OURS:
                try:
                    trajectory = ours_trajectory = _ours(maneuver, options)
                except Exception as exc:
                    ours_error = f"{type(exc).__name__}: {exc}"
                    raise
            elif method == "min-jerk":
                trajectory = min_jerk_trajectory(robot, q0, q1, T, sample_rate_hz=rate)
            elif method == "ruckig":
                trajectory = ruckig_trajectory(robot, q0, q1, T, sample_rate_hz=rate, synchronization="time")
            elif method == "ruckig (phase)":
                trajectory = ruckig_trajectory(robot, q0, q1, T, sample_rate_hz=rate, synchronization="phase")
            elif method == "toppra":
                trajectory = toppra_trajectories(robot, q0, q1, T, gravity=maneuver.gravity, sample_rate_hz=rate)
            elif method == "toppra (own path)":
                if ours_trajectory is None:
                    raise RuntimeError(f"no planner path to re-time ({ours_error or 'planner not run'})")
                started = time.perf_counter()
                path = joint_path_from_samples(ours_trajectory.positions)
                trajectory = toppra_trajectories(robot, q0, q1, T, path=path, gravity=maneuver.gravity,
                                                 sample_rate_hz=rate, gridpoints=OWN_PATH_GRIDPOINTS)
                for candidate in trajectory.values():
                    candidate.planning_time_s = time.perf_counter() - started
            else:
                raise ValueError(f"unknown method {method!r}; known: {', '.join(METHODS)}")
            if isinstance(trajectory, dict):
                # TOPP-RA: the output parametrisation the arm executes with the lower peak.
                measured = {name: measure(robot, candidate, q0, q1, maneuver.gravity, maneuver.boxes, 0.0, rate_hz)
                            for name, candidate in trajectory.items()}
                best = min(measured, key=lambda name: measured[name].peak_base_force)
                trajectory, measurement = trajectory[best], measured[best]
            else:
                measurement = measure(robot, trajectory, q0, q1, maneuver.gravity, maneuver.boxes, 0.0, rate_hz)
            results.append(MethodResult(maneuver.name, method, measurement, trajectory.planning_time_s,
                                        info=trajectory.info, boxes=len(maneuver.boxes), trajectory=trajectory))
        except Exception as exc:  # a failed method is a row of the table, not the end of the run
            results.append(MethodResult(maneuver.name, method, None, float("nan"), f"{type(exc).__name__}: {exc}",
                                        boxes=len(maneuver.boxes)))
    return results


def _with_gravity(options: ManeuverOptions, gravity) -> ManeuverOptions:
    return replace(options, gravity=tuple(float(g) for g in gravity))


def ours_over_peer(results: list[MethodResult]) -> dict:
    """``{(maneuver, peer): peak_ours / peak_peer}`` for every pair measured on the same maneuver."""
    ratios = {}
    ours = {r.maneuver: r for r in results if r.method == OURS and r.measurement is not None}
    for r in results:
        if r.method == OURS or r.measurement is None or r.maneuver not in ours:
            continue
        ratios[(r.maneuver, r.method)] = ours[r.maneuver].measurement.peak_base_force / r.measurement.peak_base_force
    return ratios


def target_verdicts(results: list[MethodResult], min_jerk_margin: float = 0.25) -> list[str]:
    """The issue's targets per maneuver, one line each.

    ``lowest``: ours has the lowest peak among the methods whose motion is collision-free (a peer
    that hits a box is not an alternative; it is named). A peer that failed (no motion, e.g.
    TOPP-RA's search on its force bound not matching the duration with gravity near the arm's
    weight) is named with its error: the verdict does not cover it. ``min-jerk``: on maneuvers without
    boxes, ours at least ``min_jerk_margin`` below min-jerk.
    """
    lines = []
    for maneuver in dict.fromkeys(r.maneuver for r in results):
        rows = [r for r in results if r.maneuver == maneuver]
        ours = next((r for r in rows if r.method == OURS), None)
        if ours is None or ours.measurement is None:
            lines.append(f"{maneuver}: no plan from {OURS} ({ours.error if ours else 'not run'})")
            continue
        peak = ours.measurement.peak_base_force
        free = [r for r in rows if r.method != OURS and r.measurement is not None and r.measurement.collision_free]
        colliding = [r.method for r in rows if r.method != OURS and r.measurement is not None
                     and not r.measurement.collision_free]
        lower = [r for r in free if r.measurement.peak_base_force < peak * (1.0 - TIE_TOLERANCE)]
        tied = [r for r in free if r not in lower and r.measurement.peak_base_force < peak]
        failed = [r for r in rows if r.method != OURS and r.measurement is None]
        if lower:
            text = f"{maneuver}: NOT lowest, below ours ({peak:.4g} N): " + ", ".join(
                f"{r.method} {r.measurement.peak_base_force:.4g} N" for r in lower)
        elif tied:
            text = f"{maneuver}: tied, not strictly lowest: " + ", ".join(
                f"{r.method} {r.measurement.peak_base_force:.6g} N vs ours {peak:.6g} N "
                f"({(1.0 - r.measurement.peak_base_force / peak) * 100:.2f} % lower, within the "
                f"{TIE_TOLERANCE * 100:g} % tie tolerance)" for r in tied)
        else:
            text = f"{maneuver}: lowest" + (" of the methods that gave a motion" if failed else "")
        if colliding:
            text += f" (colliding, not counted: {', '.join(colliding)})"
        if failed:
            text += "; FAILED, not compared: " + "; ".join(f"{r.method} ({r.error})" for r in failed)
        if not ours.measurement.collision_free:
            text += f"; OURS COLLIDES at t = {ours.measurement.first_collision_time:.3f} s"
        mj = next((r for r in rows if r.method == "min-jerk" and r.measurement is not None), None)
        if mj is not None and ours.boxes == 0:
            below = 1.0 - peak / mj.measurement.peak_base_force
            text += f"; {below * 100.0:.1f} % below min-jerk ({'meets' if below >= min_jerk_margin else 'MISSES'} " \
                    f"the {min_jerk_margin * 100:.0f} % target)"
        lines.append(text)
    return lines


def format_table(results: list[MethodResult], markdown: bool = False) -> str:
    """The comparison as a text (or Markdown) table, one row per maneuver and method."""
    ratios = ours_over_peer(results)
    header = ["maneuver", "method", "peak |F_base| (N)", "ours/peer", "at samples (N)", "collision-free",
              "max |qd|/limit", "duration (s)", "planning (s)"]
    rows = []
    for r in results:
        if r.measurement is None:
            rows.append([r.maneuver, r.method, "failed", "", "", "", "", "", ""])
            continue
        m = r.measurement
        ratio = ratios.get((r.maneuver, r.method))
        rows.append([
            r.maneuver,
            r.method,
            f"{m.peak_base_force:.4g}",
            "" if ratio is None else f"{ratio:.3f}",
            f"{m.peak_at_samples:.4g}",
            "yes" if m.collision_free else f"no (t={m.first_collision_time:.3f} s)",
            "" if np.isnan(m.speed_over_limit) else f"{m.speed_over_limit:.2f}",
            f"{m.duration:.4f}",
            f"{r.planning_time_s:.4f}",
        ])
    return render_table(header, rows, markdown)


def render_table(header, rows, markdown: bool = False) -> str:
    """Rows of cells (strings) under ``header`` as a Markdown table or as aligned text."""
    if markdown:
        def cells(row):
            return "| " + " | ".join(str(cell).replace("|", "\\|") for cell in row) + " |"

        lines = [cells(header), "|" + "|".join("---" for _ in header) + "|"]
        lines += [cells(row) for row in rows]
        return "\n".join(lines)
    widths = [max(len(str(row[i])) for row in rows + [header]) for i in range(len(header))]
    fmt = "  ".join("{:<%d}" % w for w in widths)
    lines = [fmt.format(*header), fmt.format(*["-" * w for w in widths])]
    lines += [fmt.format(*row) for row in rows]
    return "\n".join(lines)
