"""Skeleton, forward kinematics, slicing, resampling and mirroring."""
from __future__ import annotations

import numpy as np
import pytest

import motiongraph as mg
from motiongraph import quat
from motiongraph.errors import MotionGraphError, SkeletonError

from conftest import load


def _chain():
    return mg.Skeleton(names=("root", "a", "b"), parents=np.array([-1, 0, 1]),
                       offsets=np.array([[0, 0, 0], [1.0, 0, 0], [0, 2.0, 0]]),
                       channels=(("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"),
                                 ("Zrotation", "Xrotation", "Yrotation"), ("Zrotation", "Xrotation", "Yrotation")))


def test_fk_hand_computed_chain():
    sk = _chain()
    # root rotated 90 deg about Y, a rotated 90 deg about Z, root at (5, 0, 0)
    rot = quat.identity((1, 3))
    rot[0, 0] = quat.from_axis_angle(np.array([0, 1.0, 0]), np.pi / 2)
    rot[0, 1] = quat.from_axis_angle(np.array([0, 0, 1.0]), np.pi / 2)
    g = mg.fk(sk, rot, np.array([[5.0, 0, 0]]))
    # a: root + Ry(90) (1,0,0) = (5,0,0) + (0,0,-1)
    assert np.allclose(g.positions[0, 1], [5, 0, -1])
    # b: a + Ry(90) Rz(90) (0,2,0); Rz(90)(0,2,0) = (-2,0,0); Ry(90)(-2,0,0) = (0,0,2)
    assert np.allclose(g.positions[0, 2], [5, 0, 1])
    assert np.allclose(quat.canonical(g.rotations[0, 2]), quat.canonical(quat.mul(rot[0, 0], rot[0, 1])))


def test_quat_basics():
    rng = np.random.default_rng(0)
    q = quat.normalize(rng.normal(size=(50, 4)))
    v = rng.normal(size=(50, 3))
    assert np.allclose(quat.inv_mul_vec(q, quat.mul_vec(q, v)), v)
    assert np.allclose(quat.mul_vec(q, v), np.einsum("nij,nj->ni", quat.to_matrix(q), v))
    assert np.allclose(quat.canonical(quat.exp(quat.log(q))), quat.canonical(q))
    t = rng.uniform(-np.pi, np.pi, 20)
    assert np.allclose(quat.yaw(quat.from_yaw(t)), t)
    e = quat.to_euler("ZXY", q)
    assert np.allclose(quat.canonical(quat.from_euler("ZXY", e)), quat.canonical(q))
    # lengths, dot products (broadcasting) and angle wraps against numpy's own
    w = rng.normal(size=(7, 50, 3)) * 100
    assert np.allclose(quat.length(w), np.linalg.norm(w, axis=-1), rtol=1e-14)
    assert np.allclose(quat.dot(w, v), np.sum(w * v, axis=-1), rtol=1e-12)
    assert quat.length([3.0, 4.0]) == 5.0 and np.isnan(quat.length([np.nan, 1.0]))
    a = rng.uniform(-50, 50, 200)
    assert np.allclose(np.exp(1j * quat.wrap(a)), np.exp(1j * a)) and np.all(np.abs(quat.wrap(a)) <= np.pi)


def test_legs_found_for_every_naming_scheme():
    for name, ankle in [("dataset-2_walk_normal_001", "Foot_L"), ("02_01", "LeftFoot"), ("131_01", "LeftAnkle")]:
        sk = load(name).skeleton
        legs = sk.legs
        assert sk.names[legs["left"].ankle] == ankle
        assert "toe" in sk.names[legs["right"].toe].lower()
        mm = sk.mirror_map
        assert mm[legs["left"].ankle] == legs["right"].ankle
        assert np.array_equal(mm[mm], np.arange(sk.num_joints))


def test_leg_override(walk):
    sk = walk.skeleton.with_legs(("UpperLeg_R", "LowerLeg_R", "Foot_R", "Toes_R"),
                                 ("UpperLeg_L", "LowerLeg_L", "Foot_L", "Toes_L"))
    assert sk.names[sk.legs["left"].ankle] == "Foot_R"
    with pytest.raises(SkeletonError):
        walk.skeleton.index("NoSuchJoint")


