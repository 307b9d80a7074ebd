"""Synthesis along a target curve: plan, assemble, path-edit onto the curve, clean up.

1. **Plan.** Two planners, chosen per library (``planner="auto"``):

   - ``"gait"`` (:mod:`motiongraph.steer`): where the library's walking clips of one style
     form a gait family that turns both ways (:mod:`motiongraph.gait`), a turning rate is
     chosen for every gait cycle by a bounded search against the target, and the cycles
     are blended at equal phase;
   - ``"graph"`` (:mod:`motiongraph.planner`): Kovar, Gleicher and Pighin's search over the
     pruned motion graph's transitions (section 4), for libraries without a turning family.

2. **Assemble.** Clips (or cycles) are placed by path alignment from the target's start,
   along its initial heading, and blended at the seams; the walk stops where its arc
   length reaches the target's. With ``raw=True`` this walk is returned as planned, its
   seams cleaned by the footplant solver but without a path edit, so it can be laid over
   the curve and judged on its own.
3. **Path edit** onto the target in arc-length timing (Gleicher 2001, equation 1), and
4. **cleanup**: every footplant is re-established by the constraint solver (each plant
   moved at one instant, heel and toe together).

Every report has a ``plan`` section measuring the walk as planned (before the path edit)
against the target (:func:`motiongraph.metrics.plan_quality`).
"""
from __future__ import annotations

import time
from collections import Counter

import numpy as np

from . import metrics
from .blend import assemble
from .constraints import Footplants
from .edit import factor
from .errors import MotionGraphError
from .path import check_path
from .solve import cleanup, edit_with_constraints
from .util import is_real, is_whole

__all__ = ["synthesize", "PLANNERS"]

PLANNERS = ("auto", "gait", "graph")
_FAMILY_MIN_TURN = np.radians(10.0)   # rad/m each way for the gait planner to be chosen


def _gait_family(library, categories, styles):
    if styles is not None and len(styles) != 1:
        return None
    fam = library.family(styles[0] if styles else None, categories)
    if fam is None:
        return None
    rates = fam.step_rates                               # the rates the planner offers steps at
    if rates.min() > -_FAMILY_MIN_TURN or rates.max() < _FAMILY_MIN_TURN:
        return None
    return fam


def _plan_gait(library, fam, curve, seed, planner, progress=None):
    from .path import trim_to_length
    p = planner.plan(fam, curve, seed=seed, progress=progress)
    r = fam.render(p.cycles, p.weights, start=p.start, heading=p.heading, name="synthesized")
    n = trim_to_length(r.motion, curve.length)
    m = r.motion[:n]
    used = int(r.slot[:n].max()) + 1
    captured = p.captured[:used]
    switches = int(np.sum(~captured[1:]))
    src = Counter(library.clips[fam.clip[c]].name for c in np.unique(r.cycle[:n]))
    rates = fam.step_rates
    info = {"planner": "gait", "style": fam.style, "family_cycles": fam.num_cycles,
            "turning_range_deg_per_m": [round(float(np.degrees(rates.min())), 1),
                                        round(float(np.degrees(rates.max())), 1)],
            "steps": used, "captured_steps": int(captured.sum()), "family_switches": switches,
            "seconds_between_switches": round(m.duration / max(switches, 1), 3),
            "single_cycle_frame_share": round(float(r.single[:n].mean()), 4),
            "pieces": 1, "seconds_per_piece": round(m.duration, 3), "transition_blend_frame_share": 0.0}
    return m, r.contacts[:n], dict(src), [], info, p.length


def _plan_graph(library, curve, seed, categories, planner, styles, start_facing, end_facing):
    from .path import trim_to_length
    p = planner.plan(library, curve, categories=categories, styles=styles, seed=seed, start_facing=start_facing,
                     end_facing=end_facing)
    asm = assemble(library.clips, p.pieces, k=library.window, start=p.start, name="synthesized")
    used = Counter(library.clips[pc.clip].name for pc in p.pieces)
    transitions = [{"from": library.clips[pc.transition.a].name, "frame": pc.transition.i,
                    "to": library.clips[pc.transition.b].name, "to_frame": pc.transition.j,
                    "cost_m": round(pc.transition.cost, 4)} for pc in p.pieces if pc.transition is not None]
    n = trim_to_length(asm.motion, curve.length)
    m, contacts, blended = asm.motion[:n], asm.contacts[:n], asm.blended[:n]
    info = {"planner": "graph", "pieces": len(p.pieces), "seconds_per_piece": round(m.duration / len(p.pieces), 3),
            "transition_blend_frame_share": round(float(blended.mean()), 4)}
    return m, contacts, dict(used), transitions, info, p.length


