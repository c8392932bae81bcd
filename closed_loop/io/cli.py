"""What every command line of the project shares: the error policy, signals, the standard streams.

:class:`CommandLine` runs one command of a command line (e.g. ``closed-loop``) under one
policy, so that every command line of the project keeps the same contract:

* bad input (an exception of one of the command line's ``bad_input`` classes: flags, files,
  models, parameters) prints exactly one line ``NAME COMMAND: error: ...`` on stderr and exits
  with status 2 (:data:`EXIT_BAD_INPUT`); a bad flag is one line too (:class:`OneLineParser`);
* SIGINT (Ctrl-C) and SIGTERM (``kill``, ``timeout``, schedulers) are caught from the first
  statement of ``main`` on: one line ``NAME COMMAND: interrupted``, exit 128 + the signal number
  (130, 143), temporary files removed (:func:`closed_loop.io.temporaries.remove_temporaries`), the
  previous outputs untouched; later signals are ignored while the command cleans up;
* closed standard streams: a closed stderr is replaced by ``/dev/null`` (the error line goes
  nowhere, never to stdout); a closed stdout is refused before any work (one line, exit 2); a
  closed stdin only when the command reads ``-`` (:mod:`closed_loop.io.csvstream`); the
  closed descriptors are filled with ``/dev/null`` so that no file the command opens lands on
  0, 1 or 2;
* no output is one of the run's inputs or another of its outputs (:func:`closed_loop.io.roles.check_files`,
  on the files each command declares), checked before the command does any work;
* a reader of standard output that stops early (``| head``) ends the command quietly with
  status 141 (:data:`EXIT_BROKEN_PIPE`, as SIGPIPE would);
* no library warning, floating-point warning or log record reaches the user; with ``quiet``
  even C and C++ writes to file descriptor 2 are silenced while the command runs (a parser's
  warnings), and progress lines go to the real stderr through ``args.tell``.

The module imports nothing heavy (no numpy at import), so ``--help`` stays fast.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import signal
import sys
import threading
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

from closed_loop.io.errors import CliIOError, describe
from closed_loop.io.roles import check_files
from closed_loop.io.temporaries import hold, holding, remove_temporaries, signals_held

EXIT_BAD_INPUT = 2
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE
#: the signals a command ends on with one line; the exit status is 128 + the signal number
CAUGHT_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived; :attr:`status` is the exit status (128 + the signal number)."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum, self.status = signum, 128 + signum


class VersionAction(argparse.Action):
    """``--version``: print ``PROG (DISTRIBUTION) VERSION`` and exit 0; the version is looked up only then.

    ``distribution``: the installed distribution's name, or ``package``: a top-level package, whose
    distribution is then looked up (:func:`importlib.metadata.packages_distributions`)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 distribution: str = "", package: str = "", help: str = "show the version and exit"):
        super().__init__(option_strings, dest, nargs=0, default=default, help=help)
        self.distribution, self.package = distribution, package

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        distribution = self.distribution
        if not distribution:
            from importlib.metadata import packages_distributions

            distribution = packages_distributions()[self.package][0]
        print(f"{parser.prog} ({distribution}) {version(distribution)}", file=sys.stdout)
        parser.exit()


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr and exit with status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def version(distribution: str) -> str:
    """The installed version of ``distribution`` (``0+unknown`` from a source tree that is not installed)."""
    from importlib.metadata import PackageNotFoundError  # 70 ms: only when asked
    from importlib.metadata import version as dist_version

    try:
        return dist_version(distribution)
    except PackageNotFoundError:
        return "0+unknown"


def stdout_lost() -> None:
    """Standard output cannot be written (a closed pipe, a full device): point it at /dev/null so that
    Python does not complain again when it flushes at exit."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)


#: how long a signal that arrives while a module is being imported waits before it is delivered again, s
DEFER_S = 0.02


def _importing() -> bool:
    """True while a module is being imported (numpy turns an exception inside its C import into an ImportError)."""
    return any(getattr(getattr(m, "__spec__", None), "_initializing", False) for m in list(sys.modules.values()))


@contextlib.contextmanager
def signals_caught() -> Iterator[None]:
    """SIGINT and SIGTERM raise :class:`Interrupted` inside the block (the first one; the next ones are
    ignored, so that cleaning up is not cut short); the previous handlers come back after it. A signal
    that arrives while a module is being imported is delivered again :data:`DEFER_S` later, once the
    import is over."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame) -> None:
        if holding():  # inside a rename: sent again when it is over
            hold(signum)
            return
        if _importing():  # an exception inside a module's import would come out as an ImportError: later
            timer = threading.Timer(DEFER_S, os.kill, (os.getpid(), signum))
            timer.daemon = True
            timer.start()
            return
        for s in CAUGHT_SIGNALS:
            signal.signal(s, signal.SIG_IGN)
        raise Interrupted(signum)

    previous = {s: signal.signal(s, handler) for s in CAUGHT_SIGNALS}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def _is_open(fd: int) -> bool:
    try:
        os.fstat(fd)
    except OSError:
        return False
    return True


