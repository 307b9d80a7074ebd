"""Joint maps across skeleton families, retargeting through them, and one library from
three sources: Bandai Namco, CMU (two subjects) and a Mixamo-style skeleton."""
from __future__ import annotations

import re

import numpy as np
import pytest

import motiongraph as mg
from motiongraph import metrics
from motiongraph.errors import SkeletonError
from motiongraph.jointmap import infer_map, pose_reference, retarget_mapped
from motiongraph.library import LibraryBuilder
from motiongraph.resources import shipped_clip
from motiongraph.skeleton import Skeleton

BANDAI = ["dataset-2_walk_normal_001", "dataset-2_walk_normal_003", "dataset-2_walk-turn-left_normal_001",
          "dataset-2_walk-turn-right_normal_001", "dataset-2_walk-turn-left_normal_002",
          "dataset-2_walk-turn-right_normal_002"]


def mixamo_style(m: mg.Motion) -> mg.Motion:
    """A CMU capture on a skeleton of another family, as a Mixamo export would have it:
    every joint renamed (``mixamorig:`` names), the finger joints dropped (leaves, so the
    rest of the pose is exact), every joint's channels in XYZ order. Written in centimetres
    by the caller. The motion is the capture's own; only the skeleton's description differs."""
    sk = m.skeleton
    rename = {"Hips": "Hips", "LHipJoint": "LeftHipJoint", "RHipJoint": "RightHipJoint", "LeftUpLeg": "LeftUpLeg",
              "LeftLeg": "LeftLeg", "LeftFoot": "LeftFoot", "LeftToeBase": "LeftToeBase", "RightUpLeg": "RightUpLeg",
              "RightLeg": "RightLeg", "RightFoot": "RightFoot", "RightToeBase": "RightToeBase",
              "LowerBack": "Spine", "Spine": "Spine1", "Spine1": "Spine2", "Neck": "Neck", "Neck1": "Neck1",
              "Head": "Head", "LeftShoulder": "LeftShoulder", "LeftArm": "LeftArm", "LeftForeArm": "LeftForeArm",
              "LeftHand": "LeftHand", "RightShoulder": "RightShoulder", "RightArm": "RightArm",
              "RightForeArm": "RightForeArm", "RightHand": "RightHand"}
    keep = [j for j, n in enumerate(sk.names) if not re.search("Finger|Index|Thumb", n)]
    new = {old: k for k, old in enumerate(keep)}
    parents = np.array([new[sk.parents[j]] if sk.parents[j] >= 0 else -1 for j in keep])
    ch = tuple(("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation") if j == sk.root
               else ("Xrotation", "Yrotation", "Zrotation") for j in keep)
    ends = [e for e, p in enumerate(sk.end_parents) if p in new]
    out = Skeleton(names=tuple("mixamorig:" + rename[sk.names[j]] for j in keep), parents=parents,
                   offsets=sk.offsets[keep], channels=ch, end_sites=sk.end_sites[ends],
                   end_parents=np.array([new[sk.end_parents[e]] for e in ends], dtype=int), root=new[sk.root])
    return m.with_(skeleton=out, rotations=m.rotations[:, keep])


@pytest.fixture(scope="module")
def mixamo_file(tmp_path_factory):
    m = mg.read_bvh(shipped_clip("02_01"))
    f = tmp_path_factory.mktemp("mixamo") / "mixamo_walk.bvh"
    mg.write_bvh(mixamo_style(m), f, units="cm")
    return f


def test_maps_are_inferred_on_three_families(mixamo_file):
    b = infer_map(mg.read_bvh(shipped_clip(BANDAI[0])).skeleton)
    c = infer_map(mg.read_bvh(shipped_clip("12_01")).skeleton)
    x = mg.read_bvh(mixamo_file).skeleton
    mx = infer_map(x)
    names = lambda sk, mp: {p: sk.names[j] for p, j in mp.items()}
    cmu = names(mg.read_bvh(shipped_clip("12_01")).skeleton, c)
    assert cmu["chest"] == "Spine1" and cmu["left_upper_arm"] == "LeftArm" and cmu["left_upper_leg"] == "LeftUpLeg"
    assert cmu["spine"] == "LowerBack" and cmu["right_toe"] == "RightToeBase"
    assert names(x, mx)["chest"] == "mixamorig:Spine2" and names(x, mx)["left_hand"] == "mixamorig:LeftHand"
    assert set(b) == set(c) == set(mx)          # every part on every family


