"""Spacetime refinement of solved legs (Gleicher 2001 section 5's spacetime alternative to
per-frame IK, in the spirit of Lee and Shin's smooth displacement maps): Levenberg-Marquardt
over rotation-vector offsets of hip, knee and ankle on every frame, with a banded Jacobian
(:class:`SpacetimeRefiner`), and its local use on a path edit's fastest frames (:func:`calm_peaks`).

Shapes: motions (T, J) frames by joints; targets (T, F, 3) metres, NaN where a joint is
free; accelerations in m/s^2 from second differences of world positions. The per-frame
solver it refines is :mod:`motiongraph.solve`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from . import metrics, quat
from .blas import one_thread
from .constraints import target_errors
from .errors import MotionGraphError
from .kinematics import bone_offsets, subtree
from .util import is_real, is_whole

if TYPE_CHECKING:
    from .solve import SolveResult

#: times the capture's largest joint acceleration past which a path edit's leg joints are
#: refined locally (:func:`calm_peaks`): x1.5 time stretches of walks with long strides
#: (a giant walk at 60 and 120 fps, a masculine walk at 30) reached 1.53-1.56x, the knee
#: whipped as a nearly straight leg let its toe go to catch up the longer stride
CALM = 1.4
#: seconds a refined window reaches beyond the frames that pass :data:`CALM` on each side
CALM_PAD = 0.25
#: :class:`SpacetimeRefiner`'s weight on the plants (per metre of error) in a window. The refinement
#: lets a toe start a few millimetres early in the frame it is let go (largest plant error
#: over the edits it calms: 3-9 mm, 10.5 mm on a held-out strut); 10 holds them within 5 mm
#: but leaves a held-out walk's x1.5 stretch at 1.76x (1.10x with 3)
CALM_HOLD = 3.0
#: frames at each inner end of a refined window held exactly as solved, so it joins the
#: rest of the motion with the solved positions and velocities
CALM_EDGE = 2


#: residual values the Levenberg-Marquardt Jacobian evaluates at once (its perturbed offsets
#: batched: a 61-frame window's 54 evaluations in one call, not 54 calls of Python overhead)
JACOBIAN_BATCH = 2_000_000


def _levenberg_marquardt(residuals, row_frame: np.ndarray, frames: int, per_frame: int, *,
                         iterations: int = 30, reach: int = 1, step: float = 1e-6,
                         damping: float = 1e-3, tol: float = 1e-5) -> np.ndarray:
    """Minimise ``|residuals(x)|^2`` over ``x`` (frames * per_frame,), starting at 0
    (``residuals`` takes a batch (B, n) of offsets too, giving (B, R)), where
    residual row ``i`` depends only on the variables of frames ``row_frame[i] - reach`` to
    ``row_frame[i] + reach``. The Jacobian then comes from ``(2 reach + 1) per_frame``
    evaluations (columns ``2 reach + 1`` frames apart never share a row, so they are
    perturbed together, and evaluated as batches), and each step is one banded Cholesky solve
    of the damped normal equations (:func:`scipy.linalg.solveh_banded`). Stops after ``iterations`` Jacobians or when a step lowers the cost by less
    than a ``tol`` share."""
    from scipy.sparse import csr_matrix
    from scipy.linalg import solveh_banded
    n = frames * per_frame
    span = 2 * reach + 1
    x = np.zeros(n)
    r = residuals(x)
    cost = float(r @ r)
    lam = damping
    groups = [(f0, v, np.arange(f0, frames, span) * per_frame + v)
              for f0 in range(span) for v in range(per_frame)]
    groups = [g for g in groups if len(g[2])]
    g_f0 = np.array([g[0] for g in groups], dtype=int)
    g_v = np.array([g[1] for g in groups], dtype=int)
    # the perturbed evaluations run as batches of at most JACOBIAN_BATCH residual values
    batch = max(1, min(len(groups), JACOBIAN_BATCH // max(len(r), 1)))
    for _ in range(iterations):
        rows, cols, vals = [], [], []
        for b0 in range(0, len(groups), batch):
            chunk = groups[b0:b0 + batch]
            xp = np.repeat(x[None], len(chunk), axis=0)
            for k, (_f0, _v, idx) in enumerate(chunk):
                xp[k, idx] += step
            D = (residuals(xp) - r) / step
            k, nz = np.nonzero(D)                          # (perturbed group, residual row)
            f0 = g_f0[b0:b0 + batch][k]
            cf = f0 + span * np.round((row_frame[nz] - f0) / span).astype(int)   # the column's frame
            ok = (cf >= 0) & (cf < frames) & (np.abs(cf - row_frame[nz]) <= reach)
            rows.append(nz[ok])
            cols.append(cf[ok] * per_frame + g_v[b0:b0 + batch][k[ok]])
            vals.append(D[k[ok], nz[ok]])
        Jm = csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(len(r), n))
        A = (Jm.T @ Jm).tocoo()
        g = Jm.T @ r
        # the normal equations are banded: a residual joins the variables of 2 reach + 1
        # frames, so A joins those of 4 reach + 1 (a symmetric banded solve, LAPACK's pbsv)
        u = (2 * reach + 1) * per_frame - 1
        band = np.zeros((u + 1, n))
        up = A.row <= A.col
        if np.any(A.col[up] - A.row[up] > u):          # cannot happen: the Jacobian keeps to reach
            raise MotionGraphError("refine: the normal equations are not banded as the residuals declare")
        np.add.at(band, (u + A.row[up] - A.col[up], A.col[up]), A.data[up])
        diag = band[u].copy()
        scale = np.maximum(diag, 1e-9)
        improved, rel = False, 0.0
        for _try in range(8):
            band[u] = diag + lam * scale
            dx = solveh_banded(band, -g, check_finite=False)
            r_new = residuals(x + dx)
            c_new = float(r_new @ r_new)
            if c_new < cost:
                rel = (cost - c_new) / max(cost, 1e-300)
                x, r, cost, improved = x + dx, r_new, c_new, True
                lam = max(lam / 3.0, 1e-9)
                break
            lam *= 10.0
        if not improved or rel < tol:
            break
    return x


#: the weight of ``refine``'s penalty on accelerations above what a joint had (per m/frame^2
#: at 30 fps). Measured (``benchmarks/edit_quality.py --all --refine``, 80 edits; 99th
#: percentile at or below per-frame IK's / largest acceleration lower / drift no worse than
#: the capture's of 70): 1 -> 74 / 59 / 64, 1.5 -> 79 / 63 / 65, 2 -> 79 / 63 / 64 (slowest
#: edit 28 s), 3 -> 77 / 61 / 63, 6 -> 66 / 39 / 66; on the held-out Xia clips (30 edits)
#: 1.5 and 2 keep the 99th percentile at or below per-frame IK's on all 30 (3: 28) and drift
#: at most 0.14-0.18 cm (3: 0.45)
REFINE_EXCESS = 1.5


@dataclass(frozen=True)
class SpacetimeRefiner:
    """Optional spacetime refinement of a solved motion (:meth:`refine`).

    Minimises, over small rotation-vector offsets of hip, knee and ankle on all frames,
    ``|constraint error|^2 + smooth * |second difference of the knee, ankle and toe
    displacements|^2`` (metres per frame squared), a displacement being the change from
    ``reference`` (the unconstrained edit; default the solved motion itself), so the swing
    keeps its captured arc and only what the constraints add is smoothed (Lee and Shin's
    smooth displacement maps, as a spacetime least squares), plus ``excess * |acceleration
    above what the joint had|`` (a softplus of each knee, ankle and toe acceleration over the
    lower of the unconstrained edit's and the per-frame IK's on that frame): the displacement
    term alone pulls the legs back towards the raw edit's accelerations, which on a foot the
    IK has planted is the skate's, and raised the 99th-percentile acceleration above
    per-frame IK's on 19 of 80 shipped edits (1 with it, by under 0.5%, which ``no_worse`` mends; :data:`REFINE_EXCESS`). Solved by Levenberg-Marquardt
    (:func:`_levenberg_marquardt`): a
    residual touches the leg joints of at most three frames, so the Jacobian is banded, found
    by finite differences over interleaved column groups, and each step is one banded
    solve. It trades a little constraint accuracy for smoother legs where per-frame IK leaves
    a kink.

    Parameters
    ----------
    smooth : weight on the second differences of the displacements (per m/frame^2 at 30 fps).
    excess : weight on accelerations above what each joint had (:data:`REFINE_EXCESS`).
    iterations : Levenberg-Marquardt Jacobians at most.
    tol : the share of the cost a step must lower it by to go on.
    hold : the weight on the constraint error (per metre).
    no_worse : where the refined motion's 99th percentile of each frame's largest joint
        acceleration is above the solved one's, it is solved again with the excess weight
        doubled, up to :data:`NO_WORSE_TRIES` times, and the try with the lowest kept.

    References
    ----------
    M. Gleicher, "Motion Path Editing", I3D 2001, section 5 (a spacetime solve in place of
    per-frame IK); J. Lee, S. Y. Shin, SIGGRAPH 1999 (smooth displacement maps).
    """

    smooth: float = 0.3
    excess: float = REFINE_EXCESS
    iterations: int = 30
    tol: float = 1e-2
    hold: float = 3.0
    no_worse: bool = True

    def __post_init__(self):
        for name in ("smooth", "excess", "tol", "hold"):
            v = getattr(self, name)
            if not (is_real(v) and v >= 0):
                raise MotionGraphError(f"SpacetimeRefiner: {name} must be a finite value >= 0, got {v!r}")
        it = self.iterations
        if not is_whole(it) or it < 0:
            raise MotionGraphError(f"SpacetimeRefiner: iterations must be a whole number >= 0, got {it!r}")

    def refine(self, result: SolveResult, *, joints, targets, reference=None, keep=None) -> SolveResult:
        """``result`` (a :class:`~motiongraph.solve.SolveResult`) refined towards ``targets``
        (T, F, 3) of ``joints``; ``reference``: the unconstrained edit the displacements are
        measured from (default the solved motion itself); ``keep`` (T,) bool: frames left
        exactly as solved (their offsets held at zero), e.g. a window's edges where it joins
        the rest of a motion (:func:`calm_peaks`)."""
        with one_thread():            # its many small banded solves: see motiongraph.blas
            return _refine(result, joints=joints, targets=targets, smooth=self.smooth, excess=self.excess,
                           iterations=int(self.iterations), tol=self.tol, reference=reference, keep=keep,
                           hold=self.hold, no_worse=bool(self.no_worse))


def _refine(result, *, joints, targets, smooth, excess, iterations, tol, reference, keep, hold, no_worse):
    """:meth:`SpacetimeRefiner.refine` with the refiner's parameters, checked there."""
    m = result.motion
    sk = m.skeleton
    T = m.num_frames
    legs = list(sk.legs.values())
    leg_joints = [j for leg in legs for j in (leg.hip, leg.knee, leg.ankle)]
    watch = [j for leg in legs for j in (leg.knee, leg.ankle, leg.toe)]
    J = len(leg_joints)
    targets = np.asarray(targets, float)
    has = np.all(np.isfinite(targets), axis=-1)
    base = m.rotations
    w = np.sqrt(smooth) * (m.fps / 30.0) ** 2
    stay = 0.02                                        # per radian of offset
    if keep is None:
        free_frames = np.ones((T, 1, 1))
    else:
        keep = np.asarray(keep, dtype=bool)
        if keep.shape != (T,):
            raise MotionGraphError(f"refine: keep: expected ({T},) frames, got {keep.shape}")
        free_frames = (~keep).astype(float)[:, None, None]

    def offsets(x):
        return x.reshape(x.shape[:-1] + (T, J, 3)) * free_frames

    def pose(x):
        rot = np.array(base)
        rot[:, leg_joints] = quat.mul(base[:, leg_joints], quat.exp(offsets(x)))
        return m.with_(rotations=rot)

    # Only the legs move: their pelvis frames are computed once, and each evaluation runs
    # forward kinematics down the two leg chains alone (hip, knee, ankle, toe).
    g = m.fk()
    chains_ok = all(sk.parents[leg.knee] == leg.hip and sk.parents[leg.ankle] == leg.knee
                    and sk.parents[leg.toe] == leg.ankle for leg in legs)
    col = {j: n for n, j in enumerate(leg_joints)}
    need = sorted(set(int(j) for j in joints) | set(watch))
    # the legs' chains level by level (hips, knees, ankles, toes), their parents' world
    # frames, and each level's bone offsets (legs, 3), or (T, legs, 3) where bones stretch
    chain = [[leg.hip for leg in legs], [leg.knee for leg in legs], [leg.ankle for leg in legs],
             [leg.toe for leg in legs]]
    pars = [sk.parents[leg.hip] for leg in legs]
    chain_rot, chain_pos = g.rotations[:, pars], g.positions[:, pars]
    chain_off = []
    for level in chain:
        offs = [bone_offsets(sk, j, m.stretch) for j in level]
        chain_off.append(np.stack(offs) if all(o.ndim == 1 for o in offs)
                         else np.stack([np.broadcast_to(o, (T, 3)) for o in offs], axis=1))

    def leg_positions(x):
        """Positions (..., T, len(need), 3) of the constrained and watched joints for
        offsets x (..., n): one set of offsets, or a batch (the Jacobian's columns)."""
        if not chains_ok:
            if x.ndim == 1:
                return pose(x).positions[:, need]
            return np.stack([pose(xi).positions[:, need] for xi in x])
        L = quat.mul(base[:, leg_joints], quat.exp(offsets(x)))
        shape = L.shape[:-2] + (len(legs), 3)
        out = {}
        rot, pos = chain_rot, chain_pos                 # every leg at once, down its chain: (T, legs, .)
        for n, level in enumerate(chain):
            pos = pos + quat.mul_vec(rot, chain_off[n])
            if n < len(chain) - 1:
                rot = quat.mul(rot, L[..., [col[j] for j in level], :])
                for k, j in enumerate(level):
                    out[j] = np.broadcast_to(pos, shape)[..., k, :]     # the hip: the same for every offset
            else:
                for k, j in enumerate(level):
                    out[j] = pos[..., k, :]
        return np.stack([out[j] for j in need], axis=-2)

    at = {j: n for n, j in enumerate(need)}
    ci = [at[int(j)] for j in joints]
    wi = [at[j] for j in watch]

    # smoothness of the change the refinement makes, not of the motion itself: a penalty on
    # the legs' own acceleration would flatten every swing and drag the feet on the floor
    q0 = None

    def residuals(x):
        """The residual vector (..., R) of offsets x (..., n)."""
        p = leg_positions(x)
        e = hold * (p[..., ci, :] - aim) * has[..., None]
        q = p[..., wi, :] - q0
        d2 = q[..., 2:, :, :] - 2 * q[..., 1:-1, :, :] + q[..., :-2, :, :]
        acc = w * d2                                    # m/frame^2 at 30 fps, whatever the rate
        # a displacement growing linearly costs no acceleration: a small pull towards the
        # per-frame IK pose keeps unconstrained stretches (and the clip's ends) where they were
        # and a free foot may not sink below its per-frame IK height (no dragged swings)
        sink = lift * np.maximum(h_ik - p[..., fi, 1], 0.0) * free
        pw = p[..., wi, :]
        a = quat.length(pw[..., 2:, :, :] - 2 * pw[..., 1:-1, :, :] + pw[..., :-2, :, :])
        over = w_excess * soft_k * np.logaddexp(0.0, (a - a_ref) / soft_k)
        lead = x.shape[:-1]
        return np.concatenate([v.reshape(lead + (-1,)) for v in (e, acc, stay * x, sink, over)], axis=-1)

    aim = np.where(has[..., None], targets, 0.0)
    q0 = (reference if reference is not None else m).positions[:, watch]
    # the acceleration (m/frame^2) each watched joint may keep on each frame: the lower of
    # the unconstrained edit's and the per-frame IK's, so refinement only takes peaks down
    a_ref = np.minimum(np.linalg.norm(np.diff(q0, 2, axis=0), axis=-1),
                       np.linalg.norm(np.diff(m.positions[:, watch], 2, axis=0), axis=-1))
    soft_k = max(0.2 * float(np.median(a_ref)), 1e-12)            # the softplus's knee
    w_excess = excess * (m.fps / 30.0) ** 2                        # per m/frame^2 at 30 fps
    feet = [j for leg in legs for j in (leg.ankle, leg.toe)]
    fi = [at[j] for j in feet]
    h_ik = m.positions[:, feet, 1]
    planted = np.zeros((T, len(feet)), dtype=bool)
    for k, j in enumerate(joints):
        if int(j) in feet:
            planted[:, feet.index(int(j))] |= has[:, k]
    free = ~planted
    lift = 3.0

    nF, nW = len(joints), len(watch)
    row_frame = np.r_[np.repeat(np.arange(T), nF * 3), np.repeat(np.arange(1, T - 1), nW * 3),
                      np.repeat(np.arange(T), J * 3), np.repeat(np.arange(T), len(feet)),
                      np.repeat(np.arange(1, T - 1), nW)]
    x = _levenberg_marquardt(residuals, row_frame, T, J * 3, iterations=iterations, tol=tol)
    out = pose(x)
    if no_worse:
        # the 99th percentile of the frames' largest joint acceleration no higher than the
        # per-frame solve's: else solved again with the excess weighing twice as much (from
        # the start: continued from where it got to, the solve stays near its first answer),
        # and the lowest of the tries kept
        ceiling = _p99_accel(m)
        best = (_p99_accel(out), out)
        for _ in range(NO_WORSE_TRIES):
            if best[0] <= ceiling or w_excess <= 0.0:
                break
            w_excess *= 2.0
            again = pose(_levenberg_marquardt(residuals, row_frame, T, J * 3, iterations=iterations, tol=tol))
            best = min(best, (_p99_accel(again), again), key=lambda b: b[0])
        out = best[1]
    from .solve import SolveResult        # solve imports this module
    return SolveResult(out, *target_errors(out, joints, targets))



