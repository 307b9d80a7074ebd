"""Gait-cycle families: continuous turning rates from captured walks and turns.

A library holds straight walks and about 90-degree turns; a curve needs every turning rate
in between, continuously. Following registration curves (Kovar and Gleicher, SCA 2003) and
parametric motion graphs (Heck and Gleicher, I3D 2007), the walking clips of one style are
cut into gait cycles, registered to a common phase, and blended at equal phase:

1. **Cycles.** A cycle runs from one left-foot plant onset to the next, with exactly one
   right-foot onset between (footplants from :mod:`motiongraph.constraints`). Cycles far
   from the family's typical duration or length (stumbles, starts, stops) are left out.
2. **Registration.** Time is warped (monotone, C1: PCHIP) through the cycle's contact events,
   left plant onset (phase 0), left heel lift-off, right onset, right heel lift-off and the
   next left onset (phase 1), the inner events at the family's median phases, so the
   takes' strikes and lift-offs coincide (playback follows the blended warp, so each take
   keeps its own timing and a captured cycle plays at its captured speed). Each cycle is
   sampled at ``P`` equal phase steps
   per cycle, and beyond its ends into the captured frames around it (``margin`` cycles
   each side), so a cycle can be played a little past its end and entered a little before
   its start. The root is factored as in Gleicher 2001 (equation 1): the fitted path's
   heading ``psi`` (a rotation about Y) and, in that moving frame, the root's ground
   displacement, its height and its rotation; joint rotations stay local.
3. **Blending.** A walk is a sequence of *slots*, one step (half a cycle, split at the
   right onset) each, alternating first and second halves, with weights over cycles (two,
   bracketing a wanted turning rate, or one captured cycle). Around each slot
   boundary the weights cross over smoothly during ``ramp`` cycles each side; meanwhile the
   outgoing cycles play on past their end and the incoming ones start before their start,
   each along its own captured frames, so the pose never jumps and a chain of captured
   successors plays back exactly. Joint rotations are blended at equal phase (normalised
   weighted quaternion sums, signs aligned); the root's heading change and frame-relative
   displacement are blended over the slot's own cycles and integrated, so the path turns
   exactly as the slot's weights say. Durations are blended too, so speed follows.

Everything is batched over frames; :meth:`GaitFamily.render` has no Python loop over
frames. Shapes: ``C`` cycles, ``P`` phase steps per cycle, ``E`` extra steps each side
(``S = P + 2E + 1`` samples), ``J`` joints, 4 constrained joints (left ankle, left toe,
right ankle, right toe).

References: L. Kovar and M. Gleicher, *Flexible automatic motion blending with registration
curves*, SCA 2003; R. Heck and M. Gleicher, *Parametric motion graphs*, I3D 2007;
M. Gleicher, *Motion path editing*, I3D 2001.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from scipy.interpolate import PchipInterpolator

from . import quat
from .constraints import drop_short_plants, runs
from .errors import MotionGraphError
from .kinematics import local_from_world_root, root_world
from .path import fit_path
from .util import smoothstep

__all__ = ["GaitFamily", "Rendered", "family_from_clips", "WALKING_CATEGORIES"]

WALKING_CATEGORIES = ("walk", "turn-left", "turn-right")

#: frames whose poses :meth:`GaitFamily.render` blends at a time (about 25 MB of temporaries)
RENDER_ROWS = 1024


def _rot2(theta, v):
    """2D vectors (..., 2) as (x, z) rotated by ``theta`` about +Y (heading + theta)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([c * v[..., 0] + s * v[..., 1], -s * v[..., 0] + c * v[..., 1]], axis=-1)


class Rendered(NamedTuple):
    """A rendered gait walk: the motion, contacts (T, 4) (each frame's dominant cycle's, runs
    shorter than a detected plant dropped: :func:`motiongraph.constraints.drop_short_plants`),
    per frame the slot and phase, the dominant cycle, and whether the frame is one captured
    cycle (weight >= 0.99)."""

    motion: object
    contacts: np.ndarray
    slot: np.ndarray
    phase: np.ndarray
    cycle: np.ndarray
    single: np.ndarray


