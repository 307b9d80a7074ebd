"""Clip categories from the motion itself, skeleton comparison that names what differs, and
retargeting between subjects of one topology.

A clip's category comes from how it moves; its file name is only a hint (a manifest
overrides both, :mod:`motiongraph.library`). Measured on the root and the feet:

- **speed**: ground distance of the root, sampled every 0.25 s (so a step's sway does not
  count), over the duration (m/s);
- **turn**: change of travel direction between the first and the last second (degrees,
  left positive);
- **backward**: share of the moving frames in which the root travels against the way the
  toes point;
- **flight**: share of frames with neither foot in contact (footplants);
- **hip range**: how far the root rises and falls (m).

Rules, in order: shorter than half a second, or hips rising and falling more than 0.25 m
(jumps, crouches, dance) -> ``other``; slower than 0.2 m/s -> ``idle``; both feet off the
ground in at least 40% of frames, or faster than 2.2 m/s -> ``run``; travelling against
the toes in at least 60% of moving frames -> ``walk-back``; turning at least 45 degrees ->
``turn-left`` / ``turn-right``; otherwise ``walk``.
"""
from __future__ import annotations

import re

from typing import NamedTuple

import numpy as np

__all__ = ["style_from_name", "CATEGORIES", "Classified", "classify", "category_from_name", "skeleton_difference", "leg_length",
           "retarget"]

CATEGORIES = ("walk", "turn-left", "turn-right", "run", "walk-back", "idle", "other")


class Classified(NamedTuple):
    """A clip's category and the measures it was decided from."""

    category: str
    speed: float          # m/s
    turn_deg: float       # left positive
    backward: float       # share of moving frames
    flight: float         # share of frames
    hip_range: float      # m
    reason: str

    def as_dict(self) -> dict:
        return {"category": self.category, "speed_m_s": round(self.speed, 3), "turn_deg": round(self.turn_deg, 1),
                "backward": round(self.backward, 3), "flight": round(self.flight, 3),
                "hip_range_m": round(self.hip_range, 3), "reason": self.reason}


def category_from_name(stem: str) -> str:
    """The category a file name suggests ("unknown" if none): a hint only."""
    s = stem.lower()
    for token, cat in (("turn-left", "turn-left"), ("turn_left", "turn-left"), ("turn-right", "turn-right"),
                       ("turn_right", "turn-right"), ("walk-back", "walk-back"), ("run", "run"), ("jog", "run"),
                       ("dash", "run"), ("walk", "walk"), ("idle", "idle"), ("dance", "other"), ("jump", "other")):
        if token in s:
            return cat
    return "unknown"


_MOTION_WORDS = r"walk-turn-left|walk-turn-right|walk-back|walk|run|jog|dash|turn-left|turn-right|idle|dance(?:-\w+)?"
_STYLE_AFTER = re.compile(rf"(?:^|[_-])(?:{_MOTION_WORDS})_([a-z][a-z-]*?)_\d+$", re.I)
_STYLE_BEFORE = re.compile(r"^([a-z][a-z-]*?)_\d+_\d+$", re.I)


def style_from_name(stem: str) -> str:
    """The style a file name states ("" if none): ``dataset-2_walk_proud_001`` (Bandai
    Namco's ``<motion>_<style>_<take>``) gives ``proud``, ``angry_13_000`` (Xia et al.'s
    ``<style>_<motion id>_<segment>``) gives ``angry``. A manifest's style wins."""
    m = _STYLE_AFTER.search(stem) or _STYLE_BEFORE.match(stem)
    return m.group(1).lower() if m else ""


def _heading(d):
    return np.arctan2(d[0], d[1])


