"""Analytic two-bone leg IK, batched over frames.

With thigh ``a``, shin ``b`` and hip-to-target distance ``c`` (clamped to
``[|a - b| + eps, a + b - eps]``) the knee angle follows from the law of cosines; the knee
turns about its current bending axis (a hinge axis fixed in the thigh's frame is used
where the leg is straight and the axis is undefined), then the whole leg turns about the
hip by the shortest arc onto the target, so the knee stays in the plane spanned by
hip-to-target and its original direction and never flips.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import quat

__all__ = ["LegSolution", "two_bone", "hinge_axis"]


class LegSolution(NamedTuple):
    """World rotations (N, 4) of hip (thigh) and knee (shin), and the reached ankle (N, 3)."""

    hip_rotation: np.ndarray
    knee_rotation: np.ndarray
    ankle_position: np.ndarray


def hinge_axis(hip_rot, hip, knee, ankle, eps: float = 1e-3) -> np.ndarray:
    """The knee's bending axis in the thigh's local frame (3,), averaged over frames where
    the leg is bent; a fallback for straight-leg frames."""
    u, v = hip - knee, ankle - knee
    n = np.cross(u, v)
    norm = np.linalg.norm(n, axis=-1)
    ok = norm > eps * np.linalg.norm(u, axis=-1) * np.linalg.norm(v, axis=-1)
    if not np.any(ok):
        return np.array([1.0, 0.0, 0.0])
    local = quat.inv_mul_vec(hip_rot[ok], n[ok] / norm[ok, None])
    m = local.mean(axis=0)
    return m / max(np.linalg.norm(m), 1e-12)


def two_bone(hip_rot, knee_rot, hip, knee, ankle, target, *, axis_local=None, eps: float = 1e-4) -> LegSolution:
    """Rotate thigh and shin so the ankle reaches ``target``.

    All inputs are world quantities of N frames: rotations (N, 4), positions (N, 3).
    ``axis_local`` is the hinge axis in the thigh frame used where the knee is straight.
    Targets out of reach are approached as closely as the clamped leg allows.
    """
    u, v = hip - knee, ankle - knee
    a = np.linalg.norm(u, axis=-1)
    b = np.linalg.norm(v, axis=-1)
    d = target - hip
    c = np.linalg.norm(d, axis=-1)
    c = np.clip(c, np.abs(a - b) + eps * (a + b), (a + b) * (1.0 - eps))
    cos0 = np.clip(np.sum(u * v, axis=-1) / np.maximum(a * b, 1e-12), -1.0, 1.0)
    cos1 = np.clip((a * a + b * b - c * c) / np.maximum(2 * a * b, 1e-12), -1.0, 1.0)
    delta = np.arccos(cos1) - np.arccos(cos0)
    n = np.cross(u, v)
    nn = np.linalg.norm(n, axis=-1, keepdims=True)
    if axis_local is None:
        axis_local = hinge_axis(hip_rot, hip, knee, ankle)
    fallback = quat.mul_vec(hip_rot, np.broadcast_to(axis_local, hip.shape))
    # orient the fallback like the current bend so straight frames bend the usual way
    weak = nn[:, 0] < 1e-6 * np.maximum(a * b, 1e-12)
    axis = np.where(weak[:, None], fallback, n / np.maximum(nn, 1e-300))
    r_knee = quat.from_axis_angle(axis, delta)
    ankle1 = knee + quat.mul_vec(r_knee, v)
    r_hip = quat.between(ankle1 - hip, d)
    hip_new = quat.mul(r_hip, hip_rot)
    knee_new = quat.mul(r_hip, quat.mul(r_knee, knee_rot))
    reached = hip + quat.mul_vec(r_hip, ankle1 - hip)
    return LegSolution(hip_new, knee_new, reached)