def _reach_report(res) -> dict | None:
    """How far the constraint solver went to keep the plants (``../DESIGN``: the edit's
    reach): the deepest pelvis drop (m), the largest bone lengthening (a share), and the
    frames whose plants stayed out of reach with how far they were missed (m)."""
    if res is None:
        return None
    return {"pelvis_drop_max_m": round(float(res.crouch.depth), 4),
            "deep_crouch_frames": int(len(res.crouch.frames)),
            "stretch_max": round(float(res.stretch.amount), 4), "stretched_frames": int(len(res.stretch.frames)),
            "out_of_reach_frames": int(len(res.reach.frames)), "missed_max_m": round(float(res.reach.missed), 4)}


#: metres: the plan's mean local shape deviation from the curve past which the report warns
#: (the synthesis benchmark's target for the planner: on smooth curves and zig-zags the gait
#: planner keeps 1-7 cm; a circle of half a metre, or corners every metre, 40-50 cm)
PLAN_SHAPE_WARN = 0.15


def plan_warnings(report: dict) -> list:
    """One-line warnings from a synthesis report: a plan that could not follow the curve's
    shape (its turns tighter than the library's walks turn), and plants the final cleanup
    kept only by a deep crouch or missed."""
    out = []
    p = report["plan"]
    shape = p["shape_deviation_m"]["mean"]
    if shape > PLAN_SHAPE_WARN:
        turning = p["target_turning_deg_per_m"]
        if p.get("planner") == "graph":     # no turning range to blame: the transitions found no closer walk
            why = (f"the motion graph's transitions offer no closer walk (the curve turns {turning:.0f} deg/m on "
                   f"average; the gait planner, --planner gait, steers closer where the library has walks and "
                   f"left and right turns of one style)")
        else:
            why = f"the curve turns tighter than the library's walks can (on average {turning:.0f} deg/m)"
        out.append(f"the walk as planned departs from the curve's shape by {100 * shape:.0f} cm on average: {why}; "
                   f"the path edit bends the walk onto it and the feet may slide (footplant drift "
                   f"{report['footplant_drift_cm']['mean']:.2f} cm)")
    r = report.get("reach")
    if r and r["out_of_reach_frames"]:
        n = r["out_of_reach_frames"]
        whose = "1 frame's" if n == 1 else f"{n} frames'"
        out.append(f"{whose} footplants are out of reach, missed by up to {100 * r['missed_max_m']:.1f} cm")
    if r and r["deep_crouch_frames"]:
        n = r["deep_crouch_frames"]
        out.append(f"{n} frame{'s crouch' if n != 1 else ' crouches'} to keep the footplants (the pelvis lowered "
                   f"up to {100 * r['pelvis_drop_max_m']:.0f} cm)")
    return out


