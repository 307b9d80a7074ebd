"""Transition-quality benchmark: how clean are transitions, for our method and for others.

For a fixed, deterministic set of transitions of a library (its best cross-clip ones and
cyclic repeats, or a user's list as CSV ``clip,frame,clip,frame``) each method builds
the same stretch of motion, a second of clip A, the transition, a second of clip B:

1. ``naive splice``: cut and concatenate, B where it was captured;
2. ``aligned splice``: B placed by the 2D alignment, so position and heading are continuous;
3. ``aligned + blend``: Kovar et al.'s blend over the transition window;
4. ``ours``: aligned + blend + the constraint solver on the footplants carried through;
5. ``inertialization``: B aligned, the offsets of pose and velocity at the switch decayed by
   a critically damped spring (half-life 0.1 s), as motion-matching systems do;
6. ``inertialization + cleanup``: the same, then our constraint solver, so the solver is
   compared like with like.

Measures (per method, averaged over transitions): footplant drift of the plants spanning
the seam, foot skate and skate ratio; joint acceleration and jerk at the seam over the
clips' own 99th percentile; root velocity jump at the seam; pose error over the window
against the nearest captured continuation (A's or B's aligned frames, whichever is
nearer), as L2Q (global quaternions), L2P (global positions normalised by the library's
std) and NPSS (earth mover's distance of normalised power spectra), in the spirit of the
LaFAN1 in-betweening benchmark; the same against a held-out capture that no method is
built from (the nearest window of a third clip to A's, aligned onto it); path following
of synthesised walks; time per transition.
"""
from __future__ import annotations

import csv
import json
import time

import numpy as np

from . import metrics, quat
from .blend import Piece, Placement, apply_2d, assemble
from .constraints import Footplants, drop_short_plants
from .errors import LibraryError, MotionGraphError
from .graph import Transition, alignment, window_features
from .kinematics import local_from_world_root, root_world
from .util import MAX_TEXT_BYTES, read_regular
from .solve import cleanup
from .util import atomic_write_text, make_folder

__all__ = ["METHODS", "select_transitions", "read_transition_csv", "run", "write_report"]

METHODS = ("naive splice", "aligned splice", "aligned + blend", "ours", "inertialization",
           "inertialization + cleanup")


# -- transitions -------------------------------------------------------------------
def select_transitions(library, n: int = 40, cyclic: int = 10) -> list:
    """The ``n`` lowest-cost cross-clip transitions and ``cyclic`` lowest-cost cyclic repeats
    of the pruned graph, with a second of context on both sides."""
    G = library.graph()
    ctx = int(library.fps)
    ts = [d["transition"] for *_, d in G.edges(data=True) if d["kind"] == "transition"]
    ok = [t for t in ts if t.i >= ctx and t.j + 1 + ctx <= library.clips[t.b].num_frames]
    cross = sorted((t for t in ok if t.a != t.b), key=lambda t: (t.cost, t.a, t.i, t.b, t.j))
    loops = sorted((t for t in ok if t.a == t.b), key=lambda t: (t.cost, t.a, t.i, t.b, t.j))
    # spread over clip pairs: at most two per pair
    picked, per_pair = [], {}
    for t in cross:
        key = (t.a, t.b)
        if per_pair.get(key, 0) < 2:
            picked.append(t)
            per_pair[key] = per_pair.get(key, 0) + 1
        if len(picked) >= n:
            break
    return picked + loops[:cyclic]


