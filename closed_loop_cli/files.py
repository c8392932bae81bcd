"""Input and output files of ``closed-loop``: CSV tables of numbers, outputs written atomically.

Every problem is a :class:`CliError` with a one-line message naming the file, line and column.
An output is first written to a temporary file in its own folder, then moved over the target
with ``os.replace`` (atomic on POSIX), and an existing target is replaced only with ``--force``.
"""

from __future__ import annotations

import csv
import math
import os
import tempfile
from pathlib import Path

import numpy as np


class CliError(Exception):
    """Bad input to the command line: printed as one line, exit status 2."""


def check_output(path: str | Path, force: bool) -> Path:
    """``path`` as an output: its folder must exist, and the file may exist only with ``force``."""
    path = Path(path)
    if path.is_dir():
        raise CliError(f"output '{path}' is a folder")
    if not path.parent.is_dir():
        raise CliError(f"output folder '{path.parent}' does not exist")
    if path.exists() and not force:
        raise CliError(f"output '{path}' exists (use --force to overwrite it)")
    return path


def write_atomically(path: Path, text: str) -> None:
    """Write ``text`` to a temporary file beside ``path``, then move it over ``path``."""
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
            f.write(text)
        os.replace(tmp, path)
    except OSError as exc:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        raise CliError(f"cannot write '{path}': {exc.strerror or exc}") from None
    except BaseException:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        raise


def read_table(path: str | Path, required: list[str]) -> dict[str, np.ndarray]:
    """The columns ``required`` (and any other) of a CSV file with a header row, as float arrays."""
    path = Path(path)
    try:
        with path.open(encoding="utf-8", newline="") as f:
            rows = list(csv.reader(f))
    except OSError as exc:
        raise CliError(f"cannot read '{path}': {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise CliError(f"'{path}' is not UTF-8 text (is it a CSV file?)") from None
    except csv.Error as exc:
        raise CliError(f"'{path}' is not valid CSV: {exc}") from None
    if not rows or not any(cell.strip() for cell in rows[0]):
        raise CliError(f"'{path}' is empty (a header row of column names is needed)")
    header = [c.strip() for c in rows[0]]
    for name in header:
        if header.count(name) > 1:
            raise CliError(f"'{path}': column '{name}' appears twice")
    missing = [c for c in required if c not in header]
    if missing:
        raise CliError(f"'{path}': missing column '{missing[0]}' (needed: {', '.join(required)})")
    data = []
    for line, row in enumerate(rows[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise CliError(f"'{path}' line {line}: {len(row)} values for {len(header)} columns")
        values = []
        for name, cell in zip(header, row):
            try:
                x = float(cell)
            except ValueError:
                raise CliError(f"'{path}' line {line}, column '{name}': not a number: {cell.strip()!r}") from None
            if not math.isfinite(x):
                raise CliError(f"'{path}' line {line}, column '{name}': not a finite number: {cell.strip()!r}")
            values.append(x)
        data.append(values)
    if not data:
        raise CliError(f"'{path}' has no data rows")
    table = np.array(data)
    return {name: table[:, k] for k, name in enumerate(header)}


def table_text(columns: dict[str, np.ndarray]) -> str:
    """CSV text (header, then one row per sample, floats with round-trip precision)."""
    names = list(columns)
    matrix = np.column_stack([columns[n] for n in names])
    lines = [",".join(names)] + [",".join(repr(float(x)) for x in row) for row in matrix]
    return "\n".join(lines) + "\n"
