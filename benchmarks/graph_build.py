"""Motion-graph build time and memory on the shipped walking library and on 2x, 4x and 8x
larger libraries (mirrored clips, then time-stretched repeats standing in for more
takes), against a straightforward per-pair loop of the same distance in the same run.

Usage: python benchmarks/graph_build.py [--sizes 1,2,4,8] [--workers 1,2]
With --workers, the transition search of the 8x library also runs on local Dask clusters
of those sizes (speed-up of 2 workers over 1; target 1.6x on 2 cores) and the measured
per-block cost is projected to a million-frame library.
Each size is built in its own process so its peak memory is its own. Prints a table,
then a JSON line: frames, seconds, speedup_vs_loop, peak_mb and the growth exponent.
Targets: shipped library under 10 s; at least 50x faster than the loop; 8x under 2 GB.
"""
from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time

import numpy as np


def clips_for(scale: int):
    from motiongraph.constraints import detect_footplants
    from motiongraph.library import Clip, build
    base = build().clips  # the shipped walks and turns at 30 fps
    clips = list(base)
    if scale >= 2:
        clips += [Clip(c.name + "-mirror", c.motion.mirror(), detect_footplants(c.motion.mirror()), c.category,
                       c.style, c.source, True) for c in base]
    r = 1
    while len(clips) < scale * len(base):
        stretch = 1.0 + 0.04 * r  # another "take": the same clips played a few percent slower
        for c in list(clips[: 2 * len(base)]):
            if len(clips) >= scale * len(base):
                break
            m = c.motion.resample(c.motion.fps * stretch).with_(fps=c.motion.fps)
            clips.append(Clip(f"{c.name}-x{r}", m, detect_footplants(m), c.category, c.style, c.source, c.mirrored))
        r += 1
    return clips


def one(scale: int) -> dict:
    from motiongraph.library import from_clips
    clips = clips_for(scale)
    t = time.perf_counter()
    lib = from_clips(clips)
    G = lib.graph()
    seconds = time.perf_counter() - t
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    frames = sum(c.num_frames for c in clips)
    return {"scale": scale, "clips": len(clips), "frames": frames, "seconds": seconds, "peak_mb": peak_mb,
            "transitions": len(lib.transitions), "nodes_kept": G.number_of_nodes()}


def dask_scaling(scale: int, workers_list) -> dict:
    """Search time of the ``scale``x library on local Dask clusters of each size."""
    from motiongraph.distributed import client_for, search
    from motiongraph.graph import relative_threshold, window_features
    clips = clips_for(scale)
    sk = clips[0].motion.skeleton
    k = 10
    feats = [window_features(c.motion.positions, k, np.arange(sk.root, sk.num_joints)) for c in clips]
    thr = relative_threshold(feats, min_gap=30)
    out = {}
    ref = None
    for w in workers_list:
        client, cluster = client_for(workers=w)
        try:
            client.wait_for_workers(w)
            stats = {}
            trans = search(feats, threshold=thr, separation=15, min_gap=30, client=client, stats=stats)
        finally:
            client.close()
            cluster.close()
        ref = trans if ref is None else ref
        out[w] = {"seconds": stats["seconds"], "blocks": stats["blocks"], "same_result": trans == ref}
    frames = sum(c.num_frames for c in clips)
    w1 = out[min(out)]
    # each block is one clip against the library: cost ~ frames_clip * frames_total
    per_pair_frame = w1["seconds"] / (frames * frames)
    out["projection"] = {"frames": frames, "million_frames_s_one_worker": per_pair_frame * 1e12,
                         "million_frames_h_one_worker": per_pair_frame * 1e12 / 3600}
    return out


