"""Sub-quadratic transition search: nearest neighbours of alignment-invariant pose features.

Kovar, Gleicher and Pighin's distance (:mod:`motiongraph.graph`) aligns every pair of
windows by its own optimal rigid 2D transform, so comparing all pairs is quadratic in the
library's frames. Here each window is instead put in a frame of its own once:

1. **Canonical frame.** Each window's centred point cloud is rotated about Y onto a
   reference window (the closed-form alignment of :mod:`motiongraph.graph`, with a
   reference refined by generalised Procrustes over a sample). Two windows ``a``, ``b``
   so placed are at a distance ``d_c(a, b) >= d(a, b)``, Kovar's aligned distance, with
   equality when their canonical turns differ by exactly their optimal relative turn.
2. **PCA.** The canonical features (RMS-scaled, so Euclidean distance is RMS metres) are
   projected on their leading principal components. A projection never lengthens a
   distance, so a radius query in PCA space at ``r`` finds every pair with
   ``d_c <= r`` (and some more).
3. **Radius query** (``sklearn.neighbors.NearestNeighbors``) at ``r = slack * threshold``,
   in bounded chunks of queries.
4. **Exact distance on the candidates only** (per-frame products summed along the
   diagonals of clip pairs, :func:`_pair_distances`; the distance is symmetric, so each
   unordered pair once, in the query chunk of its lower window, which decides the minima
   both ways round: 23-26% faster on the 8x and 32x libraries, the same transitions'
   bits; the chunk's radius query likewise searches only the windows from its own on),
   then the same local minima as the
   exhaustive search: a candidate under the threshold is kept when no other
   under-threshold pair within ``separation`` frames in both clips is smaller
   (:func:`_local_minima`, all clip pairs of a chunk at once, after the pairs a diagonal
   neighbour beats are set aside by :func:`_beaten_on_diagonal`). Any such smaller pair is
   itself under the threshold, so the minima are the exhaustive search's wherever every
   under-threshold pair was a candidate and no near-tie is decided otherwise (recall,
   reported by :func:`recall`). The kept transitions' costs and alignments are the exact
   ones, the exhaustive search's bits.

``slack`` covers the pairs whose canonical turns disagree with their optimal one; the
default 1.1 was chosen by measurement: on the 8x walking library of
``benchmarks/candidate_search.py`` it finds all but 144 of the 8,494,980 under-threshold
pairs 1.2 finds from 24% fewer candidates, the same transitions (1.0 misses 11,744, and 42
transitions differ), and on the 117 Bandai Namco clips, the CMU walks and the held-out Xia clips
its recall equals 1.2's (which equalled 1.5's).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .errors import LibraryError
from .graph import _gather, _records, _ticker, aligned_rms, blas_parallel, clip_slices, costs_among
from .util import is_real, is_whole

__all__ = ["CandidateSearch", "SearchStats", "recall"]


class SearchStats(NamedTuple):
    """What one search did: windows indexed, candidate pairs from the radius query,
    candidates under the threshold, transitions kept, PCA dimensions and variance kept,
    queries per chunk."""

    windows: int
    candidates: int
    under_threshold: int
    transitions: int
    components: int
    explained_variance: float
    chunk: int


class _Index(NamedTuple):
    features: list
    clip_of: np.ndarray     # (N,) clip of each window
    win: np.ndarray         # (N,) window index within its clip
    last: np.ndarray        # (N,) last window index of its clip
    frames: "_Frames"       # every clip's points frame by frame (for the exact distances)
    sq: np.ndarray          # (N,) squared norms
    Z: np.ndarray           # (N, d) PCA coordinates of the canonical features
    nn: object              # sklearn NearestNeighbors over Z
    threshold: float
    components: int
    explained: float


class _Frames(NamedTuple):
    """Every indexed clip's points frame by frame, stacked clip after clip (F frames), each
    frame centred on its own mean point (so float32 products keep their digits): ground
    points as ``x + i z`` (F, J) complex64 (one complex product ``conj(a) b`` gives a pair's
    ``sum(xa xb + za zb)`` and ``sum(xa zb - za xb)`` at once) and heights (F, J) float32;
    the mean points' ground ``x + i z`` (F,) complex128 and height (F,) float64, from the
    clip's own origin; the first frame of each window (N,), and each window's centroid from
    its clip's origin (N, 2)."""

    ground: np.ndarray
    heights: np.ndarray
    mean_ground: np.ndarray
    mean_height: np.ndarray
    first: np.ndarray
    centroid: np.ndarray
    k: int
    points: int


