"""Motion-graph build time and memory on the shipped walking library and on 2x, 4x and 8x
larger libraries (mirrored clips, then time-stretched repeats standing in for more
takes). In the same run, the shipped library's transition search against a row-vectorised
numpy loop (one window against all others at a time) and against the serial search with
BLAS free to start its own threads, each warmed up and best of 3, quiet and under a
competing load of two busy processes.

Usage: python benchmarks/graph_build.py [--sizes 1,2,4,8] [--workers 1,2]
With --workers, the transition search of the largest library also runs serially and on
local Dask clusters of those sizes (each against the serial search) and the measured
per-block cost is projected to a million-frame library.
Each size is built in its own process so its peak memory is its own. Prints a table,
then a JSON line: frames, seconds, speedup_vs_row_loop, search seconds quiet and loaded,
peak_mb and the growth exponent.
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
    from motiongraph.library import Clip, LibraryBuilder
    base = [c for c in LibraryBuilder().build().clips if c.role != "family"]  # the shipped graph clips at 30 fps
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
    from motiongraph.graph import find_transitions
    t = time.perf_counter()
    ref = find_transitions(feats, threshold=thr, separation=15, min_gap=30)   # serial: threads, 1 BLAS each
    out = {"serial": {"seconds": time.perf_counter() - t, "blocks": len(feats), "same_result": True}}
    for w in workers_list:
        client, cluster = client_for(workers=w)
        try:
            client.wait_for_workers(w)
            stats = {}
            trans = search(feats, threshold=thr, separation=15, min_gap=30, client=client, stats=stats)
        finally:
            client.close()
            cluster.close()
        out[w] = {"seconds": stats["seconds"], "blocks": stats["blocks"], "same_result": trans == ref}
    frames = sum(c.num_frames for c in clips)
    w1 = out[min(w for w in out if w != "serial")]
    # each block is one clip against the library: cost ~ frames_clip * frames_total
    per_pair_frame = w1["seconds"] / (frames * frames)
    out["projection"] = {"frames": frames, "million_frames_s_one_worker": per_pair_frame * 1e12,
                         "million_frames_h_one_worker": per_pair_frame * 1e12 / 3600}
    return out


def _search_inputs():
    from motiongraph.graph import relative_threshold, window_features
    clips = clips_for(1)
    sk = clips[0].motion.skeleton
    feats = [window_features(c.motion.positions, 10, np.arange(sk.root, sk.num_joints)) for c in clips]
    return clips, feats, relative_threshold(feats, min_gap=30)


def row_loop_search(feats, thr, separation=15, min_gap=30):
    """Baseline: the same search as a competent numpy user writes it, one window of A at a
    time against every window of B (vectorised over B, the same closed-form alignment),
    then the same local minima and exact costs."""
    from motiongraph.graph import block_transitions
    out = []
    for a, fa in enumerate(feats):
        for b, fb in enumerate(feats):
            Brot = np.stack([fb.xz[..., 1], -fb.xz[..., 0]], axis=-1)
            D = np.empty((len(fa.y), len(fb.y)))
            for i in range(len(fa.y)):
                den = np.einsum("pc,npc->n", fa.xz[i], fb.xz)
                num = np.einsum("pc,npc->n", fa.xz[i], Brot)
                yy = fb.y @ fa.y[i]
                D[i] = np.sqrt(np.maximum(fa.sq[i] + fb.sq - 2 * yy - 2 * np.hypot(num, den), 0) / fa.y.shape[1])
            out.extend(block_transitions(D, fa, a, fb, b, threshold=thr, separation=separation, min_gap=min_gap))
    return sorted(out, key=lambda t: (t.a, t.i, t.b, t.j))


def serial_free_blas(feats, thr, separation=15, min_gap=30):
    """Baseline: this project's block search before it held BLAS and before the few-frame
    products: one Python thread, clip pair by clip pair, whole-window products
    (``distance_block``) on however many threads BLAS starts."""
    from motiongraph.graph import block_transitions, distance_block
    out = [t for a, fa in enumerate(feats) for b, fb in enumerate(feats)
           for t in block_transitions(distance_block(fa, fb), fa, a, fb, b, threshold=thr, separation=separation,
                                      min_gap=min_gap)]
    return sorted(out, key=lambda t: (t.a, t.i, t.b, t.j))


def search_table(loaded: bool) -> dict:
    """Seconds (best of 3, warmed up) of the shipped library's transition search: ours
    (threads over clip pairs, one BLAS thread each), the serial search with BLAS free, and
    the row loop; quiet or with two busy processes competing for the 2 cores. Also the
    whole build (features, threshold, search, pruned graph) in a warm process."""
    from _timing import best_of, busy
    from motiongraph.graph import find_transitions
    from motiongraph.library import from_clips
    clips, feats, thr = _search_inputs()
    with busy(2 if loaded else 0):
        ours = find_transitions(feats, threshold=thr, separation=15, min_gap=30)
        same = serial_free_blas(feats, thr) == ours
        t = {"ours": best_of(lambda: find_transitions(feats, threshold=thr, separation=15, min_gap=30)),
             "serial, BLAS free": best_of(lambda: serial_free_blas(feats, thr))}
        build_s = best_of(lambda: from_clips(clips).graph())
        if not loaded:
            same = same and row_loop_search(feats, thr) == ours
            # one timed run (tens of seconds, so already warm within)
            t["row-vectorised numpy loop"] = best_of(lambda: row_loop_search(feats, thr), repeat=1, warmup=False)
    return {"seconds": t, "same_result": same, "transitions": len(ours), "build_s": build_s}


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
    quiet, loaded = search_table(False), search_table(True)
    print("build s: the first build in a fresh process (lazy imports included)")
    print(f"{'size':>5s} {'clips':>6s} {'frames':>7s} {'build s':>8s} {'peak MB':>8s} {'transitions':>12s} {'nodes kept':>11s}")
    for r in rows:
        print(f"{r['scale']:>4d}x {r['clips']:6d} {r['frames']:7d} {r['seconds']:8.2f} {r['peak_mb']:8.0f} "
              f"{r['transitions']:12d} {r['nodes_kept']:11d}")
    f = np.array([r["frames"] for r in rows], float)
    sec = np.array([r["seconds"] for r in rows], float)
    growth = float(np.polyfit(np.log(f), np.log(sec), 1)[0]) if len(rows) > 1 else None
    if growth is not None:
        print(f"time grows as frames^{growth:.2f}")
    print(f"\nwhole build of the shipped library in a warm process, best of 3: {quiet['build_s']:.2f} s quiet, "
          f"{loaded['build_s']:.2f} s with 2 busy processes")
    print(f"\ntransition search of the shipped library ({quiet['transitions']} transitions), best of 3:")
    print(f"{'method':28s} {'quiet s':>8s} {'2 busy s':>9s}")
    for name, sq in quiet["seconds"].items():
        sl = loaded["seconds"].get(name)
        print(f"{name:28s} {sq:8.2f} {sl if sl is not None else float('nan'):9.2f}")
    print(f"same transitions from every method: {quiet['same_result'] and loaded['same_result']}")
    ours_q, ours_l = quiet["seconds"]["ours"], loaded["seconds"]["ours"]
    speedup = quiet["seconds"]["row-vectorised numpy loop"] / ours_q
    extra = {}
    if a.workers:
        ws = [int(x) for x in a.workers.split(",")]
        big = max(int(x) for x in a.sizes.split(","))
        d = dask_scaling(big, ws)
        print(f"Dask local clusters on the {big}x library ({d['projection']['frames']} frames):")
        print(f"  serial (this process, {d['serial']['blocks']} clips): {d['serial']['seconds']:.2f} s")
        for w in ws:
            print(f"  {w} worker(s): {d[w]['seconds']:.2f} s for {d[w]['blocks']} blocks, "
                  f"{d['serial']['seconds'] / d[w]['seconds']:.2f}x the serial search, "
                  f"same result as serial: {d[w]['same_result']}")
        if len(ws) > 1:
            sp = d[ws[0]]["seconds"] / d[ws[-1]]["seconds"]
            print(f"  speed-up of {ws[-1]} workers over {ws[0]}: {sp:.2f}x")
            extra["dask_speedup"] = round(sp, 3)
        extra["dask_vs_serial"] = {str(w): round(d["serial"]["seconds"] / d[w]["seconds"], 3) for w in ws}
        pr = d["projection"]
        print(f"  projected search of a million-frame library on one worker: {pr['million_frames_h_one_worker']:.1f} h "
              f"(quadratic in frames; divide by the workers)")
        extra["million_frames_h_one_worker"] = round(pr["million_frames_h_one_worker"], 2)
    print(json.dumps({**extra, "frames": rows[0]["frames"], "seconds": round(rows[0]["seconds"], 3),
                      "warm_build_quiet_s": round(quiet["build_s"], 3), "warm_build_loaded_s": round(loaded["build_s"], 3),
                      "speedup_vs_row_loop": round(speedup, 1), "search_quiet_s": round(ours_q, 3),
                      "search_loaded_s": round(ours_l, 3),
                      "serial_free_blas_loaded_s": round(loaded["seconds"]["serial, BLAS free"], 3), "peak_mb": round(max(r["peak_mb"] for r in rows), 1),
                      "peak_mb_by_size": {f"{r['scale']}x": round(r["peak_mb"], 1) for r in rows},
                      "growth_exponent": None if growth is None else round(growth, 3)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
