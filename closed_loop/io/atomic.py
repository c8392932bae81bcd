"""Output files that are never seen half written, alone or as a set.

A file output is written to a temporary file in the destination's own folder
(same file system), flushed and ``fsync``-ed, then renamed onto the destination:
a process killed at any moment leaves the previous file or the new one at the
path, never a partial one (at worst a hidden ``.NAME.*.part`` file beside it, and
none when the command ends on SIGINT or SIGTERM: every temporary file is
registered and :func:`remove_temporaries` removes what is left). The hidden name
is shortened when needed so that it fits the file system's name limit (NAME_MAX)
beside a destination name of any valid length. The no-overwrite check is made
twice: up front (:func:`check_output`, so that a bad path fails before any work)
and again at the rename, which without ``force`` is a hard link that fails if the
path appeared meanwhile.

Outputs that belong together (a URDF and its sidecar) go through
:func:`open_outputs` / :func:`write_texts`: every temporary file is written first,
then all are renamed, and a failed rename puts back the files already renamed, so
the set appears whole or not at all.

``-`` means standard output. Existing character devices and pipes
(``/dev/stdout``, ``/dev/null``, a FIFO) are streams: written in place, no
``force`` needed. A dangling symbolic link is refused (writing through it would
create its target somewhere else); a link to a file is followed. An output that is
the same file as one of the command's inputs is refused (:func:`check_output`'s
``inputs``), and inputs a library parses by name (models, parameter files) must be
regular files (:func:`check_input`: a FIFO would block the parser or be read twice).
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import IO

from closed_loop.io.errors import CliIOError, describe
from closed_loop.io.temporaries import (
    forget_temporary,
    hidden_prefix,
    mkstemp_beside,
    register_temporary,
    signals_held,
)

STDIO = "-"


def is_stdio(path: str | os.PathLike | None) -> bool:
    return path is not None and os.fspath(path) == STDIO


def _is_stream(path: Path) -> bool:
    try:
        mode = path.stat().st_mode
    except OSError:
        return False
    return stat.S_ISCHR(mode) or stat.S_ISFIFO(mode)


def _same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    try:
        return os.path.samefile(a, b)
    except (OSError, ValueError):
        return False


def check_input(path: str | os.PathLike, flag: str) -> Path:
    """``path`` if it is an existing regular file (a link to one is followed), else a one-line :class:`CliIOError`:
    missing, a folder, a FIFO or a device (a library that parses a file by name could block on it)."""
    path = Path(path)
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        what = "is a dangling symbolic link" if path.is_symlink() else "does not exist"
        raise CliIOError(f"{flag} file '{path}' {what}") from None
    except OSError as exc:
        raise CliIOError(f"cannot read {flag} file '{path}': {describe(exc)}") from None
    if stat.S_ISDIR(mode):
        raise CliIOError(f"{flag} file '{path}' is a folder")
    if not stat.S_ISREG(mode):
        kind = "a FIFO (named pipe)" if stat.S_ISFIFO(mode) else "not a regular file"
        raise CliIOError(f"{flag} file '{path}' is {kind}; give a regular file (save the stream to a file first)")
    return path


def check_output(path: str | os.PathLike, force: bool, flag: str = "output",
                 inputs: Sequence[tuple[str, str | os.PathLike | None]] = ()) -> Path:
    """``path`` if a file may be written there, else a :class:`CliIOError` (one line).

    Refused: a folder, an existing file without ``force``, a dangling symbolic link, a missing or
    read-only parent folder, the same file as one of ``inputs`` ((flag, path) pairs, ``None`` and ``-``
    skipped; even with ``force``: the command would replace what it reads). ``-`` and streams pass.
    """
    path = Path(path)
    if is_stdio(path) or _is_stream(path):
        return path
    for what, source in inputs:
        if source is not None and not is_stdio(source) and _same_file(path, source):
            raise CliIOError(f"{flag} '{path}' is the {what} file itself; write the output to another file")
    if path.is_symlink() and not path.exists():
        raise CliIOError(f"{flag} '{path}' is a dangling symbolic link (to '{os.readlink(path)}'); refusing to create its target")
    if path.is_dir():
        raise CliIOError(f"{flag} path '{path}' is a directory")
    if path.exists() and not force:
        raise CliIOError(f"{flag} file '{path}' exists; pass --force to overwrite it")
    parent = path.resolve().parent
    if not parent.is_dir():
        what = "is not a folder" if parent.exists() else "does not exist"
        raise CliIOError(f"{flag} folder '{path.parent}' {what}")
    try:  # a real probe (permission bits do not stop root; a read-only mount does)
        with signals_held():
            fd, probe = mkstemp_beside(parent / path.name, ".probe")
            os.close(fd)
            probe.unlink()
            forget_temporary(probe)
    except OSError as exc:
        raise CliIOError(f"cannot write '{path}': {describe(exc)} (folder '{path.parent}')") from None
    return path


def umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _fsync_dir(folder: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _appeared(dest: Path) -> CliIOError:
    return CliIOError(f"output file '{dest}' appeared while this command ran; pass --force to overwrite it")


def commit(tmp: Path, dest: Path, force: bool) -> None:
    """Rename the complete ``tmp`` onto ``dest``; without ``force`` only if ``dest`` still does not exist."""
    with signals_held():
        try:
            if force:
                os.replace(tmp, dest)
            else:
                try:
                    os.link(tmp, dest)  # atomic "create if absent"
                except FileExistsError:
                    raise _appeared(dest) from None
                except OSError as exc:
                    if exc.errno not in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EMLINK, errno.EXDEV):
                        raise
                    if dest.exists():  # no hard links here: the best check left
                        raise _appeared(dest) from None
                    os.replace(tmp, dest)
        finally:
            with contextlib.suppress(OSError):
                tmp.unlink()  # after a link (the new name holds the file) or a failure
            forget_temporary(tmp)
        _fsync_dir(dest.parent)


def _keep_aside(dest: Path) -> Path | None:
    """A registered hidden hard link to the file at ``dest`` (to put it back), None when there is none."""
    if not dest.exists():
        return None
    for _ in range(100):
        name = dest.parent / f"{hidden_prefix(dest.name, '.keep', dest.parent)}{os.urandom(4).hex()}.keep"
        try:
            os.link(dest, name)
        except FileExistsError:
            continue
        return register_temporary(name)
    raise FileExistsError(errno.EEXIST, "no free temporary name", os.fspath(dest))


def commit_all(pairs: Sequence[tuple[Path, Path]], force: bool) -> None:
    """Rename every complete ``tmp`` onto its ``dest`` (see :func:`commit`); when one rename fails, the
    destinations already renamed get their previous file back (or are removed if they had none)."""
    done: list[tuple[Path, Path | None]] = []
    with signals_held():
        try:
            for tmp, dest in pairs:
                kept = _keep_aside(dest) if force else None
                try:
                    commit(tmp, dest, force)
                except BaseException:
                    _drop(kept)
                    raise
                done.append((dest, kept))
        except BaseException:
            for dest, kept in reversed(done):
                with contextlib.suppress(OSError):
                    if kept is None:
                        dest.unlink()
                    else:
                        os.replace(kept, dest)
                if kept is not None:
                    forget_temporary(kept)
            for tmp, _ in pairs:
                _drop(tmp)
            raise
        for _, kept in done:
            _drop(kept)


def _drop(path: Path | None) -> None:
    """Remove a registered temporary file (if any)."""
    if path is not None:
        with contextlib.suppress(OSError):
            path.unlink()
        forget_temporary(path)


class _Pending:
    """The temporary file of one destination, open for writing."""

    def __init__(self, path: Path, shown: str):
        self.dest, self.shown = Path(os.path.realpath(path)), shown  # a link to a file: write its target
        with signals_held():  # the descriptor, its file object and the registered name come as one
            try:
                fd, self.tmp = mkstemp_beside(self.dest, ".part")
            except OSError as exc:
                raise CliIOError(f"cannot write '{shown}': {describe(exc)}") from None
            try:
                os.fchmod(fd, 0o666 & ~umask())
                self.fh = os.fdopen(fd, "w", encoding="utf-8", newline="\n")
            except BaseException:
                os.close(fd)
                self.discard()
                raise

    def finish(self) -> None:
        self.fh.flush()
        os.fsync(self.fh.fileno())
        self.fh.close()

    def discard(self) -> None:
        with contextlib.suppress(OSError):
            if hasattr(self, "fh"):
                self.fh.close()
        with contextlib.suppress(OSError):
            self.tmp.unlink()
        forget_temporary(self.tmp)

    def owns(self, exc: OSError) -> bool:
        """Whether ``exc`` is about this output (not about an input read inside the block)."""
        return exc.filename is None or os.fspath(exc.filename) in (os.fspath(self.tmp), os.fspath(self.dest))


@contextlib.contextmanager
def open_outputs(paths: Sequence[tuple[str | os.PathLike, str]], force: bool = False,
                 inputs: Sequence[tuple[str, str | os.PathLike | None]] = ()) -> Iterator[list[IO[str]]]:
    """Text files (UTF-8, ``\\n`` line ends) to write a set of regular files through, ``paths`` being
    (path, flag) pairs; renamed into place together when the block succeeds (see the module docstring),
    none of them when it fails. Streams and ``-`` are refused: a set is files."""
    checked = [(check_output(p, force, flag, inputs), flag) for p, flag in paths]
    for p, flag in checked:
        if is_stdio(p) or _is_stream(p):
            raise CliIOError(f"{flag} '{p}' is a stream; this output is a set of files, give file names")
    with _files([p for p, _ in checked], force) as handles:
        yield handles


@contextlib.contextmanager
def _files(paths: Sequence[Path], force: bool) -> Iterator[list[IO[str]]]:
    pending: list[_Pending] = []
    try:
        for p in paths:
            pending.append(_Pending(p, os.fspath(p)))
        yield [w.fh for w in pending]
        for w in pending:
            w.finish()
        commit_all([(w.tmp, w.dest) for w in pending], force)
    except OSError as exc:
        for w in pending:
            w.discard()
        owner = next((w for w in pending if w.owns(exc)), None)
        if owner is None:
            raise
        raise CliIOError(f"cannot write '{owner.shown}': {describe(exc)}") from None
    except BaseException:
        for w in pending:
            w.discard()
        raise


class _StandardOutput:
    """Text written straight to standard output's descriptor, all of it or an :class:`OSError`.

    Python's own buffered stdout can drop the rest of a large write that a closing reader cut short
    (the write returns a partial count and the remainder is lost without an error, so ``| head``
    would end with status 0); ``os.write`` in a loop sees the closed pipe as :class:`BrokenPipeError`.
    """

    def __init__(self, stream: IO[str]):
        self.stream = stream
        self.fd = stream.fileno()
        self.encoding = getattr(stream, "encoding", None) or "utf-8"

    def write(self, text: str) -> int:
        data = memoryview(text.encode(self.encoding, errors="backslashreplace"))
        while data:
            data = data[os.write(self.fd, data):]
        return len(text)

    def flush(self) -> None:
        pass

    def fileno(self) -> int:
        return self.fd


@contextlib.contextmanager
def open_output(path: str | os.PathLike, force: bool = False, flag: str = "output",
                inputs: Sequence[tuple[str, str | os.PathLike | None]] = ()) -> Iterator[IO[str]]:
    """A text file (UTF-8, ``\\n`` line ends) to write ``path`` through, renamed into place on success.

    On an exception inside the block the temporary file is removed and the
    previous file (if any) is left untouched. :class:`OSError` (no space,
    read-only file system, ...) becomes a one-line :class:`CliIOError`.
    """
    path = check_output(path, force, flag, inputs)
    shown = os.fspath(path)
    if is_stdio(path):
        if sys.stdout is None:
            raise CliIOError("cannot write to standard output: it is closed")
        try:
            sys.stdout.flush()  # what was printed before comes first
            try:
                out: IO[str] = _StandardOutput(sys.stdout)  # type: ignore[assignment]
            except (AttributeError, OSError, ValueError):  # no descriptor (a stream captured in memory)
                out = sys.stdout
            yield out
            sys.stdout.flush()
        except BrokenPipeError:
            raise  # the reader stopped reading (``| head``): the caller decides, usually quietly
        except OSError as exc:
            if exc.filename is not None:
                raise  # about another file (an input read inside the block)
            raise CliIOError(f"cannot write to standard output: {describe(exc)}") from None
        return
    if _is_stream(path):
        try:
            with open(path, "w", encoding="utf-8", newline="\n") as fh:
                yield fh
        except OSError as exc:
            if exc.filename is not None and os.fspath(exc.filename) != shown:
                raise
            raise CliIOError(f"cannot write '{shown}': {describe(exc)}") from None
        return
    with _files([path], force) as (fh,):
        yield fh


def write_text(path: str | os.PathLike, text: str, force: bool = False, flag: str = "output") -> None:
    """Write ``text`` to ``path`` (``-`` = standard output) atomically, see :func:`open_output`."""
    with open_output(path, force, flag) as fh:
        fh.write(text)


def write_texts(files: Sequence[tuple[str | os.PathLike, str, str]], force: bool = False) -> None:
    """Write a set of files, (path, text, flag) triples, that appear together or not at all (:func:`open_outputs`)."""
    with open_outputs([(p, flag) for p, _, flag in files], force) as handles:
        for fh, (_, text, _) in zip(handles, files):
            fh.write(text)
