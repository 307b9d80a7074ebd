"""Analytic two-bone leg IK, batched over frames.

With thigh ``a``, shin ``b`` and hip-to-target distance ``c`` (clamped to
``[|a - b| + eps, a + b - eps]``) the wanted hip-ankle distance is known; the knee turns
about the knee's hinge, an axis fixed in the thigh's frame (:func:`hinge_axis`), by the
angle that gives exactly that distance (solved in closed form, so it holds for bones that
are not at right angles to the hinge, as on skeletons whose knees bend a little sideways),
then the whole leg turns about the hip by the shortest arc onto the target. Of the two
turns that give the distance, the one nearest the planar estimate (the knee angle signed
about the hinge) is taken, so a leg passing through straight stays continuous and the
knee never flips; an unchanged target gives the captured pose back exactly.

A captured leg's own bend plane is no axis to bend about: on a nearly straight leg it is
noise, and where it is bent a few degrees sideways its normal can turn through the hinge
at right angles and flip side from one frame to the next (the knee then jumps; measured
on held-out CMU-skeleton walks at 120 fps). ``bend="plane"`` keeps that older choice (the
plane where the knee is clearly bent, blending into the hinge as it straightens) for
comparison.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import quat

__all__ = ["LegSolution", "two_bone", "hinge_axis"]

_CLEAR_BEND = np.sin(np.radians(20.0))   # bend="plane": a knee bent this much defines its plane


class LegSolution(NamedTuple):
    """World rotations (N, 4) of hip (thigh) and knee (shin), and the reached ankle (N, 3)."""

    hip_rotation: np.ndarray
    knee_rotation: np.ndarray
    ankle_position: np.ndarray


def hinge_axis(hip_rot, hip, knee, ankle, eps: float = 1e-3) -> np.ndarray:
    """The knee's bending axis in the thigh's local frame (3,), averaged over frames where
    the leg is bent; a fallback for straight-leg frames."""
    u, v = hip - knee, ankle - knee
    n = quat.cross(u, v)
    norm = quat.length(n)
    ok = norm > eps * quat.length(u) * quat.length(v)
    if not np.any(ok):
        return np.array([1.0, 0.0, 0.0])
    local = quat.inv_mul_vec(hip_rot[ok], n[ok] / norm[ok, None])
    m = local.mean(axis=0)
    return m / max(np.linalg.norm(m), 1e-12)


def _soften(c, c0, L, soft):
    """The reach actually asked of the leg: extension beyond the current ``c0`` eases into
    the leg's length ``L`` above ``soft * L`` (C1, monotone), so a nearly straight knee is
    never whipped through its singular region; bending and unchanged targets pass as given."""
    s = soft * L
    span = np.maximum(L - s, 1e-9)

    def f(x):
        return np.where(x <= s, x, s + span * (1.0 - np.exp(-(x - s) / span)))
    return np.where(c > c0, c0 + f(c) - f(np.minimum(c0, c)), c)


def _soften_weighted(c, L, soft, weight):
    """The reach asked of the leg, eased by ``weight`` (N,) in [0, 1] towards the soft
    reach ``L - k log(1 + exp((L - c) / k))`` with ``k = (1 - soft) L / 2``: a smooth
    minimum of ``c`` and the leg's length, a function of the target distance alone
    (whatever the captured extension), so a target sweeping past full extension opens the
    knee ever more slowly instead of stopping it dead. It asks less than ``c`` by 0.1 mm at
    ``c = L - 4k`` and by ``k ln 2`` at ``c = L``; where ``weight`` is 0 (the edge of a
    correction) the target is asked as given, so the IK joins the untouched frames."""
    k = np.maximum(0.5 * (1.0 - soft) * L * weight, 1e-12 * L)
    return L - k * np.logaddexp(0.0, (L - c) / k)


def reach_distance(c, c0, a, b, *, soft: float | None = 0.99, soft_weight=None, eps: float = 1e-4):
    """The hip-ankle distance (N,) :func:`two_bone` gives a leg of thigh ``a`` and shin ``b``
    (N,) asked for a target ``c`` (N,) from the hip, the ankle now ``c0`` from it: the soft
    reach (as in :func:`two_bone`) clamped to what the bones can span. The ankle lands on
    the hip-target line at this distance, so where it will be is known before solving."""
    L = a + b
    if soft is not None and soft_weight is not None:
        c = _soften_weighted(c, L, soft, np.asarray(soft_weight, dtype=float))
    elif soft is not None:
        c = _soften(c, c0, L, soft)
    # a leg captured straighter than the clamp keeps its own extension: clamped there, an
    # unchanged target bent the knee about the hinge (a dance clip's kick at 120 fps: the
    # knee 1.6 cm off its captured place on the frames the leg was straight)
    top = np.maximum(L * (1.0 - eps), np.minimum(c0, L * (1.0 - 1e-9)))
    return np.clip(c, np.abs(a - b) + eps * L, top)


def two_bone(hip_rot, knee_rot, hip, knee, ankle, target, *, axis_local=None, eps: float = 1e-4,
             soft: float | None = 0.99, soft_weight=None, bend: str = "hinge") -> LegSolution:
    """Rotate thigh and shin so the ankle reaches ``target``.

    All inputs are world quantities of N frames: rotations (N, 4), positions (N, 3).
    ``axis_local`` is the knee's hinge axis in the thigh frame (:func:`hinge_axis` of
    these frames when None); the knee turns about it (``bend="hinge"``), or about the
    leg's own bend plane where clearly bent (``bend="plane"``, see the module docstring).
    Targets out of reach are approached as closely as the clamped leg allows. With
    ``soft``, extension beyond the current pose is eased above ``soft`` of the leg's
    length (the target is then reached a few millimetres short rather than snapping the
    knee straight); None reaches exactly wherever the leg can. With ``soft_weight`` (N,)
    the softening is instead a smooth function of the target distance alone, applied by
    that weight (:func:`_soften_weighted`; the solver passes each correction's ease).
    """
    u, v = hip - knee, ankle - knee
    uxv, uv = quat.cross(u, v), quat.dot(u, v)
    a = quat.length(u)
    b = quat.length(v)
    d = target - hip
    c = reach_distance(quat.length(d), quat.length(ankle - hip), a, b, soft=soft, soft_weight=soft_weight, eps=eps)
    cos1 = np.clip((a * a + b * b - c * c) / np.maximum(2 * a * b, 1e-12), -1.0, 1.0)
    if axis_local is None:
        axis_local = hinge_axis(hip_rot, hip, knee, ankle)
    hinge = quat.mul_vec(hip_rot, np.broadcast_to(axis_local, hip.shape))
    if bend == "hinge":
        axis = hinge
    elif bend == "plane":
        # the leg's own bend plane where it is clearly bent, blending into the hinge as it
        # straightens, on the hinge's side
        n = uxv
        sin_bend = quat.length(n) / np.maximum(a * b, 1e-12)
        n = np.where((quat.dot(n, hinge) < 0)[:, None], -n, n)
        n = n / np.maximum(quat.length(n)[..., None], 1e-300)
        x = np.clip(sin_bend / _CLEAR_BEND, 0.0, 1.0)
        w = (x * x * (3 - 2 * x))[:, None]
        axis = w * n + (1 - w) * hinge
        axis = axis / np.maximum(quat.length(axis)[..., None], 1e-12)
    else:
        raise ValueError(f"bend must be 'hinge' or 'plane', got {bend!r}")
    # interior knee angle, signed about that axis, now and wanted; the change wrapped
    phi0 = np.arctan2(quat.dot(uxv, axis), uv)
    delta = quat.wrap(np.arccos(cos1) - phi0)
    # Exact where the bones are not at right angles to the axis: turning the shin by theta
    # about it gives u . R(theta) v = A cos(theta) + B sin(theta) + C, which must equal
    # a b cos1 (the wanted hip-ankle distance); of its two roots take the one nearest the
    # planar estimate (the same where the bones are at right angles to the axis)
    ku, kv = quat.dot(axis, u), quat.dot(axis, v)
    A = uv - ku * kv
    B = quat.dot(u, quat.cross(axis, v))
    R = np.hypot(A, B)
    ok = R > 1e-9 * a * b
    spread = np.arccos(np.clip((a * b * cos1 - ku * kv) / np.where(ok, R, 1.0), -1.0, 1.0))
    base = np.arctan2(B, A)
    roots = np.stack([base + spread, base - spread])
    off = np.abs(quat.wrap(roots - delta))
    exact = np.where(off[0] <= off[1], roots[0], roots[1])
    delta = np.where(ok, quat.wrap(exact), delta)
    r_knee = quat.from_axis_angle(axis, delta)
    ankle1 = knee + quat.mul_vec(r_knee, v)
    r_hip = quat.between(ankle1 - hip, d)
    hip_new = quat.mul(r_hip, hip_rot)
    knee_new = quat.mul(r_hip, quat.mul(r_knee, knee_rot))
    reached = hip + quat.mul_vec(r_hip, ankle1 - hip)
    return LegSolution(hip_new, knee_new, reached)
