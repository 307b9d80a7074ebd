"""Footplants and other end-effector constraints (Gleicher 2001, section 5).

Footplants are found automatically per foot, for the heel (ankle) and toe joints, from
each joint's height above its own lowest level and its speed, with hysteresis (a plant
starts under the strict thresholds and lasts while the loose ones hold), a minimum
duration and short gaps filled. They are stored as a contact mask (T, F) over the
constrained joints ``[left ankle, left toe, right ankle, right toe]``; a *plant* of a
foot is a run of frames in which its heel or toe is in contact.

Plants can be corrected by hand in a small JSON file next to a clip
(``clip.plants.json``, written by :func:`save_footplants`), as the paper does
(semi-automatic constraint identification).

Constraint kinds:

- **relative footplants**: the foot stays put during the plant, but where it is planted
  moves with the path. After a path edit, the whole plant is transformed by the edit
  transform of one instant (``"begin"``, ``"middle"`` or ``"end"`` of the plant), heel and
  toe together, so the foot stays rigid (:func:`edit_targets`, seed figure 6);
- **sliding contacts**: the frames a toe touches the ground but is not held still (it
  pivots or slides, as a dancer's foot does: contact frames :func:`detect_footplants`
  trims from a plant because the toe is off where it rests). Each is kept on its captured
  trajectory, moved with the plant it belongs to by that plant's one transform, so the
  foot slides on the new path as it slid in the capture instead of being carried along
  by the path's changing transform (a dance clip on a circle: a toe whose capture stays
  within 3 cm swept 20 cm; the clip's drift 5.3 cm, the capture's 3.7, now 3.9). A plant
  then spans its slides too (:meth:`Footplants.plants`);
- **absolute positions**: a joint held at a world position over a frame range
  (:func:`add_absolute`).

Targets are (T, F, 3) arrays in metres with NaN where a joint is free; the solver in
:mod:`motiongraph.solve` re-establishes them.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path as FilePath
from typing import NamedTuple

import numpy as np

from . import quat
from .errors import MotionGraphError
from .util import MAX_TEXT_BYTES, atomic_write_text, read_regular, smoothstep

__all__ = ["Footplants", "Plant", "Anchors", "plant_anchors", "detect_footplants", "plant_targets", "planted_position", "edit_targets", "add_absolute",
           "save_footplants", "load_footplants", "footplants_for", "INSTANTS", "runs",
           "drop_short_plants", "MIN_PLANT", "target_errors"]

INSTANTS = ("begin", "middle", "end")
_ROLES = ("ankle", "toe")


class Plant(NamedTuple):
    """A footplant: ``leg`` ("left"/"right") in contact over frames ``start <= t < stop``."""

    leg: str
    start: int
    stop: int


def runs(mask: np.ndarray) -> np.ndarray:
    """Start and stop (exclusive) of the runs of True in a 1-D mask, as an (R, 2) array."""
    mask = np.asarray(mask, dtype=bool)
    m = np.zeros(len(mask) + 2, dtype=np.int8)
    m[1:-1] = mask
    d = np.diff(m)
    out = np.empty((int(np.count_nonzero(d == 1)), 2), dtype=np.intp)
    out[:, 0] = np.flatnonzero(d == 1)
    out[:, 1] = np.flatnonzero(d == -1)
    return out


@dataclass(frozen=True, eq=False)
class Footplants:
    """Contacts (T, F) of the constrained joints ``joints`` (F,) with ``legs``/``roles`` names,
    and ``sliding`` (T, F): frames a joint touches the ground without being held still
    (never a contact frame; None: none)."""

    joints: np.ndarray
    legs: tuple
    roles: tuple
    contacts: np.ndarray
    fps: float
    sliding: np.ndarray | None = None

    def __post_init__(self):
        c = np.asarray(self.contacts, dtype=bool)
        if c.ndim != 2 or c.shape[1] != len(self.joints):
            raise MotionGraphError(f"contacts: expected (T, {len(self.joints)}), got {c.shape}")
        c = c.copy()
        c.setflags(write=False)
        object.__setattr__(self, "contacts", c)
        object.__setattr__(self, "joints", np.asarray(self.joints, dtype=int))
        s = np.zeros(c.shape, dtype=bool) if self.sliding is None else np.asarray(self.sliding, dtype=bool)
        if s.shape != c.shape:
            raise MotionGraphError(f"sliding: expected {c.shape} like the contacts, got {s.shape}")
        s = s & ~c
        s.setflags(write=False)
        object.__setattr__(self, "sliding", s)

    @property
    def num_frames(self) -> int:
        return self.contacts.shape[0]

    def columns(self, leg: str) -> list[int]:
        return [i for i, l in enumerate(self.legs) if l == leg]

    def plants(self) -> list[Plant]:
        """Runs in which a foot's heel or toe is in contact or sliding, in time order."""
        out = []
        touching = self.contacts | self.sliding
        for leg in dict.fromkeys(self.legs):
            any_contact = touching[:, self.columns(leg)].any(axis=1)
            out.extend(Plant(leg, int(a), int(b)) for a, b in runs(any_contact))
        return sorted(out, key=lambda p: (p.start, p.leg))

    def __getitem__(self, frames: slice) -> "Footplants":
        return Footplants(self.joints, self.legs, self.roles, self.contacts[frames], self.fps, self.sliding[frames])

    def with_contacts(self, contacts) -> "Footplants":
        """These joints with new ``contacts`` and no slides."""
        return Footplants(self.joints, self.legs, self.roles, contacts, self.fps)


