"""Gait-cycle families: continuous turning rates from captured walks and turns.

A library holds straight walks and about 90-degree turns; a curve needs every turning rate
in between, continuously. Following registration curves (Kovar and Gleicher, SCA 2003) and
parametric motion graphs (Heck and Gleicher, I3D 2007), the walking clips of one style are
cut into gait cycles, registered to a common phase, and blended at equal phase:

1. **Cycles.** A cycle runs from one left-foot plant onset to the next, with exactly one
   right-foot onset between (footplants from :mod:`motiongraph.constraints`). Cycles far
   from the family's typical duration or length (stumbles, starts, stops) are left out.
2. **Registration.** Time is warped piecewise linearly so the left onset is phase 0, the
   right onset phase 0.5 and the next left onset phase 1; each cycle is sampled at ``P``
   equal phase steps. The root is factored as in Gleicher 2001 (equation 1): the fitted
   path's heading ``psi`` (a rotation about Y) and, in that moving frame, the root's ground
   velocity per unit phase, its height and its rotation; joint rotations stay local.
   Each cycle is *loop-closed*: the small mismatch between its first and last pose is spread
   over the cycle, so a cycle can follow itself or any other cycle without a jump.
3. **Blending.** A walk is a sequence of *slots*, one cycle long each, with weights over
   cycles (two, bracketing a wanted turning rate, or one captured cycle). Weights change
   smoothly across slot boundaries (a ramp of ``ramp`` cycles on each side), joint
   rotations are blended at equal phase (normalised weighted quaternion sums, signs aligned),
   and the root's heading rate and frame-relative velocity are blended and integrated.
   Durations are blended too, so speed follows the weights.

Everything is batched over frames; :meth:`GaitFamily.render` has no Python loop over
frames. Shapes: ``C`` cycles, ``P`` phase samples, ``J`` joints, ``F`` = 4 constrained
joints (left ankle, left toe, right ankle, right toe).

References: L. Kovar and M. Gleicher, *Flexible automatic motion blending with registration
curves*, SCA 2003; R. Heck and M. Gleicher, *Parametric motion graphs*, I3D 2007;
M. Gleicher, *Motion path editing*, I3D 2001.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from . import quat
from .constraints import runs
from .errors import MotionGraphError
from .kinematics import local_from_world_root, root_world
from .path import fit_path

__all__ = ["GaitFamily", "Rendered", "family_from_clips", "WALKING_CATEGORIES"]

WALKING_CATEGORIES = ("walk", "turn-left", "turn-right")


def _rot2(theta, v):
    """2D vectors (..., 2) as (x, z) rotated by ``theta`` about +Y (heading + theta)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([c * v[..., 0] + s * v[..., 1], -s * v[..., 0] + c * v[..., 1]], axis=-1)


