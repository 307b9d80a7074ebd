"""Paths: smooth ground curves that abstract where a character travels.

After Gleicher, *Motion Path Editing* (I3D 2001), sections 3-4. A :class:`Path` is a
cubic B-spline ``P(u) = (x(u), z(u))`` on the ground plane with uniform knots in its
parameter ``u``. A path fitted to a motion is parameterised by the distance the root
has travelled, so its knots are spaced equally in *arc length*, not in time: a pause
does not collapse the derivative (seed section 3.1).

The moving frame ``R(u)``: Y up, Z the ground tangent (normalised), X = Y x Z. Where
``|dP/du|`` is tiny (the path doubles back, or a degenerate fit) the last good heading is
held so the frame never spins. Positions are metres; angles radians about +Y, with
``heading = atan2(dx, dz)`` so a heading of 0 faces +Z and positive headings turn left.

Outside its domain a path continues along its end tangents, so motions can run a
little past the end of a curve.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from scipy.interpolate import BSpline, make_lsq_spline

from . import quat
from .errors import CurveError, MotionGraphError
from .memo import memo
from .util import is_real

__all__ = ["Path", "Fit", "fit_path", "default_knot_count", "travel_parameter", "trim_to_length", "check_path"]

DEGREE = 3
_HOLD_SPEED = 0.25  # |dP/du| below this (u is ~metres travelled) holds the heading


def default_knot_count(distance: float, spacing: float = 1.5) -> int:
    """Number of knot intervals for a path of ``distance`` metres: one per ``spacing`` metres
    (about a stride, so the path follows turns but not the sway of each step)."""
    return int(max(1, round(distance / spacing)))


#: the closest knots :meth:`Path.from_polyline` places (metres): closer ones fit every wobble
#: of a drawn line, and on a long curve ask for millions of knots
MIN_SPACING = 0.05


#: control points up to which the arc-length table's B-spline basis is kept (a dense
#: (24 (n - 3) + 1, n) matrix: 0.75 MB at 64): paths edited by moving control points keep
#: their knots, so each new one's table is one small product instead of a spline evaluation
TABLE_BASIS_MAX = 64


@lru_cache(maxsize=8)
def _table_basis(u0: float, u1: float, n_control: int):
    """The arc-length table's parameters (chords of a few cm: the arc-length error is far
    below a micrometre), 24 a knot span, and the B-spline basis there (None past
    :data:`TABLE_BASIS_MAX` control points), both read-only."""
    uu = _even(u0, u1, 24 * (n_control - DEGREE) + 1)
    uu.setflags(write=False)
    if n_control > TABLE_BASIS_MAX:
        return uu, None
    B = BSpline.design_matrix(uu, Path.knot_vector(n_control, (u0, u1)), DEGREE).toarray()
    B.setflags(write=False)
    return uu, B


def _even(u0: float, u1: float, n: int) -> np.ndarray:
    """``np.linspace(u0, u1, n)`` (n >= 2), the same bits, without its general-purpose
    overhead (most of the time of a path's knots and arc-length table)."""
    out = np.arange(n, dtype=float)
    out *= (u1 - u0) / (n - 1)
    out += u0
    out[-1] = u1
    return out


def _unwrap(h: np.ndarray) -> np.ndarray:
    """Angles (N,) with every jump of more than pi between neighbours taken the short way
    round (as ``np.unwrap``, without its generality)."""
    if len(h) < 2:
        return h
    dd = np.diff(h)
    if np.abs(dd).max() < np.pi:              # the usual case: nothing to unwrap
        return h.copy()
    corr = -2.0 * np.pi * np.round(dd / (2.0 * np.pi))
    corr[np.abs(dd) < np.pi] = 0.0
    out = h.copy()
    out[1:] += np.cumsum(corr)
    return out


@dataclass(frozen=True, eq=False)
class Path:
    """A uniform cubic B-spline on the ground plane.

    Parameters
    ----------
    control_points : (n, 2) array, metres, as (x, z); ``n >= 4``.
    domain : (u0, u1) parameter interval; the knots split it into ``n - 3`` equal spans.
    """

    control_points: np.ndarray
    domain: tuple

    def __post_init__(self):
        cp = np.asarray(self.control_points, dtype=float)
        if cp.ndim != 2 or cp.shape[1] != 2 or len(cp) < DEGREE + 1:
            raise CurveError(f"control points: expected (n >= 4, 2), got {cp.shape}")
        if not np.isfinite(cp).all():
            raise CurveError("control points contain NaN or infinite values")
        if np.abs(cp).max() > MAX_COORDINATE:
            raise CurveError(f"control points: expected metres within {MAX_COORDINATE / 1000:g} km of the origin, "
                             f"got {np.abs(cp).max():.3g} m")
        u0, u1 = map(float, self.domain)
        if not (np.isfinite(u0) and np.isfinite(u1) and u1 > u0):
            raise CurveError(f"path domain must be an increasing interval, got {self.domain}")
        cp = cp.copy()
        cp.setflags(write=False)
        object.__setattr__(self, "control_points", cp)
        object.__setattr__(self, "domain", (u0, u1))

    # -- construction -----------------------------------------------------------
    @staticmethod
    def knot_vector(n_control: int, domain) -> np.ndarray:
        u0, u1 = domain
        inner = _even(float(u0), float(u1), n_control - DEGREE + 1)
        return np.concatenate((np.full(DEGREE, float(u0)), inner, np.full(DEGREE, float(u1))))

    @property
    def knots(self) -> np.ndarray:
        return self.knot_vector(len(self.control_points), self.domain)

    @property
    def spline(self) -> BSpline:
        m = memo(self)
        if "spline" not in m:
            # the knots and control points are valid by construction: no checks again
            m["spline"] = BSpline.construct_fast(self.knots, self.control_points, DEGREE, extrapolate=False)
        return m["spline"]

    @classmethod
    def fit(cls, u: np.ndarray, points: np.ndarray, n_intervals: int) -> "Path":
        """Least-squares fit to ground ``points`` (N, 2) at parameters ``u`` (N,), increasing,
        with ``n_intervals`` equal knot spans over ``[u[0], u[-1]]``."""
        u = np.asarray(u, dtype=float)
        points = np.asarray(points, dtype=float)
        if len(u) < 2 or u[-1] <= u[0]:
            raise CurveError("cannot fit a path: the parameter does not increase")
        if len(u) < DEGREE + 1:
            raise CurveError(f"cannot fit a path to {len(u)} samples: a cubic path needs at least {DEGREE + 1} "
                             "(a clip of at least 4 frames)")
        # Schoenberg-Whitney: each span needs samples; limit the spans to the data.
        n_intervals = int(max(1, min(n_intervals, (len(u) - 1) // 4 or 1)))
        t = cls.knot_vector(n_intervals + DEGREE, (u[0], u[-1]))
        # banded normal equations: linear in the number of knots (scipy's default QR is not),
        # and well conditioned for uniform knots (the same control points to 1e-11 m)
        spl = make_lsq_spline(u, points, t, k=DEGREE, method="norm-eq")
        return cls(control_points=spl.c, domain=(u[0], u[-1]))

    @classmethod
    def from_polyline(cls, points, *, spacing: float = 0.5) -> "Path":
        """A smooth path following a polyline (N, 2) of (x, z) metres from first to last point,
        parameterised by the polyline's arc length, with a knot every ``spacing`` metres."""
        if not (np.isfinite(spacing) and MIN_SPACING <= spacing):
            raise CurveError(f"spacing: expected metres between knots, at least {MIN_SPACING:g}, got {spacing}")
        pts = validate_points(points)
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        s = np.r_[0.0, np.cumsum(seg)]
        length = s[-1]
        n = max(int(np.ceil(length / 0.02)) + 1, 16 * int(max(1, round(length / spacing))) + 8)
        ss = np.linspace(0.0, length, n)
        dense = np.stack([np.interp(ss, s, pts[:, 0]), np.interp(ss, s, pts[:, 1])], axis=-1)
        return cls.fit(ss, dense, int(max(1, round(length / spacing))))

    @classmethod
    def line(cls, start, heading: float, length: float, n_intervals: int = 1) -> "Path":
        """A straight path from ``start`` (x, z) along ``heading`` radians for ``length`` m."""
        if not (np.isfinite(length) and length > 0):
            raise CurveError(f"line length must be positive, got {length}")
        d = np.array([np.sin(heading), np.cos(heading)])
        t = cls.knot_vector(n_intervals + DEGREE, (0.0, float(length)))
        # control points at the Greville abscissae: P(u) = start + u d exactly
        greville = np.array([t[i + 1:i + 1 + DEGREE].mean() for i in range(n_intervals + DEGREE)])
        cp = np.asarray(start, dtype=float) + np.outer(greville, d)
        return cls(control_points=cp, domain=(0.0, float(length)))

    # -- evaluation -------------------------------------------------------------
    def _eval(self, u: np.ndarray, nu: int) -> np.ndarray:
        u = np.asarray(u, dtype=float)
        u0, u1 = self.domain
        outside = u.size and (u.min() < u0 or u.max() > u1)
        out = self.spline(np.minimum(np.maximum(u, u0), u1) if outside else u, nu)
        if nu == 0 and outside:
            # straight continuation past either end
            lo, hi = u < u0, u > u1
            d0, d1 = self._end_derivatives()
            out = out + np.where(lo[..., None], (u - u0)[..., None] * d0, 0.0)
            out = out + np.where(hi[..., None], (u - u1)[..., None] * d1, 0.0)
        return out

    def _end_derivatives(self):
        """dP/du (2,) at either end of the domain: the clamped knots make them the ends of
        the control polygon, ``3 (c1 - c0) / h`` and ``3 (c[n-1] - c[n-2]) / h`` for the knot
        span ``h`` (no spline evaluation)."""
        c = self.control_points
        h = (self.domain[1] - self.domain[0]) / (len(c) - DEGREE)
        return DEGREE * (c[1] - c[0]) / h, DEGREE * (c[-1] - c[-2]) / h

    def point(self, u) -> np.ndarray:
        """Ground points (..., 2) as (x, z) metres."""
        return self._eval(u, 0)

    def derivative(self, u) -> np.ndarray:
        """dP/du (..., 2), held at the end values outside the domain."""
        return self._eval(u, 1)

    def heading(self, u) -> np.ndarray:
        """Tangent heading (radians about +Y, ``atan2(dx, dz)``), unwrapped along ``u`` and
        held through stretches where the path does not advance."""
        return self.tangent(u)[0]

    def tangent(self, u):
        """``(heading, speed, derivative)`` at ``u`` from one evaluation: the heading as
        :meth:`heading`, ``|dP/du|`` (N,) and ``dP/du`` (N, 2), in the order of ``u``."""
        return self._tangent(u)[:3]

    def _tangent(self, u):
        """:meth:`tangent` and the derivative's own heading ``atan2(dx, dz)`` (N,), wrapped
        and not held (for callers that treat slow stretches themselves)."""
        u = np.atleast_1d(np.asarray(u, dtype=float))
        ordered = len(u) < 2 or not (u[1:] < u[:-1]).any()
        order = slice(None) if ordered else np.argsort(u, kind="stable")
        d0 = self.derivative(u[order])
        speed = np.hypot(d0[:, 0], d0[:, 1])
        angle = np.arctan2(d0[:, 0], d0[:, 1])
        # u is about metres travelled, so |dP/du| is about 1 where the path advances
        good = speed > min(_HOLD_SPEED, 0.5 * float(speed.max()))
        if good.all():
            h = _unwrap(angle)
        else:
            if not good.any():
                good = speed >= speed.max()
            idx = np.where(good, np.arange(len(u)), -1)
            idx = np.maximum.accumulate(idx)
            idx[idx < 0] = int(np.argmax(good))  # before the first good sample: the first good heading
            h = _unwrap(angle[idx])
        if ordered:
            return h, speed, d0, angle
        out = tuple(np.empty_like(x) for x in (h, speed, d0, angle))
        for o, x in zip(out, (h, speed, d0, angle)):
            o[order] = x
        return out

    def frame(self, u):
        """The moving frame ``P(u) R(u)``: rotations about Y (N, 4) and positions (N, 3) (y = 0)."""
        u = np.atleast_1d(np.asarray(u, dtype=float))
        p = self.point(u)
        h = self.heading(u)
        pos = np.stack([p[:, 0], np.zeros(len(u)), p[:, 1]], axis=-1)
        return quat.from_yaw(h), pos

    # -- arc length -------------------------------------------------------------
    def _table(self):
        m = memo(self)
        if "table" not in m:
            uu, basis = _table_basis(*self.domain, len(self.control_points))
            d = np.diff(self.spline(uu) if basis is None else basis @ self.control_points, axis=0)
            n = len(uu)
            s = np.empty(n)
            s[0] = 0.0
            np.cumsum(np.hypot(d[:, 0], d[:, 1]), out=s[1:])
            m["table"] = (uu, s)
        return m["table"]

    def _inverse_table(self):
        """The arc-length table made strictly increasing (for :meth:`param_at_length`)."""
        m = memo(self)
        if "inverse" not in m:
            uu, table = self._table()
            keep = np.empty(len(table), dtype=bool)
            keep[0] = True
            np.greater(np.diff(table), 1e-12, out=keep[1:])
            m["inverse"] = (uu, table) if keep.all() else (uu[keep], table[keep])
        return m["inverse"]

    def _end_speeds(self):
        """The path's speed ``|dP/du|`` at either end (for the straight continuations; made
        only when a parameter or length beyond an end asks)."""
        m = memo(self)
        if "end_speeds" not in m:
            m["end_speeds"] = tuple(float(np.hypot(*e)) for e in self._end_derivatives())
        return m["end_speeds"]

    @property
    def length(self) -> float:
        """Arc length of the path over its domain, metres."""
        return float(self._table()[1][-1])

    def arclength(self, u) -> np.ndarray:
        """Distance along the path from ``domain[0]`` to ``u`` (linear beyond the ends)."""
        uu, s = self._table()
        u = np.asarray(u, dtype=float)
        out = np.interp(u, uu, s)
        if u.size and (u.min() < uu[0] or u.max() > uu[-1]):
            d0, d1 = self._end_speeds()
            out = np.where(u < uu[0], (u - uu[0]) * d0, out)
            out = np.where(u > uu[-1], s[-1] + (u - uu[-1]) * d1, out)
        return out

    def param_at_length(self, s) -> np.ndarray:
        """Parameter ``u`` at distance ``s`` along the path (inverse of :meth:`arclength`)."""
        uu, table = self._table()
        s = np.asarray(s, dtype=float)
        if table[-1] <= 0:
            return np.full_like(s, uu[0])
        ut, st = self._inverse_table()
        out = np.interp(s, st, ut)
        if (s < 0).any():
            out = np.where(s < 0, uu[0] + s / max(self._end_speeds()[0], 1e-9), out)
        if (s > st[-1]).any():
            out = np.where(s > st[-1], uu[-1] + (s - st[-1]) / max(self._end_speeds()[1], 1e-9), out)
        return out

    def sample(self, step: float = 0.05) -> np.ndarray:
        """Points (N, 2) every ``step`` metres of arc length, ends included."""
        n = max(2, int(np.ceil(self.length / step)) + 1)
        return self.point(self.param_at_length(np.linspace(0.0, self.length, n)))

    # -- editing ----------------------------------------------------------------
    def with_control_points(self, cp) -> "Path":
        return Path(control_points=cp, domain=self.domain)

    def moved(self, index: int, delta) -> "Path":
        """Control point ``index`` moved by ``delta`` (x, z)."""
        n = len(self.control_points)
        if not -n <= index < n:
            raise CurveError(f"control point {index} out of range 0..{n - 1}")
        cp = self.control_points.copy()
        cp[index] += np.asarray(delta, dtype=float)
        return self.with_control_points(cp)

    def transformed(self, *, rotation: float = 0.0, translation=(0.0, 0.0), scale: float = 1.0,
                    pivot=None) -> "Path":
        """Rotated by ``rotation`` radians about +Y and scaled about ``pivot`` (default: the
        start point), then translated. Scaling also scales the parameter domain, so a fitted
        path stays parameterised by arc length."""
        if not (np.isfinite(scale) and scale > 0):
            raise CurveError(f"scale must be positive, got {scale}")
        pivot = self.point(np.array([self.domain[0]]))[0] if pivot is None else np.asarray(pivot, float)
        c, s = np.cos(rotation), np.sin(rotation)
        # heading-preserving rotation about +Y on (x, z): x' = x c + z s, z' = -x s + z c
        rel = (self.control_points - pivot) * scale
        rot = np.stack([rel[:, 0] * c + rel[:, 1] * s, -rel[:, 0] * s + rel[:, 1] * c], axis=-1)
        u0, u1 = self.domain
        return Path(control_points=rot + pivot + np.asarray(translation, float),
                    domain=(u0 * scale, u1 * scale))

    def straightened(self) -> "Path":
        """A straight line of the same arc length, start point and start heading, with the
        same parameterisation (each ``u`` lands at the same distance along the line)."""
        u0, u1 = self.domain
        n = 32 * (len(self.control_points) - DEGREE) + 1
        uu = np.linspace(u0, u1, n)
        start = self.point(np.array([u0]))[0]
        h = self.heading(np.array([u0]))[0]
        d = np.array([np.sin(h), np.cos(h)])
        pts = start + np.outer(self.arclength(uu), d)
        spl = make_lsq_spline(uu, pts, self.knots, k=DEGREE)
        return self.with_control_points(spl.c)

    def dragged(self, u: float, target) -> "Path":
        """Direct manipulation: the least-squares (minimum-norm) change of the control points
        that moves the curve point at ``u`` onto ``target`` (x, z): the pseudo-inverse of the
        basis row (seed section 4)."""
        target = np.asarray(target, dtype=float)
        if target.shape != (2,) or not np.all(np.isfinite(target)):
            raise CurveError(f"drag target must be a finite (x, z) pair, got {target!r}")
        u = float(np.clip(u, *self.domain))
        row = BSpline.design_matrix(np.array([u]), self.knots, DEGREE).toarray()[0]
        d = target - self.point(np.array([u]))[0]
        cp = self.control_points + np.outer(row / np.dot(row, row), d)
        return self.with_control_points(cp)

    # -- serialisation ----------------------------------------------------------
    def to_json(self, step: float = 0.1) -> dict:
        return {"format": "motiongraph-path", "degree": DEGREE,
                "domain": list(self.domain), "knots": self.knots.tolist(),
                "control_points": self.control_points.tolist(),
                "length": self.length, "points": self.sample(step).tolist()}

    @classmethod
    def from_json(cls, data: dict) -> "Path":
        try:
            cp, dom = data["control_points"], data["domain"]
        except (KeyError, TypeError) as e:
            raise CurveError(f"not a motiongraph path: missing {e}") from None
        _numbers_only(cp)
        if not (isinstance(dom, (list, tuple)) and len(dom) == 2
                and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in dom)):
            raise CurveError("not a motiongraph path: domain must be two numbers")
        cp = np.asarray(cp, dtype=float)
        if cp.ndim != 2 or len(cp) < DEGREE + 1 or not np.all(np.isfinite(cp)) or np.abs(cp).max() > MAX_COORDINATE:
            raise CurveError(f"not a motiongraph path: control points must be at least {DEGREE + 1} finite [x, z] "
                             "pairs within 1000 km")
        if not (np.isfinite(dom[0]) and np.isfinite(dom[1]) and dom[1] > dom[0]):
            raise CurveError("not a motiongraph path: its domain must increase")
        try:
            path = cls(control_points=cp, domain=(float(dom[0]), float(dom[1])))
        except (TypeError, ValueError) as e:
            raise CurveError(f"not a motiongraph path: {e}") from None
        if not path.length > 1e-6:
            raise CurveError("the path has no length")
        if path.length > MAX_CURVE_LENGTH:
            raise CurveError(f"the path is {path.length / 1000:.1f} km long; the limit is {MAX_CURVE_LENGTH / 1000:g} km")
        return path


MAX_COORDINATE = 1e6        # metres from the origin (1000 km)
MAX_CURVE_POINTS = 1_000_000
MAX_CURVE_LENGTH = 20_000.0  # metres: about five hours of walking


def _numbers_only(points) -> None:
    """Refuse what JSON or Python could hold but no curve is: booleans and strings as
    coordinates, or nesting deeper than a list of pairs."""
    if isinstance(points, np.ndarray):
        if points.dtype.kind not in "iuf":
            raise CurveError(f"curve points must be numbers, got {points.dtype} values")
        return
    if not isinstance(points, (list, tuple)):
        raise CurveError(f"curve points: expected a list of [x, z] pairs, got {type(points).__name__}")
    if len(points) > MAX_CURVE_POINTS:
        raise CurveError(f"curve has {len(points)} points; the limit is {MAX_CURVE_POINTS:,}")
    for p in points:
        if not isinstance(p, (list, tuple)) or len(p) != 2:
            raise CurveError("curve points: expected a list of [x, z] pairs")
        for v in p:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise CurveError(f"curve points must be numbers, got {type(v).__name__} {str(v)[:20]!r}")


def validate_points(points) -> np.ndarray:
    """A polyline (N, 2) of finite points with repeats removed; ``CurveError`` otherwise.

    Coordinates are metres within ``MAX_COORDINATE`` of the origin; at most
    ``MAX_CURVE_POINTS`` points and ``MAX_CURVE_LENGTH`` metres of length."""
    _numbers_only(points)
    try:
        pts = np.asarray(points, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise CurveError("curve points must be numbers") from None
    if pts.size == 0:
        raise CurveError("curve has no points")
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise CurveError(f"curve points: expected a list of [x, z] pairs, got shape {pts.shape}")
    if len(pts) == 0:
        raise CurveError("curve has no points")
    if not np.all(np.isfinite(pts)):
        raise CurveError("curve has NaN or infinite coordinates")
    if len(pts) == 1:
        raise CurveError("curve has only one point")
    if np.abs(pts).max() > MAX_COORDINATE:
        raise CurveError("curve coordinates beyond 1000 km: check the units (metres)")
    keep = np.r_[True, np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9]
    pts = pts[keep]
    if len(pts) < 2:
        raise CurveError("curve points are all equal: it has no length")
    length = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
    if length > MAX_CURVE_LENGTH:
        raise CurveError(f"the curve is {length / 1000:.1f} km long; the limit is {MAX_CURVE_LENGTH / 1000:g} km")
    return pts


class Fit(NamedTuple):
    """A path fitted to a motion and the path parameter of each frame (T,)."""

    path: Path
    u: np.ndarray


def travel_parameter(ground: np.ndarray, fps: float) -> np.ndarray:
    """The path parameter of each frame (T,): distance travelled on the ground (metres)
    plus 5 cm per second, so a character standing still still has an increasing parameter."""
    step = np.linalg.norm(np.diff(ground, axis=0), axis=1)
    return np.r_[0.0, np.cumsum(step + 0.05 / fps)]


def fit_path(motion, *, knots: int | None = None, source: str = "root", knot_spacing: float = 1.5) -> Fit:
    """Fit a path to a motion (seed section 3).

    Least-squares uniform cubic B-spline to the ground projection of the root (or the
    centre of mass of the joints, ``source="com"``), parameterised by distance travelled
    plus a small time term (5 cm/s) so a character standing still still has an
    increasing parameter. ``knots`` is the number of knot intervals; default one per
    ``knot_spacing`` metres travelled.
    """
    pos = motion.positions
    if source == "root":
        g = pos[:, motion.skeleton.root][:, [0, 2]]
    elif source == "com":
        g = pos.mean(axis=1)[:, [0, 2]]
    else:
        raise CurveError(f"source must be 'root' or 'com', got {source!r}")
    g = np.ascontiguousarray(g)
    if motion.num_frames < 2:
        raise CurveError("cannot fit a path to a single frame")
    u = travel_parameter(g, motion.fps)
    dist = float(np.sum(np.linalg.norm(np.diff(g, axis=0), axis=1)))
    n = default_knot_count(dist, knot_spacing) if knots is None else int(knots)
    if n < 1:
        raise CurveError(f"knots must be at least 1, got {knots}")
    return Fit(Path.fit(u, g, n), u)


def check_overrun(overrun, owner: str) -> None:
    """A planner's ``overrun`` parameter is None or metres >= 0, else a
    :class:`MotionGraphError` naming ``owner``."""
    if overrun is not None and not (is_real(overrun) and overrun >= 0):
        raise MotionGraphError(f"{owner}: overrun must be None or metres >= 0, got {overrun!r}")


def walk_overrun(overrun, length: float) -> float:
    """Metres a planner walks past a target of ``length`` metres before the result is
    trimmed by its fitted path (:func:`trim_to_length`): ``overrun``, or by default 1 m plus
    5% of the length. A walk measures itself along its swaying root, which runs ahead of
    the smooth path a path edit fits to it (4% on a graph of short blended pieces); stopped
    at the target's length, it ended short."""
    v = 1.0 + 0.05 * float(length) if overrun is None else overrun
    if not (np.isfinite(v) and v >= 0):
        raise CurveError(f"overrun: expected metres >= 0, got {overrun}")
    return float(v)


def trim_to_length(motion, length: float) -> int:
    """The number of frames to keep so that the motion's fitted path (the one a path edit
    factors it by, :func:`motiongraph.path.fit_path`) is ``length`` metres long: in
    arc-length timing the last frame then lands on the target's end. All frames if the
    path is shorter."""
    n = motion.num_frames
    for _ in range(3):  # the fit of the trimmed motion differs a little near its end
        fit = fit_path(motion[:n])
        s = fit.path.arclength(fit.u)
        if s[-1] <= length + 0.01:
            break
        n = max(2, int(np.searchsorted(s, length)) + 1)
    return n


def check_path(path, what: str = "path") -> None:
    """``path`` is a :class:`Path`, else a one-line error naming ``what``."""
    if not isinstance(path, Path):
        hint = f" (motiongraph.curves.load_curve({path[:60]!r}) reads one)" if isinstance(path, str) else \
            " (motiongraph.curves.load_curve reads a spec or file; Path.from_polyline makes one from points)"
        raise CurveError(f"{what}: expected a motiongraph.path.Path, got {type(path).__name__}{hint}")
