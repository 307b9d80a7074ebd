"""Batch synthesis for datasets: many curves, many seeds, serially or on Dask.

``motiongraph synth-batch CURVES_DIR --out DIR [--workers N | --scheduler ADDRESS]
[--seeds 0-9]`` walks every curve file of a folder (``*.json``, ``*.csv``, ``*.svg``) with
every seed. Each job writes ``NAME_sSEED.bvh`` and ``NAME_sSEED.json`` (its report)
atomically, and the batch writes ``manifest.csv``: one row per output with its report's
figures.

A job is a pure function of (library, curve file, seed, options): its BVH bytes are the
same serially, on any worker and on a rerun (BLAS is held to one thread in every job, so
no result depends on how many threads a machine starts). On Dask, jobs are submitted with
retries, and a job whose worker is lost mid-run is rescheduled by the scheduler, so its
curve is rerun elsewhere; a job that fails on its input (a bad curve) is reported in the
manifest with its error, and the others go on.
"""
from __future__ import annotations

import csv
import io
import re
import time
from pathlib import Path
from typing import NamedTuple

from .errors import MotionGraphError

__all__ = ["Job", "jobs_for", "parse_seeds", "run_job", "run_batch", "MANIFEST_FIELDS", "write_manifest"]

CURVE_SUFFIXES = (".json", ".csv", ".svg")
MAX_JOBS = 100_000
MANIFEST_FIELDS = ("name", "curve", "seed", "status", "error", "bvh", "frames", "seconds", "target_length_m",
                   "walk_length_m", "planner", "deviation_mean_m", "deviation_p95_m", "end_gap_m",
                   "footplant_drift_mean_cm", "foot_skate_cm_s", "max_accel_m_s2", "turn_agreement",
                   "pelvis_drop_max_m", "stretch_max", "out_of_reach_frames", "plan_shape_deviation_m", "warnings")


class Job(NamedTuple):
    """One output: the curve file, the seed, and the output's name (no suffix)."""

    curve: str
    seed: int
    name: str


def parse_seeds(text: str) -> list:
    """``"0-9"``, ``"3"`` or ``"0,2,5-7"`` as a sorted list of distinct seeds."""
    seeds = set()
    for part in str(text).split(","):
        m = re.fullmatch(r"\s*(\d{1,9})\s*(?:-\s*(\d{1,9})\s*)?", part)
        if not m:
            raise MotionGraphError(f"seeds: expected e.g. 0-9 or 0,3,5-7, got {text[:40]!r}")
        lo, hi = int(m.group(1)), int(m.group(2) or m.group(1))
        if hi < lo:
            raise MotionGraphError(f"seeds: bad range {part.strip()!r} (it ends below its start)")
        if hi - lo >= MAX_JOBS:
            raise MotionGraphError(f"seeds: range {part.strip()!r} holds {hi - lo + 1:,} seeds; at most {MAX_JOBS:,}")
        seeds.update(range(lo, hi + 1))
    return sorted(seeds)


def jobs_for(curves_dir, seeds) -> list:
    """Jobs for every curve file directly in ``curves_dir`` and every seed, in name order."""
    d = Path(curves_dir)
    if not d.is_dir():
        raise MotionGraphError(f"{d}: not a folder of curves")
    files = sorted(p for p in d.iterdir() if p.suffix.lower() in CURVE_SUFFIXES and p.is_file())
    if not files:
        raise MotionGraphError(f"{d}: no curve files ({', '.join(CURVE_SUFFIXES)})")
    if len(files) * len(seeds) > MAX_JOBS:
        raise MotionGraphError(f"{len(files)} curves x {len(seeds)} seeds is more than {MAX_JOBS} outputs")
    return [Job(str(f), int(s), f"{f.stem}_s{s}") for f in files for s in seeds]


_LIBRARIES: dict = {}


def _library(path):
    """The library of ``path`` (None: the shipped one, from the cache), once per process."""
    key = str(path) if path else None
    if key not in _LIBRARIES:
        from .library import cached, load
        _LIBRARIES[key] = load(path) if path else cached()[0]
    return _LIBRARIES[key]