def read_transition_csv(library, path) -> list:
    """Transitions from a CSV of ``clip,frame,clip,frame`` rows (clip names or indices; an
    optional header), aligned with the library's window."""
    names = {c.name: n for n, c in enumerate(library.clips)}
    k = library.window
    root_and_below = np.arange(library.skeleton.root, library.skeleton.num_joints)
    out = []
    feats = {}  # window features of each clip named, computed once
    try:
        rows = list(csv.reader(read_regular(path, MAX_TEXT_BYTES, "CSV of transitions").decode("utf-8", "replace")
                               .splitlines()))
    except csv.Error as e:
        raise MotionGraphError(f"{path}: not a CSV file ({e})") from None
    except OSError as e:
        raise MotionGraphError(f"{path}: cannot read ({e.strerror or e})") from None
    for n, r in enumerate(rows):
        if not r or not "".join(r).strip():
            continue
        if n == 0 and not r[1].strip().lstrip("-").isdigit():
            continue  # header
        if len(r) < 4:
            raise MotionGraphError(f"{path}:{n + 1}: expected clip,frame,clip,frame")
        try:
            a = names[r[0].strip()] if r[0].strip() in names else int(r[0])
            b = names[r[2].strip()] if r[2].strip() in names else int(r[2])
            i, j = int(r[1]), int(r[3])
        except (ValueError, KeyError):
            raise MotionGraphError(f"{path}:{n + 1}: unknown clip or frame in {','.join(r)!r}") from None
        if not (0 <= a < len(library.clips) and 0 <= b < len(library.clips)):
            raise MotionGraphError(f"{path}:{n + 1}: no clip {r[0]!r} or {r[2]!r} in the library")
        na, nb = library.clips[a].num_frames, library.clips[b].num_frames
        if not (1 <= i <= na - k and k - 1 <= j <= nb - 2):
            raise MotionGraphError(f"{path}:{n + 1}: frames out of range (1..{na - k} and {k - 1}..{nb - 2})")
        for c in (a, b):
            if c not in feats:
                feats[c] = window_features(library.clips[c].motion.positions, k, root_and_below)
        fa, fb = feats[a], feats[b]
        th, tx, tz = alignment(fa, i, fb, j - k + 1)
        from .graph import distance_block
        cost = float(distance_block(fa, fb)[i, j - k + 1])
        out.append(Transition(a, i, b, j, cost, th, tx, tz))
    if not out:
        raise MotionGraphError(f"{path}: no transitions listed")
    return out


# -- methods -----------------------------------------------------------------------
def _context(library, t):
    ctx = int(library.fps)
    s0 = max(0, t.i - ctx)
    e1 = min(library.clips[t.b].num_frames, t.j + 1 + ctx)
    return s0, e1


def _splice(library, t, aligned: bool):
    """A[s0:i], then B[j-k+1:e1] (placed by the alignment or where it was captured)."""
    k = library.window
    s0, e1 = _context(library, t)
    A, B = library.clips[t.a].motion, library.clips[t.b].motion
    sk = library.skeleton
    qa, pa = root_world(sk, A.rotations[s0:t.i], A.root_translation[s0:t.i])
    sl = slice(t.j - k + 1, e1)
    qb, pb = root_world(sk, B.rotations[sl], B.root_translation[sl])
    if aligned:
        qb, pb = apply_2d(Placement(t.theta, t.tx, t.tz), qb, pb)
    rot = np.concatenate([A.rotations[s0:t.i], B.rotations[sl]])
    lq, lp = local_from_world_root(sk, rot[0], np.concatenate([qa, qb]), np.concatenate([pa, pb]))
    rot = np.array(rot)
    rot[:, sk.root] = lq
    c = drop_short_plants(np.concatenate([library.clips[t.a].footplants.contacts[s0:t.i],
                                          library.clips[t.b].footplants.contacts[sl]]), library.fps)
    return A.with_(rotations=rot, root_translation=lp), c, t.i - s0


def _blend(library, t):
    s0, e1 = _context(library, t)
    asm = assemble(library.clips, [Piece(t.a, s0, t.i), Piece(t.b, t.j + 1, e1, t)], k=library.window)
    return asm.motion, asm.contacts, t.i - s0


def _spring(x0, v0, t, half_life):
    """Critically damped spring decaying offset ``x0`` (with velocity ``v0``) over times t."""
    y = 2.0 * np.log(2.0) / half_life
    shape = (-1,) + (1,) * (np.ndim(x0))
    tt = np.asarray(t).reshape(shape)
    return (x0 + (v0 + x0 * y) * tt) * np.exp(-y * tt)