def _constrained_joints(skeleton):
    legs = skeleton.legs
    joints, leg_names, roles = [], [], []
    for leg in ("left", "right"):
        for role in _ROLES:
            joints.append(getattr(legs[leg], role))
            leg_names.append(leg)
            roles.append(role)
    return np.array(joints), tuple(leg_names), tuple(roles)


def _speed(p: np.ndarray, fps: float) -> np.ndarray:
    """Speed (T, F) in m/s from positions (T, F, 3), central differences."""
    if len(p) < 2:
        return np.zeros(p.shape[:2])
    return np.linalg.norm(np.gradient(p, axis=0), axis=-1) * fps


def _hysteresis(strict: np.ndarray, loose: np.ndarray) -> np.ndarray:
    """Runs of ``loose`` that contain at least one ``strict`` frame (per column)."""
    out = np.zeros_like(loose)
    for f in range(loose.shape[1]):
        bounds = runs(loose[:, f])
        if len(bounds):
            frames, run_of = _run_frames(bounds)
            hit = np.bincount(run_of, weights=strict[frames, f], minlength=len(bounds)) > 0
            out[:, f] = _mask_of(bounds[hit], len(loose))
    return out


def _mask_of(bounds: np.ndarray, T: int) -> np.ndarray:
    """A (T,) mask true on the runs ``bounds`` (R, 2)."""
    edge = np.zeros(T + 1, dtype=int)
    np.add.at(edge, bounds[:, 0], 1)
    np.add.at(edge, bounds[:, 1], -1)
    return np.cumsum(edge[:-1]) > 0


def _clean_runs(mask: np.ndarray, min_len: int, max_gap: int) -> np.ndarray:
    out = mask.copy()
    T = len(mask)
    for f in range(mask.shape[1]):
        # fill short gaps between contacts, then drop short contacts
        gaps = runs(~out[:, f])
        fill = gaps[(gaps[:, 0] > 0) & (gaps[:, 1] < T) & (gaps[:, 1] - gaps[:, 0] <= max_gap)]
        col = out[:, f] | _mask_of(fill, T)
        keep = runs(col)
        out[:, f] = _mask_of(keep[keep[:, 1] - keep[:, 0] >= min_len], T)
    return out


def target_errors(motion, joints, targets) -> tuple:
    """How far each constrained joint of ``motion`` is from its target: the distances (T, F)
    in metres of ``joints`` (F,) from ``targets`` (T, F, 3), NaN where free, and the largest
    (0.0 with no target)."""
    err = quat.length(motion.positions[:, np.asarray(joints, dtype=int)] - targets)
    finite = err[np.isfinite(err)]
    return (float(finite.max()) if finite.size else 0.0), err


#: seconds: the shortest plant :func:`detect_footplants` keeps (its ``min_duration``)
MIN_PLANT = 0.1


def drop_short_plants(contacts: np.ndarray, fps: float, *, min_duration: float = MIN_PLANT) -> np.ndarray:
    """Contacts (T, F) with every run shorter than ``min_duration`` seconds dropped (at least
    two frames), as :func:`detect_footplants` drops them. For contacts put together from
    pieces rather than detected: a gait walk takes each frame's contacts from the cycle that
    dominates its blend, and where dominance passes to a cycle whose toe leaves a frame later
    (a blended seam likewise), a toe already lifting (1-10 cm on from its plant, rising) is
    marked planted again for one or two frames. Held there, it is pulled back and down for
    a frame with the leg at full stretch (a 90-degree corner: 3.5 cm off its target). Pure."""
    c = np.asarray(contacts, dtype=bool)
    if c.ndim != 2:
        raise MotionGraphError(f"contacts: expected (T, F), got shape {c.shape}")
    if not (np.isfinite(fps) and fps > 0 and np.isfinite(min_duration) and min_duration >= 0):
        raise MotionGraphError(f"fps, min_duration: expected fps > 0 and min_duration >= 0, got {fps}, {min_duration}")
    return _clean_runs(c, max(2, int(round(min_duration * fps))), 0)


