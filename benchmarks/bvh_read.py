"""Time reading BVH files: motiongraph's reader against bvhio and pybvh (PyPI) in one run.

Usage: python benchmarks/bvh_read.py [FOLDER ...]   (default: the shipped library)
Prints a table and last a JSON line. Every reader, ours and the peers, is warmed up on
each file and timed best of 3. Target: ours at least 10x faster than bvhio.

What each one returns differs: ours gives local joint rotations as quaternions and the
root trajectory in metres, with detected units; ``bvhio.readAsHierarchy`` (bvhio's
transform reader) gives the like-for-like result, local and world transforms per joint;
``bvhio.readAsBvh`` only deserialises the raw Euler channels; ``pybvh.read_bvh_file`` raw
Euler arrays (it parses with ``np.loadtxt``, the same class of C number parser as ours,
and cannot read position channels on non-root joints, so it fails on the Bandai files).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import motiongraph as mg
from _timing import best_of
from motiongraph.resources import shipped_library_dir




def main(argv):
    folders = [Path(a) for a in argv] or [shipped_library_dir()]
    files = sorted(f for d in folders for f in Path(d).rglob("*.bvh"))
    try:
        import bvhio
    except ImportError:
        bvhio = None
        print("bvhio not installed (pip install bvhio): its column is nan")
    try:
        import pybvh
    except ImportError:
        pybvh = None
        print("pybvh not installed (pip install pybvh): its column is nan")
    peers = {"bvhio.readAsHierarchy": (lambda f: bvhio.readAsHierarchy(str(f))) if bvhio else None,
             "bvhio.readAsBvh": (lambda f: bvhio.readAsBvh(str(f))) if bvhio else None,
             "pybvh": (lambda f: pybvh.read_bvh_file(str(f))) if pybvh else None}
    ours, times, failed = {}, {k: {} for k in peers}, {k: [] for k in peers}
    print(f"{'file':44s} {'frames':>7s} {'ours ms':>9s} {'bvhio.hier':>10s} {'bvhio.bvh':>9s} {'pybvh ms':>9s}")
    for f in files:
        m = mg.read_bvh(f)
        ours[f] = best_of(lambda: mg.read_bvh(f))
        for k, fn in peers.items():
            if fn is None:
                continue
            try:
                times[k][f] = best_of(lambda: fn(f))     # every reader: warmed up, best of 3
            except Exception as e:  # a peer that cannot read a file is reported, not fatal
                failed[k].append((f.name, type(e).__name__))
        cells = [f"{times[k][f] * 1e3:9.2f}" if f in times[k] else f"{'fails':>9s}" for k in peers]
        cells[0] = " " + cells[0]
        print(f"{f.name:44s} {m.num_frames:7d} {ours[f] * 1e3:9.2f} {' '.join(cells)}")
    summary = {"files": len(files), "ours_s": round(sum(ours.values()), 4)}
    print()
    print(f"{'peer':22s} {'files read':>10s} {'peer s':>8s} {'ours s (same files)':>20s} {'speed-up':>9s}")
    for k in peers:
        if not times[k]:
            continue
        t_peer = sum(times[k].values())
        t_ours = sum(ours[f] for f in times[k])
        print(f"{k:22s} {len(times[k]):10d} {t_peer:8.3f} {t_ours:20.3f} {t_peer / t_ours:9.1f}")
        key = k.replace(".", "_")
        summary[f"{key}_files"] = len(times[k])
        summary[f"{key}_failed"] = len(failed[k])
        summary[f"speedup_vs_{key}"] = round(t_peer / t_ours, 2)
    for k in peers:
        if failed[k]:
            print(f"{k} could not read {len(failed[k])} files ({failed[k][0][1]} on {failed[k][0][0]}, ...)")
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