def classify(motion, footplants=None) -> Classified:
    """The :class:`Classified` category of a motion (see the module docstring)."""
    from .constraints import detect_footplants
    P = motion.positions
    sk = motion.skeleton
    root = P[:, sk.root]
    g = root[:, [0, 2]]
    T, fps = motion.num_frames, motion.fps
    k = max(1, int(round(0.25 * fps)))
    idx = np.unique(np.r_[np.arange(0, T, k), T - 1])
    length = float(np.sum(np.linalg.norm(np.diff(g[idx], axis=0), axis=1)))
    duration = max(motion.duration, 1e-9)
    speed = length / duration
    hip_range = float(np.percentile(root[:, 1], 99.5) - np.percentile(root[:, 1], 0.5))
    w = max(1, min(int(round(fps)), (T - 1) // 2))
    d0, d1 = g[w] - g[0], g[-1] - g[-1 - w]
    turn = 0.0
    if np.linalg.norm(d0) > 0.05 and np.linalg.norm(d1) > 0.05:
        turn = float(np.degrees(np.angle(np.exp(1j * (_heading(d1) - _heading(d0))))))
    try:
        legs = sk.legs
        toe = sum(P[:, legs[s].toe] - P[:, legs[s].ankle] for s in ("left", "right"))[:, [0, 2]]
    except Exception:          # no feet to tell: not a walking clip we can read
        legs, toe = None, None
    vel = np.gradient(g, axis=0) * fps if T > 1 else np.zeros_like(g)
    moving = np.linalg.norm(vel, axis=1) > 0.2
    backward = 0.0
    if toe is not None and moving.any():
        cos = np.sum(toe * vel, axis=1) / np.maximum(np.linalg.norm(toe, axis=1) * np.linalg.norm(vel, axis=1), 1e-9)
        backward = float(np.mean(cos[moving] < -0.3))
    flight = 0.0
    if legs is not None:
        fp = detect_footplants(motion) if footplants is None else footplants
        flight = float(np.mean(~fp.contacts.any(axis=1)))

    def out(cat, why):
        return Classified(cat, speed, turn, backward, flight, hip_range, why)
    if duration < 0.5:
        return out("other", f"only {duration:.2f} s long")
    if legs is None:
        return out("other", "no legs found in the skeleton")
    if hip_range > 0.25:
        return out("other", f"the hips rise and fall {hip_range:.2f} m (jumps, crouches or dance)")
    if speed < 0.2:
        return out("idle", f"moves {speed:.2f} m/s")
    if flight >= 0.4 or speed >= 2.2:
        return out("run", f"{speed:.2f} m/s, both feet off the ground {100 * flight:.0f}% of the time")
    if backward >= 0.6:
        return out("walk-back", f"travels against its toes {100 * backward:.0f}% of the time")
    if turn >= 45:
        return out("turn-left", f"turns {turn:+.0f} degrees at {speed:.2f} m/s")
    if turn <= -45:
        return out("turn-right", f"turns {turn:+.0f} degrees at {speed:.2f} m/s")
    return out("walk", f"{speed:.2f} m/s, turns {turn:+.0f} degrees")


def skeleton_difference(a, b, *, atol: float = 0.01) -> str | None:
    """The first way skeleton ``b`` differs from ``a`` (joint names, hierarchy, channel
    layout, or an offset beyond ``atol`` metres), or None when they match."""
    if a.num_joints != b.num_joints:
        return f"{b.num_joints} joints against {a.num_joints}"
    for j, (na, nb) in enumerate(zip(a.names, b.names)):
        if na != nb:
            return f"joint {j} is named {str(nb)[:30]!r}, not {str(na)[:30]!r}"
    diff = np.flatnonzero(np.asarray(a.parents) != np.asarray(b.parents))
    if len(diff):
        j = int(diff[0])
        return f"joint {a.names[j]!r} hangs from another parent (hierarchy differs)"
    for j, (ca, cb) in enumerate(zip(a.channels, b.channels)):
        if tuple(ca) != tuple(cb):
            return f"joint {a.names[j]!r} has channels {' '.join(cb)[:60]}, not {' '.join(ca)[:60]}"
    off = np.linalg.norm(np.asarray(a.offsets) - np.asarray(b.offsets), axis=1)
    if len(off) and off.max() > atol:
        j = int(np.argmax(off))
        return (f"bone lengths differ: joint {a.names[j]!r} is offset {100 * off[j]:.1f} cm from the "
                f"reference's (another subject or scale)")
    return None


def leg_length(skeleton) -> float:
    """Mean hip-to-ankle length of the two legs (m), from the skeleton's offsets."""
    legs = skeleton.legs
    off = np.linalg.norm(np.asarray(skeleton.offsets), axis=1)
    return float(np.mean([off[legs[s].knee] + off[legs[s].ankle] for s in ("left", "right")]))


def retarget(motion, reference):
    """``motion`` moved onto the ``reference`` skeleton of the same topology (joint names,
    hierarchy and channels; other bone lengths): local rotations kept, offsets replaced,
    the root's translation (its path and height) scaled by the ratio of leg lengths, and
    the footplants, found on the original, re-established by the constraint solver.

    Returns ``(motion, ratio)``; raises :class:`~motiongraph.errors.SkeletonError` when the
    topology differs."""
    from .constraints import detect_footplants, plant_targets
    from .errors import SkeletonError
    from .solve import ConstraintSolver
    diff = skeleton_difference(reference, motion.skeleton, atol=np.inf)
    if diff is not None:
        raise SkeletonError(f"cannot retarget: {diff}")
    ratio = leg_length(reference) / max(leg_length(motion.skeleton), 1e-9)
    moved = motion.with_(skeleton=reference, root_translation=motion.root_translation * ratio)
    fp = detect_footplants(motion)
    return ConstraintSolver().solve(moved, joints=fp.joints, targets=plant_targets(moved, fp)).motion, ratio