#: a short toe plant (under ``LAND_SHORT`` seconds: a run's) takes in the frame before it
#: where the toe has landed already, within ``LAND_NEAR`` metres of where it rests, having
#: come from more than ``LAND_ARRIVE`` away in one frame (:func:`_landed`). At low rates
#: that frame reads as moving (central differences blur it with the fast frame before), and
#: left free a time stretch carried it off the plant: a run lengthened by half at 24 fps
#: drifted 2.66 cm, its capture 0.24 (now 0.03). Long plants (walks) lose no share of
#: their middle to it, and holding it there only stopped the toe dead a frame early (a
#: masculine walk x1.5 at 30 fps 1.31 -> 1.51x the capture's largest acceleration).
LAND_NEAR = 0.004
LAND_ARRIVE = 0.015
LAND_SHORT = 0.3


def detect_footplants(motion, *, height: float = 0.05, speed: float = 0.25, loose: float = 1.6,
                      min_duration: float = MIN_PLANT, max_gap: float = 0.07, settle: float = 0.015,
                      min_slide: float | None = 0.1) -> Footplants:
    """Find heel and toe contacts of both feet.

    Parameters
    ----------
    height : metres above the joint's own lowest level (its 2nd percentile height) to count
        as touching the ground.
    speed : m/s below which a touching joint is planted.
    loose : factor on both thresholds while a plant lasts (hysteresis).
    min_duration, max_gap : seconds; shorter plants are dropped, shorter gaps filled.
    settle : metres; each plant keeps the frames within this distance of where the joint
        rests (:func:`planted_position`), so a rolling heel is released as it lifts; a toe's
        plant also ends once the toe is half that distance above its rest (a shuffling toe
        "planted" while it rose 1 cm at 0.2 m/s was held down, and the leg it then freed
        jerked at the next heel strike: an elderly turn at 120 fps, 1.8x the capture's largest
        acceleration, now 1.4-1.55x). A toe's plant keeps the frame after it where the toe
        still rests and leaves more than this distance on the next one: at low frame rates
        the central differences read that frame as moving (:func:`_extended`); a short toe
        plant (a run's) likewise keeps the frame before it where the toe has landed already
        (:func:`_landed`).
    min_slide : seconds, or None for no slides. A toe's contact frames that ``settle`` trims
        (and its contacts too short to keep) while it is within ``height / 2`` of the
        ground, in runs at least this long, become sliding contacts
        (:attr:`Footplants.sliding`): an edit keeps them on their captured trajectory instead
        of letting them go (a dance clip's pivoting toes: footplant drift 5.3 cm edited
        onto a circle, the capture's 3.7, now 3.9; an active turn's toe still low after its
        plant, lengthened by half in time mode: 2.5 cm, the capture's 1.0, now 1.0, where
        0.2 s left its 5 frames at 30 fps free; an active walk x1.5 at 60 fps, its toe
        rising slowly from its plant at push-off, 7 frames low and free: on its capture's
        plant frames 2.24 cm, the capture's 1.15, 1.42 with 0.1 s). Shorter runs are a toe's
        landing and take-off, fast at 120 fps (every run, down to one frame: 44 edits over
        1.5x the capture's largest acceleration), left to the solver's easing. Toes only: a
        heel's slide beside its planted toe asked for a foot no rigid foot makes.
    """
    from .motion import expect_motion
    expect_motion(motion)
    if min_slide is not None and not (isinstance(min_slide, (int, float, np.integer, np.floating))
                                      and not isinstance(min_slide, bool) and 0.0 <= min_slide < np.inf):
        raise MotionGraphError(f"detect_footplants: min_slide must be None or a finite number >= 0, got {min_slide!r}")
    # (name, value, least, may be infinite: an unbounded threshold)
    for name, v, lo, inf_ok in (("height", height, 0.0, True), ("speed", speed, 0.0, True),
                                ("settle", settle, 0.0, True), ("loose", loose, 1.0, False),
                                ("min_duration", min_duration, 0.0, False), ("max_gap", max_gap, 0.0, False)):
        number = isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
        if not (number and v >= lo and (inf_ok or np.isfinite(v))):
            raise MotionGraphError(f"detect_footplants: {name} must be a number >= {lo:g}"
                                   f"{'' if inf_ok else ' and finite'}, got {v!r}")
    joints, legs, roles = _constrained_joints(motion.skeleton)
    p = motion.positions[:, joints]
    h = p[..., 1] - np.percentile(p[..., 1], 2, axis=0)
    v = _speed(p, motion.fps)
    strict = (h < height) & (v < speed)
    loose_m = (h < height * loose) & (v < speed * loose)
    c = _hysteresis(strict, loose_m)
    min_len = max(2, int(round(min_duration * motion.fps)))
    toe = np.array([r == "toe" for r in roles])
    touching = _clean_runs(c, min_len, int(round(max_gap * motion.fps)))
    c = _settled(touching, p, settle, rise=toe)
    c = _clean_runs(c, min_len, 0)
    c = _extended(c, p, h, motion.fps, speed * loose, height * loose, settle, toe)
    if LAND_NEAR:
        c = _landed(c, p, h, motion.fps, speed * loose, height * loose, LAND_NEAR, toe)
    if min_slide is None:
        return Footplants(joints, legs, roles, c, motion.fps)
    # a toe rising at push-off (4-8 cm up) is leaving the ground, not sliding on it: held on
    # its captured rise the foot was pitched upright by the toe roll and the knee jerked (an
    # active walk at 120 fps on a circle, 1.0 -> 1.58x the capture's largest acceleration)
    sliding = touching & ~c & (h < height / 2) & toe
    sliding = _clean_runs(sliding, max(1, int(round(min_slide * motion.fps))), 0)
    return Footplants(joints, legs, roles, c, motion.fps, sliding)


