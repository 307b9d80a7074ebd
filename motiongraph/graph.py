"""Motion graphs: transitions between clips, and the graph of clip pieces they connect.

After Kovar, Gleicher and Pighin, *Motion Graphs* (SIGGRAPH 2002), section 3.

**Distance.** Frame ``i`` of clip A and frame ``j`` of clip B are compared through
point clouds: the world positions of the joints over a window of ``k`` frames (about a
third of a second), the ``k`` frames starting at ``A_i`` against the ``k`` frames ending at
``B_j``, after the rigid 2D transform (a rotation ``theta`` about Y and a translation on
the ground) that best aligns them. With each window's ground coordinates centred on their
own centroid the optimum is closed form::

    num = sum(x z' - z x'),   den = sum(x x' + z z'),   theta = atan2(num, den)
    D   = sum (y - y')^2 + sum |q|^2 + sum |q'|^2 - 2 sqrt(num^2 + den^2)

(``q`` the centred ground coordinates), and the translation maps B's centroid, rotated,
onto A's. The sums are dot products, so a whole block of frame pairs is three matrix
products (:func:`distance_block`). Between two whole clips the window sums are sums along
the diagonals of per-frame (or few-frame) products, less the centroids' share
(:func:`clip_distances`): the same distances from products a window-length narrower.
Distances are reported as RMS metres, ``sqrt(D / points)``.

**Candidates.** Local minima of each clip pair's distance image (non-maximum suppression
over ``separation`` seconds) below a threshold: absolute (metres), or by default relative
to the library itself, a multiple of the median over clips of each clip's best cyclic
(self) transition, so the threshold follows the motion type.

**Graph.** Nodes are frame ranges of clips cut at transition points; edges are the
original continuations (cost 0) and the transitions (cost = distance). A transition
``(A, i, B, j)`` plays A up to ``i - 1``, then ``k`` blended frames, then B from ``j + 1``.
:func:`prune` keeps the largest strongly connected component (of the nodes with chosen
categories), so no walk can reach a dead end.
"""
from __future__ import annotations

from functools import partial
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy.ndimage import minimum_filter1d

from .errors import LibraryError

if TYPE_CHECKING:                   # networkx is imported where a graph is made
    import networkx as nx

__all__ = ["Features", "Slices", "Transition", "window_features", "distance_block", "clip_distances", "alignment", "find_transitions",
           "build_graph", "prune", "relative_threshold", "align_point_clouds"]


class Features(NamedTuple):
    """Window point clouds of one clip: centred ground coordinates ``xz`` (n, P, 2), heights
    ``y`` (n, P), centroids (n, 2), squared norms (n,), the ground coordinates' own squared
    norms (n,) as the exact costs sum them (numpy's pairwise sum over each window's float64
    values, :func:`_costs_and_alignments`); window ``w`` covers frames ``w .. w + k - 1``."""

    xz: np.ndarray
    y: np.ndarray
    centroid: np.ndarray
    sq: np.ndarray
    k: int
    sq_ground: np.ndarray


class Slices(NamedTuple):
    """A clip's points over every run of ``width`` frames (n = T - width + 1 rows), ground
    coordinates taken from ``origin`` (2,) (the mean window centroid, so nothing large
    cancels): ground (n, 2 width J), the same turned a quarter so that products give
    ``x z' - z x'`` (n, 2 width J), and heights (n, width J)."""

    ground: np.ndarray
    turned: np.ndarray
    heights: np.ndarray
    width: int
    origin: np.ndarray


class Transition(NamedTuple):
    """A transition from frame ``i`` of clip ``a`` to frame ``j`` of clip ``b``: RMS cost
    (m) and the 2D transform (``theta`` radians about Y, ``tx``, ``tz`` metres) that maps
    B's coordinates onto A's: ``p = Ry(theta) p' + (tx, 0, tz)``."""

    a: int
    i: int
    b: int
    j: int
    cost: float
    theta: float
    tx: float
    tz: float


