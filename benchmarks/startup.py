"""The command line as a whole process, as a user runs it: ``motiongraph --help``, ``cache
info``, and the demo curve's ``synth`` (first with an empty cache, then the second run, which
reuses the cached library), against the floor every Python tool on numpy and scipy pays in the
same run (an empty interpreter, ``import numpy``, and the scipy modules the synthesis uses).

Targets (issue 16): ``--help`` in at most 0.3 s; the second ``synth`` of the demo curve at 100x
real time or better on a quiet machine. Every command is timed best of 5 (median too) after a
warm-up run, in a fresh cache folder; with ``--load``, again with two busy processes competing
for the 2 cores. The in-process synthesis of the same curve is the warm reference. Python's
compiled bytecode is written and reused as on a user's machine (``pip install`` compiles the
package; ``PYTHONDONTWRITEBYTECODE``, set on some machines, would compile motiongraph's modules
again in every run: about 0.1 s), into a temporary ``PYTHONPYCACHEPREFIX``.

Usage: python benchmarks/startup.py [--load]. JSON line last.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

from _timing import busy

DEMO = "wander:length=60,seed=7"
SCIPY_USED = "import numpy, scipy.interpolate, scipy.linalg, scipy.ndimage, scipy.spatial.transform"


def _cli() -> list[str]:
    exe = shutil.which("motiongraph")
    return [exe] if exe else [sys.executable, "-m", "motiongraph"]


def timed(cmd, env, repeat=5) -> tuple[float, float]:
    """(best, median) wall seconds of ``cmd`` as a whole process, after one untimed run."""
    subprocess.run(cmd, env=env, check=True, capture_output=True)
    got = []
    for _ in range(repeat):
        t = time.perf_counter()
        subprocess.run(cmd, env=env, check=True, capture_output=True)
        got.append(time.perf_counter() - t)
    return min(got), statistics.median(got)


def first_synth(cli, env, out) -> float:
    """The demo curve's synth with an empty cache (builds and caches the library), seconds."""
    cache = env["MOTIONGRAPH_CACHE"]
    shutil.rmtree(cache, ignore_errors=True)
    t = time.perf_counter()
    subprocess.run(cli + ["synth", "--path", DEMO, "--out", out], env=env, check=True, capture_output=True)
    return time.perf_counter() - t


def in_process(env) -> tuple[float, float]:
    """(seconds of motion, best synthesis seconds of 3) of the demo curve in a warm process."""
    os.environ["MOTIONGRAPH_CACHE"] = env["MOTIONGRAPH_CACHE"]
    from motiongraph.curves import load_curve
    from motiongraph.library import cached
    from motiongraph.synth import synthesize
    lib, _ = cached()
    curve = load_curve(DEMO)
    best, seconds = float("inf"), 0.0
    for _ in range(4):
        t = time.perf_counter()
        motion, _ = synthesize(lib, curve, seed=0)
        best = min(best, time.perf_counter() - t)
        seconds = motion.num_frames / motion.fps
    return seconds, best


def run(cli, env, out, seconds):
    rows = {}
    rows["python -c pass (floor)"] = timed([sys.executable, "-c", "pass"], env)
    rows["import numpy (floor)"] = timed([sys.executable, "-c", "import numpy"], env)
    rows["import numpy + the scipy modules synth uses (floor)"] = timed([sys.executable, "-c", SCIPY_USED], env)
    rows["motiongraph --help"] = timed(cli + ["--help"], env)
    rows["motiongraph cache info"] = timed(cli + ["cache", "info"], env)
    first = first_synth(cli, env, out)
    rows["motiongraph synth (demo curve, second run)"] = timed(cli + ["synth", "--path", DEMO, "--out", out], env)
    return rows, first


def show(title, rows, first, seconds):
    print(f"\n{title}")
    print(f"{'command':55s} {'best s':>8s} {'median s':>9s}")
    for name, (b, m) in rows.items():
        print(f"{name:55s} {b:8.3f} {m:9.3f}")
    b, m = rows["motiongraph synth (demo curve, second run)"]
    print(f"first synth with an empty cache: {first:.2f} s; second: {seconds:.1f} s of motion at "
          f"{seconds / b:.0f}x real time (best), {seconds / m:.0f}x (median)")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--load", action="store_true", help="also time everything with two busy processes")
    a = ap.parse_args()
    cli = _cli()
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, MOTIONGRAPH_CACHE=os.path.join(tmp, "cache"), PYTHONPYCACHEPREFIX=os.path.join(tmp, "pyc"))
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        out = os.path.join(tmp, "demo.bvh")
        first_synth(cli, env, out)
        seconds, warm = in_process(env)
        quiet, first = run(cli, env, out, seconds)
        show("quiet", quiet, first, seconds)
        print(f"in a warm process the same synthesis takes {warm:.3f} s ({seconds / warm:.0f}x real time)")
        result = {"demo_seconds_of_motion": round(seconds, 2), "in_process_s": round(warm, 3),
                  "help_s": round(quiet["motiongraph --help"][0], 3),
                  "cache_info_s": round(quiet["motiongraph cache info"][0], 3),
                  "first_synth_s": round(first, 2),
                  "second_synth_s": round(quiet["motiongraph synth (demo curve, second run)"][0], 3),
                  "second_synth_median_s": round(quiet["motiongraph synth (demo curve, second run)"][1], 3),
                  "second_synth_x_real_time": round(seconds / quiet["motiongraph synth (demo curve, second run)"][0], 1),
                  "floor_python_s": round(quiet["python -c pass (floor)"][0], 3),
                  "floor_numpy_s": round(quiet["import numpy (floor)"][0], 3),
                  "floor_scipy_s": round(quiet["import numpy + the scipy modules synth uses (floor)"][0], 3)}
        if a.load:
            with busy(2):
                loaded, lfirst = run(cli, env, out, seconds)
            show("2 busy processes", loaded, lfirst, seconds)
            result.update(loaded_help_s=round(loaded["motiongraph --help"][0], 3),
                          loaded_second_synth_s=round(loaded["motiongraph synth (demo curve, second run)"][0], 3),
                          loaded_floor_scipy_s=round(
                              loaded["import numpy + the scipy modules synth uses (floor)"][0], 3))
    print(json.dumps(result))


if __name__ == "__main__":
    main()