def _inertialize(library, t, half_life: float = 0.1):
    """B aligned, the switch's offsets decayed (pose by rotation vectors, root by position)."""
    m, c, seam = _splice(library, t, aligned=True)
    fps = library.fps
    rot = np.array(m.rotations)
    sk = library.skeleton
    # offsets at the switch: A extrapolated one frame vs B's first frame; velocity offsets too
    qa1, qa0 = rot[seam - 1], rot[seam - 2]
    qb0, qb1 = rot[seam], rot[seam + 1]
    a_next = quat.mul(qa1, quat.mul(quat.inv(qa0), qa1))  # constant-velocity extrapolation
    off = quat.log(quat.mul(a_next, quat.inv(qb0)))        # (J, 3) rotation offset to add to B
    va = quat.log(quat.mul(qa1, quat.inv(qa0))) * fps
    vb = quat.log(quat.mul(qb1, quat.inv(qb0))) * fps
    n = len(rot) - seam
    tt = np.arange(n) / fps
    dec = _spring(off, va - vb, tt, half_life)              # (n, J, 3)
    rot[seam:] = quat.mul(quat.exp(dec), rot[seam:])
    # the root: its rotation offset is in `dec` (the root joint's local rotation); its world
    # position gets the offset between A's extrapolated position and B's first, decayed too
    rq, rp = root_world(sk, m.rotations, m.root_translation)
    p_next = 2 * rp[seam - 1] - rp[seam - 2]
    poff = p_next - rp[seam]
    pvel = (rp[seam - 1] - rp[seam - 2]) * fps - (rp[seam + 1] - rp[seam]) * fps
    rp = np.array(rp)
    rp[seam:] = rp[seam:] + _spring(poff, pvel, tt, half_life)
    new_q, _ = root_world(sk, rot, m.root_translation)
    _, lp = local_from_world_root(sk, rot[0], new_q, rp)
    out = m.with_(rotations=quat.normalize(rot), root_translation=lp)
    return out, c, seam


def _ours(library, t):
    m, c, seam = _blend(library, t)
    fp0 = library.clips[0].footplants
    fp = Footplants(fp0.joints, fp0.legs, fp0.roles, c, library.fps)
    return cleanup(m, fp).motion, c, seam


def _inertialize_clean(library, t):
    m, c, seam = _inertialize(library, t)
    fp0 = library.clips[0].footplants
    fp = Footplants(fp0.joints, fp0.legs, fp0.roles, c, library.fps)
    return cleanup(m, fp).motion, c, seam


_BUILDERS = {
    "naive splice": lambda lib, t: _splice(lib, t, aligned=False),
    "aligned splice": lambda lib, t: _splice(lib, t, aligned=True),
    "aligned + blend": _blend,
    "ours": _ours,
    "inertialization": _inertialize,
    "inertialization + cleanup": _inertialize_clean,
}


# -- measures ------------------------------------------------------------------------
def _captured_references(library, t):
    """A's captured continuation and B's aligned window, world poses (k frames each)."""
    k = library.window
    A, B = library.clips[t.a].motion, library.clips[t.b].motion
    ga = A.fk()
    gb = B.fk()
    a = (ga.rotations[t.i:t.i + k], ga.positions[t.i:t.i + k])
    q = quat.yaw_mul(t.theta, gb.rotations[t.j - k + 1:t.j + 1])
    p = quat.yaw_rotate(t.theta, gb.positions[t.j - k + 1:t.j + 1]) + np.array([t.tx, 0.0, t.tz])
    return a, (q, p)


def _held_out_reference(library, t, feats):
    """World poses (k frames) of the window of a clip other than A and B nearest to A's
    window at ``i`` (Kovar's aligned distance), aligned onto it; None with no third clip."""
    from .graph import distance_block
    k = library.window
    fa = feats[t.a]
    at = slice(t.i, t.i + 1)
    one = type(fa)(fa.xz[at], fa.y[at], fa.centroid[at], fa.sq[at], fa.k, fa.sq_ground[at])
    best = None
    for c, fc in enumerate(feats):
        if c in (t.a, t.b) or fc is None:
            continue
        d = distance_block(one, fc)[0]
        w = int(np.argmin(d))
        if best is None or d[w] < best[0]:
            best = (float(d[w]), c, w)
    if best is None:
        return None
    _, c, w = best
    th, tx, tz = alignment(fa, t.i, feats[c], w)
    g = library.clips[c].motion.fk()
    q = quat.yaw_mul(th, g.rotations[w:w + k])
    p = quat.yaw_rotate(th, g.positions[w:w + k]) + np.array([tx, 0.0, tz])
    return q, p