RIGS = {  # the CMU skeleton's leg joints under other tools' names
    "unreal": ("thigh_l", "calf_l", "foot_l", "ball_l", "thigh_r", "calf_r", "foot_r", "ball_r"),
    "biped": ("Bip01 L Thigh", "Bip01 L Calf", "Bip01 L Foot", "Bip01 L Toe0",
              "Bip01 R Thigh", "Bip01 R Calf", "Bip01 R Foot", "Bip01 R Toe0"),
    "daz": ("lThigh", "lShin", "lFoot", "lToe", "rThigh", "rShin", "rFoot", "rToe"),
    "smpl": ("L_Hip", "L_Knee", "L_Ankle", "L_Foot", "R_Hip", "R_Knee", "R_Ankle", "R_Foot"),
    "smpl-lower": ("left_hip", "left_knee", "left_ankle", "left_foot", "right_hip", "right_knee", "right_ankle",
                   "right_foot"),
}


@pytest.mark.parametrize("rig", sorted(RIGS))
def test_legs_are_found_under_other_tools_joint_names(cmu_walk, rig):
    import dataclasses
    sk = cmu_walk.skeleton
    cmu = ("LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase", "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase")
    rename = dict(zip(cmu, RIGS[rig]))
    other = dataclasses.replace(sk, names=tuple(rename.get(n, n) for n in sk.names))
    for side in ("left", "right"):
        assert other.legs[side] == sk.legs[side], (rig, side)
    assert np.array_equal(other.mirror_map, sk.mirror_map)


def test_explicit_legs_must_be_chains_and_a_toeless_foot_is_named(cmu_walk):
    import dataclasses
    sk = cmu_walk.skeleton
    with pytest.raises(SkeletonError, match="the knee 'LeftFoot' is not a child of the hip 'LeftUpLeg'"):
        sk.with_legs(("LeftUpLeg", "LeftFoot", "LeftLeg", "LeftToeBase"),
                     ("RightUpLeg", "RightLeg", "RightFoot", "RightToeBase"))
    with pytest.raises(SkeletonError, match="expected 4 joints"):
        sk.with_legs(("LeftUpLeg", "LeftLeg", "LeftFoot"), ("RightUpLeg", "RightLeg", "RightFoot", "RightToeBase"))
    with pytest.raises(SkeletonError, match="share joints"):
        sk.with_legs(*[("LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase")] * 2)
    odd = dataclasses.replace(sk, names=tuple(n.replace("Toe", "Tip") for n in sk.names))
    with pytest.raises(SkeletonError, match="--left-leg"):
        odd.legs
    mine = odd.with_legs(("LeftUpLeg", "LeftLeg", "LeftFoot", "LeftTipBase"),
                         ("RightUpLeg", "RightLeg", "RightFoot", "RightTipBase"))
    assert mine.legs == sk.legs
    # a foot ending in an End Site: the message says the toe joint is what is missing
    from motiongraph.skeleton import Skeleton
    keep = [j for j, n in enumerate(sk.names) if "Toe" not in n]
    new = {o: k for k, o in enumerate(keep)}
    toeless = Skeleton(names=tuple(sk.names[j] for j in keep),
                       parents=np.array([new[sk.parents[j]] if sk.parents[j] >= 0 else -1 for j in keep]),
                       offsets=sk.offsets[keep], channels=tuple(sk.channels[j] for j in keep), root=new[sk.root])
    with pytest.raises(SkeletonError, match="LeftFoot, RightFoot have no joint below.*toe joint"):
        toeless.legs


def test_slicing_and_concatenation(walk):
    a, b = walk[:100], walk[100:]
    assert a.num_frames == 100 and b.num_frames == walk.num_frames - 100
    c = mg.concatenate([a, b])
    assert np.array_equal(c.rotations, walk.rotations)
    s = walk.between(1.0, 2.0)
    assert s.num_frames == 31
    assert np.allclose(s.positions, walk.positions[30:61])
    with pytest.raises(MotionGraphError):
        walk[500:600]


def test_resample_keeps_positions_at_shared_times(cmu_walk, walk):
    down = cmu_walk.resample(30)
    assert down.fps == 30
    assert np.abs(down.positions - cmu_walk.positions[::4][:down.num_frames]).max() < 1e-9
    up = walk.resample(60)
    assert np.abs(up.positions[::2] - walk.positions[:len(up.positions[::2])]).max() < 1e-9
    # in-between frames lie close to their neighbours' midpoint (a smooth curve, no overshoot)
    r = up.root_translation
    assert np.abs(r[1::2][:10] - 0.5 * (r[0::2][:10] + r[2::2][:10])).max() < 0.005


