"""Forward kinematics for whole clips in one batched call.

``fk`` loops over joints (parents precede children) and never over frames: each step
is a vectorised quaternion product over all ``T`` frames.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import quat

__all__ = ["GlobalPose", "fk", "fk_update", "fk_update_deferred", "bone_offsets", "translated", "translated_positions",
           "root_world", "local_from_world_root", "local_root_position", "ancestors_transform"]


class GlobalPose(NamedTuple):
    """World rotations (T, J, 4) and positions (T, J, 3), metres."""

    rotations: np.ndarray
    positions: np.ndarray


def fk(skeleton, rotations: np.ndarray, root_translation: np.ndarray, *, stretch=None) -> GlobalPose:
    """World transforms of every joint.

    Parameters
    ----------
    skeleton : Skeleton
    rotations : (T, J, 4) local joint rotations, scalar-last unit quaternions.
    root_translation : (T, 3) local translation of ``skeleton.root`` (metres); every
        other joint is translated by its rest offset.
    stretch : (T, J) or None, each rest offset's length factor per frame
        (:attr:`motiongraph.motion.Motion.stretch`; None: rest lengths).
    """
    rotations = np.asarray(rotations, dtype=float)
    root_translation = np.asarray(root_translation, dtype=float)
    T, J = rotations.shape[:2]
    if J != skeleton.num_joints or root_translation.shape != (T, 3):
        raise ValueError(f"fk: expected rotations (T, {skeleton.num_joints}, 4) and root_translation "
                         f"(T, 3), got {rotations.shape} and {root_translation.shape}")
    # Component-major layout (J, 4, T): every operand below is a contiguous (T,) vector.
    L = np.ascontiguousarray(rotations.transpose(1, 2, 0))
    G = np.empty_like(L)
    P = np.empty((J, 3, T))
    parents = skeleton.parents
    offsets = skeleton.offsets
    root = skeleton.root
    stretched = _stretched_joints(stretch)
    for j in range(J):
        p = parents[j]
        if p < 0:
            G[j] = L[j]
            P[j] = root_translation.T if j == root else offsets[j][:, None]
            continue
        if j == root:
            v = root_translation.T
        elif j in stretched:
            v = offsets[j][:, None] * stretch[:, j]
        else:
            v = offsets[j]
        _compose(G[p], P[p], L[j], v, G[j], P[j])
    grot = np.ascontiguousarray(G.transpose(2, 0, 1))
    gpos = np.ascontiguousarray(P.transpose(2, 0, 1))
    return GlobalPose(grot, gpos)


def _compose(a, pa, b, v, g, pos) -> None:
    """One joint of forward kinematics in component-major layout: its world rotation
    ``g`` (4, n) = ``a b`` and position ``pos`` (3, n) = ``pa + a v``, from its parent's
    world rotation ``a`` (4, n) and position ``pa`` (3, n), its local rotation ``b`` (4, n)
    and offset ``v`` ((3,) or (3, n)). Written into ``g`` and ``pos``."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    g[0] = aw * bx + ax * bw + ay * bz - az * by
    g[1] = aw * by - ax * bz + ay * bw + az * bx
    g[2] = aw * bz + ax * by - ay * bx + az * bw
    g[3] = aw * bw - ax * bx - ay * by - az * bz
    vx, vy, vz = v
    # v + 2w (u x v) + 2 u x (u x v), u = (ax, ay, az)
    tx = 2.0 * (ay * vz - az * vy)
    ty = 2.0 * (az * vx - ax * vz)
    tz = 2.0 * (ax * vy - ay * vx)
    pos[0] = pa[0] + vx + aw * tx + (ay * tz - az * ty)
    pos[1] = pa[1] + vy + aw * ty + (az * tx - ax * tz)
    pos[2] = pa[2] + vz + aw * tz + (ax * ty - ay * tx)


def _stretched_joints(stretch) -> frozenset:
    """The joints whose stretch factor differs from 1 on some frame."""
    if stretch is None:
        return frozenset()
    return frozenset(np.flatnonzero(np.any(np.asarray(stretch) != 1.0, axis=0)).tolist())


