"""Peak memory of a long synthesis and its BVH file, against the whole-array version in the
same run.

Each case runs in a fresh process (peak resident memory, ``ru_maxrss``, is per process) on
the cached shipped library, synthesising wanders of two lengths along the gait planner and
writing the BVH file, so the slope between them is the memory a frame of the walk costs:

- ``blocks``: as shipped, the gait planner blending its poses
  (:data:`motiongraph.gait.RENDER_ROWS` frames at a time) and :func:`motiongraph.bvh.write`
  formatting its text (:data:`motiongraph.bvh.WRITE_ROWS` frames at a time) in blocks;
- ``whole``: the same code with both blocks as long as the walk (every pose blended and every
  line of text formatted at once: how they were written before, the plain vectorised way).

The two write byte-identical files (checked). A third process loads the library and stops:
the floor every synthesis pays. Usage: python benchmarks/memory.py [--lengths 300,1500].
JSON line last.
"""
from __future__ import annotations

import argparse
import filecmp
import json
import os
import subprocess
import sys
import tempfile

CASE = r"""
import resource, sys, time
from motiongraph import bvh, gait
from motiongraph.curves import load_curve
from motiongraph.library import cached
from motiongraph.synth import synthesize
mode, length, out = sys.argv[1], float(sys.argv[2]), sys.argv[3]
if mode == "whole":
    gait.RENDER_ROWS = bvh.WRITE_ROWS = 10 ** 9
lib, _ = cached()
frames, t = 0, time.perf_counter()
if length > 0:
    motion, _ = synthesize(lib, load_curve(f"wander:length={length:g},seed=5"), seed=0)
    bvh.write(motion, out)
    frames = motion.num_frames
print(frames, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, time.perf_counter() - t)
"""


def run(mode, length, out, env):
    r = subprocess.run([sys.executable, "-c", CASE, mode, str(length), out], env=env, check=True,
                       capture_output=True, text=True)
    frames, kb, seconds = r.stdout.split()
    scale = 1024 if sys.platform != "darwin" else 1      # ru_maxrss: KB on Linux, bytes on macOS
    return int(frames), int(kb) * scale / 1e6, float(seconds)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--lengths", default="300,1500", help="two wander lengths in metres, comma-separated")
    a = ap.parse_args()
    try:
        short, long_ = (float(x) for x in a.lengths.split(","))
    except ValueError:
        print(f"memory: --lengths: expected two lengths in metres, got {a.lengths!r}", file=sys.stderr)
        return 2
    if not 0 < short < long_ <= 20000:
        print(f"memory: --lengths: expected 0 < short < long <= 20000 m, got {a.lengths!r}", file=sys.stderr)
        return 2
    env = dict(os.environ)
    with tempfile.TemporaryDirectory() as tmp:
        env.setdefault("MOTIONGRAPH_CACHE", os.path.join(tmp, "cache"))
        run("blocks", 0, os.path.join(tmp, "none.bvh"), env)            # build and cache the library once
        _, floor, _ = run("blocks", 0, os.path.join(tmp, "none.bvh"), env)
        rows, files = [], {}
        for mode in ("blocks", "whole"):
            got = []
            for length in (short, long_):
                out = os.path.join(tmp, f"{mode}-{length:g}.bvh")
                got.append(run(mode, length, out, env))
                files[(mode, length)] = out
            (f0, m0, _), (f1, m1, s1) = got
            per_frame = (m1 - m0) * 1e6 / max(f1 - f0, 1) / 1e3
            rows.append({"mode": mode, "frames": f1, "peak_mb": round(m1, 1), "short_peak_mb": round(m0, 1),
                         "kb_per_frame": round(per_frame, 2), "seconds": round(s1, 2)})
        same = all(filecmp.cmp(files[("blocks", L)], files[("whole", L)], shallow=False) for L in (short, long_))
    print(f"library loaded, nothing synthesised: {floor:.1f} MB peak")
    print(f"{'mode':8s} {'frames':>8s} {'peak MB':>9s} {'KB/frame':>9s} {'seconds':>8s}")
    for r in rows:
        print(f"{r['mode']:8s} {r['frames']:8d} {r['peak_mb']:9.1f} {r['kb_per_frame']:9.2f} {r['seconds']:8.2f}")
    b, w = rows
    print(f"blocks use {w['kb_per_frame'] / b['kb_per_frame']:.2f}x less memory a frame; files identical: {same}")
    print(json.dumps({"floor_mb": round(floor, 1), "frames": b["frames"], "blocks_peak_mb": b["peak_mb"],
                      "whole_peak_mb": w["peak_mb"], "blocks_kb_per_frame": b["kb_per_frame"],
                      "whole_kb_per_frame": w["kb_per_frame"], "identical_files": same}))
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