def test_upsampling_adds_no_kinks(walk):
    # piecewise slerp would put a velocity kink at every original frame: at 120 fps the
    # joint accelerations of a 30 fps walk come out about 4 times larger
    from motiongraph import metrics
    up = walk.resample(120)
    assert metrics.pops(up).max < 1.6 * metrics.pops(walk).max


def test_mirror_twice_is_identity_and_reflects(walk, cmu_walk):
    for m in (walk, cmu_walk):
        mm = m.mirror().mirror()
        assert np.abs(mm.positions - m.positions).max() < 1e-6
    # Bandai's skeleton is symmetric: one mirror reflects every joint exactly
    once = walk.mirror()
    expect = walk.positions[:, walk.skeleton.mirror_map] * np.array([-1.0, 1.0, 1.0])
    assert np.abs(once.positions - expect).max() < 1e-4
    # CMU skeletons are slightly asymmetric (bone lengths): within a few cm
    once = cmu_walk.mirror()
    expect = cmu_walk.positions[:, cmu_walk.skeleton.mirror_map] * np.array([-1.0, 1.0, 1.0])
    assert np.abs(once.positions - expect).max() < 0.04


def test_motion_validates(walk):
    with pytest.raises(MotionGraphError, match="expected"):
        mg.Motion(skeleton=walk.skeleton, rotations=np.zeros((3, 2, 4)), root_translation=np.zeros((3, 3)), fps=30)
    bad = walk.rotations.copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(MotionGraphError, match="NaN"):
        walk.with_(rotations=bad)
    assert not walk.rotations.flags.writeable


def test_partial_fk_updates_equal_full_fk():
    # the solver's shortcuts: only the legs' subtrees on the frames it solved, and the whole
    # body moved with the root, give what a full forward kinematics pass gives
    from motiongraph.kinematics import fk, fk_update, local_from_world_root, root_world, translated
    m = load("dataset-2_walk_normal_001")
    sk, g = m.skeleton, m.fk()
    legs = sk.legs
    rot = np.array(m.rotations)
    frames = np.zeros(m.num_frames, bool)
    frames[40:90] = True
    for leg in legs.values():
        rot[frames, leg.knee] = quat.normalize(rot[frames, leg.knee] + 0.05)
    full = fk(sk, rot, m.root_translation)
    for f in (None, frames, np.flatnonzero(frames)):
        part = fk_update(sk, rot, g, [leg.knee for leg in legs.values()], f)
        assert np.abs(part.positions - full.positions).max() < 1e-12
        assert np.abs(part.rotations - full.rotations).max() < 1e-12
    shift = np.zeros((m.num_frames, 3))
    shift[:, 1] = -0.03 * np.sin(np.arange(m.num_frames) / 10.0)
    rq, rp = root_world(sk, m.rotations, m.root_translation)
    tr = local_from_world_root(sk, m.rotations[0], rq, rp + shift)[1]
    moved = fk(sk, m.rotations, tr)
    assert np.abs(translated(sk, g, shift).positions - moved.positions).max() < 1e-12
    with pytest.raises(ValueError, match="root"):
        fk_update(sk, rot, g, [sk.root])


def test_root_world_round_trip_under_a_turned_static_parent():
    # the root's local transform from its world one, through a static parent that is not
    # the identity (a turned, offset joint above the hips), and the usual identity case
    from motiongraph.kinematics import ancestors_transform, local_from_world_root, root_world
    m = load("dataset-2_walk_normal_001")
    sk = m.skeleton
    assert sk.root > 0
    for parent in (quat.identity(), quat.normalize(np.array([0.1, 0.3, -0.2, 0.9]))):
        rot = np.array(m.rotations)
        rot[:, sk.parents[sk.root]] = parent
        rq, rp = root_world(sk, rot, m.root_translation)
        lq, lp = local_from_world_root(sk, rot[0], rq, rp)
        assert np.abs(quat.canonical(lq) - quat.canonical(rot[:, sk.root])).max() < 1e-12
        assert np.abs(lp - m.root_translation).max() < 1e-9
        kept = local_from_world_root(sk, rot[0], rq, rp, ancestors=ancestors_transform(sk, rot[0]))
        assert np.array_equal(kept[0], lq) and np.array_equal(kept[1], lp)