def bone_offsets(skeleton, j: int, stretch=None, frames=slice(None)) -> np.ndarray:
    """Joint ``j``'s offset from its parent on ``frames``: (3,) at rest, or (n, 3) stretched."""
    if stretch is None or np.all(stretch[frames, j] == 1.0):
        return skeleton.offsets[j]
    return skeleton.offsets[j] * np.asarray(stretch[frames, j])[:, None]


def subtree(skeleton, joints) -> np.ndarray:
    """The joints ``joints`` and all their descendants, in index order (parents first)."""
    inside = np.zeros(skeleton.num_joints, dtype=bool)
    inside[np.asarray(list(joints), dtype=int)] = True
    for j in range(skeleton.num_joints):           # parents precede children
        p = skeleton.parents[j]
        if p >= 0 and inside[p]:
            inside[j] = True
    return np.flatnonzero(inside)


def fk_update(skeleton, rotations: np.ndarray, base: GlobalPose, joints, frames=None, *,
              stretch=None) -> GlobalPose:
    """The world pose of local ``rotations`` (T, J, 4) (and ``stretch``, see :func:`fk`) that
    differ from those ``base`` was computed from only at ``joints`` (whose descendants then
    move with them), and only on ``frames`` (indices or a (T,) mask; all when None): only
    that subtree on those frames is recomputed, everything else is ``base``'s. The root's
    translation must be unchanged. New arrays; equal to :func:`fk` up to rounding."""
    positions, world_rotations = fk_update_deferred(skeleton, rotations, base, joints, frames, stretch=stretch)
    return GlobalPose(world_rotations(), positions)


def fk_update_deferred(skeleton, rotations: np.ndarray, base: GlobalPose, joints, frames=None, *, stretch=None):
    """:func:`fk_update` as ``(positions, world_rotations)``: the new positions (T, J, 3) and
    a function making the new world rotations (T, J, 4) when called (``base``'s with the
    subtree's written over them: a copy of the whole array a caller wanting positions only
    need not pay for). ``base``'s arrays must not change until it is called."""
    rotations = np.asarray(rotations, dtype=float)
    G0 = base.rotations
    P = np.array(base.positions)
    f = slice(None) if frames is None else np.flatnonzero(frames) if np.asarray(frames).dtype == bool else frames
    if frames is not None and len(f) > 0.7 * rotations.shape[0]:
        f = slice(None)             # most frames: whole columns are cheaper than gathers
    sub = subtree(skeleton, joints)
    for j in sub:
        if skeleton.parents[j] < 0 or j == skeleton.root:
            raise ValueError("fk_update: the root and joints above it cannot change; use fk")
    if not len(sub) or (not isinstance(f, slice) and not len(f)):
        return P, lambda: np.array(G0)
    # joints in one run of indices (a skeleton's legs usually are): slices, not gathers
    cols = slice(int(sub[0]), int(sub[-1]) + 1) if sub[-1] - sub[0] + 1 == len(sub) else sub
    # the subtree on those frames, component-major (k, 4, n) as in fk
    L = np.ascontiguousarray((rotations[f, cols] if isinstance(f, slice) else rotations[f[:, None], sub])
                             .transpose(1, 2, 0))
    n = L.shape[2]
    Gs = np.empty_like(L)
    Ps = np.empty((len(sub), 3, n))
    at = {int(j): i for i, j in enumerate(sub)}
    for i, j in enumerate(sub):
        p = int(skeleton.parents[j])
        if p in at:
            a, pa = Gs[at[p]], Ps[at[p]]
        else:
            a, pa = np.ascontiguousarray(G0[f, p].T), np.ascontiguousarray(P[f, p].T)
        v = bone_offsets(skeleton, j, stretch, f)
        _compose(a, pa, L[i], v.T if v.ndim == 2 else v, Gs[i], Ps[i])
    if isinstance(f, slice):
        P[:, cols] = Ps.transpose(2, 0, 1)
    else:
        P[f[:, None], sub] = Ps.transpose(2, 0, 1)

    def world_rotations():
        G = np.array(G0)
        if isinstance(f, slice):
            G[:, cols] = Gs.transpose(2, 0, 1)
        else:
            G[f[:, None], sub] = Gs.transpose(2, 0, 1)
        return G
    return P, world_rotations


