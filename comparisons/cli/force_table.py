"""A force table read once and then streamed: memory flat in the number of rows (``pps3 simulate``).

:class:`StreamedForces` reads ``t, tau1, tau2, tau3`` (s, N) from a CSV file or standard input chunk by
chunk (:class:`closed_loop.io.csvstream.CsvReader`: exact line numbers), checks every row (finite values,
strictly increasing times) and spools the numbers to an anonymous temporary file (removed by the system
however the process ends) as float64 rows; in memory only one time in :data:`BLOCK_ROWS` stays, to find
rows by time. The simulation then asks for the piecewise-linear force

* at times (:meth:`StreamedForces.__call__`, the Python RK4 loop): served from a window of
  :data:`WINDOW_ROWS` rows, moved forward as the run advances;
* as a table covering a piece of the run (:meth:`StreamedForces.window`, the closed form's C loop in pieces).

A window holds every row from the one before its first time to the one after its last, so the
interpolation is bitwise that of :class:`pps3_pin.engines.simulation.PiecewiseLinear` on the whole table
(the same two rows bracket each time, the same slope between them). :meth:`StreamedForces.whole` gives
that whole table for an integrator that needs it at once (MuJoCo's replay, which holds its states anyway).
"""

from __future__ import annotations

import bisect
import tempfile
from collections.abc import Sequence

import numpy as np

from closed_loop.io.csvstream import CsvReader
from pps3_pin.engines.simulation import PiecewiseLinear
from pps3_pin.errors import InputError

#: rows between two times kept in memory to find a row by time
BLOCK_ROWS = 4096
#: rows and characters read at a time (the reader's defaults, 65536 rows, would be a table of their own)
READ_ROWS = 4096
READ_CHARS = 1 << 18
#: rows of the window that serves :meth:`StreamedForces.__call__`
WINDOW_ROWS = 4096


class StreamedForces:
    """The force table of ``path`` (``-``: standard input) with columns ``"t"`` then ``names`` (see the module
    docstring). ``t0``, ``t1``: its first and last times, s; ``rows``: its length."""

    def __init__(self, path: str, names: Sequence[str]):
        self.shown = f"'{path}'"
        self.width = 1 + len(names)
        self._spool = tempfile.TemporaryFile()  # noqa: SIM115 (closed by close(); unlinked at once by the system)
        self._marks: list[float] = []  # the time of every BLOCK_ROWS-th row
        try:
            self.rows = self._read(path, names)
        except BaseException:
            self.close()
            raise
        self._window: PiecewiseLinear | None = None
        self._window_rows = (0, 0)

    def _read(self, path: str, names: Sequence[str]) -> int:
        rows, previous = 0, None
        with CsvReader(path, ["t", *names], chunk_rows=READ_ROWS, block_chars=READ_CHARS) as reader:
            for chunk in reader:
                data = chunk.data[:, : self.width]
                if not data.shape[0]:
                    continue
                bad = ~np.isfinite(data).all(axis=1)
                if bad.any():
                    line = chunk.lines[int(np.argmax(bad))]
                    raise InputError(f"{self.shown} line {line}: a value is not a finite number")
                t = data[:, 0]
                joined = t if previous is None else np.concatenate([[previous], t])
                back = np.flatnonzero(~(np.diff(joined) > 0.0))
                if back.size:
                    i = int(back[0]) + (0 if previous is None else -1) + 1
                    before = float(joined[back[0]])
                    raise InputError(f"{self.shown} line {chunk.lines[i]}: t = {float(t[i])!r} s does not increase "
                                     f"(previous {before!r})")
                first_mark = -(-rows // BLOCK_ROWS) * BLOCK_ROWS  # the first multiple of BLOCK_ROWS >= rows
                self._marks += t[first_mark - rows :: BLOCK_ROWS].tolist()
                np.ascontiguousarray(data, dtype="<f8").tofile(self._spool)
                rows += data.shape[0]
                previous = float(t[-1])
        if rows == 0:
            raise InputError(f"{self.shown} has a header but no data rows")
        if rows < 2:
            raise InputError(f"{self.shown} needs at least 2 rows (a start and an end time), got {rows}")
        self._spool.flush()
        self.t0 = float(self._rows(0, 1)[0, 0])
        self.t1 = float(self._rows(rows - 1, rows)[0, 0])
        return rows

    def _rows(self, start: int, stop: int) -> np.ndarray:
        """Rows ``start..stop-1`` of the table, (k, width)."""
        self._spool.seek(start * 8 * self.width)
        return np.fromfile(self._spool, dtype="<f8", count=(stop - start) * self.width).reshape(-1, self.width)

    def row_at(self, t: float) -> int:
        """The last row whose time is at most ``t`` (0 before the first one)."""
        block = max(bisect.bisect_right(self._marks, t) - 1, 0)
        start = block * BLOCK_ROWS
        times = self._rows(start, min(start + BLOCK_ROWS, self.rows))[:, 0]
        return max(start + int(np.searchsorted(times, t, side="right")) - 1, 0)

    def _table(self, start: int, stop: int) -> PiecewiseLinear:
        data = self._rows(start, stop)
        return PiecewiseLinear(data[:, 0], data[:, 1:])

    def window(self, ta: float, tb: float) -> PiecewiseLinear:
        """The rows that bracket every time of ``[ta, tb]`` s (and one more on each side), as a table whose
        interpolation there is bitwise the whole table's."""
        start = max(self.row_at(ta) - 1, 0)
        stop = min(self.row_at(tb) + 3, self.rows)
        return self._table(start, max(stop, start + 2))

    def whole(self) -> PiecewiseLinear:
        """The whole table at once (memory grows with it)."""
        return self._table(0, self.rows)

    def _covers(self, t: np.ndarray) -> bool:
        start, stop = self._window_rows
        w = self._window
        return w is not None and (start == 0 or bool(t.min() >= w.t[0])) and (
            stop == self.rows or bool(t.max() < w.t[-1]))

    def __call__(self, t):
        """The forces (width - 1,) at a time ``t`` s, or (k, width - 1) at times (k,)."""
        s = np.asarray(t, dtype=float)
        if not self._covers(s):
            start = max(self.row_at(float(s.min())) - 1, 0)
            stop = min(max(self.row_at(float(s.max())) + 3, start + WINDOW_ROWS), self.rows)
            self._window, self._window_rows = self._table(start, max(stop, start + 2)), (start, stop)
        return self._window(t)

    def close(self) -> None:
        self._spool.close()

    def __enter__(self) -> StreamedForces:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
