"""Time path edits of a 550-frame clip: the size of the searching example in Gleicher 2001,
which ran at 30 Hz without constraints (5-10 Hz with) on a 2001 PC.

One edit = new control points in (a new path: its spline and arc-length tables built), new
motion out, arc-length timing, world positions of every joint computed; also onto one of 16
ready paths, whose tables earlier edits made. Compared in the same run against the baseline a naive
implementation would use: the same edit followed by a full forward-kinematics pass.
Each is timed in five windows after a warm-up, the best window reported (and the median,
``median_*``). With ``--load``, each is timed again with two busy processes competing for
the 2 cores (``loaded_*``). Prints a table and last a JSON line with ``edits_per_s`` (and
``constrained_edits_per_s`` where the constraint solver is available).

Usage: python benchmarks/path_edit.py [--load]
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

import motiongraph as mg
from motiongraph.edit import apply_path, factor
from motiongraph.resources import shipped_clip

from _timing import busy


def clip_550():
    """Two real walks, end to end and path-aligned, cut to 550 frames (30 fps, 18 s)."""
    from motiongraph.motion import concatenate
    a = mg.read_bvh(shipped_clip("dataset-2_walk_elderly_001"))
    b = mg.read_bvh(shipped_clip("dataset-2_walk_normal_003"))
    fa, fb = factor(a), factor(b)
    # place b where a ends, facing the way a ends
    end = fa.path.point(np.array([fa.u[-1]]))[0]
    h = fa.path.heading(np.array([fa.u[-1]]))[0]
    from motiongraph.path import Path
    line = Path.line(end, h, fb.path.length + 5.0, n_intervals=4)
    return concatenate([a, apply_path(fb, line)])[:550]


def rates(fn, seconds=2.0, windows=5):
    """Calls of ``fn(i)`` per second in ``windows`` windows of ``seconds / windows`` each, after
    a warm-up window: (best, median). The best is what the code can do (a busy machine only
    slows a window down; the other benchmarks take the best of 3 runs likewise)."""
    def window(length, n0):
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < length:
            fn(n0 + n)
            n += 1
        return n / (time.perf_counter() - t0), n0 + n
    _, n = window(seconds / windows, 0)
    got = []
    for _ in range(windows):
        r, n = window(seconds / windows, n)
        got.append(r)
    return max(got), float(np.median(got))



class NewPaths:
    """Target paths from 16 sets of control points, a new :class:`Path` at every access: each
    edit builds its path's spline and arc-length tables, as an edit of new control points
    does (cycling 16 ready paths would reuse them)."""

    def __init__(self, path, control_points):
        self.path, self.control_points = path, control_points

    def __len__(self):
        return len(self.control_points)

    def __getitem__(self, i):
        return self.path.with_control_points(self.control_points[i])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--load", action="store_true", help="also time everything with two busy processes")
    a = ap.parse_args()
    m = clip_550()
    f = factor(m)
    cp = f.path.control_points
    rng = np.random.default_rng(0)
    targets = NewPaths(f.path, [cp + rng.normal(scale=0.5, size=cp.shape) for _ in range(16)])
    ready = [targets[i] for i in range(16)]

    def ours(i):
        e = apply_path(f, targets[i % 16])
        return e.positions

    def ours_ready(i):
        e = apply_path(f, ready[i % 16])
        return e.positions

    def baseline(i):
        e = apply_path(f, targets[i % 16])
        return mg.fk(e.skeleton, e.rotations, e.root_translation).positions

    medians = []

    def rate(fn):                   # the best window's rate; the median kept in order
        best, median = rates(fn)
        medians.append(median)
        return best

    rows = [("edit, batched rigid transform (ours)", rate(ours)), ("edit + full FK (baseline)", rate(baseline)),
            ("edit onto one of 16 ready paths (ours)", rate(ours_ready))]
    result = {"frames": m.num_frames, "joints": m.skeleton.num_joints, "edits_per_s": round(rows[0][1], 1),
              "baseline_edits_per_s": round(rows[1][1], 1), "median_edits_per_s": round(medians[0], 1),
              "median_baseline_edits_per_s": round(medians[1], 1),
              "ready_path_edits_per_s": round(rows[2][1], 1)}
    try:
        from motiongraph.solve import constrained_edit_benchmark
    except ImportError:
        constrained_edit_benchmark = None
    if constrained_edit_benchmark is not None:
        r = constrained_edit_benchmark(f, targets, rate)
        rows.extend(r["rows"])
        result.update(r["json"])
        result["median_constrained_edits_per_s"] = round(medians[-1], 1)
    loaded = {}
    if a.load:
        with busy(2):
            loaded = {"edits_per_s": rate(ours), "baseline_edits_per_s": rate(baseline),
                      "ready_path_edits_per_s": rate(ours_ready)}
            if constrained_edit_benchmark is not None:
                loaded["constrained_edits_per_s"] = constrained_edit_benchmark(f, targets, rate)["json"][
                    "constrained_edits_per_s"]
        result.update({f"loaded_{k}": round(v, 1) for k, v in loaded.items()})
    print(f"{m.num_frames}-frame clip, {m.skeleton.num_joints} joints; paper: 30 Hz unconstrained, 5-10 Hz constrained")
    print(f"{'method':48s} {'edits/s':>10s} {'ms/edit':>9s}" + (f" {'2 busy /s':>10s}" if loaded else ""))
    keys = ["edits_per_s", "baseline_edits_per_s", "ready_path_edits_per_s", "constrained_edits_per_s"]
    for (name, r), k in zip(rows, keys):
        print(f"{name:48s} {r:10.1f} {1000 / r:9.2f}" + (f" {loaded[k]:10.1f}" if k in loaded else ""))
    print(json.dumps(result))


if __name__ == "__main__":
    sys.exit(main())
