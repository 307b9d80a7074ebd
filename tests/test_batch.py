"""synth-batch: many curves and seeds, serially or on Dask, identical to single runs."""
from __future__ import annotations

import csv
import functools
import json
import os
import sys

import pytest

from motiongraph.batch import jobs_for, parse_seeds, run_batch, run_job
from motiongraph.cli import main
from motiongraph.errors import MotionGraphError


@pytest.fixture(scope="module")
def curves(tmp_path_factory):
    d = tmp_path_factory.mktemp("curves")
    (d / "bend.json").write_text('{"points": [[0, 0], [3, 0], [6, 2], [8, 5]]}')
    (d / "wave.csv").write_text("x,z\n0,0\n2,1\n4,0\n6,-1\n8,0\n")
    (d / "notes.txt").write_text("not a curve")
    return d


@pytest.fixture(scope="module")
def serial(curves, tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    assert main(["synth-batch", str(curves), "--out", str(out), "--seeds", "0-1"]) == 0
    return out


def _rows(folder):
    with open(folder / "manifest.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_batch_writes_every_curve_and_seed_with_a_manifest(serial):
    rows = _rows(serial)
    assert [r["name"] for r in rows] == ["bend_s0", "bend_s1", "wave_s0", "wave_s1"]
    for r in rows:
        assert r["status"] == "ok" and (serial / r["bvh"]).is_file() and (serial / f"{r['name']}.json").is_file()
        # (seed 1 turns this short bend with three toe pivots the metric reads as 4-7 cm of
        # drift each; the mean over its 19 toe contacts is about 1 cm)
        assert float(r["deviation_mean_m"]) < 0.05 and float(r["footplant_drift_mean_cm"]) < 1.5
        assert int(r["frames"]) > 100
        assert 0.0 <= float(r["pelvis_drop_max_m"]) < 0.1 and int(r["out_of_reach_frames"]) == 0   # the edit's reach
        # the plan's own measure and the report's warnings, counted (none on curves this gentle)
        report = json.loads((serial / f"{r['name']}.json").read_text())
        assert float(r["plan_shape_deviation_m"]) == report["plan"]["shape_deviation_m"]["mean"] < 0.15
        assert int(r["warnings"]) == len(report["warnings"]) == 0
    # other seeds walk the same curve with other captured steps
    assert (serial / "bend_s0.bvh").read_bytes() != (serial / "bend_s1.bvh").read_bytes()


def test_batch_outputs_are_the_bytes_of_single_synth_runs(serial, curves, tmp_path):
    for name, curve, seed in (("bend_s1", "bend.json", 1), ("wave_s0", "wave.csv", 0)):
        out = tmp_path / f"{name}.bvh"
        assert main(["synth", "--path", str(curves / curve), "--out", str(out), "--seed", str(seed)]) == 0
        assert out.read_bytes() == (serial / f"{name}.bvh").read_bytes()


def test_a_bad_curve_is_reported_in_the_manifest_and_the_rest_go_on(curves, tmp_path, capsys):
    d = tmp_path / "mixed"
    d.mkdir()
    (d / "good.json").write_text((curves / "bend.json").read_text())
    (d / "broken.json").write_text('{"points": [[0, 0], [NaN, 1]]}')
    out = tmp_path / "out"
    assert main(["synth-batch", str(d), "--out", str(out)]) == 2
    rows = {r["name"]: r for r in _rows(out)}
    assert rows["good_s0"]["status"] == "ok" and rows["broken_s0"]["status"] == "failed"
    assert rows["broken_s0"]["error"]
    assert "1 of 2 failed" in capsys.readouterr().err


@pytest.mark.parametrize("bad, words", [("5-2", "bad range"), ("x", "expected"), ("0-99999999", "at most 100,000")])
def test_bad_seed_lists_are_refused(bad, words):
    with pytest.raises(MotionGraphError, match=words):
        parse_seeds(bad)


def test_seeds_and_folders(curves, tmp_path):
    assert parse_seeds("0,3,5-7,3") == [0, 3, 5, 6, 7]
    assert [j.name for j in jobs_for(curves, [2])] == ["bend_s2", "wave_s2"]
    with pytest.raises(MotionGraphError, match="no curve files"):
        jobs_for(tmp_path, [0])
    assert main(["synth-batch", str(tmp_path / "nope"), "--out", str(tmp_path / "o")]) == 2


def _dies_once(flag, job, *args):
    """Run a job, but the first time (while ``flag`` exists) kill this worker process."""
    if job.name == "wave_s0" and os.path.exists(flag):
        os.remove(flag)
        os._exit(1)  # the worker is lost mid-batch
    return run_job(job, *args)


def test_dask_batch_matches_serial_and_reruns_a_lost_workers_curve(serial, curves, tmp_path):
    pytest.importorskip("dask.distributed", reason="Dask is not installed (the dask extra)")
    import cloudpickle
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    flag = tmp_path / "kill-once"
    flag.write_text("x")
    out = tmp_path / "dask"
    out.mkdir()
    jobs = jobs_for(curves, [0, 1])
    rows = run_batch(jobs, out, workers=2, job_fn=functools.partial(_dies_once, str(flag)))
    assert not flag.exists()                              # a worker really died
    assert [r["status"] for r in rows] == ["ok"] * 4
    for j in jobs:
        assert (out / f"{j.name}.bvh").read_bytes() == (serial / f"{j.name}.bvh").read_bytes()
