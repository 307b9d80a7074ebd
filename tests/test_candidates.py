"""The scikit-learn candidate search finds what the exhaustive search finds, on real clips."""
from __future__ import annotations

import numpy as np
import pytest

from motiongraph import quat
from motiongraph.candidates import CandidateSearch, recall
from motiongraph.errors import LibraryError
from motiongraph.graph import find_transitions, relative_threshold, window_features
from motiongraph.library import AUTO_MIN_WINDOWS, LibraryBuilder, choose_search
from motiongraph.resources import shipped_clip

from conftest import load as load_clip

NAMES = ["dataset-2_walk_normal_001", "dataset-2_walk_normal_003", "dataset-2_walk-turn-left_normal_001",
         "dataset-2_walk-turn-right_normal_001", "dataset-1_walk_giant_001", "dataset-1_walk_chimpira_001"]
SEP, GAP = 15, 30


def _features(motions, k=10):
    root = motions[0].skeleton.root
    return [window_features(m.positions, k, np.arange(root, m.skeleton.num_joints)) for m in motions]


@pytest.fixture(scope="module")
def real():
    motions = [load_clip(n).resample(30.0) for n in NAMES]
    feats = _features(motions)
    thr = relative_threshold(feats, min_gap=GAP)
    return motions, feats, thr, find_transitions(feats, threshold=thr, separation=SEP, min_gap=GAP)


def _keys(ts):
    return {(t.a, t.i, t.b, t.j) for t in ts}


def test_candidates_find_every_exhaustive_transition_with_the_same_costs(real):
    _, feats, thr, exhaustive = real
    cs = CandidateSearch()
    found = cs.transitions(feats, threshold=thr, separation=SEP, min_gap=GAP)
    assert len(exhaustive) > 200
    assert recall(found, exhaustive) >= 0.99
    assert len(_keys(found) - _keys(exhaustive)) <= 0.01 * len(exhaustive)   # only ties, if any
    same = {(t.a, t.i, t.b, t.j): t for t in exhaustive}
    for t in found:
        if (t.a, t.i, t.b, t.j) in same:
            assert t == same[(t.a, t.i, t.b, t.j)]                         # same cost and alignment bits
    s = cs.stats_
    assert s.under_threshold <= s.candidates < 0.2 * s.windows ** 2        # far from all pairs
    assert s.transitions == len(found) and s.explained_variance > 0.9


def test_candidates_search_only_the_allowed_clip_pairs_one_way_round(real):
    _, feats, thr, _ = real
    pairs = [(a, b) for a in range(len(feats)) for b in range(len(feats)) if a <= b and (a + b) % 3]
    want = find_transitions(feats, threshold=thr, separation=SEP, min_gap=GAP, pairs=pairs)
    allowed = set(pairs)
    got = CandidateSearch(chunk=64).transitions(feats, threshold=thr, separation=SEP, min_gap=GAP,
                                                allowed=lambda a, b: (a, b) in allowed)   # both ways round
    assert len(want) > 50 and {(t.a, t.b) for t in got} <= allowed
    assert recall(got, want) >= 0.99 and len(_keys(got) - _keys(want)) <= 0.01 * len(want)


def test_candidates_are_invariant_to_each_clips_heading_and_place(real):
    motions, _, thr, exhaustive = real
    turned = []
    for n, m in enumerate(motions):   # every clip turned and moved on the ground by its own transform
        q = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), 1.1 * n + 0.4)
        rot = m.rotations.copy()
        rot[:, m.skeleton.root] = quat.mul(q, rot[:, m.skeleton.root])
        tr = quat.mul_vec(q, m.root_translation) + np.array([3.0 * n, 0.0, -2.0 * n])
        turned.append(m.with_(rotations=rot, root_translation=tr))
    found = CandidateSearch().transitions(_features(turned), threshold=thr, separation=SEP, min_gap=GAP)
    assert recall(found, exhaustive) >= 0.99


def test_small_query_chunks_give_the_same_minima(real):
    # a chunk's minima are decided with a halo of rows around it, so chunking changes nothing
    _, feats, thr, _ = real
    whole = CandidateSearch(chunk=4096).transitions(feats, threshold=thr, separation=SEP, min_gap=GAP)
    tiny = CandidateSearch(chunk=7).transitions(feats, threshold=thr, separation=SEP, min_gap=GAP)
    assert whole == tiny


def test_a_library_built_with_candidates_matches_the_exhaustive_build():
    paths = [shipped_clip(n) for n in NAMES[:4]]
    ex = LibraryBuilder().build(paths, search="exhaustive")
    cs = LibraryBuilder().build(paths, search="candidates")
    assert ex.params["search"]["method"] == "exhaustive" and cs.params["search"]["method"] == "candidates"
    assert recall(cs.transitions, ex.transitions) >= 0.99
    assert len(cs.transitions) <= 1.01 * len(ex.transitions)


