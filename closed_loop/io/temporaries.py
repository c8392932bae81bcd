"""Temporary files and folders beside an output: named to fit, registered, never cut in two by a signal.

Every temporary path an atomic writer creates (:mod:`closed_loop.io.atomic`,
:mod:`closed_loop.io.folder`) is registered here until it is renamed into place or removed, so
that a command ending on SIGINT or SIGTERM removes what is left (:func:`remove_temporaries`,
called by :class:`closed_loop.io.cli.CommandLine`). Its hidden name ``.NAME.XXXXXXXX.part`` is
cut (by bytes) so that it fits the file system's name limit, NAME_MAX, beside a destination name
of any valid length. :func:`signals_held` defers SIGINT and SIGTERM over a rename and its
bookkeeping.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

#: the random part tempfile adds to a name
_RANDOM_CHARS = 8
#: temporary files and folders of this process not yet renamed into place or removed
_TEMPORARIES: set[Path] = set()


def hidden_prefix(name: str, suffix: str, folder: str | os.PathLike) -> str:
    """``.NAME.``, with NAME cut so that ``.NAME.`` + 8 random characters + ``suffix`` fits NAME_MAX bytes."""
    try:
        limit = os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        limit = 255
    room = max(limit - 2 - _RANDOM_CHARS - len(os.fsencode(suffix)), 1)
    raw = os.fsencode(name)
    return f".{os.fsdecode(raw[:room]) if len(raw) > room else name}."


#: how deep :func:`signals_held` blocks are nested now, and the signals that arrived inside them
_held = [0]
_pending: list[int] = []


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """SIGINT and SIGTERM wait until the block ends (a rename and its bookkeeping are not cut in two).

    A handler that honours it (:func:`closed_loop.io.cli.signals_caught`) asks :func:`holding` and, while
    a block runs, leaves the signal to :func:`hold`; the outermost block sends it again when it ends. (A
    thread mask would not do: another thread of the process may take the signal.)
    """
    _held[0] += 1
    try:
        yield
    finally:
        _held[0] -= 1
        if _held[0] == 0 and _pending:
            signum = _pending.pop(0)
            _pending.clear()
            os.kill(os.getpid(), signum)


def holding() -> bool:
    """True inside a :func:`signals_held` block."""
    return _held[0] > 0


def hold(signum: int) -> None:
    """Deliver ``signum`` again when the outermost :func:`signals_held` block ends."""
    _pending.append(signum)


def register_temporary(path: Path) -> Path:
    _TEMPORARIES.add(path)
    return path


def forget_temporary(path: Path) -> None:
    _TEMPORARIES.discard(path)


def remove_temporaries() -> None:
    """Remove every temporary file and folder of this process still registered (a command that ended on a
    signal); the outputs themselves are not touched."""
    for path in list(_TEMPORARIES):
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            with contextlib.suppress(OSError):
                path.unlink()
        _TEMPORARIES.discard(path)


def mkstemp_beside(dest: Path, suffix: str) -> tuple[int, Path]:
    """A registered temporary file (fd, path) in ``dest``'s folder, hidden, named after ``dest``."""
    with signals_held():
        fd, name = tempfile.mkstemp(dir=dest.parent, prefix=hidden_prefix(dest.name, suffix, dest.parent),
                                    suffix=suffix)
        return fd, register_temporary(Path(name))


def mkdtemp_beside(dest: Path, suffix: str) -> Path:
    """A registered temporary folder in ``dest``'s folder, hidden, named after ``dest``."""
    with signals_held():
        prefix = hidden_prefix(dest.name, suffix, dest.parent)
        return register_temporary(Path(tempfile.mkdtemp(dir=dest.parent, prefix=prefix + suffix.lstrip("."))))


def registered() -> frozenset[Path]:
    """The temporary paths registered now (empty between commands)."""
    return frozenset(_TEMPORARIES)
