"""Motions: a skeleton's local joint rotations and root translation over time.

Shapes: ``rotations`` (T, J, 4) unit quaternions, scalar-last ``(x, y, z, w)``;
``root_translation`` (T, 3) metres, the local translation of ``skeleton.root``; ``fps``
frames per second; ``stretch`` (T, J) or None, each joint's rest offset (its bone from the
parent) scaled by that factor on that frame (None: every bone at its rest length; only the
constraint solver stretches bones, as its last resort). Y up, right-handed, ground plane X-Z.

Operations return new motions and never change their inputs: slicing by frame or
time, concatenation, resampling (slerp), mirroring left/right.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, RotationSpline, Slerp

from . import quat
from .errors import MotionGraphError
from .kinematics import GlobalPose, ancestors_transform, fk
from .memo import memo

__all__ = ["Units", "Motion", "concatenate", "mirror_reference"]


class Units(NamedTuple):
    """How a file's numbers map to metres: ``name`` and metres per file unit."""

    name: str
    scale: float


UNITS = {
    "m": Units("m", 1.0),
    "cm": Units("cm", 0.01),
    "mm": Units("mm", 0.001),
    "in": Units("in", 0.0254),
    "cmu": Units("cmu", 0.056444),
}


#: the most memory a resampled motion may take (its rotations and world positions)
MAX_RESAMPLED_BYTES = 1e9

#: the range of bone-length factors a motion may hold (:attr:`Motion.stretch`)
MIN_STRETCH, MAX_STRETCH = 0.5, 2.0