def translated(skeleton, base: GlobalPose, shift: np.ndarray) -> GlobalPose:
    """The world pose ``base`` with the root and everything below it moved by the world
    offsets ``shift`` (T, 3) (the root's translation changed, nothing else). New positions;
    the rotations do not change: ``base``'s when they are read-only (a motion's cached pose),
    else a copy."""
    R = base.rotations
    return GlobalPose(np.array(R) if R.flags.writeable else R, translated_positions(skeleton, base.positions, shift))


def translated_positions(skeleton, positions: np.ndarray, shift: np.ndarray) -> np.ndarray:
    """World ``positions`` (T, J, 3) with the root and everything below it moved by the world
    offsets ``shift`` (T, 3) (:func:`translated`'s positions). A new array."""
    P0 = positions
    T, J = P0.shape[:2]
    # one contiguous add of the shift repeated per joint (a (T, 1, 3) broadcast, or a gather
    # of the joints below the root, is several times slower on these shapes)
    P = (P0.reshape(T, 3 * J) + np.tile(np.asarray(shift, dtype=float), J)).reshape(T, J, 3)
    if skeleton.root > 0:                          # static joints above the root stay
        below = subtree(skeleton, [skeleton.root])
        if len(below) < J:
            still = np.setdiff1d(np.arange(J), below)
            P[:, still] = P0[:, still]
    return P


def ancestors_transform(skeleton, rotations0: np.ndarray):
    """World rotation and position of the root's parent frame from one frame's rotations
    (the joints above the root are static by construction of the reader)."""
    q = quat.identity()
    p = np.zeros(3)
    for j in reversed(skeleton.ancestors(skeleton.root)):
        p = p + quat.mul_vec(q, skeleton.offsets[j])
        q = quat.mul(q, rotations0[j])
    return q, p


def root_world(skeleton, rotations: np.ndarray, root_translation: np.ndarray):
    """World rotation (T, 4) and position (T, 3) of the root joint, without a full FK."""
    q0, p0 = ancestors_transform(skeleton, rotations[0])
    r = skeleton.root
    return quat.mul(q0, rotations[:, r]), p0 + quat.mul_vec(q0, root_translation)


def local_from_world_root(skeleton, rotations0: np.ndarray, world_rotation: np.ndarray,
                          world_position: np.ndarray, *, ancestors=None):
    """Inverse of :func:`root_world`: the root's local rotation (T, 4) and translation (T, 3).
    ``ancestors``: the root's parent frame ``(q, p)`` from ``rotations0``
    (:func:`ancestors_transform`) where the caller keeps it for many calls."""
    q0, p0 = ancestors_transform(skeleton, rotations0) if ancestors is None else ancestors
    if _usual(q0, p0):                                            # the usual root: world = local
        return np.array(world_rotation, dtype=float), np.array(world_position, dtype=float)
    return quat.inv_mul(q0, world_rotation), quat.inv_mul_vec(q0, world_position - p0)


def local_root_position(ancestors, world_position: np.ndarray) -> np.ndarray:
    """:func:`local_from_world_root`'s translation (T, 3) alone, from the root's parent frame
    ``ancestors`` (:func:`ancestors_transform`). A new array."""
    q0, p0 = ancestors
    if _usual(q0, p0):
        return np.array(world_position, dtype=float)
    return quat.inv_mul_vec(q0, world_position - p0)


def _usual(q0, p0) -> bool:
    """Whether the root's parent frame is the identity (a root with no joints above it)."""
    return not p0.any() and q0[3] == 1.0 and not q0[:3].any()
