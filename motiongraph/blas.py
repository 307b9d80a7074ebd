"""BLAS held to one thread while the solvers run.

The constraint solver and the spacetime refiner make hundreds of small dense and banded
solves (LAPACK's ``pbsv``/``pbtrs`` on a few hundred rows). OpenBLAS hands each to its own
thread pool, whose threads spin while they wait; on 2 cores with other work running they
fight that work for the cores. Measured on this project's 2-core machine: the 30
refinements of the held-out Xia walks (140-189 frames each) beside two busy processes took
a median 21.8 s, the slowest 144 s, with OpenBLAS's 2 threads, and 0.89 s and 1.93 s held
to one; quiet, a 189-frame refinement 0.95 s against 0.53 s. ``benchmarks/refine_speed.py``
times both, quiet and loaded, and checks that they give the same bytes. The graph build
holds its threads the same way (:func:`motiongraph.graph._map_threads`).
"""
from __future__ import annotations

import threading
from contextlib import contextmanager

__all__ = ["one_thread"]

_controller = None
_lock = threading.Lock()
_depth = 0              # uses open now, in any thread
_limiter = None         # the limit the first of them set, undone by the last


@contextmanager
def one_thread():
    """Context manager: the BLAS libraries this process has loaded (numpy's and scipy's
    OpenBLAS, or MKL) held to one thread inside it, each library's own count restored on
    exit. Uses nest and overlap across threads (the studio solves its edits on a thread
    pool): the first to enter sets the limit, the last to leave restores the count from
    before it, so one thread's exit never lifts the limit under another still inside, nor
    leaves it set after. The libraries are found once, on first use (threadpoolctl, 6 ms);
    after that a use costs about 35 us."""
    global _controller, _depth, _limiter
    with _lock:
        if _controller is None:
            import scipy.linalg  # noqa: F401  (scipy's BLAS loaded, so the controller sees it)
            from threadpoolctl import ThreadpoolController
            _controller = ThreadpoolController()
        if _depth == 0:
            _limiter = _controller.limit(limits=1, user_api="blas")
        _depth += 1
    try:
        yield
    finally:
        with _lock:
            _depth -= 1
            if _depth == 0:
                _limiter.restore_original_limits()
                _limiter = None
