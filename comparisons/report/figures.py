"""Small matplotlib helpers for the reproduction report (Agg back end, PNG files).

Every figure is drawn on the non-interactive Agg canvas, so no display is needed,
and written as a PNG at :data:`DPI`. Colours of the three legs are fixed so that a
leg keeps its colour from figure to figure.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # before pyplot: no display, PNG only

import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

DPI = 110
#: colour of leg / joint i (index 0..2)
LEG_COLOURS = ("tab:blue", "tab:orange", "tab:green")
#: colour of the paper's reported values
PAPER_COLOUR = "tab:red"


def new_figure(nrows: int = 1, ncols: int = 1, title: str = "", size: tuple[float, float] | None = None,
               sharex: bool = True):
    """A figure and its axes array (always 2-D), with a suptitle."""
    size = size or (6.4 * ncols if ncols > 1 else 8.0, 2.6 * nrows + 0.8)
    fig, axes = plt.subplots(nrows, ncols, figsize=size, sharex=sharex, squeeze=False)
    if title:
        fig.suptitle(title, fontsize=11)
    return fig, axes


def finish(fig: Figure, path: Path) -> Path:
    """Lay out, write ``path`` (PNG) and free the figure."""
    for ax in fig.axes:
        if ax.yaxis.get_label_position() == "left":  # not on twin axes: one grid per panel
            ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI, format="png")
    plt.close(fig)
    return path


def label(ax, xlabel: str | None = None, ylabel: str | None = None, legend: bool = True, **legend_kw) -> None:
    """Axis labels (with units) and a legend if the axes hold labelled artists."""
    if xlabel:
        ax.set_xlabel(xlabel)
    if ylabel:
        ax.set_ylabel(ylabel)
    if legend and ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8, **legend_kw)


def legend_outside(ax, **kw) -> None:
    """A legend to the right of ``ax``, clear of the curves."""
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, **kw)


def legend_above(ax, ncol: int, **kw) -> None:
    """A one-row legend above ``ax`` (for the top panel of a stack sharing the same lines)."""
    ax.legend(fontsize=8, loc="lower center", bbox_to_anchor=(0.5, 1.01), ncol=ncol, borderaxespad=0.0, **kw)


def markdown_image(path: Path, caption: str) -> str:
    """Markdown that shows ``path`` (relative to the report) with a caption."""
    return f"![{caption}]({path.name})\n\n*{caption}*\n"
