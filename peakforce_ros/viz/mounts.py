"""Figures of the physics comparison: one quantity over time per method, one PNG per base mount.

:func:`plot_mount_series` draws what it is given (times in s and values, per method); it simulates
nothing. ``peakforce-compare --figures DIR`` writes one for each mount: the base force from the F/T
sensor on the fixed mount, the base deflection on the compliant mount, the platform acceleration on
the floating mount.
"""

from __future__ import annotations

from pathlib import Path

from peakforce_ros.viz.canvas import figure, legend_outside, save


def plot_mount_series(series: dict, path, ylabel: str, title: str, motion_end: float | None = None) -> Path:
    """``series``: method name -> (t (N,) s, value (N,)); ``motion_end`` (s): a dashed line there."""
    fig, ax = figure(7.0, 3.6, legend_width=1.6)
    for method, (t, values) in series.items():
        ax.plot(t, values, linewidth=1.0, label=method)
    if motion_end is not None:
        ax.axvline(motion_end, color="0.5", linestyle="--", linewidth=0.8, label="end of the motion")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.grid(True, linewidth=0.3)
    legend_outside(ax)
    return save(fig, path)