@dataclass(frozen=True, eq=False)
class Motion:
    """A clip of motion (see the module docstring for shapes and units)."""

    skeleton: object
    rotations: np.ndarray
    root_translation: np.ndarray
    fps: float
    units: Units = UNITS["m"]
    name: str = ""
    stretch: np.ndarray | None = None

    def __post_init__(self):
        try:
            rot = np.asarray(self.rotations, dtype=float)
            tr = np.asarray(self.root_translation, dtype=float)
            fps = float(self.fps)
        except (TypeError, ValueError) as e:
            raise MotionGraphError(f"motion: expected numeric rotations, root translation and fps ({e})") from None
        object.__setattr__(self, "fps", fps)
        J = self.skeleton.num_joints
        if rot.ndim != 3 or rot.shape[1:] != (J, 4):
            raise MotionGraphError(f"rotations: expected (T, {J}, 4), got {rot.shape}")
        if tr.shape != (rot.shape[0], 3):
            raise MotionGraphError(f"root_translation: expected ({rot.shape[0]}, 3), got {tr.shape}")
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise MotionGraphError(f"fps must be positive, got {self.fps}")
        if not (np.all(np.isfinite(rot)) and np.all(np.isfinite(tr))):
            raise MotionGraphError("motion has NaN or infinite values")
        norms = np.linalg.norm(rot, axis=-1)
        if norms.size and (norms.min() < 0.9 or norms.max() > 1.1):
            raise MotionGraphError(f"rotations: expected unit quaternions (x, y, z, w), got norms from "
                                   f"{norms.min():.3g} to {norms.max():.3g}")
        rot = rot.copy()
        tr = tr.copy()
        rot.setflags(write=False)
        tr.setflags(write=False)
        object.__setattr__(self, "rotations", rot)
        object.__setattr__(self, "root_translation", tr)
        object.__setattr__(self, "fps", float(self.fps))
        if self.stretch is not None:
            try:
                st = np.array(self.stretch, dtype=float)
            except (TypeError, ValueError):
                raise MotionGraphError(f"stretch: expected ({rot.shape[0]}, {J}) numbers") from None
            if st.shape != (rot.shape[0], J):
                raise MotionGraphError(f"stretch: expected ({rot.shape[0]}, {J}) bone-length factors, got {st.shape}")
            if not (np.all(np.isfinite(st)) and st.min() >= MIN_STRETCH and st.max() <= MAX_STRETCH):
                raise MotionGraphError(f"stretch: bone-length factors must be finite and within "
                                       f"{MIN_STRETCH}-{MAX_STRETCH}")
            for above in self.skeleton.ancestors(self.skeleton.root):
                if np.any(st[:, above] != 1.0):
                    raise MotionGraphError(f"stretch: joint {self.skeleton.names[above]!r} above the root "
                                           "cannot stretch")
            st.setflags(write=False)
            object.__setattr__(self, "stretch", st if np.any(st != 1.0) else None)

    # -- sizes -----------------------------------------------------------------
    @property
    def num_frames(self) -> int:
        return self.root_translation.shape[0]

    # -- local rotations made when first read (an edit's motion) --------------------------
    def __getattr__(self, name):
        # only for a field not set: a motion made by _derive_deferred, whose local rotations
        # are made the first time they are read (an edit read for its positions never needs them)
        if name == "rotations":
            make = memo(self).get("rotations_deferred")
            if make is not None:
                rot = make()
                rot.setflags(write=False)
                object.__setattr__(self, "rotations", rot)
                memo(self).pop("rotations_deferred", None)
                return rot
            if "rotations" in vars(self):     # made by another thread meanwhile
                return vars(self)["rotations"]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def __getstate__(self):
        self.rotations                   # a deferred motion is made whole before it is copied or sent
        return dict(self.__dict__)

    def __setstate__(self, state):
        for v in state.values():         # read-only again, as every motion's arrays are
            if isinstance(v, np.ndarray):
                v.setflags(write=False)
        self.__dict__.update(state)

    def __len__(self) -> int:
        return self.num_frames

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame."""
        return (self.num_frames - 1) / self.fps

    @property
    def times(self) -> np.ndarray:
        return np.arange(self.num_frames) / self.fps

    # -- kinematics ------------------------------------------------------------
    def fk(self) -> GlobalPose:
        """World rotations and positions of all joints (cached)."""
        cache = memo(self)
        if "fk" not in cache:
            lazy = cache.pop("fk_lazy", None)
            g = lazy() if lazy is not None else fk(self.skeleton, self.rotations, self.root_translation,
                                                    stretch=self.stretch)
            for a in g:
                a.setflags(write=False)
            cache["fk"] = g
        return cache["fk"]

    def _know_pose(self, positions: np.ndarray, world_rotations=None, rotation_columns=None,
                   root_parent=None) -> "Motion":
        """Internal, on a motion the library has just made: what is known of its world pose
        without forward kinematics. ``positions`` (T, J, 3) (made read-only);
        ``world_rotations()`` making the whole (T, J, 4) rotations when :meth:`fk` is first
        asked (None: FK then); ``rotation_columns(joints)`` making some joints' alone
        (:meth:`world_rotations`); the root's parent frame ``(q, p)``
        (:meth:`_root_parent_frame`). Returns the motion."""
        positions.setflags(write=False)
        cache = memo(self)
        cache["positions"] = positions
        if world_rotations is not None:
            cache["fk_lazy"] = lambda: GlobalPose(world_rotations(), positions)
        if rotation_columns is not None:
            cache["rotation_columns"] = rotation_columns
        if root_parent is not None:
            cache["root_parent"] = root_parent
        return self

    def _root_parent_frame(self):
        """Internal: the world rotation (4,) and position (3,) of the root's parent frame
        (:func:`~motiongraph.kinematics.ancestors_transform`; known without the local
        rotations where :meth:`_know_pose` was told it)."""
        cache = memo(self)
        if "root_parent" not in cache:
            cache["root_parent"] = ancestors_transform(self.skeleton, self.rotations[0])
        return cache["root_parent"]

    def world_rotations(self, joints) -> np.ndarray:
        """World rotations (T, len(joints), 4) of some joints: from the cached pose, or made
        for those joints alone where the motion knows how (an edit's motion: a turn about Y
        of the captured ones, :func:`motiongraph.edit.transformed_motion`), not the whole pose."""
        try:
            idx = np.atleast_1d(np.asarray(joints))
        except (TypeError, ValueError):
            idx = np.zeros(0, dtype=float)
        J = self.skeleton.num_joints
        if idx.ndim != 1 or idx.dtype.kind not in "iu" or (idx.size and (idx.min() < 0 or idx.max() >= J)):
            raise MotionGraphError(f"joints: expected joint indices from 0 to {J - 1}, got {joints!r}")
        joints = idx.astype(np.int64)
        cache = memo(self)
        columns = cache.get("rotation_columns")
        if "fk" in cache or columns is None:
            return self.fk().rotations[:, joints]
        return columns(joints)

    @property
    def positions(self) -> np.ndarray:
        """World joint positions (T, J, 3), metres."""
        cache = memo(self)
        if "positions" in cache:
            return cache["positions"]
        return self.fk().positions

    def with_(self, **changes) -> "Motion":
        """A copy with fields replaced (``rotations=``, ``root_translation=``, ...)."""
        return replace(self, **changes)

    def _derive(self, rotations: np.ndarray | None = None, root_translation: np.ndarray | None = None,
                stretch: np.ndarray | None = None) -> "Motion":
        """Internal: a copy with new rotations, root translation and/or stretch that the
        library made from this motion's own (finite, correctly shaped, in range) arrays, so
        the checks and copies of the public constructor are skipped: the arrays are taken
        over and made read-only."""
        if rotations is None and "rotations" not in vars(self):       # rotations still to make: shared
            make = memo(self).get("rotations_deferred")
            if make is not None:
                return self._derive_deferred(make, self.root_translation if root_translation is None
                                             else root_translation, self.stretch if stretch is None else stretch)
        out = object.__new__(Motion)
        rotations = self.rotations if rotations is None else rotations
        root_translation = self.root_translation if root_translation is None else root_translation
        stretch = self.stretch if stretch is None else stretch
        for a in (rotations, root_translation) + (() if stretch is None else (stretch,)):
            a.setflags(write=False)
        for k, v in (("skeleton", self.skeleton), ("rotations", rotations), ("root_translation", root_translation),
                     ("fps", self.fps), ("units", self.units), ("name", self.name), ("stretch", stretch)):
            object.__setattr__(out, k, v)
        return out

    def _derive_deferred(self, make_rotations, root_translation: np.ndarray, stretch=None) -> "Motion":
        """Internal: :meth:`_derive` with the local rotations made by ``make_rotations()``
        (a new (T, J, 4) array each call, as :meth:`_derive` takes) when first read."""
        out = object.__new__(Motion)
        stretch = self.stretch if stretch is None else stretch
        for a in (root_translation,) + (() if stretch is None else (stretch,)):
            a.setflags(write=False)
        for k, v in (("skeleton", self.skeleton), ("root_translation", root_translation), ("fps", self.fps),
                     ("units", self.units), ("name", self.name), ("stretch", stretch)):
            object.__setattr__(out, k, v)
        memo(out)["rotations_deferred"] = make_rotations
        return out

    def _rotations_copy(self) -> np.ndarray:
        """Internal: a new, writable copy of the local rotations (T, J, 4) (made afresh where
        they are still to make, without keeping them)."""
        if "rotations" not in vars(self):
            make = memo(self).get("rotations_deferred")
            if make is not None:
                return make()
        return np.array(self.rotations)

    # -- slicing ---------------------------------------------------------------
    def __getitem__(self, frames) -> "Motion":
        if isinstance(frames, (int, np.integer)):
            frames = slice(int(frames), int(frames) + 1)
        if isinstance(frames, slice) and frames.step == 0:
            raise MotionGraphError("frame selection: a slice step cannot be zero")
        rot = self.rotations[frames]
        if len(rot) == 0:
            raise MotionGraphError(f"frame selection {frames!r} of a {self.num_frames}-frame motion is empty")
        step = frames.step if isinstance(frames, slice) and frames.step else 1
        return self.with_(rotations=rot, root_translation=self.root_translation[frames],
                          fps=self.fps / abs(step), stretch=None if self.stretch is None else self.stretch[frames])

    def between(self, start: float, stop: float) -> "Motion":
        """Frames with ``start <= t <= stop`` seconds (either may be infinite)."""
        if np.isnan(start) or np.isnan(stop):
            raise MotionGraphError(f"between: times must be numbers, got {start} and {stop}")
        start = float(np.clip(start, -1.0, self.duration + 1.0))
        stop = float(np.clip(stop, -1.0, self.duration + 1.0))
        i0 = int(np.ceil(start * self.fps - 1e-9))
        i1 = int(np.floor(stop * self.fps + 1e-9)) + 1
        return self[max(i0, 0):min(i1, self.num_frames)]

    # -- resampling --------------------------------------------------------------
    def resample(self, fps: float) -> "Motion":
        """The motion at another frame rate, through every original frame: rotations on a
        C2 rotation spline (:class:`scipy.spatial.transform.RotationSpline`), translation on
        a cubic spline, so upsampling adds no kinks at the original frames (piecewise slerp
        would, and at 120 fps a kink reads as an acceleration spike). Clips of fewer than
        four frames use slerp and linear interpolation.

        Frames land at ``k / fps`` for every ``k`` with ``k / fps <= duration``.
        """
        if isinstance(fps, bool) or not isinstance(fps, (int, float, np.integer, np.floating)):
            raise MotionGraphError(f"fps: expected a number of frames a second, got {type(fps).__name__} {fps!r:.40}")
        if not (np.isfinite(fps) and fps > 0):
            raise MotionGraphError(f"fps must be positive, got {fps}")
        if abs(fps - self.fps) < 1e-9:
            return self
        frames = self.duration * fps + 1.0
        size = frames * self.skeleton.num_joints * 7 * 8      # rotations and world positions, bytes
        if size > MAX_RESAMPLED_BYTES:
            raise MotionGraphError(f"resampling {self.duration:.1f} s to {fps:g} fps makes {frames:.3g} frames, "
                                   f"about {size / 1e9:.1f} GB; at most {MAX_RESAMPLED_BYTES / 1e9:.0f} GB")
        n = int(np.floor(self.duration * fps + 1e-6)) + 1
        t_new = np.minimum(np.arange(n) / fps, self.duration)
        t_old = self.times
        if self.num_frames == 1:
            return self.with_(fps=fps)
        st = None
        if self.stretch is not None:          # factors near 1: linear is exact enough and stays in range
            st = np.stack([np.interp(t_new, t_old, c) for c in self.stretch.T], axis=1)
        rot = np.empty((n, self.skeleton.num_joints, 4))
        if self.num_frames < 4:
            tr = np.stack([np.interp(t_new, t_old, self.root_translation[:, k]) for k in range(3)], axis=-1)
            for j in range(self.skeleton.num_joints):
                rot[:, j] = Slerp(t_old, Rotation.from_quat(self.rotations[:, j]))(t_new).as_quat()
        else:
            tr = CubicSpline(t_old, self.root_translation, axis=0)(t_new)
            for j in range(self.skeleton.num_joints):  # a loop over joints, not frames
                rot[:, j] = RotationSpline(t_old, Rotation.from_quat(self.rotations[:, j]))(t_new).as_quat()
        return self.with_(rotations=quat.unroll(rot, axis=0), root_translation=tr, fps=fps, stretch=st)

    # -- mirroring ---------------------------------------------------------------
    def mirror(self, reference: np.ndarray | None = None) -> "Motion":
        """Left/right mirror image about the world Y-Z plane (x -> -x).

        Each joint takes its counterpart's world rotation reflected, times a constant
        correction so skeletons whose left and right local axes differ (Maya-style joint
        orients) still reproduce the reflected bone directions. The correction leaves one
        choice per bone, its twist about the bone; ``reference`` (a pose of world
        rotations (J, 4) in the character's facing frame, :func:`mirror_reference`) fixes
        it so that the mirrored reference has the reference's own local rotations, as a
        symmetric pose must. Mirrored clips made with one reference then blend with the
        unmirrored ones without twisting the limbs. Without it, the shortest arc is used.
        Mirroring twice with the same reference is the identity.
        """
        sk = self.skeleton
        mm = sk.mirror_map
        g = self.fk()
        correction = _mirror_corrections(sk, reference)
        grot = quat.mul(g.rotations[:, mm] * _FLIP, correction)
        parents = sk.parents
        local = np.empty_like(grot)
        for j in range(sk.num_joints):
            p = parents[j]
            local[:, j] = grot[:, j] if p < 0 else quat.inv_mul(grot[:, p], grot[:, j])
        root_pos = g.positions[:, sk.root] * np.array([-1.0, 1.0, 1.0])
        p = parents[sk.root]
        if p >= 0:
            root_pos = quat.inv_mul_vec(grot[:, p], root_pos - g.positions[:, p] * np.array([-1.0, 1.0, 1.0]))
        return self.with_(rotations=quat.normalize(local), root_translation=root_pos,
                          name=(self.name + "-mirror") if self.name else "",
                          stretch=None if self.stretch is None else self.stretch[:, mm])


_FLIP = np.array([1.0, -1.0, -1.0, 1.0])      # a rotation seen in the mirror (x -> -x)


def mirror_reference(motions) -> np.ndarray:
    """A reference pose for :meth:`Motion.mirror`: the mean world rotation of every joint
    (J, 4) over the frames of ``motions`` (one skeleton), each frame turned to face +Z
    (facing from the hips: the left hip is on the character's +X side). A walk's mean pose
    is nearly left/right symmetric, which is what the twist choice needs."""
    motions = list(motions)
    sk = motions[0].skeleton
    legs = sk.legs
    facing = []
    for m in motions:
        g = m.fk()
        across = g.positions[:, legs["left"].hip] - g.positions[:, legs["right"].hip]
        heading = np.arctan2(-across[:, 2], across[:, 0])   # forward = across x up = (-az, 0, ax)
        facing.append(quat.yaw_mul(-heading[:, None], g.rotations))
    return quat.mean(np.concatenate(facing))


def _twist_about(q: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """The twist part of rotation ``q`` about unit ``axis`` (swing-twist decomposition)."""
    t = np.r_[np.dot(q[:3], axis) * axis, q[3]]
    n = np.linalg.norm(t)
    return t / n if n > 1e-12 else quat.identity()


def _mirror_corrections(sk, reference: np.ndarray | None = None) -> np.ndarray:
    """Per joint a constant rotation C with C o_c = S o_m(c) for its children's offsets.

    Chosen consistently along each chain: a joint starts from its parent's correction and
    adds the rotation its own children need. A joint with one child is free to twist about
    it: with a ``reference`` pose the twist is the one that makes the mirrored reference's
    world rotation nearest the reference's own; without, the smallest. (Shortest arcs
    chosen per joint alone disagree in twist; the mirrored poses are still right, but
    blending them with unmirrored clips then swings the limbs.)
    """
    mm = sk.mirror_map
    S = np.array([-1.0, 1.0, 1.0])
    C = np.tile(quat.identity(), (sk.num_joints, 1))
    # the root and the static joints above it face the world, not the character: their
    # reference rotations carry the heading, so they keep the shortest arc
    above = {sk.root, *sk.ancestors(sk.root)}
    for j in range(sk.num_joints):
        p = sk.parents[j]
        base = C[p] if p >= 0 else quat.identity()
        src, dst = [], []
        for c in sk.children(j):
            src.append(sk.offsets[c])
            dst.append(S * sk.offsets[mm[c]])
        for e in np.flatnonzero(sk.end_parents == j):
            src.append(sk.end_sites[e])
            me = np.flatnonzero(sk.end_parents == mm[j])
            dst.append(S * sk.end_sites[me[0]] if len(me) else S * sk.end_sites[e])
        src = np.array(src).reshape(-1, 3)
        dst = np.array(dst).reshape(-1, 3)
        keep = (np.linalg.norm(src, axis=1) > 1e-9) & (np.linalg.norm(dst, axis=1) > 1e-9)
        local = src[keep]
        src, dst = quat.mul_vec(base, src[keep]), dst[keep]
        if len(src) == 0 or np.allclose(src, dst, atol=1e-9):
            C[j] = base
        elif len(src) == 1:
            C[j] = quat.mul(quat.between(src[0], dst[0]), base)
        else:
            import warnings
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                C[j] = quat.mul(Rotation.align_vectors(dst, src)[0].as_quat(), base)
        if reference is not None and len(local) <= 1 and j not in above:
            # the mirrored reference's rotation of j is reflect(W_m(j)) C; twist C about the
            # bone (or, with no bone to keep, turn it freely) to bring that nearest W_j
            X = quat.mul(reference[mm[j]] * _FLIP, C[j])
            D = quat.canonical(quat.inv_mul(X, reference[j]))
            if len(local):
                D = _twist_about(D, local[0] / np.linalg.norm(local[0]))
            C[j] = quat.normalize(quat.mul(C[j], D))
    return C


def concatenate(motions) -> Motion:
    """Frames of several motions of one skeleton and fps, one after another (no alignment)."""
    motions = list(motions)
    if not motions:
        raise MotionGraphError("concatenate: no motions given")
    first = motions[0]
    for m in motions[1:]:
        if not m.skeleton.is_compatible(first.skeleton):
            raise MotionGraphError("concatenate: motions have different skeletons")
        if abs(m.fps - first.fps) > 1e-6:
            raise MotionGraphError(f"concatenate: fps differ ({first.fps} vs {m.fps})")
    stretch = None
    if any(m.stretch is not None for m in motions):
        stretch = np.concatenate([np.ones((m.num_frames, m.skeleton.num_joints)) if m.stretch is None
                                  else m.stretch for m in motions])
    return first.with_(rotations=np.concatenate([m.rotations for m in motions]),
                       root_translation=np.concatenate([m.root_translation for m in motions]), stretch=stretch)


def expect_motion(obj, what: str = "motion") -> None:
    """``obj`` is a :class:`Motion` (or stands in for one: it has ``positions`` and ``fps``),
    else a one-line error naming ``what``."""
    if not (isinstance(obj, Motion) or (hasattr(obj, "positions") and hasattr(obj, "fps"))):
        raise MotionGraphError(f"{what}: expected a Motion (motiongraph.read_bvh(file)), got {type(obj).__name__}")
