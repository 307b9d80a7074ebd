"""Smooth displacement maps: coarse-to-fine B-spline fits (Lee and Shin 1999, section 4).

A constraint solver knows, frame by frame, how far each end effector must move (its
displacement from the captured pose). Applied frame by frame, that correction carries
every high-frequency wiggle of the capture's own jitter back into the limb, and snaps
where a constraint switches. Lee and Shin instead represent the displacement as a
hierarchy of uniform cubic B-splines: the coarsest level (knots ``coarsest`` frames
apart) is fitted by least squares to the per-frame displacement, each finer level (knot
spacing halved) to what the levels above leave, until every frame is within
``tolerance`` of the data; the map is the sum of the levels. Where the data are smooth a
coarse level already meets the tolerance and the finer ones add nothing; only where
they change fast (a plant's edge) do finer knots take part. What even the finest knots
(two frames apart) cannot follow, a step, is met by the residual's excess over the
tolerance, frame by frame, so the map is always within tolerance of the data.

Shapes: ``values`` (T, ...) per frame (metres for positions, radians for rotation
vectors); the fit is over the frame index, batched over every trailing axis (one
least-squares solve per level for all of them: scipy's B-spline design matrix,
:meth:`scipy.interpolate.BSpline.design_matrix`, and a banded Cholesky solve of its normal
equations, remembered per clip length and spacing).

References
----------
J. Lee and S. Y. Shin, "A hierarchical approach to interactive motion editing for
human-like figures", SIGGRAPH 1999.
S. Lee, G. Wolberg and S. Y. Shin, "Scattered data interpolation with multilevel
B-splines", IEEE TVCG 3(3), 1997.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.interpolate import BSpline
from scipy.linalg import cholesky_banded
from scipy.linalg.lapack import dpbtrs

from .errors import MotionGraphError
from .util import remembered

__all__ = ["DisplacementMap", "fit_displacement_map", "fit_displacement_maps"]

#: cubic B-splines
DEGREE = 3
#: the finest knot spacing, in frames: a cubic spline with a knot on every frame has more
#: coefficients than frames (no least-squares fit), and would reproduce any data, jitter
#: included (a per-frame fix again)
FINEST = 2


class DisplacementMap(NamedTuple):
    """A fitted displacement map (:func:`fit_displacement_map`): its values (T, ...) on
    every frame, the knot spacing of each level fitted (frames, coarsest first), and the
    largest per-frame residual norm left against the data (the data's units)."""

    values: np.ndarray
    spacings: tuple
    residual: float


def _knots(T: int, spacing: int) -> np.ndarray:
    """A clamped uniform knot vector over frames 0..T-1 with interior knots ``spacing``
    frames apart (the last span stretched to end on the last frame)."""
    interior = np.arange(spacing, T - 1 - spacing / 2.0, spacing, dtype=float)
    end = float(T - 1)
    return np.r_[np.zeros(DEGREE + 1), interior, np.full(DEGREE + 1, end)]


_BASIS_MEMO: dict = {}
#: at most this many (clip length, spacing) bases are remembered ...
_BASIS_MEMO_SIZE = 32
#: ... each of at most this many frames (about 100 bytes a frame: a long synthesised walk is
#: cleaned once, and its basis would only hold memory)
_BASIS_MEMO_FRAMES = 20000


def _basis(T: int, spacing: int):
    """The least-squares fit of data on frames 0..T-1 by the cubic B-splines of
    :func:`_knots`: the design matrix (T, n) (sparse) and the banded Cholesky factor of its
    normal equations, remembered per ``(T, spacing)`` (every edit of one clip, and every
    leg, fits the same frames). The uniform basis on every frame is well conditioned, so the
    normal equations lose nothing here (scipy's ``make_lsq_spline(method="norm-eq")``
    solves the same system)."""
    T, spacing = int(T), int(spacing)

    def make():
        B = BSpline.design_matrix(np.arange(T, dtype=float), _knots(T, spacing), DEGREE).tocsr()
        A = (B.T @ B).tocsr()                        # banded: DEGREE diagonals each side
        n = A.shape[0]
        band = np.zeros((DEGREE + 1, n))
        for d in range(min(DEGREE + 1, n)):          # lower band form: row d, the d-th subdiagonal
            band[d, :n - d] = A.diagonal(-d)
        return B, B.T.tocsr(), cholesky_banded(band, lower=True)
    if T > _BASIS_MEMO_FRAMES:
        return make()
    return remembered(_BASIS_MEMO, (T, spacing), make, _BASIS_MEMO_SIZE)


def _fit_level(r: np.ndarray, spacing: int) -> np.ndarray:
    """The least-squares cubic B-spline (knots ``spacing`` frames apart) to ``r`` (T, D), on every frame."""
    B, Bt, chol = _basis(len(r), spacing)
    c, info = dpbtrs(chol, Bt @ r, lower=1)        # LAPACK's banded Cholesky solve, the factor's lower form
    if info != 0:
        raise MotionGraphError(f"displacement map: the banded solve failed (LAPACK info {info})")
    return B @ c


def _residual_norm(r: np.ndarray) -> np.ndarray:
    r = r.reshape(len(r), -1)
    return np.sqrt(np.einsum("td,td->t", r, r))


def fit_displacement_map(values, *, tolerance: float, coarsest: int, finest: int = FINEST) -> DisplacementMap:
    """A hierarchical B-spline fit of per-frame displacements (Lee and Shin 1999).

    Parameters
    ----------
    values : (T, ...) array, the displacement wanted on every frame (finite).
    tolerance : the largest per-frame residual (Euclidean norm over the trailing axes, in
        the values' units) the fit may leave, one for all frames or (T,) one a frame; levels
        are added until every frame is within it.
    coarsest : knot spacing in frames of the first level (at least ``finest``); each next
        level halves it, down to ``finest`` frames.
    finest : the smallest knot spacing (at least 2: with a knot on every frame a cubic
        spline has more coefficients than there are frames).

    Returns
    -------
    DisplacementMap
        ``values`` the map on every frame, ``spacings`` the levels fitted (a last 1: frames
        the finest knots could not follow within tolerance, a step, took the residual's excess
        over the tolerance as it is), ``residual`` the largest residual norm left (within
        ``tolerance``, up to the rounding of the data's magnitude). Data within tolerance of
        zero give a zero map with no level; fewer than five frames, the data themselves. Pure.
    """
    return fit_displacement_maps([values], tolerances=[tolerance], coarsest=coarsest, finest=finest)[0]


def fit_displacement_maps(values, *, tolerances, coarsest: int, finest: int = FINEST) -> list:
    """Several displacement maps of the same frames fitted at once: the maps
    :func:`fit_displacement_map` gives each of ``values`` (a sequence of (T, ...) arrays, one
    T) with its own tolerance in ``tolerances``, bit for bit, with one least-squares solve a
    level for all of them (each map stops at its own level; the solver's two legs' ankle
    corrections and foot turns are four). Returns a list of :class:`DisplacementMap`."""
    vs = [np.asarray(v, dtype=float) for v in values]
    if not vs or len(tolerances) != len(vs):
        raise MotionGraphError(f"values, tolerances: expected one tolerance a map, got {len(vs)} maps and "
                               f"{len(tolerances)} tolerances")
    tols = []
    for v, tolerance in zip(vs, tolerances):
        if v.ndim < 1 or len(v) == 0:
            raise MotionGraphError(f"values: expected (T, ...) with T >= 1, got shape {v.shape}")
        if len(v) != len(vs[0]):
            raise MotionGraphError(f"values: expected maps of one length, got {len(vs[0])} and {len(v)} frames")
        if not np.all(np.isfinite(v)):
            raise MotionGraphError("values: expected finite displacements, got NaN or inf")
        try:
            tol = np.broadcast_to(np.asarray(tolerance, dtype=float), (len(v),))
        except (TypeError, ValueError):
            tol = None
        if tol is None or not (np.all(np.isfinite(tol)) and np.all(tol > 0)):
            raise MotionGraphError(f"tolerance: expected positive finite values (one, or one a frame), got {tolerance}")
        tols.append(tol)
    if int(finest) < FINEST or int(coarsest) < int(finest):
        raise MotionGraphError(f"coarsest, finest: expected coarsest >= finest >= {FINEST}, got {coarsest}, {finest}")
    T = len(vs[0])
    if T <= DEGREE + 1:               # too few frames for a spline: the data themselves
        return [DisplacementMap(v.copy(), (), 0.0) for v in vs]
    finest, spacing = int(finest), int(coarsest)
    edges = np.cumsum([0] + [v[0].size for v in vs])
    cols = [slice(a, b) for a, b in zip(edges[:-1], edges[1:])]
    r = np.concatenate([v.reshape(T, -1) for v in vs], axis=1)    # what the levels so far leave, (T, D)
    out = np.zeros_like(r)
    err = [_residual_norm(r[:, c]) for c in cols]
    spacings = [[] for _ in vs]
    going = [k for k in range(len(vs)) if np.any(err[k] > tols[k])]
    while going:
        at = np.concatenate([np.arange(cols[k].start, cols[k].stop) for k in going])
        level = _fit_level(r[:, at], spacing)
        out[:, at] += level
        r[:, at] -= level
        for k in going:
            err[k] = _residual_norm(r[:, cols[k]])
            spacings[k].append(spacing)
        if spacing <= finest:
            break
        spacing = max(finest, spacing // 2)
        going = [k for k in going if np.any(err[k] > tols[k])]
    maps = []
    for k, v in enumerate(vs):
        o = out[:, cols[k]]
        if np.any(err[k] > tols[k]):    # what the finest knots cannot follow: only its excess
            # left a hair inside the tolerance, so rounding cannot put the residual over it
            o = o + r[:, cols[k]] * np.maximum(0.0, 1.0 - tols[k] * (1.0 - 1e-9) / np.maximum(err[k], 1e-300))[:, None]
            spacings[k].append(1)
        o = o.reshape(v.shape)
        maps.append(DisplacementMap(o, tuple(spacings[k]), float(_residual_norm(v - o).max())))
    return maps