@dataclass(frozen=True, eq=False)
class GaitFamily:
    """Registered gait cycles of one skeleton, fps and style (see the module docstring).

    Arrays: ``rotations`` (C, P+1, J, 4) local joint rotations with the root's entry
    replaced by its rotation relative to the path heading; ``height`` (C, P+1) root height
    (m); ``step`` (C, P, 2) root ground displacement over each phase interval in the path
    frame (m); ``turn`` (C, P) change of path heading over each interval (rad);
    ``contacts`` (C, P+1, 4); ``duration`` (C,) s; ``length`` (C,) m; ``rate`` (C,) rad/m
    (left positive); ``clip``, ``start``, ``stop`` (C,) source clip and frames;
    ``successor`` (C,) the cycle that follows in the same clip, or -1.
    """

    skeleton: object
    fps: float
    units: object
    style: str
    rotations: np.ndarray
    height: np.ndarray
    step: np.ndarray
    turn: np.ndarray
    contacts: np.ndarray
    duration: np.ndarray
    length: np.ndarray
    rate: np.ndarray
    clip: np.ndarray
    start: np.ndarray
    stop: np.ndarray
    successor: np.ndarray
    ramp: float = 0.2

    @property
    def num_cycles(self) -> int:
        return len(self.duration)

    @property
    def phases(self) -> int:
        return self.step.shape[1]

    def relative_track(self, samples: int) -> np.ndarray:
        """Each cycle's path point and heading relative to its start frame at ``samples``
        equal phase steps after the start (the last at phase 1): (C, samples, 3) as
        ``(x, z, psi)``."""
        psi = np.cumsum(self.turn, axis=1)                               # heading after each interval
        mid = psi - 0.5 * self.turn
        xy = np.cumsum(_rot2(mid, self.step), axis=1)
        idx = np.round(np.linspace(0, self.phases, samples + 1)[1:]).astype(int) - 1
        return np.concatenate([xy[:, idx], psi[:, idx, None]], axis=-1)

    def _mix(self, cycles: np.ndarray, weights: np.ndarray, t: np.ndarray):
        """Per frame time ``t`` (s from the first slot's start): slot ``n``, phase ``u``, the
        mixed cycles ``idx`` (nf, 2K) and weights ``w`` (nf, 2K), and the slot durations."""
        N = len(cycles)
        D = np.sum(weights * self.duration[cycles], axis=1)
        T0 = np.r_[0.0, np.cumsum(D)]
        n = np.clip(np.searchsorted(T0, t, side="right") - 1, 0, N - 1)
        u = np.clip((t - T0[n]) / D[n], 0.0, 1.0)
        # weight ramps across slot boundaries: 1/2 at the boundary, all to the slot at `ramp`
        r = self.ramp
        x_in = np.clip(u / r, 0.0, 1.0)
        x_out = np.clip((1.0 - u) / r, 0.0, 1.0)
        own_in = 0.5 + 0.5 * (3 * x_in ** 2 - 2 * x_in ** 3)
        own_out = 0.5 + 0.5 * (3 * x_out ** 2 - 2 * x_out ** 3)
        use_prev = (u < r) & (n > 0)
        use_next = (u > 1 - r) & (n < N - 1)
        own = np.where(use_prev, own_in, np.where(use_next, own_out, 1.0))
        other = np.where(use_prev, n - 1, np.where(use_next, n + 1, n))
        idx = np.concatenate([cycles[n], cycles[other]], axis=1)
        w = np.concatenate([weights[n] * own[:, None], weights[other] * (1.0 - own)[:, None]], axis=1)
        return n, u, idx, w, D, T0

    def _cum(self, table: np.ndarray, idx: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Cumulative per-phase ``table`` (C, P+1, ...) of cycles ``idx`` (nf, M) at phases
        ``u`` (nf,), extended periodically outside 0..1 (one cycle's total per wrap)."""
        P = self.phases
        wrap = np.floor(u)
        up = (u - wrap) * P
        p0 = np.minimum(np.floor(up).astype(int), P - 1)
        fr = up - p0
        a, b = table[idx, p0[:, None]], table[idx, p0[:, None] + 1]
        extra = (1,) * (table.ndim - 2)
        fr = fr.reshape((-1, 1) + extra)
        return (1 - fr) * a + fr * b + wrap.reshape((-1, 1) + extra) * table[idx, P]

    def _increments(self, n, u, idx, w, D):
        """Per frame the change of path heading (rad) and the root's ground step in the path
        frame (m) since the previous frame, from the cumulative phase tables."""
        du = 1.0 / (self.fps * D[n])
        ct, cs = self._tables()
        turn = np.sum(w * (self._cum(ct, idx, u) - self._cum(ct, idx, u - du)), axis=1)
        step = np.sum(w[..., None] * (self._cum(cs, idx, u) - self._cum(cs, idx, u - du)), axis=1)
        return turn, step

    def _tables(self):
        z = np.zeros((self.num_cycles, 1))
        return (np.concatenate([z, np.cumsum(self.turn, axis=1)], axis=1),
                np.concatenate([np.zeros((self.num_cycles, 1, 2)), np.cumsum(self.step, axis=1)], axis=1))

    def advance(self, cycles, weights, slot: int, state):
        """Integrate the frames of slot ``slot`` exactly as :meth:`render` does, from
        ``state = (frame, x, z, psi)`` (the first frame of the slot not yet integrated and
        the root's path frame after the frame before it). Needs the slots around ``slot``
        (the weights ramp across boundaries); returns the state at the next slot's start."""
        f0, x, z, psi = state
        D = np.sum(weights * self.duration[cycles], axis=1)
        T1 = float(np.sum(D[:slot + 1]))
        f1 = int(np.floor(T1 * self.fps - 1e-9)) + 1
        if f1 <= f0:
            return state
        t = np.arange(f0, f1) / self.fps
        n, u, idx, w, D, _ = self._mix(cycles, weights, t)
        turn, step = self._increments(n, u, idx, w, D)
        if f0 == 0:
            turn[0], step[0] = 0.0, 0.0
        ps = psi + np.cumsum(turn)
        g = np.sum(_rot2(ps - 0.5 * turn, step), axis=0)
        return (f1, x + float(g[0]), z + float(g[1]), float(ps[-1]))

    def render(self, cycles: np.ndarray, weights: np.ndarray, *, start=(0.0, 0.0), heading: float = 0.0,
               name: str = "gait") -> "Rendered":
        """The motion of a sequence of slots: ``cycles``/``weights`` (N, K) cycle indices and
        weights per slot (rows sum to 1), the first slot's path frame at ground point
        ``start`` facing ``heading`` (radians, 0 = +Z, positive to the left)."""
        cycles = np.asarray(cycles, dtype=int)
        weights = np.asarray(weights, dtype=float)
        if cycles.ndim != 2 or cycles.shape != weights.shape or len(cycles) == 0:
            raise MotionGraphError(f"render: cycles and weights must be equal (N, K) arrays, got "
                                   f"{cycles.shape} and {weights.shape}")
        if cycles.min() < 0 or cycles.max() >= self.num_cycles:
            raise MotionGraphError(f"render: cycle indices must lie in 0..{self.num_cycles - 1}")
        P = self.phases
        D = np.sum(weights * self.duration[cycles], axis=1)
        nf = int(np.floor(np.sum(D) * self.fps)) + 1
        t = np.arange(nf) / self.fps
        n, u, idx, w, D, _ = self._mix(cycles, weights, t)
        # root: heading rate and frame-relative step, blended and integrated
        turn, step = self._increments(n, u, idx, w, D)
        turn[0], step[0] = 0.0, 0.0
        psi = heading + np.cumsum(turn)
        ground = np.asarray(start, float)[None, :] + np.cumsum(_rot2(psi - 0.5 * turn, step), axis=0)
        # periodic quantities, interpolated in phase then blended across cycles
        up = u * P
        p0 = np.minimum(np.floor(up).astype(int), P - 1)
        fr = (up - p0)[:, None]
        height = np.sum(w * ((1 - fr) * self.height[idx, p0[:, None]] + fr * self.height[idx, p0[:, None] + 1]),
                        axis=1)
        qa = self.rotations[idx, p0[:, None]]                             # (nf, 2K, J, 4)
        qb = self.rotations[idx, p0[:, None] + 1]
        qb = np.where(np.sum(qa * qb, axis=-1, keepdims=True) < 0, -qb, qb)
        q = (1 - fr)[..., None, None] * qa + fr[..., None, None] * qb
        q = np.where(np.sum(q * q[:, :1], axis=-1, keepdims=True) < 0, -q, q)
        rot = quat.normalize(np.sum(w[..., None, None] * q, axis=1))
        sk = self.skeleton
        root_q = quat.yaw_mul(psi, rot[:, sk.root])
        root_p = np.stack([ground[:, 0], height, ground[:, 1]], axis=-1)
        lq, lp = local_from_world_root(sk, rot[0], root_q, root_p)
        rot[:, sk.root] = lq
        from .motion import Motion
        motion = Motion(skeleton=sk, rotations=quat.normalize(rot), root_translation=lp, fps=self.fps,
                        units=self.units, name=name)
        dom = np.argmax(w, axis=1)
        cdom = idx[np.arange(nf), dom]
        contacts = self.contacts[cdom, np.rint(u * P).astype(int)]
        single = np.max(w, axis=1) >= 0.99
        return Rendered(motion, contacts, n, u, cdom, single)


class Rendered(NamedTuple):
    """A rendered gait walk: the motion, contacts (T, 4), per frame the slot and phase, the
    dominant cycle, and whether the frame is one captured cycle (weight >= 0.99)."""

    motion: object
    contacts: np.ndarray
    slot: np.ndarray
    phase: np.ndarray
    cycle: np.ndarray
    single: np.ndarray


def _warp_times(a: int, r: int, b: int, P: int) -> np.ndarray:
    """Source frame times (P+1,) of phases 0..1: left onset at 0, right at 0.5, left at 1."""
    ph = np.linspace(0.0, 1.0, P + 1)
    return np.where(ph <= 0.5, a + (r - a) * 2 * ph, r + (b - r) * (2 * ph - 1))


def _sample(x: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Linear interpolation of per-frame values x (T, ...) at fractional frame times t."""
    i0 = np.clip(np.floor(t).astype(int), 0, len(x) - 2)
    f = (t - i0).reshape((-1,) + (1,) * (x.ndim - 1))
    return (1 - f) * x[i0] + f * x[i0 + 1]


def _slerp_frames(q: np.ndarray, t: np.ndarray) -> np.ndarray:
    i0 = np.clip(np.floor(t).astype(int), 0, len(q) - 2)
    f = (t - i0).reshape((-1,) + (1,) * (q.ndim - 2))
    return quat.slerp(q[i0], q[i0 + 1], f)


def family_from_clips(clips, *, style: str | None = None, categories=WALKING_CATEGORIES, phases: int = 48,
                      tolerance: float = 0.3, min_speed: float = 0.4, ramp: float = 0.2) -> GaitFamily:
    """The gait family of library ``clips`` (objects with ``.motion``, ``.footplants``,
    ``.category``, ``.style``) of one ``style`` (default: the walking style with the most
    frames) and ``categories``.

    ``phases`` samples per cycle; cycles whose duration or length differs from the family's
    median by more than ``tolerance`` (a share), or slower than ``min_speed`` m/s, are left
    out. Raises :class:`MotionGraphError` when no cycles are found.
    """
    cand = [n for n, c in enumerate(clips) if c.category in categories]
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
    P = int(phases)
    recs = []
    for n in cand:
        c = clips[n]
        m = c.motion
        con = c.footplants.contacts
        left = runs(con[:, 0] | con[:, 1])[:, 0]
        right = runs(con[:, 2] | con[:, 3])[:, 0]
        if len(left) < 2 or m.num_frames < 4:
            continue
        fit = fit_path(m)
        psi = np.unwrap(fit.path.heading(fit.u))
        rq, rp = root_world(m.skeleton, m.rotations, m.root_translation)
        ground = rp[:, [0, 2]]
        for a, b in zip(left[:-1], left[1:]):
            rs = right[(right > a) & (right < b)]
            if len(rs) != 1 or b - a < 4:
                continue
            recs.append((n, int(a), int(rs[0]), int(b), m, con, psi, rq, rp, ground))
    if not recs:
        raise MotionGraphError(f"no gait cycles found in the {style!r} walking clips (no regular footplants)")
    dur = np.array([(b - a) / clips[0].motion.fps for (_, a, _, b, *_) in recs])
    lens = np.array([np.sum(np.linalg.norm(np.diff(g[a:b + 1], axis=0), axis=1)) for (_, a, _, b, *_, g) in recs])
    net = np.array([np.linalg.norm(g[b] - g[a]) for (_, a, _, b, *_, g) in recs])
    md, ml = np.median(dur), np.median(net)
    ok = (np.abs(dur / md - 1) <= tolerance) & (np.abs(net / ml - 1) <= tolerance) & (net / dur >= min_speed)
    recs = [r for r, k in zip(recs, ok) if k]
    if not recs:
        raise MotionGraphError(f"no regular gait cycles in the {style!r} walking clips")
    sk = clips[recs[0][0]].motion.skeleton
    rot_l, h_l, step_l, turn_l, con_l = [], [], [], [], []
    info = []
    for (n, a, r, b, m, con, psi, rq, rp, ground) in recs:
        t = _warp_times(a, r, b, P)
        q = _slerp_frames(m.rotations, t)                                  # (P+1, J, 4)
        ps = _sample(psi, t)
        q_res = quat.yaw_mul(-ps, _slerp_frames(rq, t))
        q[:, sk.root] = q_res
        g = _sample(ground, t)
        h = _sample(rp[:, 1], t)
        mid = 0.5 * (ps[1:] + ps[:-1])
        step = _rot2(-mid, np.diff(g, axis=0))
        turn = np.diff(ps)
        # loop closure: spread the first/last mismatch over the cycle
        ph = np.linspace(0.0, 1.0, P + 1)
        q = quat.unroll(q, axis=0)
        corr = quat.exp(ph[:, None, None] * quat.log(quat.inv_mul(q[-1], q[0]))[None])
        q = quat.normalize(quat.mul(q, corr))
        h = h - ph * (h[-1] - h[0])
        cons = con[np.clip(np.rint(t).astype(int), 0, len(con) - 1)]
        rot_l.append(q)
        h_l.append(h)
        step_l.append(step)
        turn_l.append(turn)
        con_l.append(cons)
        info.append((n, a, b))
    info = np.array(info)
    step = np.array(step_l)
    turn = np.array(turn_l)
    length = np.linalg.norm(step, axis=-1).sum(axis=1)
    succ = np.full(len(info), -1)
    where = {(int(n), int(a)): i for i, (n, a, _) in enumerate(info)}
    for i, (n, _, b) in enumerate(info):
        succ[i] = where.get((int(n), int(b)), -1)
    return GaitFamily(skeleton=sk, fps=float(clips[recs[0][0]].motion.fps), units=clips[recs[0][0]].motion.units,
                      style=style, rotations=np.array(rot_l), height=np.array(h_l), step=step, turn=turn,
                      contacts=np.array(con_l, dtype=bool), duration=np.array([(b - a) for (_, a, b) in info]) /
                      clips[recs[0][0]].motion.fps, length=length, rate=turn.sum(axis=1) / np.maximum(length, 1e-9),
                      clip=info[:, 0], start=info[:, 1], stop=info[:, 2], successor=succ, ramp=float(ramp))
