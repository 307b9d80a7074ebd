"""The transition-quality benchmark: its pieces on known cases, and the report end to end."""
from __future__ import annotations

import json

import numpy as np
import pytest

from motiongraph import bench
from motiongraph.errors import MotionGraphError
from motiongraph.library import LibraryBuilder
from motiongraph.resources import shipped_clip
from motiongraph.cli import main


@pytest.fixture(scope="module")
def tiny():
    return LibraryBuilder().build([shipped_clip("dataset-2_walk_normal_003"), shipped_clip("dataset-2_walk_normal_002"),
                  shipped_clip("dataset-2_walk_normal_001")])


def test_spring_decays_offset_and_matches_velocity():
    x0, v0, hl = np.array([1.0]), np.array([0.0]), 0.1
    t = np.array([0.0, 0.1, 1.0])
    x = bench._spring(x0, v0, t, hl)[:, 0]
    assert x[0] == pytest.approx(1.0)
    assert x[2] < 1e-4                 # gone after ten half-lives
    assert 0.0 < x[1] < 1.0
    # with an initial velocity offset the curve starts with that slope
    x = bench._spring(np.array([0.0]), np.array([2.0]), np.array([0.0, 1e-6]), hl)[:, 0]
    assert (x[1] - x[0]) / 1e-6 == pytest.approx(2.0, rel=1e-3)


def test_npss_is_zero_for_identical_and_grows_with_difference():
    t = np.linspace(0, 2 * np.pi, 60)
    a = np.stack([np.sin(t), np.cos(2 * t)], -1)
    assert bench._npss(a, a) == pytest.approx(0.0, abs=1e-12)
    b = np.stack([np.sin(5 * t), np.cos(7 * t)], -1)
    assert bench._npss(b, a) > bench._npss(a + 0.01 * b, a)


def test_report_has_every_table(tiny, tmp_path):
    result = bench.run(tiny, quick=True, curves=["line:length=8"])
    files = bench.write_report(result, tmp_path / "r")
    md = files["report"].read_text()
    for title in ("## Footplants", "## Pops at the seam", "## Pose error", "held-out capture", "## Time",
                  "## Path following",
                  "## Where ours wins and loses"):
        assert title in md
    for m in bench.METHODS:
        assert md.count(f"| {m} |") >= 5
    data = json.loads(files["json"].read_text())
    s = data["summary"]
    # honest properties of the methods: aligning removes the naive splice's jump; ours holds
    # the plants at the seam best; the aligned splice is the captured window itself
    assert s["naive splice"]["root_dv_m_s"] > 10 * s["aligned splice"]["root_dv_m_s"]
    uncleaned = [m for m in bench.METHODS if m not in ("ours", "inertialization + cleanup")]
    assert s["ours"]["drift_mean_cm"] <= min(s[m]["drift_mean_cm"] for m in uncleaned)
    # the solver helps inertialization too: like is compared with like
    assert s["inertialization + cleanup"]["drift_mean_cm"] < s["inertialization"]["drift_mean_cm"]
    assert s["aligned splice"]["l2p"] == pytest.approx(0.0, abs=1e-6)
    # against a capture no method is built from, the aligned splice has no free zero
    assert all(np.isfinite(s[m]["l2p_held_out"]) for m in bench.METHODS)
    assert s["aligned splice"]["l2p_held_out"] > 0.05
    assert s["aligned + blend"]["accel_over_p99"] < s["aligned splice"]["accel_over_p99"]
    assert {p.name for p in files["plots"]} == {"metrics.png", "feet_at_seam.png"}


def test_user_transition_csv(tiny, tmp_path):
    f = tmp_path / "t.csv"
    names = [c.name for c in tiny.clips]
    f.write_text(f"clip,frame,clip,frame\n{names[0]},60,{names[1]},120\n0,100,0,50\n")
    ts = bench.read_transition_csv(tiny, f)
    assert [(t.a, t.i, t.b, t.j) for t in ts] == [(0, 60, 1, 120), (0, 100, 0, 50)]
    r = bench.run(tiny, transitions=ts, quick=True, curves=["line:length=5"])
    assert len(r["per_transition"]["ours"]) == 2
    f.write_text("a,1,b\n")
    with pytest.raises(MotionGraphError):
        bench.read_transition_csv(tiny, f)
    f.write_text("0,0,1,5000\n")
    with pytest.raises(MotionGraphError, match="out of range"):
        bench.read_transition_csv(tiny, f)


def test_cli_bench(tmp_path, capsys):
    src = [str(shipped_clip("dataset-2_walk_normal_003")), str(shipped_clip("dataset-2_walk_normal_002"))]
    assert main(["bench", *src, "--quick", "--out", str(tmp_path / "b")]) == 0
    out = capsys.readouterr().out
    assert "ours" in out and (tmp_path / "b" / "report.md").is_file()


def test_transition_cleanup_lets_the_knee_close_a_blends_shortfall(tiny):
    """A blend's own leg extension understates its clips', so at a transition's plants the
    cleanup lets the knee ask up to REACH_SLACK of the leg beyond it before lowering the
    pelvis: the cleaned pose stays nearer the blend (L2P 1.46 on the shipped library where
    no margin gives 2.05) with the plants as well held."""
    from motiongraph import metrics
    from motiongraph.constraints import Footplants
    from motiongraph.solve import REACH_SLACK, ConstraintSolver, cleanup
    assert REACH_SLACK > 0
    moved = {True: [], False: []}
    drift = {True: [], False: []}
    for t in bench.select_transitions(tiny, n=8, cyclic=2):
        m, c, _ = bench._blend(tiny, t)
        fp0 = tiny.clips[0].footplants
        fp = Footplants(fp0.joints, fp0.legs, fp0.roles, c, tiny.fps)
        for margin in (True, False):
            r = cleanup(m, fp, solver=ConstraintSolver(**({} if margin else {"reach_slack": 0.0})))
            root = m.skeleton.root
            moved[margin].append(np.abs(r.motion.positions[:, root] - m.positions[:, root]).max())
            drift[margin].append(metrics.footplant_drift(r.motion).mean)
    assert np.mean(moved[True]) < 0.8 * np.mean(moved[False])
    assert np.nanmean(drift[True]) <= np.nanmean(drift[False]) + 0.05
