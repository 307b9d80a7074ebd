"""Path synthesis: find a walk through a motion graph whose path follows a target curve.

Kovar, Gleicher and Pighin 2002, section 4: the error of a walk is the summed squared
distance between the walk's path and the target at equal arc length,
``sum_i |P'(s(e_i)) - P(s(e_i))|^2``, and the walk halts when its arc length reaches the
target's. The search is a branch and bound over a horizon of a few seconds of motion:
from the current clip and frame, the options are the graph's transitions leaving within
the horizon (after a short dwell) and plain continuation; options are ranked by a
one-level lookahead (the destination clip played on to the horizon), the best few are
expanded one level deeper, the best walk's first transition is committed, and the
search repeats from where it landed. Cost grows linearly with the curve's length.

Only transitions of the pruned graph (its largest strongly connected component) are
used, so the walk can always go on; each clip entering the walk is placed by composing
the transitions' alignments, so position and heading are continuous at every seam.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .blend import Piece, Placement, compose
from .errors import MotionGraphError
from .memo import memo
from .path import check_overrun, check_path, fit_path, walk_overrun
from .util import is_real

__all__ = ["Plan", "GraphPlanner", "RandomGraphPlanner"]


class Plan(NamedTuple):
    """The pieces of a walk, its start placement, its estimated error and arc length."""

    pieces: list
    start: Placement
    error: float
    length: float


class _Clip(NamedTuple):
    traj: np.ndarray        # (T, 2) smoothed ground trajectory, clip coordinates
    heading: np.ndarray     # (T,) path heading
    runs: list              # kept frame runs [(start, stop)]
    facing: np.ndarray      # (T,) where the body faces, relative to the path heading (radians)


def _prepare(library, categories, styles=None):
    """The kept clips (fitted trajectories, runs, facings) and transitions of the pruned
    graph, computed once per library and selection."""
    key = ("planner", tuple(sorted(categories)) if categories else None, tuple(sorted(styles)) if styles else None)
    derived = memo(library)
    if key not in derived:
        derived[key] = _prepare_uncached(library, categories, styles)
    return derived[key]


def _prepare_uncached(library, categories, styles):
    G = library.graph(categories, styles)
    if G.number_of_nodes() == 0:
        asked = [f"{what} {', '.join(sorted(v))}" for what, v in (("categories", categories), ("styles", styles)) if v]
        raise MotionGraphError(f"the motion graph holds no clips of {' and '.join(asked) or 'any kind'} that it can "
                               "walk through (its largest strongly connected part); nothing can be planned")
    kept = {}
    for (c, s, e) in G.nodes:
        kept.setdefault(c, []).append((s, e))
    clips = {}
    for c, ranges in kept.items():
        ranges.sort()
        runs = []
        for s, e in ranges:  # merge consecutive kept nodes
            if runs and runs[-1][1] == s:
                runs[-1] = (runs[-1][0], e)
            else:
                runs.append((s, e))
        m = library.clips[c].motion
        fit = fit_path(m)
        heading = fit.path.heading(fit.u)
        clips[c] = _Clip(fit.path.point(fit.u), heading, runs, _facing(m, heading) - heading)
    out = {}
    for u, v, d in G.edges(data=True):
        if d["kind"] == "transition":
            t = d["transition"]
            out.setdefault(t.a, []).append(t)
    for c in out:
        out[c].sort(key=lambda t: t.i)
    return clips, out


def _facing(motion, heading) -> np.ndarray:
    """Heading the body faces per frame (radians): the root's forward axis, found as the mean
    direction of travel in the root's own frame, turned by the root's rotation."""
    from . import quat
    from .kinematics import root_world
    rq, _ = root_world(motion.skeleton, motion.rotations, motion.root_translation)
    travel = np.stack([np.sin(heading), np.zeros(len(heading)), np.cos(heading)], axis=-1)
    fwd = quat.inv_mul_vec(rq, travel).mean(axis=0)
    fwd = fwd / max(np.linalg.norm(fwd), 1e-12)
    f = quat.mul_vec(rq, np.broadcast_to(fwd, rq.shape[:-1] + (3,)))
    face = np.arctan2(f[:, 0], f[:, 2])
    return heading + np.angle(np.exp(1j * (face - heading)))


def _angle(a):
    return np.angle(np.exp(1j * np.asarray(a)))


def _run_end(clip: _Clip, f: int) -> int:
    """End of the kept run holding frame ``f`` (its end itself counts: the walk leaves there
    by the transition the pruned graph guarantees), or -1."""
    for s, e in clip.runs:
        if s <= f <= e:
            return e
    return -1


def _straight_ahead(last, step, s_last, ds, ahead):
    """``(points, s)``: walks carried straight on past their last points ``last`` (L, 2),
    along their last steps ``step`` (L, 2), at ``ds`` (L,) metres a sample, ``ahead`` (L, S)
    samples on (points (L, S, 2)), and the arc lengths there, ``s_last + ds * ahead`` (L, S).

    How the search values a walk whose clip's kept run ends within the horizon: it must take
    another transition there, whose course is unknown, so it is taken to go straight on. A
    constant error (the stretch's last or mean) read near zero just after landing, where the
    target is anchored on the walk, and drew the search onto short runs that it then hopped
    between (the straight tails of the turns), walking straight or turning the wrong way.
    """
    u = step / np.maximum(np.linalg.norm(step, axis=-1), 1e-12)[:, None]
    run = np.maximum(ds, 0.0)[:, None] * ahead
    return last[:, None, :] + u[:, None, :] * run[..., None], s_last[:, None] + run


def _place(pl: Placement, xy: np.ndarray) -> np.ndarray:
    c, s = np.cos(pl.theta), np.sin(pl.theta)
    return np.stack([c * xy[:, 0] + s * xy[:, 1] + pl.tx, -s * xy[:, 0] + c * xy[:, 1] + pl.tz], axis=-1)


class _Target:
    """The target sampled every centimetre of arc length, optionally re-anchored: moved by
    a rigid 2D transform about its point at some arc length (see :meth:`anchor`)."""

    def __init__(self, path, step=0.01):
        self.length = path.length
        n = int(np.ceil(self.length / step)) + 1
        s = np.linspace(0.0, self.length, n)
        self.raw = path.point(path.param_at_length(s))
        d = np.gradient(self.raw, axis=0)
        self.heading = np.unwrap(np.arctan2(d[:, 0], d[:, 1]))
        self._origin = None
        self.step = self.length / (n - 1)
        self.end_dir = path.derivative(np.array([path.domain[1]]))[0]
        self.end_dir = self.end_dir / max(np.linalg.norm(self.end_dir), 1e-12)
        self._end = self.end_dir

    def index(self, s):
        return np.minimum(np.maximum(np.rint(np.asarray(s) / self.step).astype(np.intp), 0), len(self.raw) - 1)

    def anchor(self, s: float, point, heading: float, pull: float):
        """Compare the walk's future with the target's future *shape*: the target is turned
        and moved about its point at arc length ``s`` onto the walk's ``point`` and
        ``heading``, all but ``pull`` of the way (``pull`` = 1 keeps the true target).
        The moved target is made from ``s`` on as far as :meth:`at` looks (doubling)."""
        i = int(self.index(s))
        self._origin = self.raw[i]
        dth = (1.0 - pull) * float(np.angle(np.exp(1j * (heading - self.heading[i]))))
        self._shift = (1.0 - pull) * (np.asarray(point) - self._origin)
        self._c, self._s = np.cos(dth), np.sin(dth)
        e = self.end_dir
        self._end = np.array([self._c * e[0] + self._s * e[1], -self._s * e[0] + self._c * e[1]])
        self._lo, self._moved = i, self._move(self.raw[i:i + self._span])

    #: samples of the moved target made at first (10 m at the default step)
    _span = 1000

    def _move(self, pts: np.ndarray) -> np.ndarray:
        rel = pts - self._origin
        return np.stack([self._c * rel[..., 0] + self._s * rel[..., 1],
                         -self._s * rel[..., 0] + self._c * rel[..., 1]], axis=-1) + self._origin + self._shift

    def at(self, s: np.ndarray) -> np.ndarray:
        s = np.asarray(s)
        idx = self.index(s)
        if self._origin is None:
            out = self.raw[idx]
        else:
            lo, hi = self._lo, self._lo + len(self._moved)
            if idx.size and int(idx.min()) < lo:        # behind the anchor: moved as asked
                out = self._move(self.raw[idx])
            else:
                top = int(idx.max()) + 1 if idx.size else hi
                if top > hi:                            # further than made so far: make more
                    hi = min(len(self.raw), max(top, lo + 2 * len(self._moved)))
                    self._moved = self._move(self.raw[lo:hi])
                out = self._moved[idx - lo]
        if s.size and s.max() > self.length:        # past the end: on along the end tangent
            over = s > self.length
            out = out + np.where(over[..., None], (s - self.length)[..., None] * self._end, 0.0)
        return out


class _Out(NamedTuple):
    """Transitions leaving one clip, sorted by departure frame, as arrays."""

    items: list
    i: np.ndarray
    b: np.ndarray
    start: np.ndarray      # j - k + 1: where the blend enters B
    land: np.ndarray       # j + 1
    land_end: np.ndarray   # end of the kept run B lands in
    theta: np.ndarray
    tx: np.ndarray
    tz: np.ndarray
    cost: np.ndarray


#: seconds of motion the search looks ahead (:class:`GraphPlanner`); the start of
#: :class:`RandomGraphPlanner` is scored over as much
HORIZON = 4.5


@dataclass(frozen=True)
class GraphPlanner:
    """Plan walks through a library's motion graph along target curves (Kovar, Gleicher and
    Pighin 2002, section 4; see the module docstring).

    Parameters
    ----------
    horizon : seconds of motion each search looks ahead. 4.5 by measurement (20 curves on
        the shipped, mirrored and Xia libraries): 3 s plans strayed 2-6 times as far, 6 s
        1.2-1.9 times.
    window : seconds after the current frame in which a transition may be taken.
    dwell : seconds to stay in a clip after landing before leaving it again.
    transition_penalty : squared metres of error a transition costs (more for a costlier
        one), so a walk switches clips only where that clearly follows the curve better:
        about what an RMS deviation of 7 cm over the horizon adds.
    pull : how far (0-1) each search compares with the true target rather than with the
        target's shape re-anchored at the walk's current point and heading. Kovar's
        error at equal arc length alone (``pull=1``) cannot recover once a library without
        matching turns falls behind; the path edit afterwards puts the motion on the curve,
        so the shape is what the search must match. 0.75 by measurement (0.25 and 0.5
        strayed further on all three libraries; 1 turned with the curve less often on two).
    facing_weight : squared metres of error per squared radian by which a walk misses the
        facings :meth:`plan` is asked for.
    overrun : metres the walk goes on past the target's end, along its end tangent
        (:func:`motiongraph.path.walk_overrun`; None: 1 m plus 5% of the target's length);
        the caller trims the result to the target's length by its fitted path
        (:func:`motiongraph.path.trim_to_length`), as :class:`motiongraph.steer.Planner`'s.

    The search is a branch and bound over walks of up to two transitions within the
    horizon: every transition leaving in the window, then every transition leaving the
    clip it lands in, each walk played on to the horizon (one whose clip's kept run ends
    sooner carried straight on from there, :func:`_straight_ahead`); the bound skips a branch whose
    error so far already exceeds the best complete walk. The leaves of one branch are
    evaluated together, vectorised.

    References
    ----------
    L. Kovar, M. Gleicher, F. Pighin, "Motion Graphs", SIGGRAPH 2002, section 4 (path
    synthesis as a graph search, the error at equal arc length).
    """

    horizon: float = HORIZON
    window: float = 1.5
    dwell: float = 0.3
    transition_penalty: float = 0.5
    pull: float = 0.75
    facing_weight: float = 20.0
    overrun: float | None = None

    def __post_init__(self):
        for name, low, strict in (("horizon", 0.0, True), ("window", 0.0, True), ("dwell", 0.0, False),
                                  ("transition_penalty", 0.0, False), ("pull", 0.0, False),
                                  ("facing_weight", 0.0, False)):
            v = getattr(self, name)
            if not is_real(v) or (v <= low if strict else v < low):
                raise MotionGraphError(f"{type(self).__name__}: {name} must be a finite number "
                                       f"{'>' if strict else '>='} {low:g}, got {v!r}")
        if self.pull > 1.0:
            raise MotionGraphError(f"{type(self).__name__}: pull must be from 0 to 1, got {self.pull!r}")
        check_overrun(self.overrun, type(self).__name__)

    def plan(self, library, target, *, categories=None, styles=None, seed: int = 0,
             start_facing: float | None = None, end_facing: float | None = None,
             max_frames: int | None = None) -> Plan:
        """Plan a walk through ``library``'s pruned graph along ``target`` (a
        :class:`~motiongraph.path.Path`).

        ``categories``, ``styles``: the clips the walk may use (default: all; the largest
        connected group of the styles asked wins). ``seed`` breaks ties between near-equal
        walks (another seed may give another walk). ``start_facing``, ``end_facing``:
        optional headings (radians, 0 = +Z, positive to the left) the body should face at
        the first and last frame of the result, soft conditions weighed by
        ``facing_weight``; after the path edit the body faces the target's tangent plus the
        clip's own facing relative to its path, so a walking library reaches only facings
        close to the tangent. ``max_frames`` bounds the walk.
        """
        search = _Search(library, target, categories=categories, styles=styles, horizon=self.horizon,
                         window=self.window, dwell=self.dwell, transition_penalty=self.transition_penalty,
                         seed=seed, end_facing=end_facing, facing_weight=self.facing_weight)
        return search.walk(pull=self.pull, start_facing=start_facing, max_frames=max_frames,
                           overrun=walk_overrun(self.overrun, target.length))


@dataclass(frozen=True)
class RandomGraphPlanner(GraphPlanner):
    """Random transitions through the pruned graph: the baseline :class:`GraphPlanner` must
    beat. The same start (scored over ``horizon``), ``window``, ``dwell`` and placement, but
    at every step one of the transitions leaving within the window, or playing on for a
    second (where the clip's run allows), is taken at random (uniformly, ``seed``); the walk
    stops at the target's length plus ``overrun`` likewise. Facings are not asked for."""

    def plan(self, library, target, *, categories=None, styles=None, seed: int = 0,
             start_facing: float | None = None, end_facing: float | None = None,
             max_frames: int | None = None) -> Plan:
        search = _RandomSearch(library, target, categories=categories, styles=styles, horizon=self.horizon,
                               window=self.window, dwell=self.dwell, transition_penalty=self.transition_penalty,
                               seed=seed, end_facing=None, facing_weight=0.0)
        return search.walk(pull=1.0, start_facing=None, max_frames=max_frames,
                           overrun=walk_overrun(self.overrun, target.length))


class _Search:
    """The planner's state: the pruned graph's clips as padded arrays, the target, and the
    branch-and-bound search over them (see :class:`GraphPlanner`)."""

    #: the leaves of the search are compared with the target every this many frames (3 or 2:
    #: plans as good within noise over 37 curves on three libraries, 3 about 15% faster)
    EVERY = 3

    def __init__(self, library, target, *, categories, styles, horizon, window, dwell, transition_penalty, seed,
                 end_facing, facing_weight):
        from .library import expect_library
        expect_library(library)
        check_path(target, "target")
        self.library, self.target = library, target
        self.fps = fps = library.fps
        self.k = k = library.window
        self.clips, out_lists = _prepare(library, categories, styles)
        self.tgt = _Target(target)
        rng = np.random.default_rng(seed)
        self.H = H = int(round(horizon * fps))
        self.Wn = int(round(window * fps))
        self.dw = max(1, int(round(dwell * fps)))
        self.end_facing, self.facing_weight = end_facing, facing_weight
        self.h_end = float(self.tgt.heading[-1])
        penalty = transition_penalty * H / fps / 3.0
        costs = [t.cost for ts in out_lists.values() for t in ts]
        cost_scale = float(np.median(costs)) if costs else 1.0
        clips = self.clips
        # all clip trajectories in one padded array for vectorised gathers
        ids = sorted(clips)
        slot = {c: n for n, c in enumerate(ids)}
        Tmax = max(len(clips[c].traj) for c in ids)
        self.TRAJ = np.zeros((len(ids), Tmax + H + 1, 2))
        self.FACE = np.zeros((len(ids), Tmax + H + 1))
        for c in ids:
            tr = clips[c].traj
            self.TRAJ[slot[c], :len(tr)] = tr
            self.TRAJ[slot[c], len(tr):] = tr[-1]
            self.FACE[slot[c], :len(tr)] = clips[c].facing
            self.FACE[slot[c], len(tr):] = clips[c].facing[-1]
        # ground distance between samples EVERY frames apart (a rigid placement keeps it), and
        # each clip's distance frame to frame: arc lengths without measuring placed points
        e = self.EVERY
        self.CHORD = np.linalg.norm(self.TRAJ[:, e:] - self.TRAJ[:, :-e], axis=-1)
        self.frame_step = {c: np.linalg.norm(np.diff(clips[c].traj, axis=0), axis=1) for c in ids}
        self.out = {}
        for c, ts in out_lists.items():
            keep = [t for t in ts if t.b in clips and _run_end(clips[t.b], t.j + 1) >= 0]
            if not keep:
                continue

            def arr(f, keep=keep):
                return np.array([f(t) for t in keep])
            pen = penalty * (1.0 + arr(lambda t: t.cost) / cost_scale)
            pen = pen * (1.0 + 1e-6 * rng.random(len(keep)))  # seeded tie-breaking
            self.out[c] = _Out(keep, arr(lambda t: t.i), arr(lambda t: slot[t.b]), arr(lambda t: t.j - k + 1),
                               arr(lambda t: t.j + 1), arr(lambda t: _run_end(clips[t.b], t.j + 1)),
                               arr(lambda t: t.theta), arr(lambda t: t.tx), arr(lambda t: t.tz), pen)
        self.sampled = np.arange(0, H, self.EVERY)
        # what a branch whose clip runs out within the horizon must still pay: one more transition
        self.forced = min((float(o.cost.min()) for o in self.out.values()), default=0.0)

    def end_cost(self, face_rel):
        """Soft end condition: the body's facing where the walk crosses the curve's end."""
        return self.facing_weight * _angle(face_rel + self.h_end - self.end_facing) ** 2

    def stretch(self, c, f, pl, s0, prev, frames, run_of=None):
        """Prefix errors, arc lengths and world points of clip c played from frame f."""
        clip, tgt = self.clips[c], self.tgt
        end = min(_run_end(clip, f if run_of is None else run_of), f + frames)
        if end <= f:
            return np.zeros(0), np.zeros(0), np.zeros((0, 2))
        world = _place(pl, clip.traj[f:end])
        d = np.empty(end - f)
        d[0] = np.hypot(*(world[0] - prev))
        d[1:] = self.frame_step[c][f:end - 1]
        sl = s0 + np.cumsum(d)
        e = world - tgt.at(sl)
        errs = np.cumsum(e[:, 0] * e[:, 0] + e[:, 1] * e[:, 1])
        if self.end_facing is not None and s0 < tgt.length <= sl[-1]:
            cross = int(np.searchsorted(sl, tgt.length))
            errs[cross:] += self.end_cost(clip.facing[f + cross])
        return errs, sl, world

    def leaves(self, o: _Out, sel, pl: Placement, s0, prev, remaining):
        """Errors of the walks taking transitions ``o[sel]`` and playing their destination on
        to the horizon (vectorised, every :attr:`EVERY` frames). ``s0``/``prev``/``remaining`` are
        per leaf; a destination run that ends early is extrapolated."""
        tgt, sampled = self.tgt, self.sampled
        c, sn = np.cos(pl.theta), np.sin(pl.theta)
        th = pl.theta + o.theta[sel]
        tx = c * o.tx[sel] + sn * o.tz[sel] + pl.tx
        tz = -sn * o.tx[sel] + c * o.tz[sel] + pl.tz
        n = np.minimum(o.land_end[sel] - o.start[sel], remaining)
        idx = o.start[sel][:, None] + sampled[None, :]
        xy = self.TRAJ[o.b[sel][:, None], idx]                     # (L, H/2, 2)
        cc, ss = np.cos(th)[:, None], np.sin(th)[:, None]
        w = np.stack([cc * xy[..., 0] + ss * xy[..., 1] + tx[:, None],
                      -ss * xy[..., 0] + cc * xy[..., 1] + tz[:, None]], axis=-1)
        mask = sampled[None, :] < n[:, None]
        d = np.empty(mask.shape)
        d[:, 0] = np.hypot(*(w[:, 0] - prev).T)
        d[:, 1:] = self.CHORD[o.b[sel][:, None], idx[:, :-1]]
        sl = s0[:, None] + np.cumsum(d * mask, axis=1)
        tot = np.zeros(len(n))
        if self.end_facing is not None:
            crossed = (s0 < tgt.length) & (sl[:, -1] >= tgt.length)
            if np.any(crossed):
                at = np.argmax(sl >= tgt.length, axis=1)
                fr = np.clip(o.start[sel] + sampled[at], 0, self.FACE.shape[1] - 1)
                tot = np.where(crossed, self.end_cost(self.FACE[o.b[sel], fr]), 0.0)
        # a destination run that ends within the horizon: the rest carried straight on at the
        # walk's speed (:func:`_straight_ahead`), plus one more transition
        rows = np.flatnonzero(n < remaining)
        if len(rows):
            q = np.maximum((n[rows] - 1) // self.EVERY, 0)  # each such leaf's last sample
            last, s_last = w[rows, q], sl[rows, q]
            back = np.where((q > 0)[:, None], w[rows, np.maximum(q - 1, 0)], prev[rows])
            ahead = np.maximum(sampled[None, :] / self.EVERY - q[:, None], 0.0)
            pts, s_on = _straight_ahead(last, last - back, s_last, (s_last - s0[rows]) / (q + 1), ahead)
            on = sampled[None, :] >= n[rows, None]
            w[rows] = np.where(on[..., None], pts, w[rows])
            sl[rows] = np.where(on, s_on, sl[rows])
            tot[rows] += self.forced
        valid = sampled[None, :] < remaining[:, None]
        e = w - tgt.at(sl.ravel()).reshape(sl.shape + (2,))
        tot += self.EVERY * ((e[..., 0] * e[..., 0] + e[..., 1] * e[..., 1]) * valid).sum(axis=1)
        return tot, n

    def _straight_on(self, errs, sl, world, s0, prev, frames) -> float:
        """Cumulative error of a stretch (``errs``, ``sl``, ``world`` as :meth:`stretch`, from
        ``s0``/``prev``) that ends before ``frames``, carried on to ``frames`` straight ahead
        at its own speed (:func:`_straight_ahead`)."""
        n = len(errs)
        back = world[-2] if n > 1 else prev
        ahead = np.arange(1, frames - n + 1, dtype=float)[None]
        pts, s = _straight_ahead(world[-1:], (world[-1] - back)[None], sl[-1:], np.array([(sl[-1] - s0) / n]), ahead)
        return float(errs[-1] + np.sum((pts[0] - self.tgt.at(s[0])) ** 2))

    def candidates(self, c, f, first_dwell, n, run_end):
        """Transitions leaving clip c in the window after frame f (indices into its _Out)."""
        o = self.out.get(c)
        if o is None:
            return None, np.zeros(0, dtype=int)
        lo = min(f + first_dwell, run_end)
        hi = max(min(f + self.Wn, f + n, run_end), lo)
        a, b = np.searchsorted(o.i, [lo, hi + 1])
        return o, np.arange(a, b)

    def search(self, c, f, pl, s0, prev, remaining, first_dwell, run_of=None):
        """Best error over the horizon and the first transition of that walk (None: continue)."""
        k = self.k
        errs, sl, world = self.stretch(c, f, pl, s0, prev, remaining, run_of)
        n = len(errs)
        run_end = _run_end(self.clips[c], f if run_of is None else run_of)
        best = errs[-1] if n == remaining and n else np.inf
        first = None
        o, sel1 = self.candidates(c, f, first_dwell, n, run_end)
        for q in sel1:
            m = int(o.i[q] - f)
            if m > n:
                break
            e_here = (errs[m - 1] if m > 0 else 0.0) + o.cost[q]
            if e_here >= best:
                continue  # bound: this branch already costs more than the best walk
            p_here = world[m - 1] if m > 0 else prev
            s_here = sl[m - 1] if m > 0 else s0
            t = o.items[q]
            npl = compose(pl, Placement(t.theta, t.tx, t.tz))
            # second level: the destination played on, or left again within its window
            rem = remaining - m
            e2, sl2, w2 = self.stretch(t.b, t.j - k + 1, npl, s_here, p_here, rem, t.j + 1)
            n2 = len(e2)
            if n2 == 0:
                continue
            sub = e_here + (e2[-1] if n2 == rem else self._straight_on(e2, sl2, w2, s_here, p_here, rem) + self.forced)
            o2, sel2 = self.candidates(t.b, t.j - k + 1, k + self.dw, n2, _run_end(self.clips[t.b], t.j + 1))
            if len(sel2):
                m2 = o2.i[sel2] - (t.j - k + 1)
                ok = (m2 > 0) & (m2 <= n2)
                sel2, m2 = sel2[ok], m2[ok]
            if len(sel2):
                acc = e_here + e2[m2 - 1] + o2.cost[sel2]
                live = acc < min(best, sub)
                if np.any(live):
                    sel2, m2, acc = sel2[live], m2[live], acc[live]
                    tot, _ = self.leaves(o2, sel2, npl, sl2[m2 - 1], w2[m2 - 1], rem - m2)
                    sub = min(sub, float((acc + tot).min()))
            if sub < best:
                best, first = sub, t
        return best, first

    def start(self, start_facing):
        """The best first clip and frame, placed on the target's start along its tangent:
        every kept clip at a frame each second of its runs, scored over the horizon."""
        tgt, target, H = self.tgt, self.target, self.H
        start_pt = tgt.raw[0]
        h0 = target.heading(np.array([target.domain[0]]))[0]
        best = None
        for c, cl in self.clips.items():
            for s, e in cl.runs:
                # frames that leave the run a whole horizon (or, in a shorter run, its first):
                # scored per frame over a few frames before the run's end, a start looked
                # free of error whatever the target, and the walk began on a forced transition
                for f in range(s, max(s + 1, e - H + 1), max(1, int(self.fps))):
                    th = h0 - cl.heading[f]
                    cc, ss = np.cos(th), np.sin(th)
                    x, z = cl.traj[f]
                    pl = Placement(th, float(start_pt[0] - (cc * x + ss * z)),
                                   float(start_pt[1] - (-ss * x + cc * z)))
                    errs, _, _ = self.stretch(c, f, pl, 0.0, start_pt, H)
                    if len(errs) == 0:
                        continue
                    score = errs[-1] / len(errs)
                    if start_facing is not None:
                        score += self.facing_weight * _angle(cl.facing[f] + h0 - start_facing) ** 2 / len(errs)
                    if best is None or score < best[0]:
                        best = (score, c, f, pl)
        if best is None:
            raise MotionGraphError("no clip of the graph can start the walk")
        return best[1:]

    def walk(self, *, pull, start_facing, max_frames, overrun: float = 0.0) -> Plan:
        """Search, commit the first transition of the best walk, repeat until the walk's arc
        length reaches the target's plus ``overrun`` metres."""
        tgt, k, fps = self.tgt, self.k, self.fps
        limit = max_frames if max_frames is not None else int(20 * fps + 3 * fps * (tgt.length + overrun))
        c, f, pl = self.start(start_facing)
        start_pl = pl
        pieces = []
        piece_start = f
        pending = None
        s_walk, prev, total_err, frames = 0.0, tgt.raw[0].copy(), 0.0, 0
        first_dwell = 0
        while s_walk < tgt.length + overrun:
            if frames > limit:
                raise MotionGraphError(f"planning stopped after {frames} frames without reaching the end of the "
                                       f"{tgt.length:.1f} m curve")
            clip = self.clips[c]
            tgt.anchor(s_walk, prev, clip.heading[min(f, len(clip.heading) - 1)] + pl.theta, pull)
            _, t = self.search(c, f, pl, s_walk, prev, self.H, first_dwell)
            if t is None:
                # continue for a second (or to the end of the curve)
                errs, sl, world = self.stretch(c, f, pl, s_walk, prev, max(1, int(fps)))
                if len(errs) == 0:
                    raise MotionGraphError(f"dead end in clip {self.library.clips[c].name} at frame {f}")
                total_err += errs[-1]
                s_walk, prev = sl[-1], world[-1]
                f += len(errs)
                frames += len(errs)
                first_dwell = max(0, first_dwell - len(errs))
                continue
            m = t.i - f
            if m > 0:
                errs, sl, world = self.stretch(c, f, pl, s_walk, prev, m)
                total_err += errs[-1]
                s_walk, prev = sl[-1], world[-1]
            pieces.append(Piece(c, piece_start, t.i, pending))
            pl = compose(pl, Placement(t.theta, t.tx, t.tz))
            e2, sl2, w2 = self.stretch(t.b, t.j - k + 1, pl, s_walk, prev, k, t.j + 1)
            total_err += e2[-1]
            s_walk, prev = sl2[-1], w2[-1]
            frames += m + k
            c, f = t.b, t.j + 1
            piece_start, pending = f, t
            first_dwell = self.dw
        pieces.append(Piece(c, piece_start, max(f, piece_start + 1), pending))
        return Plan(pieces, start_pl, total_err, s_walk)


class _RandomSearch(_Search):
    """:class:`RandomGraphPlanner`'s search: a uniform choice among the transitions in the window
    and playing on."""

    def __init__(self, *args, seed, **kwargs):
        super().__init__(*args, seed=seed, **kwargs)
        self.rng = np.random.default_rng(seed)

    def search(self, c, f, pl, s0, prev, remaining, first_dwell, run_of=None):
        errs, _, _ = self.stretch(c, f, pl, s0, prev, remaining, run_of)
        run_end = _run_end(self.clips[c], f if run_of is None else run_of)
        o, sel = self.candidates(c, f, first_dwell, len(errs), run_end)
        sel = [q for q in sel if int(o.i[q] - f) <= len(errs)]
        options = len(sel) + (1 if len(errs) == remaining or not sel else 0)
        k = int(self.rng.integers(options))
        return 0.0, (o.items[sel[k]] if k < len(sel) else None)
