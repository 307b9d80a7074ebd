"""BLAS held to one thread while the solvers run.

The constraint solver, the spacetime refiner and the synthesis make hundreds of small
dense and banded solves (LAPACK's ``pbsv``/``pbtrs`` on a few hundred rows, products of a
few hundred by a few dozen). OpenBLAS hands each to its own thread pool, whose threads
spin while they wait; on 2 cores with other work running they fight that work for the
cores. Measured on this project's 2-core machine, a 140-frame ``--refine`` (the spacetime
refinement of a held-out Xia walk lengthened by a fifth) took 0.79 s quiet and 2.4 s with
one busy process beside it with OpenBLAS's 2 threads, 0.73 s and 0.75 s with one;
a 189-frame refinement 0.95 s quiet with 2 threads, 0.53 s with one
(``benchmarks/edit_quality.py --refine`` prints each refinement's seconds; under the load
of a second benchmark one took 25 s). The graph build holds its threads the same way
(:func:`motiongraph.graph._map_threads`).

One thread a call also makes the output the same bytes whatever thread count the machine's
BLAS would choose.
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
