"""Edit quality on the shipped clips: every clip at its own frame rate and resampled to
120 fps, under the edits users make, each measured against the unedited clip.

Edits: onto a circle of radius 3, onto a 90-degree arc of radius 4, ``--straighten``, and
time mode with the clip's own path lengthened by 1.2 and 1.5 (the character speeds up).
Each is the constrained edit (footplants kept); ``--refine`` adds the spacetime refinement
(about a second an edit: the first 80 edits). Per edit: footplant drift (cm; also measured on
the capture's own plant frames, ``same_plants_cm``, where a plant found in the edit can start
a frame earlier than the capture's and take in the toe's approach), foot skate (cm/s), frames above
200 m/s^2 that the unedited clip does not have (``new_pops``), and the largest joint
acceleration against the unedited clip's (``accel_ratio``; both leave out the clip's own pose
jumps, :func:`motiongraph.metrics.jumps`: CMU's T-pose first frames), and whether the edit warned that
plants were out of reach, that the pelvis crouched deep or that the legs stretched to keep them
(``warned``); with ``--refine``, each refinement's seconds per 300 frames (target: at most 5).

Targets (issue "Edits that hold"): no new frame above 200 m/s^2; largest acceleration at
most 1.5x the capture's (or, for a time-mode stretch, a reach or crouch warning naming the
frames); drift no worse than the capture's.

Usage: python benchmarks/edit_quality.py [--all | --dir FOLDER] [--refine] [--clips N]
[--rates R,R,...]. JSON line last. ``--dir`` measures every BVH file under a folder of your own
instead; ``--rates`` resamples every clip to those frame rates instead of its own and 120 fps
(``own`` names a clip's own).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from motiongraph import bvh, metrics
from motiongraph.curves import load_curve
from motiongraph.errors import MotionGraphError
from motiongraph.edit import factor
from motiongraph.resources import shipped_library_dir, shipped_manifest
from motiongraph.solve import edit_with_constraints
from motiongraph.spacetime import SpacetimeRefiner

EDITS = ("circle r3", "arc 90", "straighten", "time x1.2", "time x1.5")


def new_path(name, f):
    if name == "circle r3":
        return load_curve("circle:radius=3"), "arclength"
    if name == "arc 90":
        return load_curve("arc:radius=4,angle=90"), "arclength"
    if name == "straighten":
        return f.path.straightened(), "arclength"
    scale = float(name.split("x")[1])
    return f.path.transformed(scale=scale), "time"


def _nanmax(values) -> float:
    """The largest of ``values``, leaving out NaN (a clip with no toe plant has no drift)."""
    v = np.array(list(values), dtype=float)
    return float(np.nanmax(v)) if np.isfinite(v).any() else float("nan")


def over(motion, limit=200.0):
    return metrics.pops(motion).per_frame > limit


def measure(motion, edited, seconds):
    # a clip's own pose jumps (CMU's T-pose first frame, 9,000 m/s^2) are no measure of its motion
    jumps = metrics.jumps(motion)
    p0, p1 = metrics.smooth_pops(motion, jumps), metrics.smooth_pops(edited, jumps)
    new = int(np.sum(over(edited) & ~over(motion)))
    d0, d1 = metrics.footplant_drift(motion), metrics.footplant_drift(edited)
    # the same measure on the capture's own plant frames: like with like (see footplant_drift)
    same = metrics.footplant_drift(edited, plants=d0.plants)
    return {"drift_cm": round(d1.mean, 3), "capture_drift_cm": round(d0.mean, 3), "same_plants_cm": round(same.mean, 3),
            "skate_cm_s": round(metrics.foot_skate(edited), 2), "new_pops": new,
            "max_accel": round(p1.max, 1), "p99_accel": round(float(np.percentile(p1.per_frame, 99)), 2),
            "capture_max_accel": round(p0.max, 1),
            "accel_ratio": round(p1.max / max(p0.max, 1e-9), 3), "time_s": round(seconds, 3),
            "s_per_300_frames": round(seconds * 300.0 / max(edited.num_frames, 1), 3)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--all", action="store_true", help="every shipped clip (default: the motion-graph clips)")
    ap.add_argument("--refine", action="store_true", help="also with spacetime refinement (slow)")
    ap.add_argument("--clips", type=int, default=None, help="at most N clips")
    ap.add_argument("--rates", default="own,120", help="frame rates to measure each clip at, comma-separated "
                    "('own': its own; default own,120)")
    ap.add_argument("--dir", default=None, help="every BVH file under this folder instead of the shipped clips "
                    "(clips the solver was never tuned on)")
    a = ap.parse_args()
    try:
        rates = [None if r.strip() == "own" else float(r) for r in a.rates.split(",")]
    except ValueError:
        print(f"edit_quality: --rates: expected comma-separated frame rates or 'own', got {a.rates!r}", file=sys.stderr)
        return 2
    if not rates or any(r is not None and not (1.0 <= r <= 1000.0) for r in rates):
        print(f"edit_quality: --rates: each rate must be 'own' or from 1 to 1000 fps, got {a.rates!r}", file=sys.stderr)
        return 2
    if a.dir:
        root = Path(a.dir)
        entries = [{"file": str(p.relative_to(root))} for p in sorted(root.rglob("*.bvh"))]
        if not entries:
            print(f"edit_quality: no .bvh files under {root}", file=sys.stderr)
            return 2
    else:
        root = shipped_library_dir()
        entries = [c for c in shipped_manifest()["clips"] if a.all or c.get("role", "graph") == "graph"]
    entries = entries[:a.clips] if a.clips else entries
    rows = []
    for c in entries:
        try:
            m0 = bvh.read(root / c["file"])
        except MotionGraphError as e:
            print(f"edit_quality: skipped {c['file']}: {e}", file=sys.stderr)
            continue
        for rate in sorted({m0.fps if r is None else r for r in rates}):
            m = m0 if rate == m0.fps else m0.resample(rate)
            f = factor(m)
            for name in EDITS:
                path, timing = new_path(name, f)
                t = time.perf_counter()
                res = edit_with_constraints(f, path, timing=timing)
                r = {"clip": c["file"], "fps": rate, "edit": name, "refine": False,
                     **measure(m, res.motion, time.perf_counter() - t),
                     "warned": bool(res.reach) or bool(res.crouch) or bool(res.stretch)}
                rows.append(r)
                if a.refine and len(rows) <= 160:
                    from motiongraph.constraints import detect_footplants, edit_targets, plant_anchors
                    from motiongraph.edit import edit_transform
                    fp = detect_footplants(m)
                    tg = edit_targets(m, fp, edit_transform(f, path, timing=timing), anchors=plant_anchors(m, fp))
                    t = time.perf_counter()
                    from motiongraph.edit import apply_path
                    rr = SpacetimeRefiner().refine(res, joints=fp.joints, targets=tg, reference=apply_path(f, path, timing=timing))
                    rows.append({"clip": c["file"], "fps": rate, "edit": name, "refine": True,
                                 **measure(m, rr.motion, time.perf_counter() - t), "warned": r["warned"]})
    cols = ["fps", "edit", "refine", "drift_cm", "capture_drift_cm", "same_plants_cm", "skate_cm_s", "new_pops", "max_accel", "p99_accel",
            "capture_max_accel", "accel_ratio", "warned", "time_s"]
    print(f"{'clip':52s} " + " ".join(f"{c[:10]:>10s}" for c in cols))
    for r in rows:
        print(f"{r['clip'][-52:]:52s} " + " ".join(f"{str(r[c])[:10]:>10s}" for c in cols))
    plain = [r for r in rows if not r["refine"]]
    by = {}
    for r in plain:
        by.setdefault((r["fps"], r["edit"]), []).append(r)
    print("\nsummary (no refine): edits with new pops / edits, worst accel ratio, edits over 1.5x "
          "(of them unwarned), worst drift over capture (found in the edit; on the capture's plant frames)")
    for (fps, name), rs in sorted(by.items()):
        print(f"  {fps:5.1f} fps {name:11s} {sum(r['new_pops'] > 0 for r in rs):3d}/{len(rs):3d}  "
              f"{max(r['accel_ratio'] for r in rs):7.2f}  {sum(r['accel_ratio'] > 1.5 for r in rs):3d} "
              f"({sum(r['accel_ratio'] > 1.5 and not r['warned'] for r in rs):2d})  "
              f"{_nanmax(r['drift_cm'] - r['capture_drift_cm'] for r in rs):7.2f} cm "
              f"({_nanmax(r['same_plants_cm'] - r['capture_drift_cm'] for r in rs):5.2f} cm)")
    worse = [r for r in plain if r["drift_cm"] > r["capture_drift_cm"]]
    print(f"drift worse than the capture's: {len(worse)} of {len(plain)} edits with plants found in the edit, "
          f"{sum(r['same_plants_cm'] > r['capture_drift_cm'] for r in plain)} on the capture's own plant frames "
          f"(by more than 1 cm: {sum(r['drift_cm'] - r['capture_drift_cm'] > 1.0 for r in plain)}, "
          f"{sum(r['same_plants_cm'] - r['capture_drift_cm'] > 1.0 for r in plain)})")
    refined = [r for r in rows if r["refine"]]
    if refined:
        pairs = [(p, q) for p, q in zip(rows, rows[1:]) if not p["refine"] and q["refine"]]
        planted = [q for _, q in pairs if np.isfinite(q["drift_cm"])]     # NaN: no toe plant to drift
        print(f"\n--refine on {len(pairs)} edits: drift at most {max((q['drift_cm'] for q in planted), default=0.0):.2f} cm, "
              f"edits with new pops {sum(q['new_pops'] > 0 for _, q in pairs)} (without: "
              f"{sum(p['new_pops'] > 0 for p, _ in pairs)}), largest acceleration lower on "
              f"{sum(q['max_accel'] < p['max_accel'] for p, q in pairs)}, 99th-percentile acceleration at or "
              f"below per-frame IK's on {sum(q['p99_accel'] <= p['p99_accel'] for p, q in pairs)}, drift at most "
              f"1 cm on {sum(q['drift_cm'] <= 1.0 for q in planted)} of the {len(planted)} with toe plants "
              f"(no worse than the capture's on {sum(q['drift_cm'] <= q['capture_drift_cm'] for q in planted)}; "
              f"on the capture's own plant frames {sum(q['same_plants_cm'] <= q['capture_drift_cm'] for q in planted)}), "
              f"median {np.median([q['time_s'] for _, q in pairs]):.2f} s, "
              f"slowest {max(q['time_s'] for _, q in pairs):.2f} s, "
              f"slowest per 300 frames {max(q['s_per_300_frames'] for _, q in pairs):.2f} s (target: at most 5)")
    print(json.dumps({
        "edits": len(plain), "clips": len({r["clip"] for r in plain}),
        "refined_edits": len(refined),
        "refined_max_drift_cm": max((r["drift_cm"] for r in refined if np.isfinite(r["drift_cm"])), default=None),
        "refined_drift_at_most_1cm": sum(r["drift_cm"] <= 1.0 for r in refined),
        "refined_with_toe_plants": sum(bool(np.isfinite(r["drift_cm"])) for r in refined),
        "refined_no_worse_than_capture": sum(r["drift_cm"] <= r["capture_drift_cm"] for r in refined),
        "refined_no_worse_than_capture_on_its_plants": sum(r["same_plants_cm"] <= r["capture_drift_cm"]
                                                           for r in refined),
        "refined_max_s_per_300_frames": max((r["s_per_300_frames"] for r in refined), default=None),
        "refined_p99_not_above_ik": sum(q["p99_accel"] <= p["p99_accel"]
                                        for p, q in zip(rows, rows[1:]) if not p["refine"] and q["refine"]),
        "edits_with_new_pops": sum(r["new_pops"] > 0 for r in plain),
        "edits_accel_over_1_5x": sum(r["accel_ratio"] > 1.5 for r in plain),
        "edits_accel_over_1_5x_unwarned": sum(r["accel_ratio"] > 1.5 and not r["warned"] for r in plain),
        "edits_drift_worse_than_capture_by_1cm": sum(r["drift_cm"] - r["capture_drift_cm"] > 1.0 for r in plain),
        "edits_drift_worse_than_capture": sum(r["drift_cm"] > r["capture_drift_cm"] for r in plain),
        "edits_drift_worse_on_capture_plants": sum(r["same_plants_cm"] > r["capture_drift_cm"] for r in plain),
        "edits_drift_worse_on_capture_plants_by_1cm": sum(r["same_plants_cm"] - r["capture_drift_cm"] > 1.0
                                                          for r in plain),
        "worst_accel_ratio": max(r["accel_ratio"] for r in plain),
        "median_ms_per_edit": round(1000 * float(np.median([r["time_s"] for r in plain])), 1),
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