def test_a_skeleton_that_cannot_be_mapped_names_what_is_missing():
    m = mg.read_bvh(shipped_clip(BANDAI[0]))
    sk = m.skeleton
    renamed = Skeleton(names=tuple("Bone%02d" % j if "Hand" in n or n == "Head" else n for j, n in enumerate(sk.names)),
                       parents=sk.parents, offsets=sk.offsets, channels=sk.channels, end_sites=sk.end_sites,
                       end_parents=sk.end_parents, root=sk.root)
    with pytest.raises(SkeletonError, match="no chest, head, left upper arm, left forearm, left hand"):
        infer_map(renamed)
    assert infer_map(renamed, {"head": "Bone05", "left_hand": "Bone09", "right_hand": "Bone13"})["head"] == 5


def test_retargeted_walk_keeps_its_plants_and_its_gait(mixamo_file):
    refs = [mg.read_bvh(shipped_clip(n)) for n in BANDAI[:2]]
    target = refs[0].skeleton
    for src in (mg.read_bvh(shipped_clip("12_01")), mg.read_bvh(mixamo_file)):
        src = src.resample(30)[8:]                  # past the capture's opening T-pose
        out, ratio = retarget_mapped(src, target, pose_reference(refs))
        assert out.skeleton is target and 0.8 < ratio < 1.25
        d_src, d_out = metrics.footplant_drift(src).mean, metrics.footplant_drift(out).mean
        assert d_out <= 1.5 * d_src + 0.1, (d_src, d_out)
        # the same walk: speed scaled by the legs, the feet alternating as captured
        speed = lambda m: np.linalg.norm(np.diff(m.positions[:, m.skeleton.root][:, [0, 2]], axis=0),
                                         axis=1).sum() / m.duration
        assert speed(out) == pytest.approx(ratio * speed(src), rel=0.05)
        # standing: the head well above the hips, the feet below them, throughout
        sk = out.skeleton
        mp = infer_map(sk)
        P = out.positions
        assert (P[:, mp["head"], 1] > P[:, mp["hips"], 1] + 0.3).all()
        assert (P[:, mp["left_foot"], 1] < P[:, mp["hips"], 1] - 0.5).all()
        assert metrics.pops(out).max < 1.5 * metrics.pops(src).max + 20


def test_one_library_from_three_sources_walks_a_circle(mixamo_file):
    lib = LibraryBuilder().build([shipped_clip(n) for n in BANDAI] + [shipped_clip("02_01"), shipped_clip("12_01"), mixamo_file])
    report = {r["file"].rsplit("/", 1)[-1]: r for r in lib.info()["clips_report"]}
    for f in ("02_01.bvh", "12_01.bvh", "mixamo_walk.bvh"):
        assert report[f]["kept"] and "retargeted by joint map" in report[f]["why"], report[f]
    assert len(lib.clips) == len(BANDAI) + 3
    from motiongraph.curves import load_curve
    from motiongraph.synth import synthesize
    for planner in ("auto", "graph"):
        motion, rep = synthesize(lib, load_curve("circle:radius=4"), planner=planner)
        assert rep["footplant_drift_cm"]["mean"] <= 1.0
        assert rep["max_accel_m_s2"] <= 100
        assert rep["path_deviation_m"]["mean"] < 0.05
    # the retargeted captures are one graph with the Bandai clips: in its strongly connected
    # component, with transitions into and out of Bandai clips (the gait planner keeps to
    # one style's family: the Bandai names say "normal", the CMU clips name none)
    names = [c.name for c in lib.clips]
    foreign = {i for i, n in enumerate(names) if n in ("02_01", "12_01", "mixamo_walk")}
    G = lib.graph()
    assert foreign <= {n[0] for n in G.nodes}
    cross = [(u[0] in foreign, v[0] in foreign) for u, v, d in G.edges(data=True) if d["kind"] == "transition"]
    assert (True, False) in cross and (False, True) in cross
    # and graph walks do go through them
    used = set()
    for spec in ("circle:radius=4", "circle:radius=5", "wander:length=60,seed=1"):
        used |= set(synthesize(lib, load_curve(spec), planner="graph")[1]["clips_used"])
    assert used & {"02_01", "12_01", "mixamo_walk"}, used


def test_the_shipped_folder_builds_as_one_library():
    from motiongraph.resources import shipped_library_dir
    lib = LibraryBuilder(categories=None).build([shipped_library_dir()])
    rows = lib.info()["clips_report"]
    assert all(r["kept"] for r in rows), [r for r in rows if not r["kept"]][:2]
    cmu = [r for r in rows if "/cmu/" in r["file"].replace("\\", "/")]
    assert len(cmu) == 5 and all("retargeted by joint map" in r["why"] for r in cmu)
    assert len(lib.clips) == len(rows) and len({c.motion.skeleton.num_joints for c in lib.clips}) == 1
