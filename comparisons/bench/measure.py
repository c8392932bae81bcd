"""Timing helpers of the benchmarks: the median time of a call, the peak traced memory, tiled samples."""

from __future__ import annotations

import gc
import math
import statistics
import time
import tracemalloc
from collections.abc import Callable
from typing import Any

import numpy as np


def median_time(fn: Callable[[], Any], repeats: int, min_time: float) -> float:
    """Median seconds per call of ``fn`` over ``repeats`` runs, after a warm-up call that sets the loop count."""
    t0 = time.perf_counter()
    fn()
    first = max(time.perf_counter() - t0, 1e-9)
    number = max(1, math.ceil(min_time / first))
    times = []
    enabled = gc.isenabled()
    gc.disable()
    try:
        for _ in range(repeats):
            t0 = time.perf_counter()
            for _ in range(number):
                fn()
            times.append((time.perf_counter() - t0) / number)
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
