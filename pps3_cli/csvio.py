"""CSV reading and writing for the command line, with one-line errors.

Reading: a header row, then numbers. Columns are looked up by name; columns
not asked for are ignored. A missing column, a cell that is not a number
(reported with its line number), NaN or inf, an empty table or an unreadable
file raise :class:`~pps3_pin.errors.InputError`.

Writing: floats in Python's shortest round-trip form (``repr``), so they read
back exactly.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from pps3_pin.errors import InputError

#: Joint-motion columns of the CSV contract (m, m/s, m/s^2): what ``pps3 trajectory`` writes
#: and ``pps3 inverse-dynamics`` reads.
JOINT_COLUMNS = [f"{p}qa{i}" for p in ("", "d", "dd") for i in (1, 2, 3)]


def read_columns(
    path: str | Path, required: Sequence[str], optional: Sequence[str] = ()
) -> tuple[dict[str, np.ndarray], list[int]]:
    """Columns ``required`` (and those of ``optional`` present) as float arrays, plus each row's line number."""
    path = Path(path)
    try:
        with path.open(newline="", encoding="utf-8-sig") as fh:  # a BOM (spreadsheet export) is not a column name
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc)
        raise InputError(f"cannot read '{path}': {reason}") from None
    except csv.Error as exc:
        raise InputError(f"'{path}' is not a valid CSV file: {exc}") from None
    if not rows:
        raise InputError(f"'{path}' is empty (expected a header row with {', '.join(required)})")
    header = [h.strip() for h in rows[0]]
    for name in set(header):
        if name and header.count(name) > 1:
            raise InputError(f"'{path}': column '{name}' appears {header.count(name)} times in the header")
    missing = [c for c in required if c not in header]
    if missing:
        raise InputError(f"'{path}': missing column '{missing[0]}' (header: {','.join(header)})")
    wanted = list(required) + [c for c in optional if c in header]
    index = {c: header.index(c) for c in wanted}
    data = {c: [] for c in wanted}
    lines: list[int] = []
    for lineno, row in enumerate(rows[1:], start=2):
        if not row or all(not cell.strip() for cell in row):
            continue
        if len(row) != len(header):
            raise InputError(f"'{path}' line {lineno} has {len(row)} cells, the header has {len(header)}")
        for c, j in index.items():
            cell = row[j].strip()
            try:
                if "_" in cell:  # Python's float() would read 1_0 as 10
                    raise ValueError
                value = float(cell)
            except ValueError:
                raise InputError(f"'{path}' line {lineno}: column '{c}' is not a number: {cell!r}") from None
            if not math.isfinite(value):
                raise InputError(f"'{path}' line {lineno}: column '{c}' is {cell} (must be finite)")
            data[c].append(value)
        lines.append(lineno)
    if not lines:
        raise InputError(f"'{path}' has a header but no data rows")
    return {c: np.array(v) for c, v in data.items()}, lines


def stack(columns: Mapping[str, np.ndarray], names: Sequence[str]) -> np.ndarray:
    """Columns ``names`` side by side, (n, len(names))."""
    return np.stack([columns[n] for n in names], axis=-1)


def write_columns(path: str | Path, columns: Mapping[str, np.ndarray]) -> None:
    """Write equal-length columns with a header row; floats round-trip exactly."""
    names = list(columns)
    arrays = [np.asarray(columns[n], dtype=float).ravel() for n in names]
    lines = [",".join(names)]
    lines.extend(",".join(repr(float(v)) for v in row) for row in zip(*arrays))
    try:
        Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")
    except OSError as exc:
        raise InputError(f"cannot write '{path}': {exc.strerror or exc}") from None
