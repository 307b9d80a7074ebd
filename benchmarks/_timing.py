"""Timing helper shared by the benchmark scripts (run as ``python benchmarks/NAME.py``)."""
from __future__ import annotations

import time


def best_of(fn, repeat: int = 3, warmup: bool = True) -> float:
    """The fastest of ``repeat`` runs of ``fn()``, seconds, after one untimed warm-up run."""
    if warmup:
        fn()
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best
