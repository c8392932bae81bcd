"""Notices and progress lines on stderr, in words a person knows.

Nothing is printed before the command has checked its input, flags and output
paths (so that a bad input gives exactly one error line): notices (e.g. a bare
stiffness in N/m) are queued by :func:`notice` and shown with the first progress
line, or at the end of a successful run (:func:`flush`). Progress of a step that
may last more than a couple of seconds is :func:`step` (a line when it starts), :func:`stage` (a
line only once it has lasted :data:`HEARTBEAT_S` s)
and :class:`Fraction` (``forward simulation, Pinocchio plant: 40 %``, at most one
line every :data:`EVERY_S` seconds, after the first :data:`EVERY_S`). Once a command has
printed a progress line, a watcher thread repeats the last one with the time it has been running
(``... (still running, 15 s)``) whenever :data:`HEARTBEAT_S` seconds pass without a line, so that
no long step is silent (a report section computing for a minute, a slow engine build).
"""

from __future__ import annotations

import sys
import threading
import time

from closed_loop.io import cli

EVERY_S = 2.0
#: the longest silence, s, once a command has printed a progress line
HEARTBEAT_S = 5.0
_pending: list[str] = []
_command = ["pps3"]
_lock = threading.Lock()


class _Heartbeat:
    """The last progress line, when it was first and last printed, and the thread that repeats it."""

    def __init__(self) -> None:
        self.text, self.since, self.last = "", 0.0, 0.0
        self.stopped = threading.Event()
        self.thread: threading.Thread | None = None

    def staged(self, text: str | None) -> None:
        """``text`` is repeated once :data:`HEARTBEAT_S` s pass without a line, without being printed now."""
        now = time.monotonic()
        self.text, self.since, self.last = text or "", now, now
        if self.thread is None and not self.stopped.is_set():
            self.thread = threading.Thread(target=self._watch, name="pps3 progress", daemon=True)
            self.thread.start()

    def printed(self, text: str, repeat: bool) -> None:
        now = time.monotonic()
        if not repeat:
            self.text, self.since = text, now
        self.last = now
        if self.thread is None and not repeat and not self.stopped.is_set():
            self.thread = threading.Thread(target=self._watch, name="pps3 progress", daemon=True)
            self.thread.start()

    def _watch(self) -> None:
        while not self.stopped.wait(min(0.25, HEARTBEAT_S / 4)):
            now = time.monotonic()
            if self.text and now - self.last >= HEARTBEAT_S:
                _print(f"{self.text} (still running, {now - self.since:.0f} s)", repeat=True)

    def stop(self) -> None:
        self.stopped.set()
        if self.thread is not None and self.thread is not threading.current_thread():
            self.thread.join(timeout=1.0)


_heartbeat = [_Heartbeat()]


def begin(command: str) -> None:
    """Start a command: forget earlier notices, prefix lines with ``pps3 COMMAND:``."""
    _pending.clear()
    _command[0] = f"pps3 {command}"
    _heartbeat[0].stop()
    _heartbeat[0] = _Heartbeat()


def notice(text: str) -> None:
    if text and text not in _pending:
        _pending.append(text)


def flush() -> None:
    """Print the queued notices (once)."""
    for text in _pending:
        _print(text, beat=False)
    _pending.clear()


def end() -> None:
    """The command succeeded: print the queued notices, stop repeating the last progress line."""
    _heartbeat[0].stop()
    flush()


def discard() -> None:
    """The command failed: forget the notices, stop repeating the last progress line."""
    _heartbeat[0].stop()
    _pending.clear()


def _print(text: str, repeat: bool = False, beat: bool = True) -> None:
    """One line on stderr; ``beat``: a progress line, repeated while nothing else is printed."""
    with _lock:
        try:
            print(f"{_command[0]}: {text}", file=sys.stderr, flush=True)
        except (OSError, ValueError, AttributeError):  # stderr gone: nothing to tell
            pass
        if beat:
            _heartbeat[0].printed(text, repeat)


def step(text: str) -> None:
    """One progress line (``pps3 reproduce: Figure 11, the stiffness sweep ...``)."""
    flush()
    _print(text)


def stage(text: str | None) -> None:
    """A step that prints nothing until it has lasted :data:`HEARTBEAT_S` s, then ``text (still running, 5 s)``
    every :data:`HEARTBEAT_S` s (a one-piece MuJoCo run): a short run, or one that fails at once, says nothing
    more than its result. None: nothing to repeat (a viewer serving until Ctrl-C)."""
    with _lock:
        _heartbeat[0].staged(text)


class Fraction(cli.Fraction):
    """``label: 40 %`` progress lines on stderr (:func:`step`) for ``total`` units, told ``update(n)``."""

    def __init__(self, label: str, total: int, every_s: float = EVERY_S):
        super().__init__(step, label, total, every_s)
