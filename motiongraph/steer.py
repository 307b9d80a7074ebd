"""Steering a gait family along a target curve: a turning rate for every gait cycle.

The walk is a sequence of slots, one gait cycle each (:mod:`motiongraph.gait`). At every
slot the planner may play the *captured successor* of the cycle it is playing (the next
cycle of the same take: captured motion, no blend) or any *rate option*: a blend of the two
family cycles that bracket one of the offered turning rates, or a captured cycle alone
where the family has one at that rate.

The search is Kovar, Gleicher and Pighin's (2002, section 4) scheme made complete: the
best of all ``(R+1)**H`` sequences of options over ``horizon`` slots (R rates) is found by
an exact, vectorised branch and bound, the first slot of the best sequence is committed,
and the search repeats from there, so the cost is linear in the curve's length and every slot advances
the walk by a full cycle (no loop can trap it). The error of a sequence is

    sum over sample points   |p_walk(s) - p_target(s)|^2                (Kovar's error at
                                                                         equal arc length)
  + heading_weight * sum over slot ends   angle(psi_walk - psi_target)^2
  + turn_weight * sum over slots   (turn_walk - turn_target)^2           (turn where the
                                                                         target turns)
  + rate_weight * sum over slots   (rate_n - rate_{n-1})^2               (steady turning)
  + switch_penalty * number of slots that leave the captured successor

with positions in metres, headings in radians and rates in radians per metre. The walk
is planned ``overrun`` metres past the target's end; :func:`trim_to_length` trims the
rendered motion so that its fitted path is as long as the target, and a path edit in
arc-length timing then ends it where the curve ends.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .errors import MotionGraphError
from .gait import GaitFamily, _rot2

__all__ = ["Planner", "GaitPlan", "trim_to_length", "DEFAULT_RATES_DEG"]

# turning rates offered (degrees per metre, left positive): dense where curves live
DEFAULT_RATES_DEG = (0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 14.0, 17.0, 20.0, 24.0, 29.0, 35.0, 43.0, 52.0)


class GaitPlan(NamedTuple):
    """A planned gait walk: per slot the family cycles and weights (N, K), whether the slot
    plays the captured successor of the previous one, the start point and heading, and the
    planner's own estimate of its error and arc length."""

    cycles: np.ndarray
    weights: np.ndarray
    captured: np.ndarray
    start: tuple
    heading: float
    error: float
    length: float


class _Target:
    """The target sampled every centimetre: points, unwrapped headings, straight extension
    past the end."""

    def __init__(self, path, step: float = 0.01):
        self.length = float(path.length)
        n = int(np.ceil(self.length / step)) + 1
        s = np.linspace(0.0, self.length, n)
        self.pts = path.point(path.param_at_length(s))
        d = np.gradient(self.pts, axis=0)
        self.head = np.unwrap(np.arctan2(d[:, 0], d[:, 1]))
        self.step = self.length / (n - 1)
        self.end_dir = np.array([np.sin(self.head[-1]), np.cos(self.head[-1])])

    def at(self, s):
        s = np.asarray(s)
        i = np.clip(np.rint(s / self.step).astype(int), 0, len(self.pts) - 1)
        over = np.maximum(s - self.length, 0.0)
        return self.pts[i] + over[..., None] * self.end_dir, self.head[i]


