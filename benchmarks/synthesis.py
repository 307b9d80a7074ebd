"""Synthesis quality and speed on the shipped library, for a fixed set of target curves,
against two baselines in the same run: the same walk without footplant cleanup, and the
planner with Kovar's pure equal-arc-length error (``pull=1``).

Usage: python benchmarks/synthesis.py [--quick]
Targets: deviation <= 5 cm mean and 15 cm p95 (circles r >= 4 m, S-curves, figure-eights,
spirals, long wanders), coverage >= 98%, no walking backwards; drift about 1 cm mean and
2.5 cm p95; joint acceleration under 100 m/s^2; ten minutes along a 600 m wander in
under 10 s. JSON line last.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

from motiongraph import metrics
from motiongraph.curves import load_curve
from motiongraph.library import build
from motiongraph.synth import synthesize

CURVES = ["circle:radius=4", "circle:radius=8", "sine:length=40,amplitude=2,wavelength=16", "figure8:radius=5",
          "spiral:r0=4,r1=10,turns=1.5", "wander:length=300,seed=1"]
LONG = "wander:length=600,seed=11"


def row(name, motion, report, curve, seconds):
    f = metrics.path_following(motion, curve)
    d = metrics.footplant_drift(motion)
    return {"curve": name, "seconds_of_motion": round(motion.duration, 1), "time_s": round(seconds, 2),
            "dev_mean_cm": round(100 * f.mean, 2), "dev_p95_cm": round(100 * f.p95, 2),
            "coverage": round(f.coverage, 4), "fallback_cm": round(100 * f.fallback, 2),
            "drift_mean_cm": round(d.mean, 3), "drift_p95_cm": round(d.p95, 3),
            "skate_cm_s": round(metrics.foot_skate(motion), 2), "max_accel": round(metrics.pops(motion).max, 1),
            "transitions": len(report["transitions"]),
            "realtime_x": round(motion.duration / max(seconds, 1e-9), 1)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    t = time.perf_counter()
    lib = build()
    t_build = time.perf_counter() - t
    curves = CURVES[:3] if a.quick else CURVES
    rows = []
    for spec in curves + ([] if a.quick else [LONG]):
        curve = load_curve(spec)
        for method, opts in (("ours", {}), ("no cleanup", {"clean": False}), ("pull=1 (pure Kovar)", {"pull": 1.0})):
            if spec == LONG and method != "ours":
                continue
            t = time.perf_counter()
            m, rep = synthesize(lib, curve, seed=0, **opts)
            r = row(spec, m, rep, curve, time.perf_counter() - t)
            r["method"] = method
            rows.append(r)
    cols = ["method", "seconds_of_motion", "time_s", "realtime_x", "dev_mean_cm", "dev_p95_cm", "coverage",
            "fallback_cm", "drift_mean_cm", "drift_p95_cm", "skate_cm_s", "max_accel", "transitions"]
    print(f"library built in {t_build:.2f} s")
    print(f"{'curve':42s} " + " ".join(f"{c[:11]:>11s}" for c in cols))
    for r in rows:
        print(f"{r['curve']:42s} " + " ".join(f"{str(r[c])[:11]:>11s}" for c in cols))
    ours = [r for r in rows if r["method"] == "ours"]
    long = [r for r in ours if r["curve"] == LONG]
    print(json.dumps({"curves": len(ours),
                      "worst_dev_mean_cm": max(r["dev_mean_cm"] for r in ours),
                      "worst_dev_p95_cm": max(r["dev_p95_cm"] for r in ours),
                      "min_coverage": min(r["coverage"] for r in ours),
                      "worst_drift_mean_cm": max(r["drift_mean_cm"] for r in ours),
                      "worst_drift_p95_cm": max(r["drift_p95_cm"] for r in ours),
                      "worst_max_accel": max(r["max_accel"] for r in ours),
                      "long_wander_s": long[0]["time_s"] if long else None,
                      "long_wander_realtime_x": long[0]["realtime_x"] if long else None,
                      "output_fps_long": round(long[0]["seconds_of_motion"] * 30 / long[0]["time_s"], 0) if long else None}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
