"""Timing helper shared by the benchmark scripts (run as ``python benchmarks/NAME.py``)."""
from __future__ import annotations

import contextlib
import subprocess
import sys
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


@contextlib.contextmanager
def busy(n: int):
    """``n`` busy processes (pure-Python loops) competing for the cores for the duration."""
    procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]
    try:
        time.sleep(0.2 if n else 0.0)
        yield
    finally:
        for p in procs:
            p.kill()
            p.wait()