# -- stretched bones (Motion.stretch) -------------------------------------------------------

def _stretched(m, amount=0.04):
    st = np.ones((m.num_frames, m.skeleton.num_joints))
    leg = m.skeleton.legs["left"]
    st[:, leg.knee] = 1.0 + amount * (0.5 + 0.5 * np.sin(np.arange(m.num_frames) / 7.0))
    return m.with_(stretch=st), leg


def test_stretch_lengthens_the_bone_and_every_operation_keeps_it():
    m = load("dataset-2_walk_normal_001")[:120]
    s, leg = _stretched(m)
    length = lambda x: np.linalg.norm(x.positions[:, leg.knee] - x.positions[:, leg.hip], axis=1)  # noqa: E731
    rest = np.linalg.norm(m.skeleton.offsets[leg.knee])
    assert np.allclose(length(s) / rest, s.stretch[:, leg.knee])
    # unstretched joints do not move relative to their parents; the rest are carried along
    assert np.allclose(s.positions[:, leg.hip], m.positions[:, leg.hip])
    assert np.allclose(s[10:50].positions, s.positions[10:50])
    both = mg.concatenate([m[:30], s[30:]])
    assert both.stretch is not None and np.all(both.stretch[:30] == 1.0)
    assert np.allclose(both.positions[30:], s.positions[30:])
    up = s.resample(60)
    assert np.allclose(length(up)[::2] / rest, s.stretch[:, leg.knee], atol=1e-9)
    right = m.skeleton.legs["right"]
    mir = s.mirror()
    assert np.allclose(np.linalg.norm(mir.positions[:, right.knee] - mir.positions[:, right.hip], axis=1), length(s))
    # all ones is no stretch at all
    assert m.with_(stretch=np.ones((m.num_frames, m.skeleton.num_joints))).stretch is None


def test_bad_stretch_is_refused_saying_what_was_expected():
    m = load("dataset-2_walk_normal_001")[:20]
    J = m.skeleton.num_joints
    for bad, words in ((np.ones((19, J)), "expected (20"), (np.full((20, J), np.nan), "finite"),
                       (np.full((20, J), 3.0), "within"), (np.zeros((20, J)), "within")):
        with pytest.raises(MotionGraphError, match=words.replace("(", r"\(")):
            m.with_(stretch=bad)
    top = np.ones((20, J))
    top[:, 0] = 1.1          # joint_Root, above the trajectory joint
    with pytest.raises(MotionGraphError, match="above the root"):
        m.with_(stretch=top)


def test_bvh_keeps_a_stretch_and_refuses_other_animated_translation(tmp_path):
    m = load("dataset-2_walk_normal_001")[:40]
    s, leg = _stretched(m)
    back = mg.read_bvh(mg.write_bvh(s, tmp_path / "s.bvh"))
    assert back.stretch is not None and np.abs(back.positions - s.positions).max() < 1e-4
    # the same joint translated off its bone's line is no stretch: refused, naming the joint
    text = (tmp_path / "s.bvh").read_text().splitlines()
    cols = []
    for line in text:
        if "CHANNELS" in line:
            cols.append(line.split()[2:])
        if line.strip().startswith("MOTION"):
            break
    knee_col = sum(len(c) for c in cols[:leg.knee])       # its Xposition
    start = text.index("MOTION") + 3
    for i in range(start, len(text), 2):
        row = text[i].split()
        row[knee_col + 1] = f"{float(row[knee_col + 1]) + 5.0:.6f}"      # y, every other frame
        text[i] = " ".join(row)
    (tmp_path / "t.bvh").write_text("\n".join(text) + "\n")
    with pytest.raises(mg.BVHError, match=f"{m.skeleton.names[leg.knee]}.*not a stretch"):
        mg.read_bvh(tmp_path / "t.bvh")


def test_hostile_selections_and_rates_are_refused_before_allocating():
    m = load("dataset-2_walk_normal_001")[:90]
    with pytest.raises(MotionGraphError, match="GB"):            # 3 s at 10 MHz: 36 GB, not a crash
        m.resample(1e7)
    with pytest.raises(MotionGraphError, match="numbers"):
        m.between(float("nan"), 1.0)
    assert m.between(0.0, float("inf")).num_frames == m.num_frames      # infinite bounds: to the end
    assert m.between(float("-inf"), 1.0).num_frames == 31
    with pytest.raises(MotionGraphError, match="step"):
        m[::0]