def mend_standard_streams() -> frozenset[str]:
    """Fill closed descriptors 0, 1, 2 with /dev/null; a closed stderr becomes a /dev/null writer (never
    stdout: ``print(file=None)`` would write there). The names of the closed ones (``stdin``...)."""
    closed = set()
    for fd, name, flags in ((0, "stdin", os.O_RDONLY), (1, "stdout", os.O_WRONLY), (2, "stderr", os.O_WRONLY)):
        if _is_open(fd):
            continue
        closed.add(name)
        with contextlib.suppress(OSError):
            devnull = os.open(os.devnull, flags)
            if devnull != fd:
                os.dup2(devnull, fd)
                os.close(devnull)
    if "stderr" in closed or sys.stderr is None:
        sys.stderr = open(2, "w", encoding="utf-8", errors="backslashreplace", closefd=False)  # noqa: SIM115
    if "stdin" in closed:
        sys.stdin = None  # read by a command only through '-', which then says it is closed
    return frozenset(closed)


def _say(line: str) -> None:
    """One line on stderr; nothing when stderr cannot be written either."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        sys.stderr.write(line + "\n")
        sys.stderr.flush()


#: the descriptor of the real standard error while fd 2 is silenced (:func:`_quiet_fd2`)
_REAL_STDERR: list[int] = []


def real_stderr_fd() -> int:
    """The file descriptor of the real standard error: 2, or the saved one while a quiet command runs."""
    return _REAL_STDERR[-1] if _REAL_STDERR else 2


@contextlib.contextmanager
def _quiet_fd2(prefix: str) -> Iterator[Callable[[str], None]]:
    """File descriptor 2 (C and C++ writes included) to /dev/null; yield a writer of ``PREFIX: text`` lines
    to the real stderr."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        sys.stderr.flush()
    with signals_held():  # descriptors juggled whole: a signal never leaves fd 2 pointing at /dev/null
        saved = os.dup(2)
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 2)

    def tell(text: str) -> None:
        with contextlib.suppress(OSError):
            os.write(saved, f"{prefix}: {text}\n".encode())

    _REAL_STDERR.append(saved)
    try:
        yield tell
    finally:
        _REAL_STDERR.pop()
        with signals_held():
            with contextlib.suppress(OSError, ValueError, AttributeError):
                sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            os.close(devnull)


