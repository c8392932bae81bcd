"""A user's code (``closed-loop compare --model FILE.py:NAME``) behind a fence.

Every call into a user model (its import, its factory, each of its methods) goes through :func:`call`:

* an exception of *any* kind becomes one :class:`~closed_loop.engines.protocol.UserModelError` line naming the model
  and what it was doing: ``SystemExit`` (``sys.exit(0)`` included: ending the process is not an answer)
  with exit status 2, a ``KeyboardInterrupt`` the code raised itself with status 130 (a real Ctrl-C or
  ``kill`` is still the command's own "interrupted");
* what it writes to standard output, through Python (``print``) or to file descriptor 1 (C code), goes
  to standard error while it runs, so that ``compare -o -`` stays pure JSON;
* its answer must be real floating-point numbers (:func:`real_array`): complex, object (a Python integer
  too large for 64 bits, a ``Decimal``), integer (its arithmetic wraps around silently), string or boolean
  arrays are refused by their dtype, never cast.

A process can still end inside the user's code (``os._exit``, a segmentation fault in its C code): then no
exception is raised at all. :func:`run_apart` runs the work that calls user code in a forked child
process and returns the result the child sends back; a child that ends without sending it is a one-line
error naming the user model that was running (recorded in memory shared with the parent, and with the
``--jobs`` workers the child forks), so the verdict (exit status 0 or 1) comes only from a process that
finished the comparison.
"""

from __future__ import annotations

import contextlib
import mmap
import multiprocessing
import os
import sys
from collections.abc import Callable, Iterator
from multiprocessing.connection import wait
from typing import Any

import numpy as np

from closed_loop.errors import ClosedLoopError
from closed_loop.io.cli import Interrupted, real_stderr_fd
from closed_loop.io.temporaries import signals_held

#: the exit status of a user model that raised KeyboardInterrupt itself
EXIT_INTERRUPTED = 130
#: how long a child that is told to stop may take to stop its own workers, s
CLEANUP_S = 3.0
#: bytes of the shared record of the user model running (its spec, UTF-8, cut to fit)
_RECORD_BYTES = 512
_record: list[mmap.mmap | None] = [None]


def _error(error: type[Exception], message: str, status: int = 2) -> Exception:
    exc = error(message)
    if status != 2:
        exc.exit_status = status
    return exc


def _first_line(exc: BaseException) -> str:
    text = str(exc)
    return text.splitlines()[0] if text else ""


def _mark(spec: str | None) -> None:
    """Record in shared memory which user model runs (None: none)."""
    record = _record[0]
    if record is None:
        return
    data = b"" if spec is None else spec.encode("utf-8", "backslashreplace")[: _RECORD_BYTES - 2]
    record[:2] = len(data).to_bytes(2, "little")
    record[2 : 2 + len(data)] = data


def _marked(record: mmap.mmap) -> str | None:
    n = int.from_bytes(record[:2], "little")
    return record[2 : 2 + n].decode("utf-8", "replace") if n else None


