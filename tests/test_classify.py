"""Clip categories from the motion itself, manifests that override them, builds that account
for every clip, and skeleton mismatches that name their difference (real shipped clips)."""
from __future__ import annotations

import dataclasses
import json
import shutil

import numpy as np
import pytest

from motiongraph import bvh
from motiongraph.classify import category_from_name, classify, skeleton_difference
from motiongraph.library import LibraryBuilder
from motiongraph.resources import shipped_clip, shipped_library_dir

# the 17 dataset-2 walk and turn clips the motion graph has always held
SEVENTEEN = ["dataset-2_walk_normal_00%d" % i for i in (1, 2, 3)] + [
    f"dataset-2_walk_{s}_001" for s in ("active", "elderly", "exhausted", "feminine", "masculine", "youthful")] + [
    "dataset-2_walk-turn-left_normal_001", "dataset-2_walk-turn-left_normal_002", "dataset-2_walk-turn-left_active_001",
    "dataset-2_walk-turn-left_elderly_001", "dataset-2_walk-turn-right_normal_001",
    "dataset-2_walk-turn-right_normal_002", "dataset-2_walk-turn-right_feminine_001",
    "dataset-2_walk-turn-right_exhausted_001"]


@pytest.mark.parametrize("name", SEVENTEEN)
def test_classification_agrees_with_the_names(name):
    assert len(SEVENTEEN) == 17
    assert classify(bvh.read(shipped_clip(name))).category == category_from_name(name)


@pytest.mark.parametrize("name, category", [
    ("dataset-2_run_normal_001", "run"), ("dataset-1_run_tired_001", "run"), ("dataset-1_dash_active_001", "run"),
    ("dataset-1_walk-back_active_001", "walk-back"), ("dataset-1_walk-back_old_001", "walk-back"),
    ("dataset-1_dance-short_normal_001", "other"), ("01_01", "other"), ("02_01", "walk"), ("12_01", "walk"),
])
def test_classification_of_other_motions(name, category):
    c = classify(bvh.read(shipped_clip(name)))
    assert c.category == category, c


def test_the_motion_wins_over_a_wrong_name():
    # this take is named a right turn, but the actor turns left by about 78 degrees
    c = classify(bvh.read(shipped_clip("dataset-2_walk-turn-right_normal_004")))
    assert c.category == "turn-left" and c.turn_deg > 45


def test_a_folder_without_a_manifest_is_classified_and_accounted_for(tmp_path):
    for name in ("02_01", "01_01", "dataset-2_walk_normal_001"):
        shutil.copy(shipped_clip(name), tmp_path / f"{name}.bvh")
    lib = LibraryBuilder().build([tmp_path])
    rows = {r["file"].split("/")[-1]: r for r in lib.info()["clips_report"]}
    assert set(rows) == {"02_01.bvh", "01_01.bvh", "dataset-2_walk_normal_001.bvh"}
    assert rows["01_01.bvh"]["kept"] is False and "classed other" in rows["01_01.bvh"]["why"]
    assert rows["02_01.bvh"]["kept"] and rows["02_01.bvh"]["category"] == "walk"
    # another skeleton family: moved onto the first clip's skeleton through a joint map
    assert rows["dataset-2_walk_normal_001.bvh"]["kept"]
    assert "retargeted by joint map" in rows["dataset-2_walk_normal_001.bvh"]["why"]
    assert [c.name for c in lib.clips] == ["02_01", "dataset-2_walk_normal_001"]


def test_a_manifest_overrides_categories_styles_and_frames(tmp_path):
    shutil.copy(shipped_clip("dataset-2_walk_normal_001"), tmp_path / "a.bvh")
    shutil.copy(shipped_clip("dataset-2_walk_normal_002"), tmp_path / "b.bvh")
    (tmp_path / "manifest.csv").write_text("file,category,style,start,stop\na.bvh,turn-left,proud,10,200\n"
                                           "b.bvh,,sleepy,,\n")
    lib = LibraryBuilder().build([tmp_path])
    by = {c.name: c for c in lib.clips}
    assert by["a"].category == "turn-left" and by["a"].style == "proud" and by["a"].num_frames == 190
    assert by["b"].category == "walk" and by["b"].style == "sleepy"          # classified, styled
    (tmp_path / "manifest.csv").unlink()
    (tmp_path / "manifest.json").write_text(json.dumps({"clips": [{"file": "a.bvh", "category": "run",
                                                                    "style": "x"}]}))
    lib = LibraryBuilder(categories=None).build([tmp_path])
    assert {c.name: c.category for c in lib.clips} == {"a": "run", "b": "walk"}


def test_each_skeleton_mismatch_names_its_difference():
    sk = bvh.read(shipped_clip("dataset-2_walk_normal_001")).skeleton
    assert skeleton_difference(sk, sk) is None
    names = list(sk.names)
    names[5] = "Skull"
    assert "named 'Skull'" in skeleton_difference(sk, dataclasses.replace(sk, names=tuple(names)))
    parents = np.array(sk.parents)
    parents[6] = 2
    assert "hierarchy" in skeleton_difference(sk, dataclasses.replace(sk, parents=parents))
    ch = list(sk.channels)
    ch[3] = ("Xrotation", "Yrotation", "Zrotation")
    assert "channels" in skeleton_difference(sk, dataclasses.replace(sk, channels=tuple(ch)))
    off = np.array(sk.offsets)
    off[8] *= 1.2
    assert "bone lengths differ" in skeleton_difference(sk, dataclasses.replace(sk, offsets=off))
    other = bvh.read(shipped_clip("12_01")).skeleton
    assert "31 joints against 22" in skeleton_difference(sk, other)