def window_features(positions: np.ndarray, k: int, joints=None, dtype=np.float64) -> Features:
    """Point-cloud features of every ``k``-frame window of one clip's world positions (T, J, 3)."""
    p = positions if joints is None else positions[:, joints]
    T = len(p)
    if T < k:
        raise LibraryError(f"a clip of {T} frames is shorter than the {k}-frame transition window")
    w = sliding_window_view(p, k, axis=0)                   # (n, J, 3, k)
    w = np.moveaxis(w, -1, 1).reshape(T - k + 1, -1, 3)    # (n, k*J, 3), frame-major
    c = w[:, :, [0, 2]].mean(axis=1)
    xz = (w[:, :, [0, 2]] - c[:, None]).astype(dtype)
    y = np.ascontiguousarray(w[:, :, 1]).astype(dtype)
    sq = (np.einsum("npc,npc->n", xz, xz, dtype=np.float64) + np.einsum("np,np->n", y, y, dtype=np.float64))
    return Features(xz, y, c, sq, int(k), _ground_sq(np.asarray(xz, dtype=np.float64)))


def _ground_sq(xz: np.ndarray) -> np.ndarray:
    """Each window's ``sum(x^2 + z^2)`` (n,) from its float64 ground coordinates (n, P, 2),
    summed as the exact costs sum them: the same bits for a window alone or among many."""
    return np.sum((xz * xz).reshape(len(xz), -1), axis=-1)


def distance_block(fa: Features, fb: Features) -> np.ndarray:
    """RMS distance (m) between every window of A and every window of B, aligned: (na, nb).

    Entry ``[i, w]`` compares A's frames ``i..i+k-1`` with B's frames ``w..w+k-1`` (the
    window ending at ``j = w + k - 1``).
    """
    na, P = fa.y.shape
    A = fa.xz.reshape(na, -1)
    B = fb.xz.reshape(len(fb.xz), -1)
    Brot = np.stack([fb.xz[:, :, 1], -fb.xz[:, :, 0]], axis=-1).reshape(len(fb.xz), -1)
    den = A @ B.T
    num = A @ Brot.T
    yy = fa.y @ fb.y.T
    return aligned_rms(fa.sq[:, None] + fb.sq[None, :], yy, num.astype(np.float64), den.astype(np.float64), P)


def aligned_rms(sq, yy, num, den, points: int) -> np.ndarray:
    """Kovar's aligned RMS distance (m) from a window pair's sums (arrays that broadcast):
    ``sq`` both clouds' squared norms, ``yy`` the heights' products, ``num`` and ``den`` the
    ground sums of the closed-form turn (module docstring), over ``points`` points each."""
    D = sq - 2.0 * yy - 2.0 * np.sqrt(num * num + den * den)
    return np.sqrt(np.maximum(D, 0.0) / points)


def _shift_width(k: int) -> int:
    """Frames per product in :func:`clip_distances`: a ``k``-frame window is summed from
    ``k / r`` products of ``r``-frame slices (``r`` divides ``k``, near ``sqrt(k) / 1.5``).
    Measured on eight shipped clips, one thread, against whole-window products: ``k = 10``
    (30 fps) 0.044 s with r = 2 (0.049 one frame, 0.107 whole windows); ``k = 40`` (120 fps)
    1.30 s with r = 4 (2.39 one frame, 5.24 whole windows)."""
    r = max(1, min(int(k), int(round(np.sqrt(k) / 1.5))))
    while k % r:
        r -= 1
    return r


def clip_slices(f: Features, width: int | None = None) -> Slices:
    """:class:`Slices` of a whole clip's :class:`Features`, ``width`` frames each (default
    :func:`_shift_width`), its frames read back from the windows: frame ``t`` is the first
    frame of window ``t``, the last ``k - 1`` frames those of the last window."""
    n, P = f.y.shape
    k = f.k
    J = P // k
    origin = f.centroid.mean(axis=0)
    xz = np.concatenate([f.xz[:, :J], f.xz[-1, J:].reshape(k - 1, J, 2)]).astype(np.float64)
    xz += np.concatenate([f.centroid, np.repeat(f.centroid[-1:], k - 1, axis=0)])[:, None] - origin
    y = np.concatenate([f.y[:, :J], f.y[-1, J:].reshape(k - 1, J)]).astype(np.float64)
    frames = np.concatenate([xz, y[..., None]], axis=-1)[..., [0, 2, 1]]      # (T, J, 3), x y z
    r = _shift_width(k) if width is None else int(width)
    T = len(frames)
    w = np.moveaxis(sliding_window_view(frames, r, axis=0), -1, 1).reshape(T - r + 1, -1, 3)
    g = np.ascontiguousarray(w[:, :, [0, 2]]).reshape(T - r + 1, -1)
    turned = np.ascontiguousarray(np.stack([w[:, :, 2], -w[:, :, 0]], axis=-1)).reshape(T - r + 1, -1)
    return Slices(g, turned, np.ascontiguousarray(w[:, :, 1]), int(r), origin)