@dataclass(frozen=True, eq=False)
class GaitFamily:
    """Registered gait cycles of one skeleton, fps and style (see the module docstring).

    Arrays over ``S = P + 2E + 1`` phase samples from ``-E/P`` to ``1 + E/P``:
    ``rotations`` (C, S, J, 4) local joint rotations with the root's entry replaced by its
    rotation relative to the path heading; ``height`` (C, S) root height (m); ``contacts``
    (C, S, 4); over the ``S - 1`` intervals: ``step`` (C, S-1, 2) root ground displacement
    in the path frame (m) and ``turn`` (C, S-1) change of path heading (rad). Per cycle:
    ``duration`` (s), source ``clip`` and frames ``start``/``stop``, and ``successor``, the
    cycle that follows in the same take (-1 if none); ``time`` (C, S), the source time (s,
    from the cycle's start) of each phase sample: the registration's time warp, which
    playback follows, so a captured cycle plays at its captured speed. ``split_step`` is the
    phase sample of the right-foot onset, where a cycle's second half (step) begins.
    """

    skeleton: object
    fps: float
    units: object
    style: str
    steps_per_cycle: int
    margin_steps: int
    split_step: int
    rotations: np.ndarray
    height: np.ndarray
    step: np.ndarray
    turn: np.ndarray
    contacts: np.ndarray
    time: np.ndarray
    clip: np.ndarray
    start: np.ndarray
    stop: np.ndarray
    successor: np.ndarray
    ramp: float = 0.2

    def __post_init__(self):
        P = self.steps_per_cycle
        if not 0 < self.split_step < P:
            raise MotionGraphError(f"split_step must lie in 1..{P - 1}, got {self.split_step}")
        half = min(self.split_step, P - self.split_step) / P
        if not 0.0 < self.ramp <= min(self.margin_steps / P, half / 2):
            raise MotionGraphError(f"ramp must lie in (0, {min(self.margin_steps / P, half / 2):.3f}] cycles "
                                   f"(the sampled margin and half a step), got {self.ramp}")

    @property
    def num_cycles(self) -> int:
        return len(self.time)

    @property
    def duration(self) -> np.ndarray:
        """Seconds of each cycle, as captured."""
        P, E = self.steps_per_cycle, self.margin_steps
        return self.time[:, E + P] - self.time[:, E]

    @property
    def split(self) -> float:
        """Canonical phase of the right-foot onset: cycles are played a step (half) at a time."""
        return self.split_step / self.steps_per_cycle

    def _half_range(self, half: int):
        P, E, k = self.steps_per_cycle, self.margin_steps, self.split_step
        return (E, E + k) if half == 0 else (E + k, E + P)

    def half_length(self, half: int) -> np.ndarray:
        """Path length (m) of each cycle's first (0) or second (1) step, without the root's
        sway: the chord, corrected for the turn (an arc of angle a exceeds its chord by
        about a^2/24)."""
        a, b = self._half_range(half)
        turn = self.turn[:, a:b].sum(axis=1)
        chord = np.linalg.norm(self.step[:, a:b].sum(axis=1), axis=-1)
        return chord * (1.0 + turn ** 2 / 24.0)

    def half_rate(self, half: int) -> np.ndarray:
        """Turning (rad/m, left positive) of each cycle's first (0) or second (1) step."""
        a, b = self._half_range(half)
        return self.turn[:, a:b].sum(axis=1) / np.maximum(self.half_length(half), 1e-9)

    @property
    def step_rates(self) -> np.ndarray:
        """Turning (rad/m) of every step the family holds: first steps, then second steps."""
        return np.r_[self.half_rate(0), self.half_rate(1)]

    @property
    def length(self) -> np.ndarray:
        """Path length (m) of each cycle."""
        return self.half_length(0) + self.half_length(1)

    @property
    def rate(self) -> np.ndarray:
        """Turning of each cycle (rad/m, left positive)."""
        P, E = self.steps_per_cycle, self.margin_steps
        return self.turn[:, E:E + P].sum(axis=1) / np.maximum(self.length, 1e-9)

    def relative_track(self, samples: int, half: int) -> np.ndarray:
        """Each cycle's path point and heading relative to the start of its first (0) or
        second (1) step, at ``samples`` equal phase steps through it (the last at its end):
        (C, samples, 3) as ``(x, z, psi)``."""
        a, b = self._half_range(half)
        turn, step = self.turn[:, a:b], self.step[:, a:b]
        psi = np.cumsum(turn, axis=1)
        xy = np.cumsum(_rot2(psi - 0.5 * turn, step), axis=1)
        idx = np.round(np.linspace(0, b - a, samples + 1)[1:]).astype(int) - 1
        return np.concatenate([xy[:, idx], psi[:, idx, None]], axis=-1)

    # -- per-frame mixing -------------------------------------------------------------
    def _slots(self, cycles, weights, first: int = 0):
        """Per slot (one step each, alternating first and second halves; slot 0 is the
        walk's slot ``first``): the blended time warp ``Tb`` (N, S) (seconds at each phase
        sample), the sample indices where the slot's step begins and ends, and its duration."""
        N = len(cycles)
        P, E, k = self.steps_per_cycle, self.margin_steps, self.split_step
        Tb = np.einsum("nk,nks->ns", weights, self.time[cycles])
        h = (np.arange(N) + first) % 2
        lo = np.where(h == 0, E, E + k)
        hi = np.where(h == 0, E + k, E + P)
        rows = np.arange(N)
        return Tb, lo, hi, Tb[rows, hi] - Tb[rows, lo]

    def _phase_at(self, Tb, rows, x):
        """Phase of slot ``rows`` (nf,) whose blended warp ``Tb`` reaches time ``x`` (nf,):
        the inverse of the monotone warp, linear between phase samples (clipped to the
        sampled margin)."""
        vals = Tb[rows]                                                    # (nf, S)
        S = vals.shape[1]
        j = np.clip(np.sum(vals <= x[:, None], axis=1) - 1, 0, S - 2)
        r = np.arange(len(rows))
        a, b = vals[r, j], vals[r, j + 1]
        fr = np.clip((x - a) / np.maximum(b - a, 1e-12), 0.0, 1.0)
        return (j + fr - self.margin_steps) / self.steps_per_cycle

    def _mix(self, cycles: np.ndarray, weights: np.ndarray, t: np.ndarray, first: int = 0):
        """For frame times ``t`` (s from the first slot's start): slot ``n`` and its cycle
        phase ``phi``, the mixed cycles ``idx`` (nf, 2K), their phases ``uu`` (nf, 2K; a
        neighbour slot's cycles play on past, or start before, their own step) and their
        weights ``w`` (nf, 2K); and ``path``, what :meth:`_increments` integrates. Time follows
        each slot's blended warp, so speed is the blend of captured speeds."""
        N, K = cycles.shape
        Tb, lo, hi, D = self._slots(cycles, weights, first)
        T0 = np.r_[0.0, np.cumsum(D)]
        n = np.clip(np.searchsorted(T0, t, side="right") - 1, 0, N - 1)
        since = np.clip(t - T0[n], 0.0, D[n])           # time since the slot began
        until = D[n] - since                           # time to its end
        Pn, En = self.steps_per_cycle, self.margin_steps
        r = self.ramp * (Tb[n, En + Pn] - Tb[n, En])    # ramp half-width in seconds
        use_prev = (since < r) & (n > 0)
        use_next = (until < r) & (n < N - 1) & ~use_prev
        own = np.where(use_prev, 0.5 + 0.5 * smoothstep(since / r),
                       np.where(use_next, 0.5 + 0.5 * smoothstep(until / r), 1.0))
        other = np.where(use_prev, n - 1, np.where(use_next, n + 1, n))
        # times on each slot's own warp: the own slot from its step's start, the previous
        # one on past its end, the next one before its start
        x_own = Tb[n, lo[n]] + since
        x_oth = np.where(use_prev, Tb[other, hi[other]] + since,
                         np.where(use_next, Tb[other, lo[other]] - until, x_own))
        dt = 1.0 / self.fps
        phi = self._phase_at(Tb, n, x_own)
        phi_o = self._phase_at(Tb, other, x_oth)
        idx = np.concatenate([cycles[n], cycles[other]], axis=1)
        uu = np.concatenate([np.repeat(phi[:, None], K, 1), np.repeat(phi_o[:, None], K, 1)], axis=1)
        w = np.concatenate([weights[n] * own[:, None], weights[other] * (1.0 - own)[:, None]], axis=1)
        # the path since the previous frame: each slot walks its own step, start to end (the
        # planner's tables), so a frame whose interval began in the previous slot takes that
        # slot's last stretch of step and its own first (on the own slot's warp alone, the
        # stretch before its step's start came from the margin of the slot's own cycles: the
        # walk fell 0.8 mm a step behind the tables' lengths, 0.3 m in 200 m)
        tail = (since < dt) & (n > 0)
        prev = np.maximum(n - 1, 0)
        start = self._phase_at(Tb, n, np.maximum(x_own - dt, Tb[n, lo[n]]))
        end_prev = (hi[prev] - En) / Pn
        start_prev = np.where(tail, self._phase_at(Tb, prev, Tb[prev, hi[prev]] - (dt - since)), end_prev)
        path = (np.concatenate([cycles[n], cycles[prev]], axis=1),
                np.concatenate([np.repeat(phi[:, None], K, 1), np.repeat(end_prev[:, None], K, 1)], axis=1),
                np.concatenate([np.repeat(start[:, None], K, 1), np.repeat(start_prev[:, None], K, 1)], axis=1),
                np.concatenate([weights[n], weights[prev] * tail[:, None]], axis=1))
        return n, phi, idx, uu, w, path

    def _pos(self, uu: np.ndarray):
        """Sample index and fraction of phases ``uu`` (clipped to the sampled margin)."""
        P, E = self.steps_per_cycle, self.margin_steps
        x = np.clip(uu * P + E, 0.0, P + 2 * E)
        p0 = np.minimum(np.floor(x).astype(int), P + 2 * E - 1)
        return p0, x - p0

    def _tables(self, rows: np.ndarray):
        """Cumulative phase tables of heading change and ground step of cycles ``rows``
        (only those a call looks up, not the whole family)."""
        turn, step = self.turn[rows], self.step[rows]
        return (np.concatenate([np.zeros((len(rows), 1)), np.cumsum(turn, axis=1)], axis=1),
                np.concatenate([np.zeros((len(rows), 1, 2)), np.cumsum(step, axis=1)], axis=1))

    def _lerp(self, table, idx, uu):
        p0, fr = self._pos(uu)
        fr = fr.reshape(fr.shape + (1,) * (table.ndim - 2))
        return (1 - fr) * table[idx, p0] + fr * table[idx, p0 + 1]

    def _increments(self, path):
        """Per frame the change of path heading (rad) and the root's ground step in the path
        frame (m) since the previous frame, from the cumulative phase tables: ``path`` from
        :meth:`_mix`, entries (cycle, phase at the frame, phase at the previous frame or its
        step's start, weight). The path follows the slots' own cycles only, with their slot
        weights, so it turns exactly as the planner chose; poses still cross-fade."""
        idx, u1, u0, w = path
        rows, idx = np.unique(idx, return_inverse=True)
        idx = idx.reshape(u1.shape)
        ct, cs = self._tables(rows)
        turn = np.sum(w * (self._lerp(ct, idx, u1) - self._lerp(ct, idx, u0)), axis=1)
        step = np.sum(w[..., None] * (self._lerp(cs, idx, u1) - self._lerp(cs, idx, u0)), axis=1)
        return turn, step

    def num_frames(self, cycles, weights) -> int:
        """Frames :meth:`render` makes of these slots."""
        return int(np.floor(np.sum(self._slots(np.asarray(cycles, int), np.asarray(weights, float))[3])
                            * self.fps)) + 1

    def advance(self, cycles, weights, slot: int, state, *, first: int = 0, t0: float = 0.0):
        """Integrate the frames of slot ``slot`` exactly as :meth:`render` does, from
        ``state = (frame, x, z, psi)`` (the first frame not yet integrated, and the root's
        path frame after the frame before it); returns the state at the next slot's first
        frame. ``cycles``/``weights`` may be a window of the walk's slots that holds the
        slots around ``slot`` (weights ramp across boundaries): its slot 0 is the walk's slot
        ``first`` and starts at ``t0`` seconds, so the cost does not grow with the walk."""
        f0, x, z, psi = state
        cycles, weights = np.asarray(cycles, int), np.asarray(weights, float)
        D = self._slots(cycles, weights, first)[3]
        f1 = int(np.floor((t0 + float(np.sum(D[:slot + 1]))) * self.fps - 1e-9)) + 1
        if f1 <= f0:
            return state
        t = np.arange(f0, f1) / self.fps - t0
        turn, step = self._increments(self._mix(cycles, weights, t, first)[5])
        if f0 == 0:
            turn[0], step[0] = 0.0, 0.0
        ps = psi + np.cumsum(turn)
        g = np.sum(_rot2(ps - 0.5 * turn, step), axis=0)
        return (f1, x + float(g[0]), z + float(g[1]), float(ps[-1]))

    def slot_durations(self, cycles, weights, first: int = 0) -> np.ndarray:
        """Seconds of each slot (step) of these cycles and weights."""
        return self._slots(np.asarray(cycles, int), np.asarray(weights, float), first)[3]

    def _blend_poses(self, idx, p0, fr, w) -> np.ndarray:
        """Rotations (n, J, 4) of n frames, each the weighted blend of its entries' poses
        (``idx``, ``p0``, ``fr``, ``w`` (n, 2K): cycle, frame, fraction to the next frame,
        weight), every quaternion kept in the first entry's hemisphere."""
        qa = self.rotations[idx, p0]                                       # (n, 2K, J, 4)
        qb = self.rotations[idx, p0 + 1]
        qb = np.where(np.sum(qa * qb, axis=-1, keepdims=True) < 0, -qb, qb)
        q = (1 - fr)[..., None, None] * qa + fr[..., None, None] * qb
        q = np.where(np.sum(q * q[:, :1], axis=-1, keepdims=True) < 0, -q, q)
        return quat.normalize(np.sum(w[..., None, None] * q, axis=1))

    def render(self, cycles: np.ndarray, weights: np.ndarray, *, start=(0.0, 0.0), heading: float = 0.0,
               name: str = "gait") -> Rendered:
        """The motion of a sequence of slots, one step each, alternating first and second
        halves of cycles from a first half: ``cycles``/``weights`` (N, K) cycle indices and
        weights per slot (rows sum to 1), the first slot's path frame at ground point
        ``start`` facing ``heading`` (radians, 0 = +Z, positive to the left)."""
        cycles = np.asarray(cycles, dtype=int)
        weights = np.asarray(weights, dtype=float)
        if cycles.ndim != 2 or cycles.shape != weights.shape or len(cycles) == 0:
            raise MotionGraphError(f"render: cycles and weights must be equal (N, K) arrays, got "
                                   f"{cycles.shape} and {weights.shape}")
        if cycles.min() < 0 or cycles.max() >= self.num_cycles:
            raise MotionGraphError(f"render: cycle indices must lie in 0..{self.num_cycles - 1}, got "
                                   f"{cycles.min()}..{cycles.max()}")
        if not np.all(np.isfinite(weights)) or np.any(weights < 0) or \
                not np.allclose(weights.sum(axis=1), 1.0, atol=1e-6):
            raise MotionGraphError("render: weights must be non-negative and sum to 1 per slot")
        nf = self.num_frames(cycles, weights)
        t = np.arange(nf) / self.fps
        n, phi, idx, uu, w, path = self._mix(cycles, weights, t)
        turn, step = self._increments(path)
        turn[0], step[0] = 0.0, 0.0
        psi = heading + np.cumsum(turn)
        ground = np.asarray(start, float)[None, :] + np.cumsum(_rot2(psi - 0.5 * turn, step), axis=0)
        # poses at each entry's phase, blended across entries
        p0, fr = self._pos(uu)                                             # (nf, 2K)
        height = np.sum(w * ((1 - fr) * self.height[idx, p0] + fr * self.height[idx, p0 + 1]), axis=1)
        # a few (rows, 2K, J, 4) temporaries a block of frames at a time (per frame, so the
        # same numbers as all at once): whole, a 3 km walk held 1.2 GB of them at once
        rot = np.empty((nf,) + self.rotations.shape[2:])
        for a in range(0, nf, RENDER_ROWS):
            s = slice(a, a + RENDER_ROWS)
            rot[s] = self._blend_poses(idx[s], p0[s], fr[s], w[s])
        sk = self.skeleton
        root_q = quat.yaw_mul(psi, rot[:, sk.root])
        root_p = np.stack([ground[:, 0], height, ground[:, 1]], axis=-1)
        lq, lp = local_from_world_root(sk, rot[0], root_q, root_p)
        rot[:, sk.root] = lq
        from .motion import Motion
        motion = Motion(skeleton=sk, rotations=quat.normalize(rot), root_translation=lp, fps=self.fps,
                        units=self.units, name=name)
        dom = np.argmax(w, axis=1)
        rows = np.arange(nf)
        cdom = idx[rows, dom]
        pd, fd = p0[rows, dom], fr[rows, dom]
        # where dominance passes to a cycle whose toe leaves a frame later, a lifting toe reads
        # as planted for a frame or two: no plant the detector would keep
        contacts = drop_short_plants(self.contacts[cdom, pd + (fd >= 0.5)], self.fps)
        single = np.max(w, axis=1) >= 0.99
        return Rendered(motion, contacts, n, phi, cdom, single)