def test_the_constructor_says_what_it_expected():
    # strings, None and zero quaternions raised bare numpy errors or made garbage poses
    m = load("dataset-2_walk_normal_001")[:20]
    with pytest.raises(MotionGraphError, match="numeric"):
        m.with_(rotations="abc")
    with pytest.raises(MotionGraphError, match="numeric"):
        m.with_(fps=None)
    with pytest.raises(MotionGraphError, match="unit quaternions"):
        m.with_(rotations=np.zeros_like(m.rotations))
    with pytest.raises(MotionGraphError, match="stretch"):
        m.with_(stretch="x")
    assert m.with_(rotations=m.rotations * 1.001).num_frames == 20          # rounding is fine


def test_polyline_knot_spacing_is_bounded():
    from motiongraph.curves import CurveError
    from motiongraph.path import Path
    for bad in (0.0, float("nan"), 0.001):
        with pytest.raises(CurveError, match="spacing"):
            Path.from_polyline([[0, 0], [1, 1], [2, 0]], spacing=bad)


def test_partial_fk_with_stretch_on_some_frames_equals_full_fk():
    from motiongraph.kinematics import fk, fk_update
    m = load("dataset-2_walk_normal_001")[:100]
    sk = m.skeleton
    leg = sk.legs["left"]
    st = np.ones((100, sk.num_joints))
    st[:, leg.knee] = 1 + 0.05 * np.random.default_rng(0).random(100)
    base = fk(sk, m.rotations, m.root_translation)
    frames = np.flatnonzero(np.random.default_rng(1).random(100) < 0.3)      # the gather path
    part = fk_update(sk, m.rotations, base, [leg.hip], frames, stretch=st)
    full = fk(sk, m.rotations, m.root_translation, stretch=st)
    assert np.allclose(part.positions[frames], full.positions[frames], atol=1e-12)
    others = np.setdiff1d(np.arange(100), frames)
    assert np.array_equal(part.positions[others], base.positions[others])   # untouched frames kept


def test_between_takes_directions_onto_directions_and_zero_vectors_nowhere():
    from motiongraph import quat
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(200, 3)) * 5.0, rng.normal(size=(200, 3)) * 0.1
    q = quat.between(a, b)
    unit = lambda v: v / np.linalg.norm(v, axis=-1, keepdims=True)          # noqa: E731
    assert np.allclose(np.linalg.norm(q, axis=-1), 1.0) and np.allclose(quat.mul_vec(q, unit(a)), unit(b), atol=1e-12)
    # opposite directions: a half turn about an axis at right angles
    x = np.array([1.0, 0.0, 0.0])
    assert np.allclose(quat.mul_vec(quat.between(x, -3.0 * x), x), -x)
    # a zero vector has no direction: the identity, never a zero quaternion
    assert np.array_equal(quat.between(np.zeros(3), x), [0.0, 0.0, 0.0, 1.0])
    assert np.array_equal(quat.between(x, np.zeros((2, 3))), [[0.0, 0.0, 0.0, 1.0]] * 2)


def test_derived_data_lives_beside_values_not_in_them():
    """Forward kinematics is remembered for a motion, not copied into its edits, and the
    table lets go of what is no longer used."""
    import dataclasses
    import gc
    import weakref

    from motiongraph import memo as M
    from motiongraph.edit import Factored
    from motiongraph.library import Library
    from motiongraph.path import Path
    for cls in (mg.Motion, Path, Factored, Library):
        assert not any("cache" in f.name for f in dataclasses.fields(cls)), cls
    m = load("dataset-2_walk_normal_001")[:40]
    first = m.fk()
    assert m.fk() is first and "fk" in M.memo(m)
    other = m.with_(name="renamed")
    assert "fk" not in M.memo(other)
    assert np.array_equal(other.positions, m.positions)
    p = Path.line((0.0, 0.0), 0.3, 5.0)
    p.arclength(np.array([1.0]))
    assert M.memo(p)                                 # its spline and arc-length table
    alive = weakref.ref(p)
    del p
    gc.collect()
    assert alive() is None                           # the table did not keep it