def clip_distances(fa: Features, fb: Features, sa: Slices | None = None, sb: Slices | None = None,
                   rows: tuple | None = None) -> np.ndarray:
    """RMS distance (m) between every window of clip A and every window of clip B,
    aligned: (na, nb), as :func:`distance_block` but from products of a few frames.

    A window's sum ``sum_p a_p . b_p`` over its ``k`` frames is a sum along a diagonal of
    the frame-by-frame products, and with centred points
    ``sum (a - ca) . (b - cb) = sum a . b - P ca . cb``; ground coordinates are taken from
    each clip's mean ground point so nothing large cancels. The products are ``k / r``
    times narrower than whole windows' (:func:`_shift_width`). ``sa`` and ``sb`` are the
    clips' :func:`clip_slices` (made here when not given); ``rows`` ``(lo, hi)`` limits A to
    its windows ``lo .. hi - 1`` (the result is then (hi - lo, nb)).
    """
    if fa.k != fb.k:
        raise LibraryError(f"windows of {fa.k} and {fb.k} frames cannot be compared")
    sa = clip_slices(fa) if sa is None else sa
    sb = clip_slices(fb) if sb is None else sb
    k, r = fa.k, sa.width
    if sb.width != r or not 1 <= r <= k or k % r:
        raise LibraryError(f"slices of {r} and {sb.width} frames cannot sum windows of {k} frames (a divisor of "
                           f"{k} for both)")
    lo, hi = (0, len(fa.sq)) if rows is None else (int(rows[0]), int(rows[1]))
    if not 0 <= lo < hi <= len(fa.sq):
        raise LibraryError(f"rows {lo}..{hi} outside the clip's {len(fa.sq)} windows")
    na, nb, P = hi - lo, len(fb.sq), fa.y.shape[1]
    ga, ya = sa.ground[lo:hi + k - r], sa.heights[lo:hi + k - r]
    gb, tb, yb = sb.ground, sb.turned, sb.heights
    M = np.empty((3, len(ga), len(gb)))
    np.matmul(ga, gb.T, out=M[0])
    np.matmul(ga, tb.T, out=M[1])
    np.matmul(ya, yb.T, out=M[2])
    S = M[:, :na, :nb].copy()
    for q in range(1, k // r):
        S += M[:, q * r:q * r + na, q * r:q * r + nb]
    del M
    ca = fa.centroid[lo:hi] - sa.origin
    cb = fb.centroid - sb.origin
    S[0] -= P * (ca @ cb.T)
    S[1] -= P * (ca @ np.stack([cb[:, 1], -cb[:, 0]], axis=-1).T)
    np.square(S[0], out=S[0])
    np.square(S[1], out=S[1])
    S[0] += S[1]
    np.sqrt(S[0], out=S[0])
    D = S[2]
    D += S[0]
    D *= -2.0
    D += fa.sq[lo:hi, None]
    D += fb.sq[None, :]
    np.maximum(D, 0.0, out=D)
    D /= P
    return np.sqrt(D, out=D)


def align_point_clouds(p: np.ndarray, q: np.ndarray, w=None):
    """The rigid 2D transform ``(theta, x0, z0)`` minimising ``sum w |p - T q|^2`` for point
    clouds (N, 3), ``T q = (x cos + z sin + x0, y, -x sin + z cos + z0)`` (atan2, not atan).
    """
    p = np.asarray(p, float).reshape(-1, 3)
    q = np.asarray(q, float).reshape(-1, 3)
    w = np.ones(len(p)) if w is None else np.asarray(w, float).reshape(-1)
    W = w.sum()
    xb, zb = (w * p[:, 0]).sum(), (w * p[:, 2]).sum()
    xq, zq = (w * q[:, 0]).sum(), (w * q[:, 2]).sum()
    num = (w * (p[:, 0] * q[:, 2] - q[:, 0] * p[:, 2])).sum() - (xb * zq - xq * zb) / W
    den = (w * (p[:, 0] * q[:, 0] + p[:, 2] * q[:, 2])).sum() - (xb * xq + zb * zq) / W
    theta = float(np.arctan2(num, den))
    c, s = np.cos(theta), np.sin(theta)
    x0 = (xb - xq * c - zq * s) / W
    z0 = (zb + xq * s - zq * c) / W
    return theta, float(x0), float(z0)


def _gather(features: list, clips, windows):
    """Window clouds of many clips at once: ground coordinates (n, P, 2) and heights (n, P)
    as float64, centroids (n, 2) and the ground coordinates' squared norms (n,), of windows
    ``windows[n]`` of clips ``clips[n]``."""
    clips, windows = np.atleast_1d(clips), np.atleast_1d(windows)
    n = len(clips)
    f0 = features[int(clips[0])] if n else None
    P = 0 if f0 is None else f0.y.shape[1]
    xz, y, cen, sqg = np.empty((n, P, 2)), np.empty((n, P)), np.empty((n, 2)), np.empty(n)
    order = np.argsort(clips, kind="stable")
    cuts = np.flatnonzero(np.diff(clips[order])) + 1
    for sel in np.split(order, cuts) if n else []:
        f, at = features[int(clips[sel[0]])], windows[sel]
        xz[sel], y[sel], cen[sel], sqg[sel] = f.xz[at], f.y[at], f.centroid[at], f.sq_ground[at]
    return xz, y, cen, sqg


def _costs_and_alignments(a, ya, ca, sa, b, yb, cb, sb):
    """Kovar's RMS distances (n,) and the alignments ``(theta, tx, tz)`` (n, 3) of window
    pairs from their gathered clouds (:func:`_gather`; ``sa``, ``sb`` the clouds' ground
    squared norms, :func:`_ground_sq`), with numpy's own pairwise sums along each window, not
    BLAS: the same bits in any process, batch and number of BLAS threads."""
    num = np.sum(a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0], axis=-1)
    den = np.sum(a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1], axis=-1)
    D = (sa + sb) + np.sum((ya - yb) ** 2, axis=-1) - 2.0 * np.sqrt(num * num + den * den)
    theta = np.arctan2(num, den)
    c, s = np.cos(theta), np.sin(theta)
    bx, bz = cb[:, 0], cb[:, 1]
    al = np.stack([theta, ca[:, 0] - (c * bx + s * bz), ca[:, 1] - (c * bz - s * bx)], axis=-1)
    return np.sqrt(np.maximum(D, 0.0) / max(ya.shape[-1], 1)), al


