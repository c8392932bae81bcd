r"""Blocks of work over local worker processes that never hang: ``--jobs N`` of ``closed-loop compare``.

:func:`map_blocks` forks ``jobs`` processes (the parent's engines are inherited, nothing is pickled
but the blocks and their results), hands each a block, and gives the next one to whichever answers
first; results come back in block order. It waits on every worker's pipe *and* on its process at
once (:func:`multiprocessing.connection.wait`), so a worker that dies (killed, out of memory, a crash
in compiled code) ends the run at once with a :class:`~closed_loop.errors.ClosedLoopError` instead of
a wait for a result that never comes (``multiprocessing.Pool`` waits forever then, and
``concurrent.futures`` can deadlock on a worker blocked writing a large result). An exception raised
in a worker is raised again in the parent. Every worker is stopped when the call ends, however it ends.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Sequence
from multiprocessing.connection import wait
from typing import Any

from closed_loop.errors import ClosedLoopError


def _serve(conn, work: Callable[[Any], Any]) -> None:
    """A worker: answer each block sent with ``(index, work(block))`` until None comes; an error is sent back."""
    while True:
        job = conn.recv()
        if job is None:
            return
        index, block = job
        try:
            conn.send((index, True, work(block)))
        except BaseException as exc:  # noqa: BLE001 (raised again in the parent, whatever it is)
            try:
                conn.send((index, False, exc))
            except Exception:  # noqa: BLE001 (an exception that cannot be pickled: its text)
                conn.send((index, False, RuntimeError(f"{type(exc).__name__}: {exc}")))
            if not isinstance(exc, Exception):
                return


def map_blocks(work: Callable[[Any], Any], blocks: Sequence[Any], jobs: int,
               done: Callable[[int], None] | None = None) -> list[Any]:
    """``[work(b) for b in blocks]`` computed in ``jobs`` forked processes; ``done(k)`` after block k comes back."""
    context = multiprocessing.get_context("fork")
    workers = []
    results: list[Any] = [None] * len(blocks)
    queue = iter(range(len(blocks)))
    busy: dict[Any, int] = {}  # connection -> the block it is working on
    try:
        for _ in range(max(1, min(jobs, len(blocks)))):
            parent, child = context.Pipe()
            process = context.Process(target=_serve, args=(child, work), daemon=True)
            process.start()
            child.close()
            workers.append((process, parent))

        def give(conn) -> None:
            k = next(queue, None)
            if k is not None:
                conn.send((k, blocks[k]))
                busy[conn] = k

        for _, conn in workers:
            give(conn)
        by_sentinel = {p.sentinel: (p, c) for p, c in workers}
        while busy:
            for ready in wait([*busy, *(s for s, (_, c) in by_sentinel.items() if c in busy)]):
                conn = by_sentinel[ready][1] if ready in by_sentinel else ready
                if conn not in busy:
                    continue
                try:
                    k, ok, value = conn.recv()
                except (EOFError, OSError):
                    process = next(p for p, c in workers if c is conn)
                    process.join(1.0)
                    raise ClosedLoopError(
                        f"a worker process of the {len(workers)} (--jobs) ended abruptly (exit status "
                        f"{process.exitcode}: killed, or out of memory?); nothing was written: run again, or with "
                        "--jobs 1") from None
                if not ok:
                    raise value
                results[k] = value
                del busy[conn]
                if done is not None:
                    done(k)
                give(conn)
        return results
    finally:
        for process, conn in workers:
            try:
                conn.send(None)
            except (OSError, ValueError):
                pass
            conn.close()
        for process, _ in workers:
            process.join(0.5)
            if process.is_alive():
                process.kill()
                process.join()
