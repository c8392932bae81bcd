"""Small matplotlib helpers for the reproduction report (Agg back end, PNG and SVG files).

Every figure is drawn on the non-interactive Agg canvas, so no display is needed,
and :func:`finish` writes it twice: a PNG at :data:`DPI` (what ``report.md`` shows) and
the same figure as SVG beside it (same name, ``.svg``; vector, for print and zoom). The
SVG carries no date and fixed element ids, so a rerun writes the same bytes.
:func:`figure_files` lists a section's files with the SVG of each figure, for
``summary.json``. Colours of the three legs are fixed so that a leg keeps its colour
from figure to figure.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # before pyplot: no display, PNG and SVG only

import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

DPI = 110
#: colour of leg / joint i (index 0..2)
LEG_COLOURS = ("tab:blue", "tab:orange", "tab:green")
#: colour of the paper's reported values
PAPER_COLOUR = "tab:red"
SVG_SALT = "pps3-pin"


def new_figure(nrows: int = 1, ncols: int = 1, title: str = "", size: tuple[float, float] | None = None,
               sharex: bool = True):
    """A figure and its axes array (always 2-D), with a suptitle."""
    size = size or (6.4 * ncols if ncols > 1 else 8.0, 2.6 * nrows + 0.8)
    fig, axes = plt.subplots(nrows, ncols, figsize=size, sharex=sharex, squeeze=False)
    if title:
        fig.suptitle(title, fontsize=11)
    return fig, axes


def svg_path(path: Path) -> Path:
    """The SVG written beside the PNG figure ``path``."""
    return Path(path).with_suffix(".svg")


def finish(fig: Figure, path: Path) -> Path:
    """Lay out, write ``path`` (PNG) and :func:`svg_path` (SVG), free the figure; returns ``path``."""
    for ax in fig.axes:
        if ax.yaxis.get_label_position() == "left":  # not on twin axes: one grid per panel
            ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI, format="png")
    with plt.rc_context({"svg.hashsalt": SVG_SALT}):  # SVG element ids from a fixed salt, no date: byte-equal reruns
        fig.savefig(svg_path(path), format="svg", metadata={"Date": None})
    plt.close(fig)
    return path


def figure_files(files: Iterable[Path]) -> list[Path]:
    """``files`` with the SVG twin (written by :func:`finish`) after each PNG that has one."""
    out: list[Path] = []
    for f in map(Path, files):
        out.append(f)
        if f.suffix == ".png" and svg_path(f).is_file():
            out.append(svg_path(f))
    return out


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
    """Markdown that shows ``path`` (relative to the report) with a caption and a link to its SVG."""
    return f"![{caption}]({path.name})\n\n*{caption}* ([SVG]({svg_path(path).name}))\n"