def test_cli_build_prints_a_line_per_clip(tmp_path):
    import subprocess
    import sys
    for name in ("02_01", "01_01"):
        shutil.copy(shipped_clip(name), tmp_path / f"{name}.bvh")
    r = subprocess.run([sys.executable, "-m", "motiongraph", "library", "build", str(tmp_path), "--out",
                        str(tmp_path / "lib")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "kept     walk       02_01.bvh" in r.stdout and "dropped  other      01_01.bvh" in r.stdout
    info = json.loads(subprocess.run([sys.executable, "-m", "motiongraph", "library", "info", str(tmp_path / "lib"),
                                      "--json"], capture_output=True, text=True).stdout)
    assert len(info["clips_report"]) == 2 and shipped_library_dir().exists()


def test_retargeting_a_cmu_walk_onto_another_subject_keeps_its_plants():
    from motiongraph import metrics
    from motiongraph.classify import leg_length, retarget
    from motiongraph.errors import SkeletonError
    src = bvh.read(shipped_clip("12_01"))
    ref = bvh.read(shipped_clip("02_01")).skeleton
    moved, ratio = retarget(src, ref)
    assert moved.skeleton is ref and ratio == pytest.approx(leg_length(ref) / leg_length(src.skeleton))
    d_src, d_new = metrics.footplant_drift(src).mean, metrics.footplant_drift(moved).mean
    naive = metrics.footplant_drift(src.with_(skeleton=ref)).mean
    assert d_new <= 1.5 * d_src and naive > 2 * d_new          # scaling and cleanup both matter
    assert metrics.pops(moved[2:]).max <= 1.5 * metrics.pops(src[2:]).max   # frame 0 is CMU's T-pose
    with pytest.raises(SkeletonError, match="joints against"):
        retarget(src, bvh.read(shipped_clip("dataset-2_walk_normal_001")).skeleton)


def test_a_library_of_two_cmu_subjects_builds_and_synthesises(tmp_path):
    from motiongraph.curves import load_curve
    from motiongraph.synth import synthesize
    for name in ("02_01", "12_01"):
        shutil.copy(shipped_clip(name), tmp_path / f"{name}.bvh")
    lib = LibraryBuilder().build([tmp_path])
    assert {c.name for c in lib.clips} == {"02_01", "12_01"}
    row = [r for r in lib.info()["clips_report"] if r["file"].endswith("12_01.bvh")][0]
    assert "retargeted onto 02_01" in row["why"]
    motion, report = synthesize(lib, load_curve("arc:radius=6,angle=60"))
    assert report["path_deviation_m"]["mean"] < 0.05 and report["footplant_drift_cm"]["mean"] <= 1.0


def test_styles_come_from_file_names_without_a_manifest(tmp_path):
    from motiongraph.classify import style_from_name
    assert style_from_name("dataset-2_walk-turn-left_elderly_001") == "elderly"
    assert style_from_name("angry_13_000") == "angry" and style_from_name("02_01") == ""
    for name in ("dataset-1_walk_giant_001", "dataset-2_walk_normal_001"):
        shutil.copy(shipped_clip(name), tmp_path / f"{name}.bvh")
    lib = LibraryBuilder().build([tmp_path])
    assert {c.name: c.style for c in lib.clips} == {"dataset-1_walk_giant_001": "giant",
                                                   "dataset-2_walk_normal_001": "normal"}
    assert set(lib.styles) == {"giant", "normal"}


def test_a_stretched_edit_is_not_taken_for_a_capture(tmp_path):
    # a constrained edit's output with lengthened legs (its knees and ankles translated
    # along their bones, by a changing amount) is accounted for and left out; the captures
    # beside it are kept (a constant lengthening is just another skeleton's bone length)
    import numpy as np
    for name in ("dataset-2_walk_normal_001", "dataset-2_walk_normal_002"):
        shutil.copy(shipped_clip(name), tmp_path / f"{name}.bvh")
    m = bvh.read(shipped_clip("dataset-2_walk_normal_003"))
    st = np.ones((m.num_frames, m.skeleton.num_joints))
    st[:, m.skeleton.legs["left"].knee] = 1.0 + 0.02 * np.sin(np.arange(m.num_frames) / 9.0) ** 2
    bvh.write(m.with_(stretch=st), tmp_path / "edited.bvh")
    lib = LibraryBuilder().build([tmp_path])
    rows = {r["file"].split("/")[-1]: r for r in lib.info()["clips_report"]}
    assert rows["edited.bvh"]["kept"] is False and "stretch" in rows["edited.bvh"]["why"]
    assert sorted(c.name for c in lib.clips) == ["dataset-2_walk_normal_001", "dataset-2_walk_normal_002"]
