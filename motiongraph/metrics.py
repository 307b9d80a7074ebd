"""Quality measures: footplant drift, foot skate, pops, constraint error, path following.

Definitions (the project's DESIGN notes):

- **footplant drift**: per toe, plants are runs of at least 0.25 s in which the toe is
  within 3 cm of its own lowest height; drift is the largest ground distance of the toe
  from its median position over the middle 60% of the plant, in cm. Captured walks show
  about 0.3-1.2 cm.
- **foot skate**: toe ground speed times ``clamp(2 - 2**(h/H), 0, 1)``, H = 2.5 cm,
  averaged over frames (cm/s); **skate ratio**: share of frames in which a toe below 5 cm
  slides faster than 0.5 m/s, the speed averaged over 0.25 s.
- **pops**: largest joint acceleration (second difference times fps squared), m/s^2.
- **path following**: the root's ground track smoothed over 1 s, matched to the target in
  order; mean and 95th percentile distance, coverage and largest fall-back.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.ndimage import uniform_filter1d

from .constraints import runs

__all__ = ["Drift", "footplant_drift", "foot_skate", "skate_ratio", "pops", "Pops", "constraint_error",
           "PathFollowing", "path_following", "toe_joints", "summary"]


def toe_joints(skeleton) -> list[int]:
    legs = skeleton.legs
    return [legs["left"].toe, legs["right"].toe]


def _ground_level(h: np.ndarray) -> np.ndarray:
    return np.percentile(h, 1, axis=0)


class Drift(NamedTuple):
    """Per-plant drift values (cm), their mean and 95th percentile, and the plants."""

    values: np.ndarray
    mean: float
    p95: float
    plants: list


def footplant_drift(motion, *, joints=None, height: float = 0.03, min_duration: float = 0.25,
                    middle: float = 0.6) -> Drift:
    """Footplant drift in cm (see the module docstring)."""
    joints = toe_joints(motion.skeleton) if joints is None else list(joints)
    p = motion.positions[:, joints]
    h = p[..., 1] - _ground_level(p[..., 1])
    min_len = int(np.ceil(min_duration * motion.fps))
    values, plants = [], []
    for f, j in enumerate(joints):
        for a, b in runs(h[:, f] < height):
            if b - a < min_len:
                continue
            n = b - a
            cut = int(round(n * (1 - middle) / 2))
            seg = p[a + cut:b - cut, f][:, [0, 2]]
            if len(seg) == 0:
                continue
            med = np.median(seg, axis=0)
            values.append(100.0 * np.linalg.norm(seg - med, axis=1).max())
            plants.append((int(j), int(a), int(b)))
    v = np.array(values)
    if len(v) == 0:
        return Drift(v, float("nan"), float("nan"), plants)
    return Drift(v, float(v.mean()), float(np.percentile(v, 95)), plants)


def _toe_h_v(motion, joints):
    joints = toe_joints(motion.skeleton) if joints is None else list(joints)
    p = motion.positions[:, joints]
    h = p[..., 1] - _ground_level(p[..., 1])
    g = p[..., [0, 2]]
    v = np.linalg.norm(np.gradient(g, axis=0), axis=-1) * motion.fps if len(g) > 1 else np.zeros(h.shape)
    return h, v


def foot_skate(motion, *, joints=None, H: float = 0.025) -> float:
    """Mean toe ground speed weighted by closeness to the ground, cm/s."""
    h, v = _toe_h_v(motion, joints)
    w = np.clip(2.0 - np.power(2.0, h / H), 0.0, 1.0)
    return float(100.0 * np.mean(v * w))


def skate_ratio(motion, *, joints=None, height: float = 0.05, speed: float = 0.5, window: float = 0.25) -> float:
    """Share of (frame, toe) samples with the toe below ``height`` sliding faster than ``speed``
    (speed averaged over ``window`` seconds)."""
    h, v = _toe_h_v(motion, joints)
    k = max(1, int(round(window * motion.fps)))
    va = uniform_filter1d(v, size=k, axis=0, mode="nearest")
    return float(np.mean((h < height) & (va > speed)))


class Pops(NamedTuple):
    """Largest joint acceleration (m/s^2), the frame and joint where it is, and per-frame maxima."""

    max: float
    frame: int
    joint: int
    per_frame: np.ndarray


def pops(motion, *, frames=None) -> Pops:
    """Joint accelerations from second differences of world positions (m/s^2)."""
    p = motion.positions
    if len(p) < 3:
        return Pops(0.0, 0, 0, np.zeros(len(p)))
    acc = np.linalg.norm(p[2:] - 2 * p[1:-1] + p[:-2], axis=-1) * motion.fps ** 2  # (T-2, J)
    per_frame = np.r_[0.0, acc.max(axis=1), 0.0]
    if frames is not None:
        mask = np.zeros(len(per_frame), dtype=bool)
        mask[np.asarray(frames)] = True
        per_frame = np.where(mask, per_frame, 0.0)
    t = int(np.argmax(per_frame))
    j = int(np.argmax(acc[t - 1])) if 0 < t < len(p) - 1 else 0
    return Pops(float(per_frame[t]), t, j, per_frame)


def constraint_error(motion, joints, targets) -> np.ndarray:
    """Distance (m) of each constrained joint from its target, NaN where free: (T, F)."""
    p = motion.positions[:, np.asarray(joints)]
    return np.linalg.norm(p - targets, axis=-1)


class PathFollowing(NamedTuple):
    """How a motion follows a target: distances in metres, coverage as a share of the
    target's length, fall-back as metres walked backwards along the target."""

    mean: float
    p95: float
    max: float
    coverage: float
    fallback: float


def path_following(motion, target, *, smooth: float = 1.0, window: float = 3.0) -> PathFollowing:
    """Follow the root's smoothed ground track along ``target`` (a Path) in order.

    Each track point is matched to the nearest target point within ``window`` metres of
    arc length ahead of or behind the previous match, so a figure eight is followed branch
    by branch rather than jumping where it crosses itself.
    """
    g = motion.positions[:, motion.skeleton.root][:, [0, 2]]
    k = max(1, int(round(smooth * motion.fps)))
    g = uniform_filter1d(g, size=k, axis=0, mode="nearest")
    step = 0.02
    n = max(2, int(np.ceil(target.length / step)) + 1)
    s = np.linspace(0.0, target.length, n)
    pts = target.point(target.param_at_length(s))
    w = int(np.ceil(window / step))
    cur = 0
    idx = np.empty(len(g), dtype=int)
    dist = np.empty(len(g))
    for i, q in enumerate(g):  # sequential by nature: each match depends on the last
        lo, hi = max(0, cur - w), min(n, cur + w + 1)
        d = np.linalg.norm(pts[lo:hi] - q, axis=1)
        m = int(np.argmin(d))
        cur = lo + m
        idx[i] = cur
        dist[i] = d[m]
    reached = np.maximum.accumulate(s[idx])
    fallback = float(np.max(reached - s[idx]))
    return PathFollowing(float(dist.mean()), float(np.percentile(dist, 95)), float(dist.max()),
                         float(reached[-1] / max(target.length, 1e-9)), fallback)


def summary(motion) -> dict:
    """Drift, skate and pop figures of a motion as a flat dict (for reports)."""
    d = footplant_drift(motion)
    pp = pops(motion)
    return {"drift_mean_cm": d.mean, "drift_p95_cm": d.p95, "plants": len(d.values),
            "skate_cm_s": foot_skate(motion), "skate_ratio": skate_ratio(motion),
            "max_accel_m_s2": pp.max}