def _npss(x, y):
    """NPSS between feature sequences (T, D): power-weighted EMD of normalised spectra."""
    px = np.abs(np.fft.rfft(x - x.mean(0), axis=0)) ** 2
    py = np.abs(np.fft.rfft(y - y.mean(0), axis=0)) ** 2
    w = py.sum(0)
    nx_ = px / np.maximum(px.sum(0), 1e-12)
    ny_ = py / np.maximum(py.sum(0), 1e-12)
    emd = np.abs(np.cumsum(nx_, 0) - np.cumsum(ny_, 0)).sum(0)
    return float(np.sum(emd * w) / max(w.sum(), 1e-12))


def _pose_errors(library, t, m, seam, pos_std, references=None):
    k = library.window
    g = m.fk()
    r0 = library.skeleton.root  # the static frame above the root carries no motion
    q, p = g.rotations[seam:seam + k, r0:], g.positions[seam:seam + k, r0:]
    best = None
    for rq, rp in (references if references is not None else _captured_references(library, t)):
        rq, rp = rq[:, r0:], rp[:, r0:]
        q1 = quat.canonical(q)
        q2 = quat.canonical(rq)
        l2q = float(np.mean(np.linalg.norm((q1 - q2).reshape(len(q1), -1), axis=1)))
        l2p = float(np.mean(np.linalg.norm(((p - rp) / pos_std).reshape(len(p), -1), axis=1)))
        npss = _npss(q1.reshape(len(q1), -1), q2.reshape(len(q2), -1))
        if best is None or l2p < best[1]:
            best = (l2q, l2p, npss)
    return best


def _seam_measures(m, seam, k, p99_acc, p99_jerk):
    P = m.positions
    fps = m.fps
    lo, hi = max(2, seam - 2), min(len(P) - 2, seam + k + 2)
    acc = np.linalg.norm(P[2:] - 2 * P[1:-1] + P[:-2], axis=-1) * fps ** 2          # (T-2, J)
    jerk = np.linalg.norm(P[3:] - 3 * P[2:-1] + 3 * P[1:-2] - P[:-3], axis=-1) * fps ** 3
    a = acc[lo - 1:hi - 1].max()
    j = jerk[lo - 2:hi - 2].max()
    root = P[:, m.skeleton.root]
    v = np.diff(root, axis=0) * fps
    dv = np.linalg.norm(np.diff(v, axis=0), axis=-1)[lo - 1:hi - 1].max()
    return a / p99_acc, j / p99_jerk, float(dv)


def _own_percentiles(library):
    accs, jerks = [], []
    for c in library.clips:
        P = c.motion.positions
        fps = c.motion.fps
        accs.append((np.linalg.norm(P[2:] - 2 * P[1:-1] + P[:-2], axis=-1) * fps ** 2).max(1))
        jerks.append((np.linalg.norm(P[3:] - 3 * P[2:-1] + 3 * P[1:-2] - P[:-3], axis=-1) * fps ** 3).max(1))
    return float(np.percentile(np.concatenate(accs), 99)), float(np.percentile(np.concatenate(jerks), 99))


def _seam_drift(m, seam, k):
    d = metrics.footplant_drift(m)
    vals = [v for v, (_, a, b) in zip(d.values, d.plants) if a < seam + k and b > seam]
    return vals


