"""Transition search on Dask: the same graph as serial, and survival of a lost worker."""
from __future__ import annotations

import os
import sys

import pytest

distributed = pytest.importorskip("dask.distributed", reason="Dask is not installed (the dask extra)")

from motiongraph.library import LibraryBuilder  # noqa: E402
from motiongraph.resources import shipped_clip  # noqa: E402

CLIPS = [shipped_clip(n) for n in ("dataset-2_walk_normal_001", "dataset-2_walk_normal_003",
                                   "dataset-2_walk-turn-left_normal_001", "dataset-2_walk-turn-right_normal_002",
                                   "dataset-2_walk_feminine_001", "dataset-2_walk_exhausted_001")]


@pytest.fixture(scope="module")
def serial():
    return LibraryBuilder().build(CLIPS)


def _edges(lib):
    G = lib.graph()
    return sorted(G.nodes), sorted((u, v, d["cost"]) for u, v, d in G.edges(data=True))


def test_local_cluster_gives_the_same_graph(serial):
    par = LibraryBuilder().build(CLIPS, workers=2)
    assert par.transitions == serial.transitions
    assert _edges(par) == _edges(serial)


def _dies_once(flag, features, a, *args):
    """Run a block, but the first time (while ``flag`` exists) kill this worker process."""
    from motiongraph.distributed import search_block
    if a == 2 and os.path.exists(flag):
        os.remove(flag)
        os._exit(1)  # the worker is lost mid-build
    return search_block(features, a, *args)


def test_lost_worker_is_retried(serial, tmp_path):
    import functools

    import cloudpickle
    from dask.distributed import Client, LocalCluster
    from motiongraph.distributed import search
    from motiongraph.graph import window_features
    import numpy as np

    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    flag = tmp_path / "kill-once"
    flag.write_text("x")
    lib = serial
    k = lib.window
    feats = [window_features(c.motion.positions, k, np.arange(lib.skeleton.root, lib.skeleton.num_joints))
             for c in lib.clips]
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                           silence_logs=50)
    client = Client(cluster)
    try:
        client.wait_for_workers(2, timeout=60)
        trans = search(feats, threshold=lib.params["threshold_used"],
                       separation=int(round(lib.params["separation_s"] * lib.fps)),
                       min_gap=int(round(lib.params["min_loop_s"] * lib.fps)), client=client,
                       block=functools.partial(_dies_once, str(flag)))
    finally:
        client.close()
        cluster.close()
    assert not flag.exists()  # a worker really died
    assert tuple(trans) == lib.transitions


def test_block_keys_are_a_hash_of_every_input():
    # two different builds on one scheduler must never share a key
    import numpy as np
    from motiongraph.distributed import inputs_digest
    from motiongraph.graph import window_features
    from motiongraph.resources import shipped_clip
    import motiongraph as mg
    m = mg.read_bvh(shipped_clip("dataset-2_walk_normal_001"))
    f = [window_features(m.positions, 10), window_features(m.positions[5:], 10)]
    d = inputs_digest(f, 0.1, 15, 30)
    assert d == inputs_digest(f, 0.1, 15, 30)
    assert d != inputs_digest(f, 0.1000001, 15, 30) and d != inputs_digest(f, 0.1, 16, 30)
    g = [f[0], window_features(m.positions[6:], 10)]
    assert d != inputs_digest(g, 0.1, 15, 30)
    assert np.array_equal(f[0].xz, g[0].xz)


def test_a_block_the_scheduler_cancels_is_submitted_again(serial):
    """Dask can cancel a task ("already forgotten") whose worker died holding its scattered
    inputs instead of rescheduling it (dask/distributed#3149; seen here under load in
    ``test_lost_worker_is_retried``): the search submits such blocks again, inputs
    scattered afresh, under new keys, and gives the serial result. Here a stand-in client
    runs each block at once and cancels block 1 in the first round."""
    from concurrent.futures import CancelledError

    import numpy as np
    from motiongraph.distributed import search
    from motiongraph.graph import window_features

    class Done:
        def __init__(self, value, cancelled):
            self.value, self.cancelled = value, cancelled

        def result(self):
            if self.cancelled:
                raise CancelledError("already forgotten")
            return self.value

    class Client:
        def __init__(self):
            self.keys, self.scatters = [], 0

        def scatter(self, data, broadcast=False):
            self.scatters += 1
            return data

        def submit(self, fn, *args, key, **kwargs):
            self.keys.append(key)
            return Done(fn(*args), cancelled=args[1] == 1 and "again" not in key)

    lib = serial
    feats = [window_features(c.motion.positions, lib.window, np.arange(lib.skeleton.root, lib.skeleton.num_joints))
             for c in lib.clips]
    c, stats = Client(), {}
    trans = search(feats, threshold=lib.params["threshold_used"],
                   separation=int(round(lib.params["separation_s"] * lib.fps)),
                   min_gap=int(round(lib.params["min_loop_s"] * lib.fps)), client=c, stats=stats)
    assert tuple(trans) == lib.transitions
    assert stats["rounds"] == 2 and c.scatters == 2
    assert len(c.keys) == len(feats) + 1 and c.keys[-1].endswith("-1-again1")
