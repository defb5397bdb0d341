"""Benchmarks: each prints figures and ratios against a peer measured in the same run."""

from __future__ import annotations

import time
from typing import Any, Callable

import numpy as np


def timed(fn: Callable[[], Any], repeat: int, min_time: float = 0.0) -> tuple[float, float]:
    """(median, best) wall time (s) of ``fn`` over at least ``repeat`` runs and ``min_time`` seconds,
    after one warm-up call."""
    fn()  # warm-up
    times = []
    start = time.perf_counter()
    while len(times) < repeat or (time.perf_counter() - start) < min_time:
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times)), min(times)


def timed_runs(fn: Callable[[], Any], repeats: int) -> tuple[Any, float, float]:
    """(last result, best, median wall time in s) of ``repeats`` calls of ``fn``, no warm-up call
    (the simulator benches time the first call of a reused object on purpose)."""
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, min(times), float(np.median(times))