def _settled(contacts: np.ndarray, p: np.ndarray, settle: float, rise=None) -> np.ndarray:
    """Trim each contact run to the frames within ``settle`` metres of where the joint is
    planted (landing and take-off frames of a rolling foot are not part of the plant), and
    for the columns ``rise`` (F,) marks, no more than ``settle / 2`` above it: the longest
    stretch of such frames in each run (the first of equally long ones)."""
    T = len(contacts)
    out = np.zeros_like(contacts)
    for f in range(contacts.shape[1]):
        bounds = runs(contacts[:, f])
        if len(bounds) == 0:
            continue
        frames, run_of = _run_frames(bounds)
        rest = _planted_positions(p[:, f], bounds, (frames, run_of))
        near = np.zeros(T, dtype=bool)
        d = p[frames, f] - rest[run_of]
        near[frames] = np.linalg.norm(d, axis=-1) <= settle
        if rise is not None and rise[f]:
            near[frames] &= d[:, 1] <= settle / 2.0
        stretches = runs(near)              # never across contact runs: those are apart
        if len(stretches) == 0:
            continue
        label = np.full(T, -1)
        label[frames] = run_of
        parent = label[stretches[:, 0]]
        order = np.lexsort((stretches[:, 0], stretches[:, 0] - stretches[:, 1], parent))
        _, first = np.unique(parent[order], return_index=True)
        best = stretches[order[first]]
        out[:, f] = _mask_of(best, T)
    return out


def _extended(contacts: np.ndarray, p: np.ndarray, h: np.ndarray, fps: float, speed: float, height: float,
              settle: float, columns: np.ndarray) -> np.ndarray:
    """The contact runs (T, F) of the ``columns`` (F,) marks (the toes) each grown by the
    frame just after it where the joint still rests there and leaves only on the next
    frame: that frame is under ``height`` (h (T, F), m), moved slower than ``speed`` (m/s)
    from the run's last frame, lies within ``settle`` of where the run is planted and no
    more than ``settle / 2`` above it, and the joint then moves more than ``settle`` in one
    frame. A frame that would join two runs stays free.

    The central differences the detector's speed uses blur a frame's speed with the next
    one's, so where a frame rate does not resolve the lift-off, the last frame a toe rests
    on reads as moving: at 24 fps a dash's toe rests 0.4 cm from its plant (0.15 m/s from
    the plant's last frame, 0.41 m/s by central differences) before leaving 2.8 cm in a
    frame, and a time-mode edit lengthening the dash by half carried it 4.7 cm off the
    plant (footplant drift 4.8 cm, the capture's 0.5; now 0.04). At 120 fps a toe rises
    over several frames and no run grows (holding one more of them added a 206 m/s^2 frame
    to a dance clip's edit). Measured and not kept: growing heel runs too (a giant walk
    lengthened by half at 30 fps, 1.52 -> 1.72x the capture's largest acceleration, the toe
    holding the foot anyway) and growing every run by a landing frame before it (215 of
    2,415 edits at four frame rates accelerated more, up to 1.88x: the toe stopped dead a
    frame early); short runs only are grown so (:func:`_landed`)."""
    T = len(contacts)
    out = contacts.copy()
    for f in np.flatnonzero(columns):
        bounds = runs(contacts[:, f])
        ok = bounds[:, 1] < T - 1
        if not ok.any():
            continue
        rest = _planted_positions(p[:, f], bounds)[ok]
        t = bounds[ok, 1]
        step = np.linalg.norm(p[t, f] - p[t - 1, f], axis=-1) * fps
        leave = np.linalg.norm(p[t + 1, f] - p[t, f], axis=-1)
        d = p[t, f] - rest
        keep = ((h[t, f] < height) & (step < speed) & (np.linalg.norm(d, axis=-1) <= settle)
                & (d[:, 1] <= settle / 2.0) & (leave > settle) & ~contacts[t + 1, f])
        out[t[keep], f] = True
    return out


