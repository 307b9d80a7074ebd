"""Steering a gait family along a target curve: a turning rate for every step.

The walk is a sequence of slots, one step (half a gait cycle) each, alternating the first
and second halves of cycles (:mod:`motiongraph.gait`). At every slot the planner may play
the *captured continuation* of what it is playing (the second half of the same cycle, or
the next cycle of the same take: captured motion, no blend) or any *rate option*: a blend
of the two family cycles whose steps bracket one of the offered turning rates, or a
captured cycle alone where the family has one at that rate.

The search is Kovar, Gleicher and Pighin's (2002, section 4) scheme made complete and
bounded: the best of the ``(R+1)**H`` sequences of options over ``horizon`` slots (R rates)
is found by a vectorised branch and bound that keeps at most ``width`` partial sequences a
level (a beam), the first slot of the best sequence is committed,
and the search repeats from there, so the cost is linear in the curve's length and every
slot advances the walk by a full step (no loop can trap it). The error of a sequence is

    sum over sample points   |p_walk(s) - p_target(s)|^2                (Kovar's error at
                                                                         equal arc length)
  + heading_weight * sum over slot ends   angle(psi_walk - psi_target)^2
  + turn_weight * sum over slots   (turn_walk - turn_target)^2           (turn where the
                                                                         target turns)
  + rate_weight * sum over slots   (rate_n - rate_{n-1})^2               (steady turning)
  + switch_penalty * number of slots that leave the captured continuation

with positions in metres, headings in radians and rates in radians per metre. The
planner's state is the rendered walk's own (each committed slot is integrated exactly as
:meth:`~motiongraph.gait.GaitFamily.render` will play it), so errors do not accumulate
over hundreds of metres. The walk is planned ``overrun`` metres past the target's end;
:func:`~motiongraph.path.trim_to_length` trims the rendered motion so that its fitted path is as long as the
target, and a path edit in arc-length timing then ends it where the curve ends.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .errors import MotionGraphError
from .gait import GaitFamily, _rot2
from .path import check_overrun, check_path, walk_overrun
from .util import is_real, is_whole

__all__ = ["Planner", "RandomPlanner", "GaitPlan", "DEFAULT_RATES_DEG"]

# turning rates offered (degrees per metre, left positive): dense where curves live
DEFAULT_RATES_DEG = (0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 14.0, 17.0, 20.0, 24.0, 29.0, 35.0, 43.0, 52.0, 62.0, 72.0)


class GaitPlan(NamedTuple):
    """A planned gait walk: per slot (step) the family cycles and weights (N, K), whether
    the slot is the captured continuation of the previous one, the start point and heading,
    and the planner's own estimate of its error and arc length."""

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
        i = np.minimum((np.maximum(s, 0.0) * (1.0 / self.step) + 0.5).astype(np.intp), len(self.pts) - 1)
        p = self.pts[i]
        if s.max(initial=0.0) > self.length:
            p = p + np.maximum(s - self.length, 0.0)[..., None] * self.end_dir
        return p, self.head[i]


def _option(h, u: int):
    """Cycles and weights (2,) of option ``u`` of parity table ``h``: a rate option's blend,
    or a captured cycle alone."""
    R = len(h.cycles)
    if u >= R:
        return np.array([u - R, u - R]), np.array([1.0, 0.0])
    return h.cycles[u], h.weights[u]


class _Half(NamedTuple):
    """The option table of one parity (first or second steps): R rate options, then the C
    captured cycles; ``cont[u]`` is the captured continuation in this parity of option
    ``u`` of the other parity (-1 where the take ends)."""

    cycles: np.ndarray      # (R, 2) rate options' cycles
    weights: np.ndarray     # (R, 2)
    track: np.ndarray       # (R + C, S, 3) relative (x, z, psi) samples through the step
    length: np.ndarray      # (R + C,)
    rate: np.ndarray        # (R + C,)
    dom: np.ndarray         # (R + C,) dominant cycle
    cont: np.ndarray        # (R + C of the other parity,)
    switch: np.ndarray      # (R + C,) penalty for leaving the continuation