@contextlib.contextmanager
def stdout_to_stderr() -> Iterator[None]:
    """Standard output (Python's ``sys.stdout`` and file descriptor 1) goes to the real standard error inside
    the block (:func:`closed_loop.io.cli.real_stderr_fd`)."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        sys.stdout.flush()
    with signals_held():
        saved = os.dup(1)
        os.dup2(real_stderr_fd(), 1)
    previous = sys.stdout
    sys.stdout = open(1, "w", encoding="utf-8", errors="backslashreplace", closefd=False)  # noqa: SIM115
    try:
        yield
    finally:
        with contextlib.suppress(OSError, ValueError):
            sys.stdout.flush()
        sys.stdout = previous
        with signals_held():
            os.dup2(saved, 1)
            os.close(saved)


def call(spec: str, what: str, fn: Callable[..., Any], *args: Any, error: type[Exception] = ClosedLoopError,
         **kwargs: Any) -> Any:
    """``fn(*args, **kwargs)``, code of the user model ``spec``, behind the fence (see the module docstring);
    ``what`` says what it was doing in the error line (``inverse_dynamics``, ``importing 'm.py'``, ``make()``);
    the line is an ``error`` (:class:`~closed_loop.engines.protocol.UserModelError` for the engines), which passes as is."""
    _mark(spec)
    try:
        with stdout_to_stderr():
            return fn(*args, **kwargs)
    except Interrupted:
        raise  # SIGINT or SIGTERM: the command's own one line
    except Exception as exc:
        if isinstance(exc, error):  # already one line naming a model
            raise
        text = _first_line(exc)
        raise _error(error, f"user model {spec}: {what} raised {type(exc).__name__}" + (f": {text}" if text else "")) from None
    except SystemExit as exc:
        code = exc.code
        raise _error(error, f"user model {spec}: {what} tried to end the process (sys.exit({code!r})); a model answers, "
                     "it may not exit") from None
    except KeyboardInterrupt:
        raise _error(error, f"user model {spec}: {what} raised KeyboardInterrupt", EXIT_INTERRUPTED) from None
    finally:
        _mark(None)


def real_array(spec: str, what: str, out: Any, error: type[Exception] = ClosedLoopError) -> np.ndarray:
    """The answer ``out`` of the user model ``spec`` as a float array: its dtype must be real floating point;
    complex, object (a Python integer too large for 64 bits), integer (whose arithmetic may have wrapped
    around), boolean or string values are refused, never cast."""
    arr = call(spec, what, np.asarray, out, error=error)
    if arr.dtype.kind != "f":
        kind = {"c": "complex", "O": "Python object", "b": "boolean", "U": "string", "S": "bytes", "i": "integer",
                "u": "unsigned integer"}.get(arr.dtype.kind, str(arr.dtype))
        wraps = " (integer arithmetic wraps around silently on overflow)"
        extra = {"O": " (an integer too large for 64 bits?)", "i": wraps, "u": wraps}.get(arr.dtype.kind, "")
        raise _error(error, f"user model {spec}: {what} returned {kind} values{extra}; it must return real floating-point "
                     "numbers")
    return arr.astype(float)


def run_apart(work: Callable[[Callable[[int], None]], Any], progress: Callable[[int], None] | None = None,
              error: type[Exception] = ClosedLoopError) -> Any:
    """``work(progress)`` computed in a forked child process; its result, or the exception it raised (raised
    again here). ``progress(k)`` calls of the child come back to the parent's ``progress``. A child that ends
    without a result (``os._exit``, a crash in compiled code, killed) is a one-line error naming the user model
    that was running (an ``error``)."""
    context = multiprocessing.get_context("fork")
    parent, child = context.Pipe(duplex=False)
    record = mmap.mmap(-1, _RECORD_BYTES)

    def serve() -> None:
        _record[0] = record
        parent.close()
        try:
            result = ("result", work(lambda k: child.send(("progress", k))))
        except BaseException as exc:  # noqa: BLE001 (raised again in the parent, whatever it is)
            result = ("error", exc)
        try:
            child.send(result)
        except Exception as exc:  # noqa: BLE001 (an exception that cannot be pickled: its text)
            child.send(("error", _error(error, f"{type(result[1]).__name__}: {result[1]}" if result[0] == "error"
                                        else f"the result could not be sent back ({exc})")))
        child.close()

    process = context.Process(target=serve, name="closed-loop user models", daemon=False)
    record[:2] = b"\0\0"
    process.start()
    child.close()
    try:
        while True:
            ready = wait([parent, process.sentinel], timeout=0.5)
            if parent in ready:
                try:
                    kind, value = parent.recv()
                except (EOFError, OSError):
                    break  # the child ended: said below
                if kind == "progress":
                    if progress is not None:
                        progress(value)
                    continue
                process.join(5.0)
                if kind == "error":
                    running = _marked(record)
                    if running is not None and not getattr(value, "exit_status", None) and "worker" in str(value):
                        raise _error(error, f"user model {running} was running when {value}") from None  # a --jobs worker died in it
                    raise value
                return value
            if process.sentinel in ready and not parent.poll():
                break
        process.join(1.0)
        running = _marked(record)
        status = process.exitcode
        how = (f"killed by signal {-status}" if status is not None and status < 0 else f"exit status {status}")
        if running is not None:
            raise _error(error, f"user model {running} ended the process while it ran ({how}: os._exit, or a crash in "
                         "its compiled code); no verdict, nothing was written")
        raise _error(error, f"the comparison's process ended before it finished ({how}: killed, or out of memory?); "
                     "no verdict, nothing was written")
    finally:
        if process.is_alive():  # interrupted here: the child stops too, and first stops its --jobs workers
            process.terminate()  # SIGTERM (a child that got the same Ctrl-C ignores it and is already stopping)
            process.join(CLEANUP_S)
        if process.is_alive():
            process.kill()
        process.join()
        parent.close()
        record.close()