def _one_clip(f: Features, i):
    i = np.atleast_1d(i)
    return f.xz[i].astype(np.float64), f.y[i].astype(np.float64), f.centroid[i], f.sq_ground[i]


def exact_distances(fa: Features, i, fb: Features, w) -> np.ndarray:
    """RMS distances (n,) of window pairs ``(i[n], w[n])`` with numpy's own pairwise sums
    along each window, not BLAS: the same bits in any process, batch and number of BLAS
    threads."""
    return _costs_and_alignments(*_one_clip(fa, i), *_one_clip(fb, w))[0]


def exact_distance(fa: Features, i: int, fb: Features, w: int) -> float:
    """RMS distance of one window pair (:func:`exact_distances`)."""
    return float(exact_distances(fa, i, fb, w)[0])


def alignments(fa: Features, i, fb: Features, w) -> np.ndarray:
    """``(theta, tx, tz)`` (n, 3) mapping B's windows ``w[n]`` onto A's windows ``i[n]``."""
    return _costs_and_alignments(*_one_clip(fa, i), *_one_clip(fb, w))[1]


def alignment(fa: Features, i: int, fb: Features, w: int):
    """``(theta, tx, tz)`` mapping B's window ``w`` onto A's window ``i``."""
    return tuple(float(v) for v in alignments(fa, i, fb, w)[0])


