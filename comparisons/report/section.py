"""What a report section builder returns, and Markdown helpers for writing one.

A section builder is a function ``(out_dir: Path, params: Params) -> str | Section``
(see :mod:`comparisons.report.reproduce`). Returning a plain string is enough; a
:class:`Section` also contributes entries to ``summary.json`` and lists the files it
wrote, so that the run can check they exist.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class Section:
    """Markdown text (starting with a level-2 heading, ``##``), summary entries and files written."""

    markdown: str
    summary: dict[str, Any] = field(default_factory=dict)
    files: tuple[Path, ...] = ()


def md_table(header: Sequence[str], rows: Sequence[Sequence[Any]], align: str | None = None) -> str:
    """A Markdown table; ``align`` is one character per column, ``l`` or ``r`` (default: first
    column left, the others right)."""
    align = align or "l" + "r" * (len(header) - 1)
    rule = ["---:" if a == "r" else ":---" for a in align]
    lines = ["| " + " | ".join(str(h) for h in header) + " |", "| " + " | ".join(rule) + " |"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def fmt(x: float, digits: int = 4) -> str:
    """A number for a table: fixed notation for moderate magnitudes, scientific otherwise."""
    x = float(x)
    if x == 0.0:
        return "0"
    if 1e-3 <= abs(x) < 1e5:
        return f"{x:.{digits}g}"
    return f"{x:.{digits - 1}e}"
