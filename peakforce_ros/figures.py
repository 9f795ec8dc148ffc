"""Figures (matplotlib, Agg backend, files only).

CM-space figures, as in the paper:

- :func:`plot_via_curve`: minimal peak base force over the sampled via times, the chosen
  minimum marked (Figs 6, 7);
- :func:`plot_control_input`: CM acceleration components and magnitude with the bound M (Figs 5, 8);
- :func:`plot_cm_path`: the CM path with start, goal and vias (Fig 8).

:func:`write_cm_figures` writes all three and returns the paths.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_via_curve(cm_plan, path, curve_times=None, curve_peak_accel=None, title=None) -> Path:
    """Minimal peak force (N) over the first via's time (s), minimum marked. Returns ``path``.

    ``curve_times``/``curve_peak_accel`` (s, m/s^2) default to the plan's own sampled curve.
    """
    plt = _pyplot()
    times = np.asarray(cm_plan.via_curve_times if curve_times is None else curve_times, dtype=float)
    accel = np.asarray(cm_plan.via_curve_peak_accel if curve_peak_accel is None else curve_peak_accel, dtype=float)
    finite = np.isfinite(accel)
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    ax.plot(times[finite], cm_plan.mass * accel[finite], "o-", ms=3, label="minimal peak force at this via time")
    if cm_plan.feasible and cm_plan.via_times:
        ax.plot(
            [cm_plan.via_times[0]], [cm_plan.peak_force], "r*", ms=12,
            label=f"chosen: T_via = {cm_plan.via_times[0]:.4f} s, F = {cm_plan.peak_force:.4f} N",
        )
    ax.set_xlabel("via time T_obs (s)")
    ax.set_ylabel("minimal peak base force (N)")
    finite_force = cm_plan.mass * accel[finite]
    if finite_force.size and finite_force.max() > 20 * finite_force.min() > 0:
        ax.set_yscale("log")
    ax.set_title(title or f"Peak base force over the via time ({cm_plan.method})")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def plot_control_input(cm_plan, path, gravity=None, title=None) -> Path:
    """CM acceleration components and ``|a - g|`` (m/s^2) over time (s), with the bound M."""
    plt = _pyplot()
    u = cm_plan.accelerations
    times = cm_plan.times
    g = np.zeros(u.shape[1]) if gravity is None else np.asarray(gravity, dtype=float)
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    labels = "xyz"
    for j in range(u.shape[1]):
        ax.step(times, np.append(u[:, j], u[-1, j]), where="post", label=f"a_{labels[j]}")
    magnitude = np.linalg.norm(u - g[None, :], axis=1)
    ax.step(times, np.append(magnitude, magnitude[-1]), where="post", color="k", lw=2.0, zorder=3,
            label="|a - g|" if gravity is not None else "|a|")
    ax.axhline(cm_plan.peak_accel, color="r", ls="--", lw=1.0, zorder=4, label=f"M = {cm_plan.peak_accel:.4f} m/s^2")
    ax.axhline(-cm_plan.peak_accel, color="r", ls="--", lw=1.0, zorder=4)
    for t in cm_plan.via_times:
        ax.axvline(t, color="grey", ls=":", lw=1)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("CM acceleration (m/s^2)")
    ax.set_title(title or f"Control input ({cm_plan.method}), peak force {cm_plan.peak_force:.4f} N")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def plot_cm_path(cm_plan, problem, path, title=None) -> Path:
    """CM path (m, base frame; x-y plane for 3-D problems) with start, goal and vias."""
    plt = _pyplot()
    samples = np.linspace(0.0, cm_plan.duration, 400)
    c, _, _ = cm_plan.sample(samples)
    fig, ax = plt.subplots(figsize=(6.0, 4.5))
    ax.plot(c[:, 0], c[:, 1], "-", label="CM path")
    ax.plot(*problem.start[:2], "gs", label="start")
    ax.plot(*problem.goal[:2], "bs", label="goal")
    if problem.vias:
        vias = np.array([via.position[:2] for via in problem.vias])
        ax.plot(vias[:, 0], vias[:, 1], "rx", ms=10, mew=2, label="via (obstacle top)")
        reached, _, _ = cm_plan.sample(np.array(cm_plan.via_times))
        ax.plot(reached[:, 0], reached[:, 1], "ko", mfc="none", label="CM at via times")
    ax.set_xlabel("CM x (m)")
    ax.set_ylabel("CM y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(title or f"CM path ({cm_plan.method}){' (x-y projection)' if problem.dim == 3 else ''}")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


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