def run(library, *, transitions=None, quick: bool = False, curves=None, seed: int = 0) -> dict:
    """Every method on every transition; returns a dict of all numbers."""
    trans = transitions if transitions is not None else select_transitions(library, n=12 if quick else 40,
                                                                            cyclic=4 if quick else 10)
    if not trans:
        raise LibraryError("the library has no transitions to benchmark")
    k = library.window
    p99_acc, p99_jerk = _own_percentiles(library)
    allpos = np.concatenate([c.motion.positions - c.motion.positions[:, library.skeleton.root:library.skeleton.root + 1]
                             * np.array([1, 0, 1]) for c in library.clips])
    pos_std = np.maximum(allpos.reshape(len(allpos), -1).std(0).reshape(allpos.shape[1:]), 0.01)
    pos_std = pos_std[library.skeleton.root:]
    per = {m: [] for m in METHODS}
    examples = {}
    root_and_below = np.arange(library.skeleton.root, library.skeleton.num_joints)
    feats = [window_features(c.motion.positions, k, root_and_below) for c in library.clips]
    for n, t in enumerate(trans):
        held = _held_out_reference(library, t, feats)
        for name in METHODS:
            t0 = time.perf_counter()
            m, contacts, seam = _BUILDERS[name](library, t)
            dt = time.perf_counter() - t0
            acc, jerk, dv = _seam_measures(m, seam, k, p99_acc, p99_jerk)
            l2q, l2p, npss = _pose_errors(library, t, m, seam, pos_std)
            hq, hp, hn = (_pose_errors(library, t, m, seam, pos_std, [held]) if held is not None
                          else (float("nan"),) * 3)
            per[name].append({"transition": n, "drift_cm": _seam_drift(m, seam, k),
                              "l2q_held_out": hq, "l2p_held_out": hp, "npss_held_out": hn,
                              "skate_cm_s": metrics.foot_skate(m), "skate_ratio": metrics.skate_ratio(m),
                              "accel_over_p99": float(acc), "jerk_over_p99": float(jerk), "root_dv_m_s": dv,
                              "l2q": l2q, "l2p": l2p, "npss": npss, "time_s": dt,
                              "seconds_out": m.duration})
            if n == 0:
                examples[name] = (m, seam)
    summary = {}
    for name, rows in per.items():
        drift = np.array([v for r in rows for v in r["drift_cm"]])
        summary[name] = {
            "drift_mean_cm": float(drift.mean()) if len(drift) else float("nan"),
            "drift_p95_cm": float(np.percentile(drift, 95)) if len(drift) else float("nan"),
            "skate_cm_s": float(np.mean([r["skate_cm_s"] for r in rows])),
            "skate_ratio": float(np.mean([r["skate_ratio"] for r in rows])),
            "accel_over_p99": float(np.mean([r["accel_over_p99"] for r in rows])),
            "accel_over_p99_max": float(np.max([r["accel_over_p99"] for r in rows])),
            "jerk_over_p99": float(np.mean([r["jerk_over_p99"] for r in rows])),
            "root_dv_m_s": float(np.mean([r["root_dv_m_s"] for r in rows])),
            "l2q": float(np.mean([r["l2q"] for r in rows])), "l2p": float(np.mean([r["l2p"] for r in rows])),
            "npss": float(np.mean([r["npss"] for r in rows])),
            "l2q_held_out": float(np.nanmean([r["l2q_held_out"] for r in rows])),
            "l2p_held_out": float(np.nanmean([r["l2p_held_out"] for r in rows])),
            "npss_held_out": float(np.nanmean([r["npss_held_out"] for r in rows])),
            "ms_per_transition": 1000 * float(np.mean([r["time_s"] for r in rows])),
            "ms_per_output_second": 1000 * float(np.sum([r["time_s"] for r in rows]) /
                                                 max(np.sum([r["seconds_out"] for r in rows]), 1e-9)),
        }
    # captured clips' own drift, for reference
    own = np.concatenate([metrics.footplant_drift(c.motion).values for c in library.clips])
    # path following of synthesised walks (ours, and without cleanup)
    from .curves import load_curve
    from .synth import synthesize
    follow = {}
    for spec in (curves or (["circle:radius=5"] if quick else ["circle:radius=5", "figure8:radius=5",
                                                                "wander:length=80,seed=3"])):
        curve = load_curve(spec)
        for name, opts in (("ours", {}), ("aligned + blend", {"clean": False})):
            mo, rep = synthesize(library, curve, seed=seed, **opts)
            f = metrics.path_following(mo, curve)
            d = metrics.footplant_drift(mo)
            follow.setdefault(spec, {})[name] = {"dev_mean_cm": 100 * f.mean, "dev_p95_cm": 100 * f.p95,
                                                 "coverage": f.coverage, "drift_mean_cm": d.mean,
                                                 "drift_p95_cm": d.p95, "time_s": rep["time_s"]["total"]}
    return {"transitions": [t._asdict() for t in trans], "summary": summary, "per_transition": per,
            "captured_drift_cm": {"mean": float(own.mean()), "p95": float(np.percentile(own, 95))},
            "reference": {"accel_p99_m_s2": p99_acc, "jerk_p99_m_s3": p99_jerk},
            "path_following": follow, "_examples": examples,
            "library": {"clips": len(library.clips), "frames": int(sum(c.num_frames for c in library.clips)),
                        "fps": library.fps}}


