"""The scikit-learn candidate search against the exhaustive transition search.

Libraries: the shipped graph clips (1x), and 8x and 32x libraries made from them as
``graph_build.py`` makes them (mirrored clips, then time-stretched repeats standing in for
more takes; not new captures). Each library's search runs in its own process so its
peak memory is its own.

For each size: the exhaustive search (up to ``--exhaustive-up-to``; beyond, its time is
projected from the largest measured size, quadratically, and its recall is measured on
``--sample-pairs`` random clip pairs searched exhaustively), the candidate search, the
recall of the candidates against the exhaustive transitions, the share of all windows a
chunk of queries must be compared with, and peak memory. Then a million-frame projection.

Usage: python benchmarks/candidate_search.py [--sizes 1,8,32] [--exhaustive-up-to 8]
Prints a table, then a JSON line.
"""
from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))


def one(scale: int, exhaustive: bool, sample_pairs: int) -> dict:
    from graph_build import clips_for
    from motiongraph.candidates import CandidateSearch, recall
    from motiongraph.graph import find_transitions, relative_threshold, window_features
    clips = clips_for(scale)
    sk = clips[0].motion.skeleton
    feats = [window_features(c.motion.positions, 10, np.arange(sk.root, sk.num_joints)) for c in clips]
    base = len([c for c in clips_for(1)])
    thr = relative_threshold(feats[:base], min_gap=30)   # the 1x library's threshold at every size
    kw = dict(threshold=thr, separation=15, min_gap=30)
    t = time.perf_counter()
    cs = CandidateSearch().fit(feats, thr)
    share = cs.neighbour_share()
    found = cs.transitions(separation=15, min_gap=30)
    t_cand = time.perf_counter() - t
    peak_cand = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    out = {"scale": scale, "clips": len(clips), "frames": sum(c.num_frames for c in clips),
           "windows": cs.stats_.windows, "candidates_s": t_cand, "transitions": len(found),
           "candidate_pairs": cs.stats_.candidates, "under_threshold": cs.stats_.under_threshold,
           "share": share, "peak_mb_candidates": peak_cand}
    if exhaustive:
        t = time.perf_counter()
        ex = find_transitions(feats, **kw)
        out["exhaustive_s"] = time.perf_counter() - t
        out["recall"] = recall(found, ex)
        out["recall_on"] = "all pairs"
    else:
        rng = np.random.default_rng(0)
        pairs = sorted({(int(a), int(b)) for a, b in rng.integers(0, len(clips), size=(sample_pairs, 2))})
        ex = find_transitions(feats, pairs=pairs, **kw)
        chosen = set(pairs)
        out["recall"] = recall([x for x in found if (x.a, x.b) in chosen], ex)
        out["recall_on"] = f"{len(pairs)} random clip pairs"
    out["peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="1,8,32")
    ap.add_argument("--exhaustive-up-to", type=int, default=8)
    ap.add_argument("--sample-pairs", type=int, default=60)
    ap.add_argument("--one", type=int, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--ex", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.one is not None:
        print(json.dumps(one(a.one, a.ex, a.sample_pairs)))
        return 0
    rows = []
    for s in [int(x) for x in a.sizes.split(",")]:
        cmd = [sys.executable, __file__, "--one", str(s), "--sample-pairs", str(a.sample_pairs)]
        if s <= a.exhaustive_up_to:
            cmd.append("--ex")
        r = subprocess.run(cmd, capture_output=True, text=True, check=True)
        rows.append(json.loads(r.stdout.strip().splitlines()[-1]))
    measured = [r for r in rows if "exhaustive_s" in r]
    ref = max(measured, key=lambda r: r["windows"]) if measured else None
    print(f"{'size':>5s} {'windows':>8s} {'exhaustive s':>13s} {'candidates s':>13s} {'recall':>7s} "
          f"{'share':>6s} {'transitions':>12s} {'peak MB':>8s}  recall measured on")
    for r in rows:
        if "exhaustive_s" in r:
            ex = f"{r['exhaustive_s']:13.1f}"
        elif ref is not None:
            r["exhaustive_projected_s"] = ref["exhaustive_s"] * (r["windows"] / ref["windows"]) ** 2
            ex = f"{'~' + format(r['exhaustive_projected_s'], '.0f'):>13s}"
        else:
            ex = f"{'-':>13s}"
        print(f"{r['scale']:>4d}x {r['windows']:8d} {ex} {r['candidates_s']:13.1f} {r['recall']:7.4f} "
              f"{r['share']:6.2f} {r['transitions']:12d} {r['peak_mb']:8.0f}  {r['recall_on']}")
    big = max(rows, key=lambda r: r["windows"])
    per = big["candidates_s"] / big["windows"] ** 2
    million_h = per * 1e12 / 3600
    print(f"\nboth searches grow as windows^2 on these libraries: every gait cycle of a walk is near every "
          f"other, so a chunk of queries meets {100 * big['share']:.0f}% of the windows and the transitions "
          f"themselves grow quadratically ({big['transitions']} at {big['scale']}x).")
    print(f"projected candidate search of a million frames like these: {million_h:.1f} h on this machine; "
          "a library of many kinds of motion meets a smaller share, and the search costs that share.")
    print(json.dumps({"sizes": {f"{r['scale']}x": {k: (round(v, 4) if isinstance(v, float) else v)
                                                   for k, v in r.items()} for r in rows},
                      "min_recall": round(min(r["recall"] for r in rows), 4),
                      "million_frames_h": round(million_h, 2)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