@dataclass(frozen=True)
class Planner:
    """Bounded search over turning rates per step (see the module docstring).

    Parameters
    ----------
    horizon : slots (steps, about 0.55 s each) every search looks ahead.
    rates_deg : turning rates offered, degrees per metre; mirrored to both sides and clipped
        to what the family holds.
    samples : points per slot compared with the target.
    heading_weight : squared metres of error per squared radian of heading error at a slot end.
    turn_weight : squared metres per squared radian of difference between a slot's heading
        change and the target's over the same arc (keeps the walk from cutting corners).
    rate_weight : squared metres per squared (radian per metre) of change between slots.
    switch_penalty : squared metres for a slot that is not the captured continuation.
    overrun : metres planned past the target's end (along its end tangent), so the walk
        can be trimmed to end exactly where the curve ends (None:
        :func:`motiongraph.path.walk_overrun`'s default; 1 m alone left a 119 m
        hand-jittered curve 1.4 m short).
    beam : sequences in the dive that bounds the search.
    width : most partial sequences kept at each level of the search (a beam: exact while
        fewer than this survive the bound; bounds the time per step).
    snap_deg : degrees per metre; a rate option with a captured step this close plays that
        cycle alone (captured motion) rather than a blend.
    """

    horizon: int = 5
    rates_deg: tuple = DEFAULT_RATES_DEG
    samples: int = 4
    heading_weight: float = 2.0
    turn_weight: float = 20.0
    rate_weight: float = 0.5
    switch_penalty: float = 0.005
    overrun: float | None = None
    beam: int = 4
    width: int = 128
    snap_deg: float = 1.5

    def __post_init__(self):
        name = type(self).__name__
        for field in ("horizon", "samples", "beam", "width"):
            v = getattr(self, field)
            if not is_whole(v) or v < 1:
                raise MotionGraphError(f"{name}: {field} must be a whole number >= 1, got {v!r}")
        for field in ("heading_weight", "turn_weight", "rate_weight", "switch_penalty", "snap_deg"):
            v = getattr(self, field)
            if not (is_real(v) and v >= 0):
                raise MotionGraphError(f"{name}: {field} must be a finite number >= 0, got {v!r}")
        check_overrun(self.overrun, name)
        try:
            rates = np.asarray(self.rates_deg, dtype=float)
        except (TypeError, ValueError):
            rates = np.array([np.nan])
        if rates.ndim != 1 or not len(rates) or not np.all(np.isfinite(rates)):
            raise MotionGraphError(f"{name}: rates_deg must be turning rates in degrees per metre, "
                                   f"got {self.rates_deg!r}")

    def options(self, family: GaitFamily, half: int, seed: int = 0):
        """The rate options of one parity: cycles and weights (R, 2) and the rates (R,) rad/m.

        Seed 0 uses the rate grid as given. Any other seed moves each rate of the grid by a
        seeded amount (up to 0.3 deg/m, or 3% of the rate), so other captured steps bracket
        it or play alone: the same curve walked with other steps of the family, for datasets
        of many seeds."""
        hr = family.half_rate(half)
        order = np.argsort(hr, kind="stable")
        r = hr[order]
        grid = np.unique(np.r_[-np.asarray(self.rates_deg, float), np.asarray(self.rates_deg, float)])
        if seed:
            rng = np.random.default_rng([int(seed), int(half)])
            grid = grid + rng.uniform(-1.0, 1.0, len(grid)) * np.maximum(0.3, 0.03 * np.abs(grid))
        want = np.radians(grid)
        want = want[(want >= r[0] - 1e-9) & (want <= r[-1] + 1e-9)]
        if len(want) == 0:
            want = np.array([r[np.argmin(np.abs(r))]])
        hi = np.clip(np.searchsorted(r, want), 1, len(r) - 1) if len(r) > 1 else np.zeros(len(want), int)
        lo = np.maximum(hi - 1, 0)
        span = r[hi] - r[lo]
        w_hi = np.where(span > 1e-9, np.clip((want - r[lo]) / np.where(span > 1e-9, span, 1.0), 0, 1), 1.0)
        cyc = np.stack([order[lo], order[hi]], axis=1)
        wts = np.stack([1.0 - w_hi, w_hi], axis=1)
        # where a captured step has (nearly) the wanted rate, its cycle plays alone
        near = np.argmin(np.abs(r[None, :] - want[:, None]), axis=1)
        snap = np.abs(r[near] - want) <= np.radians(self.snap_deg)
        cyc = np.where(snap[:, None], np.stack([order[near], order[near]], axis=1), cyc)
        wts = np.where(snap[:, None], np.array([1.0, 0.0]), wts)
        return cyc, wts, want

    def _tables(self, family: GaitFamily, seed: int):
        rng = np.random.default_rng(seed)
        C, S = family.num_cycles, int(self.samples)
        halves = []
        for h in (0, 1):
            cyc, wts, _ = self.options(family, h, seed)
            R = len(cyc)
            tr = family.relative_track(S, h)
            ln, rt = family.half_length(h), family.half_rate(h)
            track = np.concatenate([np.einsum("rk,rksd->rsd", wts, tr[cyc]), tr], axis=0)
            length = np.r_[np.sum(wts * ln[cyc], axis=1), ln]
            rate = np.r_[np.sum(wts * rt[cyc], axis=1), rt]
            dom = np.r_[cyc[np.arange(R), np.argmax(wts, axis=1)], np.arange(C)]
            switch = np.r_[self.switch_penalty * (1.0 + 1e-6 * rng.random(R)), np.full(C, self.switch_penalty)]
            halves.append([cyc, wts, track, length, rate, dom, None, switch])
        for h in (0, 1):
            R = len(halves[h][0])
            prev_dom = halves[1 - h][5]
            # after a first step its own cycle's second step; after a second step the take's
            # next cycle's first step
            nxt = prev_dom if h == 1 else np.where(family.successor[prev_dom] >= 0, family.successor[prev_dom], -1)
            halves[h][6] = np.where(nxt >= 0, R + nxt, -1)
        return [_Half(*x) for x in halves]

    def plan(self, family: GaitFamily, target, *, seed: int = 0, max_slots: int | None = None,
             progress=None) -> GaitPlan:
        """Plan a walk along ``target`` (a :class:`~motiongraph.path.Path`); ``progress``,
        if given, is called now and then with the metres planned and the target's length."""
        if not isinstance(family, GaitFamily):
            raise MotionGraphError(f"family: expected a GaitFamily (Library.family()), got {type(family).__name__}")
        check_path(target, "target")
        tgt = _Target(target)
        overrun = walk_overrun(self.overrun, tgt.length)
        halves = self._tables(family, seed)
        frac = (np.arange(self.samples) + 1.0) / self.samples
        shortest = max(min(h.length.min() for h in halves), 0.1)
        limit = max_slots if max_slots is not None else int(20 + 3 * (tgt.length + overrun) / shortest)

        x, z, psi, s = float(tgt.pts[0, 0]), float(tgt.pts[0, 1]), float(tgt.head[0]), 0.0
        start, heading0 = (x, z), psi
        exact = (0, x, z, psi)              # the rendered walk's state at the start of slot `done`
        done, s_done = 0, 0.0
        chosen, total = [], 0.0
        cyc_rows, w_rows, starts = [], [], [0.0]   # per chosen slot; start times (s) of each
        while s < tgt.length + overrun:
            n = len(chosen)
            if n >= limit:
                raise MotionGraphError(f"planning stopped after {n} steps without reaching the end "
                                       f"of the {tgt.length:.1f} m curve")
            # the frames of slots before the last chosen one are final: integrate them exactly
            # (their weights ramp into their neighbours, which are known now), then predict
            # the last chosen slot from its track; only the slots around each matter
            while done < n - 1:
                lo = max(0, done - 1)
                exact = family.advance(cyc_rows[lo:done + 2], w_rows[lo:done + 2], done - lo, exact,
                                       first=lo, t0=starts[lo])
                s_done += halves[done % 2].length[chosen[done]]
                done += 1
            if n >= 2:
                _, ex, ez, epsi = exact
                hl = halves[(n - 1) % 2]
                px, pz, dpsi = hl.track[chosen[-1], -1]
                dx, dz = _rot2(epsi, np.array([px, pz]))
                x, z, psi, s = ex + dx, ez + dz, epsi + dpsi, s_done + hl.length[chosen[-1]]
            cur = chosen[-1] if chosen else -1
            if progress is not None and n % 50 == 0:
                progress(min(s, tgt.length), tgt.length)
            first, cost = self._search(x, z, psi, s, cur, n % 2, halves, frac, tgt)
            chosen.append(first)
            total += cost
            c1, w1 = _option(halves[n % 2], first)
            cyc_rows.append(c1)
            w_rows.append(w1)
            starts.append(starts[-1] + float(family.slot_durations([c1], [w1], first=n % 2)[0]))
            hl = halves[n % 2]
            px, pz, dpsi = hl.track[first, -1]
            dx, dz = _rot2(psi, np.array([px, pz]))
            x, z, psi, s = x + dx, z + dz, psi + dpsi, s + hl.length[first]
        captured = np.array([n > 0 and halves[n % 2].cont[chosen[n - 1]] == u for n, u in enumerate(chosen)])
        return GaitPlan(np.array(cyc_rows, dtype=int), np.array(w_rows), captured, start, heading0, total, s)

    def _search(self, x, z, psi, s, cur, parity, halves, frac, tgt):
        """The first option of the best sequence over the horizon, and its first-slot cost.

        Branch and bound: a beam of a few sequences dives to the horizon first and gives an
        upper bound; the level-by-level expansion then drops every partial sequence already
        costlier than it (costs are sums of non-negative terms) and keeps at most ``width``
        of the cheapest (exact whenever fewer survive the bound)."""
        hl = halves[parity]
        R = len(hl.cycles)
        level1 = np.arange(R)
        if cur >= 0 and hl.cont[cur] >= 0:
            level1 = np.r_[level1, hl.cont[cur]]
        h0 = float(tgt.at(np.array([s]))[1][0])
        root = (level1[:, None], np.tile([[x, z, psi, s, h0]], (len(level1), 1)), np.full(len(level1), cur),
                np.zeros(len(level1)))
        first_rows = self._score(*root, halves[parity], halves[1 - parity], frac, tgt)
        # upper bound: a narrow beam to the horizon
        rows = first_rows
        for d in range(1, self.horizon):
            keep = np.argsort(rows[3], kind="stable")[:self.beam]
            h = halves[(parity + d) % 2]
            other = halves[(parity + d + 1) % 2]
            rows = self._score(*self._children(*(a[keep] for a in rows), h, other), h, other, frac, tgt)
        best = int(np.argmin(rows[3]))
        bound, beam_first = float(rows[3][best]), int(rows[0][best, 0])
        # the search below the bound, at most `width` partial sequences a level
        rows = first_rows
        first_cost = rows[3]
        for d in range(1, self.horizon):
            keep = np.flatnonzero(rows[3] <= bound * (1 + 1e-12) + 1e-15)
            if len(keep) > self.width:
                keep = keep[np.argsort(rows[3][keep], kind="stable")[:self.width]]
            if not len(keep):
                # the width cut every prefix of the bound's own walk: that walk is the best known
                rows = None
                break
            h = halves[(parity + d) % 2]
            other = halves[(parity + d + 1) % 2]
            children = self._children(*(a[keep] for a in rows), h, other, bound)
            if not len(children[0]):
                rows = None
                break
            rows = self._score(*children, h, other, frac, tgt)
        if rows is None or float(rows[3].min()) > bound:
            first = beam_first
        else:
            first = int(rows[0][int(np.argmin(rows[3])), 0])
        return first, float(first_cost[np.flatnonzero(level1 == first)[0]])

    def _children(self, seq, state, prev, cost, h: _Half, other: _Half, bound: float = np.inf):
        """The children of each partial sequence in parity ``h`` (each rate option, then the
        captured continuation; ``other`` is the parents' parity) whose cost so far plus their
        last slot's rate-change and switch terms (the cheap ones of :meth:`_score`'s) is within
        ``bound`` (all of them when infinite): the others cannot be, whatever their
        positions, and are neither made nor scored (a third to a half of the children on
        long curves)."""
        R = len(h.cycles)
        last = seq[:, -1]
        cont = h.cont[last]
        nxt = np.concatenate([np.broadcast_to(np.arange(R), (len(seq), R)), cont[:, None]], axis=1)
        lb = cost[:, None] + self.rate_weight * (h.rate[nxt] - other.rate[last][:, None]) ** 2
        lb = lb + np.where(cont[:, None] == nxt, 0.0, h.switch[nxt])
        rows, cols = np.nonzero((nxt >= 0) & (lb <= bound * (1 + 1e-12) + 1e-15))
        return np.concatenate([seq[rows], nxt[rows, cols][:, None]], axis=1), state[rows], last[rows], cost[rows]

    def _score(self, seq, state, prev, cost, h: _Half, other: _Half, frac, tgt):
        """Add the cost of each sequence's last slot (parity ``h``; ``prev`` indexes the
        ``other`` parity) and advance its state to the slot's end."""
        u = seq[:, -1]
        tk = h.track[u]                                                  # (L, S, 3)
        xy = state[:, None, :2] + _rot2(state[:, None, 2], tk[..., :2])
        sl = state[:, None, 3] + h.length[u][:, None] * frac[None, :]
        p_t, h_t = tgt.at(sl)
        c = np.sum((xy - p_t) ** 2, axis=(1, 2))
        h_end = state[:, 2] + tk[:, -1, 2]
        dh = h_end - h_t[:, -1]
        c += self.heading_weight * (dh - 2 * np.pi * np.rint(dh / (2 * np.pi))) ** 2
        if self.turn_weight:
            c += self.turn_weight * (tk[:, -1, 2] - (h_t[:, -1] - state[:, 4])) ** 2
        has_prev = prev >= 0
        pv = np.maximum(prev, 0)
        c += np.where(has_prev, self.rate_weight * (h.rate[u] - other.rate[pv]) ** 2, 0.0)
        is_cont = has_prev & (h.cont[pv] == u)
        c += np.where(is_cont, 0.0, h.switch[u])
        state = np.stack([xy[:, -1, 0], xy[:, -1, 1], h_end, sl[:, -1], h_t[:, -1]], axis=1)
        return seq, state, prev, cost + c


@dataclass(frozen=True)
class RandomPlanner(Planner):
    """Baseline for benchmarks and tests: the same family and options, but a random one
    (a rate option or the captured continuation) every step, seeded by the walk's arc
    length. A planner that steers must beat it on the plan's own measures."""

    def _search(self, x, z, psi, s, cur, parity, halves, frac, tgt):
        h = halves[parity]
        opts = np.arange(len(h.cycles))
        if cur >= 0 and h.cont[cur] >= 0:
            opts = np.r_[opts, h.cont[cur]]
        return int(np.random.default_rng(int(1000 * s) + 7).choice(opts)), 0.0
