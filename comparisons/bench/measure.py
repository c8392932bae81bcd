"""Timing helpers of the benchmarks: the median time of a call, the peak traced memory, tiled samples.

Times are CPU seconds of this process (:data:`clock`, user + system). For the benchmarked calls,
which run on one thread, that is the wall time on an idle machine; on a shared one the wall time
of a repeat also holds the time slices other processes got (it grows with the load average over
the CPU count), the CPU time hardly does. MuJoCo's own figures (:mod:`closed_loop.mujoco.costs`)
are the best of short wall-clock rounds, which likewise leave the other processes out.
"""

from __future__ import annotations

import gc
import math
import statistics
import time
import tracemalloc
from collections.abc import Callable
from typing import Any

import numpy as np


#: the clock of every benchmark figure: CPU seconds of this process (module docstring)
clock = time.process_time
#: its name, as the bench reports it
CLOCK_NAME = "CPU time of the process (user + system)"
#: the clock of the batches split over threads, whose CPU time is the sum over the threads: elapsed seconds
wall_clock = time.perf_counter


def median_time(fn: Callable[[], Any], repeats: int, min_time: float, timer: Callable[[], float] | None = None) -> float:
    """Median seconds per call of ``fn`` over ``repeats`` runs of ``timer`` (:data:`clock` by default), after a
    warm-up call that sets the loop count."""
    now = timer or clock
    t0 = now()
    fn()
    first = max(now() - t0, 1e-6)
    number = max(1, math.ceil(min_time / first))
    times = []
    enabled = gc.isenabled()
    gc.disable()
    try:
        for _ in range(repeats):
            t0 = now()
            for _ in range(number):
                fn()
            times.append((now() - t0) / number)
    finally:
        if enabled:
            gc.enable()
    return statistics.median(times)


def peak_memory(fn: Callable[[], Any]) -> int:
    """Peak bytes traced by ``tracemalloc`` during one call of ``fn`` (inputs allocated before)."""
    tracemalloc.start()
    try:
        fn()
        return int(tracemalloc.get_traced_memory()[1])
    finally:
        tracemalloc.stop()


def tiled(x: np.ndarray, n: int) -> np.ndarray:
    """``x`` (..., 3) repeated to ``n`` contiguous rows (n, 3)."""
    return np.ascontiguousarray(np.resize(x, (n, 3)))