def _frames_of(features: list, present: list) -> _Frames:
    parts, first, cents, at = [], [], [], 0
    k = features[present[0]].k
    for n in present:
        f = features[n]
        s = clip_slices(f, width=1)
        parts.append(s)
        first.append(at + np.arange(len(f.sq)))
        cents.append(f.centroid - s.origin)
        at += len(s.ground)
    ground = np.concatenate([s.ground for s in parts])
    heights = np.concatenate([s.heights for s in parts])
    F, J = heights.shape
    g = ground.reshape(F, J, 2)
    g = g[..., 0] + 1j * g[..., 1]
    mg, mh = g.mean(axis=1), heights.mean(axis=1)
    return _Frames((g - mg[:, None]).astype(np.complex64), (heights - mh[:, None]).astype(np.float32), mg, mh,
                   np.concatenate(first), np.concatenate(cents), int(k), int(features[present[0]].y.shape[1]))


#: candidate pairs a query chunk holds on average when the chunk size is chosen
#: (:meth:`CandidateSearch.query_chunk`): about 1024 queries on the 32x walking library
#: (165,554 windows, each query meeting 26% of them), 0.2 GB of a search thread's arrays
PAIRS_PER_CHUNK = 24_000_000

#: frames gathered at a time by :func:`_pair_distances` (bounds its memory: about 1 KB a frame)
_GATHER_FRAMES = 1 << 17


def _pair_distances(fr: _Frames, sq: np.ndarray, r: np.ndarray, c: np.ndarray):
    """``(order, D)``: Kovar's RMS distances ``D`` (n,) of window pairs ``(r[order], c[order])``
    (indices into the index's windows; ``order`` a permutation of the pairs, the order they
    are computed in), from per-frame products summed along diagonals.

    A pair's window sums are the sums over its ``k`` frame pairs ``(r + d, c + d)``, so pairs
    on one diagonal of one clip pair, at consecutive windows, share all but one frame pair:
    the pairs are sorted into such runs, each run's frame pairs multiplied once, and each
    pair's sums added from its run's products (about one frame's products a pair, where
    whole windows cost ``k``). Pairs fewer than ``k`` windows apart on a diagonal share a run
    too, the frame pairs between them multiplied as well: a step of ``s`` costs ``s - 1``
    products where a new run costs ``k - 1``. Windows of two clips are ``k`` frames apart in
    the stack, so no run crosses a clip's end. The sums are the same bits however the runs
    fall (:func:`_window_sums`). Centred as in :func:`~motiongraph.graph.clip_distances`.
    """
    n = len(r)
    if n == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    k, P = fr.k, fr.points
    J = fr.heights.shape[1]
    fa, fb = fr.first[r], fr.first[c]
    F = len(fr.ground)
    order = np.argsort((fb - fa + F) * F + fa)     # by diagonal (frame offset), then along it
    fa_s, fb_s = fa[order], fb[order]
    new = np.r_[True, (np.diff(fa_s) >= k) | (np.diff(fb_s - fa_s) != 0)]
    run = np.cumsum(new) - 1                        # the run of each sorted pair
    starts = np.flatnonzero(new)
    lasts = np.r_[starts[1:], n] - 1
    span = fa_s[lasts] - fa_s[starts] + k           # frame pairs each run needs
    den = np.empty(n)
    num = np.empty(n)
    yy = np.empty(n)
    ends = np.cumsum(span)
    lo = 0
    while lo < len(starts):                         # runs in batches of about _GATHER_FRAMES frame pairs
        hi = max(lo + 1, int(np.searchsorted(ends, (ends[lo - 1] if lo else 0) + _GATHER_FRAMES, side="right")))
        sp = span[lo:hi]
        base = np.cumsum(sp) - sp                   # where each run's frame pairs start, in the batch
        within = np.arange(int(sp.sum())) - np.repeat(base, sp)
        ia = np.repeat(fa_s[starts[lo:hi]], sp) + within
        ib = np.repeat(fb_s[starts[lo:hi]], sp) + within
        terms = np.empty((len(ia), 3))
        z = np.vecdot(fr.ground[ia], fr.ground[ib]) + J * (np.conj(fr.mean_ground[ia]) * fr.mean_ground[ib])
        terms[:, 0], terms[:, 1] = z.real, z.imag   # sum(xa xb + za zb), sum(xa zb - za xb); the means' in float64
        terms[:, 2] = np.einsum("ij,ij->i", fr.heights[ia], fr.heights[ib])
        terms[:, 2] += J * (fr.mean_height[ia] * fr.mean_height[ib])
        p0 = starts[lo]
        p1 = starts[hi] if hi < len(starts) else n
        pr = run[p0:p1]
        at = base[pr - lo] + (fa_s[p0:p1] - fa_s[starts[pr]])     # each pair's first frame pair in the batch
        w = _window_sums(terms, at, k)
        den[p0:p1], num[p0:p1], yy[p0:p1] = w[:, 0], w[:, 1], w[:, 2]
        lo = hi
    r, c = r[order], c[order]
    ca, cb = fr.centroid[r], fr.centroid[c]
    den -= P * (ca[:, 0] * cb[:, 0] + ca[:, 1] * cb[:, 1])
    num -= P * (ca[:, 0] * cb[:, 1] - ca[:, 1] * cb[:, 0])
    return order, aligned_rms(sq[r] + sq[c], yy, num, den, P)