#: the refiner :func:`calm_peaks` uses on its windows: the plants held with :data:`CALM_HOLD`,
#: no second try (each window is kept only where it calms the legs)
_CALM_REFINER = SpacetimeRefiner(hold=CALM_HOLD, no_worse=False)

#: how many times :class:`SpacetimeRefiner` doubles its excess weight where its result's 99th-percentile
#: acceleration is above the per-frame solve's (a backwards walk straightened at 30 fps:
#: 35.66 against 35.57 m/s^2 at 1.5)
NO_WORSE_TRIES = 2


def _p99_accel(motion) -> float:
    """The 99th percentile (m/s^2) of each frame's largest joint acceleration
    (:func:`motiongraph.metrics.pops`)."""
    return float(np.percentile(metrics.pops(motion).per_frame, 99))


def _leg_accelerations(motion, joints) -> np.ndarray:
    """(T, K) acceleration (m/s^2, second differences) of ``joints``, 0 on the end frames."""
    p = motion.positions[:, joints]
    out = np.zeros(p.shape[:2])
    if len(p) >= 3:
        out[1:-1] = np.linalg.norm(p[2:] - 2 * p[1:-1] + p[:-2], axis=-1) * motion.fps ** 2
    return out


class CalmWindows(NamedTuple):
    """Frame windows ``(start, stop)`` a solve was refined on (:func:`calm_peaks`) and the
    frames (K,) in them whose leg accelerations called for it."""

    windows: tuple
    frames: np.ndarray