def synthesize(library, curve, *, seed: int = 0, categories=None, styles=None, start_facing: float | None = None,
               end_facing: float | None = None, planner="auto", clean: bool = True, instant: str = "middle",
               raw: bool = False, progress=None):
    """A motion following ``curve`` (a :class:`~motiongraph.path.Path`, e.g. from
    :func:`motiongraph.curves.load_curve`) built from ``library``.

    ``categories``, ``styles``: the clips the walk may use (default: all). ``start_facing``,
    ``end_facing``: headings (radians, 0 = +Z, positive to the left) the body should face
    at the ends, asked of the motion-graph planner (:meth:`GraphPlanner.plan
    <motiongraph.planner.GraphPlanner.plan>`). ``planner`` is ``"auto"`` (the gait
    planner where the library has a walking family turning both ways and no facing
    conditions are asked, else the graph planner), ``"gait"`` or ``"graph"`` with their
    default parameters, or a planner object with its own: a :class:`motiongraph.steer.Planner`
    (gait) or a :class:`motiongraph.planner.GraphPlanner` (graph; its
    :class:`~motiongraph.planner.RandomGraphPlanner` is the baseline of random
    transitions). ``raw=True`` returns the walk as planned (seams cleaned, no path edit).
    ``progress(metres, length)`` is called while the gait planner runs.

    Returns ``(motion, report)``; the report (a dict) lists the clips and transitions
    used, the plan's own measures, the path deviation, footplant drift, pops, the end gap,
    frames and time taken, and ``warnings`` (:func:`plan_warnings`).
    """
    from .planner import GraphPlanner
    from .steer import Planner
    if isinstance(planner, (Planner, GraphPlanner)):
        chosen = planner
        planner = "gait" if isinstance(planner, Planner) else "graph"
    elif isinstance(planner, str) and planner in PLANNERS:
        chosen = None
    else:
        raise MotionGraphError(f"planner: expected one of {', '.join(PLANNERS)}, a steer.Planner or a "
                               f"planner.GraphPlanner, got {planner!r}")
    from .library import expect_library
    expect_library(library)
    check_path(curve, "curve")
    if not is_whole(seed) or not 0 <= int(seed) < 2 ** 63:
        raise MotionGraphError(f"seed: expected a whole number from 0, got {seed!r}")
    for key, v in (("start_facing", start_facing), ("end_facing", end_facing)):
        if v is not None and not is_real(v):
            raise MotionGraphError(f"{key}: expected a heading in radians, got {v!r}")
    categories = [categories] if isinstance(categories, str) else categories
    styles = [styles] if isinstance(styles, str) else styles
    for what, asked, have in (("category", categories, library.categories),
                              ("style", styles, library.styles)):
        unknown = sorted(set(asked or ()) - set(have))
        if unknown:
            raise MotionGraphError(f"no clips of {what} {', '.join(map(repr, unknown))} in the library "
                                   f"(it has {', '.join(have)})")
    t0 = time.perf_counter()
    fam = None
    if planner != "graph":
        faced = start_facing is not None or end_facing is not None
        fam = None if (faced and planner == "auto") else _gait_family(library, categories, styles)
        if fam is None and planner == "gait":
            raise MotionGraphError("the library has no gait family that turns both ways (walks and left and "
                                   "right turns of one style); use planner 'graph'")
    if fam is not None:
        planned, contacts, used, transitions, info, walk_len = _plan_gait(library, fam, curve, seed,
                                                                          chosen or Planner(), progress)
    else:
        planned, contacts, used, transitions, info, walk_len = _plan_graph(
            library, curve, seed, categories, chosen or GraphPlanner(), styles, start_facing, end_facing)
    t_plan = time.perf_counter() - t0
    fp0 = library.clips[0].footplants
    fp = Footplants(fp0.joints, fp0.legs, fp0.roles, contacts, library.fps)
    plan_q = metrics.plan_quality(planned, curve)
    t1 = time.perf_counter()
    if raw:
        res = cleanup(planned, fp) if clean else None
        motion = res.motion if res is not None else planned
        cerr = res.max_error if res is not None else float("nan")
    elif clean:
        res = edit_with_constraints(factor(planned), curve, timing="arclength", instant=instant, footplants=fp)
        motion, cerr = res.motion, res.max_error
    else:
        from .edit import apply_path
        motion, cerr = apply_path(factor(planned), curve, timing="arclength"), float("nan")
    t_edit = time.perf_counter() - t1
    elapsed = time.perf_counter() - t0
    follow = metrics.path_following(motion, curve)
    drift = metrics.footplant_drift(motion)
    pops = metrics.pops(motion)
    from .path import fit_path
    from .planner import _facing
    out_fit = fit_path(motion)
    face = _facing(motion, out_fit.path.heading(out_fit.u))
    facings = {"start_deg": round(float(np.degrees(face[0])), 2), "end_deg": round(float(np.degrees(face[-1])), 2)}
    for key, want in (("start", start_facing), ("end", end_facing)):
        if want is not None:
            got = face[0 if key == "start" else -1]
            facings[f"{key}_error_deg"] = round(float(np.degrees(np.angle(np.exp(1j * (got - want))))), 2)
    plan_section = {**plan_q.as_dict(), **info, "seconds": round(planned.duration, 3)}
    report = {
        "frames": motion.num_frames, "seconds": round(motion.duration, 3), "fps": motion.fps,
        "raw": bool(raw), "planner": info["planner"],
        "target_length_m": round(curve.length, 3), "walk_length_m": round(walk_len, 3),
        "clips_used": used, "pieces": info["pieces"], "transitions": transitions,
        "cyclic_repeats": sum(1 for tr in transitions if tr["from"] == tr["to"]),
        "plan": plan_section,
        "path_deviation_m": {"mean": round(follow.mean, 4), "p95": round(follow.p95, 4), "max": round(follow.max, 4),
                             "coverage": round(follow.coverage, 4), "fallback_m": round(follow.fallback, 4)},
        "end_gap_m": round(metrics.end_gap(motion, curve), 4),
        "planned_deviation_m": plan_section["deviation_m"],
        "footplant_drift_cm": {"mean": round(drift.mean, 3), "p95": round(drift.p95, 3), "plants": len(drift.values)},
        "foot_skate_cm_s": round(metrics.foot_skate(motion), 3), "skate_ratio": round(metrics.skate_ratio(motion), 4),
        "max_accel_m_s2": round(pops.max, 2), "max_accel_frame": pops.frame,
        "constraint_error_mm": round(1000 * cerr, 3) if np.isfinite(cerr) else None,
        "reach": _reach_report(res if clean else None),
        "facing": facings,
        "seed": seed, "time_s": {"total": round(elapsed, 3), "plan": round(t_plan, 3), "edit_and_clean": round(t_edit, 3)},
        "output_fps_per_s": round(motion.num_frames / max(elapsed, 1e-9), 1),
    }
    report["warnings"] = plan_warnings(report)
    return motion, report