def _warp_times(events: np.ndarray, keys: np.ndarray, P: int, E: int, before=None, after=None) -> np.ndarray:
    """Source frame times (P + 2E + 1,) of phases ``-E/P .. 1 + E/P`` for a cycle with
    contact ``events`` (frames, NaN where unknown) at the canonical phases ``keys``.

    The warp is monotone and C1 (PCHIP through the events), so playback speed never jumps
    at a contact event; beyond the cycle's ends it runs through the events of the cycles
    ``before`` and ``after`` it in the same take where there are such (one curve over all
    three), else on at the end segments' rates."""
    def known(ev, shift):
        have = ~np.isnan(ev)
        return keys[have] + shift, ev[have]
    k, e = known(events, 0.0)
    ks, es = [k], [e]
    if before is not None:
        kb, eb = known(before, -1.0)
        ks.insert(0, kb[:-1])
        es.insert(0, eb[:-1])
    else:
        ks.insert(0, [-1.0])
        es.insert(0, [e[0] - (e[1] - e[0]) / (k[1] - k[0])])
    if after is not None:
        ka, ea = known(after, 1.0)
        ks.append(ka[1:])
        es.append(ea[1:])
    else:
        ks.append([2.0])
        es.append([e[-1] + (e[-1] - e[-2]) / (k[-1] - k[-2])])
    kk, ee = np.concatenate(ks), np.concatenate(es)
    ph = np.arange(-E, P + E + 1) / P
    return PchipInterpolator(kk, ee, extrapolate=True)(ph)


