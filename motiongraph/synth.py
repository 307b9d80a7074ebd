"""Synthesis along a target curve: plan, assemble, path-edit onto the curve, clean up.

1. :func:`motiongraph.planner.plan` finds a walk through the library's pruned graph whose
   path follows the target (Kovar et al. 2002, section 4);
2. :func:`motiongraph.blend.assemble` places each clip by path alignment and blends the
   transitions;
3. the result is path-edited onto the target in arc-length timing (Gleicher 2001,
   equation 1), and
4. every footplant, including those across seams, is re-established by the constraint
   solver (each plant moved at one instant, heel and toe together).
"""
from __future__ import annotations

import time
from collections import Counter

import numpy as np

from . import metrics
from .blend import assemble
from .constraints import Footplants
from .edit import factor
from .planner import plan
from .solve import edit_with_constraints

__all__ = ["synthesize"]


def synthesize(library, curve, *, seed: int = 0, categories=None, clean: bool = True, instant: str = "middle",
               **plan_options):
    """A motion following ``curve`` (a :class:`~motiongraph.path.Path`, e.g. from
    :func:`motiongraph.curves.load_curve`) built from ``library``.

    Returns ``(motion, report)``; the report (a dict) lists the clips and transitions
    used, the path deviation, footplant drift, pops, frames and time taken.
    """
    t0 = time.perf_counter()
    p = plan(library, curve, categories=categories, seed=seed, **plan_options)
    t_plan = time.perf_counter() - t0
    asm = assemble(library.clips, p.pieces, k=library.window, start=p.start, name="synthesized")
    fp0 = library.clips[0].footplants
    fp = Footplants(fp0.joints, fp0.legs, fp0.roles, asm.contacts, library.fps)
    f = factor(asm.motion)
    t1 = time.perf_counter()
    if clean:
        res = edit_with_constraints(f, curve, timing="arclength", instant=instant, footplants=fp)
        motion, cerr = res.motion, res.max_error
    else:
        from .edit import apply_path
        motion, cerr = apply_path(f, curve, timing="arclength"), float("nan")
    t_edit = time.perf_counter() - t1
    elapsed = time.perf_counter() - t0
    follow = metrics.path_following(motion, curve)
    drift = metrics.footplant_drift(motion)
    pops = metrics.pops(motion)
    raw_follow = metrics.path_following(asm.motion, curve)
    used = Counter(library.clips[pc.clip].name for pc in p.pieces)
    transitions = [{"from": library.clips[pc.transition.a].name, "frame": pc.transition.i,
                    "to": library.clips[pc.transition.b].name, "to_frame": pc.transition.j,
                    "cost_m": round(pc.transition.cost, 4)} for pc in p.pieces if pc.transition is not None]
    from .planner import _facing
    from .path import fit_path
    out_fit = fit_path(motion)
    face = _facing(motion, out_fit.path.heading(out_fit.u))
    facings = {"start_deg": round(float(np.degrees(face[0])), 2), "end_deg": round(float(np.degrees(face[-1])), 2)}
    for key, want in (("start", plan_options.get("start_facing")), ("end", plan_options.get("end_facing"))):
        if want is not None:
            facings[f"{key}_error_deg"] = round(float(np.degrees(np.angle(np.exp(1j * (face[0 if key == 'start' else -1]
                                                                                    - want))))), 2)
    report = {
        "frames": motion.num_frames, "seconds": round(motion.duration, 3), "fps": motion.fps,
        "target_length_m": round(curve.length, 3), "walk_length_m": round(p.length, 3),
        "clips_used": dict(used), "pieces": len(p.pieces), "transitions": transitions,
        "cyclic_repeats": sum(1 for tr in transitions if tr["from"] == tr["to"]),
        "path_deviation_m": {"mean": round(follow.mean, 4), "p95": round(follow.p95, 4), "max": round(follow.max, 4),
                             "coverage": round(follow.coverage, 4), "fallback_m": round(follow.fallback, 4)},
        "planned_deviation_m": {"mean": round(raw_follow.mean, 4), "p95": round(raw_follow.p95, 4)},
        "footplant_drift_cm": {"mean": round(drift.mean, 3), "p95": round(drift.p95, 3), "plants": len(drift.values)},
        "foot_skate_cm_s": round(metrics.foot_skate(motion), 3), "skate_ratio": round(metrics.skate_ratio(motion), 4),
        "max_accel_m_s2": round(pops.max, 2), "max_accel_frame": pops.frame,
        "constraint_error_mm": round(1000 * cerr, 3) if np.isfinite(cerr) else None,
        "facing": facings,
        "seed": seed, "time_s": {"total": round(elapsed, 3), "plan": round(t_plan, 3), "edit_and_clean": round(t_edit, 3)},
        "output_fps_per_s": round(motion.num_frames / max(elapsed, 1e-9), 1),
    }
    return motion, report