@dataclass(frozen=True)
class CommandLine:
    """One command line's policy (see the module docstring).

    name:
        The program name, the first word of every line (e.g. ``closed-loop``).
    parser:
        Builds the argument parser; the sub-command is ``args.command``, its body ``args._run(args) -> int``.
    bad_input:
        Exception classes whose message is the one error line (status 2).
    quiet:
        Silence file descriptor 2 while the command runs (progress through ``args.tell``).
    heartbeat_s:
        The longest silence of a command once it named what it is doing (``args.stage(text)``), s; a
        :class:`Heartbeat` line fills it (None: no heartbeat).
    memory_hint:
        Words after "out of memory" (what to ask for instead).
    on_start, on_error, on_end:
        Called with the command's name before it runs; on any failure; after it ended, in every case.
    """

    name: str
    parser: Callable[[], argparse.ArgumentParser]
    bad_input: tuple[type[BaseException], ...]
    quiet: bool = False
    heartbeat_s: float | None = None
    memory_hint: str = ""
    on_start: Callable[[str], None] = lambda command: None
    on_error: Callable[[], None] = lambda: None
    on_end: Callable[[], None] = lambda: None

    def main(self, argv: Sequence[str] | None = None) -> int:
        """Parse ``argv`` and run the command; the exit status."""
        prefix = self.name
        with signals_caught():
            try:
                closed = mend_standard_streams()
                logging.getLogger().addHandler(logging.NullHandler())  # no log record reaches stderr
                try:
                    args = self.parser().parse_args(argv)
                except SystemExit as exc:  # --help, --version (0), or a bad flag (2, already one line)
                    return exc.code if isinstance(exc.code, int) else EXIT_BAD_INPUT
                prefix = f"{self.name} {args.command}"
                if "stdout" in closed:
                    _say(f"{prefix}: error: standard output is closed; redirect it (e.g. >/dev/null) instead")
                    return EXIT_BAD_INPUT
                return self._run(args, prefix)
            except Interrupted as exc:
                self.on_error()
                remove_temporaries()
                _say(f"{prefix}: interrupted")
                return exc.status
            except KeyboardInterrupt:  # raised by a library on its own (no handler could be installed)
                self.on_error()
                remove_temporaries()
                _say(f"{prefix}: interrupted")
                return 128 + signal.SIGINT
            finally:
                remove_temporaries()

    def _run(self, args: argparse.Namespace, prefix: str) -> int:
        self.on_start(args.command)
        try:
            check_files(args)  # one rule for every command: no output onto an input or onto another output
            with contextlib.ExitStack() as stack:
                stack.enter_context(warnings.catch_warnings())
                warnings.simplefilter("ignore")
                numpy = sys.modules.get("numpy")  # loaded by the command's module, if it uses it
                if numpy is not None:
                    stack.enter_context(numpy.errstate(all="ignore"))  # results are checked for finiteness
                if self.quiet:
                    tell = stack.enter_context(_quiet_fd2(prefix))
                else:
                    tell = lambda text: _say(f"{prefix}: {text}")  # noqa: E731
                if self.heartbeat_s:
                    beat = stack.enter_context(Heartbeat(tell, self.heartbeat_s))
                    args.tell, args.stage = beat.tell, beat.stage
                else:
                    args.tell, args.stage = tell, lambda text: None
                status = int(args._run(args) or 0)
                sys.stdout.flush()
            self.on_end()
            return status
        except self.bad_input as exc:
            error = str(exc).replace("\n", " ")
            status = getattr(exc, "exit_status", EXIT_BAD_INPUT)  # 130: user code that raised KeyboardInterrupt
            if status != EXIT_BAD_INPUT:
                self.on_error()
                _say(f"{prefix}: error: {error}")
                return status
        except CliIOError as exc:
            error = str(exc).replace("\n", " ")
        except OSError as exc:  # standard output on a full disk or a closed pipe; a file a library opened
            if exc.filename is not None:
                error = f"cannot use '{exc.filename}': {describe(exc)}"
            else:
                stdout_lost()
                if isinstance(exc, BrokenPipeError):
                    self.on_error()
                    return EXIT_BROKEN_PIPE
                error = f"cannot write to standard output: {describe(exc)}"
        except MemoryError:
            error = "out of memory" + (f"; {self.memory_hint}" if self.memory_hint else "")
        self.on_error()
        _say(f"{prefix}: error: {error}")
        return EXIT_BAD_INPUT


class Heartbeat:
    """Lines through ``tell``, and a watcher thread that fills any silence longer than ``every_s`` s with
    ``STAGE (still running, 12 s)`` once the command said what it is doing (:meth:`stage`), so that no long
    step (loading a large model, a MuJoCo run, a slow user model) is silent. The silence is counted from the
    last line (or the start): a command shorter than ``every_s`` s prints nothing more."""

    def __init__(self, tell: Callable[[str], None], every_s: float = 5.0):
        self._tell, self.every_s = tell, every_s
        self._lock = threading.Lock()
        self._text: str | None = None
        self._since = self._last = time.monotonic()
        self._stopped = threading.Event()
        self._thread: threading.Thread | None = None

    def tell(self, text: str) -> None:
        """One line now."""
        with self._lock:
            self._tell(text)
            self._last = time.monotonic()

    def stage(self, text: str | None) -> None:
        """The command now does ``text`` (None: nothing worth a heartbeat, e.g. serving until Ctrl-C)."""
        with self._lock:
            self._text, self._since = text, time.monotonic()  # the silence is counted from the last line
        if self._thread is None and text is not None:
            self._thread = threading.Thread(target=self._watch, name="progress heartbeat", daemon=True)
            self._thread.start()

    def _watch(self) -> None:
        while not self._stopped.wait(min(0.25, self.every_s / 4)):
            with self._lock:
                now = time.monotonic()
                if self._text is not None and now - self._last >= self.every_s:
                    self._tell(f"{self._text} (still running, {now - self._since:.0f} s)")
                    self._last = now

    def __enter__(self) -> Heartbeat:
        return self

    def __exit__(self, *exc) -> None:
        self._stopped.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)


class Fraction:
    """``LABEL: 40 %`` lines through ``tell`` for ``total`` units of work (rows, bytes, steps), at most one
    every ``every_s`` s and none in the first ``every_s`` s, so that a short run prints nothing."""

    def __init__(self, tell, label: str, total: int, every_s: float = 2.0):
        self._clock = time.monotonic
        self.tell, self.label, self.total, self.every_s = tell, label, max(int(total), 1), every_s
        self.done = 0
        self._last = self._clock()

    def update(self, n: int = 1) -> None:
        """``n`` more units are done."""
        self.at(self.done + n)

    def at(self, done: int) -> None:
        """``done`` units are done in all."""
        self.done = done
        now = self._clock()
        if now - self._last >= self.every_s:
            self._last = now
            self.tell(f"{self.label}: {100.0 * min(done, self.total) / self.total:.0f} %")