def calm_peaks(result: SolveResult, *, joints, targets, reference, limit: float,
               pad: float = CALM_PAD, skip=None) -> tuple:
    """``result`` with its legs refined (:class:`SpacetimeRefiner`) on short windows around the frames
    where a knee, ankle or toe accelerates faster than ``limit`` (m/s^2) and faster than in
    ``reference`` (the unconstrained edit, (T, ...) Motion) on that frame: what per-frame IK
    added there, not the motion's own; frames ``skip`` (K,) and their neighbours are never
    refined for (a clip's own pose jumps, :func:`motiongraph.metrics.jumps`, which an edit
    keeps: CMU's T-pose first frame). Each window reaches ``pad`` seconds beyond those
    frames (overlapping windows merge); its :data:`CALM_EDGE` frames at each inner end stay
    as solved, so every other frame is ``result``'s exactly. A window is kept only where its
    fastest joint from the knees down is slower than before.

    Returns ``(SolveResult, CalmWindows)``; the result keeps ``result``'s reach, crouch and
    stretch reports, its errors measured again against ``targets`` (T, F, 3)."""
    if not (np.isfinite(limit) and limit > 0):
        raise MotionGraphError(f"calm_peaks: limit must be a positive acceleration in m/s^2, got {limit}")
    m = result.motion
    T = m.num_frames
    if reference.num_frames != T:
        raise MotionGraphError(f"calm_peaks: reference: expected {T} frames like the result, got {reference.num_frames}")
    targets = np.asarray(targets, dtype=float)
    if targets.shape != (T, len(joints), 3):
        raise MotionGraphError(f"calm_peaks: targets: expected ({T}, {len(joints)}, 3), got {targets.shape}")
    watch = [j for leg in m.skeleton.legs.values() for j in (leg.knee, leg.ankle, leg.toe)]
    none = CalmWindows((), np.zeros(0, dtype=int))
    if not watch or T < 3:
        return result, none
    a = _leg_accelerations(m, watch)
    fast = np.any(a > limit, axis=1)
    if skip is not None and len(skip):                  # the clip's own pose jumps and their neighbours
        fast[np.clip(np.add.outer(np.asarray(skip, dtype=int), [-1, 0, 1]).ravel(), 0, T - 1)] = False
    if not fast.any():
        return result, none
    a0 = _leg_accelerations(reference, watch)
    hot = np.flatnonzero(fast & np.any((a > limit) & (a > a0), axis=1))
    if not len(hot):
        return result, none
    n = max(int(round(pad * m.fps)), CALM_EDGE + 2)
    windows = []
    for f in hot:
        a_, b_ = max(0, int(f) - n), min(T, int(f) + n + 1)
        if windows and a_ <= windows[-1][1]:
            windows[-1] = (windows[-1][0], b_)
        else:
            windows.append((a_, b_))
    below = subtree(m.skeleton, [leg.knee for leg in m.skeleton.legs.values()])   # what a leg's refinement moves
    rot = m._rotations_copy()
    kept = []
    for a_, b_ in windows:
        keep = np.zeros(b_ - a_, dtype=bool)
        if a_ > 0:
            keep[:CALM_EDGE] = True
        if b_ < T:
            keep[-CALM_EDGE:] = True
        piece = result._replace(motion=m[a_:b_], max_error=0.0, errors=result.errors[a_:b_])
        done = _CALM_REFINER.refine(piece, joints=joints, targets=targets[a_:b_], reference=reference[a_:b_],
                                    keep=keep)
        # kept only where it lowers the window's fastest leg joint (the refinement's penalty is
        # soft: a held-out walk x1.5 at 24 fps, its knee calmed, had its toe 2% faster)
        if _leg_accelerations(done.motion, below)[1:-1].max() < _leg_accelerations(piece.motion, below)[1:-1].max():
            rot[a_:b_] = done.motion.rotations
            kept.append((a_, b_))
    if not kept:
        return result, none
    hot = hot[np.any([(hot >= a_) & (hot < b_) for a_, b_ in kept], axis=0)]
    out = m._derive(rotations=rot)
    max_error, err = target_errors(out, joints, targets)
    return result._replace(motion=out, max_error=max_error, errors=err), CalmWindows(tuple(kept), hot)