def test_auto_picks_the_exhaustive_search_for_small_libraries(real):
    _, feats, thr, _ = real
    assert sum(len(f.y) for f in feats) < AUTO_MIN_WINDOWS
    assert choose_search(feats, thr)[0] == "exhaustive"
    assert choose_search(feats, thr, "candidates")[0] == "candidates"
    with pytest.raises(LibraryError, match="search must be one of"):
        choose_search(feats, thr, "fastest")
    for bad, words in (({"slack": 0.5}, "CandidateSearch: slack must be a number >= 1, got 0.5"),
                       ({"slack": "1.2"}, "slack must be"), ({"sample": 0}, "CandidateSearch: sample must be"),
                       ({"sample": 2.5}, "sample must be"), ({"n_components": 0}, "n_components must be")):
        with pytest.raises(LibraryError, match=words):
            CandidateSearch(**bad)
    # the share the automatic choice reads does not depend on how the search is batched
    shares = {CandidateSearch(chunk=c).fit(feats, thr).neighbour_share() for c in (7, 256, 4096)}
    assert len(shares) == 1 and 0.0 < shares.pop() <= 1.0


def test_the_query_chunk_keeps_a_chunks_pairs_near_the_budget(real, monkeypatch):
    import motiongraph.candidates as C
    _, feats, thr, _ = real
    with pytest.raises(LibraryError, match="chunk"):
        CandidateSearch(chunk=0)
    assert CandidateSearch(chunk=100).fit(feats, thr).query_chunk() == 100
    cs = CandidateSearch().fit(feats, thr)
    per_query = cs.neighbour_share() * len(cs.index_.Z) / 2        # pairs a query meets, on average
    assert cs.query_chunk() == min(1024, max(64, int(C.PAIRS_PER_CHUNK // per_query)))
    monkeypatch.setattr(C, "PAIRS_PER_CHUNK", int(100.5 * per_query))
    assert cs.query_chunk() == 100
    found = cs.transitions(separation=SEP, min_gap=GAP)
    assert cs.stats_.chunk == 100
    assert _keys(found) == _keys(CandidateSearch(chunk=4096).transitions(feats, threshold=thr, separation=SEP,
                                                                        min_gap=GAP))
    monkeypatch.setattr(C, "PAIRS_PER_CHUNK", 1)
    assert cs.query_chunk() == 64


@pytest.mark.parametrize("search", ["exhaustive", "candidates"])
def test_builds_report_progress_to_the_end(search):
    calls = []
    LibraryBuilder().build([shipped_clip(n) for n in NAMES[:3]], search=search, progress=lambda *a: calls.append(a))
    reading = [c for c in calls if c[0] == "reading"]
    searching = [c for c in calls if c[0] == "searching"]
    assert [c[1] for c in reading] == [0, 1, 2] and reading[0][2] == 3
    assert searching and sorted(c[1] for c in searching) == list(range(1, searching[0][2] + 1))
    assert all(c[3] > 600 for c in searching)                 # frames searched


def test_pair_distances_along_diagonal_runs_are_kovars_distances(real, monkeypatch):
    """Candidate pairs in runs along diagonals, lone pairs, pairs of one clip and pairs that
    straddle clips' ends, batched however small: each one's distance is the exact one."""
    import motiongraph.candidates as C
    from motiongraph.graph import exact_distances
    _, feats, _, _ = real
    fr = C._frames_of(feats, list(range(len(feats))))
    counts = np.array([len(f.sq) for f in feats])
    off = np.r_[0, np.cumsum(counts)]
    sq = np.concatenate([f.sq for f in feats])
    rng = np.random.default_rng(1)
    r = [rng.integers(0, off[-1], 400)]
    c = [rng.integers(0, off[-1], 400)]
    for _ in range(20):                            # runs, some running to a clip's last window
        a, b = rng.integers(0, len(feats), 2)
        n = int(rng.integers(1, 40))
        i0 = int(rng.integers(0, counts[a] - n + 1))
        w0 = int(rng.integers(0, counts[b] - n + 1))
        r.append(off[a] + i0 + np.arange(n))
        c.append(off[b] + w0 + np.arange(n))
    r.append(off[1:-1] - 1)                        # each clip's last window against the next one's first
    c.append(off[1:-1])
    r, c = np.concatenate(r), np.concatenate(c)
    clip_of = np.repeat(np.arange(len(feats)), counts)
    win = np.arange(off[-1]) - off[clip_of]
    want = np.array([exact_distances(feats[clip_of[x]], win[x], feats[clip_of[y]], win[y])[0] for x, y in zip(r, c)])
    order, got = C._pair_distances(fr, sq, r, c)
    assert np.array_equal(np.sort(order), np.arange(len(r)))
    assert np.abs(got - want[order]).max() < 1e-6
    monkeypatch.setattr(C, "_GATHER_FRAMES", 7)
    order7, got7 = C._pair_distances(fr, sq, r, c)
    assert np.array_equal(order7, order) and np.array_equal(got7, got)     # batching changes no bit
    assert len(C._pair_distances(fr, sq, r[:0], c[:0])[1]) == 0


@pytest.mark.parametrize("k", [1, 2, 3, 7, 10, 16, 40])
def test_window_sums_add_k_neighbours(k):
    import motiongraph.candidates as C
    terms = np.random.default_rng(k).random((200, 3))
    at = np.array([0, 5, 200 - k, 17])
    want = np.stack([terms[a:a + k].sum(axis=0) for a in at])
    assert np.allclose(C._window_sums(terms, at, k), want, rtol=1e-13, atol=0)


def test_range_minima_of_every_range_empty_ones_inf():
    import motiongraph.candidates as C
    v = np.random.default_rng(5).random(37)
    for longest in (1, 2, 5, 31):
        T, log2 = C._range_min_table(v, longest), C._floor_log2(longest)
        lo = np.array([a for a in range(len(v) + 1) for b in range(a, min(a + longest, len(v)) + 1)])
        hi = np.array([b for a in range(len(v) + 1) for b in range(a, min(a + longest, len(v)) + 1)])
        want = np.array([v[a:b].min() if b > a else np.inf for a, b in zip(lo, hi)])
        assert np.array_equal(C._range_min(T, lo, hi, log2), want), longest


def test_sparse_local_minima_are_the_minimum_filters_minima():
    """The candidates' local minima (range minima over sorted points) are what a dense minimum
    filter picks on the same points, ties included, over several images spaced apart."""
    from scipy.ndimage import minimum_filter
    import motiongraph.candidates as C
    rng = np.random.default_rng(3)
    for trial in range(40):
        reach = int(rng.choice([0, 1, 2, 7, 15]))
        R, Cc, D, want = [], [], [], []
        row0 = col0 = 0
        for _ in range(int(rng.integers(1, 4))):                  # images of clip pairs, apart
            n, m = rng.integers(1, 70, size=2)
            img = np.round(rng.random((n, m)), 1 if trial % 2 else 6)   # coarse values make ties
            img[rng.random((n, m)) < rng.choice([0.3, 0.9])] = np.inf  # sparse, as candidates are
            best = np.isfinite(img) & (img <= minimum_filter(img, size=2 * reach + 1, mode="constant", cval=np.inf))
            i, w = np.nonzero(np.isfinite(img))
            R.append(i + row0), Cc.append(w + col0), D.append(img[i, w]), want.append(best[i, w])
            row0 += n + reach + 1 + int(rng.integers(0, 3))           # rows apart; columns may overlap
            col0 = int(rng.integers(0, 50))
        R, Cc, D, want = (np.concatenate(x) for x in (R, Cc, D, want))
        got = C._local_minima(R, Cc, D, reach)
        assert np.array_equal(got, want), trial
        # the diagonal pre-test, on the points ordered along their diagonals: exactly the
        # points with a smaller neighbour at (r - 1, c - 1) or (r + 1, c + 1); then only the
        # points asked about are decided, against all
        at = {(r, c): d for r, c, d in zip(R.tolist(), Cc.tolist(), D.tolist())}
        smaller = np.array([min(at.get((r - 1, c - 1), np.inf), at.get((r + 1, c + 1), np.inf)) < d
                            for r, c, d in zip(R.tolist(), Cc.tolist(), D.tolist())])
        o = np.lexsort((R, Cc - R))
        beaten = np.empty(len(D), dtype=bool)
        beaten[o] = C._beaten_on_diagonal(R[o], Cc[o], D[o])
        assert np.array_equal(beaten, smaller), trial
        decide = ~beaten & (rng.random(len(D)) < 0.7)
        assert np.array_equal(C._local_minima(R, Cc, D, reach, decide), want & decide), trial
    assert len(C._local_minima(np.zeros(0), np.zeros(0), np.zeros(0), 3)) == 0
    assert not C._beaten_on_diagonal(np.zeros(1), np.zeros(1), np.zeros(1)).any()


def test_candidate_search_refuses_a_bool_for_a_count():
    for bad in (dict(n_components=True), dict(chunk=True), dict(sample=False)):
        with pytest.raises(LibraryError, match="positive integer"):
            CandidateSearch(**bad)
    assert CandidateSearch(n_components=np.int64(8)).n_components == 8
