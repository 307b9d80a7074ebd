"""Throughput of ``synth-batch`` by worker count: the same curves serially in one process
and on local Dask clusters of 1, 2 and 4 workers, in one run.

Curves: ``--curves`` wandering curves of ``--length`` metres (seeds 0..N-1), written as
JSON files. The shipped library is built and cached first, so no run pays for it. Dask
times are given with and without the cluster's start-up. Every run's BVH files are
compared byte for byte with the serial run's.

Usage: python benchmarks/batch_synthesis.py [--curves 16] [--length 100] [--workers 1,2,4]
Prints a table, then a JSON line.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import sys
import tempfile
import time
from pathlib import Path


def digests(folder: Path) -> dict:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.glob("*.bvh"))}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--curves", type=int, default=16)
    ap.add_argument("--length", type=float, default=100.0)
    ap.add_argument("--workers", default="1,2,4")
    a = ap.parse_args()
    from motiongraph.batch import jobs_for, run_batch
    from motiongraph.curves import load_curve
    from motiongraph.distributed import client_for
    from motiongraph.library import cached
    cached()
    tmp = Path(tempfile.mkdtemp(prefix="mg-batch-bench-"))
    cdir = tmp / "curves"
    cdir.mkdir()
    for n in range(a.curves):
        c = load_curve(f"wander:length={a.length},seed={n}")
        (cdir / f"wander{n:02d}.json").write_text(json.dumps(c.to_json()))
    jobs = jobs_for(cdir, [0])
    walked = a.curves * a.length
    rows = []
    out = tmp / "serial"
    out.mkdir()
    t = time.perf_counter()
    run_batch(jobs, out)
    serial_s = time.perf_counter() - t
    ref = digests(out)
    seconds_of_motion = 0.0
    for p in out.glob("*.json"):
        seconds_of_motion += json.loads(p.read_text())["seconds"]
    rows.append({"how": "serial, one process", "seconds": serial_s, "startup_s": 0.0, "same": True})
    for w in [int(x) for x in a.workers.split(",")]:
        t = time.perf_counter()
        client, cluster = client_for(workers=w)
        client.wait_for_workers(w)
        startup = time.perf_counter() - t
        addr = cluster.scheduler_address
        out = tmp / f"dask{w}"
        out.mkdir()
        t = time.perf_counter()
        run_batch(jobs, out, scheduler=addr)          # the cluster is up: time the batch alone
        secs = time.perf_counter() - t
        client.close()
        cluster.close()
        rows.append({"how": f"Dask, {w} worker{'s' if w > 1 else ''}", "seconds": secs, "startup_s": startup,
                     "same": digests(out) == ref})
    print(f"{a.curves} curves of {a.length:.0f} m ({walked:.0f} m, {seconds_of_motion:.0f} s of motion), "
          f"shipped library cached")
    print(f"{'run':22s} {'batch s':>8s} {'start-up s':>11s} {'curves/min':>11s} {'x real time':>12s} "
          f"{'vs serial':>10s}  same bytes")
    for r in rows:
        print(f"{r['how']:22s} {r['seconds']:8.2f} {r['startup_s']:11.2f} {60 * a.curves / r['seconds']:11.1f} "
              f"{seconds_of_motion / r['seconds']:12.0f} {serial_s / r['seconds']:9.2f}x  {r['same']}")
    print(json.dumps({"curves": a.curves, "length_m": a.length, "motion_s": round(seconds_of_motion, 1),
                      "runs": {r["how"]: {"seconds": round(r["seconds"], 3), "startup_s": round(r["startup_s"], 3),
                                          "same_bytes": r["same"]} for r in rows},
                      "all_same_bytes": all(r["same"] for r in rows)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
