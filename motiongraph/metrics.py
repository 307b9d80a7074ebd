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
- **plan quality** (the walk the planner chose, before any path edit; DESIGN "Measures per
  stage"): walk and target resampled every 5 cm, the walk's ground track smoothed over 1 s
  and the target over the same distance, compared at equal fractions of their arc lengths:
  deviation, *local shape deviation* (RMS after the best rigid 2D alignment of each 5 m
  window, stepping 1 m), *bend* (mean |target turning - walk turning|, turning = change of
  heading per metre over 1 m windows: what the path edit must add), *turn agreement* (share
  of the target's clear turns, |turning| >= 0.1 rad/m, that the walk takes the same way),
  and the *end gap* (distance of the walk's last ground point from the target's end).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.ndimage import uniform_filter1d

from .constraints import runs, target_errors
from .errors import MotionGraphError
from .motion import expect_motion
from .path import check_path

__all__ = ["Drift", "footplant_drift", "foot_skate", "skate_ratio", "pops", "Pops", "jumps", "smooth_pops",
           "JUMP_STEP", "JUMP_FACTOR", "constraint_error",
           "PathFollowing", "path_following", "PlanQuality", "plan_quality", "turning_per_metre", "end_gap",
           "toe_joints", "summary"]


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
                    middle: float = 0.6, plants=None) -> Drift:
    """Footplant drift in cm (see the module docstring).

    ``plants``: measure these runs ``(joint, start, stop)`` instead of finding them in
    ``motion``, e.g. another motion's ``Drift.plants``. A path edit judged on its input's
    plants is measured frame for frame like with like; found in the edit itself, a run's
    ends move with the toe's height against the 3 cm threshold, and a toe landing half a
    millimetre lower joins its approach to the plant (a captured walk at 120 fps: one
    plant 0.06 -> 8.8 cm, the walk's mean 0.20 -> 0.60, with the toe where the capture's
    was to the millimetre)."""
    expect_motion(motion)
    joints = toe_joints(motion.skeleton) if joints is None else list(joints)
    p = motion.positions[:, joints]
    h = p[..., 1] - _ground_level(p[..., 1])
    min_len = int(np.ceil(min_duration * motion.fps))
    if plants is None:
        found = [(f, j, a, b) for f, j in enumerate(joints) for a, b in runs(h[:, f] < height) if b - a >= min_len]
    else:
        col = {int(j): f for f, j in enumerate(joints)}
        T = motion.num_frames
        found = []
        for j, a, b in plants:
            if int(j) not in col or not (0 <= int(a) < int(b) <= T):
                raise MotionGraphError(f"plant {(j, a, b)} is not a run of one of joints {joints} within {T} frames")
            found.append((col[int(j)], int(j), int(a), int(b)))
    values, kept = [], []
    for f, j, a, b in found:
        n = b - a
        cut = int(round(n * (1 - middle) / 2))
        seg = p[a + cut:b - cut, f][:, [0, 2]]
        if len(seg) == 0:
            continue
        med = np.median(seg, axis=0)
        values.append(100.0 * np.linalg.norm(seg - med, axis=1).max())
        kept.append((int(j), int(a), int(b)))
    v = np.array(values)
    if len(v) == 0:
        return Drift(v, float("nan"), float("nan"), kept)
    return Drift(v, float(v.mean()), float(np.percentile(v, 95)), kept)


def _toe_h_v(motion, joints):
    joints = toe_joints(motion.skeleton) if joints is None else list(joints)
    p = motion.positions[:, joints]
    h = p[..., 1] - _ground_level(p[..., 1])
    g = p[..., [0, 2]]
    v = np.linalg.norm(np.gradient(g, axis=0), axis=-1) * motion.fps if len(g) > 1 else np.zeros(h.shape)
    return h, v


def foot_skate(motion, *, joints=None, H: float = 0.025) -> float:
    """Mean toe ground speed weighted by closeness to the ground, cm/s."""
    expect_motion(motion)
    h, v = _toe_h_v(motion, joints)
    w = np.clip(2.0 - np.power(2.0, h / H), 0.0, 1.0)
    return float(100.0 * np.mean(v * w))


def skate_ratio(motion, *, joints=None, height: float = 0.05, speed: float = 0.5, window: float = 0.25) -> float:
    """Share of (frame, toe) samples with the toe below ``height`` sliding faster than ``speed``
    (speed averaged over ``window`` seconds)."""
    expect_motion(motion)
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
    expect_motion(motion)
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


#: metres of second difference and times the clip's median frame: a frame whose largest
#: joint acceleration passes both is a jump in the pose, not motion (CMU's files open on a
#: T-pose frame: 8,600-9,750 m/s^2 at frame 1 at 120 fps, 0.6-0.7 m of second difference,
#: where their largest elsewhere is 270-450 m/s^2, 2-3 cm)
JUMP_STEP, JUMP_FACTOR = 0.07, 10.0


def jumps(motion) -> np.ndarray:
    """Frames (K,) where the pose jumps: the largest joint acceleration (:func:`pops`) is
    above ``JUMP_STEP`` metres a frame squared (1,000 m/s^2 at 120 fps, 63 at 30) and
    ``JUMP_FACTOR`` times the clip's median frame (a T-pose frame before the capture, a
    dropped marker). Measures against a clip's own largest acceleration leave them out
    (:func:`smooth_pops`)."""
    expect_motion(motion)
    per_frame = pops(motion).per_frame
    if len(per_frame) < 3:
        return np.zeros(0, dtype=int)
    limit = max(JUMP_STEP * motion.fps ** 2, JUMP_FACTOR * float(np.median(per_frame[1:-1])))
    return np.flatnonzero(per_frame > limit)


def smooth_pops(motion, leave_out) -> Pops:
    """:func:`pops` over every frame but ``leave_out`` (K,) (a clip's :func:`jumps`, which an
    edit of it keeps): what an edit's accelerations are compared with."""
    expect_motion(motion)
    T = motion.num_frames
    keep = np.ones(T, dtype=bool)
    keep[np.asarray(leave_out, dtype=int)] = False
    return pops(motion, frames=np.flatnonzero(keep))


def constraint_error(motion, joints, targets) -> np.ndarray:
    """Distance (m) of each constrained joint from its target, NaN where free: (T, F)
    (:func:`motiongraph.constraints.target_errors`, which the solvers report)."""
    expect_motion(motion)
    return target_errors(motion, joints, targets)[1]


class PathFollowing(NamedTuple):
    """How a motion follows a target: distances in metres, coverage as a share of the
    target's length, fall-back as metres walked backwards along the target."""

    mean: float
    p95: float
    max: float
    coverage: float
    fallback: float


def path_following(motion, target, *, smooth: float = 1.0, window: float = 3.0, back: float = 2.0) -> PathFollowing:
    """Follow the root's smoothed ground track along ``target`` (a Path) in order.

    Each track point is matched to the nearest target point within ``window`` metres of
    arc length ahead of or behind the previous match, so a figure eight is followed branch
    by branch rather than jumping where it crosses itself, and never more than ``back``
    metres behind the furthest point matched so far, so a walk out and back along one line
    is followed out and back, not matched to the way out twice (its return half read as
    falling back: 68% coverage and 5.7 m "fallback" on a synthesised 9.5 m walk out and
    back, now 98%; ``back`` leaves room for the 1 s smoothing, which rounds the turn).
    """
    expect_motion(motion)
    check_path(target, "target")
    for name, v in (("smooth", smooth), ("window", window), ("back", back)):
        if not (np.isfinite(v) and v >= 0.0):
            raise MotionGraphError(f"path_following: {name} must be a finite number of seconds or metres >= 0, got {v}")
    g = motion.positions[:, motion.skeleton.root][:, [0, 2]]
    k = max(1, int(round(smooth * motion.fps)))
    g = uniform_filter1d(g, size=k, axis=0, mode="nearest")
    step = 0.02
    n = max(2, int(np.ceil(target.length / step)) + 1)
    s = np.linspace(0.0, target.length, n)
    pts = target.point(target.param_at_length(s))
    w = int(np.ceil(window / step))
    wb = int(np.ceil(back / step))
    cur = far = 0
    idx = np.empty(len(g), dtype=int)
    dist = np.empty(len(g))
    for i, q in enumerate(g):  # sequential by nature: each match depends on the last
        lo, hi = max(0, cur - w, far - wb), min(n, cur + w + 1)
        d = np.linalg.norm(pts[lo:hi] - q, axis=1)
        m = int(np.argmin(d))
        cur = lo + m
        far = max(far, cur)
        idx[i] = cur
        dist[i] = d[m]
    reached = np.maximum.accumulate(s[idx])
    fallback = float(np.max(reached - s[idx]))
    return PathFollowing(float(dist.mean()), float(np.percentile(dist, 95)), float(dist.max()),
                         float(reached[-1] / max(target.length, 1e-9)), fallback)


class PlanQuality(NamedTuple):
    """How a planned walk's own ground path follows a target (see the module docstring).

    Distances in metres, bend in degrees per metre, ``turn_agreement`` a share (NaN when the
    target has no clear turns), ``length_ratio`` walk length over target length."""

    deviation_mean: float
    deviation_p95: float
    shape_mean: float
    shape_max: float
    bend_deg_per_m: float
    target_turning_deg_per_m: float
    turn_agreement: float
    length_ratio: float
    end_gap: float

    def as_dict(self) -> dict:
        return {"deviation_m": {"mean": round(self.deviation_mean, 4), "p95": round(self.deviation_p95, 4)},
                "shape_deviation_m": {"mean": round(self.shape_mean, 4), "max": round(self.shape_max, 4)},
                "bend_deg_per_m": round(self.bend_deg_per_m, 3),
                "target_turning_deg_per_m": round(self.target_turning_deg_per_m, 3),
                "turn_agreement": None if not np.isfinite(self.turn_agreement) else round(self.turn_agreement, 4),
                "length_ratio": round(self.length_ratio, 4), "end_gap_m": round(self.end_gap, 4)}


def _resample_by_length(points: np.ndarray, n: int) -> tuple[np.ndarray, float]:
    """Points (N, 2) resampled to ``n`` samples equally spaced in arc length, and the length."""
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))]
    if s[-1] <= 1e-9:
        return np.repeat(points[:1], n, axis=0), 0.0
    u = np.linspace(0.0, s[-1], n)
    keep = np.r_[True, np.diff(s) > 1e-12]
    return np.stack([np.interp(u, s[keep], points[keep, i]) for i in range(2)], axis=-1), float(s[-1])


