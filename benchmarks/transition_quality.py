"""Transition quality of five methods on the shipped library: see motiongraph.bench.

Usage: python benchmarks/transition_quality.py [--quick] [--out DIR]
Same as ``motiongraph bench``; prints the summary table and writes report.md, results.json
and plots into DIR (default ./motiongraph-bench). JSON line last.
"""
from __future__ import annotations

import argparse
import json
import sys

from motiongraph import bench
from motiongraph.library import LibraryBuilder


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default="motiongraph-bench")
    a = ap.parse_args()
    result = bench.run(LibraryBuilder().build(), quick=a.quick)
    files = bench.write_report(result, a.out)
    print(open(files["report"]).read())
    s = result["summary"]
    print(json.dumps({m: {k: round(v, 4) for k, v in s[m].items()} for m in bench.METHODS}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