def _records(a, i, b, w, k, cost, al) -> list:
    al = np.asarray(al)
    make = partial(tuple.__new__, Transition)     # what Transition._make does, without a Python call each
    return list(map(make, zip(np.asarray(a).tolist(), np.asarray(i).tolist(), np.asarray(b).tolist(),
                              (np.asarray(w) + (k - 1)).tolist(), np.asarray(cost).tolist(), al[:, 0].tolist(),
                              al[:, 1].tolist(), al[:, 2].tolist())))


def transitions_at(fa: Features, a: int, i, fb: Features, b: int, w) -> list:
    """:class:`Transition` s from clip ``a``'s windows ``i`` to clip ``b``'s windows ``w``
    (arrays), with exact costs and alignments, computed together."""
    if len(i) == 0:
        return []
    cost, al = _costs_and_alignments(*_one_clip(fa, i), *_one_clip(fb, w))
    return _records(np.full(len(cost), int(a)), i, np.full(len(cost), int(b)), w, fa.k, cost, al)


#: window pairs whose clouds are gathered at a time by :func:`costs_among` (the gathered
#: clouds and their products stay in cache: 27% faster than 6,000 at once, the same bits)
_COST_BATCH = 2048


def costs_among(features: list, a, i, b, w):
    """The exact costs (n,) and alignments ``(theta, tx, tz)`` (n, 3) of window pairs of many
    clip pairs at once, from clips ``a[n]``'s windows ``i[n]`` to clips ``b[n]``'s windows
    ``w[n]`` (the same bits as :func:`transitions_at`, one clip pair at a time)."""
    a, i, b, w = (np.atleast_1d(np.asarray(x, dtype=np.int64)) for x in (a, i, b, w))
    cost, al = np.empty(len(a)), np.empty((len(a), 3))
    for lo in range(0, len(a), _COST_BATCH):
        s = slice(lo, lo + _COST_BATCH)
        cost[s], al[s] = _costs_and_alignments(*_gather(features, a[s], i[s]), *_gather(features, b[s], w[s]))
    return cost, al


def minima_below(D: np.ndarray, threshold: float, size: int, keep=None):
    """``(i, w)``: the entries of ``D`` (n, m) below ``threshold`` that are at most every
    entry of their ``size`` x ``size`` neighbourhood (edges padded with inf; non-finite
    entries and those ``keep(i, w)`` rejects count as inf).

    Only entries below the threshold can be such minima or beat one, so the row pass of
    the separable minimum filter runs on the rows that hold one and the column pass at
    the entries themselves: about 1% of a clip pair's entries are below a transition
    threshold, on a fifth of its rows.
    """
    i, w = np.nonzero(D < threshold)
    if keep is not None and len(i):
        ok = keep(i, w)
        i, w = i[ok], w[ok]
    if not len(i):
        return i, w
    rows, at = np.unique(i, return_inverse=True)
    sub = np.full((len(rows) + 1, D.shape[1]), np.inf)      # the last row stands for any other row
    v = D[i, w]
    sub[at, w] = v
    sub[:-1] = minimum_filter1d(sub[:-1], size, axis=1, mode="constant", cval=np.inf)
    h = size // 2
    row_of = np.full(D.shape[0] + 2 * h, len(rows))
    row_of[rows + h] = np.arange(len(rows))
    best = np.full(len(i), np.inf)
    for d in range(size):
        np.minimum(best, sub[row_of[i + d], w], out=best)
    ok = v <= best
    return i[ok], w[ok]


def relative_threshold(features: list, *, factor: float = 2.5, min_gap: int = 30) -> float:
    """``factor`` times the median over clips of each clip's best cyclic transition (RMS m)."""
    def best_cyclic(f):
        n = len(f.sq)
        s = clip_slices(f)
        step = _block_rows(n)
        best = np.inf
        for lo in range(0, n, step):                         # row blocks, as find_transitions
            hi = min(n, lo + step)
            D = clip_distances(f, f, s, s, rows=(lo, hi))
            i, w = np.ogrid[lo:hi, 0:n]
            D[np.abs(i - w) < min_gap] = np.inf                # too close in time
            best = min(best, float(np.min(D)))
        return best

    best = blas_parallel(best_cyclic, [f for f in features if len(f.y) > min_gap + 2])
    if not best:
        raise LibraryError("clips too short to measure the library's own transition costs")
    return factor * float(np.median(best))


