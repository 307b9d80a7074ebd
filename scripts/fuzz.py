"""A long fuzz campaign against the command line's contract (a maintainer's tool).

Mutates real shipped BVH files (byte flips, dropped and repeated lines, swapped tokens,
truncations, extreme numbers, lying headers) and makes hostile curves (specs and JSON),
runs ``info``/``convert``/``edit``/``synth`` on each in-process, and prints a table of
input classes by accepted, refused and defect, then every defect with its reproducer seed.

Usage: python scripts/fuzz.py [--bvh 1500] [--curves 300] [--seed 0]. Exit 1 on a defect.
"""
from __future__ import annotations

import argparse
import random
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from fuzzing import (MUTATIONS, SEED_CLIPS, Outcome, bvh_case, curve_case,  # noqa: E402
                     random_curve_json, random_spec, seed_bytes)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--bvh", type=int, default=1500)
    ap.add_argument("--curves", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    seeds = {name: seed_bytes(name) for name in SEED_CLIPS}
    table, defects = Counter(), []
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for n in range(a.bvh):
            rng = random.Random(a.seed * 1_000_003 + n)
            clip, mutation = rng.choice(SEED_CLIPS), rng.choice(sorted(MUTATIONS))
            command = rng.choice(["info", "convert", "convert", "edit"])
            outcome, detail = bvh_case(MUTATIONS[mutation](seeds[clip], rng), command, folder)
            table[(f"bvh {mutation}", command, outcome)] += 1
            if outcome == Outcome.DEFECT:
                defects.append((f"bvh {mutation} {command} clip={clip} case={n}", detail))
        for n in range(a.curves):
            rng = random.Random(a.seed * 1_000_003 + 10 ** 6 + n)
            as_spec = rng.random() < 0.5
            curve = random_spec(rng) if as_spec else random_curve_json(rng)
            command = "synth" if rng.random() < 0.15 else "edit"
            outcome, detail = curve_case(curve, folder, command)
            kind = "curve spec" if as_spec else "curve json"
            table[(kind, command, outcome)] += 1
            if outcome == Outcome.DEFECT:
                defects.append((f"{kind} {command} {curve if as_spec else ''} case={n}", detail))
    classes = sorted({(k[0], k[1]) for k in table})
    print(f"{'input class':28s} {'command':8s} {'accepted':>9s} {'refused':>8s} {'defect':>7s}")
    for cls, cmd in classes:
        row = [table[(cls, cmd, o)] for o in (Outcome.ACCEPTED, Outcome.REFUSED, Outcome.DEFECT)]
        print(f"{cls:28s} {cmd:8s} {row[0]:9d} {row[1]:8d} {row[2]:7d}")
    total = sum(table.values())
    print(f"\n{total} cases in {time.perf_counter() - t0:.0f} s: "
          f"{sum(v for k, v in table.items() if k[2] == Outcome.ACCEPTED)} accepted, "
          f"{sum(v for k, v in table.items() if k[2] == Outcome.REFUSED)} refused, {len(defects)} defects")
    for what, detail in defects[:50]:
        print(f"DEFECT {what}: {detail}")
    return 1 if defects else 0


if __name__ == "__main__":
    sys.exit(main())