def _landed(contacts: np.ndarray, p: np.ndarray, h: np.ndarray, fps: float, speed: float, height: float,
            near: float, columns: np.ndarray) -> np.ndarray:
    """The contact runs (T, F) of the ``columns`` (F,) marks shorter than :data:`LAND_SHORT`
    each grown by the frame just before it where the joint has landed already: under
    ``height``, within ``near`` metres of where the run is planted (and no higher than that
    above it), moving slower than ``speed`` (m/s) into the run's first frame, having arrived
    from more than :data:`LAND_ARRIVE` away in one frame. A frame that would join two runs
    stays free."""
    out = contacts.copy()
    for f in np.flatnonzero(columns):
        bounds = runs(contacts[:, f])
        ok = bounds[:, 0] > 1
        if not ok.any():
            continue
        rest = _planted_positions(p[:, f], bounds)[ok]
        t = bounds[ok, 0] - 1
        step = np.linalg.norm(p[t + 1, f] - p[t, f], axis=-1) * fps
        arrive = np.linalg.norm(p[t, f] - p[t - 1, f], axis=-1)
        d = p[t, f] - rest
        short = (bounds[ok, 1] - bounds[ok, 0]) < LAND_SHORT * fps
        keep = ((h[t, f] < height) & (step < speed) & (np.linalg.norm(d, axis=-1) <= near)
                & (d[:, 1] <= near) & (arrive > LAND_ARRIVE) & ~contacts[t - 1, f] & short)
        out[t[keep], f] = True
    return out


def _run_frames(bounds: np.ndarray):
    """The frames (N,) of runs ``bounds`` (R, 2) end to end, and each frame's run index."""
    lengths = bounds[:, 1] - bounds[:, 0]
    run_of = np.repeat(np.arange(len(bounds)), lengths)
    offsets = np.cumsum(lengths) - lengths
    frames = bounds[run_of, 0] + np.arange(int(lengths.sum())) - offsets[run_of]
    return frames, run_of