def turning_per_metre(points: np.ndarray, step: float, window: float = 1.0) -> np.ndarray:
    """Change of heading per metre (radians/m, positive = left) over ``window`` metres at each of
    ``points`` (N, 2), samples ``step`` metres apart (edges use shorter, one-sided windows)."""
    d = np.gradient(points, axis=0)
    h = np.unwrap(np.arctan2(d[:, 0], d[:, 1]))
    half = max(1, int(round(window / (2 * step))))
    i = np.arange(len(h))
    lo, hi = np.clip(i - half, 0, len(h) - 1), np.clip(i + half, 0, len(h) - 1)
    return (h[hi] - h[lo]) / np.maximum((hi - lo) * step, 1e-9)


def _rigid_rms(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """RMS distance after the best rigid 2D transform of each window ``a[w]`` onto ``b[w]``
    (W, n, 2), closed form (Procrustes without scaling)."""
    a0 = a - a.mean(axis=1, keepdims=True)
    b0 = b - b.mean(axis=1, keepdims=True)
    num = np.sum(a0[..., 0] * b0[..., 1] - a0[..., 1] * b0[..., 0], axis=1)
    den = np.sum(a0[..., 0] * b0[..., 0] + a0[..., 1] * b0[..., 1], axis=1)
    D = np.sum(a0 ** 2, axis=(1, 2)) + np.sum(b0 ** 2, axis=(1, 2)) - 2.0 * np.hypot(num, den)
    return np.sqrt(np.maximum(D, 0.0) / a.shape[1])


def end_gap(motion, target) -> float:
    """Ground distance (m) of the root's last position from the target's end point."""
    expect_motion(motion)
    check_path(target, "target")
    g = motion.positions[-1, motion.skeleton.root][[0, 2]]
    end = target.point(np.array([target.domain[1]]))[0]
    return float(np.linalg.norm(g - end))


def plan_quality(motion, target, *, step: float = 0.05, smooth: float = 1.0, window: float = 5.0,
                 window_step: float = 1.0, turn_window: float = 1.0, clear_turn: float = 0.1) -> PlanQuality:
    """Measure a planned walk (before any path edit) against ``target`` (a Path); see the
    module docstring. ``motion`` starts at the target's start, facing along its heading."""
    expect_motion(motion)
    check_path(target, "target")
    g = motion.positions[:, motion.skeleton.root][:, [0, 2]]
    k = max(1, int(round(smooth * motion.fps)))
    gs = uniform_filter1d(g, size=k, axis=0, mode="nearest")
    L = float(target.length)
    n = max(8, int(np.ceil(L / step)) + 1)
    tgt = target.point(target.param_at_length(np.linspace(0.0, L, n)))
    walk_len = float(np.sum(np.linalg.norm(np.diff(g, axis=0), axis=1)))
    speed = walk_len / max(motion.duration, 1e-9)
    ts = uniform_filter1d(tgt, size=max(1, int(round(speed * smooth / step))), axis=0, mode="nearest")
    w, ws_len = _resample_by_length(gs, n)
    ds_t = L / (n - 1)
    ds_w = max(ws_len, 1e-9) / (n - 1)
    dev = np.linalg.norm(w - tgt, axis=1)
    tt = turning_per_metre(ts, ds_t, turn_window)
    wt = turning_per_metre(w, ds_w, turn_window)
    bend = float(np.degrees(np.mean(np.abs(tt - wt))))
    clear = np.abs(tt) >= clear_turn
    agree = float(np.mean(np.sign(wt[clear]) == np.sign(tt[clear]))) if np.any(clear) else float("nan")
    m = max(2, int(round(window / ds_t)))
    if n > m:
        starts = np.arange(0, n - m + 1, max(1, int(round(window_step / ds_t))))
        idx = starts[:, None] + np.arange(m)[None, :]
        shape = _rigid_rms(w[idx], tgt[idx])
    else:
        shape = _rigid_rms(w[None], tgt[None])
    return PlanQuality(float(dev.mean()), float(np.percentile(dev, 95)), float(shape.mean()), float(shape.max()),
                       bend, float(np.degrees(np.mean(np.abs(tt)))), agree, walk_len / max(L, 1e-9),
                       end_gap(motion, target))


def summary(motion) -> dict:
    """Drift, skate and pop figures of a motion as a flat dict (for reports)."""
    expect_motion(motion)
    d = footplant_drift(motion)
    pp = pops(motion)
    return {"drift_mean_cm": d.mean, "drift_p95_cm": d.p95, "plants": len(d.values),
            "skate_cm_s": foot_skate(motion), "skate_ratio": skate_ratio(motion),
            "max_accel_m_s2": pp.max}
