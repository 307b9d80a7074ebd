"""Synthesis on the shipped library, each stage judged on its own, against baselines in the
same run.

**The plan** (the walk as planned: placed from the curve's start, blended, no path edit),
measured with :func:`motiongraph.metrics.plan_quality`, for four planners:

- ``ours``: the gait planner (a turning rate per step, :mod:`motiongraph.steer`);
- ``random``: the same family, a random option every step;
- ``straight``: the same family offered only straight walking (a straight walk, bent onto
  the curve by the path edit);
- ``graph``: the motion-graph planner (Kovar et al. 2002 transitions, as before);
- ``graph random``: the same graph, start and blending, a random transition (or playing on)
  at every step: what the graph planner's search must beat.

Targets (issue "Steering"): turn agreement >= 90% of clear turns; residual bend <=
max(4 deg/m, 0.35 x the target's turning) on smooth curves, <= 0.5 x on zig-zags; local
shape deviation <= 0.15 m mean; on smooth curves pieces of >= 1.5 s and <= 25% of frames in
transition blends (turning blends of one family are not transitions).

**The final walk** (path-edited and cleaned), ours: deviation <= 5 cm mean and 15 cm p95,
end gap <= 0.3 m, drift about as in capture, no joint acceleration above 100 m/s^2, and
60x real time or better; the long wander is timed (best and median of 3, warm) quiet and,
with ``--load``, with two busy processes competing for the 2 cores.

Usage: python benchmarks/synthesis.py [--quick] [--load]. JSON line last.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from motiongraph import metrics
from motiongraph.curves import load_curve
from motiongraph.library import LibraryBuilder
from motiongraph.path import trim_to_length
from motiongraph.planner import RandomGraphPlanner
from motiongraph.steer import Planner, RandomPlanner
from motiongraph.synth import synthesize

from _timing import busy

SMOOTH = ["circle:radius=3", "circle:radius=4", "circle:radius=8", "sine:length=40,amplitude=2,wavelength=16",
          "figure8:radius=5", "spiral:r0=4,r1=10,turns=1.5", "wander:length=300,seed=1"]
CORNERS = ["zigzag:length=30,amplitude=2,wavelength=10", "zigzag:length=40,amplitude=1.5,wavelength=12"]
QUICK = ["circle:radius=4", "sine:length=40,amplitude=2,wavelength=16", "zigzag:length=30,amplitude=2,wavelength=10"]
LONG = "wander:length=600,seed=11"


def plan_row(spec, method, motion, curve, extra=None):
    q = metrics.plan_quality(motion, curve)
    corner = spec.startswith("zigzag")
    limit = 0.5 * q.target_turning_deg_per_m if corner else max(4.0, 0.35 * q.target_turning_deg_per_m)
    row = {"curve": spec, "method": method, "agree": None if not np.isfinite(q.turn_agreement)
           else round(q.turn_agreement, 3), "bend": round(q.bend_deg_per_m, 2), "bend_limit": round(limit, 2),
           "target_turn": round(q.target_turning_deg_per_m, 2), "shape_cm": round(100 * q.shape_mean, 1),
           "dev_cm": round(100 * q.deviation_mean, 1), "end_gap_m": round(q.end_gap, 2)}
    row.update(extra or {})
    return row


def timed_long(lib, load: int, repeat: int = 3):
    """The long wander synthesised ``repeat`` times (warm: the library and the planner's
    tables are built before), with ``load`` busy processes competing: the motion, its
    report, and the fastest and median of the wall-clock times (s), as the other benchmarks
    time (``_timing.best_of``)."""
    times = []
    with busy(load):
        curve = load_curve(LONG)
        for _ in range(repeat):
            t = time.perf_counter()
            m, rep = synthesize(lib, curve, seed=0)
            times.append(time.perf_counter() - t)
    return m, rep, min(times), float(np.median(times))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--load", action="store_true", help="also time the long wander with two busy processes")
    a = ap.parse_args()
    t = time.perf_counter()
    lib = LibraryBuilder().build()
    fam = lib.family()
    t_build = time.perf_counter() - t
    synthesize(lib, load_curve("line:length=5"))  # warm up
    specs = QUICK if a.quick else SMOOTH + CORNERS
    plan_rows, final_rows = [], []
    for spec in specs:
        curve = load_curve(spec)
        t = time.perf_counter()
        m, rep = synthesize(lib, curve, seed=0)
        dt = time.perf_counter() - t
        raw, rep_raw = synthesize(lib, curve, seed=0, raw=True, clean=False)
        p = rep["plan"]
        plan_rows.append(plan_row(spec, "ours", raw, curve, {
            "captured_steps": p["captured_steps"], "single_share": p["single_cycle_frame_share"],
            "pieces": p["pieces"], "blend_share": p["transition_blend_frame_share"]}))
        for name, planner in (("random", RandomPlanner()), ("straight", Planner(rates_deg=(0.0,)))):
            pl = planner.plan(fam, curve)
            r = fam.render(pl.cycles, pl.weights, start=pl.start, heading=pl.heading)
            plan_rows.append(plan_row(spec, name, r.motion[:trim_to_length(r.motion, curve.length)], curve))
        graw, grep = synthesize(lib, curve, seed=0, raw=True, clean=False, planner="graph")
        gp = grep["plan"]
        plan_rows.append(plan_row(spec, "graph", graw, curve, {
            "pieces": gp["pieces"], "seconds_per_piece": gp["seconds_per_piece"],
            "blend_share": gp["transition_blend_frame_share"]}))
        # random transitions through the same graph (the same start, placement and blending):
        # the baseline the graph planner's plan must beat
        rraw, _ = synthesize(lib, curve, seed=0, raw=True, clean=False, planner=RandomGraphPlanner())
        plan_rows.append(plan_row(spec, "graph random", rraw, curve))
        f = metrics.path_following(m, curve)
        d = metrics.footplant_drift(m)
        final_rows.append({"curve": spec, "seconds": round(m.duration, 1), "time_s": round(dt, 2),
                           "realtime_x": round(m.duration / dt, 1), "dev_mean_cm": round(100 * f.mean, 2),
                           "dev_p95_cm": round(100 * f.p95, 2), "coverage": round(f.coverage, 4),
                           "end_gap_m": round(rep["end_gap_m"], 3), "drift_mean_cm": round(d.mean, 3),
                           "drift_p95_cm": round(d.p95, 3), "max_accel": round(rep["max_accel_m_s2"], 1)})
    longs = []
    if not a.quick:
        for load in ([0, 2] if a.load else [0]):
            m, rep, dt, med = timed_long(lib, load)
            longs.append({"load": load, "seconds_of_motion": round(m.duration, 1), "time_s": round(dt, 2),
                          "median_time_s": round(med, 2), "realtime_x": round(m.duration / dt, 1),
                          "median_realtime_x": round(m.duration / med, 1),
                          "dev_mean_cm": round(100 * rep["path_deviation_m"]["mean"], 2),
                          "max_accel": rep["max_accel_m_s2"], "drift_mean_cm": rep["footplant_drift_cm"]["mean"],
                          "bend": rep["plan"]["bend_deg_per_m"], "agree": rep["plan"]["turn_agreement"]})

    print(f"library built in {t_build:.2f} s; gait family of {fam.num_cycles} cycles ({fam.style})\n")
    print("The plan (raw walk, no path edit)")
    cols = ["method", "agree", "bend", "bend_limit", "target_turn", "shape_cm", "dev_cm", "end_gap_m"]
    print(f"{'curve':44s} " + " ".join(f"{c:>11s}" for c in cols))
    for r in plan_rows:
        print(f"{r['curve']:44s} " + " ".join(f"{str(r[c]):>11s}" for c in cols))
    print("\nThe final walk (ours, path-edited and cleaned)")
    cols = ["seconds", "time_s", "realtime_x", "dev_mean_cm", "dev_p95_cm", "coverage", "end_gap_m",
            "drift_mean_cm", "drift_p95_cm", "max_accel"]
    print(f"{'curve':44s} " + " ".join(f"{c[:11]:>11s}" for c in cols))
    for r in final_rows:
        print(f"{r['curve']:44s} " + " ".join(f"{str(r[c]):>11s}" for c in cols))
    for r in longs:
        print(f"\n{LONG}, {r['load']} busy processes: {r['seconds_of_motion']} s of motion in {r['time_s']} s "
              f"(best of 3: {r['realtime_x']}x real time; median {r['median_time_s']} s, {r['median_realtime_x']}x), deviation {r['dev_mean_cm']} cm, drift {r['drift_mean_cm']} cm, "
              f"largest acceleration {r['max_accel']} m/s^2")

    ours = [r for r in plan_rows if r["method"] == "ours"]
    smooth = [r for r in ours if not r["curve"].startswith("zigzag")]
    corner = [r for r in ours if r["curve"].startswith("zigzag")]

    def of(method, key, agg):
        v = [r[key] for r in plan_rows if r["method"] == method and r[key] is not None]
        return agg(v) if v else None
    summary = {
        "curves": len(ours),
        "ours_min_agree": of("ours", "agree", min), "random_min_agree": of("random", "agree", min),
        "graph_min_agree": of("graph", "agree", min), "graph_random_min_agree": of("graph random", "agree", min),
        "graph_mean_agree": of("graph", "agree", lambda v: round(float(np.mean(v)), 3)),
        "graph_random_mean_agree": of("graph random", "agree", lambda v: round(float(np.mean(v)), 3)),
        "graph_mean_shape_cm": of("graph", "shape_cm", lambda v: round(float(np.mean(v)), 1)),
        "graph_random_mean_shape_cm": of("graph random", "shape_cm", lambda v: round(float(np.mean(v)), 1)),
        "ours_worst_bend_over_limit_smooth": max(r["bend"] / r["bend_limit"] for r in smooth) if smooth else None,
        "ours_worst_bend_over_target_zigzag": max(r["bend"] / r["target_turn"] for r in corner) if corner else None,
        "straight_mean_bend_over_target": round(float(np.mean([r["bend"] / r["target_turn"] for r in plan_rows
                                                               if r["method"] == "straight"])), 3),
        "ours_worst_shape_cm": of("ours", "shape_cm", max), "graph_worst_shape_cm": of("graph", "shape_cm", max),
        "final_worst_dev_mean_cm": max(r["dev_mean_cm"] for r in final_rows),
        "final_worst_dev_p95_cm": max(r["dev_p95_cm"] for r in final_rows),
        "final_worst_end_gap_m": max(r["end_gap_m"] for r in final_rows),
        "final_worst_drift_mean_cm": max(r["drift_mean_cm"] for r in final_rows),
        "final_worst_max_accel": max(r["max_accel"] for r in final_rows),
        "min_realtime_x": min(r["realtime_x"] for r in final_rows),
        "long_wander": longs,
    }
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
