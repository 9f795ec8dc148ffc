"""CM-space figures, as in the paper (matplotlib PNG files; they plot what they are given):

- :func:`plot_via_curve`: minimal peak base force over the sampled via times, the chosen
  minimum marked (Figs 6, 7);
- :func:`plot_control_input`: CM acceleration components and magnitude with the bound M (Figs 5, 8);
- :func:`plot_cm_path`: the CM path with start, goal and vias (Fig 8).

:func:`write_cm_figures` writes them for a CM plan and returns the paths written. The drawing
cores (``via_curve_figure``, ``control_input_figure``, ``cm_path_figure``) take arrays, so the
robot figures draw the same plots of a maneuver.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from peakforce_ros.viz.canvas import AXIS_NAMES, figure, legend_outside, pyplot, save


def via_curve_figure(times, forces, chosen_time, chosen_force, path, title) -> Path:
    """Minimal peak force (N) over via time (s), chosen point marked."""
    plt = pyplot()
    times = np.asarray(times, dtype=float)
    forces = np.asarray(forces, dtype=float)
    finite = np.isfinite(forces)
    fig, ax = figure(6.0, 4.0)
    ax.plot(times[finite], forces[finite], "o-", ms=3, label="minimal peak force at this via time")
    if np.any(~finite):
        ax.plot(times[~finite], np.full(np.count_nonzero(~finite), np.nan), "x")
    if chosen_time is not None:
        ax.plot([chosen_time], [chosen_force], "r*", ms=12,
                label=f"chosen: T_via = {chosen_time:.4f} s, F = {chosen_force:.4f} N")
    ax.set_xlabel("via time T_obs (s)")
    ax.set_ylabel("minimal peak base force (N)")
    shown = forces[finite]
    if shown.size and shown.max() > 20 * shown.min() > 0:
        ax.set_yscale("log")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return save(fig, path)


def plot_via_curve(cm_plan, path, curve_times=None, curve_peak_accel=None, title=None) -> Path:
    """Minimal peak force (N) over the first via's time (s), minimum marked. Returns ``path``.

    ``curve_times``/``curve_peak_accel`` (s, m/s^2) default to the plan's own sampled curve.
    """
    times = cm_plan.via_curve_times if curve_times is None else curve_times
    accel = cm_plan.via_curve_peak_accel if curve_peak_accel is None else curve_peak_accel
    chosen = cm_plan.feasible and bool(cm_plan.via_times)
    return via_curve_figure(
        times, cm_plan.mass * np.asarray(accel, dtype=float),
        cm_plan.via_times[0] if chosen else None, cm_plan.peak_force if chosen else None,
        path, title or f"Peak base force over the via time ({cm_plan.method})",
    )


def plot_control_input(cm_plan, path, gravity=None, title=None, executed=None) -> Path:
    """CM acceleration components and ``|a - g|`` (m/s^2) over time (s), with the bound M.

    ``gravity`` (m/s^2, CM coordinates) or None. ``executed``: optional ``(t, a_minus_g)``
    (s, (N, dim) m/s^2) of the executed motion, drawn as its magnitude.
    """
    return control_input_figure(
        cm_plan.times, cm_plan.accelerations, True, cm_plan.peak_accel, cm_plan.via_times, gravity, executed, path,
        title or f"Control input ({cm_plan.method}), peak force {cm_plan.peak_force:.4f} N",
    )


def control_input_figure(times, u, piecewise_constant, bound, via_times, gravity, executed, path, title) -> Path:
    """``u`` (N, dim) m/s^2 over ``times`` (s; N + 1 interval ends when ``piecewise_constant``, else
    N sample times), ``|u - g|``, the bound M (m/s^2) and, optionally, the executed ``|a - g|``."""
    plt = pyplot()
    u = np.asarray(u, dtype=float)
    g = np.zeros(u.shape[1]) if gravity is None else np.asarray(gravity, dtype=float)

    def draw(ax, values, *args, **kwargs):
        if piecewise_constant:
            ax.step(times, np.append(values, values[-1]), *args, where="post", **kwargs)
        else:
            ax.plot(times, values, *args, **kwargs)

    fig, ax = figure(8.0, 4.0, legend_width=2.2)
    for j in range(u.shape[1]):
        draw(ax, u[:, j], label=f"planned a_{AXIS_NAMES[j]}")
    magnitude = np.linalg.norm(u - g[None, :], axis=1)
    draw(ax, magnitude, color="k", lw=2.0, zorder=3, label="planned |a - g|" if gravity is not None else "planned |a|")
    if executed is not None:
        t_exec, a_exec = executed
        ax.plot(t_exec, np.linalg.norm(np.asarray(a_exec), axis=1), color="tab:cyan", ls="--", lw=1.2, zorder=4,
                label=f"executed {'|a - g|' if gravity is not None else '|a|'} (RNEA, 1 kHz)")
    ax.axhline(bound, color="r", ls="--", lw=1.0, zorder=5, label=f"M = {bound:.4f} m/s^2")
    if not np.any(g != 0.0):  # without gravity the components lie within +-M as well
        ax.axhline(-bound, color="r", ls="--", lw=1.0, zorder=5)
    for t in via_times:
        ax.axvline(t, color="grey", ls=":", lw=1)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("CM acceleration (m/s^2)")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    legend_outside(ax)
    return save(fig, path)


def _draw_vias(ax, vias, scale):
    """Vias (ViaConstraint, CM coordinates, first two components): equality as x, at_least as x plus
    an arrow along its direction (the CM must cross that ray)."""
    for index, via in enumerate(vias):
        p = np.asarray(via.position, dtype=float)[:2]
        ax.plot(*p, "rx", ms=10, mew=2, label="via (obstacle top)" if index == 0 else None)
        if via.kind == "at_least" and via.direction is not None:
            d = np.asarray(via.direction, dtype=float)[:2]
            ax.annotate("", xy=p + 0.15 * scale * d, xytext=p,
                        arrowprops=dict(arrowstyle="->", color="r", lw=1.2))


def cm_path_figure(samples, start, goal, vias, reached, path, title, executed=None) -> Path:
    plt = pyplot()
    samples = np.asarray(samples, dtype=float)
    fig, ax = figure(6.0, 4.5)
    ax.plot(samples[:, 0], samples[:, 1], "-", label="planned CM path")
    if executed is not None:
        executed = np.asarray(executed, dtype=float)
        ax.plot(executed[:, 0], executed[:, 1], "--", color="tab:orange", lw=1.0, label="CM of the joint trajectory")
    ax.plot(*np.asarray(start)[:2], "gs", label="start")
    ax.plot(*np.asarray(goal)[:2], "bs", label="goal")
    if vias:
        scale = float(np.ptp(samples[:, :2], axis=0).max()) or 1.0
        _draw_vias(ax, vias, scale)
        reached = np.asarray(reached, dtype=float)
        ax.plot(reached[:, 0], reached[:, 1], "ko", mfc="none", label="CM at the via times")
    ax.set_xlabel("CM x (m)")
    ax.set_ylabel("CM y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return save(fig, path)


def plot_cm_path(cm_plan, problem, path, title=None) -> Path:
    """CM path (m, base frame; x-y plane for 3-D problems) with start, goal and vias."""
    samples, _, _ = cm_plan.sample(np.linspace(0.0, cm_plan.duration, 400))
    reached = cm_plan.sample(np.array(cm_plan.via_times))[0] if problem.vias else None
    return cm_path_figure(
        samples, problem.start, problem.goal, problem.vias, reached, path,
        title or f"CM path ({cm_plan.method}){' (x-y projection)' if problem.dim == 3 else ''}",
    )


def write_cm_figures(cm_plan, problem, directory, prefix="cm", via_curve=None) -> list:
    """Write the CM figures into ``directory`` (created if needed); returns the paths written.

    ``via_curve``: optional ``(times, peak_accel)`` to draw instead of the plan's own curve.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    if not cm_plan.feasible:
        return written
    if problem.vias:
        times, accel = via_curve if via_curve is not None else (None, None)
        written.append(plot_via_curve(cm_plan, directory / f"{prefix}_via_curve.png", times, accel))
    written.append(plot_control_input(cm_plan, directory / f"{prefix}_control_input.png", problem.gravity))
    written.append(plot_cm_path(cm_plan, problem, directory / f"{prefix}_path.png"))
    return written