@dataclass(frozen=True)
class Planner:
    """Bounded search over turning rates per gait cycle (see the module docstring).

    Parameters
    ----------
    horizon : slots (gait cycles, about 1.1 s each) every search looks ahead.
    rates_deg : turning rates offered, degrees per metre; mirrored to both sides and clipped
        to what the family holds.
    samples : points per slot compared with the target.
    heading_weight : squared metres of error per squared radian of heading error at a slot end.
    turn_weight : squared metres per squared radian of difference between a slot's heading
        change and the target's over the same arc (keeps the walk from cutting corners).
    rate_weight : squared metres per squared (radian per metre) of change between slots.
    switch_penalty : squared metres for a slot that is not the captured successor.
    overrun : metres planned past the target's end (along its end tangent), so the walk
        can be trimmed to end exactly where the curve ends.
    beam : sequences in the dive that bounds the exact search (speed only: the result is
        the exhaustive search's).
    snap_deg : degrees per metre; a rate option with a captured cycle this close plays that
        cycle alone (captured motion) rather than a blend.
    """

    horizon: int = 3
    rates_deg: tuple = DEFAULT_RATES_DEG
    samples: int = 6
    heading_weight: float = 2.0
    turn_weight: float = 20.0
    rate_weight: float = 0.5
    switch_penalty: float = 0.01
    overrun: float = 1.0
    beam: int = 4
    snap_deg: float = 1.5

    def options(self, family: GaitFamily):
        """The rate options: cycles and weights (R, 2) and the offered rates (R,) rad/m."""
        order = np.argsort(family.rate, kind="stable")
        r = family.rate[order]
        want = np.radians(np.unique(np.r_[-np.asarray(self.rates_deg, float), np.asarray(self.rates_deg, float)]))
        want = want[(want >= r[0] - 1e-9) & (want <= r[-1] + 1e-9)]
        if len(want) == 0:
            want = np.array([r[np.argmin(np.abs(r))]])
        hi = np.clip(np.searchsorted(r, want), 1, len(r) - 1) if len(r) > 1 else np.zeros(len(want), int)
        lo = np.maximum(hi - 1, 0)
        span = r[hi] - r[lo]
        w_hi = np.where(span > 1e-9, np.clip((want - r[lo]) / np.where(span > 1e-9, span, 1.0), 0, 1), 1.0)
        cyc = np.stack([order[lo], order[hi]], axis=1)
        wts = np.stack([1.0 - w_hi, w_hi], axis=1)
        # where a captured cycle has (nearly) the wanted rate, it plays alone
        near = np.argmin(np.abs(r[None, :] - want[:, None]), axis=1)
        snap = np.abs(r[near] - want) <= np.radians(self.snap_deg)
        cyc = np.where(snap[:, None], np.stack([order[near], order[near]], axis=1), cyc)
        wts = np.where(snap[:, None], np.array([1.0, 0.0]), wts)
        return cyc, wts, want

    def plan(self, family: GaitFamily, target, *, seed: int = 0, max_slots: int | None = None) -> GaitPlan:
        """Plan a walk along ``target`` (a :class:`~motiongraph.path.Path`)."""
        if self.horizon < 1 or self.samples < 1:
            raise MotionGraphError(f"horizon and samples must be at least 1, got {self.horizon}, {self.samples}")
        tgt = _Target(target)
        cyc, wts, _ = self.options(family)
        R, C, S = len(cyc), family.num_cycles, int(self.samples)
        tr = family.relative_track(S)                                    # (C, S, 3)
        # unified option table: R rate options, then C captured cycles
        track = np.concatenate([np.einsum("rk,rksd->rsd", wts, tr[cyc]), tr], axis=0)
        length = np.r_[np.sum(wts * family.length[cyc], axis=1), family.length]
        rate = np.r_[np.sum(wts * family.rate[cyc], axis=1), family.rate]
        dom = np.r_[cyc[np.arange(R), np.argmax(wts, axis=1)], np.arange(C)]
        succ = np.where(family.successor[dom] >= 0, R + family.successor[dom], -1)
        rng = np.random.default_rng(seed)
        switch = self.switch_penalty * (1.0 + 1e-6 * rng.random(R))     # seeded tie-breaking
        frac = (np.arange(S) + 1.0) / S
        limit = max_slots if max_slots is not None else int(10 + 3 * (tgt.length + self.overrun) / max(family.length.min(), 0.2))

        x, z, psi, s = float(tgt.pts[0, 0]), float(tgt.pts[0, 1]), float(tgt.head[0]), 0.0
        start, heading0 = (x, z), psi
        exact = (0, x, z, psi)              # the rendered walk's state at the start of slot `done`
        done, s_done = 0, 0.0
        cur, chosen, total = -1, [], 0.0
        while s < tgt.length + self.overrun:
            if len(chosen) >= limit:
                raise MotionGraphError(f"planning stopped after {len(chosen)} cycles without reaching the end "
                                       f"of the {tgt.length:.1f} m curve")
            # the frames of slots before the last chosen one are final: integrate them exactly
            # (their weights ramp into their neighbours, which are known now), then predict
            # the last chosen slot from its track
            if len(chosen) >= 2:
                cyc_so_far, w_so_far = self._slots(chosen, cyc, wts, R)
                while done < len(chosen) - 1:
                    exact = family.advance(cyc_so_far, w_so_far, done, exact)
                    s_done += length[chosen[done]]
                    done += 1
                _, ex, ez, epsi = exact
                last = chosen[-1]
                px, pz, dpsi = track[last, -1]
                dx, dz = _rot2(epsi, np.array([px, pz]))
                x, z, psi, s = ex + dx, ez + dz, epsi + dpsi, s_done + length[last]
            first, cost = self._search(x, z, psi, s, cur, track, length, rate, succ, switch, R, frac, tgt)
            chosen.append(first)
            total += cost
            px, pz, dpsi = track[first, -1]
            dx, dz = _rot2(psi, np.array([px, pz]))
            x, z, psi, s = x + dx, z + dz, psi + dpsi, s + length[first]
            cur = first
        cycles, weights = self._slots(chosen, cyc, wts, R)
        return GaitPlan(cycles, weights, np.asarray(chosen) >= R, start, heading0, total, s)

    @staticmethod
    def _slots(chosen, cyc, wts, R):
        """Cycles and weights (N, 2) of the chosen options (rate options or captured cycles)."""
        u = np.asarray(chosen)
        rate = u < R
        cycles = np.where(rate[:, None], cyc[np.minimum(u, R - 1)], np.stack([u - R, u - R], axis=1))
        weights = np.where(rate[:, None], wts[np.minimum(u, R - 1)], np.array([1.0, 0.0]))
        return cycles, weights

    def _search(self, x, z, psi, s, cur, track, length, rate, succ, switch, R, frac, tgt):
        """The first option of the best sequence over the horizon, and its first-slot cost.

        Branch and bound, exact: a beam of a few sequences dives to the horizon first and
        gives an upper bound; the full level-by-level expansion then drops every partial
        sequence already costlier than it (costs are sums of non-negative terms)."""
        level1 = np.r_[np.arange(R), succ[cur]] if cur >= 0 and succ[cur] >= 0 else np.arange(R)
        ctx = (track, length, rate, succ, switch, R, frac, tgt)
        root = (level1[:, None], np.tile([[x, z, psi, s]], (len(level1), 1)), np.full(len(level1), cur),
                np.zeros(len(level1)))
        # upper bound: a narrow beam to the horizon
        rows = self._score(*root, ctx)
        for _ in range(1, self.horizon):
            keep = np.argsort(rows[3], kind="stable")[:self.beam]
            rows = self._score(*self._expand(*(a[keep] for a in rows), ctx), ctx)
        bound = float(rows[3].min())
        # exact search below the bound
        rows = self._score(*root, ctx)
        first_cost = rows[3].copy()
        for _ in range(1, self.horizon):
            keep = np.flatnonzero(rows[3] <= bound * (1 + 1e-12) + 1e-15)
            rows = self._score(*self._expand(*(a[keep] for a in rows), ctx), ctx)
        seq, _, _, cost = rows
        best = int(np.argmin(cost))
        first = int(seq[best, 0])
        return first, float(first_cost[np.flatnonzero(level1 == first)[0]])

    @staticmethod
    def _expand(seq, state, prev, cost, ctx):
        """Every child of each partial sequence: each rate option and its captured successor."""
        R, succ = ctx[5], ctx[3]
        last = seq[:, -1]
        nxt = np.concatenate([np.broadcast_to(np.arange(R), (len(seq), R)), succ[last][:, None]], axis=1)
        valid = nxt >= 0
        rows = np.repeat(np.arange(len(seq)), valid.sum(axis=1))
        return np.concatenate([seq[rows], nxt[valid][:, None]], axis=1), state[rows], last[rows], cost[rows]

    def _score(self, seq, state, prev, cost, ctx):
        """Add the cost of each sequence's last slot; advance its state to the slot's end."""
        track, length, rate, succ, switch, R, frac, tgt = ctx
        u = seq[:, -1]
        tk = track[u]                                                    # (L, S, 3)
        xy = state[:, None, :2] + _rot2(state[:, None, 2], tk[..., :2])
        sl = state[:, None, 3] + length[u][:, None] * frac[None, :]
        p_t, h_t = tgt.at(sl)
        c = np.sum((xy - p_t) ** 2, axis=(1, 2))
        h_end = state[:, 2] + tk[:, -1, 2]
        c += self.heading_weight * np.angle(np.exp(1j * (h_end - h_t[:, -1]))) ** 2
        if self.turn_weight:
            _, h_s = tgt.at(state[:, 3])
            c += self.turn_weight * (tk[:, -1, 2] - (h_t[:, -1] - h_s)) ** 2
        has_prev = prev >= 0
        pv = np.maximum(prev, 0)
        c += np.where(has_prev, self.rate_weight * (rate[u] - rate[pv]) ** 2, 0.0)
        is_succ = has_prev & (succ[pv] == u)
        c += np.where(is_succ, 0.0, np.where(u < R, switch[np.minimum(u, R - 1)], self.switch_penalty))
        state = np.stack([xy[:, -1, 0], xy[:, -1, 1], h_end, sl[:, -1]], axis=1)
        return seq, state, prev, cost + c


def trim_to_length(motion, length: float) -> int:
    """The number of frames to keep so that the motion's fitted path (the one a path edit
    factors it by, :func:`motiongraph.path.fit_path`) is ``length`` metres long: in
    arc-length timing the last frame then lands on the target's end. All frames if the
    path is shorter."""
    from .path import fit_path
    n = motion.num_frames
    for _ in range(3):  # the fit of the trimmed motion differs a little near its end
        fit = fit_path(motion[:n])
        s = fit.path.arclength(fit.u)
        if s[-1] <= length + 0.01:
            break
        n = max(2, int(np.searchsorted(s, length)) + 1)
    return n