# -- report ------------------------------------------------------------------------------
_FAMILIES = [
    ("Footplants (plants spanning the seam)", [("drift_mean_cm", "drift mean (cm)"), ("drift_p95_cm", "drift p95 (cm)"),
                                              ("skate_cm_s", "foot skate (cm/s)"), ("skate_ratio", "skate ratio")]),
    ("Pops at the seam (over the clips' own 99th percentile)", [("accel_over_p99", "accel / p99"),
                                                                ("accel_over_p99_max", "worst accel / p99"),
                                                                ("jerk_over_p99", "jerk / p99"),
                                                                ("root_dv_m_s", "root velocity jump (m/s)")]),
    ("Pose error over the window vs the nearest captured continuation", [("l2q", "L2Q"), ("l2p", "L2P"),
                                                                         ("npss", "NPSS")]),
    ("Pose error over the window vs a held-out capture (a third clip's nearest window, used by no method)",
     [("l2q_held_out", "L2Q"), ("l2p_held_out", "L2P"), ("npss_held_out", "NPSS")]),
    ("Time", [("ms_per_transition", "ms per transition"), ("ms_per_output_second", "ms per output second")]),
]


def _table(summary, cols):
    head = "| method | " + " | ".join(c[1] for c in cols) + " |"
    sep = "|---|" + "---:|" * len(cols)
    lines = [head, sep]
    for name in METHODS:
        s = summary[name]
        lines.append(f"| {name} | " + " | ".join(f"{s[c[0]]:.3f}" for c in cols) + " |")
    return "\n".join(lines)


def write_report(result: dict, folder) -> dict:
    """``report.md``, ``results.json`` and PNG plots (when matplotlib is installed) in ``folder``."""
    folder = make_folder(folder)
    s = result["summary"]
    md = ["# Transition quality", "",
          f"{len(result['transitions'])} transitions of a {result['library']['clips']}-clip library "
          f"({result['library']['frames']} frames at {result['library']['fps']:g} fps), each method on the same "
          "second of clip A, transition, second of clip B. Lower is better everywhere.", "",
          f"Captured clips' own footplant drift: {result['captured_drift_cm']['mean']:.2f} cm mean, "
          f"{result['captured_drift_cm']['p95']:.2f} cm p95. Clips' own 99th percentile of joint acceleration "
          f"{result['reference']['accel_p99_m_s2']:.0f} m/s^2, of jerk {result['reference']['jerk_p99_m_s3']:.0f} m/s^3.", ""]
    for title, cols in _FAMILIES:
        md += [f"## {title}", "", _table(s, cols), ""]
    md += ["## Path following (synthesised walks)", "",
           "| curve | method | deviation mean (cm) | deviation p95 (cm) | coverage | drift mean (cm) | drift p95 (cm) |",
           "|---|---|---:|---:|---:|---:|---:|"]
    for spec, rows in result["path_following"].items():
        for name, r in rows.items():
            md.append(f"| {spec} | {name} | {r['dev_mean_cm']:.2f} | {r['dev_p95_cm']:.2f} | {r['coverage']:.3f} | "
                      f"{r['drift_mean_cm']:.2f} | {r['drift_p95_cm']:.2f} |")
    md += ["", "## Where ours wins and loses", ""]
    for key, label in (("drift_mean_cm", "footplant drift"), ("accel_over_p99", "seam acceleration"),
                       ("l2p", "L2P"), ("l2p_held_out", "L2P against a held-out capture"),
                       ("ms_per_transition", "time")):
        vals = {m: s[m][key] for m in METHODS if np.isfinite(s[m][key])}
        best = min(vals, key=vals.get)
        md.append(f"- {label}: best is **{best}** ({vals[best]:.3f}); ours {s['ours'][key]:.3f}.")
    md += ["", "L2Q, L2P and NPSS compare the window with captured frames (A's continuation or B's aligned "
           "window, whichever is nearer); an aligned splice *is* B's captured window, so it scores zero "
           "there while popping at the seam. The held-out columns compare with a capture no method is built "
           "from. Read them together with the pop and footplant columns. Plots are on a log scale, so every "
           "method can be read beside the naive splice.", ""]
    pics = _plots(result, folder)
    if pics:
        md += ["## Plots", ""] + [f"![{p.stem}]({p.name})" for p in pics]
    atomic_write_text(folder / "report.md", "\n".join(md) + "\n")
    clean = {k: v for k, v in result.items() if not k.startswith("_")}
    atomic_write_text(folder / "results.json", json.dumps(clean, indent=1, default=float) + "\n")
    return {"report": folder / "report.md", "json": folder / "results.json", "plots": pics}


