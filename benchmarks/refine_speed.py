"""Seconds a spacetime refinement (``--refine``) takes, quiet and under a competing load,
with BLAS held to one thread (ours, :mod:`motiongraph.blas`) against the same refinement
with BLAS left at its own thread count (what calling LAPACK from numpy and scipy does by
default), in the same run.

Work: shipped walks resampled to 120 fps and cut to 300 frames (2.5 s), each edited onto a
circle of radius 3 and lengthened by a fifth in time (the constrained edit, not timed),
then refined (``SpacetimeRefiner().refine``, timed). Each refinement is timed after a
warm-up, best of ``--repeat`` (median too), quiet and then with two busy processes
competing for the 2 cores. Both arms produce the same bytes (checked).

Target (issue "Edits that hold"): ``--refine`` at most 5 s for 300 frames here.

Usage: python benchmarks/refine_speed.py [--repeat N] [--quiet-only]. JSON line last.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import statistics
import time

import numpy as np

import motiongraph as mg
import motiongraph.spacetime as spacetime
from motiongraph.constraints import detect_footplants, edit_targets, plant_anchors
from motiongraph.curves import load_curve
from motiongraph.edit import apply_path, edit_transform, factor
from motiongraph.resources import shipped_clip
from motiongraph.solve import edit_with_constraints
from motiongraph.spacetime import SpacetimeRefiner

from _timing import busy

CLIPS = ("dataset-2_walk_normal_001", "dataset-2_walk-turn-left_normal_001")
FRAMES = 300
FPS = 120.0


def jobs():
    """(name, refine()) for each clip and edit: the refinement alone, its inputs made here."""
    out = []
    for name in CLIPS:
        m = mg.read_bvh(shipped_clip(name)).resample(FPS)[:FRAMES]
        f = factor(m)
        fp = detect_footplants(m)
        anchors = plant_anchors(m, fp)
        for edit, path, timing in (("circle r3", load_curve("circle:radius=3"), "arclength"),
                                   ("time x1.2", f.path.transformed(scale=1.2), "time")):
            res = edit_with_constraints(f, path, timing=timing)
            targets = edit_targets(m, fp, edit_transform(f, path, timing=timing), anchors=anchors)
            reference = apply_path(f, path, timing=timing)

            def refine(res=res, targets=targets, reference=reference, joints=fp.joints):
                return SpacetimeRefiner().refine(res, joints=joints, targets=targets, reference=reference)
            out.append((f"{name[10:]} {edit}", refine))
    return out


@contextlib.contextmanager
def blas_own_threads():
    """The baseline: the refinement with :func:`motiongraph.blas.one_thread` made a no-op."""
    held = spacetime.one_thread
    spacetime.one_thread = contextlib.nullcontext
    try:
        yield
    finally:
        spacetime.one_thread = held


def timed(fn, repeat):
    """(best, median) seconds of ``fn()`` after one untimed call, and its output."""
    out = fn()
    got = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        got.append(time.perf_counter() - t)
    return min(got), statistics.median(got), out


def measure(work, repeat):
    rows = []
    for name, fn in work:
        ob, om, o = timed(fn, repeat)
        with blas_own_threads():
            bb, bm, b = timed(fn, repeat)
        same = np.array_equal(o.motion.positions, b.motion.positions)
        rows.append({"edit": name, "ours_s": ob, "ours_median_s": om, "own_threads_s": bb,
                     "own_threads_median_s": bm, "same_output": bool(same)})
    return rows


def show(title, rows):
    print(f"\n{title}: {FRAMES} frames at {FPS:g} fps, best of the timed runs (median)")
    print(f"{'edit':38s} {'one BLAS thread (ours)':>24s} {'BLAS own threads':>20s} {'speed-up':>9s} {'same':>5s}")
    for r in rows:
        print(f"{r['edit']:38s} {r['ours_s']:9.2f} s ({r['ours_median_s']:6.2f}) {r['own_threads_s']:9.2f} s "
              f"({r['own_threads_median_s']:6.2f}) {r['own_threads_s'] / r['ours_s']:8.1f}x {str(r['same_output']):>5s}")


def summary(rows):
    return {"max_s_per_300_frames": round(max(r["ours_s"] for r in rows), 3),
            "own_threads_max_s_per_300_frames": round(max(r["own_threads_s"] for r in rows), 3),
            "median_s_per_300_frames": round(statistics.median(r["ours_median_s"] for r in rows), 3),
            "own_threads_median_s_per_300_frames": round(statistics.median(r["own_threads_median_s"] for r in rows), 3),
            "same_output": all(r["same_output"] for r in rows)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=2, help="timed runs of each arm after its warm-up")
    ap.add_argument("--quiet-only", action="store_true", help="skip the run under two busy processes")
    a = ap.parse_args()
    work = jobs()
    quiet = measure(work, a.repeat)
    show("quiet", quiet)
    result = {"frames": FRAMES, "fps": FPS, "edits": len(work), "quiet": summary(quiet)}
    if not a.quiet_only:
        with busy(2):
            loaded = measure(work, a.repeat)
        show("2 busy processes", loaded)
        result["loaded"] = summary(loaded)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