def run_job(job: Job, out_dir: str, library: str | None = None, options: dict | None = None) -> dict:
    """Synthesise one job into ``out_dir``; a manifest row. ``options`` go to
    :func:`~motiongraph.synth.synthesize` (``svg_scale`` to the curve reader). Input errors become the row's
    ``error``; anything else (a lost worker, a full disk) propagates, so Dask retries it."""
    import json

    from threadpoolctl import threadpool_limits

    from . import bvh
    from .curves import load_curve
    from .synth import synthesize
    from .util import atomic_write_text
    row = {"name": job.name, "curve": Path(job.curve).name, "seed": job.seed}
    out = Path(out_dir)
    try:
        opts = dict(options or {})
        svg_scale = opts.pop("svg_scale", None)
        with threadpool_limits(1, user_api="blas"):
            curve = load_curve(job.curve, svg_scale=svg_scale)
            motion, rep = synthesize(_library(library), curve, seed=job.seed, **opts)
    except MotionGraphError as e:
        return {**row, "status": "failed", "error": str(e)[:300]}
    bvh.write(motion, out / f"{job.name}.bvh")
    atomic_write_text(out / f"{job.name}.json", json.dumps(rep, indent=1) + "\n")
    d = rep["path_deviation_m"]
    return {**row, "status": "ok", "error": "", "bvh": f"{job.name}.bvh", "frames": rep["frames"],
            "seconds": rep["seconds"], "target_length_m": rep["target_length_m"],
            "walk_length_m": rep["walk_length_m"], "planner": rep["planner"], "deviation_mean_m": d["mean"],
            "deviation_p95_m": d["p95"], "end_gap_m": rep["end_gap_m"],
            "footplant_drift_mean_cm": rep["footplant_drift_cm"]["mean"], "foot_skate_cm_s": rep["foot_skate_cm_s"],
            "max_accel_m_s2": rep["max_accel_m_s2"], "turn_agreement": rep["plan"]["turn_agreement"],
            **{k: (rep["reach"] or {}).get(k) for k in ("pelvis_drop_max_m", "stretch_max", "out_of_reach_frames")},
            "plan_shape_deviation_m": rep["plan"]["shape_deviation_m"]["mean"], "warnings": len(rep["warnings"])}


def run_batch(jobs, out_dir, *, library: str | None = None, options: dict | None = None, workers: int | None = None,
              scheduler: str | None = None, progress=None, retries: int = 3, job_fn=run_job) -> list:
    """Run every job; rows in job order. Serial in this process unless ``workers`` (a
    local Dask cluster) or ``scheduler`` (an existing one) is given. ``progress(done,
    total)`` after each job. ``job_fn`` is the function run per job (a test can wrap it)."""
    jobs = list(jobs)
    out_dir = str(Path(out_dir).resolve())
    library = str(Path(library).resolve()) if library else None
    if not (workers or scheduler):
        rows = []
        for n, job in enumerate(jobs):
            rows.append(job_fn(job, out_dir, library, options))
            if progress:
                progress(n + 1, len(jobs))
        return rows
    from .distributed import client_for
    if library is None:
        from .library import cached
        cached()            # build and cache the shipped library once, before the workers load it
    client, cluster = client_for(scheduler=scheduler, workers=workers)
    try:
        from dask.distributed import as_completed
        futures = [client.submit(job_fn, job, out_dir, library, options, pure=False, retries=retries,
                                 key=f"motiongraph-synth-{n}-{job.name}-{time.time_ns()}")
                   for n, job in enumerate(jobs)]
        index = {f.key: n for n, f in enumerate(futures)}
        rows = [None] * len(jobs)
        for done, fut in enumerate(as_completed(futures), 1):
            rows[index[fut.key]] = fut.result()
            if progress:
                progress(done, len(jobs))
        return rows
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def write_manifest(rows, path) -> Path:
    """``manifest.csv`` of the rows (columns :data:`MANIFEST_FIELDS`), atomically."""
    from .util import atomic_write_text
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=MANIFEST_FIELDS, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in MANIFEST_FIELDS})
    return atomic_write_text(Path(path), buf.getvalue())