def _plots(result, folder):
    from . import viz
    if not viz.available():
        return []
    plt = viz._plt()
    from .util import atomic_write_bytes
    import io
    out = []
    s = result["summary"]
    keys = [("drift_mean_cm", "drift mean (cm)"), ("accel_over_p99", "seam accel / p99"),
            ("root_dv_m_s", "root velocity jump (m/s)"), ("l2p_held_out", "L2P vs held-out capture")]
    fig, axes = plt.subplots(1, len(keys), figsize=(4.4 * len(keys), 3.4), dpi=100)
    colours = ["#999999", "#7799cc", "#55aa88", "#d62728", "#cc9944", "#aa66aa"]
    for ax, (key, label) in zip(axes, keys):
        vals = np.array([s[m][key] if np.isfinite(s[m][key]) else 0.0 for m in METHODS])
        floor = max(vals.max(), 1e-9) * 1e-3       # zero drawn at a thousandth of the largest, on a log axis
        ax.bar(range(len(METHODS)), np.maximum(vals, floor), color=colours[:len(METHODS)])
        ax.set_yscale("log")
        for x, v in enumerate(vals):
            ax.text(x, max(v, floor), f"{v:.2g}", ha="center", va="bottom", fontsize=6)
        ax.set_xticks(range(len(METHODS)))
        ax.set_xticklabels([m.replace(" + ", "+\n").replace(" ", "\n", 1) for m in METHODS], fontsize=6)
        ax.set_title(label + " (log)", fontsize=9)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    out.append(atomic_write_bytes(folder / "metrics.png", buf.getvalue()))
    ex = result.get("_examples", {})
    if ex:
        fig, axes = plt.subplots(1, len(METHODS), figsize=(3.2 * len(METHODS), 3.4), dpi=100)
        for ax, name in zip(axes, METHODS):
            m, seam = ex[name]
            legs = m.skeleton.legs
            centre = m.positions[seam, m.skeleton.root][[0, 2]]
            for leg, col in (("left", "#d62728"), ("right", "#2ca02c")):
                p = m.positions[:, legs[leg].toe][:, [0, 2]] - centre
                ax.plot(p[:, 0], p[:, 1], color=col, lw=1)
                ax.scatter(p[seam:seam + 10, 0], p[seam:seam + 10, 1], s=6, color="black")
            ax.set_title(name, fontsize=9)
            ax.set_aspect("equal", adjustable="datalim")
        fig.suptitle("toe trajectories seen from above; black: the transition window", fontsize=9)
        fig.tight_layout()
        buf = io.BytesIO()
        fig.savefig(buf, format="png")
        plt.close(fig)
        out.append(atomic_write_bytes(folder / "feet_at_seam.png", buf.getvalue()))
    return out