def _planted_positions(p: np.ndarray, bounds: np.ndarray, run_frames=None) -> np.ndarray:
    """:func:`planted_position` of each run ``p[a:b]`` of positions ``p`` (T, 3), for runs
    ``bounds`` (R, 2), in one batch: (R, 3). ``run_frames``: :func:`_run_frames` of
    ``bounds`` where the caller has it."""
    frames, run_of = _run_frames(bounds) if run_frames is None else run_frames
    lengths = bounds[:, 1] - bounds[:, 0]
    q = p[frames]
    # np.gradient within each run: one-sided at its ends, central inside
    first = frames == bounds[run_of, 0]
    last = frames == bounds[run_of, 1] - 1
    nxt = np.where(last, frames, frames + 1)
    prv = np.where(first, frames, frames - 1)
    span = np.where(first | last, 1.0, 2.0)
    v = np.linalg.norm((p[nxt] - p[prv]) / span[:, None], axis=-1)
    # the median speed of each run, from its sorted speeds
    order = np.lexsort((v, run_of))
    vs = v[order]
    start = np.cumsum(lengths) - lengths
    median = 0.5 * (vs[start + (lengths - 1) // 2] + vs[start + lengths // 2])
    slow = v <= median[run_of]
    short = lengths < 3                     # as planted_position: the plain mean
    slow |= short[run_of]
    count = np.bincount(run_of[slow], minlength=len(bounds)).astype(float)
    total = np.stack([np.bincount(run_of[slow], weights=q[slow, k], minlength=len(bounds)) for k in range(3)],
                     axis=-1)
    return total / count[:, None]


def _instant(plant: Plant, instant: str) -> int:
    if instant == "begin":
        return plant.start
    if instant == "end":
        return plant.stop - 1
    if instant == "middle":
        return (plant.start + plant.stop - 1) // 2
    raise MotionGraphError(f"plant instant must be one of {', '.join(INSTANTS)}, got {instant!r}")


def planted_position(p: np.ndarray) -> np.ndarray:
    """Where a joint is planted during a contact run of positions (N, 3): the mean over the
    slower half of the run, so a heel still settling at heel strike or rolling off at
    push-off does not pull the plant away from where the foot rests."""
    if len(p) < 3:
        return p.mean(axis=0)
    v = np.linalg.norm(np.gradient(p, axis=0), axis=-1)
    slow = v <= np.median(v)
    return p[slow].mean(axis=0)


def plant_targets(motion, footplants: Footplants) -> np.ndarray:
    """Cleanup targets (T, F, 3): each contact run of each joint held where the joint is
    planted (:func:`planted_position`), NaN where free."""
    p = motion.positions[:, footplants.joints]
    out = np.full(p.shape, np.nan)
    for f in range(len(footplants.joints)):
        bounds = runs(footplants.contacts[:, f])
        if len(bounds):
            frames, run_of = _run_frames(bounds)
            out[frames, f] = _planted_positions(p[:, f], bounds, (frames, run_of))[run_of]
    return out


class Anchors(NamedTuple):
    """What an edit moves, computed once from the original motion: per constrained sample
    (a frame and joint) its original position (N, 3): where the joint is planted for a
    contact (one position per plant, or per piece of it that slides part), its captured
    position for a sliding contact
    (offset to meet the plants it joins, :func:`plant_anchors`); the frame and column of
    each sample, and the instant frame of its plant for ``begin``/``middle``/``end``."""

    positions: np.ndarray  # (N, 3)
    frames: np.ndarray     # (N,) frame of each constrained sample
    columns: np.ndarray    # (N,) constrained-joint column of each sample
    instants: dict         # instant name -> (N,) frame of the sample's plant's instant


#: seconds: a slide's free stretch (no joint of its foot held) that goes on from none of its
#: own plants gets targets when at least this long (:func:`_slide_positions`)
ORPHAN_SLIDE_S = 0.15


def _slide_positions(p: np.ndarray, contacts: np.ndarray, sliding: np.ndarray, held: np.ndarray,
                     min_free: int | None = None) -> np.ndarray:
    """The original positions (T, C, 3) of one foot's sliding joints (``C`` columns: its
    heel and toe): each joint's captured positions ``p`` (T, C, 3) over its slide runs
    (``sliding`` (T, C)), offset to meet its own held positions ``held`` (T, C, 3; finite
    on ``contacts`` (T, C)) at the plants the run adjoins: the offsets at its two ends
    blended across it with a smoothstep (one end: its offset throughout; neither: none).
    The slide keeps its captured shape and its target does not jump where it meets a
    plant. Kept only on the frames no joint of the foot is held (a slide beside a held heel
    is the heel's plant's to place) that go on from the joint's own plant, or, where they do
    not, in a free stretch at least ``min_free`` frames long (None: never); NaN elsewhere.

    A dancer spinning on one foot pivots its toe within a few centimetres for a second and a
    half with no plant of the toe's own beside it (the heel held before, its next plant
    after); left free, that toe swung 59 cm with the edit's turning transform (the dance
    clip's arc-length edits drifted 1.0-1.2 cm more than its capture at 24, 60 and 120 fps;
    now 0.4-0.65, and none at 30 fps). A stretch
    shorter than a slide (``ORPHAN_SLIDE_S``; every stretch, down to a frame: a standing CMU
    take at 120 fps gained a frame above 200 m/s^2 in three edits) stays free."""
    T, C = contacts.shape
    out = np.full((T, C, 3), np.nan)
    free = ~contacts.any(axis=1)
    for c in range(C):
        bounds = runs(sliding[:, c])
        if len(bounds) == 0:
            continue
        frames, run_of = _run_frames(bounds)
        a, b = bounds[:, 0], bounds[:, 1]
        before, after = np.maximum(a - 1, 0), np.minimum(b, T - 1)
        left = (a > 0) & contacts[before, c]
        right = (b < T) & contacts[after, c]
        dl = np.where(left[:, None], held[before, c] - p[before, c], 0.0)
        dr = np.where(right[:, None], held[after, c] - p[after, c], 0.0)
        dl = np.where((~left & right)[:, None], dr, dl)          # one end: its offset throughout
        dr = np.where((left & ~right)[:, None], dl, dr)
        w = smoothstep((frames - (a[run_of] - 1)) / (b - a + 1)[run_of])[:, None]
        d = (1.0 - w) * dl[run_of] + w * dr[run_of]
        # targets on the slide's free frames that go on from one of its own plants: where a
        # held heel parts a slide from the toe's plants, or it has none, the toe is wherever
        # the foot's other constraints put it, and a target on a brief stretch there would
        # jump from it; a stretch of at least ``min_free`` frames (a pivot) is kept, the
        # solver easing into it
        mask = np.zeros(T, dtype=bool)
        mask[frames] = free[frames]
        for s_, e_ in runs(mask):
            own = (s_ > 0 and contacts[s_ - 1, c]) or (e_ < T and contacts[e_, c])
            if not (own or (min_free is not None and e_ - s_ >= min_free)):
                mask[s_:e_] = False
        keep = mask[frames]
        out[frames[keep], c] = p[frames[keep], c] + d[keep]
    return out


#: metres: a heel's contact run resting further than this from its plant's shared heel
#: position is held where it rests itself (:func:`plant_anchors`); the detector's ``settle``
HEEL_APART = 0.015


def plant_anchors(original, footplants: Footplants) -> Anchors:
    """Compute once what :func:`edit_targets` needs from the original motion: each plant's
    contacts of a joint held where the joint is planted (:func:`planted_position`; a heel's
    run resting more than :data:`HEEL_APART` from the rest of its plant where it rests
    itself), each slide of a foot on its captured trajectory (:func:`_slide_positions`),
    every sample with its plant's instants."""
    p = original.positions[:, footplants.joints]
    T = footplants.num_frames
    positions, frames, columns = [], [], []
    inst = {k: [] for k in INSTANTS}
    plants = footplants.plants()
    for leg in dict.fromkeys(footplants.legs):
        cols = footplants.columns(leg)
        mine = [q for q in plants if q.leg == leg]
        starts = np.array([q.start for q in mine], dtype=int)
        instant_of = {name: np.array([_instant(q, name) for q in mine], dtype=int) for name in INSTANTS}
        held = np.full((T, len(cols), 3), np.nan)
        for i, f in enumerate(cols):
            # one planted position per plant, or per piece of it where slides part them
            fc = np.flatnonzero(footplants.contacts[:, f])
            if len(fc) == 0:
                continue
            slide_starts = np.cumsum(np.diff(footplants.sliding[:, f].astype(np.int8), prepend=0) == 1)
            key = np.stack([np.searchsorted(starts, fc, side="right") - 1, slide_starts[fc]], axis=1)
            _, group = np.unique(key, axis=0, return_inverse=True)
            group = group.reshape(-1)
            for g in range(group.max() + 1):
                sel = fc[group == g]
                held[sel, i] = planted_position(p[sel, f])
            if footplants.roles[f] == "ankle":
                # a heel that comes down again within its plant somewhere else (a push-off's
                # second touch, 5 cm up and back at 120 fps) keeps that run's own place: held
                # where the first rested, the pelvis crouched 8 cm to reach it
                bounds = runs(footplants.contacts[:, f])
                in_run, run_of = _run_frames(bounds)                  # in_run: fc, in order
                own = _planted_positions(p[:, f], bounds, (in_run, run_of))[run_of]
                apart = np.linalg.norm(own - held[fc, i], axis=1) > HEEL_APART
                held[fc[apart], i] = own[apart]
        slid = _slide_positions(p[:, cols], footplants.contacts[:, cols], footplants.sliding[:, cols], held,
                                min_free=max(1, int(round(ORPHAN_SLIDE_S * footplants.fps))))
        want = np.where(np.isfinite(held[..., :1]), held, slid)
        for i, f in enumerate(cols):
            sel = np.flatnonzero(np.isfinite(want[:, i, 0]))
            if len(sel) == 0:
                continue
            which = np.searchsorted(starts, sel, side="right") - 1       # the plant holding each frame
            positions.append(want[sel, i])
            frames.append(sel)
            columns.append(np.full(len(sel), f))
            for name in INSTANTS:
                inst[name].append(instant_of[name][which])
    if not positions:
        e = np.zeros(0, dtype=int)
        return Anchors(np.zeros((0, 3)), e, e, {k: e for k in INSTANTS})
    return Anchors(np.concatenate(positions), np.concatenate(frames), np.concatenate(columns),
                   {k: np.concatenate(v) for k, v in inst.items()})


def edit_targets(original, footplants: Footplants, transform, *, instant: str = "middle",
                 anchors: Anchors | None = None) -> np.ndarray:
    """Targets (T, F, 3) for a path-edited motion: each plant of the ``original`` motion
    (its contacts and slides) moved by the edit ``transform`` (an
    :class:`~motiongraph.edit.EditTransform`) of one instant of the plant, heel and toe
    together (relative footplants). ``anchors`` from :func:`plant_anchors` saves
    recomputing the original's plants on repeated edits."""
    if instant not in INSTANTS:
        raise MotionGraphError(f"plant instant must be one of {', '.join(INSTANTS)}, got {instant!r}")
    a = plant_anchors(original, footplants) if anchors is None else anchors
    out = np.full((footplants.num_frames, len(footplants.joints), 3), np.nan)
    if len(a.positions) == 0:
        return out
    k = a.instants[instant]
    out[a.frames, a.columns] = quat.yaw_rotate(transform.angle[k], a.positions) + transform.translation[k]
    return out


def add_absolute(targets: np.ndarray, footplants: Footplants, joint: int, start: int, stop: int,
                 position) -> np.ndarray:
    """A copy of ``targets`` with ``joint`` (one of the constrained joints) held at the world
    ``position`` over frames ``start <= t < stop`` (an absolute constraint)."""
    cols = np.flatnonzero(footplants.joints == joint)
    if len(cols) == 0:
        raise MotionGraphError(f"joint {joint} is not one of the constrained joints {footplants.joints.tolist()}")
    position = np.asarray(position, dtype=float)
    if position.shape != (3,) or not np.all(np.isfinite(position)):
        raise MotionGraphError("absolute constraint position must be three finite numbers")
    out = np.array(targets)
    out[start:stop, cols[0]] = position
    return out


# -- annotation files ---------------------------------------------------------------
def save_footplants(footplants: Footplants, path, *, skeleton=None) -> FilePath:
    """Write plants as editable JSON: one entry per contact run of each heel/toe joint, and
    one per sliding run (``"kind": "slide"``)."""
    entries = []
    for f, (leg, role) in enumerate(zip(footplants.legs, footplants.roles)):
        for a, b in runs(footplants.contacts[:, f]):
            entries.append({"leg": leg, "joint": role, "start": int(a), "stop": int(b)})
        for a, b in runs(footplants.sliding[:, f]):
            entries.append({"leg": leg, "joint": role, "start": int(a), "stop": int(b), "kind": "slide"})
    data = {"format": "motiongraph-footplants", "version": 1, "frames": footplants.num_frames,
            "fps": footplants.fps, "plants": entries}
    if skeleton is not None:
        data["joints"] = {f"{l}_{r}": skeleton.names[j]
                          for l, r, j in zip(footplants.legs, footplants.roles, footplants.joints)}
    return atomic_write_text(path, json.dumps(data, indent=1) + "\n")


def load_footplants(path, motion) -> Footplants:
    """Read an annotation file for ``motion``; ``MotionGraphError`` if it does not fit."""
    path = FilePath(path)
    try:
        data = json.loads(read_regular(path, MAX_TEXT_BYTES, "footplants file"))
        if not isinstance(data, dict) or data.get("format") != "motiongraph-footplants":
            raise ValueError("not a motiongraph footplants file")
        T = int(data["frames"])
        if T != motion.num_frames:
            raise ValueError(f"made for {T} frames, the clip has {motion.num_frames}")
        joints, legs, roles = _constrained_joints(motion.skeleton)
        c = np.zeros((T, len(joints)), dtype=bool)
        slides = np.zeros_like(c)
        for e in data["plants"]:
            col = [i for i, (l, r) in enumerate(zip(legs, roles)) if l == e["leg"] and r == e["joint"]]
            a, b = int(e["start"]), int(e["stop"])
            kind = e.get("kind", "plant")
            if not col or not 0 <= a < b <= T or kind not in ("plant", "slide"):
                raise ValueError(f"bad entry {str(e)[:80]}")
            (slides if kind == "slide" else c)[a:b, col[0]] = True
    except MotionGraphError:
        raise
    except (OSError, ValueError, KeyError, TypeError, RecursionError, OverflowError) as e:
        raise MotionGraphError(f"{path}: {str(e)[:120]}") from None
    return Footplants(joints, legs, roles, c, motion.fps, slides)


def footplants_for(motion, clip_path=None, **detect_options) -> Footplants:
    """The hand-corrected plants next to ``clip_path`` (``X.plants.json``) if there are any,
    else the detected ones."""
    if clip_path is not None:
        ann = FilePath(clip_path).with_suffix(".plants.json")
        if ann.is_file():
            return load_footplants(ann, motion)
    return detect_footplants(motion, **detect_options)