def _window_sums(terms: np.ndarray, at: np.ndarray, k: int) -> np.ndarray:
    """``terms[at] + terms[at + 1] + ... + terms[at + k - 1]`` (rows) from sums of runs of
    2, 4, 8, ... neighbours, one gather per binary digit of ``k``: the same bits however the
    terms are batched (a running sum's differences would lose digits over a long batch and
    depend on where it starts)."""
    out, done, runs, size = None, 0, terms, 1
    while True:
        if k & size:
            part = runs[at + done]
            out = part.copy() if out is None else out + part
            done += size
        if 2 * size > k:
            return out
        runs = runs[:-size] + runs[size:]        # sums of 2 size neighbours
        size *= 2


def _rotate(xz: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Rotate ground coordinates (n, P, 2) by ``theta`` (n,) about Y, the convention of
    :class:`~motiongraph.graph.Transition`: ``x' = x cos + z sin``, ``z' = -x sin + z cos``."""
    c, s = np.cos(theta)[:, None], np.sin(theta)[:, None]
    x, z = xz[..., 0], xz[..., 1]
    return np.stack([x * c + z * s, -x * s + z * c], axis=-1)


def _turn_onto(ref_xz: np.ndarray, xz: np.ndarray) -> np.ndarray:
    """Angles (n,) that best rotate each centred cloud ``xz`` (n, P, 2) onto ``ref_xz`` (P, 2)."""
    num = xz[..., 1] @ ref_xz[:, 0] - xz[..., 0] @ ref_xz[:, 1]
    den = xz[..., 0] @ ref_xz[:, 0] + xz[..., 1] @ ref_xz[:, 1]
    return np.arctan2(num, den)


def _range_min_table(v: np.ndarray, longest: int) -> np.ndarray:
    """Sparse table for range minima of ``v`` (n,): row ``j`` holds the minimum of each run
    of ``2^j`` entries from there on (fewer at the end), for runs up to ``longest``; one
    more column of inf at the end, which an empty range's look-ups land on."""
    levels = max(1, int(longest).bit_length())
    n = len(v)
    T = np.empty((levels, n + 1))
    T[0, :n] = v
    T[0, n] = np.inf
    for j in range(1, levels):
        h = 1 << (j - 1)
        T[j] = T[j - 1]
        np.minimum(T[j, :-h], T[j - 1, h:], out=T[j, :-h])
    return T


def _floor_log2(longest: int) -> np.ndarray:
    """``floor(log2(s))`` for ``s = 0 .. longest`` (0 at 0): the sparse table's level of a
    range of ``s`` entries."""
    out = np.zeros(int(longest) + 1, dtype=np.int64)
    out[1:] = np.log2(np.arange(1, int(longest) + 1)).astype(np.int64)
    return out


def _range_min(T: np.ndarray, lo: np.ndarray, hi: np.ndarray, log2: np.ndarray) -> np.ndarray:
    """Minimum of entries ``lo .. hi - 1`` of the table's values (inf where empty): two
    overlapping runs of the largest power of two that fits. ``log2``: :func:`_floor_log2`
    up to the longest range asked (at most the table's ``longest``)."""
    span = hi - lo
    j = log2[span]
    out = np.minimum(T[j, lo], T[j, hi - (1 << j)])     # lo <= n and hi - 1 >= -1: the inf column
    out[span == 0] = np.inf
    return out


def _beaten_on_diagonal(R: np.ndarray, C: np.ndarray, D: np.ndarray) -> np.ndarray:
    """Which of the points ``(R[n], C[n])`` (values ``D[n]``) have a smaller point next to them
    along their diagonal, ``(R - 1, C - 1)`` or ``(R + 1, C + 1)``, found as the point just
    before or after them in the given order (pairs ordered along their diagonals, as
    :func:`_pair_distances` computes them, find them all; any order finds a part). Such a
    point is no local minimum: a walk's costs run along diagonals, so this O(n) test,
    before any sort, leaves about one point in ten to :func:`_local_minima`."""
    out = np.zeros(len(D), dtype=bool)
    if len(D) < 2:
        return out
    nb = (R[1:] == R[:-1] + 1) & (C[1:] == C[:-1] + 1)
    out[1:] = nb & (D[:-1] < D[1:])
    out[:-1] |= nb & (D[1:] < D[:-1])
    return out


def _local_minima(R: np.ndarray, C: np.ndarray, D: np.ndarray, reach: int, decide=None) -> np.ndarray:
    """Which of the points ``(R[n], C[n])`` (distinct integer positions of a sparse image,
    values ``D[n]``) are at most every point within ``reach`` of them in both coordinates
    (ties kept): the minimum filter of :func:`~motiongraph.graph.minima_below` over
    ``2 reach + 1`` squares, where the points left out are infinite.

    Range minima over the points sorted by row then column (a sparse table,
    :func:`_range_min_table`): first along each point's own row, then its diagonal (a walk's
    costs run along diagonals: of a chunk's under-threshold pairs about 40% are least along
    their row, 3.5% also along their diagonal), then its column, and those that survive all
    three against every row within reach. Points of different clip pairs must lie more than
    ``reach`` apart (the caller spaces the clips so). ``decide`` (n,) bool: the points to
    test (default all); the others only compete, and are False in the result.
    """
    n = len(D)
    if n == 0:
        return np.zeros(0, dtype=bool)
    R, C = np.asarray(R, dtype=np.int64), np.asarray(C, dtype=np.int64)
    width = 2 * reach + 1

    def sorted_by(major, minor, kind=None):
        stride = int(minor.max()) + reach + 1           # a row's reach never meets the next row
        key = major * stride + minor
        order = np.argsort(key, kind=kind)              # the keys are distinct: any sort gives this order
        return key[order], order, stride

    log2 = _floor_log2(width)          # distinct keys: a range of 2 reach + 1 holds at most that many

    def near(keys, T, centre_keys):
        lo = np.searchsorted(keys, centre_keys - reach, side="left")
        hi = np.searchsorted(keys, centre_keys + reach, side="right")
        return _range_min(T, lo, hi, log2)

    rk, ro, rs = sorted_by(R, C)                       # work in row order: sorted needles search fast
    v = D[ro]
    Tr = _range_min_table(v, width)
    idx = np.arange(n) if decide is None else np.flatnonzero(np.asarray(decide, dtype=bool)[ro])
    idx = idx[v[idx] <= near(rk, Tr, rk[idx])]           # the least along its row
    # along its diagonal (where the costs run: points come ordered along diagonals, runs that
    # a merge sort takes as they are, 40% faster than quicksort here), then its column
    for major, minor, kind in ((C - R, R, "stable"), (C, R, None)):
        keys, order, stride = sorted_by(major - major.min(), minor, kind)
        T = _range_min_table(D[order], width)
        at = ro[idx]
        needles = (major[at] - major.min()) * stride + minor[at]
        by = np.argsort(needles)
        least = np.empty(len(idx), dtype=bool)
        least[by] = v[idx[by]] <= near(keys, T, needles[by])
        idx = idx[least]
    for d in sorted(range(-reach, reach + 1), key=abs)[1:]:   # every other row within reach, nearest first
        if not len(idx):
            break
        idx = idx[v[idx] <= near(rk, Tr, rk[idx] + d * rs)]   # a point beaten is out (most by rows +-1)
    ok = np.zeros(n, dtype=bool)
    ok[idx] = True
    out = np.empty(n, dtype=bool)
    out[ro] = ok
    return out


class CandidateSearch:
    """Transition search through nearest neighbours of canonical pose features.

    Parameters
    ----------
    n_components : PCA dimensions of the index.
    slack : radius of the query as a multiple of the threshold (>= 1).
    sample : windows the reference pose and the PCA are fitted on.
    chunk : queries per radius-query batch, or None (default): as many as keep a chunk's
        candidate pairs near :data:`PAIRS_PER_CHUNK` on average, from the index's
        :meth:`neighbour_share`, between 64 and 1024. Each chunk also measures a halo of
        ``separation`` rows each side, so larger chunks do less work: measured on the 32x
        walking library (2 threads), 1024 against 256 took the search from 121 to 115 s
        for 0.3 GB more; on a million windows 1024 would hold about ten times the pairs.
    random_state : seed of the sample, so a build is reproducible.

    References
    ----------
    L. Kovar, M. Gleicher, F. Pighin, "Motion Graphs", SIGGRAPH 2002, section 3.1 (the
    distance); the index is this project's.
    """

    def __init__(self, n_components: int = 24, slack: float = 1.1, sample: int = 20000, chunk: int | None = None,
                 random_state: int = 0):
        if not (is_whole(n_components) and n_components >= 1):
            raise LibraryError(f"CandidateSearch: n_components must be a positive integer, got {n_components!r}")
        if not (is_real(slack) and slack >= 1.0):
            raise LibraryError(f"CandidateSearch: slack must be a number >= 1, got {slack!r}")
        if not is_whole(sample) or sample < 1:
            raise LibraryError(f"CandidateSearch: sample must be a positive integer, got {sample!r}")
        if chunk is not None and not (is_whole(chunk) and chunk >= 1):
            raise LibraryError(f"CandidateSearch: chunk must be a positive integer or None, got {chunk!r}")
        self.n_components, self.slack, self.sample = int(n_components), float(slack), int(sample)
        self.chunk, self.random_state = None if chunk is None else int(chunk), int(random_state)
        self.stats_: SearchStats | None = None
        self.index_: _Index | None = None
        self._shares: dict = {}

    # -- the index ---------------------------------------------------------------------
    def fit(self, features: list, threshold: float) -> "CandidateSearch":
        """Index every window of ``features`` (one :class:`~motiongraph.graph.Features` per
        clip, None: not searched) for radius queries at ``slack * threshold``.

        Each window's cloud is turned about Y onto a reference (generalised Procrustes over a
        sample of windows), RMS-scaled and projected on the sample's principal components,
        clip by clip: the index holds (windows, components) floats, never every window's
        whole cloud a second time."""
        from sklearn.decomposition import PCA
        from sklearn.neighbors import NearestNeighbors

        present = [n for n, f in enumerate(features) if f is not None]
        if not present:
            raise LibraryError("no clips to index")
        counts = np.array([len(features[n].y) for n in present])
        clip_of = np.repeat(np.array(present), counts)
        first = np.repeat(np.cumsum(counts) - counts, counts)
        win = np.arange(len(clip_of)) - first
        N, P = len(clip_of), features[present[0]].y.shape[1]
        rng = np.random.default_rng(self.random_state)
        pick = np.sort(rng.choice(N, size=min(N, self.sample), replace=False))
        xz, y, _, _ = _gather(features, clip_of[pick], win[pick])
        ref = xz[0]
        for _ in range(3):                      # generalised Procrustes: align, average, repeat
            ref = _rotate(xz, _turn_onto(ref, xz)).mean(axis=0)

        def canonical(xz, y):                   # (n, 3P) float32, RMS units
            feat = np.concatenate([_rotate(xz, _turn_onto(ref, xz)).reshape(len(xz), -1), y], axis=1)
            return (feat / np.sqrt(P)).astype(np.float32)

        d = min(self.n_components, 3 * P, len(pick))
        pca = PCA(n_components=d, svd_solver="full", random_state=self.random_state).fit(canonical(xz, y))
        del xz, y
        Z = np.concatenate([pca.transform(canonical(features[n].xz.astype(np.float64), features[n].y))
                            for n in present]).astype(np.float32)
        sq = np.concatenate([features[n].sq for n in present])
        self.index_ = _Index(features=features, clip_of=clip_of, win=win, last=np.repeat(counts - 1, counts),
                             frames=_frames_of(features, present), sq=sq, Z=Z,
                             nn=NearestNeighbors(radius=self.slack * threshold).fit(Z), threshold=float(threshold),
                             components=int(d), explained=float(pca.explained_variance_ratio_.sum()))
        self._shares = {}
        return self

    def neighbour_share(self, probes: int = 8, size: int = 256) -> float:
        """Estimated share of all windows that ``size`` consecutive queries must be compared
        with (the union of their neighbours), from ``probes`` runs of queries spread over the
        index: near 1 the search costs what the exhaustive one does. (``size`` is fixed, not
        the query chunk, so the share, and the choice made from it, do not depend on how the
        search is batched.)"""
        ix = self._fitted()
        if (probes, size) not in self._shares:      # the index is fixed once fitted: measured once
            starts = np.linspace(0, max(0, len(ix.Z) - size), num=min(probes, max(1, len(ix.Z) // size)))
            shares = []
            for lo in starts.astype(int):
                nb = ix.nn.radius_neighbors(ix.Z[lo:lo + size], return_distance=False)
                shares.append(len(np.unique(np.concatenate(nb))) / len(ix.Z) if len(nb) else 0.0)
            self._shares[(probes, size)] = float(np.mean(shares))
        return self._shares[(probes, size)]

    def query_chunk(self) -> int:
        """Queries per chunk: ``chunk`` as given, else chosen from the index so that a
        chunk's candidate pairs (its queries times the share of the windows from its own on
        that each meets) average about :data:`PAIRS_PER_CHUNK`, between 64 and 1024."""
        if self.chunk is not None:
            return self.chunk
        n = len(self._fitted().Z)
        pairs_per_query = max(self.neighbour_share() * n / 2, 1.0)
        return int(np.clip(PAIRS_PER_CHUNK // pairs_per_query, 64, 1024))

    def transitions(self, features: list | None = None, *, threshold: float | None = None, separation: int = 8,
                    min_gap: int = 30, allowed=None, threads: int | None = None, progress=None) -> list:
        """The transitions :func:`motiongraph.graph.find_transitions` finds, from candidates.

        ``features`` and ``threshold`` as :meth:`fit` (omitted: the fitted index);
        ``allowed(a, b)`` -> bool over clip indices (default all pairs); ``threads`` as
        :func:`~motiongraph.graph.blas_parallel`; ``progress(done, total)`` in query chunks.
        Sets ``stats_`` (:class:`SearchStats`).
        """
        if features is not None:
            self.fit(features, threshold)
        from sklearn.base import clone
        ix = self._fitted()
        features, threshold = ix.features, ix.threshold
        pair_ok = None
        if allowed is not None:
            pair_ok = np.array([[bool(allowed(a, b)) for b in range(len(features))] for a in range(len(features))])
        clip_of, win, last = ix.clip_of, ix.win, ix.last
        not_first, not_last = win >= 1, win < last

        N = len(ix.Z)

        def chunk(lo):
            # Kovar's distance is symmetric, so each unordered pair of windows is measured
            # once, in the chunk of its lower window: the query rows lo..hi-1 with a halo of
            # `separation` rows each side, their neighbours from lo - separation on (a pair's
            # local minimum test looks `separation` windows each way). From them the chunk
            # decides the minima of its rows against every column from lo on (r, c), and of
            # every later row against its columns (c, r), transposed; pairs with an earlier
            # column were decided by that column's chunk.
            hi = min(lo + size, N)
            qlo, qhi = max(0, lo - separation), min(N, hi + separation)
            # only columns from qlo on are wanted: query those alone (half the query's work)
            nb = clone(ix.nn).fit(ix.Z[qlo:]).radius_neighbors(ix.Z[qlo:qhi], return_distance=False)
            sizes = np.fromiter((len(x) for x in nb), dtype=np.int64, count=len(nb))
            r = np.repeat(np.arange(qlo, qhi), sizes)      # ascending: a row's values are repeated, not gathered
            c = np.concatenate(nb).astype(np.int64) + qlo if len(nb) else np.zeros(0, np.int64)
            clip_r = np.repeat(clip_of[qlo:qhi], sizes)
            clip_c = clip_of[c]
            # windows of one clip are consecutive indices: their gap is |r - c|
            far = (clip_r != clip_c) | (np.abs(r - c) >= min_gap)
            ok = far if pair_ok is None else far & pair_ok[clip_r, clip_c]
            ok_t = far if pair_ok is None else far & pair_ok[clip_c, clip_r]
            fwd = ok & np.repeat(not_first[qlo:qhi], sizes) & not_last[c]   # leave A after frame 0; B's next exists
            bwd = ok_t & not_first[c] & np.repeat(not_last[qlo:qhi], sizes)  # the same pair the other way round
            bwd &= c >= hi - separation                               # (c, r) rows from the later chunks on
            mine = (r >= lo) & (r < hi)
            own_fwd = mine & (c >= lo)              # decided here: this chunk's rows, columns from lo on
            own_bwd = mine & (c >= hi)              # and, transposed, later rows against its columns
            n_cand = int((fwd & own_fwd).sum() + (bwd & own_bwd).sum())
            use = fwd | bwd
            # the four flags travel as the bits of one byte through the selections and the reorder
            flags = (fwd.view(np.uint8) | (bwd.view(np.uint8) << 1) | (own_fwd.view(np.uint8) << 2)
                     | (own_bwd.view(np.uint8) << 3))
            r, c, flags = r[use], c[use], flags[use]
            if not len(r):
                if tick is not None:
                    tick()
                return None, n_cand, 0
            order, D = _pair_distances(ix.frames, ix.sq, r, c)
            r, c, flags = r[order], c[order], flags[order]
            fwd, bwd, own_fwd, own_bwd = ((flags & (1 << b)) != 0 for b in range(4))
            under = D < threshold
            gap = separation + 1                         # clips spaced apart: no reach crosses one
            found, n_under = [], 0
            for rows, cols, mask, owned in ((r, c, fwd & under, own_fwd), (c, r, bwd & under, own_bwd)):
                rr, cc, dd, own = rows[mask], cols[mask], D[mask], owned[mask]
                # every pair within `separation` of an own pair is among these
                # decided: own pairs no diagonal neighbour beats (one in ten); all compete
                decide = own & ~_beaten_on_diagonal(rr, cc, dd)
                pick = _local_minima(rr + gap * clip_of[rr], cc + gap * clip_of[cc], dd, separation, decide)
                n_under += int(own.sum())
                ends = (clip_of[rr[pick]], win[rr[pick]], clip_of[cc[pick]], win[cc[pick]])
                found.append(ends + costs_among(features, *ends))
            if tick is not None:
                tick()
            return [np.concatenate(x) for x in zip(*found)], n_cand, n_under

        size = self.query_chunk()
        starts = range(0, N, size)
        tick = _ticker(progress, len(starts))
        parts = blas_parallel(chunk, starts, threads)
        # each chunk's transitions as arrays: ordered by (a, i, b, j) in numpy, made records once
        cols = [np.concatenate(x) for x in zip(*(p[0] for p in parts if p[0] is not None))]
        out = []
        if cols and len(cols[0]):
            a, i, b, w, cost, al = cols
            o = np.lexsort((w, b, i, a))
            k = features[int(a[0])].k
            for lo in range(0, len(o), 1 << 16):     # in slices: the lists made on the way stay small
                s = o[lo:lo + (1 << 16)]
                out.extend(_records(a[s], i[s], b[s], w[s], k, cost[s], al[s]))
        self.stats_ = SearchStats(N, sum(p[1] for p in parts), sum(p[2] for p in parts), len(out), ix.components,
                                  ix.explained, size)
        return out

    def _fitted(self) -> "_Index":
        ix = getattr(self, "index_", None)
        if ix is None:
            raise LibraryError("CandidateSearch: call fit(features, threshold) first")
        return ix


def recall(found: list, exhaustive: list) -> float:
    """Share of the exhaustive search's transitions ``(a, i, b, j)`` that ``found`` has."""
    ref = {(t.a, t.i, t.b, t.j) for t in exhaustive}
    if not ref:
        return 1.0
    got = {(t.a, t.i, t.b, t.j) for t in found}
    return len(ref & got) / len(ref)
