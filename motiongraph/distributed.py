"""Scale-out of the transition search on Dask (``pip install 'motiongraph[dask]'``).

The search splits into blocks, one per source clip: clip ``a`` against every clip of the
library, a pure function of the clips' feature arrays (:func:`search_block`). The blocks
run on a ``dask.distributed`` cluster (an existing one by address, or a local one
started for the run); results are sorted, so the transitions and their costs are the same
whichever way the search ran. A worker lost mid-build has its tasks rescheduled by Dask
(tasks are pure, so a rerun gives the same block); a block the scheduler cancels instead
(Dask can forget a task whose worker died holding scattered inputs: dask/distributed#3149)
is submitted again with the inputs scattered afresh, up to ``retries`` rounds. Task keys
are a hash of every input
(the feature arrays and the search parameters), so two different builds sharing one
scheduler can never be handed each other's blocks.
"""
from __future__ import annotations

import hashlib
import time
from concurrent.futures import CancelledError

import numpy as np

from .errors import MotionGraphError
from .graph import find_transitions

__all__ = ["search_block", "search", "client_for", "inputs_digest"]


def search_block(features, a: int, threshold: float, separation: int, min_gap: int) -> list:
    """Transitions from clip ``a`` to every clip (a pure function of its arguments)."""
    # one thread: the cluster's workers are the parallelism
    return find_transitions(features, threshold=threshold, separation=separation, min_gap=min_gap,
                            pairs=[(a, b) for b in range(len(features))], threads=1)


def inputs_digest(features, threshold: float, separation: int, min_gap: int) -> str:
    """A hash of everything a block depends on: every clip's feature arrays and the
    search parameters."""
    h = hashlib.sha256(repr((float(threshold), int(separation), int(min_gap), len(features))).encode())
    for f in features:
        for arr in (f.xz, f.y, f.centroid, f.sq):
            a = np.ascontiguousarray(arr)
            h.update(repr((a.dtype.str, a.shape)).encode())
            h.update(a.tobytes())
        h.update(str(f.k).encode())
    return h.hexdigest()


def client_for(*, scheduler: str | None = None, workers: int | None = None):
    """A ``(client, cluster)`` pair: connected to ``scheduler``, or a local cluster of
    ``workers`` single-threaded worker processes (``cluster`` None for an existing one)."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise MotionGraphError("distributed builds need Dask: pip install 'motiongraph[dask]'") from None
    if scheduler:
        try:
            return Client(scheduler, timeout="20s"), None
        except (OSError, TimeoutError) as e:
            raise MotionGraphError(f"cannot reach the Dask scheduler at {scheduler}: {e}") from None
    if not workers or workers < 1:
        raise MotionGraphError(f"workers must be at least 1, got {workers}")
    cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=40)
    return Client(cluster), cluster


def search(features, *, threshold: float, separation: int, min_gap: int, scheduler: str | None = None,
           workers: int | None = None, client=None, retries: int = 3, stats: dict | None = None,
           block=search_block) -> list:
    """All transitions, block by block on Dask; identical to the serial search.

    ``block`` is the function run per block (``search_block``; a test can wrap it)."""
    own = client is None
    cluster = None
    if own:
        client, cluster = client_for(scheduler=scheduler, workers=workers)
    try:
        t0 = time.perf_counter()
        digest = inputs_digest(features, threshold, separation, min_gap)[:32]
        blocks = [None] * len(features)
        pending = list(range(len(features)))
        for round_ in range(retries + 1):
            feats = client.scatter(list(features), broadcast=True)
            again = f"-again{round_}" if round_ else ""
            futures = {a: client.submit(block, feats, a, threshold, separation, min_gap, pure=True,
                                        retries=retries, key=f"motiongraph-block-{digest}-{a}{again}")
                       for a in pending}
            pending = []
            for a, fut in futures.items():
                try:
                    blocks[a] = fut.result()
                except CancelledError:          # forgotten with a lost worker: submitted again
                    pending.append(a)
            if not pending:
                break
        else:
            raise MotionGraphError(f"the Dask cluster cancelled the search of clip(s) {pending} in each of "
                                   f"{retries + 1} rounds (workers lost?)")
        if stats is not None:
            stats["seconds"] = time.perf_counter() - t0
            stats["blocks"] = len(features)
            stats["rounds"] = round_ + 1
    finally:
        if own:
            client.close()
            if cluster is not None:
                cluster.close()
    out = [t for b in blocks for t in b]
    out.sort(key=lambda t: (t.a, t.i, t.b, t.j))
    return out
