"""Path editing: factor a motion into path + residual and put the residual on a new path.

Gleicher, *Motion Path Editing* (I3D 2001), section 4, equation 1: the new root transform
is ``P(t) R(t) R0(t)^-1 P0(t)^-1`` times the old one, where ``P0 R0`` is the moving frame
of the original path and ``P R`` that of the new path. Only the root transform changes
(joint-local rotations are untouched), so the world positions of the edited motion are
one batched rigid transform (a rotation about Y and a ground translation per frame) of the
original positions; no fresh FK is needed.

Timing (section 4.1):

- ``"arclength"`` (default): the character keeps its original speed along the new curve:
  the distance it had travelled along the old path maps to the same distance along the
  new path (plus ``offset`` metres, which slides the motion along).
- ``"time"``: the new path keeps the old parameterisation (a path with the same knots,
  e.g. moved control points, is evaluated at the same parameter; another curve is mapped
  proportionally), so stretching the path speeds the character up.

A new path given in world coordinates is followed from its first point, heading along its
initial tangent.

The moving frame's heading follows the path's tangent and is kept smooth in time
(:func:`frame_heading`): where a path barely advances (a pause, stepping on the spot, a
reversal) its tangent is unreliable and may swing round, so there the heading is smoothed,
weighted by how well the tangent is defined; a change faster than a walker turns
(``MAX_TURN_RATE``) is spread over a fraction of a second instead of snapping the whole body
round in one frame. The residual keeps the rest, so the edit stays exact.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from . import quat
from .errors import MotionGraphError
from .kinematics import ancestors_transform, local_from_world_root, local_root_position, root_world
from .memo import memo
from .motion import Motion
from .path import _HOLD_SPEED, Fit, Path, _unwrap, check_path, fit_path, travel_parameter

__all__ = ["Factored", "factor", "apply_path", "edit", "EditTransform", "edit_transform", "TIMINGS",
           "continuous_heading", "frame_heading", "smooth_heading", "MAX_TURN_RATE", "Coverage", "coverage"]

TIMINGS = ("arclength", "time")
MAX_TURN_RATE = 2 * np.pi   # rad/s; a frame's heading changing faster is a jump to spread


def continuous_heading(h: np.ndarray, fps: float, *, max_rate: float = MAX_TURN_RATE,
                       spread: float = 0.2) -> np.ndarray:
    """Per-frame headings (T,) with every jump (a change faster than ``max_rate`` rad/s
    between two frames) spread over ``spread`` seconds each side with smoothstep weights;
    the total change of heading is kept."""
    h = np.asarray(h, dtype=float)
    if len(h) < 3:
        return h
    dh = np.diff(h)
    jumps = np.flatnonzero(np.abs(dh) > max_rate / fps)
    if len(jumps) == 0:
        return h
    out = dh.copy()
    w = max(1, int(round(spread * fps)))
    for i in jumps:  # a handful of jumps, not frames
        lo, hi = max(0, i - w), min(len(dh), i + w + 1)
        x = 1.0 - np.abs(np.arange(lo, hi) - i) / (w + 1)
        k = x * x * (3 - 2 * x)
        out[i] -= dh[i]
        out[lo:hi] += dh[i] * k / k.sum()
    return h[0] + np.r_[0.0, np.cumsum(out)]


#: seconds: the time scale of the heading smoother where a path barely advances. Measured on
#: stalling stretches of the dance clip, circle edits at 120 fps: 0.15 s reached 2.3-3.3x the
#: capture's largest acceleration, 0.25-0.4 s 1.05-1.09x (1.0 on the whole clip at 30 fps)
HEADING_SMOOTHING_S = 0.3


def frame_heading(path: Path, u: np.ndarray, fps: float) -> np.ndarray:
    """The moving frame's heading (T,) at the frames' path parameters ``u`` (T,).

    The path's tangent heading (:meth:`Path.heading`), where every frame's path advances.
    Where some barely do (``|dP/du|`` under the path's hold speed: a clip pausing, turning
    on the spot or reversing), the tangent there is unreliable and held, and following it
    would swing the body round at the release (800 degrees a second on a dance clip,
    arms at 200 m/s^2). There the heading is the smoothest curve near the tangent, weighted
    by how well the tangent is defined (:func:`smooth_heading`), so the turn the tangent
    makes through the slow stretch is spread over it and its surroundings. Then jumps left
    are spread (:func:`continuous_heading`). A pure function of the path and ``u``, so the
    identity edit stays exact.
    """
    h, speed, _, angle = path._tangent(np.asarray(u, dtype=float))
    slow = speed < _HOLD_SPEED
    if slow.any() and not slow.all() and len(h) > 4:
        raw = _unwrap(angle)       # the tangent itself, not held
        h = smooth_heading(raw, np.clip(speed / _HOLD_SPEED, 0.0, 1.0) ** 2, fps)
    return continuous_heading(h, fps)


def smooth_heading(h: np.ndarray, confidence: np.ndarray, fps: float, *,
                   seconds: float = HEADING_SMOOTHING_S) -> np.ndarray:
    """Headings (T,) closest to ``h`` where ``confidence`` (T,) in [0, 1] is high and
    smooth everywhere: the minimiser of ``sum c (x - h)^2 + lam sum (second difference of
    x)^2`` with ``lam = (seconds fps)^4`` (a Whittaker smoother, a zero-phase low-pass of
    about ``seconds`` where confidence is 1; through frames of no confidence it is a cubic
    spline across). One banded Cholesky solve (LAPACK ``dpbsv`` through ``scipy.linalg.lapack``,
    the matrix in lower band form: about twice as fast as the upper form here)."""
    from scipy.linalg.lapack import dpbsv
    h = np.asarray(h, dtype=float)
    c = np.asarray(confidence, dtype=float)
    if h.ndim != 1 or c.shape != h.shape:
        raise MotionGraphError(f"smooth_heading: expected headings (T,) and confidences (T,), got {h.shape} "
                               f"and {c.shape}")
    if not (np.isfinite(h).all() and np.isfinite(c).all() and np.isfinite(fps) and fps > 0):
        raise MotionGraphError("smooth_heading: headings, confidences and fps must be finite (fps > 0)")
    T = len(h)
    if T < 3:
        return h.copy()
    c = np.clip(c, 1e-6, 1.0)
    lam = (seconds * fps) ** 4
    # lam D'D + diag(c) for the (T-2, T) second-difference matrix D, in lower band form:
    # row 0 the diagonal, row 1 the first subdiagonal, row 2 the second
    ab = np.zeros((3, T))
    diag = ab[0]
    diag[:-2] += lam
    diag[1:-1] += 4.0 * lam
    diag[2:] += lam
    diag += c
    ab[1, :-2] -= 2.0 * lam
    ab[1, 1:-1] -= 2.0 * lam
    ab[2, :-2] = lam
    _, x, info = dpbsv(ab, c * h, lower=1)
    if info != 0:           # not positive definite: cannot happen for c > 0, finite lam
        raise MotionGraphError(f"smooth_heading: the banded solve failed (LAPACK info {info})")
    return x


@dataclass(frozen=True, eq=False)
class Factored:
    """A motion split into its path and the residual (the root in the path's moving frame).

    ``u`` (T,) is each frame's path parameter, ``s`` (T,) its distance along the path;
    ``residual_rotation`` (T, 4) and ``residual_position`` (T, 3) the root's world transform
    expressed in the frame ``P0(u) R0(u)``.
    """

    motion: Motion
    path: Path
    u: np.ndarray
    s: np.ndarray
    residual_rotation: np.ndarray
    residual_position: np.ndarray
    frame_rotation: np.ndarray   # R0 (T, 4)
    frame_position: np.ndarray   # P0 (T, 3)
    frame_heading: np.ndarray    # heading of R0 (T,), radians
    root_rotation: np.ndarray    # root world rotation (T, 4)
    root_position: np.ndarray    # root world position (T, 3)


def factor(motion: Motion, path: Path | Fit | None = None, *, knots: int | None = None) -> Factored:
    """Factor ``motion`` into path + residual. ``path`` defaults to a fitted path
    (:func:`motiongraph.path.fit_path`); a :class:`Fit` supplies the frame parameters."""
    if not isinstance(motion, Motion):
        raise MotionGraphError(f"factor: expected a Motion (motiongraph.read_bvh(file)), got {type(motion).__name__}")
    if path is None or isinstance(path, Path):
        fit = fit_path(motion, knots=knots) if path is None else _params_for(motion, path)
    else:
        fit = path
    _, p0 = fit.path.frame(fit.u)
    h0 = frame_heading(fit.path, fit.u, motion.fps)
    q0 = quat.from_yaw(h0)
    rq, rp = root_world(motion.skeleton, motion.rotations, motion.root_translation)
    res_q = quat.inv_mul(q0, rq)
    res_p = quat.inv_mul_vec(q0, rp - p0)
    return Factored(motion=motion, path=fit.path, u=np.asarray(fit.u, float), s=fit.path.arclength(fit.u),
                    residual_rotation=res_q, residual_position=res_p, frame_rotation=q0, frame_position=p0,
                    frame_heading=h0, root_rotation=rq, root_position=rp)


def _params_for(motion: Motion, path: Path) -> Fit:
    """Frame parameters on a given path: the root's distance travelled, mapped onto the
    path's domain proportionally (the parameterisation :func:`fit_path` uses)."""
    u = travel_parameter(motion.positions[:, motion.skeleton.root][:, [0, 2]], motion.fps)
    u0, u1 = path.domain
    return Fit(path, u0 + u * (u1 - u0) / max(u[-1], 1e-12))


class EditTransform(NamedTuple):
    """The per-frame rigid ground transform of an edit: a rotation by ``angle`` (T,) radians
    about +Y and a ``translation`` (T, 3), so ``new = Ry(angle) old + translation`` for every
    world point of frame t."""

    angle: np.ndarray
    translation: np.ndarray

    @property
    def rotation(self) -> np.ndarray:
        """The rotations as quaternions (T, 4)."""
        return quat.from_yaw(self.angle)


def _new_params(f: Factored, new_path: Path, timing: str, offset: float) -> np.ndarray:
    check_edit(f, new_path)
    if timing == "arclength":
        return new_path.param_at_length(f.s + offset)
    if timing == "time":
        u0, u1 = f.path.domain
        n0, n1 = new_path.domain
        u = n0 + (f.u - u0) * (n1 - n0) / (u1 - u0)
        if offset:
            u = new_path.param_at_length(new_path.arclength(u) + offset)
        return u
    raise MotionGraphError(f"timing must be one of {', '.join(TIMINGS)}, got {timing!r}")


def _check_offset(offset) -> None:
    if not np.isfinite(offset):
        raise MotionGraphError(f"offset: expected metres along the path, got {offset}")


def check_edit(f, new_path) -> None:
    """What every edit is given, checked: a :class:`Factored` motion (:func:`factor`) and a
    :class:`~motiongraph.path.Path` (a spec or file as :func:`motiongraph.curves.load_curve`
    reads it is not one)."""
    if not isinstance(f, Factored):
        raise MotionGraphError(f"expected a factored motion (motiongraph.edit.factor(motion)), got {type(f).__name__}")
    check_path(new_path, "new_path")


def edit_transform(f: Factored, new_path: Path, *, timing: str = "arclength", offset: float = 0.0) -> EditTransform:
    """``P(t) R(t) R0(t)^-1 P0(t)^-1`` (equation 1) as yaw rotations and translations."""
    _check_offset(offset)
    u = _new_params(f, new_path, timing, float(offset))
    p = new_path.point(u)
    angle = frame_heading(new_path, u, f.motion.fps) - f.frame_heading
    derived = memo(f)
    if "frame_ground" not in derived:      # P0 on the ground as z + i x
        derived["frame_ground"] = f.frame_position[:, 2] + 1j * f.frame_position[:, 0]
    # P(t) - Ry(angle) P0(t), the yaw as a complex product
    t = (p[:, 1] + 1j * p[:, 0]) - derived["frame_ground"] * np.exp(1j * angle)
    tr = np.empty((len(u), 3))
    tr[:, 0] = t.imag
    tr[:, 1] = 0.0 - f.frame_position[:, 1]
    tr[:, 2] = t.real
    return EditTransform(angle, tr)


class Coverage(NamedTuple):
    """How an edit's motion lies on the new path: the share of the path's length it covers,
    where along the path it starts (m), and how far it runs past the path's end (m; the
    motion goes on straight along the end tangent there)."""

    covered: float
    start: float
    overshoot: float
    path_length: float


def coverage(f: Factored, new_path: Path, *, timing: str = "arclength", offset: float = 0.0) -> Coverage:
    """The :class:`Coverage` of an edit (before it is made): in arc-length timing the motion
    covers as much of the new path as it travelled along its own (plus ``offset``); in time
    timing it spans the whole path."""
    _check_offset(offset)
    check_edit(f, new_path)
    L = float(new_path.length)
    if timing == "arclength":
        s = f.s + float(offset)
        first, last = float(s.min()), float(s.max())
    else:
        u = _new_params(f, new_path, timing, float(offset))
        s = new_path.arclength(np.clip(u, *new_path.domain))
        first, last = float(s.min()), float(s.max())
    covered = (min(last, L) - max(first, 0.0)) / max(L, 1e-9)
    return Coverage(float(np.clip(covered, 0.0, 1.0)), max(first, 0.0), max(last - L, 0.0), L)


def _edit_base(f: Factored) -> dict:
    """What every edit of ``f`` reuses (remembered for ``f`` by :mod:`~motiongraph.memo`): the
    captured world positions on the ground as complex numbers ``z + i x`` (a yaw rotation is
    then one complex product) and their heights, for the joints from the root on, and the
    root's parent frame."""
    derived = memo(f)
    if "edit_base" not in derived:
        m = f.motion
        first = m.skeleton.root       # joints from the root on are its descendants
        P = m.fk().positions[:, first:]
        derived["edit_base"] = {"first": first, "ground": P[..., 2] + 1j * P[..., 0], "height": P[..., 1],
                                "ancestors": ancestors_transform(m.skeleton, m.rotations[0])}
    return derived["edit_base"]


def apply_path(f: Factored, new_path: Path, *, timing: str = "arclength", offset: float = 0.0) -> Motion:
    """The residual put on ``new_path``: a new :class:`Motion` with the same frames.

    Every joint from the root on moves rigidly with its frame's edit transform (the root
    carries the whole body), so the world pose is filled from that transform without
    forward kinematics: ``.positions`` is free, world rotations are made when asked for.
    """
    return transformed_motion(f, edit_transform(f, new_path, timing=timing, offset=offset))


def transformed_motion(f: Factored, T: EditTransform) -> Motion:
    """:func:`apply_path` from the edit transform itself (:func:`edit_transform`)."""
    m = f.motion
    base = _edit_base(f)
    first = base["first"]
    turn = np.exp(1j * T.angle)                                    # (T,) yaw as a unit complex
    w = base["ground"] * turn[:, None]
    w += (T.translation[:, 2] + 1j * T.translation[:, 0])[:, None]
    g = m.fk()
    gp = np.empty(g.positions.shape)
    gp[:, :first] = g.positions[:, :first]   # joints above the root are static, untouched
    gp[:, first:, 0] = w.imag
    gp[:, first:, 1] = base["height"]
    gp[:, first:, 2] = w.real
    gp.setflags(write=False)
    # the root's local transform, from its new world one (position: gp's root row); the local
    # rotations, a copy of the clip's with the root's new, only when someone reads them
    lp = local_root_position(base["ancestors"], gp[:, first])

    def local_rotations():
        lq, _ = local_from_world_root(m.skeleton, m.rotations[0], quat.yaw_mul(T.angle, f.root_rotation),
                                      gp[:, first], ancestors=base["ancestors"])
        rot = np.array(m.rotations)
        rot[:, first] = lq
        return rot

    a = T.angle[:, None]

    def rotation_columns(joints):  # world rotations, of the joints asked for only, when asked
        gq = quat.yaw_mul(a, g.rotations[:, joints])
        above = joints < first
        if above.any():
            gq[:, above] = g.rotations[:, joints[above]]
        return gq

    every = np.arange(m.skeleton.num_joints)
    return m._derive_deferred(local_rotations, lp)._know_pose(
        gp, lambda: rotation_columns(every), rotation_columns, root_parent=base["ancestors"])


def edit(motion: Motion, new_path: Path, *, timing: str = "arclength", offset: float = 0.0,
         knots: int | None = None) -> Motion:
    """Fit, factor and re-apply in one call: ``motion`` following ``new_path``."""
    return apply_path(factor(motion, knots=knots), new_path, timing=timing, offset=offset)