def _sample(x: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Linear interpolation of per-frame values x (T, ...) at fractional frame times t
    (clamped to the clip)."""
    t = np.clip(t, 0.0, len(x) - 1.0)
    i0 = np.clip(np.floor(t).astype(int), 0, len(x) - 2)
    f = (t - i0).reshape((-1,) + (1,) * (x.ndim - 1))
    return (1 - f) * x[i0] + f * x[i0 + 1]


def _slerp_frames(q: np.ndarray, t: np.ndarray) -> np.ndarray:
    t = np.clip(t, 0.0, len(q) - 1.0)
    i0 = np.clip(np.floor(t).astype(int), 0, len(q) - 2)
    f = (t - i0).reshape((-1,) + (1,) * (q.ndim - 2))
    return quat.slerp(q[i0], q[i0 + 1], f)


def _cycle_events(contacts: np.ndarray) -> list:
    """Contact events (frames) of every regular gait cycle in a clip's contacts (T, 4):
    ``[left onset, left heel off, right onset, right heel off, next left onset]``, the heel
    lift-offs NaN where the heel contacts do not give them in order."""
    left = runs(contacts[:, 0] | contacts[:, 1])
    right = runs(contacts[:, 2] | contacts[:, 3])
    heel_l, heel_r = runs(contacts[:, 0]), runs(contacts[:, 2])
    out = []
    for (a, _), (b, _) in zip(left[:-1], left[1:]):
        on = right[(right[:, 0] > a) & (right[:, 0] < b)]
        if len(on) != 1 or b - a < 4:
            continue
        r = on[0, 0]
        hl = heel_l[(heel_l[:, 0] >= a) & (heel_l[:, 0] < r)]
        hr = heel_r[(heel_r[:, 0] >= r) & (heel_r[:, 0] < b)]
        ev = np.array([a, hl[0, 1] if len(hl) else np.nan, r, hr[0, 1] if len(hr) else np.nan, b], dtype=float)
        if np.any(np.isnan(ev)) or not np.all(np.diff(ev) > 0):
            ev = np.array([a, np.nan, r, np.nan, b], dtype=float)
        out.append(ev)
    return out


def family_from_clips(clips, *, style: str | None = None, categories=WALKING_CATEGORIES, steps: int = 48,
                      margin: float = 0.25, ramp: float = 0.2, tolerance: float = 0.3,
                      min_speed: float = 0.4, mirrored: bool | None = None) -> GaitFamily:
    """The gait family of library ``clips`` (objects with ``.motion``, ``.footplants``,
    ``.category``, ``.style``, ``.num_frames``) of one ``style`` (default: the walking style
    with the most frames) and ``categories``.

    ``steps`` phase samples per cycle, ``margin`` cycles sampled beyond each end, ``ramp``
    cycles of cross-over each side of a slot boundary (at most ``margin`` and a quarter of a step). Cycles whose
    duration or length differs from the family's median by more than ``tolerance`` (a
    share), or slower than ``min_speed`` m/s, are left out. Raises
    :class:`MotionGraphError` when no cycles are found.
    """
    cand = [n for n, c in enumerate(clips) if c.category in categories
            and (mirrored is None or bool(getattr(c, "mirrored", False)) == mirrored)]
    if style is None:
        frames = {}
        for n in cand:
            frames[clips[n].style] = frames.get(clips[n].style, 0) + clips[n].num_frames
        if not frames:
            raise MotionGraphError(f"no clips of categories {', '.join(categories)} to make a gait family from")
        style = max(sorted(frames), key=lambda s: frames[s])
    cand = [n for n in cand if clips[n].style == style]
    if not cand:
        raise MotionGraphError(f"no walking clips of style {style!r} to make a gait family from")
    P = int(steps)
    E = int(np.ceil(margin * P))
    recs, events_of = [], {}
    for n in cand:
        c = clips[n]
        if c.num_frames < 4:
            continue
        events_of[n] = _cycle_events(c.footplants.contacts)
        for ev in events_of[n]:
            recs.append((n, ev))
    if not recs:
        raise MotionGraphError(f"no gait cycles found in the {style!r} walking clips (no regular footplants)")
    fps = float(clips[recs[0][0]].motion.fps)
    ev_all = np.array([e for _, e in recs])
    dur = (ev_all[:, -1] - ev_all[:, 0]) / fps
    roots = {n: root_world(clips[n].motion.skeleton, clips[n].motion.rotations, clips[n].motion.root_translation)
             for n in {n for n, _ in recs}}
    net = np.array([np.linalg.norm(roots[n][1][int(e[-1]), [0, 2]] - roots[n][1][int(e[0]), [0, 2]])
                    for n, e in recs])
    md, ml = np.median(dur), np.median(net)
    ok = (np.abs(dur / md - 1) <= tolerance) & (np.abs(net / ml - 1) <= tolerance) & (net / dur >= min_speed)
    recs = [r for r, k in zip(recs, ok) if k]
    if not recs:
        raise MotionGraphError(f"no regular gait cycles in the {style!r} walking clips")
    ev_all = np.array([e for _, e in recs])
    phase = (ev_all - ev_all[:, :1]) / (ev_all[:, -1:] - ev_all[:, :1])
    seen = np.isfinite(phase).any(axis=0)        # an event no cycle has keeps its even phase
    keys = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
    keys[seen] = np.nanmedian(phase[:, seen], axis=0)
    keys[0], keys[-1] = 0.0, 1.0
    ks = int(np.clip(np.rint(keys[2] * P), 2, P - 2))      # the right onset on a phase sample
    keys[2] = ks / P
    keys[1] = np.clip(keys[1], 0.5 / P, keys[2] - 0.5 / P)
    keys[3] = np.clip(keys[3], keys[2] + 0.5 / P, 1.0 - 0.5 / P)
    sk = clips[recs[0][0]].motion.skeleton
    # sample every cycle of a take at once (one batched call per take, not per cycle)
    by_clip = {}
    for i, (n, ev) in enumerate(recs):
        by_clip.setdefault(n, []).append(i)
    S = P + 2 * E + 1
    C = len(recs)
    rotations = np.empty((C, S, sk.num_joints, 4))
    height, times = np.empty((C, S)), np.empty((C, S))
    step, turn = np.empty((C, S - 1, 2)), np.empty((C, S - 1))
    contacts = np.empty((C, S, 4), dtype=bool)
    for n, rows in by_clip.items():
        m = clips[n].motion
        fit = fit_path(m)
        psi = np.unwrap(fit.path.heading(fit.u))
        rq, rp = roots[n]
        around = events_of[n]
        t = []
        for i in rows:
            ev = recs[i][1]
            # the neighbouring cycles of the same take, where they join this one
            before = next((e for e in around if e[-1] == ev[0]), None)
            after = next((e for e in around if e[0] == ev[-1]), None)
            t.append(_warp_times(ev, keys, P, E, before, after))
        t = np.array(t)                                                    # (c, S)
        flat = t.ravel()
        q = _slerp_frames(m.rotations, flat).reshape(len(rows), S, sk.num_joints, 4)
        ps = _sample(psi, flat).reshape(len(rows), S)
        q[:, :, sk.root] = quat.yaw_mul(-ps, _slerp_frames(rq, flat).reshape(len(rows), S, 4))
        g = _sample(rp[:, [0, 2]], flat).reshape(len(rows), S, 2)
        rotations[rows] = quat.unroll(q, axis=1)
        height[rows] = _sample(rp[:, 1], flat).reshape(len(rows), S)
        step[rows] = _rot2(-0.5 * (ps[:, 1:] + ps[:, :-1]), np.diff(g, axis=1))
        turn[rows] = np.diff(ps, axis=1)
        con = clips[n].footplants.contacts
        contacts[rows] = con[np.clip(np.rint(t).astype(int), 0, len(con) - 1)]
        times[rows] = (t - t[:, E:E + 1]) / fps
    info = [(n, int(ev[0]), int(ev[-1])) for n, ev in recs]
    info = np.array(info)
    where = {(int(n), int(a)): i for i, (n, a, _) in enumerate(info)}
    succ = np.array([where.get((int(n), int(b)), -1) for (n, _, b) in info])
    return GaitFamily(skeleton=sk, fps=fps, units=clips[recs[0][0]].motion.units, style=style,
                      steps_per_cycle=P, margin_steps=E, split_step=ks, rotations=rotations,
                      height=height, step=step, turn=turn, contacts=contacts,
                      time=times, clip=info[:, 0], start=info[:, 1],
                      stop=info[:, 2], successor=succ, ramp=float(ramp))