def loop_baseline(sample: int = 3000) -> dict:
    """The same aligned point-cloud distance computed pair by pair (numpy per pair), on a
    random sample of frame pairs of the shipped library, extrapolated to all pairs."""
    from motiongraph.graph import align_point_clouds
    from motiongraph.library import build
    lib = build()
    k = lib.window
    P = [c.motion.positions[:, lib.skeleton.root:] for c in lib.clips]
    rng = np.random.default_rng(0)
    wins = [(c, i) for c, p in enumerate(P) for i in range(len(p) - k + 1)]
    n = len(wins)
    pairs = rng.integers(0, n, size=(sample, 2))
    t = time.perf_counter()
    for a, b in pairs:
        ca, ia = wins[a]
        cb, ib = wins[b]
        pa = P[ca][ia:ia + k].reshape(-1, 3)
        pb = P[cb][ib:ib + k].reshape(-1, 3)
        th, x0, z0 = align_point_clouds(pa, pb)
        c, s = np.cos(th), np.sin(th)
        q = np.stack([c * pb[:, 0] + s * pb[:, 2] + x0, pb[:, 1], -s * pb[:, 0] + c * pb[:, 2] + z0], axis=-1)
        float(np.sum((pa - q) ** 2))
    per_pair = (time.perf_counter() - t) / sample
    return {"windows": n, "per_pair_us": per_pair * 1e6, "all_pairs_s": per_pair * n * n}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="1,2,4,8")
    ap.add_argument("--workers", default=None, help="e.g. 1,2: Dask local clusters on the largest size")
    ap.add_argument("--one", type=int, default=None, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.one is not None:
        print(json.dumps(one(a.one)))
        return 0
    rows = []
    for s in [int(x) for x in a.sizes.split(",")]:
        r = subprocess.run([sys.executable, __file__, "--one", str(s)], capture_output=True, text=True, check=True)
        rows.append(json.loads(r.stdout.strip().splitlines()[-1]))
    base = loop_baseline()
    print(f"{'size':>5s} {'clips':>6s} {'frames':>7s} {'build s':>8s} {'peak MB':>8s} {'transitions':>12s} {'nodes kept':>11s}")
    for r in rows:
        print(f"{r['scale']:>4d}x {r['clips']:6d} {r['frames']:7d} {r['seconds']:8.2f} {r['peak_mb']:8.0f} "
              f"{r['transitions']:12d} {r['nodes_kept']:11d}")
    f = np.array([r["frames"] for r in rows], float)
    sec = np.array([r["seconds"] for r in rows], float)
    growth = float(np.polyfit(np.log(f), np.log(sec), 1)[0]) if len(rows) > 1 else float("nan")
    speedup = base["all_pairs_s"] / rows[0]["seconds"]
    print(f"per-pair loop: {base['per_pair_us']:.1f} us a pair, {base['windows']}^2 pairs -> "
          f"{base['all_pairs_s']:.0f} s for the {rows[0]['scale']}x library (extrapolated from a sample)")
    print(f"speed-up of the batched build over the loop: {speedup:.0f}x; time grows as frames^{growth:.2f}")
    extra = {}
    if a.workers:
        ws = [int(x) for x in a.workers.split(",")]
        big = max(int(x) for x in a.sizes.split(","))
        d = dask_scaling(big, ws)
        print(f"Dask local clusters on the {big}x library ({d['projection']['frames']} frames):")
        for w in ws:
            print(f"  {w} worker(s): {d[w]['seconds']:.2f} s for {d[w]['blocks']} blocks, "
                  f"same result as the first: {d[w]['same_result']}")
        if len(ws) > 1:
            sp = d[ws[0]]["seconds"] / d[ws[-1]]["seconds"]
            print(f"  speed-up of {ws[-1]} workers over {ws[0]}: {sp:.2f}x")
            extra["dask_speedup"] = round(sp, 3)
        pr = d["projection"]
        print(f"  projected search of a million-frame library on one worker: {pr['million_frames_h_one_worker']:.1f} h "
              f"(quadratic in frames; divide by the workers)")
        extra["million_frames_h_one_worker"] = round(pr["million_frames_h_one_worker"], 2)
    print(json.dumps({**extra, "frames": rows[0]["frames"], "seconds": round(rows[0]["seconds"], 3),
                      "speedup_vs_loop": round(speedup, 1), "peak_mb": round(max(r["peak_mb"] for r in rows), 1),
                      "peak_mb_by_size": {f"{r['scale']}x": round(r["peak_mb"], 1) for r in rows},
                      "growth_exponent": round(growth, 3)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
