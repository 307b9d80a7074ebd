"""The constraint solver: per-frame IK plus filtering (Gleicher 2001 section 5.1, after
Lee and Shin 1999), with the footskate-cleanup steps of Kovar, Schreiner and Gleicher 2002.

For every frame with a constrained heel or toe (its heel and toe targets first made a
rigid foot's length apart, :func:`rigid_foot_targets`):

1. the root is lowered where a leg cannot reach its target (the drop is dilated and
   smoothed over time, so the pelvis never bobs); past ``max_crouch`` it moves on the
   ground too, and past that, as the last resort, thigh and shin are lengthened a little
   (``max_stretch``), each reported in the result;
2. analytic two-bone IK puts the ankle on its target (or, when only the toe is planted,
   where the toe lands with the foot's original orientation, the foot rolled further over
   the toe where the hip has moved on, so the knee bends as captured, :func:`toe_roll`);
   the ankle keeps its world orientation, turned by the shortest arc that puts the toe on
   its target when both are planted (a rigid foot);
3. the corrections, as rotation-vector displacements of hip, knee and ankle, are eased
   into the neighbouring free frames with a smoothstep over ``blend`` seconds (bridged
   across gaps shorter than two blends), so nothing snaps when a constraint switches on
   or off, and frames farther than ``blend`` from any constraint are untouched; where one
   plant hands over to another abruptly (heel-only to toe-only on the next frame, or a
   free gap shorter than a blend) the correction's jump is spread over a blend first
   (:func:`_smooth_switches`), and where the pelvis moved a free leg gets the IK's soft
   reach, so a leg held nearly straight does not snap to full extension;
4. a free foot well off the floor rides with the moved pelvis (a few centimetres of its
   move at most), so a swinging leg keeps its captured shape (:func:`carry_free_feet`);
   a free foot near the floor is kept as high as the input had it, up to a clearance above its plant
   level, so cleanup never makes a swinging foot scuff: the heights the IK will give
   (the ankle on its target, the toe turned with the foot) are known before it runs, so
   the lift goes into the ankle targets and one IK pass solves both;
5. the ankle corrections are fitted as coarse-to-fine cubic B-spline displacement maps
   (Lee and Shin 1999: knots a blend apart, then each finer level halving the spacing down
   to two frames, until within 0.05 mm of every planted frame's correction and 1 mm of the
   eased ones, :func:`fit_plans`, :mod:`motiongraph.displacement`), then low-passed (a 12.5 ms
   Gaussian, :func:`smooth_plans`: two-frame knots cannot take out the capture's
   frame-to-frame jitter at 120 fps), and
   above 40 fps so is the solved knee's swivel about the hip-ankle line where the solve
   bends the leg more than captured (:func:`_smooth_swivel`), so neither the capture's
   frame-to-frame jitter nor its one-frame knee glitches come back amplified.

Constrained frames end exactly on their targets (up to the reach of the leg). Each step is
a pure function, testable alone: :func:`rigid_foot_targets`, :func:`toe_roll` and :func:`leg_plans` (targets and easing),
:func:`fit_plans` and :func:`smooth_plans` (the displacement maps), :func:`pelvis_drop`,
:func:`pelvis_shift` and :func:`lowered_root` (the pelvis), :func:`leg_stretch` (bones), :func:`carry_free_feet` and
:func:`floor_lift` (the filters on free feet), :func:`solve_legs` (IK); :meth:`ConstraintSolver.solve` composes
them. The optional spacetime refinement (:class:`motiongraph.spacetime.SpacetimeRefiner`) smooths the displacement the
constraints add, by Levenberg-Marquardt with a banded Jacobian. A path edit
(:func:`edit_with_constraints`) runs it on its own, on short windows, wherever the per-frame
solve makes a knee, ankle or toe faster than :data:`~motiongraph.spacetime.CALM` times the
capture's largest acceleration (:func:`motiongraph.spacetime.calm_peaks`: a nearly straight
knee whipped as a toe lets go to catch up a stride the edit lengthened).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.ndimage import gaussian_filter1d, maximum_filter1d

from . import quat
from .blas import one_thread
from .constraints import Footplants, _run_frames, detect_footplants, edit_targets, plant_targets, runs, target_errors
from .displacement import FINEST, fit_displacement_maps
from .errors import MotionGraphError
from .ik import hinge_axis, reach_distance, two_bone
from .kinematics import (bone_offsets, fk_update, fk_update_deferred, local_root_position,
                         translated_positions)
from .memo import memo
from .spacetime import CALM, calm_peaks
from .util import is_real, remembered, smoothstep

__all__ = ["SolveResult", "Reach", "Crouch", "Stretch", "ConstraintSolver", "cleanup", "edit_with_constraints",
           "ease_weights"]


def _span(frames, verb: str | None = None) -> str:
    """``"N frames (first-last)"`` for a report (``"frame F"`` for one, ``"no frames"`` for
    none), followed by ``verb`` (given in the plural: ``"need"``) agreeing with it."""
    n = len(frames)
    text = "no frames" if n == 0 else f"frame {int(frames[0])}" if n == 1 else \
        f"{n} frames ({int(frames[0])}-{int(frames[-1])})"
    if verb is None:
        return text
    return f"{text} {verb if n != 1 else verb + ('es' if verb.endswith(('ch', 'sh', 's', 'x')) else 's')}"


class Reach(NamedTuple):
    """Where plants were out of reach: the frames whose pelvis would have had to drop past
    ``limit`` metres to reach them (the solver stops at the limit), the deepest drop they
    needed (m), and how far their constrained joints then miss their targets (m)."""

    frames: np.ndarray
    needed: float
    limit: float
    missed: float

    def __bool__(self) -> bool:
        return len(self.frames) > 0

    def describe(self) -> str:
        if not self:
            return f"every footplant within reach with the pelvis lowered at most {self.limit:.2f} m"
        text = (f"{_span(self.frames, 'need')} the pelvis lowered up to {self.needed:.2f} m, "
                f"past the {self.limit:.2f} m limit; ")
        if self.missed < 0.0005:
            return text + "moving it sideways (or lengthening the legs) keeps every footplant"
        return text + f"their footplants are missed by up to {100 * self.missed:.1f} cm"


class Crouch(NamedTuple):
    """Where the pelvis was lowered more than ``threshold`` metres (a share of the leg's
    length, :class:`ConstraintSolver`'s ``crouch_notice``) to keep the plants (the stride asks more of
    the legs than the capture's stance gives): those frames, and the deepest drop of the
    whole motion (m; also when no frame is deep). Not an error: the plants are held, but
    the figure visibly crouches."""

    frames: np.ndarray
    depth: float
    threshold: float

    def __bool__(self) -> bool:
        return len(self.frames) > 0

    def describe(self) -> str:
        if not self:
            return (f"no crouch: the pelvis is lowered at most {self.depth:.2f} m (reported from "
                    f"{self.threshold:.2f} m)")
        return (f"{_span(self.frames, 'crouch')}: the pelvis is lowered up to "
                f"{self.depth:.2f} m (more than {self.threshold:.2f} m) to keep the footplants")


class Stretch(NamedTuple):
    """Where the legs' bones were lengthened to reach plants that the pelvis, lowered to
    ``max_crouch`` and moved up to ``max_shift``, still left out of reach (the last resort,
    :func:`leg_stretch`): those frames, the largest lengthening (a share of the bone: 0.02
    is 2%), the ``limit`` it is capped at, and the frames that needed more than the limit
    (their plants are missed; the result's ``reach`` and ``errors`` say by how much)."""

    frames: np.ndarray
    amount: float
    limit: float
    beyond: np.ndarray = np.zeros(0, dtype=int)

    def __bool__(self) -> bool:
        return len(self.frames) > 0

    def describe(self) -> str:
        if not self:
            return "no bone stretched"
        text = (f"{_span(self.frames, 'stretch')} the legs' bones up to "
                f"{100 * self.amount:.1f}% (limit {100 * self.limit:.1f}%) to reach footplants")
        if len(self.beyond):
            text += f"; {_span(self.beyond, 'need')} more than the limit"
        return text


class SolveResult(NamedTuple):
    """The solved motion, the largest constraint error (m), the per-(frame, joint) errors,
    where plants were out of reach (:class:`Reach`; empty when none were), where the
    pelvis crouched to keep them (:class:`Crouch`; empty when it never went deep), and
    where bones were stretched to reach them (:class:`Stretch`; empty when none was), and the
    frames whose leg accelerations had them refined locally (``calmed``, :func:`calm_peaks`;
    empty when none did)."""

    motion: object
    max_error: float
    errors: np.ndarray
    reach: Reach = Reach(np.zeros(0, dtype=int), 0.0, 0.0, 0.0)
    crouch: Crouch = Crouch(np.zeros(0, dtype=int), 0.0, 0.0)
    stretch: Stretch = Stretch(np.zeros(0, dtype=int), 0.0, 0.0)
    calmed: np.ndarray = np.zeros(0, dtype=int)


_EASE_MEMO: dict = {}
_EASE_MEMO_SIZE = 256


def ease_weights(active: np.ndarray, blend: int):
    """For a mask of constrained frames (T,), each frame's neighbours and weights.

    Returns ``(left, right, wl, wr)``: indices of the nearest constrained frame at or before
    and at or after each frame (-1 where none) and the weights of their displacements, so
    ``d(t) = wl d(left) + wr d(right)``: 1 on constrained frames, a smoothstep to 0 over
    ``blend`` frames away from a constraint, an interpolation across short gaps. The arrays
    are read-only: they are remembered per mask (every edit of one clip has the same
    plants, so the same masks).
    """
    active = np.asarray(active, dtype=bool)
    return _remembered(_EASE_MEMO, (active.tobytes(), len(active), int(blend)),
                       lambda: _ease_weights(active, int(blend)))


def _remembered(table: dict, key, make):
    """``table[key]``, made by ``make()`` (a tuple of arrays, then made read-only) the first
    time; at most :data:`_EASE_MEMO_SIZE` entries (:func:`motiongraph.util.remembered`)."""
    def frozen():
        hit = make()
        for a in hit:
            a.setflags(write=False)
        return hit
    return remembered(table, key, frozen, _EASE_MEMO_SIZE)


def _ease_weights(active: np.ndarray, blend: int):
    T = len(active)
    idx = np.arange(T)
    left = np.where(active, idx, -1)
    left = np.maximum.accumulate(left)
    right = np.where(active, idx, T)
    right = np.minimum.accumulate(right[::-1])[::-1]
    has_l, has_r = left >= 0, right < T
    dl = np.where(has_l, idx - left, np.inf)
    dr = np.where(has_r, right - idx, np.inf)
    bridge = has_l & has_r & ((right - left) <= 2 * blend + 1) & ~active
    wl = np.where(has_l, 1.0 - smoothstep(dl / max(blend, 1)), 0.0)
    wr = np.where(has_r, 1.0 - smoothstep(dr / max(blend, 1)), 0.0)
    span = np.maximum(right - left, 1)
    x = smoothstep((idx - left) / span)
    wl = np.where(bridge, 1.0 - x, wl)
    wr = np.where(bridge, x, wr)
    wl = np.where(active, 1.0, wl)
    wr = np.where(active, 0.0, wr)
    left = np.where(has_l, left, 0)
    right = np.where(has_r, right, 0)
    return left, right, wl, wr


def _ease(values: np.ndarray, active: np.ndarray, blend: int, slack: float | None = None) -> np.ndarray:
    """Displacements (T, ...) known on ``active`` frames, eased into the others.

    Cubic Hermite curves continue each constrained run's value *and slope* into the free
    frames and reach zero (with zero slope) ``blend`` frames away, or join the next run
    across a gap shorter than two blends, so a correction that is changing when its
    constraint ends does not kink. Slopes are clamped so the curve cannot overshoot far:
    to three times the value, plus ``slack`` (:data:`_SLOPE_SLACK` when None: a small
    correction changing fast, a toe released while it rolls or landing fast, keeps its slope
    and overshoots at most 15 mm).

    Every eased frame is one Hermite curve ``v0 h00 + m0 h10 + v1 h01 + m1 h11`` between
    the run frame on its left and the one on its right (:class:`_EasePlan`); a frame eased
    from one side only has the other side's value and slope zero (a row of zeros), so all
    are computed in one pass.
    """
    if not np.any(active):
        return np.zeros_like(values)
    e = _ease_plan(active, blend)
    shape = (-1,) + (1,) * (values.ndim - 1)
    out = np.where(active.reshape(shape), values, 0.0)
    if not len(e.frames):
        return out
    padded = np.concatenate([values, np.zeros((1,) + values.shape[1:])])   # row T: zero
    step = np.concatenate([np.diff(values, axis=0), np.zeros((1,) + values.shape[1:])])
    v0, v1 = padded[e.left], padded[e.right]
    lim = 3.0 * (np.abs(v0) + np.abs(v1)) + (_SLOPE_SLACK if slack is None else slack)
    # slopes into the run on the left (v[t] - v[t-1] within it) and out of the one on the
    # right (v[t+1] - v[t] within it), times the curve's span; zero where there is none
    m0 = np.where(e.slope_l.reshape(shape), step[e.step_l], 0.0) * e.span_l.reshape(shape)
    m1 = np.where(e.slope_r.reshape(shape), step[e.step_r], 0.0) * e.span_r.reshape(shape)
    m0, m1 = np.minimum(np.maximum(m0, -lim), lim), np.minimum(np.maximum(m1, -lim), lim)   # np.clip, cheaper
    out[e.frames] = (v0 * e.h00.reshape(shape) + m0 * e.h10.reshape(shape)
                     + v1 * e.h01.reshape(shape) + m1 * e.h11.reshape(shape))
    return out


class _EasePlan(NamedTuple):
    """What :func:`_ease` needs of a mask, computed once per mask: the free frames eased
    (``frames``), each with the run frames it continues on its left and right (``left``,
    ``right``; ``T``, a row of zeros, where it is eased from one side only), where to take
    each side's slope (``step_l``, ``step_r`` into the values' differences, ``slope_l``,
    ``slope_r`` whether that run frame has an in-run neighbour), the span the slopes are
    scaled by and the Hermite basis values (a curve from the right alone runs backwards:
    its slope's term is negated)."""

    frames: np.ndarray
    left: np.ndarray
    right: np.ndarray
    step_l: np.ndarray
    slope_l: np.ndarray
    span_l: np.ndarray
    step_r: np.ndarray
    slope_r: np.ndarray
    span_r: np.ndarray
    h00: np.ndarray
    h10: np.ndarray
    h01: np.ndarray
    h11: np.ndarray


_PLAN_MEMO: dict = {}


def _ease_plan(active: np.ndarray, blend: int) -> _EasePlan:
    return _remembered(_PLAN_MEMO, (active.tobytes(), len(active), int(blend)), lambda: _make_plan(active, blend))


def _make_plan(active: np.ndarray, blend: int) -> _EasePlan:
    T = len(active)
    left, right, wl, wr = ease_weights(active, blend)
    idx = np.arange(T)
    prev_ok = np.r_[False, active[:-1]] & active
    next_ok = np.r_[active[1:], False] & active
    free = ~active
    has_l = free & (wl > 0) & (left <= idx)
    has_r = free & (wr > 0) & (right >= idx)
    bridge = has_l & has_r
    frames = np.flatnonzero(has_l | has_r)
    l_side, r_side, both = has_l[frames], has_r[frames], bridge[frames]
    lf = np.where(l_side, left[frames], T)
    rf = np.where(r_side, right[frames], T)
    span = np.where(both, (right[frames] - left[frames]).astype(float), float(blend))
    x = np.where(both, (frames - left[frames]) / span,
                 np.where(l_side, (frames - left[frames]) / blend, (right[frames] - frames) / blend))
    h00 = 2 * x**3 - 3 * x**2 + 1           # the Hermite basis
    h10 = x**3 - 2 * x**2 + x
    zero = np.zeros(len(frames))
    only_r = r_side & ~both                 # from the right alone: x runs from the run backwards
    return _EasePlan(frames, lf, rf,
                     np.maximum(lf - 1, 0), l_side & prev_ok[np.minimum(lf, T - 1)], np.where(l_side, span, 0.0),
                     np.minimum(rf, T - 1), r_side & next_ok[np.minimum(rf, T - 1)], np.where(r_side, span, 0.0),
                     np.where(l_side, h00, zero), np.where(l_side, h10, zero),
                     np.where(both, -2 * x**3 + 3 * x**2, np.where(only_r, h00, zero)),
                     np.where(both, x**3 - x**2, np.where(only_r, -h10, zero)))


def hinge_axes(motion, legs) -> dict:
    """Each leg's knee hinge axis in its thigh's frame (:func:`motiongraph.ik.hinge_axis`),
    keyed by the leg's hip joint. It depends on the legs' local rotations only, so an edit
    (which moves the root) leaves it unchanged."""
    g = motion.fk()
    G, P = g.rotations, g.positions
    return {leg.hip: hinge_axis(G[:, leg.hip], P[:, leg.hip], P[:, leg.knee], P[:, leg.ankle])
            for leg in legs}


def _legs_ik(rot, sk, jobs, G, P, axes) -> None:
    """Analytic two-bone IK of several legs in one batch (in place on the local rotations
    ``rot``). Each job is ``(leg, idx, ankle_target, ankle_world, soft_weight)``: the ankle
    onto ``ankle_target`` (N, 3) on frames ``idx`` with world orientation ``ankle_world``
    (N, 4), the knee turning about the leg's hinge axis ``axes[leg.hip]``; ``G``/``P`` the
    pose's world rotations and positions. Soft weights are all arrays or all None."""
    jobs = [j for j in jobs if len(j[1])]
    if not jobs:
        return
    cat = np.concatenate
    legs = [j[0] for j in jobs]
    idx = [j[1] for j in jobs]
    take = lambda joint: cat([G[i, getattr(l, joint)] for l, i in zip(legs, idx)])       # noqa: E731
    where = lambda joint: cat([P[i, getattr(l, joint)] for l, i in zip(legs, idx)])      # noqa: E731
    weights = None if jobs[0][4] is None else cat([j[4] for j in jobs])
    axis = cat([np.broadcast_to(axes[l.hip], (len(i), 3)) for l, i in zip(legs, idx)])
    sol = two_bone(take("hip"), take("knee"), where("hip"), where("knee"), where("ankle"),
                   cat([j[2] for j in jobs]), axis_local=axis, soft_weight=weights)
    parent = cat([G[i, sk.parents[l.hip]] for l, i in zip(legs, idx)])
    hip = quat.normalize(quat.inv_mul(parent, sol.hip_rotation))
    knee = quat.normalize(quat.inv_mul(sol.hip_rotation, sol.knee_rotation))
    ankle = quat.normalize(quat.inv_mul(sol.knee_rotation, cat([j[3] for j in jobs])))
    at = 0
    for l, i in zip(legs, idx):
        sl = slice(at, at + len(i))
        rot[i, l.hip], rot[i, l.knee], rot[i, l.ankle] = hip[sl], knee[sl], ankle[sl]
        at += len(i)


class LegPlan(NamedTuple):
    """One constrained leg's eased correction (:func:`leg_plans`): frames the correction
    reaches (``support``), the ankle targets (T, 3) there, the foot's turn (T, 4), the
    frames with a planted heel or toe (``active``), and the correction's weight (T,) in
    [0, 1] (1 on plants, easing to 0 at the edge of ``support``), which is how much of the
    soft reach (:func:`motiongraph.ik.two_bone`) the IK applies."""

    leg: object
    support: np.ndarray
    ankle_target: np.ndarray
    turn: np.ndarray
    active: np.ndarray
    weight: np.ndarray | None = None


class PelvisDrop(NamedTuple):
    """How far the pelvis is lowered per frame (T,) in metres (:func:`pelvis_drop`), the
    most any frame needed before the ``max_crouch`` cap, and the frames past that cap."""

    drop: np.ndarray
    needed: float
    too_deep: np.ndarray


def rigid_foot_targets(P, legs, joints, targets, *, tolerance: float = 0.001) -> np.ndarray:
    """Step 0, targets a rigid foot can meet: where a leg's heel (ankle) and toe are planted
    together, their targets must lie a foot's length apart. Planted positions are found per
    run (:func:`motiongraph.constraints.planted_position`), each over its own slow frames;
    on a foot that slid in the input (a blended seam, a looped clip) heel and toe then rest
    where the foot was at different times, and no rigid foot reaches both: the toe stayed
    off its target while the heel was down, then snapped to it. Each heel run's target is
    moved along the heel-toe line to the foot's length (``P`` (T, J, 3): the pose whose
    ankle-toe distance is the foot's) from the target of the toe run it overlaps most,
    over the whole heel run, so nothing jumps (where a heel run overlaps two toe runs, the
    one planted at the middle of their overlap). Differences under ``tolerance`` metres
    are left alone. Returns new targets (T, F, 3). Pure."""
    targets = np.array(targets, dtype=float)
    has = np.all(np.isfinite(targets), axis=-1)
    for leg in legs.values():
        ca, ct = np.flatnonzero(joints == leg.ankle), np.flatnonzero(joints == leg.toe)
        if not (len(ca) and len(ct)):
            continue
        ca, ct = ca[0], ct[0]
        both = has[:, ca] & has[:, ct]
        if not both.any():
            continue
        # every heel run at once: its frames, and the middle one of its frames with the toe
        bounds = runs(has[:, ca])
        frames, run_of = _run_frames(bounds)
        shared = both[frames]
        count = np.bincount(run_of[shared], minlength=len(bounds))
        hit = np.flatnonzero(count)
        first = np.searchsorted(run_of[shared], hit)           # each hit run's first shared sample
        mid = frames[shared][first + count[hit] // 2]
        T = targets[mid, ct]                                  # the toe's target there (one a toe run)
        H = targets[bounds[hit, 0], ca]                       # the heel's (one a heel run)
        foot = float(np.median(quat.length(P[::4, leg.toe] - P[::4, leg.ankle])))   # (a bone: every 4th frame will do)
        d = quat.length(H - T)
        fix = (d > 1e-9) & (np.abs(d - foot) >= tolerance)
        if not fix.any():
            continue
        scale = np.ones(len(bounds))
        anchor = np.zeros((len(bounds), 3))
        scale[hit[fix]] = foot / d[fix]
        anchor[hit[fix]] = T[fix]
        a = anchor[run_of]
        targets[frames, ca] = a + (targets[frames, ca] - a) * scale[run_of][:, None]
    return targets


def leg_plans(P, legs, joints, targets, nblend: int) -> list:
    """Step 1, targets and easing: per leg with a constraint, the ankle target on every
    frame its correction reaches: the ankle's displacement (and the foot's turn putting the
    toe on its target when heel and toe are planted) known exactly on constrained frames,
    eased to zero over ``nblend`` frames into the free ones (:func:`_ease`). ``P`` (T, J, 3)
    world positions; ``targets`` (T, F, 3), NaN where free. Pure."""
    T = len(P)
    has = np.all(np.isfinite(targets), axis=-1)
    plan = []
    for leg in legs.values():
        cols_a = np.flatnonzero(joints == leg.ankle)
        cols_t = np.flatnonzero(joints == leg.toe)
        ha = has[:, cols_a[0]] if len(cols_a) else np.zeros(T, bool)
        ht = has[:, cols_t[0]] if len(cols_t) else np.zeros(T, bool)
        active = ha | ht
        if not active.any():
            continue
        both = ha & ht
        foot_vec = P[:, leg.toe] - P[:, leg.ankle]
        turn_vec = np.zeros((T, 3))
        if both.any():
            want = targets[both, cols_t[0]] - targets[both, cols_a[0]]
            turn_vec[both] = quat.log(quat.between(foot_vec[both], want))
            turn_vec = _ease(turn_vec, both, nblend, slack=_TURN_SLOPE_SLACK)
        turn = quat.exp(turn_vec)
        toe_only = ht & ~ha
        if toe_only.any():
            roll = toe_roll(P[:, leg.hip], targets[:, cols_t[0]], quat.mul_vec(turn, foot_vec),
                            quat.length(P[:, leg.ankle] - P[:, leg.hip]), toe_only, ha, nblend)
            if roll is not None:
                turn_vec[toe_only] = quat.log(quat.mul(roll[toe_only], turn[toe_only]))
                turn = quat.exp(_ease(turn_vec, ha & ht | toe_only, nblend, slack=_TURN_SLOPE_SLACK))
        offset = np.zeros((T, 3))
        if len(cols_t):
            offset[ht] = targets[ht, cols_t[0]] - quat.mul_vec(turn[ht], foot_vec[ht]) - P[ht, leg.ankle]
        if len(cols_a):
            offset[ha] = targets[ha, cols_a[0]] - P[ha, leg.ankle]
        offset = _smooth_switches(offset, ha, ht, nblend)
        offset = _ease(offset, active, nblend)
        _, _, wl, wr = ease_weights(active, nblend)
        plan.append(LegPlan(leg, (wl + wr) > 0, P[:, leg.ankle] + offset, turn, active, np.clip(wl + wr, 0.0, 1.0)))
    return plan


def smooth_plans(plan, P, sigma: float) -> list:
    """Step 1b, the displacement map low-passed: each leg's ankle correction (its target
    minus where the ankle is, ``P`` (T, J, 3)) smoothed over time by a Gaussian of
    ``sigma`` frames (Lee and Shin 1999: a smooth displacement map on the captured motion,
    not a per-frame fix). On a plant the target is fixed while the capture's ankle carries
    its frame-to-frame jitter (a standing CMU take at 120 fps: single frames at 30-66 m/s^2
    at the knee); corrected exactly, the ankle stood still while the hip jittered and the
    knee took it all, two to three times over (66 -> 203 m/s^2). Smoothed, the ankle keeps
    the capture's jitter (a fraction of a millimetre off its target) and the leg moves as
    captured. Nothing for ``sigma`` under a tenth of a frame. Pure."""
    if sigma < 0.1:
        return plan
    out = []
    for lp in plan:
        a = P[:, lp.leg.ankle]
        out.append(lp._replace(ankle_target=a + gaussian_filter1d(lp.ankle_target - a, sigma, axis=0,
                                                                    mode="nearest", truncate=3.0)))
    return out


#: metres: how close the legs' B-spline displacement maps (:func:`fit_plans`) keep to each
#: planted frame's correction ...
MAP_TOLERANCE = 0.00005
#: ... and to each eased frame's (the ease is no constraint: there the map may round its
#: corners). Measured (``benchmarks/edit_quality.py --all --rates own,24,60,120``, 2,415
#: edits), the map against the eased correction used as it was: edits over 1.5x the
#: capture's largest acceleration 5 -> 3, the worst 1.587 -> 1.561, no new pop, drift worse
#: than the capture's by more than 1 cm 11 -> 9 (within 0.2 mm of before on all but 25
#: edits, 13 of them better); the acceleration ratio better by more than 0.05 on 15 edits,
#: worse on 2 (by 0.03: 45 and 32), all at 24-60 fps, where the 12.5 ms Gaussian after it is
#: narrower than a frame; at 120 fps none changes by 0.01. 0.2 mm on plants let 402 edits
#: drift 0.2 mm more; 0.5 mm on every frame, 297 edits half a millimetre; 0.1 mm on plants
#: with 2 mm eased made 26 edits' ratios worse by 0.05
MAP_EASE_TOLERANCE = 0.001
#: radians: how close the maps of the foot's turn keep to each planted frame's turn (0.02 mm
#: at the toe of a 20 cm foot) and to each eased frame's (1 mm there). Measured (2,415
#: edits, as above) against the turn eased as it was: the acceleration ratio better by more
#: than 0.01 on 105 edits (by 0.05: 7, a turn x1.2 at 120 fps 1.03 -> 0.96x), worse on 73
#: (by 0.05: 2, an elderly walk at 120 fps 1.17 -> 1.23x), the same over-1.5x count and
#: drift (within 0.5 mm on all but 9 edits); held-out Xia clips (90 edits): better on 7 (by up
#: to 0.09), worse on 4 (by at most 0.02)
MAP_TURN_TOLERANCE = 0.0001
MAP_TURN_EASE_TOLERANCE = 0.005


def fit_plans(plan, P, tolerance: float, coarsest: int, *, ease_tolerance: float = MAP_EASE_TOLERANCE,
              turn_tolerance: float | None = MAP_TURN_TOLERANCE,
              turn_ease_tolerance: float = MAP_TURN_EASE_TOLERANCE) -> list:
    """Step 1b, the displacement map fitted (Lee and Shin 1999): each leg's ankle correction
    (its target minus where the ankle is, ``P`` (T, J, 3)) replaced by a coarse-to-fine cubic
    B-spline fit (:func:`motiongraph.displacement.fit_displacement_map`), the coarsest knots
    ``coarsest`` frames apart, each finer level halving the spacing until the map is within
    ``tolerance`` metres of the correction on planted frames and ``ease_tolerance`` (or
    ``tolerance`` if larger) on the eased ones (the ease is no constraint, only a way into
    it: there the map may round the ease's corners). The foot's turn (its rotation vector) is
    fitted the same way, within ``turn_tolerance`` radians on planted frames and
    ``turn_ease_tolerance`` (or ``turn_tolerance`` if larger) on the eased ones
    (``turn_tolerance`` None: the turn as eased). Outside each plan's support the correction
    stays none, and an unturned foot unturned. Pure."""
    if not plan:
        return []
    # every leg's ankle correction and foot turn fitted at once (one solve a level for all)
    values, tols, where = [], [], []         # where: per plan, its ankle map's index and its turn's (or None)
    for lp in plan:
        values.append(lp.ankle_target - P[:, lp.leg.ankle])
        tols.append(np.where(lp.active, tolerance, max(tolerance, ease_tolerance)))
        tv = quat.log(lp.turn)                   # the foot's turn as rotation vectors (T, 3)
        turned = turn_tolerance is not None and np.any(tv)
        where.append((len(values) - 1, len(values) if turned else None, tv))
        if turned:
            values.append(tv)
            tols.append(np.where(lp.active, turn_tolerance, max(turn_tolerance, turn_ease_tolerance)))
    fits = fit_displacement_maps(values, tolerances=tols, coarsest=max(FINEST, coarsest))
    out = []
    for lp, (ka, kt, tv) in zip(plan, where):
        # exactly none outside the support: a leg solved for a micrometre there would be
        # re-bent about its hinge (solve_legs leaves a foot already on its target alone)
        target = P[:, lp.leg.ankle] + np.where(lp.support[:, None], fits[ka].values, 0.0)
        turn = lp.turn
        if kt is not None:
            # and an unturned foot stays unturned, for the same reason
            turn = quat.exp(np.where((lp.support & np.any(tv != 0.0, axis=1))[:, None], fits[kt].values, 0.0))
        out.append(lp._replace(ankle_target=target, turn=turn))
    return out


#: seconds: the Gaussian the legs' displacement maps are low-passed with (:func:`smooth_plans`).
#: Measured (``benchmarks/edit_quality.py``, 335 edits): 0 -> 12.5 ms takes the edits with
#: new pop frames 9 -> 6 and those over 1.5x the capture's largest acceleration 9 -> 5 (of
#: them unwarned 3 -> 1), plants held to a median 0.3 mm (99% within 3 mm on a jittery CMU
#: take); 25 ms did a little more (over 1.5x: 2) but let plants slip further
SMOOTH_S = 0.0125

#: share of the leg a plant may ask beyond the pose's own extension before the pelvis is
#: lowered (the drop's ``tolerance`` then leaves the last 5 mm to the knee), in a cleanup
#: (:func:`cleanup`: a blend's own extension understates its clips', and the knee closing
#: that centimetre keeps the pose near the captured ones: the transitions' L2P 1.46 where
#: 0 gives 2.05) ...
REACH_SLACK = 0.01
#: ... and in a path edit (:func:`edit_with_constraints`), where a plant beyond the captured
#: extension is a longer stride, which the knee takes only into the IK's soft-reach zone
#: and back at each heel strike. Measured (``benchmarks/edit_quality.py``, 335 edits):
#: 0.01 -> 0 takes over 1.5x the capture's largest acceleration 5 -> 4, the worst 1.73 ->
#: 1.62x (a giant walk x1.5 at 120 fps 1.73 -> 1.58x, an elderly turn 1.67 -> 1.54x; none
#: 0.005x worse) for a pelvis 2 mm lower on average (at most 1.3 cm; crouch-warned edits
#: 62 -> 63), the same drift
EDIT_REACH_SLACK = 0.0
#: metres of a plant's reach the pelvis is not lowered for in a path edit (``solve``'s
#: ``tolerance``, 5 mm in a cleanup): there the knee takes them into the IK's soft zone at
#: each heel strike of a lengthened stride. Measured (``benchmarks/edit_quality.py``, 335
#: edits): 5 -> 2 mm takes over 1.5x the capture's largest acceleration 4 -> 3 (unwarned
#: 1 -> 0: an elderly turn x1.5 at 120 fps 1.54 -> 1.42x), the worst 1.62 -> 1.59x, none
#: 0.003x worse, the same drift, for a pelvis 3 mm lower on average; 2 more edits (a dance
#: lengthened by half, 1-2 frames) need a hair past the 0.2 m crouch limit. 0 went further
#: (over 1.5x: 2) but let a plant drift 0.07 cm more
EDIT_TOLERANCE = 0.002

#: radians: the most a toe-only plant's foot is pitched past its captured orientation
MAX_ROLL = 0.35


def toe_roll(hip, toe_target, foot, reach, toe_only, heel, nblend: int, *, max_roll: float = MAX_ROLL):
    """Step 1a, the foot rolling over its planted toe. Where only the toe is planted (the
    heel has risen) and the hip has moved on further than in the capture (a time stretch,
    the inside of a curve), holding the captured foot orientation drags the ankle after the
    hip: the knee straightens through late stance where the capture's bends, and must bend
    back at once when the toe lets go (the knee at 1.5-1.9x the capture's largest
    acceleration on walks lengthened by a fifth or a half). Instead the foot pitches about
    its toe, the heel rising further, by the angle that keeps the hip-ankle distance at the
    capture's ``reach`` (T,), so the knee bends as captured: only ever raising the heel,
    eased towards at most ``max_roll`` (``max_roll tanh(angle / max_roll)``), none on a
    foot standing near upright on its toe, faded in over half a blend from each toe-only
    run's first frame (and out to its last where a heel plant follows; into free frames
    the turn's ease lets it go). Where a heel plant adjoins the run, the foot also starts
    from (or ends on) that plant's pitch (:func:`_heel_holds`; at the start only on runs of
    at least a blend), the roll then taken from the held foot.

    ``hip`` (T, 3) the hips, ``toe_target`` (T, 3) the toe's targets, ``foot`` (T, 3) the
    ankle-to-toe vectors as turned so far, ``toe_only`` (T,) bool, ``heel`` (T,) bool the
    heel's planted frames, ``nblend`` frames. Returns world rotations (T, 4) about the toe,
    to apply before the foot's turn (identity elsewhere), or None when nothing turns. Pure.
    """
    T = len(toe_only)
    toe_only = np.asarray(toe_only, dtype=bool)
    heel = np.asarray(heel, dtype=bool)
    idx, start, end, heel_prev, heel_next, w_in, w_out, fade = _remembered(
        _ROLL_MEMO, (toe_only.tobytes(), heel.tobytes(), T, int(nblend)), lambda: _roll_plan(toe_only, heel, nblend))
    holding = bool(heel_prev.any() or heel_next.any())
    hold = _heel_holds(-foot, idx, start, end, heel_prev, heel_next, w_in, w_out) if holding else None
    w = toe_target[idx] - hip[idx]                    # hip -> toe
    v = -foot[idx] if hold is None else quat.mul_vec(hold, -foot[idx])       # toe -> ankle, held
    c = reach[idx]
    now = quat.length(w + v)
    up = np.array([0.0, 1.0, 0.0])
    k = quat.cross(up, v)
    kn = quat.length(k)
    ok = (now > c + 1e-4) & (kn > 1e-9)
    if not (ok.any() or holding):
        return None
    k = k / np.maximum(kn, 1e-12)[:, None]
    kw, kv = quat.dot(k, w), quat.dot(k, v)
    A = quat.dot(w, v) - kw * kv
    B = quat.dot(w, quat.cross(k, v))
    D = 0.5 * (c * c - quat.dot(w, w) - quat.dot(v, v)) - kw * kv
    R = np.hypot(A, B)
    base = np.arctan2(B, A)
    spread = np.arccos(np.clip(D / np.maximum(R, 1e-12), -1.0, 1.0))
    # about k = up x v a negative angle raises the heel (d(height)/d(angle) = -|v_ground|): of
    # the two roots the one at or below zero nearest it, so the heel never goes down
    roots = np.stack([quat.wrap(base + spread), quat.wrap(base - spread)])
    theta = np.max(np.where(roots <= 0.0, roots, -np.inf), axis=0)
    theta = np.where(ok & np.isfinite(theta), theta, 0.0)
    theta = max_roll * np.tanh(theta / max_roll)      # a soft limit: a hard one kinks the roll
    # a foot standing near upright on its toe has no pitch axis to speak of: no roll there
    flat = kn / np.maximum(quat.length(v), 1e-12)     # cos of the foot's pitch
    theta = theta * smoothstep((flat - 0.05) / 0.1)
    theta = theta * fade                              # faded in and out at the runs (_roll_plan)
    out = quat.from_axis_angle(k, theta)
    if hold is not None:
        out = quat.mul(out, hold)
    elif np.abs(theta).max() < 1e-6:
        return None
    full = quat.identity(T)
    full[idx] = out
    return full


_ROLL_MEMO: dict = {}


def _roll_plan(toe_only: np.ndarray, heel: np.ndarray, nblend: int):
    """What :func:`toe_roll` needs of its masks (the same on every edit of a clip): the
    toe-only frames, their runs' bounds, whether a heel plant precedes (on runs of at least
    a blend: shorter, the heel kept low nearly all through them while the hip moved on and
    the knee nearly straightened, on held-out CMU-skeleton walks at 120 fps) or follows, the
    holds' weights and the roll's fade: in from each run's first frame, and out to its last
    where a heel plant follows (into free frames the turn's ease lets it go)."""
    T = len(toe_only)
    idx = np.flatnonzero(toe_only)
    bounds = runs(toe_only)
    frames, run_of = _run_frames(bounds)
    h = max(1.0, nblend / 2.0)
    start, end = bounds[run_of, 0], bounds[run_of, 1]
    heel_prev = (start > 0) & heel[np.maximum(start - 1, 0)] & (end - start >= 2 * h)
    heel_next = (end < T) & heel[np.minimum(end, T - 1)]
    ramp_in, ramp_out = smoothstep((frames - start + 1) / h), smoothstep((end - frames) / h)
    fade = ramp_in * np.where(heel_next, ramp_out, 1.0)
    return idx, start, end, heel_prev, heel_next, 1.0 - ramp_in, 1.0 - ramp_out, fade


def _heel_holds(v, idx, start, end, heel_prev, heel_next, w_in, w_out) -> np.ndarray:
    """Where a toe-only run follows a heel plant (or is followed by one), the foot first
    keeps (or at last takes) that plant's pitch, by weights ``w_in`` / ``w_out`` easing
    from 1 at the run's edge to 0 half a blend in: the heel leaves the floor (or lands)
    from rest, instead of at once at the captured heel's speed (a knee at 68 m/s^2 on the
    first toe-only frame where the capture has 13; the heel of a backwards walk, landing
    after its toe, slid 17 cm). ``v`` (T, 3) toe-to-ankle vectors, ``idx`` the run frames,
    ``start``/``end`` their runs' bounds, ``heel_prev``/``heel_next`` whether a heel plant
    adjoins. Rotations (len(idx), 4) about the toe."""
    T = len(v)
    out = quat.identity(len(idx))
    for near, other, weight in ((heel_prev, np.maximum(start - 1, 0), w_in),
                                (heel_next, np.minimum(end, T - 1), w_out)):
        if near.any():
            hold = quat.between(v[idx], v[other])
            out = quat.mul(out, quat.exp(np.where(near, weight, 0.0)[:, None] * quat.log(hold)))
    return out


def _smooth_switches(offset: np.ndarray, ha: np.ndarray, ht: np.ndarray, nblend: int) -> np.ndarray:
    """The ankle offsets (T, 3) with each abrupt hand-over between plants spread over about
    ``nblend`` frames: a switch between a heel-only and a toe-only plant on consecutive
    frames (no frame of both to hand over on: a pivot, a shuffle), or a free gap shorter
    than ``nblend`` between two plants. Each plant's target was placed at its own instant,
    so the offset can jump there (6 cm in one frame on a dance clip at 120 fps: the knee at
    780 m/s^2; 10 cm across four free frames on a CMU walk). A smoothstep takes the jump
    instead, and the plants either side give up to half of it on the frames nearest the
    hand-over (the gap itself is then bridged by :func:`_ease`)."""
    active = ha | ht
    T = len(offset)
    h = max(1, nblend // 2)
    cuts = []                                       # (last frame before, first frame after)
    sw = np.flatnonzero((ha[:-1] & ~ht[:-1] & ht[1:] & ~ha[1:]) | (ht[:-1] & ~ha[:-1] & ha[1:] & ~ht[1:]))
    cuts += [(int(t), int(t) + 1) for t in sw]
    for g0, g1 in runs(~active):
        if 0 < g0 and g1 < T and g1 - g0 < nblend:
            cuts.append((int(g0) - 1, int(g1)))
    if not cuts:
        return offset
    out = np.array(offset)
    idx = np.arange(T)
    for a, b in cuts:                               # a handful a clip, if any
        jump = offset[b] - offset[a]
        lo, hi = max(0, a + 1 - h), min(T, b + h)
        x = (idx[lo:hi] - (a + 0.5 - h)) / (b - a - 1 + 2.0 * h)
        out[lo:hi] += jump * (smoothstep(x) - (idx[lo:hi] >= b))[:, None]
    return out


def pelvis_drop(plan, sk, P, *, reach: float, tolerance: float, max_crouch: float, nblend: int,
                slack: float = REACH_SLACK) -> PelvisDrop:
    """Step 2, the pelvis: how far to lower it where a leg cannot reach its ankle target
    (at most ``reach`` of the leg, or its own extension plus ``slack`` of it,
    :func:`_reach_limit`), ignoring the last ``tolerance`` metres, capped at ``max_crouch``,
    then dilated and smoothed over time so it never bobs. Pure."""
    T = len(P)
    drop = np.zeros(T)
    for lp in plan:
        H = P[:, lp.leg.hip]
        L = _reach_limit(sk, lp.leg, P, reach, slack)
        d = lp.ankle_target - H
        dh2 = d[:, 0] ** 2 + d[:, 2] ** 2
        need = np.where(lp.support, -d[:, 1] - np.sqrt(np.maximum(L * L - dh2, 0.0)), 0.0)
        # the pelvis is not lowered for the last few millimetres: at the edge of reach
        # the IK leaves them (a captured foot rolls there anyway)
        drop = np.maximum(drop, np.maximum(need - tolerance, 0.0))
    # never crouch past the limit: those frames miss their plants, and the result says so
    too_deep = np.flatnonzero(drop > max_crouch)
    needed = float(drop.max()) if len(drop) else 0.0
    drop = np.minimum(drop, max_crouch)
    if drop.max() > 1e-6:
        # dilate then smooth so the drop stays at about what is needed, without bobbing
        drop = gaussian_filter1d(maximum_filter1d(drop, size=2 * nblend + 1), sigma=nblend / 3.0,
                                 mode="nearest", truncate=3.0)
    return PelvisDrop(drop, needed, too_deep)


def pelvis_shift(plan, sk, P, drop: np.ndarray, *, reach: float, max_shift: float, nblend: int,
                 tolerance: float = 0.005, slack: float = REACH_SLACK) -> np.ndarray:
    """Step 2b, the pelvis sideways, as the last resort before a plant is missed (Kovar,
    Schreiner and Gleicher 2002 move the root horizontally as well): on frames where a leg
    still cannot reach its ankle target with the pelvis lowered by ``drop``, the ground
    offset (T, 3) (y = 0) that brings every constrained hip within reach, by alternating
    projections onto each leg's reachable disc, at most ``max_shift`` metres, smoothed over
    time. Zero wherever the drop suffices (so ordinary edits are unchanged). Pure."""
    T = len(P)
    shift = np.zeros((T, 3))
    if max_shift <= 0 or not plan:
        return shift
    legs = []
    for lp in plan:
        H = P[:, lp.leg.hip] - drop[:, None] * np.array([0.0, 1.0, 0.0])
        L = _reach_limit(sk, lp.leg, P, reach, slack)
        legs.append((lp.support, H, L, lp.ankle_target))
    short = np.zeros(T, bool)
    for support, H, L, A in legs:
        short |= support & (quat.length(H - A) > L + tolerance + 1e-3)
    if not short.any():
        return shift
    s = np.zeros((T, 2))
    for _ in range(12):
        for support, H, L, A in legs:
            v = (H - A)[:, [0, 2]] + s
            vy = (H - A)[:, 1]
            R = np.sqrt(np.maximum(L * L - vy * vy, 0.0))
            n = quat.length(v)
            over = short & support & (n > R)
            s[over] -= v[over] * (1.0 - R[over] / np.maximum(n[over], 1e-12))[:, None]
    n = quat.length(s)
    s *= np.minimum(1.0, max_shift / np.maximum(n, 1e-12))[:, None]
    s = gaussian_filter1d(s, sigma=max(nblend / 3.0, 1.0), axis=0, mode="nearest", truncate=3.0)
    shift[:, 0], shift[:, 2] = s[:, 0], s[:, 1]
    return shift


class LegStretch(NamedTuple):
    """Per-frame bone-length factors (T, J) (None when no bone stretches,
    :func:`leg_stretch`), the largest lengthening (a share), and the frames whose need
    passed the cap."""

    stretch: np.ndarray | None
    amount: float
    beyond: np.ndarray


def leg_stretch(plan, sk, P, drop: np.ndarray, shift: np.ndarray, *, max_stretch: float, nblend: int,
                tolerance: float = 0.005) -> LegStretch:
    """Step 2c, bounded bone stretching, the last resort after the pelvis (Kovar, Schreiner
    and Gleicher 2002 let bones lengthen a little rather than miss a plant): on frames
    where a leg, its hip lowered by ``drop`` and moved by ``shift``, still cannot reach its
    ankle target within :data:`FULL_REACH` of its length (ignoring the last ``tolerance``
    metres), thigh and shin are lengthened by the same factor, at most ``1 + max_stretch``,
    dilated and smoothed over time like the drop so the bones never pulse. Factors of 1
    everywhere else (ordinary edits never stretch). ``P`` (T, J, 3) world positions of the
    unmoved pose. Pure."""
    T = len(P)
    if max_stretch <= 0 or not plan:
        return LegStretch(None, 0.0, np.zeros(0, dtype=int))
    up = np.array([0.0, 1.0, 0.0])
    factors, beyond = {}, np.zeros(T, bool)
    for lp in plan:
        leg = lp.leg
        H = P[:, leg.hip] - drop[:, None] * up + shift
        full = (quat.length(P[:, leg.knee] - P[:, leg.hip])
                + quat.length(P[:, leg.ankle] - P[:, leg.knee]))
        c = quat.length(lp.ankle_target - H)
        short = lp.support & (c > FULL_REACH * full + tolerance)
        if not short.any():
            continue
        need = np.where(short, c / (FULL_REACH * full) - 1.0, 0.0)
        beyond |= need > max_stretch
        need = np.minimum(need, max_stretch)
        # a smoothed cap stays under the cap
        factors[leg] = gaussian_filter1d(maximum_filter1d(need, size=2 * nblend + 1), sigma=nblend / 3.0,
                                         mode="nearest", truncate=3.0)
    if not factors:
        return LegStretch(None, 0.0, np.zeros(0, dtype=int))
    st = np.ones((T, sk.num_joints))
    for leg, f in factors.items():
        st[:, leg.knee] = 1.0 + f
        st[:, leg.ankle] = 1.0 + f
    return LegStretch(st, float(max(f.max() for f in factors.values())), np.flatnonzero(beyond))


#: metres of a free foot's height (its lower end above its own floor level) where it starts
#: to ride with the moved pelvis and where it rides with it fully, and the most of the
#: pelvis's move it follows (:func:`carry_free_feet`)
CARRY_LOW, CARRY_HIGH, CARRY_MAX = 0.1, 0.35, 0.025


def carry_free_feet(plan, P, delta: np.ndarray, *, low: float = CARRY_LOW, high: float = CARRY_HIGH,
                    most: float = CARRY_MAX) -> list:
    """Step 2d, free feet ride with the pelvis: where the pelvis moved by ``delta`` (T, 3),
    a free foot well off the floor moves with it (at most ``most`` metres of it), as a leg
    without constraints does, so the leg keeps its captured shape; a foot near the floor
    keeps its captured place (the drop would sink it, and the steps after keep it off the
    floor). Each ankle target moves by ``(1 - weight) * s * delta`` (``delta`` scaled down to
    ``most``), ``weight`` the correction's ease (0 off the plants), ``s`` a smoothstep of the
    foot's height from ``low`` to ``high`` metres (the lower of heel and toe, each above its
    own 2nd-percentile height in ``P`` (T, J, 3), the unmoved pose). Held in place, a free
    leg straight in the capture was bent by a 1.7 cm drop and whipped through the bend as
    the capture's knee snapped straight (a dance clip's kick at 120 fps: 234 -> 254 m/s^2,
    a frame later). The cap keeps a deep crouch's feet where they were: carried and let go
    again as they land, a 20 cm drop stopped a landing foot in mid-air (a run lengthened
    by half at 120 fps: 1.19 -> 1.37x the capture's largest acceleration). The soft reach
    (the plan's ``weight``, :func:`solve_legs`) is due only where a foot does not follow: each plan's weight
    becomes at least ``smoothstep(|delta| / SOFTEN_MOVE) * (1 - s)`` (a plan without weights
    keeps none). Returns new plans. Pure."""
    move = quat.length(delta)
    if move.max() <= 1e-9:
        return plan
    scale = np.minimum(1.0, most / np.maximum(move, 1e-12))
    moved = smoothstep(move / SOFTEN_MOVE)
    out = []
    for lp in plan:
        foot = P[:, [lp.leg.ankle, lp.leg.toe], 1]
        s = smoothstep(((foot - np.percentile(foot, 2, axis=0)).min(axis=1) - low) / (high - low))
        w = 0.0 if lp.weight is None else lp.weight
        carry = ((1.0 - w) * s * scale)[:, None] * delta
        out.append(lp._replace(ankle_target=lp.ankle_target + carry,
                               weight=None if lp.weight is None else np.maximum(lp.weight, moved * (1.0 - s))))
    return out


def lowered_root(motion, drop: np.ndarray, shift: np.ndarray | None = None) -> np.ndarray:
    """The root translation (T, 3) of ``motion`` with its world root lowered by ``drop``
    (T,) and moved on the ground by ``shift`` (T, 3)."""
    moved = shift is not None and np.abs(shift).max() > 1e-9
    if drop.max() <= 1e-6 and not moved:
        return motion.root_translation
    # the root's parent frame: an edit's motion knows it (its local rotations may be unmade)
    q0, p0 = motion._root_parent_frame()
    rp = p0 + quat.mul_vec(q0, motion.root_translation)           # the root's world position
    rp = rp - drop[:, None] * np.array([0.0, 1.0, 0.0])
    if moved:
        rp = rp + shift
    return local_root_position((q0, p0), rp)


def _smooth_swivel(rot, sk, leg, idx, g, ankle_world, sigma: float, stretch=None) -> None:
    """The solved leg's swivel (the knee's turn about the hip-ankle line) low-passed by a
    Gaussian of ``sigma`` frames over each run of solved frames ``idx``, in place on the
    local rotations ``rot``: hip and ankle stay where the IK put them, and the foot keeps its
    world orientation ``ankle_world`` (len(idx), 4). The IK keeps the captured thigh's
    swivel, so a capture's one-frame knee glitch (a CMU walk at 120 fps: 96 m/s^2) comes
    back, and larger where the lowered pelvis bends the leg more (208 m/s^2): the share of
    the filter applied on a frame is what that extra bend adds (``1 - r0 / r`` for the knee's
    distance ``r`` from the hip-ankle line, ``r0`` captured), so a leg bent as captured keeps
    its captured swivel."""
    if len(idx) < 3:
        return
    parent = g.rotations[idx, sk.parents[leg.hip]]
    hip_w = quat.mul(parent, rot[idx, leg.hip])
    knee_w = quat.mul(hip_w, rot[idx, leg.knee])
    hip = g.positions[idx, leg.hip]
    knee = hip + quat.mul_vec(hip_w, np.broadcast_to(bone_offsets(sk, leg.knee, stretch, idx), hip.shape))
    ankle = knee + quat.mul_vec(knee_w, np.broadcast_to(bone_offsets(sk, leg.ankle, stretch, idx), hip.shape))
    a = ankle - hip
    a = a / np.maximum(quat.length(a)[:, None], 1e-12)
    k = knee - hip
    kp = k - quat.dot(k, a)[:, None] * a
    spans = [(lo, hi) for lo, hi in _idx_runs(idx) if hi - lo > 2]

    def lowpass(x):                       # over each run of solved frames
        x = np.array(x)
        for lo, hi in spans:
            x[lo:hi] = gaussian_filter1d(x[lo:hi], sigma, axis=0, mode="nearest", truncate=3.0)
        return x
    # the pelvis's forward, low-passed like the swivel (its own jitter is not added)
    ref = lowpass(quat.mul_vec(parent, np.broadcast_to([0.0, 0.0, 1.0], hip.shape)))
    ref = ref - quat.dot(ref, a)[:, None] * a
    phi = np.arctan2(quat.dot(quat.cross(ref, kp), a), quat.dot(ref, kp))
    # a weighted circular mean: a straight leg's swivel is undefined and weighs nothing
    w = quat.dot(kp, kp)
    m = lowpass(np.stack([w * np.cos(phi), w * np.sin(phi)], axis=1))
    smooth = np.arctan2(m[:, 1], m[:, 0])          # runs too short to filter: their own angle
    # a swivel jitter moves the knee by its distance from the line: only what the solve's
    # extra bend adds to the capture's own is taken out (none where the leg is bent as captured)
    k0, a0 = g.positions[idx, leg.knee] - hip, g.positions[idx, leg.ankle] - hip
    a0 = a0 / np.maximum(quat.length(a0)[:, None], 1e-12)
    r0 = quat.length(k0 - quat.dot(k0, a0)[:, None] * a0)
    share = np.clip(1.0 - r0 / np.maximum(np.sqrt(w), 1e-12), 0.0, 1.0)
    turn = quat.from_axis_angle(a, share * quat.wrap(smooth - phi))
    hip_w = quat.mul(turn, hip_w)
    knee_w = quat.mul(turn, knee_w)
    rot[idx, leg.hip] = quat.normalize(quat.inv_mul(parent, hip_w))
    rot[idx, leg.ankle] = quat.normalize(quat.inv_mul(knee_w, ankle_world))


def _idx_runs(idx):
    """``(lo, hi)`` positions in the sorted frame indices ``idx`` of each run of consecutive frames."""
    cut = np.flatnonzero(np.diff(idx) != 1) + 1
    edges = np.r_[0, cut, len(idx)]
    return list(zip(edges[:-1].tolist(), edges[1:].tolist()))


def solve_legs(motion, plan, lowered: np.ndarray, axes: dict | None = None, edge: int = 0,
               swivel: float = 0.0) -> np.ndarray:
    """Step 3, IK: local rotations with each planned leg solved by analytic two-bone IK on
    every frame its correction reaches or the pelvis is lowered (``lowered`` (T,) bool),
    the ankle on its target with the foot turned by its turn. ``motion`` is the pose with
    the pelvis already lowered; ``axes`` the legs' hinge axes (:func:`hinge_axes`, found
    from ``motion`` when None); each plan's ``weight`` is how much of the IK's soft reach its
    leg gets on each frame (:func:`carry_free_feet` raises it where the pelvis moved and the
    foot does not follow). ``edge`` frames: how far in from the
    ends of each leg's solved frames the result eases from the input pose (0: not at all).
    ``swivel`` frames: the Gaussian each solved leg's swivel is low-passed with where the
    solve bends it more than captured (:func:`_smooth_swivel`; under half a frame: not at
    all). Returns a new array."""
    sk = motion.skeleton
    g = _pose_of(motion, [j for lp in plan for j in (sk.parents[lp.leg.hip], lp.leg.hip, lp.leg.knee, lp.leg.ankle)])
    axes = hinge_axes(motion, [lp.leg for lp in plan]) if axes is None else axes
    rot = motion._rotations_copy()
    jobs, edges = [], []      # edges: the solved frames' edges and their rotations before the IK
    for lp in plan:
        solved = lp.support | lowered
        if edge > 0:
            w = smoothstep(_edge_distance(solved) / float(edge))
            f = np.flatnonzero(solved & (w < 1.0))
            j = [lp.leg.hip, lp.leg.knee, lp.leg.ankle]
            edges.append((f, j, w, rot[f[:, None], j]))
        idx = np.flatnonzero(solved)
        # a foot already on its target, unturned (a free foot riding with the pelvis), keeps
        # its leg as it is: the IK would re-bend a straight leg about the hinge
        off = quat.length(lp.ankle_target[idx] - g.positions[idx, lp.leg.ankle])
        idx = idx[(off > 1e-7) | (np.abs(lp.turn[idx, 3]) < 1.0 - 1e-12)]
        w = lp.weight
        jobs.append((lp.leg, idx, lp.ankle_target[idx], quat.mul(lp.turn[idx], g.rotations[idx, lp.leg.ankle]),
                     None if w is None else w[idx]))
    if len({j[4] is None for j in jobs}) > 1:          # mixed soft weights: one batch each
        for job in jobs:
            _legs_ik(rot, sk, [job], g.rotations, g.positions, axes)
    else:
        _legs_ik(rot, sk, jobs, g.rotations, g.positions, axes)
    if swivel > 0.5:
        for lp, (_, idx, _, ankle_world, _) in zip(plan, jobs):
            _smooth_swivel(rot, sk, lp.leg, idx, g, ankle_world, swivel, motion.stretch)
    # the solved frames' edges ease back to the pose as it was: there the correction is
    # nearly nothing, but the IK's knee (turned about the hinge, an average) can differ
    # from the captured one (a straight leg bent a little backwards about the hinge is
    # bent forwards instead, 5 cm at the knee), and snapped back on the first unsolved
    # frame (640 m/s^2 at 120 fps on a held-out CMU-skeleton walk)
    for f, j, w, q0 in edges:
        if not len(f):
            continue
        step = quat.log(quat.inv_mul(q0, rot[f[:, None], j]))
        rot[f[:, None], j] = quat.mul(q0, quat.exp(w[f, None, None] * step))
    return rot


def _edge_distance(mask: np.ndarray) -> np.ndarray:
    """Frames (T,) from each frame of ``mask`` to the nearest frame outside it (1 on a run's
    first and last frames; a run touching the clip's end counts no edge there); 0 outside."""
    T = len(mask)
    idx = np.arange(T)
    out_l = np.maximum.accumulate(np.where(~mask, idx, -10 ** 9))
    out_r = np.minimum.accumulate(np.where(~mask, idx, 10 ** 9)[::-1])[::-1]
    d = np.minimum(idx - out_l, out_r - idx).astype(float)
    return np.where(mask, d, 0.0)


def floor_lift(plan, P, joints, targets, *, clearance: float, nblend: int, pose=None) -> list:
    """Step 2e, the filter on free feet (run before the IK, once the pelvis has moved):
    cleanup must not make a free foot scuff. Off its plants each heel and toe stays at least
    as high as in the input ``P`` (T, J, 3), up to ``clearance`` above the leg's plant level
    (the lowest of ``targets`` (T, F, 3) at ``joints``). Where the planned correction would put it lower, the ankle target is raised
    by the deficit (dilated, smoothed and faded in from the plant's edge, so it cannot pop).
    The heights are those the IK will give: the ankle on the hip-target line at the distance
    the leg reaches (:func:`motiongraph.ik.reach_distance`, from ``pose`` (T, J, 3): the
    positions the IK starts from, the pelvis moved and bones lengthened; ``P`` when None;
    the plans' soft-reach weights as in :func:`solve_legs`), the toe turned with the foot by the plan's turn, so
    one IK pass solves the eased and the lifted targets alike. Returns the plans with the
    lift in their targets (and the frames it reaches in their support); a plan with nothing
    to lift is returned as it was. Pure."""
    T = len(P)
    Q = P if pose is None else pose
    out = []
    for lp in plan:
        cols = [c for c in range(len(joints)) if joints[c] in (lp.leg.ankle, lp.leg.toe)]
        leg = lp.leg
        # only frames the correction reaches but no plant holds can sink: elsewhere the foot is
        # where the input had it, or planted
        s = np.flatnonzero(lp.support & ~lp.active)
        if not len(s):
            out.append(lp)
            continue
        w = lp.weight
        d = lp.ankle_target[s] - Q[s, leg.hip]
        c = quat.length(d)
        got = reach_distance(c, quat.length(Q[s, leg.ankle] - Q[s, leg.hip]), quat.length(Q[s, leg.knee] - Q[s, leg.hip]),
                             quat.length(Q[s, leg.ankle] - Q[s, leg.knee]), soft_weight=None if w is None else w[s])
        heel = Q[s, leg.hip, 1] + d[:, 1] * (got / np.maximum(c, 1e-12))
        deficit = np.zeros(T)
        for col in cols:
            j = joints[col]
            if not np.isfinite(targets[:, col, 1]).any():
                continue
            y = heel if j == leg.ankle else heel + quat.mul_vec(lp.turn[s], P[s, leg.toe] - P[s, leg.ankle])[:, 1]
            want = np.minimum(P[s, j, 1], np.nanmin(targets[:, col, 1]) + clearance)
            deficit[s] = np.maximum(deficit[s], want - y)
        if deficit.max() <= 1e-4:
            out.append(lp)
            continue
        lift = gaussian_filter1d(maximum_filter1d(deficit, size=nblend // 2 * 2 + 1), sigma=nblend / 4.0,
                                 mode="nearest", truncate=3.0)
        _, _, wl, wr = ease_weights(lp.active, max(1, nblend // 3))
        lift = lift * (1.0 - np.clip(wl + wr, 0.0, 1.0))
        up = lift > 1e-5
        target = np.array(lp.ankle_target)
        target[up, 1] += lift[up]
        out.append(lp._replace(support=lp.support | up, ankle_target=target))
    return out


@dataclass(frozen=True)
class ConstraintSolver:
    """Re-establish position targets of heel/toe joints (per-frame IK on eased targets).

    On constrained frames each foot's offset from where it is (the ankle's displacement,
    and the foot's turn that puts the toe on its target when heel and toe are planted)
    is known exactly; it is eased to zero over ``blend`` seconds into the free frames
    (bridged across gaps shorter than two blends). The pelvis is lowered where a leg
    cannot reach (the drop dilated and smoothed over time). Then every frame where an
    offset or a drop is present is solved with analytic two-bone IK for the ankle at
    ``where it was + eased offset`` (so a free foot keeps its height when the pelvis
    drops) with the foot turned by its eased turn. Frames beyond two ``blend`` from any
    constraint are untouched (one where the pelvis is not lowered), and nothing snaps
    when a constraint switches.

    Parameters
    ----------
    blend : seconds over which corrections ease in and out.
    reach : share of the full leg length the IK may use before the root is lowered
        (never less than the captured pose itself reaches).
    tolerance : metres of reach the pelvis is not lowered for (None: 5 mm; path edits
        :data:`EDIT_TOLERANCE`).
    clearance : metres; off its plants a heel or toe is kept at least as high as in the input
        motion, up to this much above its leg's plant level (None: no such guard).
    max_crouch : metres the pelvis may be lowered at most; where that is not enough the pelvis
        moves on the ground too, up to ``max_shift`` metres (:func:`pelvis_shift`); plants
        still out of reach have thigh and shin lengthened, by at most a ``max_stretch`` share
        (:func:`leg_stretch`; 0: never), and reported in the result's ``stretch``; what is
        still out of reach is missed, and reported in the result's ``reach``.
    crouch_notice : share of the leg's length (hip to ankle, straight) the pelvis may drop
        before the frames are reported in the result's ``crouch`` (the plants are kept, but
        the figure visibly crouches).
    reach_slack : share of the leg a plant may ask beyond the pose's own extension before
        the pelvis is lowered (None: :data:`REACH_SLACK`; path edits :data:`EDIT_REACH_SLACK`:
        there the pelvis, not the knee, takes a lengthened stride).
    smooth : seconds; the Gaussian the ankle corrections are low-passed with
        (:func:`smooth_plans`; 0: plants met exactly, the capture's jitter fought frame by
        frame).
    map_tolerance : metres; the ankle corrections are fitted as coarse-to-fine B-spline
        displacement maps within this of each planted frame's correction, and within
        :data:`MAP_EASE_TOLERANCE` of the eased frames' (:func:`fit_plans`, Lee and Shin 1999;
        :data:`MAP_TOLERANCE`), the foot's turn likewise (:data:`MAP_TURN_TOLERANCE`), before
        the low-pass; None: neither is fitted.
    calm : path edits only (:func:`edit_with_constraints`): where the solved legs accelerate
        faster than ``calm`` times the capture's largest joint acceleration (its pose jumps
        left out, :func:`motiongraph.metrics.jumps`), and faster than the unconstrained edit
        there, those frames are refined locally (:func:`calm_peaks`; the result's ``calmed``
        names them); None: never.

    References
    ----------
    M. Gleicher, "Motion Path Editing", I3D 2001 (constraints moved with the path, then
    re-established); L. Kovar, J. Schreiner, M. Gleicher, "Footskate Cleanup for Motion
    Capture Editing", SCA 2002 (the pelvis moved, the bones stretched as the last resort);
    J. Lee, S. Y. Shin, "A Hierarchical Approach to Interactive Motion Editing for
    Human-like Figures", SIGGRAPH 1999 (the B-spline displacement maps).
    """

    blend: float = 0.25
    reach: float = 0.97
    tolerance: float | None = None
    clearance: float | None = 0.03
    max_crouch: float = 0.2
    max_shift: float = 0.1
    max_stretch: float = 0.03
    crouch_notice: float = 0.1
    smooth: float = SMOOTH_S
    reach_slack: float | None = None
    map_tolerance: float | None = MAP_TOLERANCE
    calm: float | None = CALM

    def __post_init__(self):
        for name, top in (("max_crouch", np.inf), ("max_shift", np.inf), ("max_stretch", STRETCH_LIMIT),
                          ("blend", np.inf), ("tolerance", np.inf), ("crouch_notice", np.inf), ("reach", 1.0),
                          ("clearance", np.inf), ("smooth", 1.0), ("reach_slack", 1.0), ("map_tolerance", 1.0)):
            v = getattr(self, name)
            if v is None and name in ("tolerance", "clearance", "reach_slack", "map_tolerance"):
                continue
            if not (is_real(v) and 0.0 <= v <= top):
                raise MotionGraphError(f"ConstraintSolver: {name}: expected a finite value from 0 to {top:g}, "
                                       f"got {v!r}")
        if self.map_tolerance is not None and self.map_tolerance <= 0.0:
            raise MotionGraphError(f"ConstraintSolver: map_tolerance: expected metres above 0 (None: no B-spline "
                                   f"map), got {self.map_tolerance!r}")
        if self.calm is not None and not (is_real(self.calm) and self.calm >= 1.0):
            raise MotionGraphError(f"ConstraintSolver: calm: expected a multiple of the capture's largest acceleration "
                                   f"of at least 1 (None: never refine), got {self.calm!r}")

    def solve(self, motion, *, joints, targets, legs=None, hinge: dict | None = None,
              edit: bool = False) -> SolveResult:
        """Re-establish ``targets`` (T, F, 3: world positions in metres, NaN where the joint
        is free) of ``joints`` (F,: ankles and toes of the skeleton's legs) on ``motion``;
        ``legs`` (default the skeleton's), ``hinge`` the legs' knee hinge axes
        (:func:`hinge_axes`; found from ``motion`` when None). ``edit``: the defaults of a
        path edit's solve for ``tolerance`` and ``reach_slack`` where they are None."""
        tolerance = self.tolerance if self.tolerance is not None else (EDIT_TOLERANCE if edit else 0.005)
        slack = self.reach_slack if self.reach_slack is not None else (EDIT_REACH_SLACK if edit else REACH_SLACK)
        with one_thread():            # its many small solves: see motiongraph.blas
            return _solve(motion, joints=joints, targets=targets, legs=legs, hinge=hinge, blend=self.blend,
                          reach=self.reach, tolerance=tolerance, clearance=self.clearance,
                          max_crouch=self.max_crouch, max_shift=self.max_shift, max_stretch=self.max_stretch,
                          crouch_notice=self.crouch_notice, smooth=self.smooth, reach_slack=slack,
                          map_tolerance=self.map_tolerance)


def _solve(motion, *, joints, targets, legs, hinge, blend, reach, tolerance, clearance, max_crouch, max_shift,
           max_stretch, crouch_notice, smooth, reach_slack, map_tolerance) -> SolveResult:
    """:meth:`ConstraintSolver.solve` with its parameters, checked there."""
    joints = np.asarray(joints, dtype=int)
    targets = np.asarray(targets, dtype=float)
    T = motion.num_frames
    if np.isinf(targets).any():
        raise MotionGraphError("targets: infinite values (NaN marks a free joint; a target is a position in metres)")
    if targets.shape != (T, len(joints), 3):
        raise MotionGraphError(f"targets: expected ({T}, {len(joints)}, 3), got {targets.shape}")
    sk = motion.skeleton
    legs = sk.legs if legs is None else legs
    has = np.all(np.isfinite(targets), axis=-1)
    if not has.any():
        return SolveResult(motion, 0.0, np.full(has.shape, np.nan))
    nblend = max(1, int(round(blend * motion.fps)))
    given = targets
    targets = rigid_foot_targets(motion.positions, legs, joints, targets)                  # 0. a rigid foot
    plan = leg_plans(motion.positions, legs, joints, targets, nblend)                      # 1. targets, easing
    if map_tolerance is not None:                                                        # 1b. B-spline map
        plan = fit_plans(plan, motion.positions, map_tolerance, nblend)
    plan = smooth_plans(plan, motion.positions, smooth * motion.fps)                      # 1c. low-passed
    pd = pelvis_drop(plan, sk, motion.positions, reach=reach, tolerance=tolerance,        # 2. pelvis
                     max_crouch=max_crouch, nblend=nblend, slack=reach_slack)
    shift = pelvis_shift(plan, sk, motion.positions, pd.drop, reach=reach, max_shift=max_shift, nblend=nblend,
                         tolerance=tolerance, slack=reach_slack)                         # 2b. sideways
    ls = leg_stretch(plan, sk, motion.positions, pd.drop, shift, max_stretch=max_stretch, nblend=nblend,
                     tolerance=tolerance)                                                # 2c. stretch
    root_tr = lowered_root(motion, pd.drop, shift)
    delta = np.array(shift)          # the pelvis's move, world (T, 3)
    delta[:, 1] -= pd.drop
    # unmoved, the input itself (and its forward kinematics, often cached) is the pose to solve
    dropped = motion if root_tr is motion.root_translation else motion._derive(root_translation=root_tr)
    if dropped is not motion:        # the whole body moved by the drop and shift: no new FK
        dropped._know_pose(translated_positions(sk, motion.positions, delta),    # the rotations: motion's
                           lambda: motion.fk().rotations, motion.world_rotations, motion._root_parent_frame())
    moved = (pd.drop > MOVE_EPS) | (np.abs(shift).max(axis=1) > 1e-9)
    if ls.stretch is not None:       # lengthened legs: their subtrees on those frames
        st = ls.stretch if motion.stretch is None else motion.stretch * ls.stretch
        longer = np.any(ls.stretch != 1.0, axis=1)
        base = dropped.fk()
        dropped = _set_pose(dropped._derive(stretch=st), fk_update(
            sk, dropped.rotations, base, [lp.leg.knee for lp in plan], longer, stretch=st))
        moved |= longer
    plan = carry_free_feet(plan, motion.positions, delta)                             # 2d. free feet
    if clearance is not None:                                                            # 2e. off the floor
        plan = floor_lift(plan, motion.positions, joints, targets, clearance=clearance, nblend=nblend,
                          pose=dropped.positions)
    axes = hinge_axes(motion, [lp.leg for lp in plan]) if hinge is None else hinge
    rot = solve_legs(dropped, plan, moved, axes, edge=max(1, nblend // 2),                 # 3. IK
                     swivel=smooth * motion.fps)
    hips = [lp.leg.hip for lp in plan]                   # only the legs' subtrees change below
    solved = moved.copy()                                # the frames solve_legs touches
    for lp in plan:
        solved |= lp.support
    out = dropped._derive(rotations=rot)._know_pose(*fk_update_deferred(
        sk, rot, _pose_of(dropped), hips, solved, stretch=dropped.stretch)) if hips else dropped
    max_error, err = target_errors(out, joints, given)      # against the targets asked for
    reach_ = Reach(np.zeros(0, dtype=int), 0.0, float(max_crouch), 0.0)
    if len(pd.too_deep):
        e = err[pd.too_deep]
        reach_ = Reach(pd.too_deep, pd.needed, float(max_crouch), float(np.nanmax(e)) if np.isfinite(e).any() else 0.0)
    leg = max((np.linalg.norm(sk.offsets[lp.leg.knee]) + np.linalg.norm(sk.offsets[lp.leg.ankle]) for lp in plan),
              default=0.0)
    deep = np.flatnonzero(pd.drop > crouch_notice * leg)
    crouch = Crouch(deep, float(pd.drop.max()), float(crouch_notice * leg))
    stretch = Stretch(np.zeros(0, dtype=int), 0.0, float(max_stretch))
    if ls.stretch is not None:
        stretch = Stretch(np.flatnonzero(np.any(ls.stretch > 1.0 + 1e-4, axis=1)), ls.amount, float(max_stretch),
                          ls.beyond)
    return SolveResult(out, max_error, err, reach_, crouch, stretch)


#: the most of its length a leg is asked to reach before the pelvis is lowered: the soft
#: zone of the IK (:func:`motiongraph.ik.two_bone`) starts about here, so targets the
#: pelvis leaves further out would be reached short, and a knee swept into the last
#: millimetres of its reach snaps
FULL_REACH = 0.99
#: metres the pelvis moves (dropped or shifted) before a free leg gets the full soft reach
SOFTEN_MOVE = 0.01
#: metres of pelvis drop under which a frame's legs are not solved for it: the drop's smoothed
#: tail runs on for frames at fractions of a millimetre, and a free leg solved there, nearly
#: straight, was held at the IK's soft extension where the capture's straightened and bent
#: back (a held-out depressed walk at 120 fps, x1.2: 2.01x the capture's largest
#: acceleration; 1.26x with the tail left alone)
MOVE_EPS = 1e-4
#: the most ``max_stretch`` may ask: a quarter of a bone (a few percent already reads as
#: long legs; the solver stretches only past every other limit)
STRETCH_LIMIT = 0.25
#: metres of slope an ease of the ankle's correction keeps however small its value: a toe
#: landing at half a metre a second (walking backwards, 120 fps) stopped dead with 0.05
_SLOPE_SLACK = 0.1
#: radians of slope the foot's turn keeps where it eases: when the heel lets go the flat
#: foot's turn is undoing the heel's rise at the captured rate, and cut to 0.05 the heel
#: left the floor at once at 0.3 m/s (walks at 120 fps up to 1.4x the capture's largest
#: acceleration, 0.9-1.0x kept); when a rolling toe lets go the roll is still growing (a
#: giant walk lengthened by a fifth: 1.24x with 0.05, 1.13x with 0.3; 0.5 was better on some
#: walks and worse on an elderly turn's straightened edit)
_TURN_SLOPE_SLACK = 0.3


def _set_pose(motion, pose):
    """``motion`` (made here, its cache empty) with its world pose known: ``pose``."""
    for a in pose:
        a.setflags(write=False)
    memo(motion)["fk"] = pose
    return motion


class _WorldRotations:
    """A motion's world rotations as read by the solver, ``G[frames, joint]`` for a few
    joints (a leg's, its hip's parent), each joint's column made once when first read
    (:meth:`Motion.world_rotations`: of an edit's motion without turning the whole pose);
    ``np.array(G)`` is the whole (T, J, 4) array."""

    def __init__(self, motion, joints=()):
        self._motion, self._columns = motion, {}
        joints = sorted({int(j) for j in joints if j >= 0})
        if joints:                      # those known to be read, made in one call
            cols = motion.world_rotations(joints)
            self._columns = {j: cols[:, n] for n, j in enumerate(joints)}

    def __getitem__(self, key):
        frames, joint = key
        j = int(joint)
        if j not in self._columns:
            self._columns[j] = self._motion.world_rotations([j])[:, 0]
        return self._columns[j][frames]

    def __array__(self, dtype=None, copy=None):
        r = self._motion.fk().rotations                 # read-only: a copy unless asked not to
        return np.array(r, dtype=dtype, copy=copy is not False)


class _Pose(NamedTuple):
    """:class:`~motiongraph.kinematics.GlobalPose` as the solver reads it: world rotations
    by joint (:class:`_WorldRotations`), positions (T, J, 3)."""

    rotations: _WorldRotations
    positions: np.ndarray


def _pose_of(motion, joints=()) -> _Pose:
    """The solver's view of ``motion``'s pose, the world rotations of ``joints`` made at once."""
    return _Pose(_WorldRotations(motion, joints), motion.positions)


def _reach_limit(sk, leg, P, reach, slack: float = REACH_SLACK):
    """How far (m) each frame's hip may reach: ``reach`` of the leg, or as far as the
    captured pose itself reaches (plus ``slack`` of the leg), but never past
    :data:`FULL_REACH` of the leg."""
    a = np.linalg.norm(sk.offsets[leg.knee])
    b = np.linalg.norm(sk.offsets[leg.ankle])
    own = quat.length(P[:, leg.ankle] - P[:, leg.hip])
    return np.minimum(np.maximum(reach * (a + b), own + slack * (a + b)), (a + b) * FULL_REACH)




def cleanup(motion, footplants: Footplants | None = None, *, solver: ConstraintSolver | None = None) -> SolveResult:
    """Footskate cleanup: every detected (or given) plant held at its mean position, by
    ``solver`` (default :class:`ConstraintSolver`'s parameters)."""
    fp = detect_footplants(motion) if footplants is None else footplants
    solver = _expect_solver(solver)
    return solver.solve(motion, joints=fp.joints, targets=plant_targets(motion, fp))


def _expect_solver(solver) -> "ConstraintSolver":
    if solver is None:
        return ConstraintSolver()
    if not isinstance(solver, ConstraintSolver):
        raise MotionGraphError(f"solver: expected a motiongraph.solve.ConstraintSolver, got {type(solver).__name__}")
    return solver


def edit_with_constraints(factored, new_path, *, timing: str = "arclength", offset: float = 0.0,
                          instant: str = "middle", footplants: Footplants | None = None,
                          legs=None, solver: ConstraintSolver | None = None) -> SolveResult:
    """A path edit with footplants kept: each plant of the original is moved by the edit
    transform of one instant (``begin``/``middle``/``end``) and re-established by ``solver``
    (default :class:`ConstraintSolver`'s parameters; a path edit's ``reach_slack`` and
    ``tolerance`` where it leaves them None: the pelvis, not the knee, takes a lengthened
    stride), its fast frames calmed as its ``calm`` says."""
    from .constraints import plant_anchors
    from .edit import check_edit, edit_transform, transformed_motion
    check_edit(factored, new_path)
    solver = _expect_solver(solver)
    cache = memo(factored)
    if footplants is None:
        if "footplants" not in cache:
            cache["footplants"] = detect_footplants(factored.motion)
        footplants = cache["footplants"]
    key = ("anchors", id(footplants))
    if key not in cache:
        cache[key] = (footplants, plant_anchors(factored.motion, footplants))  # keep fp alive
    anchors = cache[key][1]
    fp = footplants
    tr = edit_transform(factored, new_path, timing=timing, offset=offset)
    edited = transformed_motion(factored, tr)
    targets = edit_targets(factored.motion, fp, tr, instant=instant, anchors=anchors)
    if legs is None and "legs" not in cache:
        cache["legs"] = factored.motion.skeleton.legs
    use = legs or cache["legs"]
    hkey = ("hinge", tuple(leg.hip for leg in use.values()))
    if hkey not in cache:             # from the legs' local rotations: the same for every edit
        cache[hkey] = hinge_axes(factored.motion, use.values())
    out = solver.solve(edited, joints=fp.joints, targets=targets, legs=use, hinge=cache[hkey], edit=True)
    calm = solver.calm
    if calm is None:
        return out
    if "largest_accel" not in cache:
        from .metrics import jumps, smooth_pops
        jumped = jumps(factored.motion)
        cache["largest_accel"] = (smooth_pops(factored.motion, jumped).max, jumped)
    largest, jumped = cache["largest_accel"]
    if largest <= 0 or out.motion is edited:           # nothing was solved: nothing to calm
        return out
    calmed, where = calm_peaks(out, joints=fp.joints, targets=targets, reference=edited,
                               limit=calm * largest, skip=jumped)
    return calmed._replace(calmed=where.frames) if len(where.frames) else calmed


def constrained_edit_benchmark(factored, targets, rate):
    """Rows and JSON figures for ``benchmarks/path_edit.py``: constrained edits per second
    (every detected footplant enforced exactly), and the paper's sparse alternative."""
    fp = detect_footplants(factored.motion)
    errors = []

    def ours(i):
        r = edit_with_constraints(factored, targets[i % len(targets)], footplants=fp)
        errors.append(r.max_error)
        return r.motion.positions

    ours_rate = rate(ours)
    scalar = int(fp.contacts.sum()) * 3
    return {"rows": [(f"constrained edit, {scalar} scalar constraints (ours)", ours_rate)],
            "json": {"constrained_edits_per_s": round(ours_rate, 1), "scalar_constraints": scalar,
                     "max_constraint_error_mm": round(1000 * max(errors), 3)}}
