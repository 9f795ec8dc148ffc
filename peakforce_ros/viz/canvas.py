"""Figure mechanics shared by every figure module: matplotlib on the Agg backend (PNG files only,
never a display), fixed margins, legends outside the axes, saving at one resolution."""

from __future__ import annotations

from pathlib import Path

#: Resolution of the PNG files (dots per inch); 6 x 4 inch figures -> 600 x 400 pixels.
DPI = 100
#: Names of the base-frame axes, for labels.
AXIS_NAMES = "xyz"


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def figure(width, height, rows=1, legend_width=0.0, sharex=False):
    """A figure with fixed margins (inches): room for axis labels, a title and, with
    ``legend_width`` > 0, a legend right of the axes. (No layout engine: it would draw twice.)"""
    plt = pyplot()
    fig, axes = plt.subplots(rows, 1, figsize=(width, height), sharex=sharex)
    fig.subplots_adjust(left=0.85 / width, right=1.0 - (0.2 + legend_width) / width,
                        bottom=0.6 / height, top=1.0 - 0.45 / height, hspace=0.1 if sharex else 0.35)
    return fig, axes


def legend_outside(ax, fontsize=7):
    """Legend to the right of the axes, so it never hides a curve."""
    ax.legend(fontsize=fontsize, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)


def save(fig, path) -> Path:
    plt = pyplot()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return Path(path)