def find_transitions(features: list, *, threshold: float, separation: int = 8, min_gap: int = 30,
                     pairs=None, threads: int | None = None, progress=None) -> list:
    """Candidate transitions among clips.

    Parameters
    ----------
    features : one :class:`Features` per clip (same ``k``; None for a clip not searched).
    threshold : RMS metres; only local minima below it are kept.
    separation : frames; minima closer than this in both clips are suppressed.
    min_gap : frames; within one clip, windows closer than this are not compared.
    pairs : optional iterable of ``(a, b)`` clip pairs to search (default all).
    threads : Python threads over clip pairs, BLAS held to one each (default: the usable
        CPUs; :func:`blas_parallel`). The result does not depend on it.
    progress : optional ``progress(done, total)`` in clip pairs, called as pairs finish.
    """
    present = [n for n, f in enumerate(features) if f is not None]
    if not present:
        return []
    pairs = [(a, b) for a in present for b in present] if pairs is None else list(pairs)
    slices = {n: clip_slices(features[n]) for n in sorted({n for p in pairs for n in p})}

    def one(pair):
        a, b = pair
        fa, fb = features[a], features[b]
        na, nb = len(fa.sq), len(fb.sq)
        step = _block_rows(nb, least=4 * separation + 8)      # the halo a small share of a block
        out = []
        for r0 in range(0, na, step):       # row blocks with a halo of the minima's reach: exact
            lo, hi = max(0, r0 - separation), min(na, r0 + step + separation)
            D = clip_distances(fa, fb, slices[a], slices[b], rows=(lo, hi))
            out += block_transitions(D, fa, a, fb, b, threshold=threshold, separation=separation,
                                     min_gap=min_gap, row0=lo, own=(r0, r0 + step))
        if tick is not None:
            tick()
        return out

    tick = _ticker(progress, len(pairs))
    out = [t for part in blas_parallel(one, pairs, threads) for t in part]
    out.sort(key=lambda t: (t.a, t.i, t.b, t.j))
    return out


def block_transitions(D: np.ndarray, fa: Features, a: int, fb: Features, b: int, *, threshold: float,
                      separation: int, min_gap: int, row0: int = 0, own: tuple | None = None) -> list:
    """The transitions of one clip pair from its distance image ``D`` (n, nb) (as
    :func:`clip_distances` makes it; its rows are A's windows ``row0 ..``): windows of one
    clip closer than ``min_gap`` left out, A left at ``i >= 1`` and B continued after its
    window (``j + 1`` must exist), local minima over ``2 separation + 1`` below
    ``threshold`` (:func:`minima_below`), with exact costs; only those of A's windows in
    ``own`` ``(start, stop)`` when given (a block of rows with a halo around it)."""
    nb = D.shape[1]
    if a == b:
        def keep(i, w):
            return (i + row0 >= 1) & (w < nb - 1) & (np.abs(i + row0 - w) >= min_gap)
    else:
        def keep(i, w):
            return (i + row0 >= 1) & (w < nb - 1)
    i, w = minima_below(D, threshold, 2 * separation + 1, keep)
    i = i + row0
    if own is not None:
        inside = (i >= own[0]) & (i < own[1])
        i, w = i[inside], w[inside]
    return transitions_at(fa, a, i, fb, b, w)


#: bytes of one clip pair's distance products at a time (longer clips are searched in row blocks)
BLOCK_BYTES = 256 << 20


def _block_rows(nb: int, least: int = 1) -> int:
    """Rows of A's windows a block may hold against B's ``nb`` windows: its products and their
    window sums, (3, rows, nb) float64 each, within :data:`BLOCK_BYTES`; at least ``least``."""
    return max(int(least), int(BLOCK_BYTES // (2 * 3 * 8 * max(int(nb), 1))))


def _ticker(progress, total: int):
    """A thread-safe ``tick()`` that calls ``progress(done, total)``, or None."""
    if progress is None:
        return None
    import threading
    lock, count = threading.Lock(), [0]

    def tick():
        with lock:
            count[0] += 1
            progress(count[0], total)
    return tick


def blas_parallel(fn, items, threads=None):
    """``[fn(x) for x in items]`` on ``threads`` Python threads (default: the usable CPUs),
    each doing its own matrix products with BLAS held to one thread, and OpenMP too (the
    scikit-learn neighbour queries of :mod:`motiongraph.candidates`: two threads each
    starting two OpenMP threads would be four on two cores).

    Many small products, as a transition search makes, spin OpenBLAS's own threads: under
    a competing load a 2-thread BLAS ran the shipped library's search 2x slower than 1
    thread. Coarse work per thread, one BLAS thread each, uses the free cores and yields
    the busy ones (``benchmarks/graph_build.py`` measures both, quiet and loaded). numpy
    releases the GIL in its products; results come back in the order of ``items``.
    """
    from threadpoolctl import threadpool_limits
    items = list(items)
    n = usable_cpus() if threads is None else max(1, int(threads))
    with threadpool_limits(1):
        if n == 1 or len(items) < 2:
            return [fn(x) for x in items]
        from concurrent.futures import ThreadPoolExecutor
        with ThreadPoolExecutor(max_workers=min(n, len(items))) as ex:
            return list(ex.map(fn, items))


def usable_cpus() -> int:
    """CPUs this process may run on."""
    import os
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:          # not on Linux
        return max(1, os.cpu_count() or 1)


def build_graph(clip_lengths, transitions, k: int, *, categories=None, styles=None) -> "nx.DiGraph":
    """Nodes ``(clip, start, stop)`` (frames ``start <= f < stop``) cut at transition points;
    edges ``kind="continue"`` (cost 0) and ``kind="transition"`` (the transition's cost,
    ``transition`` its record, ``blend`` k frames)."""
    cuts = [{0, int(n)} for n in clip_lengths]
    for t in transitions:
        cuts[t.a].add(t.i)
        cuts[t.b].add(t.j + 1)
    import networkx as nx          # imported when a graph is made, not with the package
    G = nx.DiGraph()
    starts = {}
    for c, cs in enumerate(cuts):
        cs = sorted(cs)
        for s, e in zip(cs[:-1], cs[1:]):
            if e > s:
                node = (c, s, e)
                G.add_node(node, clip=c, start=s, stop=e,
                           category=None if categories is None else categories[c],
                           style=None if styles is None else styles[c])
                starts[(c, s)] = node
        for s, m, e in zip(cs[:-2], cs[1:-1], cs[2:]):
            G.add_edge((c, s, m), (c, m, e), kind="continue", cost=0.0, blend=0)
    ends = {(n[0], n[2]): n for n in G.nodes}
    for t in transitions:
        src = ends.get((t.a, t.i))
        dst = starts.get((t.b, t.j + 1))
        if src is None or dst is None:
            continue
        if G.has_edge(src, dst) and G.edges[src, dst]["kind"] == "continue":
            continue
        if not G.has_edge(src, dst) or G.edges[src, dst]["cost"] > t.cost:
            G.add_edge(src, dst, kind="transition", cost=t.cost, blend=k, transition=t)
    return G


def prune(G: "nx.DiGraph", categories=None, styles=None) -> "nx.DiGraph":
    """The largest strongly connected component of the nodes whose category is in
    ``categories`` and style in ``styles`` (all when None): a copy, so walks never reach
    a dead end. Styles rarely connect to each other, so choosing one keeps its clips."""
    import networkx as nx
    nodes = [n for n, d in G.nodes(data=True) if (categories is None or d.get("category") in categories)
             and (styles is None or d.get("style") in styles)]
    if not nodes:
        return nx.DiGraph()
    sub = G if len(nodes) == G.number_of_nodes() else G.subgraph(nodes)    # a view is 4x slower to walk
    comp = max(nx.strongly_connected_components(sub), key=lambda c: (sum(n[2] - n[1] for n in c), len(c)))
    out = nx.DiGraph()              # what G.subgraph(comp).copy() makes, in the same order, without the view
    out.add_nodes_from((n, d) for n, d in G.nodes(data=True) if n in comp)
    out.add_edges_from((u, v, d) for u, v, d in G.edges(data=True) if u in comp and v in comp)
    return out
