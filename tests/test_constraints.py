"""Footplant detection, the constraint solver and the quality measures on real clips."""
from __future__ import annotations

import json

import numpy as np
import pytest

import motiongraph as mg
from motiongraph import bvh, metrics, quat
from motiongraph.constraints import (detect_footplants, drop_short_plants, edit_targets, footplants_for, load_footplants,
                                     plant_anchors, plant_targets, runs, save_footplants)
from motiongraph.curves import load_curve
from motiongraph.edit import apply_path, edit_transform, factor
from motiongraph.errors import MotionGraphError
from motiongraph.ik import two_bone
from motiongraph.solve import ConstraintSolver, cleanup, edit_with_constraints
from motiongraph.spacetime import CALM, SpacetimeRefiner, calm_peaks

from conftest import load
from motiongraph.resources import shipped_clip

WALKS = ["dataset-2_walk_normal_003", "dataset-2_walk_feminine_001", "dataset-1_walk_normal_001",
         "dataset-2_walk_active_001"]


def _toe_lows(m, leg):
    """Steps from the toe height signal alone: runs of at least 0.2 s within 1.5 cm of the
    lowest toe height of the surrounding 1.5 s (so an uneven floor does not matter)."""
    from scipy.ndimage import minimum_filter1d
    h = m.positions[:, m.skeleton.legs[leg].toe, 1]
    local = h - minimum_filter1d(h, size=int(1.5 * m.fps), mode="nearest")
    return [r for r in runs(local < 0.015) if r[1] - r[0] >= 0.2 * m.fps]


@pytest.mark.parametrize("name", WALKS + ["12_01"])
def test_detection_finds_every_step(name):
    m = load(name)
    if m.fps > 60:
        m = m.resample(30)
    fp = detect_footplants(m)
    plants = fp.plants()
    for leg in ("left", "right"):
        mine = [p for p in plants if p.leg == leg]
        lows = _toe_lows(m, leg)
        assert abs(len(mine) - len(lows)) <= 1, (leg, len(mine), len(lows))
        # every low of the toe lies inside a plant
        for a, b in lows:
            assert any(p.start <= (a + b) // 2 < p.stop for p in mine)
    # no plant during swing: planted joints are low and slow; the highest toe frame of each
    # swing is never in contact
    p = m.positions[:, fp.joints]
    h = p[..., 1] - np.percentile(p[..., 1], 2, axis=0)
    step = np.linalg.norm(np.diff(p, axis=0), axis=-1) * m.fps
    v = np.minimum(np.r_[step[:1], step], np.r_[step, step[-1:]])   # the slower side of each frame
    assert h[fp.contacts].max() < 0.08 + 1e-9
    # planted joints are slow (a filled gap of two frames may hold one faster frame)
    assert np.mean(v[fp.contacts] < 0.4 + 1e-9) > 0.98
    for f, leg in enumerate(fp.legs):
        if fp.roles[f] != "toe":
            continue
        c = fp.contacts[:, f]
        for a, b in runs(~c):
            if 0 < a and b < len(c):
                peak = a + int(np.argmax(h[a:b, f]))
                assert not c[peak]


def test_short_plants_are_dropped_as_detection_drops_them(walk):
    c = np.zeros((40, 2), dtype=bool)
    c[5:6, 0] = c[10:12, 0] = c[20:23, 0] = True        # 1, 2 and 3 frames
    c[30:40, 1] = True                                   # a long one, to the end
    out = drop_short_plants(c, 30.0)                     # 0.1 s: 3 frames
    assert out[20:23, 0].all() and not out[:20, 0].any() and out[:, 1].tolist() == c[:, 1].tolist()
    assert drop_short_plants(c, 120.0)[:, 0].sum() == 0  # 12 frames there
    assert c[5, 0]                                       # pure
    # a detected clip's contacts are left as they are
    fp = detect_footplants(walk)
    assert np.array_equal(drop_short_plants(fp.contacts, walk.fps), fp.contacts)
    for bad in (np.zeros(5, bool), ):
        with pytest.raises(MotionGraphError, match="expected .T, F."):
            drop_short_plants(bad, 30.0)
    with pytest.raises(MotionGraphError, match="fps"):
        drop_short_plants(c, float("nan"))


def test_annotation_file_round_trip_and_override(walk, tmp_path):
    fp = detect_footplants(walk)
    clip = tmp_path / "clip.bvh"
    mg.write_bvh(walk, clip)
    save_footplants(fp, clip.with_suffix(".plants.json"), skeleton=walk.skeleton)
    again = footplants_for(walk, clip)
    assert np.array_equal(again.contacts, fp.contacts)
    # a hand correction removes the first plant of the left toe
    data = json.loads(clip.with_suffix(".plants.json").read_text())
    first = next(e for e in data["plants"] if e["leg"] == "left" and e["joint"] == "toe")
    data["plants"].remove(first)
    clip.with_suffix(".plants.json").write_text(json.dumps(data))
    corrected = footplants_for(walk, clip)
    assert corrected.contacts.sum() == fp.contacts.sum() - (first["stop"] - first["start"])
    bad = tmp_path / "bad.plants.json"
    bad.write_text(json.dumps({"format": "motiongraph-footplants", "frames": 3, "plants": []}))
    with pytest.raises(MotionGraphError, match="3 frames"):
        load_footplants(bad, walk)


def test_ik_reaches_reachable_targets():
    m = load("dataset-2_walk_normal_003")
    g = m.fk()
    leg = m.skeleton.legs["left"]
    rng = np.random.default_rng(1)
    H, K, A = g.positions[:, leg.hip], g.positions[:, leg.knee], g.positions[:, leg.ankle]
    L = np.linalg.norm(K - H, axis=1) + np.linalg.norm(A - K, axis=1)
    direction = quat.normalize(rng.normal(size=H.shape) + np.array([0, -2.0, 0.5]))
    target = H + direction * (L * rng.uniform(0.6, 0.95, len(H)))[:, None]
    sol = two_bone(g.rotations[:, leg.hip], g.rotations[:, leg.knee], H, K, A, target)
    assert np.abs(np.linalg.norm(sol.ankle_position - target, axis=1)).max() < 1e-3
    # applying the solved rotations through FK lands the ankle there too
    rot = np.array(m.rotations)
    hp = m.skeleton.parents[leg.hip]
    rot[:, leg.hip] = quat.inv_mul(g.rotations[:, hp], sol.hip_rotation)
    rot[:, leg.knee] = quat.inv_mul(sol.hip_rotation, sol.knee_rotation)
    solved = m.with_(rotations=rot)
    assert np.linalg.norm(solved.positions[:, leg.ankle] - target, axis=1).max() < 1e-3
    # the knee does not flip: it bends the same way as in the capture
    n0 = np.cross(H - K, A - K)
    n1 = np.cross(solved.positions[:, leg.hip] - solved.positions[:, leg.knee],
                  solved.positions[:, leg.ankle] - solved.positions[:, leg.knee])
    u, v = H - K, A - K
    cos = np.sum(u * v, axis=1) / (np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1))
    bent = cos > np.cos(np.radians(170))
    u1 = solved.positions[:, leg.hip] - solved.positions[:, leg.knee]
    v1 = solved.positions[:, leg.ankle] - solved.positions[:, leg.knee]
    cos1 = np.sum(u1 * v1, axis=1) / (np.linalg.norm(u1, axis=1) * np.linalg.norm(v1, axis=1))
    bent &= cos1 > np.cos(np.radians(170))
    # the bending axis, seen from the thigh, keeps its side (no flip) wherever the knee is bent
    a0 = quat.inv_mul_vec(g.rotations[:, leg.hip], n0)
    a1 = quat.inv_mul_vec(solved.fk().rotations[:, leg.hip], n1)
    assert bent.sum() > 100
    assert np.all(np.sum(a0 * a1, axis=1)[bent] > 0)


def test_unconstrained_frames_far_from_plants_are_unchanged(walk):
    fp = detect_footplants(walk)
    targets = plant_targets(walk, fp)
    targets[100:] = np.nan  # constrain only the first 100 frames
    targets[:100] += np.array([0.02, 0.0, -0.01])  # and move those plants a little
    r = ConstraintSolver(blend=0.25).solve(walk, joints=fp.joints, targets=targets)
    # corrections ease out over one blend; a lowered pelvis over at most two
    far = slice(100 + 2 * int(round(0.25 * walk.fps)) + 1, None)
    assert np.array_equal(r.motion.rotations[far], walk.rotations[far])
    assert np.array_equal(r.motion.root_translation[far], walk.root_translation[far])
    assert r.max_error < 2e-3


def test_plant_instant_and_rigid_foot(walk):
    f = factor(walk)
    circle = load_curve("circle:radius=3")
    fp = detect_footplants(walk)
    tr = edit_transform(f, circle)
    t = {k: edit_targets(walk, fp, tr, instant=k) for k in ("begin", "middle", "end")}
    assert not np.allclose(t["begin"], t["end"], equal_nan=True)
    # heel and toe of a plant share the instant: their distance is the captured one
    both = np.all(np.isfinite(t["middle"][:, [0, 1]]), axis=(1, 2))
    d_new = np.linalg.norm(t["middle"][both, 0] - t["middle"][both, 1], axis=1)
    orig = plant_targets(walk, fp)
    d_old = np.linalg.norm(orig[both, 0] - orig[both, 1], axis=1)
    assert np.abs(d_new - d_old).max() < 0.01
    with pytest.raises(MotionGraphError, match="instant"):
        edit_targets(walk, fp, tr, instant="later")


@pytest.mark.parametrize("name", WALKS)
@pytest.mark.parametrize("curve", ["arc:radius=5,angle=90", "circle:radius=3", "sine:length=12,amplitude=1,wavelength=8"])
def test_curved_edit_keeps_footplants_without_pops(name, curve):
    m = load(name)
    f = factor(m)
    r = edit_with_constraints(f, load_curve(curve))
    d = metrics.footplant_drift(r.motion)
    assert d.mean <= 1.0 and d.p95 <= 2.0, d
    assert metrics.pops(r.motion).max <= 1.5 * metrics.pops(m).max
    assert r.max_error < 0.01


def test_solved_pose_equals_fresh_fk():
    """The solve's world pose, its positions made at once and its rotations only when
    asked for (joints read column by column on the way), is a fresh FK of its local
    transforms; so is the pelvis-lowered pose it solved from."""
    m = load("dataset-2_walk_normal_003")
    f = factor(m)
    r = edit_with_constraints(f, f.path.transformed(scale=1.5), timing="time")
    e = r.motion
    raw = apply_path(f, f.path.transformed(scale=1.5), timing="time")
    assert np.abs(e.root_translation - raw.root_translation).max() > 0.01     # the pelvis moved
    ref = mg.fk(e.skeleton, e.rotations, e.root_translation)
    assert np.abs(e.positions - ref.positions).max() < 1e-9
    assert np.abs(np.abs(quat.dot(e.fk().rotations, ref.rotations)) - 1).max() < 1e-12
    assert not e.fk().rotations.flags.writeable


def test_solved_pose_equals_fresh_fk_with_a_turned_frame_above_the_root():
    """The same with the static joint above the root moved and turned (a real walk's
    skeleton given a 30 cm offset, a 29-degree yaw and an 11-degree tilt there; not a
    capture): the lowered root
    is found from the root's parent frame an edit passes on, which must be that frame."""
    import dataclasses
    m = load("dataset-2_walk_normal_003")
    assert m.skeleton.root == 1
    offsets = np.array(m.skeleton.offsets)
    offsets[0] = [0.3, 0.0, 0.2]
    rot = np.array(m.rotations)
    tilt = quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), np.array(0.2))   # a drop along Y is no drop along its Y
    rot[:, 0] = quat.mul(quat.from_yaw(np.full(len(rot), 0.5)), tilt)
    turned = mg.Motion(dataclasses.replace(m.skeleton, offsets=offsets), rot, m.root_translation, m.fps)
    f = factor(turned)
    e = edit_with_constraints(f, f.path.transformed(scale=1.5), timing="time").motion
    assert np.abs(e.root_translation - apply_path(f, f.path.transformed(scale=1.5), timing="time")
                  .root_translation).max() > 0.01                        # the pelvis moved
    ref = mg.fk(e.skeleton, e.rotations, e.root_translation)
    assert np.abs(e.positions - ref.positions).max() < 1e-9


def test_lengthened_walk_in_time_mode():
    m = load("dataset-2_walk_normal_003")
    f = factor(m)
    longer = f.path.transformed(scale=1.5)
    raw = apply_path(f, longer, timing="time")
    assert metrics.footplant_drift(raw).mean > 5.0  # without cleanup the feet slide
    r = edit_with_constraints(f, longer, timing="time")
    d = metrics.footplant_drift(r.motion)
    assert d.mean <= 1.0 and d.p95 <= 2.0, d
    assert metrics.pops(r.motion).max <= 1.5 * metrics.pops(m).max


def test_cleanup_of_a_capture_keeps_it_close(walk):
    from motiongraph.solve import cleanup
    r = cleanup(walk)
    d = np.linalg.norm(r.motion.positions - walk.positions, axis=-1)
    root = walk.skeleton.root
    assert d[:, root].max() < 0.02           # the pelvis is lowered by under 2 cm
    legs = walk.skeleton.leg_joints()
    others = np.setdiff1d(np.arange(walk.skeleton.num_joints), legs)
    assert d[:, others].max() <= d[:, root].max() + 1e-9  # the upper body only follows the pelvis
    assert np.median(d[:, legs]) < 0.01       # most leg frames barely move
    assert metrics.footplant_drift(r.motion).mean <= metrics.footplant_drift(walk).mean
    assert r.max_error < 0.002


def _p99_accel(m):
    P = m.positions
    return float(np.percentile(np.linalg.norm(P[2:] - 2 * P[1:-1] + P[:-2], axis=-1) * m.fps ** 2, 99))


@pytest.mark.parametrize("clip, fps", [("dataset-2_walk_normal_003", 30.0), ("12_01", 120.0)])
def test_refine_smooths_the_legs_and_holds_the_plants(clip, fps):
    from motiongraph.edit import apply_path
    m = load(clip)
    m = (m if m.fps == fps else m.resample(fps))[:240]
    f = factor(m)
    longer = f.path.transformed(scale=1.5)          # time mode x1.5: the hardest stretch
    fp = detect_footplants(m)
    r = edit_with_constraints(f, longer, timing="time", footplants=fp,
                              solver=ConstraintSolver(calm=None))    # per-frame IK alone
    targets = edit_targets(m, fp, edit_transform(f, longer, timing="time"))
    r2 = SpacetimeRefiner().refine(r, joints=fp.joints, targets=targets, reference=apply_path(f, longer, timing="time"))
    if fps == 30.0:   # at 120 fps per-frame IK is already as smooth (README: --refine)
        assert _p99_accel(r2.motion) < _p99_accel(r.motion)      # smoother than per-frame IK
    assert metrics.footplant_drift(r2.motion).mean <= 1.0         # plants held (cm)
    assert r2.max_error < 0.02
    # the swing keeps its arc: the feet are not dragged along the floor
    legs = m.skeleton.legs
    toe = [legs[s].toe for s in ("left", "right")]
    assert np.percentile(r2.motion.positions[:, toe, 1], 90) >= 0.8 * np.percentile(r.motion.positions[:, toe, 1], 90)


def test_refine_takes_accelerations_down_not_back_to_the_raw_edit():
    # the displacement-smoothness term alone pulls planted legs back towards the raw edit's
    # (skating) accelerations: on this backwards walk it raised the 99th percentile above
    # per-frame IK's; the excess-acceleration term keeps it at or below, and the peak lower
    from motiongraph.edit import apply_path
    m = load("dataset-1_walk-back_active_001")
    f = factor(m)
    circle = load_curve("circle:radius=3")
    fp = detect_footplants(m)
    r = edit_with_constraints(f, circle, footplants=fp)
    targets = edit_targets(m, fp, edit_transform(f, circle))
    ref = apply_path(f, circle)
    kept = SpacetimeRefiner().refine(r, joints=fp.joints, targets=targets, reference=ref)
    plain = SpacetimeRefiner(excess=0.0).refine(r, joints=fp.joints, targets=targets, reference=ref)
    assert _p99_accel(kept.motion) <= _p99_accel(r.motion) < _p99_accel(plain.motion)
    assert metrics.pops(kept.motion).max < metrics.pops(r.motion).max
    assert kept.max_error < 0.01 and metrics.footplant_drift(kept.motion).mean <= 0.1


def test_refine_tries_again_where_its_99th_percentile_is_above_per_frame_ik():
    """A backwards walk straightened at 30 fps: refined once, the 99th percentile of its
    frames' largest acceleration is 35.66 m/s^2 against per-frame IK's 35.57; solved again
    with the excess weighing twice as much, 34.94."""
    from motiongraph.edit import apply_path
    m = load("dataset-1_walk-back_active_001")
    f = factor(m)
    straight = f.path.straightened()
    fp = detect_footplants(m)
    r = edit_with_constraints(f, straight, footplants=fp)
    targets = edit_targets(m, fp, edit_transform(f, straight), anchors=plant_anchors(m, fp))
    ref = apply_path(f, straight)

    def p99(motion):
        return float(np.percentile(metrics.pops(motion).per_frame, 99))
    once = SpacetimeRefiner(no_worse=False).refine(r, joints=fp.joints, targets=targets, reference=ref)
    kept = SpacetimeRefiner().refine(r, joints=fp.joints, targets=targets, reference=ref)
    assert p99(once.motion) > p99(r.motion) >= p99(kept.motion)
    assert kept.max_error < 0.01 and metrics.footplant_drift(kept.motion).mean <= 0.1


def test_refine_leaves_the_frames_it_is_told_to_keep_exactly_as_solved():
    m = load("dataset-2_walk_normal_001")[:120]
    f = factor(m)
    longer = f.path.transformed(scale=1.5)
    fp = detect_footplants(m)
    r = edit_with_constraints(f, longer, timing="time", footplants=fp, solver=ConstraintSolver(calm=None))
    targets = edit_targets(m, fp, edit_transform(f, longer, timing="time"))
    keep = np.zeros(m.num_frames, dtype=bool)
    keep[:30] = keep[-30:] = True
    out = SpacetimeRefiner().refine(r, joints=fp.joints, targets=targets, reference=apply_path(f, longer, timing="time"),
                                    keep=keep)
    same = np.all(out.motion.rotations == r.motion.rotations, axis=(1, 2))
    assert same[keep].all() and not same[~keep].all()         # kept exactly; the rest refined
    with pytest.raises(MotionGraphError, match="keep"):
        SpacetimeRefiner().refine(r, joints=fp.joints, targets=targets, keep=keep[:-1])


def test_the_solver_and_the_refiner_run_with_one_blas_thread_and_give_it_back(monkeypatch):
    """Their many small banded solves spin a multi-threaded BLAS against any other work on
    the machine (a held-out refinement: 0.9 s held, 144 s not, beside two busy processes;
    ``benchmarks/refine_speed.py``): inside them every BLAS library runs one thread, and the
    caller's own count is back afterwards."""
    from threadpoolctl import threadpool_info, threadpool_limits

    import motiongraph.solve as solve_mod
    import motiongraph.spacetime as spacetime_mod

    seen = []

    def spy(real):
        def inner(*args, **kwargs):
            seen.append({lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"})
            return real(*args, **kwargs)
        return inner
    monkeypatch.setattr(solve_mod, "_solve", spy(solve_mod._solve))
    monkeypatch.setattr(spacetime_mod, "_refine", spy(spacetime_mod._refine))
    m = load("dataset-2_walk_normal_001")[:90]
    f = factor(m)
    fp = detect_footplants(m)
    longer = f.path.transformed(scale=1.2)
    with threadpool_limits(2, user_api="blas"):
        r = edit_with_constraints(f, longer, timing="time", footplants=fp, solver=ConstraintSolver(calm=None))
        SpacetimeRefiner(iterations=1).refine(r, joints=fp.joints, targets=edit_targets(
            m, fp, edit_transform(f, longer, timing="time")))
        after = {lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"}
    assert len(seen) == 2 and seen == [{1}, {1}]
    assert after == {2}


def test_one_blas_thread_holds_across_overlapping_threads(monkeypatch):
    """Two threads' uses overlap (the studio solves edits on a thread pool): the first one
    out must not lift the limit under the other, and the last one out gives back the count
    from before either. (On a stand-in for threadpoolctl's controller, which records the
    count: OpenBLAS itself may ignore a count set from a second thread.)"""
    import threading

    import motiongraph.blas as blas

    class Controller:                 # threadpoolctl's ThreadpoolController, as one_thread uses it
        threads = 2

        def limit(self, *, limits, user_api):
            before, Controller.threads = Controller.threads, limits

            class Limiter:
                def restore_original_limits(self):
                    Controller.threads = before
            return Limiter()
    monkeypatch.setattr(blas, "_controller", Controller())
    a_in, a_out, b_in = threading.Event(), threading.Event(), threading.Event()
    seen = {}

    def a():
        with blas.one_thread():
            a_in.set()
            b_in.wait(10)
        a_out.set()

    def b():
        a_in.wait(10)
        with blas.one_thread():
            b_in.set()
            a_out.wait(10)
            seen["b after a left"] = Controller.threads
    ts = [threading.Thread(target=a), threading.Thread(target=b)]
    for t in ts:
        t.start()
    for t in ts:
        t.join(20)
    assert seen["b after a left"] == 1
    assert Controller.threads == 2
    with blas.one_thread(), blas.one_thread():          # nested in one thread
        assert Controller.threads == 1
    assert Controller.threads == 2


def _giant_60_x15(**options):
    m = load("dataset-1_walk_giant_001").resample(60)
    f = factor(m)
    res = edit_with_constraints(f, f.path.transformed(scale=1.5), timing="time", solver=ConstraintSolver(**options))
    return m, res, metrics.pops(res.motion).max / metrics.pops(m).max


def test_an_edit_refines_its_legs_locally_where_per_frame_ik_whips_them(monkeypatch):
    """A giant walk at 60 fps lengthened by half in time: per-frame IK whips its nearly
    straight knees as each toe lets go to catch up the longer stride (1.56x the capture's
    largest acceleration, measured); refined on short windows around those frames
    (:func:`motiongraph.spacetime.calm_peaks`) the edit is at 1.38x, the plants held as well as
    the capture holds them (a toe lets go up to 6 mm early, on its last planted frame;
    per-frame IK: 2 mm), every frame outside the windows the per-frame solve's exactly.
    An edit that needs none (a circle) is untouched."""
    import motiongraph.solve as solve_mod
    import motiongraph.spacetime as spacetime
    m, ik, ik_ratio = _giant_60_x15(calm=None)
    _, res, ratio = _giant_60_x15()
    assert ik_ratio > 1.5 and ratio < 1.45 and len(ik.calmed) == 0 and len(res.calmed) > 0
    capture = metrics.footplant_drift(m)
    assert metrics.footplant_drift(res.motion, plants=capture.plants).mean <= capture.mean
    assert res.max_error < 0.01 and not res.reach
    changed = np.flatnonzero(np.any(res.motion.rotations != ik.motion.rotations, axis=(1, 2)))
    n = int(round(spacetime.CALM_PAD * m.fps))
    near = np.abs(changed[:, None] - res.calmed[None, :]).min(axis=1)
    assert len(changed) and near.max() <= n                      # only around the frames that called for it
    legs = [j for leg in m.skeleton.legs.values() for j in (leg.hip, leg.knee, leg.ankle)]
    others = np.setdiff1d(np.arange(m.skeleton.num_joints), legs)
    assert np.array_equal(res.motion.rotations[:, others], ik.motion.rotations[:, others])
    f = factor(m)
    circle = load_curve("circle:radius=3")
    a, b = edit_with_constraints(f, circle), edit_with_constraints(f, circle, solver=ConstraintSolver(calm=None))
    assert len(a.calmed) == 0 and np.array_equal(a.motion.rotations, b.motion.rotations)
    # the step a no-op: the whip stays
    monkeypatch.setattr(solve_mod, "calm_peaks", lambda result, **k: (result, spacetime.CalmWindows((), np.zeros(0, int))))
    assert _giant_60_x15()[2] > 1.5


def test_a_clips_own_pose_jump_calls_for_no_local_refinement():
    """CMU's takes open on a T-pose frame (a pose jump of thousands of m/s^2, which any edit
    keeps): it is no fast frame of the solve's making, so a circle edit of one is left as
    per-frame IK solved it."""
    m = load("02_01")
    assert len(metrics.jumps(m)) > 0
    f = factor(m)
    circle = load_curve("circle:radius=3")
    a, b = edit_with_constraints(f, circle), edit_with_constraints(f, circle, solver=ConstraintSolver(calm=None))
    assert len(a.calmed) == 0 and np.array_equal(a.motion.rotations, b.motion.rotations)


def test_only_what_the_solve_made_faster_is_refined():
    """calm_peaks refines frames whose legs the solve made faster than the unconstrained edit:
    against the solved motion itself as the reference nothing is, however low the limit;
    against the unconstrained edit the same limit finds frames."""
    m, ik, _ = _giant_60_x15(calm=None)
    f = factor(m)
    fp = detect_footplants(m)
    longer = f.path.transformed(scale=1.5)
    targets = edit_targets(m, fp, edit_transform(f, longer, timing="time"))
    low = 0.5 * metrics.pops(m).max
    same, where = calm_peaks(ik, joints=fp.joints, targets=targets, reference=ik.motion, limit=low)
    assert where.windows == () and same is ik
    _, where = calm_peaks(ik, joints=fp.joints, targets=targets, reference=apply_path(f, longer, timing="time"),
                          limit=low)
    assert len(where.windows) > 0


def test_a_local_refinement_that_speeds_the_legs_up_is_not_kept(monkeypatch):
    """calm_peaks keeps a window's refinement only where the window's fastest leg joint
    got slower: a refinement that jolts a knee leaves the per-frame solve as it was."""
    import motiongraph.spacetime as spacetime
    m, ik, _ = _giant_60_x15(calm=None)

    def jolting(piece, **k):
        rot = np.array(piece.motion.rotations)
        knee = m.skeleton.legs["left"].knee
        rot[len(rot) // 2, knee] = quat.mul(rot[len(rot) // 2, knee], quat.exp(np.array([0.3, 0.0, 0.0])))
        return piece._replace(motion=piece.motion.with_(rotations=rot))
    monkeypatch.setattr(spacetime, "_refine", jolting)
    _, res, ratio = _giant_60_x15()
    assert len(res.calmed) == 0 and np.array_equal(res.motion.rotations, ik.motion.rotations) and ratio > 1.5


def test_a_short_toe_plant_keeps_the_frame_it_has_landed_on(monkeypatch):
    """A run at 24 fps lengthened by half in time: its toe plants last 6 frames, and the
    frame before each, where the toe has landed already (within 4 mm of where it rests),
    reads as moving; left free, the stretch carried it 3 cm off and the edit drifted 2.66 cm
    against the capture's 0.24 (measured). Kept in the plant: no worse than the capture.
    A walk's long plants are not grown."""
    import motiongraph.constraints as constraints_mod
    from motiongraph.constraints import LAND_NEAR

    def edit(name, fps):
        m = load(name).resample(fps)
        f = factor(m)
        res = edit_with_constraints(f, f.path.transformed(scale=1.5), timing="time")
        return m, detect_footplants(m), metrics.footplant_drift(res.motion).mean
    m, fp, drift = edit("dataset-2_run_normal_002", 24)
    capture = metrics.footplant_drift(m).mean
    assert drift <= capture
    _, walk_fp, _ = edit("dataset-2_walk_normal_001", 24)
    monkeypatch.setattr(constraints_mod, "LAND_NEAR", 0.0)      # the step a no-op
    _, fp0, drift0 = edit("dataset-2_run_normal_002", 24)
    assert drift0 > capture + 1.0
    grown = fp.contacts & ~fp0.contacts
    assert grown.any() and not (fp0.contacts & ~fp.contacts).any()
    starts = np.flatnonzero(np.any(grown[:-1] & fp.contacts[1:] & ~fp0.contacts[:-1], axis=1))
    assert len(starts) == np.count_nonzero(grown)                 # each one frame, just before a plant
    assert np.array_equal(edit("dataset-2_walk_normal_001", 24)[1].contacts, walk_fp.contacts)
    assert LAND_NEAR > 0


def test_calm_and_its_limit_are_validated():
    m = load("dataset-2_walk_normal_001")[:60]
    f = factor(m)
    for bad in (0.5, float("nan"), float("inf")):
        with pytest.raises(MotionGraphError, match="calm"):
            edit_with_constraints(f, f.path.transformed(scale=1.2), timing="time", solver=ConstraintSolver(calm=bad))
    r = edit_with_constraints(f, f.path.transformed(scale=1.2), timing="time", solver=ConstraintSolver(calm=None))
    with pytest.raises(MotionGraphError, match="limit"):
        calm_peaks(r, joints=[], targets=np.zeros((60, 0, 3)), reference=m, limit=0.0)
    with pytest.raises(MotionGraphError, match="reference: expected 60 frames"):
        calm_peaks(r, joints=[], targets=np.zeros((60, 0, 3)), reference=m[:50], limit=10.0)
    with pytest.raises(MotionGraphError, match="targets: expected"):
        calm_peaks(r, joints=[1, 2], targets=np.zeros((60, 1, 3)), reference=m, limit=10.0)


class _Case:
    fps = 30.0


def _synthetic(motion_like_positions, fps=30.0):
    """A tiny stand-in exposing positions and fps, for metrics with known answers."""
    class M:
        pass
    m = M()
    m.positions = motion_like_positions
    m.fps = fps
    return m


def test_metrics_known_answers(walk):
    T, fps = 90, 30.0
    sk = walk.skeleton
    # a toe sliding on the ground at 0.3 m/s for the whole clip
    p = np.zeros((T, sk.num_joints, 3))
    p[:, :, 1] = 0.5
    toe = sk.legs["left"].toe
    other = sk.legs["right"].toe
    p[:, toe, 1] = 0.0
    p[:, toe, 2] = 0.3 * np.arange(T) / fps
    p[:, other, 1] = 0.3  # off the ground
    m = _synthetic(p, fps)
    m.skeleton = sk
    skate = metrics.foot_skate(m)
    assert skate == pytest.approx(100 * 0.3 / 2, rel=1e-6)  # one of two toes, weight 1
    d = metrics.footplant_drift(m, joints=[toe])
    # middle 60% of a 3 s slide at 0.3 m/s: 0.54 m, so 27 cm either side of the median
    assert d.mean == pytest.approx(27.0, abs=1.0)
    assert metrics.skate_ratio(m, joints=[toe]) == 0.0  # 0.3 m/s is under the 0.5 m/s rule
    p2 = p.copy()
    p2[:, toe, 2] = 0.8 * np.arange(T) / fps
    m2 = _synthetic(p2, fps)
    m2.skeleton = sk
    assert metrics.skate_ratio(m2, joints=[toe]) == pytest.approx(1.0)
    # a known pop: one joint jumps 1 cm for one frame -> 2 * 0.01 * fps^2 at that frame
    p3 = p.copy()
    p3[45, 0, 0] += 0.01
    m3 = _synthetic(p3, fps)
    pp = metrics.pops(m3)
    assert pp.max == pytest.approx(2 * 0.01 * fps ** 2, rel=1e-9) and pp.frame == 45


def test_captured_walks_drift_as_documented():
    for name in WALKS:
        d = metrics.footplant_drift(load(name))
        assert 0.1 < d.mean < 1.2


def test_drift_on_given_plants_measures_those_frames():
    from types import SimpleNamespace
    walk = load(WALKS[0])
    d = metrics.footplant_drift(walk)
    again = metrics.footplant_drift(walk, plants=d.plants)
    np.testing.assert_array_equal(again.values, d.values)
    assert again.plants == d.plants
    # the toes dragged along the floor between the plants: found in the motion, the runs
    # merge and drift metres; on the given runs nothing changes
    p = walk.positions.copy()
    for toe in {j for j, _, _ in d.plants}:
        free = np.ones(walk.num_frames, bool)
        for j, a, b in d.plants:
            if j == toe:
                free[a:b] = False
        p[free, toe, 1] = np.percentile(p[:, toe, 1], 1)       # on the floor, moving on
    dragged = SimpleNamespace(positions=p, skeleton=walk.skeleton, fps=walk.fps, num_frames=walk.num_frames)
    assert metrics.footplant_drift(dragged).mean > 10 * d.mean
    np.testing.assert_allclose(metrics.footplant_drift(dragged, plants=d.plants).values, d.values)
    # a captured walk at 120 fps, straightened: on the capture's own plant frames the edit
    # holds its plants at least as well as the capture
    m = mg.read_bvh(shipped_clip("bandai-namco/dataset-2_walk_normal_012.bvh")).resample(120.0)
    f = factor(m)
    edited = edit_with_constraints(f, f.path.straightened()).motion
    d0 = metrics.footplant_drift(m)
    assert metrics.footplant_drift(edited, plants=d0.plants).mean <= d0.mean
    toe = d0.plants[0][0]
    for bad in ([(toe, 5, 5)], [(toe, -1, 10)], [(toe, 0, m.num_frames + 1)], [(0, 0, 10)]):
        with pytest.raises(MotionGraphError, match="not a run"):
            metrics.footplant_drift(m, plants=bad)


def test_two_bone_bends_one_way_when_the_leg_is_nearly_straight():
    # a captured straight leg's bend plane is noise: here its normal flips sign every frame;
    # the solution must bend the knee the same way in every frame (no forward-back snaps)
    from motiongraph import quat
    from motiongraph.ik import two_bone
    N = 40
    eps = 1e-4 * np.where(np.arange(N) % 2 == 0, 1.0, -1.0)
    hip = np.zeros((N, 3))
    knee = np.stack([np.zeros(N), -np.full(N, 0.45), eps], axis=-1)
    ankle = np.stack([np.zeros(N), -np.full(N, 0.9), np.zeros(N)], axis=-1)
    rot = quat.identity((N,))
    target = np.array([0.0, -0.85, 0.02]) * np.ones((N, 1))
    sol = two_bone(rot, rot, hip, knee, ankle, target, axis_local=np.array([1.0, 0.0, 0.0]))
    assert np.allclose(sol.ankle_position, target, atol=1e-6)
    knee_new = hip + quat.mul_vec(sol.hip_rotation, knee - hip)
    # every frame's knee lies on the same side of the hip-target line
    side = np.sign(np.cross(knee_new - hip, target - hip)[:, 0])
    assert np.all(side == side[0])


def test_a_bend_plane_turning_across_the_hinge_does_not_swing_the_knee():
    # a nearly straight captured leg bent 5 degrees in a plane that turns from one side of
    # the knee's hinge plane to the other (as on held-out CMU-skeleton walks at 120 fps,
    # where the plane's normal crosses the hinge at right angles): asked to bend, the knee
    # turns about its hinge, moves smoothly and the ankle lands exactly. Bending about the
    # leg's own plane (bend="plane"), its normal flipped side mid-way and the knee jumped.
    from motiongraph import quat
    from motiongraph.ik import two_bone
    N = 60
    psi = np.radians(np.linspace(70.0, 110.0, N))          # the plane turns through the hinge's
    r = np.sin(np.radians(5.0)) * 0.45
    hip = np.zeros((N, 3))
    knee = np.stack([r * np.sin(psi), np.full(N, -np.sqrt(0.45 ** 2 - r ** 2)), r * np.cos(psi)], axis=-1)
    ankle = np.stack([np.zeros(N), 2 * knee[:, 1], np.zeros(N)], axis=-1)
    rot = quat.identity((N,))
    target = ankle + np.array([0.0, 0.03, 0.02])                              # 3 cm up: the knee bends

    def knee_jerk(bend):
        sol = two_bone(rot, rot, hip, knee, ankle, target, axis_local=np.array([1.0, 0.0, 0.0]), bend=bend)
        miss = np.abs(sol.ankle_position - target).max()
        k = hip + quat.mul_vec(sol.hip_rotation, knee - hip)
        return np.linalg.norm(k[2:] - 2 * k[1:-1] + k[:-2], axis=-1).max(), miss
    jerk, miss = knee_jerk("hinge")
    assert jerk < 1e-3 and miss < 1e-9           # metres per frame^2; exact though out of the hinge plane
    assert knee_jerk("plane")[0] > 0.05


def test_an_unchanged_target_gives_the_captured_leg_back():
    # the closed-form knee turn has the captured pose as a root: on a real clip, IK onto
    # the ankles where they are changes nothing (to 1e-9 m), whatever the knees' bend planes
    # (but on frames whose leg is straighter than the IK's 1e-4 margin, which it bends)
    from motiongraph import quat
    from motiongraph.ik import two_bone
    for name in ("dataset-2_walk_normal_001", "02_01"):
        m = load(name)
        g, leg = m.fk(), m.skeleton.legs["left"]
        G, P = g.rotations, g.positions
        sol = two_bone(G[:, leg.hip], G[:, leg.knee], P[:, leg.hip], P[:, leg.knee], P[:, leg.ankle],
                       P[:, leg.ankle], soft=None)
        knee = P[:, leg.hip] + quat.mul_vec(sol.hip_rotation, m.skeleton.offsets[leg.knee])
        L = np.linalg.norm(m.skeleton.offsets[leg.knee]) + np.linalg.norm(m.skeleton.offsets[leg.ankle])
        bent = np.linalg.norm(P[:, leg.ankle] - P[:, leg.hip], axis=-1) < (1 - 2e-4) * L
        assert bent.mean() > 0.9
        assert np.abs(knee - P[:, leg.knee])[bent].max() < 1e-9
        assert np.abs(sol.ankle_position - P[:, leg.ankle])[bent].max() < 1e-9


def test_soft_extension_keeps_a_120_fps_edit_free_of_knee_snaps():
    # edited at 120 fps, per-frame IK whips nearly straight knees through their singular
    # region; easing extension beyond the captured pose keeps the accelerations captured
    import motiongraph as mg
    import motiongraph.solve as solve_mod
    from motiongraph import metrics
    from motiongraph.curves import load_curve
    from motiongraph.edit import factor
    from motiongraph.ik import two_bone
    from motiongraph.resources import shipped_clip
    m = mg.read_bvh(shipped_clip("dataset-2_walk_youthful_001")).resample(120)
    f = factor(m)
    # judged with a cleanup's 5 mm tolerance (an edit's 2 mm lowers the pelvis for part of
    # what the soft zone eases)
    soft = solve_mod.edit_with_constraints(f, load_curve("circle:radius=3"),
                                           solver=ConstraintSolver(tolerance=0.005, calm=None))
    cap = metrics.pops(m).max
    assert metrics.pops(soft.motion).max < 2.0 * cap and soft.max_error < 0.01
    original, full = solve_mod.two_bone, solve_mod.FULL_REACH
    try:   # a hard IK, and the pelvis lowered only at the leg's very end
        solve_mod.two_bone = lambda *a, **k: two_bone(*a, **{**k, "soft": None})
        solve_mod.FULL_REACH = 1.0 - 1e-4
        hard = solve_mod.edit_with_constraints(factor(m), load_curve("circle:radius=3"),
                                               solver=ConstraintSolver(tolerance=0.005, calm=None))
    finally:
        solve_mod.two_bone, solve_mod.FULL_REACH = original, full
    assert metrics.pops(hard.motion).max > 3.0 * cap          # what the soft zone removes


def _edit_120(clip, edit, **options):
    import motiongraph as mg
    from motiongraph import metrics
    from motiongraph.curves import load_curve
    from motiongraph.edit import factor
    from motiongraph.resources import shipped_clip
    from motiongraph.solve import ConstraintSolver, edit_with_constraints
    m = mg.read_bvh(shipped_clip(clip)).resample(120)
    f = factor(m)
    path, timing = ((f.path.transformed(scale=float(edit[1:])), "time") if edit.startswith("x")
                    else (load_curve(edit), "arclength"))
    options.setdefault("calm", None)        # the per-frame solve judged on its own, not locally refined
    res = edit_with_constraints(f, path, timing=timing, solver=ConstraintSolver(**options))
    return metrics.pops(m).max, metrics.pops(res.motion).max, res, m


def _worse_without(monkeypatch, clip, edit, name, value, kept, worse):
    """``clip`` at 120 fps under ``edit`` (:func:`_edit_120`) stays under ``kept`` times the
    capture's largest acceleration with its plants held, and passes ``worse`` times it with
    ``motiongraph.solve.<name>`` set to ``value`` (the feature replaced). The displacement
    map is neither fitted as a B-spline map (``map_tolerance=None``) nor smoothed
    (``smooth=0``), and the last 5 mm of reach are left to the knee (a cleanup's
    ``tolerance``), so the step is judged on its own: the map (:func:`motiongraph.solve.fit_plans`),
    the smoothing (:func:`motiongraph.solve.smooth_plans`) and an edit's 2 mm tolerance (the
    pelvis lowered for more) hide some of what these steps fix."""
    import motiongraph.solve as solve_mod
    alone = dict(smooth=0.0, tolerance=0.005, map_tolerance=None)
    cap, new, res, _ = _edit_120(clip, edit, **alone)
    assert new < kept * cap and res.max_error < 0.005
    monkeypatch.setattr(solve_mod, name, value)
    assert _edit_120(clip, edit, **alone)[1] > worse * cap


def test_the_pelvis_drops_before_a_knee_is_swept_into_its_last_millimetres(monkeypatch):
    # walk_normal_001 at 120 fps, sped up by a fifth in time mode: before a heel strike the
    # ankle target runs past the captured straight leg. With the pelvis lowered only once
    # a target is past 99.99% of the leg, the knee stopped dead there (120-161 m/s^2 where the
    # capture has 65); lowered from 99% (where the IK's soft zone begins) it keeps the
    # capture's accelerations, and the plants
    import motiongraph.solve as solve_mod
    from motiongraph import metrics
    cap, new, res, m = _edit_120("dataset-1_walk_normal_001", "x1.2", tolerance=0.005)   # a cleanup's 5 mm
    assert new < 1.2 * cap and res.max_error < 0.005
    assert metrics.footplant_drift(res.motion).mean < metrics.footplant_drift(m).mean
    monkeypatch.setattr(solve_mod, "FULL_REACH", 1.0 - 1e-4)
    plans = solve_mod.leg_plans
    monkeypatch.setattr(solve_mod, "leg_plans", lambda *a, **k: [lp._replace(weight=None) for lp in plans(*a, **k)])
    assert _edit_120("dataset-1_walk_normal_001", "x1.2", tolerance=0.005)[1] > 1.6 * cap


def test_the_soft_reach_is_a_smooth_function_of_the_target(monkeypatch):
    # walk_youthful_001 at 120 fps onto a circle of radius 3: softened relative to the
    # captured extension (which has a kink where the target crosses it), the knees reach
    # 66 m/s^2; softened as a smooth function of the target distance, weighted by the
    # correction's ease, 53 (the capture: 53)
    import motiongraph.solve as solve_mod
    clip = "dataset-2_walk_youthful_001"
    cap, new, res, _ = _edit_120(clip, "circle:radius=3", tolerance=0.005)   # a cleanup's 5 mm
    assert res.max_error < 0.01 and new < 1.05 * cap
    plans = solve_mod.leg_plans
    monkeypatch.setattr(solve_mod, "leg_plans", lambda *a, **k: [lp._replace(weight=None) for lp in plans(*a, **k)])
    assert new < 0.9 * _edit_120(clip, "circle:radius=3", tolerance=0.005)[1]


def test_step_toe_roll_pitches_the_foot_over_its_toe_to_the_captured_reach():
    from motiongraph.solve import toe_roll
    T, nblend = 60, 8
    toe_only = np.zeros(T, bool)
    toe_only[20:50] = True
    heel = np.zeros(T, bool)
    heel[:20] = True                                             # heel planted, then the toe alone
    pitch = np.radians(np.linspace(0.0, 40.0, T))                # the captured heel rising
    foot = np.stack([np.zeros(T), -0.06 * np.cos(pitch) - 0.12 * np.sin(pitch),
                     0.14 * np.cos(pitch) - 0.05 * np.sin(pitch)], axis=1)       # ankle -> toe
    toe = np.tile([0.1, 0.02, 0.3], (T, 1))
    ankle = toe - foot
    hip = ankle + np.array([0.0, 0.8, 0.1])                      # as captured: the hip above the ankle
    reach = quat.length(ankle - hip)
    # as captured, the foot only eases off the heel plant's pitch: the first toe-only frame
    # stays near the last heel frame's foot, the heel then rises from rest
    r = toe_roll(hip, toe, foot, reach, toe_only, heel, nblend)
    rise = lambda f: -f[:, 1]                                    # the ankle's height over the toe  # noqa: E731
    held = quat.mul_vec(r, foot)
    assert rise(held)[20] - rise(foot)[19] < 0.3 * (rise(foot)[20] - rise(foot)[19])
    assert np.allclose(r[~toe_only], [0.0, 0.0, 0.0, 1.0]) and np.allclose(r[30:], [0.0, 0.0, 0.0, 1.0], atol=1e-9)
    # the hip moved on 6-12 cm further: the foot pitches over the toe until the leg is as long
    # as captured (the heel only ever rises), nearly exactly where the angle needed is small
    ahead = hip + np.linspace(0.06, 0.12, T)[:, None] * np.array([0.0, 0.0, 1.0])
    r = toe_roll(ahead, toe, foot, reach, toe_only, heel, nblend)
    a = toe + quat.mul_vec(r, -foot)                             # the ankle, rolled about the toe
    gap_before = quat.length(ankle - ahead) - reach
    gap_after = quat.length(a - ahead) - reach
    late = slice(30, 50)
    assert (gap_before[late] > 0.015).all() and (np.abs(gap_after[late]) < 0.1 * gap_before[late]).all()
    assert (a[toe_only, 1] >= ankle[toe_only, 1] - 1e-9).all()
    assert np.abs(np.diff(quat.log(r[toe_only]), 2, axis=0)).max() < 0.05   # smooth: no step, no kink
    # a foot standing upright on its toe has no pitch axis: left alone
    upright = np.tile([0.0, -0.15, 0.01], (T, 1))
    assert toe_roll(ahead, toe, upright, reach, toe_only, np.zeros(T, bool), nblend) is None


def test_a_walk_lengthened_by_half_keeps_its_knees_bending_as_captured(monkeypatch):
    # walk_normal_002 at 120 fps, its path 1.5x as long in time mode: the planted toe held
    # at the captured foot pitch dragged the ankle after the hip, the knee straightened
    # through late stance and bent back at once at toe-off (1.49x the capture's largest
    # acceleration); rolled over the toe, 1.09x
    _worse_without(monkeypatch, "dataset-2_walk_normal_002", "x1.5", "toe_roll", lambda *a, **k: None, 1.2, 1.4)


def test_a_rolling_toe_lets_go_without_a_kink(monkeypatch):
    # walk_giant_001 at 120 fps, its path a fifth longer in time mode: when the toe lets go,
    # the foot's roll is still growing; the turn's ease keeps that slope (up to 0.3 rad a
    # blend), where cut to 0.05 the turn kinked (1.24x the capture's largest acceleration;
    # kept, 1.13x)
    _worse_without(monkeypatch, "dataset-1_walk_giant_001", "x1.2", "_TURN_SLOPE_SLACK", 0.05, 1.18, 1.2)


def test_a_heel_leaves_the_floor_from_rest(monkeypatch):
    # walk_normal_002 at 120 fps onto a circle: while heel and toe are planted, the flat
    # foot's turn undoes the captured heel's rise; when the heel lets go the turn eases out
    # keeping that rate (0.92x the capture's largest acceleration), where its slope was cut
    # to 0.05 rad a blend the heel left the floor at once at 0.3 m/s (1.38x)
    _worse_without(monkeypatch, "dataset-2_walk_normal_002", "circle:radius=3", "_TURN_SLOPE_SLACK", 0.05, 1.1, 1.3)


def test_a_toe_landing_fast_keeps_its_slope_into_the_plant(monkeypatch):
    # walk-back_old_001 at 120 fps onto a 90-degree arc: walking backwards the toe lands
    # first, at half a metre a second; the ease into its plant keeps the correction's slope
    # up to 0.1 m a blend (1.34x the capture's largest acceleration), where cut to 0.05 the
    # toe stopped dead (1.52x)
    _worse_without(monkeypatch, "dataset-1_walk-back_old_001", "arc:radius=4,angle=90", "_SLOPE_SLACK", 0.05,
                   1.45, 1.45)


def test_a_backwards_walk_lands_its_heel_without_sliding(monkeypatch):
    # walk-back_old_001 at 120 fps onto a circle: walking backwards the toe lands first and
    # the heel after it; jumping to the heel plant's pitch at once, the heel slid into its
    # plant (23 cm mean drift, the capture's shuffle 32 cm as the detector reads it); eased
    # onto it from the toe's run, 0.4 cm
    import motiongraph.solve as solve_mod
    m = load("dataset-1_walk-back_old_001").resample(120)
    f = factor(m)
    assert metrics.footplant_drift(edit_with_constraints(f, load_curve("circle:radius=3")).motion).mean < 1.0
    monkeypatch.setattr(solve_mod, "_heel_holds", lambda v, idx, *a: np.tile([0.0, 0.0, 0.0, 1.0], (len(idx), 1)))
    assert metrics.footplant_drift(edit_with_constraints(f, load_curve("circle:radius=3")).motion).mean > 5.0


def test_a_stretch_beyond_reach_is_reported_not_crumpled(tmp_path):
    # a walk lengthened by half in time mode needs the pelvis lowered; past --max-crouch
    # the solver stops there and says which frames miss their plants, and by how much
    import json
    import subprocess
    import sys
    import motiongraph as mg
    from motiongraph.edit import factor
    from motiongraph.resources import shipped_clip
    from motiongraph.solve import edit_with_constraints
    walk = mg.read_bvh(shipped_clip("dataset-2_walk_normal_001"))
    f = factor(walk)
    longer = f.path.transformed(scale=1.5)
    free = edit_with_constraints(f, longer, timing="time")
    assert not free.reach and free.max_error < 0.01
    tight = edit_with_constraints(f, longer, timing="time", solver=ConstraintSolver(max_crouch=0.02))
    assert tight.reach and tight.reach.limit == 0.02 and tight.reach.needed > 0.05 and tight.reach.missed > 0.01
    root = walk.skeleton.root
    drop = walk.positions[:, root, 1].min() - tight.motion.positions[:, root, 1].min()
    assert drop < 0.02 + 0.03          # the limit holds (the capture's own bob aside)
    (tmp_path / "p.json").write_text(json.dumps(longer.to_json()))
    r = subprocess.run([sys.executable, "-m", "motiongraph", "edit", str(shipped_clip("dataset-2_walk_normal_001")),
                        "--path", str(tmp_path / "p.json"), "--timing", "time", "--max-crouch", "0.02",
                        "--out", str(tmp_path / "o.bvh")], capture_output=True, text=True)
    assert r.returncode == 0 and "frames" in r.stderr and "past the 0.02 m limit" in r.stderr
    # the last resort is on by default, bounded (3%) and said; a bad bound is refused in one line
    assert "stretch the legs' bones up to 3.0% (limit 3.0%)" in r.stderr, r.stderr
    assert "pelvis lowered up to 2.0 cm, legs stretched up to 3.0%" in r.stdout, r.stdout     # the edit's reach
    info = subprocess.run([sys.executable, "-m", "motiongraph", "info", str(tmp_path / "o.bvh")],
                          capture_output=True, text=True)
    assert "bones stretched" in info.stdout and "by up to 3.0%" in info.stdout, info.stdout
    r = subprocess.run([sys.executable, "-m", "motiongraph", "edit", str(shipped_clip("dataset-2_walk_normal_001")),
                        "--path", str(tmp_path / "p.json"), "--timing", "time", "--max-stretch", "-1",
                        "--out", str(tmp_path / "bad.bvh")], capture_output=True, text=True)
    assert r.returncode == 2 and "--max-stretch" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "bad.bvh").exists()


def test_a_time_stretch_that_crouches_deep_says_so(tmp_path):
    # sped up by half in time mode, a normal walk keeps its plants only by crouching (13 cm
    # on walk_feminine_001), and its largest acceleration is well above the capture's (1.33x;
    # 1.5x before the plants could no longer ask the knee past the captured extension, 2x
    # before the toe roll): the result and the CLI name the frames and the depth. An
    # ordinary edit says nothing.
    import json
    import subprocess
    import sys
    import motiongraph as mg
    from motiongraph import metrics
    from motiongraph.curves import load_curve
    from motiongraph.edit import factor
    from motiongraph.resources import shipped_clip
    from motiongraph.solve import edit_with_constraints
    walk = mg.read_bvh(shipped_clip("dataset-2_walk_feminine_001"))
    f = factor(walk)
    longer = f.path.transformed(scale=1.5)
    r = edit_with_constraints(f, longer, timing="time")
    assert not r.reach and r.max_error < 0.01 and metrics.pops(r.motion).max > 1.2 * metrics.pops(walk).max
    assert r.crouch and r.crouch.depth > 0.1 and 0.05 < r.crouch.threshold < 0.15
    root = walk.skeleton.root
    sunk = walk.positions[:, root, 1] - r.motion.positions[:, root, 1]
    assert sunk[r.crouch.frames].min() > r.crouch.threshold - 0.03     # the frames named are the deep ones
    assert not edit_with_constraints(f, load_curve("circle:radius=3")).crouch
    (tmp_path / "p.json").write_text(json.dumps(longer.to_json()))
    out = subprocess.run([sys.executable, "-m", "motiongraph", "edit", str(shipped_clip("dataset-2_walk_feminine_001")),
                          "--path", str(tmp_path / "p.json"), "--timing", "time", "--out", str(tmp_path / "o.bvh")],
                         capture_output=True, text=True)
    assert out.returncode == 0 and "crouch: the pelvis is lowered up to" in out.stderr, out.stderr
    assert f"{len(r.crouch.frames)} frames ({r.crouch.frames[0]}-" in out.stderr


# -- the solver's steps, each alone -----------------------------------------------------
def _step_case():
    from motiongraph.constraints import plant_targets
    m = load("dataset-2_walk_normal_001")
    fp = detect_footplants(m)
    targets = plant_targets(m, fp)
    targets = targets + np.array([0.04, 0.0, -0.03])          # every plant moved a few cm
    return m, fp, targets


def test_a_small_correction_changing_fast_eases_out_without_a_kink(monkeypatch):
    # a toe plant released while its correction is small but still changing (1 mm, falling
    # 1.5 mm a frame): the ease-out keeps that slope; clamped to three times the value (the
    # old rule) the correction's velocity broke by 94% in one frame (at 120 fps a knee pop)
    import motiongraph.solve as solve_mod
    T, blend = 80, 30
    active = np.zeros(T, bool)
    active[:20] = True
    values = np.zeros((T, 1))
    values[:20, 0] = np.linspace(0.03, 0.001, 20)
    kink = lambda out: abs((out[20, 0] - out[19, 0]) / (out[19, 0] - out[18, 0]) - 1.0)      # noqa: E731
    out = solve_mod._ease(values, active, blend)
    assert kink(out) < 0.1 and np.abs(out[20:]).max() < 0.01            # overshoot under a centimetre
    monkeypatch.setattr(solve_mod, "_SLOPE_SLACK", 1e-12)
    assert kink(solve_mod._ease(values, active, blend)) > 0.5


def test_step_targets_and_easing():
    from motiongraph.solve import leg_plans
    m, fp, targets = _step_case()
    plan = leg_plans(m.positions, m.skeleton.legs, fp.joints, targets, nblend=8)
    assert len(plan) == 2
    for lp in plan:
        col = int(np.flatnonzero(fp.joints == lp.leg.ankle)[0])
        on = np.all(np.isfinite(targets[:, col]), axis=-1)
        assert np.abs(lp.ankle_target[on] - targets[on, col]).max() < 1e-9          # exact on plants
        assert lp.support[lp.active].all()
        far = ~lp.support
        assert np.array_equal(lp.ankle_target[far], m.positions[far, lp.leg.ankle])  # untouched far away
        step = np.linalg.norm(np.diff(lp.ankle_target, axis=0), axis=1)
        captured = np.linalg.norm(np.diff(m.positions[:, lp.leg.ankle], axis=0), axis=1)
        assert step.max() < captured.max() + 0.02                                   # eased, no jump


def test_step_pelvis_is_lowered_only_as_far_as_needed_and_capped():
    from motiongraph.solve import LegPlan, lowered_root, pelvis_drop
    m = load("dataset-2_walk_normal_001")
    sk, P = m.skeleton, m.positions
    leg = sk.legs["left"]
    T = m.num_frames
    on = np.zeros(T, bool)
    on[100:110] = True
    low = P[:, leg.ankle] - np.array([0.0, 0.10, 0.0])         # 10 cm under the captured ankle
    plan = [LegPlan(leg, on, low, np.tile([0.0, 0.0, 0.0, 1.0], (T, 1)), on)]
    pd = pelvis_drop(plan, sk, P, reach=0.97, tolerance=0.005, max_crouch=0.2, nblend=8)
    assert 0.0 < pd.drop[100:110].max() <= 0.105 and pd.drop[:60].max() == 0.0 and len(pd.too_deep) == 0
    capped = pelvis_drop(plan, sk, P, reach=0.97, tolerance=0.005, max_crouch=0.02, nblend=8)
    assert capped.drop.max() <= 0.02 + 1e-9 and len(capped.too_deep) > 0 and capped.needed > 0.02
    root = lowered_root(m, pd.drop)
    lowered = m.with_(root_translation=root).positions[:, sk.root]
    assert np.allclose(P[:, sk.root, 1] - lowered[:, 1], pd.drop, atol=1e-9)


def test_step_ik_puts_ankles_on_targets_and_leaves_the_rest():
    from motiongraph.solve import leg_plans, lowered_root, pelvis_drop, solve_legs
    m0, fp, targets = _step_case()
    plan = leg_plans(m0.positions, m0.skeleton.legs, fp.joints, targets, nblend=8)
    pd = pelvis_drop(plan, m0.skeleton, m0.positions, reach=0.97, tolerance=0.005, max_crouch=0.2, nblend=8)
    m = m0.with_(root_translation=lowered_root(m0, pd.drop))     # IK runs on the lowered pose
    rot = solve_legs(m, plan, pd.drop > 1e-6)
    out = m.with_(rotations=rot)
    for lp in plan:
        s = lp.support
        miss = np.linalg.norm(out.positions[s, lp.leg.ankle] - lp.ankle_target[s], axis=-1)
        # (beyond reach only with a pelvis drop, or by the last millimetres the pelvis is not
        # lowered for, where a rising heel is first held at its plant's pitch)
        assert np.percentile(miss, 95) < 2e-3 and miss.max() < 0.03
        free = ~s & (pd.drop <= 1e-6)
        assert np.array_equal(rot[free][:, [lp.leg.hip, lp.leg.knee]], m.rotations[free][:, [lp.leg.hip, lp.leg.knee]])
    untouched = [j for j in range(m.skeleton.num_joints)
                 if j not in {x for lp in plan for x in (lp.leg.hip, lp.leg.knee, lp.leg.ankle)}]
    assert np.array_equal(rot[:, untouched], m.rotations[:, untouched])


def test_two_bone_gives_a_leg_straighter_than_its_clamp_back_unchanged():
    # a captured leg within 1e-4 of its full length (a kick snapping straight), its target
    # unchanged: the knee stays exactly where it was. Clamped to 1e-4 short of full length,
    # the IK bent it about the hinge (here the knee moved up to 3 mm; 1.6 cm on a dance
    # clip's straight-legged frames, where the hinge is not the leg's own axis)
    from motiongraph.ik import reach_distance
    N = 5
    off = np.array([3e-5, 1e-4, 3e-4, 1e-3, 4e-3])               # the knee's distance from the line
    hip = np.zeros((N, 3))
    knee = np.stack([off, -np.full(N, 0.45), np.zeros(N)], axis=-1)
    ankle = np.stack([np.zeros(N), -np.full(N, 0.9), np.zeros(N)], axis=-1)
    a, b = np.linalg.norm(knee - hip, axis=1), np.linalg.norm(ankle - knee, axis=1)
    c0 = np.linalg.norm(ankle - hip, axis=1)
    assert (c0 > (a + b) * (1 - 1e-4)).all()                    # straighter than the old clamp
    assert np.allclose(reach_distance(c0, c0, a, b, soft=None), c0, rtol=0, atol=1e-12)
    rot = quat.identity((N,))
    sol = two_bone(rot, rot, hip, knee, ankle, ankle, axis_local=np.array([0.0, 0.0, 1.0]), soft=None)
    knee_new = hip + quat.mul_vec(sol.hip_rotation, knee - hip)
    assert np.abs(knee_new - knee).max() < 1e-7
    assert np.abs(sol.ankle_position - ankle).max() < 1e-9
    # asked further than the leg reaches, it still stops at its length
    far = reach_distance(np.full(N, 1.0), c0, a, b, soft=None)
    assert (far < a + b).all() and (far >= c0 - 1e-12).all()


def test_step_ik_leaves_a_leg_already_on_its_target_as_it_is():
    # a leg whose ankle target is where its ankle is, unturned (a free foot riding with the
    # pelvis, :func:`carry_free_feet`), keeps its rotations bit for bit even when its frames
    # are solved for a lowered pelvis: solved, a straight leg was re-bent about the hinge
    from motiongraph.solve import leg_plans, solve_legs
    m, fp, targets = _step_case()
    plan = leg_plans(m.positions, m.skeleton.legs, fp.joints, targets, nblend=8)
    still = [lp._replace(ankle_target=m.positions[:, lp.leg.ankle], turn=quat.identity((m.num_frames,)))
             for lp in plan]
    every = np.ones(m.num_frames, bool)
    assert np.array_equal(solve_legs(m, still, every), m.rotations)
    moved = solve_legs(m, plan, every)                       # (the real plans do move the legs)
    assert not np.array_equal(moved, m.rotations)


def test_step_free_feet_ride_with_the_pelvis_off_the_floor():
    from motiongraph.solve import CARRY_HIGH, CARRY_LOW, CARRY_MAX, SOFTEN_MOVE, carry_free_feet, leg_plans
    m, fp, targets = _step_case()
    T = m.num_frames
    plan = leg_plans(m.positions, m.skeleton.legs, fp.joints, targets, nblend=8)
    # a walk's feet stay below the carry's band: raise each leg's foot (heel and toe) on
    # the way from 0 to 0.6 m over the clip, as in a kick or a climb
    P = np.array(m.positions)
    for lp in plan:
        P[:, [lp.leg.ankle, lp.leg.toe], 1] += np.linspace(0.0, 0.6, T)[:, None]
    drop = np.zeros((T, 3))
    drop[:, 1] = -0.015 * np.sin(np.linspace(0.0, np.pi, T))         # a pelvis lowered up to 1.5 cm
    out = carry_free_feet(plan, P, drop)
    assert carry_free_feet(plan, P, np.zeros((T, 3))) is plan            # nothing moved, nothing to do
    for lp, lq in zip(plan, out):
        foot = P[:, [lp.leg.ankle, lp.leg.toe], 1]
        h = (foot - np.percentile(foot, 2, axis=0)).min(axis=1)
        move = lq.ankle_target - lp.ankle_target
        high, low = (h >= CARRY_HIGH) & (lp.weight == 0), h <= CARRY_LOW
        assert high.any() and low.any()
        assert np.allclose(move[high], drop[high], atol=1e-12)          # high and free: with the pelvis
        assert np.abs(move[low]).max() == 0.0                           # on or near the floor: in place
        assert np.abs(move[lp.weight == 1]).max() == 0.0                # planted: in place
        # the soft reach stays where a foot does not follow the pelvis, and only there
        moved = np.abs(drop[:, 1]) >= SOFTEN_MOVE
        assert (lq.weight[low & moved] == 1.0).all() and (lq.weight[high] == lp.weight[high]).all()
        assert (lq.weight >= lp.weight).all()
    # a deep crouch is followed a few centimetres at most
    deep = carry_free_feet(plan, P, drop * 10)
    assert max(np.abs(lq.ankle_target - lp.ankle_target).max() for lp, lq in zip(plan, deep)) <= CARRY_MAX + 1e-12
    # plans without weights keep none
    bare = carry_free_feet([lp._replace(weight=None) for lp in plan], P, drop)
    assert all(lq.weight is None for lq in bare)


def test_a_free_leg_straight_in_a_kick_keeps_its_shape_when_the_pelvis_drops(monkeypatch):
    # the dance clip at 120 fps onto a circle (6.7 s of it): the pelvis is lowered 1.7 cm for the
    # planted foot while the other leg kicks and snaps straight. Riding with the pelvis
    # (carry_free_feet) it has no frame over 200 m/s^2 the capture does not; held in place
    # the drop bent the straight leg and the knee whipped through the bend (a new 234 ->
    # 254 m/s^2 frame, one later than the capture's)
    import motiongraph.solve as solve_mod
    from motiongraph.resources import shipped_clip
    m = mg.read_bvh(shipped_clip("dataset-1_dance-short_normal_001"))[1000:1200].resample(120)
    f = factor(m)
    p0 = metrics.pops(m)

    def new_pops():
        res = edit_with_constraints(f, load_curve("circle:radius=3"))
        p1 = metrics.pops(res.motion)
        return int(np.sum((p1.per_frame > 200) & ~(p0.per_frame > 200))), p1.max / p0.max
    n, ratio = new_pops()
    assert n == 0 and ratio < 1.0
    monkeypatch.setattr(solve_mod, "carry_free_feet", lambda plan, *a, **k: plan)
    assert new_pops()[0] > 0


def test_a_heel_touching_down_again_is_held_where_it_rests_itself(monkeypatch):
    # an active walk at 120 fps: at push-off the right heel comes down again for 0.12 s, 5 cm
    # above and behind where it rested in the same plant. Held where the heel first rested
    # the pelvis crouched 8 cm to reach it on every ordinary edit (a crouch warning on a
    # straightened walk); held where that run rests, nothing crouches
    import motiongraph.constraints as constraints_mod
    from motiongraph.constraints import plant_anchors, runs
    from motiongraph.resources import shipped_clip
    m = mg.read_bvh(shipped_clip("dataset-2_walk_active_001")).resample(120)
    f = factor(m)
    fp = detect_footplants(m)
    leg = m.skeleton.legs["right"]
    col = int(np.flatnonzero(fp.joints == leg.ankle)[0])
    a = plant_anchors(m, fp)
    P = m.positions[:, leg.ankle]
    for lo, hi in runs(fp.contacts[:, col]):          # every heel run rests near its own place
        mine = (a.columns == col) & (a.frames >= lo) & (a.frames < hi)
        assert np.linalg.norm(a.positions[mine] - P[a.frames[mine]], axis=1).max() < 0.03
    res = edit_with_constraints(f, f.path.straightened(), footplants=fp)
    assert not res.crouch and not res.reach
    monkeypatch.setattr(constraints_mod, "HEEL_APART", np.inf)      # one place a plant
    f = factor(m)                                                     # (anchors are cached per factoring)
    assert edit_with_constraints(f, f.path.straightened(), footplants=fp).crouch


def test_step_ik_eases_from_the_input_pose_at_the_edges_of_its_frames():
    # where a leg's solved frames end its correction is nearly nothing, but the IK's knee
    # (about the hinge, an average) may differ from the captured one; with ``edge`` the
    # result eases from the input pose over that many frames in from each end, so the first
    # unsolved frame cannot snap (a leg bent a little backwards about the hinge swung 5 cm)
    from motiongraph.solve import _edge_distance, leg_plans, solve_legs
    assert _edge_distance(np.array([0, 1, 1, 1, 0, 1, 1], bool)).tolist() == [0, 1, 2, 1, 0, 1, 2]
    m, fp, targets = _step_case()
    plan = leg_plans(m.positions, m.skeleton.legs, fp.joints, targets, nblend=8)
    none = np.zeros(m.num_frames, bool)
    # the input bent backwards about the hinge: the IK turns such a knee to the front
    bent = np.array(m.rotations)
    for lp in plan:
        bent[:, lp.leg.knee] = quat.mul(bent[:, lp.leg.knee], quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), -0.05))
    mb = m.with_(rotations=bent)
    full = solve_legs(mb, plan, none)
    eased = solve_legs(mb, plan, none, edge=4)
    for lp in plan:
        d = _edge_distance(lp.support)
        j = [lp.leg.hip, lp.leg.knee, lp.leg.ankle]
        change = lambda r: quat.length(quat.log(quat.inv_mul(bent[:, j], r[:, j]))).max(axis=1)  # noqa: E731
        edge, inside = (d == 1), (d >= 4)
        assert np.allclose(eased[inside][:, j], full[inside][:, j])
        assert (change(eased)[edge] <= 0.2 * change(full)[edge] + 1e-9).all() and change(full)[edge].max() > 1e-3


def test_step_floor_lift_raises_a_free_foot_pushed_into_the_floor():
    from motiongraph.solve import floor_lift, leg_plans, solve_legs
    m, fp, targets = _step_case()
    targets = targets - np.array([0.0, 0.05, 0.0])               # plants 5 cm lower: free feet sink
    plan = leg_plans(m.positions, m.skeleton.legs, fp.joints, targets, nblend=8)
    lifted = floor_lift(plan, m.positions, fp.joints, targets, clearance=0.03, nblend=8)
    none = np.zeros(m.num_frames, bool)
    solved = m.with_(rotations=solve_legs(m, plan, none))
    guarded = m.with_(rotations=solve_legs(m, lifted, none))
    raised = 0.0
    for lp, lq in zip(plan, lifted):
        # planted frames keep their targets; the lift only raises, and is smooth
        assert np.array_equal(lq.ankle_target[lp.active], lp.ankle_target[lp.active])
        up = lq.ankle_target[:, 1] - lp.ankle_target[:, 1]
        assert up.min() >= 0.0 and np.abs(np.diff(up, 2)).max() * m.fps ** 2 < 20.0     # m/s^2
        assert np.array_equal(lq.ankle_target[:, [0, 2]], lp.ankle_target[:, [0, 2]])
        for j in (lp.leg.ankle, lp.leg.toe):
            sunk = ~lp.active & (solved.positions[:, j, 1] < m.positions[:, j, 1] - 0.01)
            if sunk.any():                 # the heights the IK gave are raised towards the input's
                assert (guarded.positions[sunk, j, 1] >= solved.positions[sunk, j, 1] - 1e-6).all()
                raised = max(raised, float((guarded.positions[sunk, j, 1] - solved.positions[sunk, j, 1]).max()))
        assert np.abs(guarded.positions[lp.active, lp.leg.ankle] - solved.positions[lp.active, lp.leg.ankle]).max() < 1e-9
    assert raised > 0.01                                          # it lifted something
    # heels planted where the input has them (toes free): nothing to lift, the plans come
    # back as they were
    here = np.where(np.isfinite(targets), m.positions[:, fp.joints], np.nan)
    here[:, [c for c, j in enumerate(fp.joints) if j not in {leg.ankle for leg in m.skeleton.legs.values()}]] = np.nan
    plan = leg_plans(m.positions, m.skeleton.legs, fp.joints, here, nblend=8)
    assert all(a is b for a, b in zip(floor_lift(plan, m.positions, fp.joints, here, clearance=0.03, nblend=8), plan))


def test_the_pelvis_moves_sideways_only_where_lowering_it_is_not_enough():
    m = load("dataset-1_walk_chimpira_001")
    f = factor(m)
    fp = detect_footplants(m)
    # strides 2.2 times as long: past the crouch limit (the feet rolling over their toes keep
    # strides twice as long within it)
    far = f.path.transformed(scale=2.2)
    down_only = edit_with_constraints(f, far, timing="time", footplants=fp,
                                      solver=ConstraintSolver(max_shift=0.0, max_stretch=0.0, calm=None))
    sideways = edit_with_constraints(f, far, timing="time", footplants=fp,
                                     solver=ConstraintSolver(max_stretch=0.0, calm=None))
    assert down_only.reach and down_only.max_error > 0.02
    assert sideways.max_error < 0.95 * down_only.max_error         # plants missed by less
    p, q = metrics.pops(sideways.motion), metrics.pops(down_only.motion)    # and no rougher
    assert (p.per_frame > 100).sum() <= (q.per_frame > 100).sum() and p.max <= 1.05 * q.max
    # an ordinary edit never needs it: the same result with or without
    near = f.path.transformed(scale=1.2)
    a = edit_with_constraints(f, near, timing="time", footplants=fp, solver=ConstraintSolver(max_shift=0.0))
    b = edit_with_constraints(f, near, timing="time", footplants=fp)
    assert np.array_equal(a.motion.rotations, b.motion.rotations)


def test_bones_stretch_only_as_the_last_resort_bounded_smooth_and_reported(tmp_path):
    m = load("dataset-2_walk_normal_001")
    f = factor(m)
    fp = detect_footplants(m)
    far = f.path.transformed(scale=1.5)
    # the pelvis held to 5 cm and never moved sideways: the plants are out of reach
    rigid = edit_with_constraints(f, far, timing="time", footplants=fp,
                                  solver=ConstraintSolver(max_crouch=0.05, max_shift=0.0, max_stretch=0.0, calm=None))
    longer = edit_with_constraints(f, far, timing="time", footplants=fp,
                                   solver=ConstraintSolver(max_crouch=0.05, max_shift=0.0, max_stretch=0.1, calm=None))
    assert rigid.reach and not rigid.stretch and rigid.motion.stretch is None
    assert rigid.max_error > 0.02
    assert longer.stretch and longer.max_error < 0.1 * rigid.max_error        # reached by lengthening
    sk = m.skeleton
    P = longer.motion.positions
    for leg in sk.legs.values():
        for bone in (leg.knee, leg.ankle):
            ratio = np.linalg.norm(P[:, bone] - P[:, sk.parents[bone]], axis=1) / np.linalg.norm(sk.offsets[bone])
            assert ratio.min() > 1.0 - 1e-9 and ratio.max() <= 1.1 + 1e-9
            assert np.abs(np.diff(ratio, 2)).max() < 4e-3                    # no pulsing bones
    # the reported amount is the largest lengthening, and the frames are those stretched
    st = longer.motion.stretch
    assert abs(longer.stretch.amount - (st.max() - 1.0)) < 1e-9
    assert set(longer.stretch.frames) == set(np.flatnonzero(st.max(axis=1) > 1.0 + 1e-4))
    assert metrics.pops(longer.motion).max <= metrics.pops(rigid.motion).max
    # capped: a tighter limit stretches less and says which frames needed more
    capped = edit_with_constraints(f, far, timing="time", footplants=fp,
                                   solver=ConstraintSolver(max_crouch=0.05, max_shift=0.0, max_stretch=0.01))
    assert capped.stretch.amount <= 0.01 + 1e-12 and len(capped.stretch.beyond) > 0
    assert "need more than the limit" in capped.stretch.describe()
    # a BVH file keeps the stretch (as the knees' and ankles' translation) and reads it back
    out = bvh.write(longer.motion, tmp_path / "long.bvh")
    back = bvh.read(out)
    assert back.stretch is not None
    assert np.abs(back.positions - P).max() < 1e-4
    # ordinary edits never stretch
    near = edit_with_constraints(f, f.path.transformed(scale=1.2), timing="time", footplants=fp)
    assert near.motion.stretch is None and not near.stretch


def _ease_reference(values, active, blend):
    """The eased displacements computed from scratch on every call (before the masks'
    plans were remembered): the reference the planned :func:`_ease` must equal."""
    from motiongraph.solve import _SLOPE_SLACK, ease_weights

    if not np.any(active):
        return np.zeros_like(values)
    T = len(active)
    left, right, wl, wr = ease_weights(active, blend)
    idx = np.arange(T)
    prev_ok = np.r_[False, active[:-1]] & active
    next_ok = np.r_[active[1:], False] & active
    slope_in = np.zeros_like(values)      # v[t] - v[t-1] on active frames inside a run
    slope_in[1:][prev_ok[1:]] = values[1:][prev_ok[1:]] - values[:-1][prev_ok[1:]]
    slope_out = np.zeros_like(values)     # v[t+1] - v[t]
    slope_out[:-1][next_ok[:-1]] = values[1:][next_ok[:-1]] - values[:-1][next_ok[:-1]]
    shape = (-1,) + (1,) * (values.ndim - 1)
    vl, vr = values[left], values[right]
    free = ~active
    has_l = free & (wl > 0) & (left <= idx)
    has_r = free & (wr > 0) & (right >= idx)
    bridge = has_l & has_r
    out = np.where(active.reshape(shape), values, 0.0)

    def clamp(m, v):
        lim = 3.0 * np.abs(v) + _SLOPE_SLACK
        return np.clip(m, -lim, lim)

    # one-sided ease out after a run / in before a run
    only_l = has_l & ~bridge
    if only_l.any():
        x = ((idx - left) / blend)[only_l].reshape(shape)
        v = vl[only_l]
        m = clamp(slope_in[left[only_l]] * blend, v)
        out[only_l] = v * (2 * x**3 - 3 * x**2 + 1) + m * (x**3 - 2 * x**2 + x)
    only_r = has_r & ~bridge
    if only_r.any():
        x = ((right - idx) / blend)[only_r].reshape(shape)
        v = vr[only_r]
        m = clamp(-slope_out[right[only_r]] * blend, v)
        out[only_r] = v * (2 * x**3 - 3 * x**2 + 1) + m * (x**3 - 2 * x**2 + x)
    if bridge.any():
        span = (right - left)[bridge].astype(float)
        x = ((idx - left)[bridge] / span).reshape(shape)
        sp = span.reshape(shape)
        v0, v1 = vl[bridge], vr[bridge]
        m0 = clamp(slope_in[left[bridge]] * sp, np.abs(v0) + np.abs(v1))
        m1 = clamp(slope_out[right[bridge]] * sp, np.abs(v0) + np.abs(v1))
        out[bridge] = (v0 * (2 * x**3 - 3 * x**2 + 1) + m0 * (x**3 - 2 * x**2 + x)
                       + v1 * (-2 * x**3 + 3 * x**2) + m1 * (x**3 - x**2))
    return out


def test_eased_displacements_from_remembered_plans_equal_the_direct_computation():
    from motiongraph.solve import _ease
    rng = np.random.default_rng(3)
    for k in range(300):
        T = int(rng.integers(1, 80))
        act = rng.random(T) < rng.random()
        if k % 5 == 0:
            act = np.zeros(T, bool)
            act[rng.integers(0, T):][:int(rng.integers(1, 20))] = True
        v = rng.normal(size=(T, 3)) if k % 2 else rng.normal(size=T)
        blend = int(rng.integers(1, 12))
        for _ in range(2):                         # the second call uses the remembered plan
            assert np.array_equal(_ease(v, act, blend), _ease_reference(v, act, blend))


def test_batched_run_steps_match_the_per_run_definitions():
    # the footplant detector's run steps work on all runs of a column at once; on random
    # masks (empty, single-frame, touching the ends) they equal the per-run definitions
    from motiongraph.constraints import _clean_runs, _hysteresis, _planted_positions, planted_position, runs

    def clean_ref(mask, min_len, max_gap):
        out = mask.copy()
        for f in range(mask.shape[1]):
            for a, b in runs(~out[:, f]):
                if 0 < a and b < len(out) and b - a <= max_gap:
                    out[a:b, f] = True
            for a, b in runs(out[:, f]):
                if b - a < min_len:
                    out[a:b, f] = False
        return out

    def hysteresis_ref(strict, loose):
        out = np.zeros_like(loose)
        for f in range(loose.shape[1]):
            for a, b in runs(loose[:, f]):
                out[a:b, f] = strict[a:b, f].any()
        return out
    rng = np.random.default_rng(1)
    for T in (1, 2, 3, 10, 57):
        for _ in range(60):
            m = rng.random((T, 4)) < rng.random()
            s = m & (rng.random((T, 4)) < 0.3)
            gap, length = int(rng.integers(0, 4)), int(rng.integers(1, 5))
            assert np.array_equal(_clean_runs(m, length, gap), clean_ref(m, length, gap))
            assert np.array_equal(_hysteresis(s, m), hysteresis_ref(s, m))
            p = rng.normal(size=(T, 3))
            b = runs(m[:, 0])
            if len(b):
                assert np.array_equal(_planted_positions(p, b), np.array([planted_position(p[x:y]) for x, y in b]))


def test_reach_says_whether_plants_were_missed_or_kept_another_way():
    from motiongraph.solve import Reach
    kept = Reach(np.array([3, 4, 9]), 0.25, 0.2, 0.0).describe()
    missed = Reach(np.array([3, 4, 9]), 0.25, 0.2, 0.012).describe()
    assert kept.startswith("3 frames (3-9) need the pelvis lowered up to 0.25 m, past the 0.20 m limit")
    assert "keeps every footplant" in kept and "missed" not in kept
    assert "missed by up to 1.2 cm" in missed
    # nothing to report is said, not an IndexError (a result of a solve that reached everything)
    from motiongraph.solve import Crouch, Stretch
    none = np.zeros(0, dtype=int)
    assert Reach(none, 0.0, 0.2, 0.0).describe().startswith("every footplant within reach")
    assert Crouch(none, 0.03, 0.09).describe().startswith("no crouch")
    assert Stretch(none, 0.0, 0.03).describe() == "no bone stretched"


def test_heel_and_toe_targets_are_made_a_rigid_foot_apart():
    # a heel run and the toe run it overlaps, their targets 2 cm too far apart for the foot
    # (planted positions found over different frames of a foot that slid): the heel's is
    # moved along the heel-toe line over its whole run, the toe's is kept
    from motiongraph.solve import rigid_foot_targets
    walk = load("dataset-2_walk_normal_001")
    sk = walk.skeleton
    leg = sk.legs["left"]
    P = walk.positions
    foot = float(np.median(np.linalg.norm(P[:, leg.toe] - P[:, leg.ankle], axis=-1)))
    joints = np.array([leg.ankle, leg.toe])
    T = walk.num_frames
    targets = np.full((T, 2, 3), np.nan)
    toe = np.array([1.0, 0.02, 2.0])
    heel = toe + np.array([0.0, 0.05, -(foot + 0.02)])
    heel = toe + (heel - toe) * (foot + 0.02) / np.linalg.norm(heel - toe)
    targets[10:30, 0] = heel
    targets[20:45, 1] = toe
    out = rigid_foot_targets(P, sk.legs, joints, targets)
    assert np.allclose(out[:, 1], targets[:, 1], equal_nan=True)                 # the toe kept
    assert np.isnan(out[:10, 0]).all() and np.isnan(out[30:, 0]).all()
    assert np.allclose(out[10:30, 0], out[10, 0])                                 # one target a run
    assert abs(np.linalg.norm(out[10, 0] - toe) - foot) < 1e-9
    assert np.allclose(np.cross(out[10, 0] - toe, heel - toe), 0.0, atol=1e-9)    # along the line
    # targets a rigid foot can meet already are left as they are
    ok = targets.copy()
    ok[10:30, 0] = toe + (heel - toe) * foot / np.linalg.norm(heel - toe)
    assert np.array_equal(rigid_foot_targets(P, sk.legs, joints, ok), ok, equal_nan=True)
    # a heel run over two toe runs follows the one planted at the middle of their overlap
    two = np.full((T, 2, 3), np.nan)
    two[10:40, 0] = heel
    two[15:20, 1] = toe - [0.0, 0.0, 0.05]
    two[25:45, 1] = toe
    out = rigid_foot_targets(P, sk.legs, joints, two)
    assert abs(np.linalg.norm(out[10, 0] - toe) - foot) < 1e-9 and np.allclose(out[10:40, 0], out[10, 0])


@pytest.mark.parametrize("clip", ["02_01", "12_01"])
def test_cleanup_of_a_sliding_walk_holds_the_toe_through_the_heel_phase(clip):
    # a raw edit onto a tight circle slides the feet; cleaned up, each plant's heel and toe
    # come from different frames of the slide. Before the targets were made rigid, the toe
    # stayed 1-2 cm off its target while the heel was down and then snapped onto it
    # (drift 0.25-0.49 cm here; 1.7 cm on synthesized walks of an unseen library)
    # (judged with the displacement map unsmoothed: smoothed, the plants give up a tenth of
    # a millimetre to the capture's jitter, drift 0.11 cm on 12_01)
    m = load(clip)
    slid = apply_path(factor(m), load_curve("circle:radius=1.5"))
    r = cleanup(slid, solver=ConstraintSolver(smooth=0.0))
    assert metrics.footplant_drift(slid).mean > 1.0
    assert metrics.footplant_drift(r.motion).mean < 0.1
    assert metrics.footplant_drift(cleanup(slid).motion).mean < 0.15
    fp = detect_footplants(slid)
    toe_cols = [c for c, j in enumerate(fp.joints) if j in {leg.toe for leg in m.skeleton.legs.values()}]
    err = r.errors[:, toe_cols]
    assert np.nanmax(err) < 0.005


@pytest.mark.parametrize("bad", [{"blend": float("nan")}, {"blend": -1.0}, {"reach": float("nan")}, {"reach": 1.5},
                                 {"tolerance": -0.01}, {"clearance": float("inf")}, {"crouch_notice": float("nan")},
                                 {"max_crouch": -0.1}, {"max_stretch": 0.5}])
def test_solver_parameters_are_checked_at_the_boundary(bad):
    # NaN reach used to come back as a motion of NaN rotations, NaN blend as a ValueError
    with pytest.raises(MotionGraphError, match="ConstraintSolver: " + next(iter(bad))):
        ConstraintSolver(**bad)


def test_infinite_targets_and_bad_refine_options_are_refused():
    m = load("dataset-2_walk_normal_001")[:60]
    fp = detect_footplants(m)
    tg = plant_targets(m, fp)
    bad = tg.copy()
    bad[np.isfinite(bad[..., 0])[:, 0].argmax(), 0] = np.inf
    with pytest.raises(MotionGraphError, match="infinite"):
        ConstraintSolver().solve(m, joints=fp.joints, targets=bad)
    for opt in ({"smooth": float("nan")}, {"excess": -1.0}, {"iterations": -1}, {"iterations": 2.5},
                {"tol": float("inf")}, {"hold": True}):
        with pytest.raises(MotionGraphError, match="SpacetimeRefiner: " + next(iter(opt))):
            SpacetimeRefiner(**opt)


def test_hand_overs_between_plants_are_spread_not_jumped():
    """A heel-only plant followed at once by a toe-only one (or the reverse), and a free gap
    shorter than a blend between plants, made the ankle offset jump (6 cm in a frame on the
    dance clip, 10 cm over four frames on a CMU walk). Spread over a blend: continuous, the
    jump kept in total, nothing changed away from the hand-overs."""
    from motiongraph.solve import _smooth_switches
    T, nb = 120, 30
    ha, ht = np.zeros(T, bool), np.zeros(T, bool)
    ht[10:40] = True
    ha[40:60] = True                 # toe-only, then heel-only at once
    ha[64:100] = True                # a 4-frame gap
    off = np.zeros((T, 3))
    off[40:60] = [0.06, 0.0, 0.0]
    off[64:100] = [0.06, 0.0, -0.1]
    out = _smooth_switches(off, ha, ht, nb)
    act = ha | ht
    steps = np.abs(np.diff(out, axis=0))[act[:-1] & act[1:]]
    assert steps.max() < 0.01                       # was 0.06 in one frame
    assert np.array_equal(out[:20], off[:20]) and np.array_equal(out[90:], off[90:])
    assert np.allclose(out[[39, 40]].mean(axis=0), [0.03, 0.0, 0.0], atol=0.003)   # half each side
    assert abs(out[64, 2] - out[59, 2]) < 0.03       # across the gap: was 0.1 in five frames
    both = np.zeros(T, bool)
    both[10:100] = True
    assert _smooth_switches(off, both, both, nb) is off          # heel and toe throughout: nothing to do


def test_a_captured_120_fps_walk_with_pivots_edits_without_new_pops():
    # CMU 131_03 at its own 120 fps: its heel and toe plants hand over without a frame of both;
    # the circle edit added two frames above 200 m/s^2 at a hand-over (the toe at 250 m/s^2)
    from motiongraph.curves import load_curve
    m = load("131_03")
    r = edit_with_constraints(factor(m), load_curve("circle:radius=3"))
    over = lambda mm: metrics.pops(mm).per_frame > 200.0    # noqa: E731
    assert int(np.sum(over(r.motion) & ~over(m))) == 0
    assert metrics.footplant_drift(r.motion).mean <= metrics.footplant_drift(m).mean + 0.5


def test_free_legs_nearly_straight_ease_towards_full_extension_where_the_pelvis_moves():
    """The dance clip at 120 fps, onto a circle: where the pelvis is lowered for one leg's
    plant, the other leg, free and nearly straight in the capture, was pulled to full
    extension and its knee snapped (300 m/s^2 at frames 5543-5544); it now gets the soft
    reach. No frame above 200 m/s^2 is added except beside the capture's own glitch."""
    from motiongraph.curves import load_curve
    m = load("dataset-1_dance-short_normal_001").resample(120.0)
    r = edit_with_constraints(factor(m), load_curve("circle:radius=3"))
    over0 = metrics.pops(m).per_frame > 200.0
    over1 = metrics.pops(r.motion).per_frame > 200.0
    near_glitch = np.convolve(over0, np.ones(5), mode="same") > 0          # within two frames
    assert not np.any(over1 & ~near_glitch)
    assert metrics.pops(r.motion).max < 1.5 * metrics.pops(m).max


def test_a_toe_that_rises_is_no_longer_planted():
    """A toe plant ends once the toe is half the settle distance (7.5 mm) above its rest, even
    while it is slow (the elderly shuffle): held down, it freed the leg late and the knee
    jerked at the next heel strike (an elderly turn at 120 fps, 1.8x the capture's largest
    acceleration). The heel is not trimmed so."""
    m = load("dataset-2_walk-turn-left_elderly_001").resample(120.0)
    fp = detect_footplants(m)
    P = m.positions
    for k in range(len(fp.joints)):
        for a, b in np.array([[s, e] for s, e in _runs_of(fp.contacts[:, k])]):
            y = P[a:b, fp.joints[k], 1]
            if fp.roles[k] == "toe":
                assert y.max() - np.median(y) <= 0.0075 + 0.002
    r = edit_with_constraints(factor(m), factor(m).path.straightened())
    assert metrics.pops(r.motion).max < 1.5 * metrics.pops(m).max         # was 1.85x


def test_a_toe_resting_on_the_frame_before_it_leaves_stays_planted_at_low_frame_rates():
    """At 24 fps a dash's toe rests on the frame before it leaves (0.4 cm from its plant)
    while central differences read it at 0.41 m/s; free, a time-mode edit lengthening the
    dash by half carried it 4.7 cm off the plant (footplant drift 4.8 cm, the capture's 0.5)."""
    m = load("dataset-1_dash_active_001").resample(24.0)
    f = factor(m)
    r = edit_with_constraints(f, f.path.transformed(scale=1.5), timing="time")
    assert metrics.footplant_drift(r.motion).mean <= metrics.footplant_drift(m).mean + 0.25
    # the frames the plants gained rest where the plants do, and only toes gained any
    fp = detect_footplants(m)
    central = np.linalg.norm(np.gradient(m.positions[:, fp.joints], axis=0), axis=-1) * m.fps
    toe = np.array([r == "toe" for r in fp.roles])
    assert np.any(fp.contacts[:, toe] & (central[:, toe] > 0.4))
    assert not np.any(fp.contacts[:, ~toe] & (central[:, ~toe] > 0.4 + 1e-9))


def _runs_of(mask):
    from motiongraph.constraints import runs
    return runs(mask)


def test_footplant_detection_refuses_meaningless_thresholds():
    m = load("dataset-2_walk_normal_001")
    for bad in ({"settle": -1.0}, {"settle": float("nan")}, {"height": -0.01}, {"loose": 0.5},
                {"max_gap": float("inf")}, {"speed": "fast"}):
        with pytest.raises(MotionGraphError, match="detect_footplants"):
            detect_footplants(m, **bad)
    assert detect_footplants(m, settle=float("inf")).contacts.sum() >= detect_footplants(m).contacts.sum()


DANCE = "dataset-1_dance-short_normal_001"


def test_sliding_toe_contacts_are_found_beside_plants_not_on_them():
    """Slides are toe frames touching the ground (within half the contact height) that the
    settle trimmed from a plant, in runs of at least ``min_slide``; never a contact frame, never
    a heel; a steady walk at 30 fps has next to none, the dance clip's pivots have many."""
    m = load(DANCE)
    fp = detect_footplants(m)
    assert not (fp.sliding & fp.contacts).any()
    heels = [k for k, r in enumerate(fp.roles) if r == "ankle"]
    assert not fp.sliding[:, heels].any()
    P = m.positions[:, fp.joints]
    h = P[..., 1] - np.percentile(P[..., 1], 2, axis=0)
    assert np.all(h[fp.sliding] < 0.025 + 1e-9)
    shortest = detect_footplants.__kwdefaults__["min_slide"]
    for k in range(len(fp.joints)):
        for a, b in runs(fp.sliding[:, k]):
            assert b - a >= round(shortest * m.fps)
    assert fp.sliding.sum() > 0.05 * fp.contacts.sum()
    assert not detect_footplants(m, min_slide=None).sliding.any()
    # a plant spans its slides: every slide frame lies inside one of its leg's plants
    for k, leg in enumerate(fp.legs):
        inside = np.zeros(len(fp.sliding), bool)
        for p in fp.plants():
            if p.leg == leg:
                inside[p.start:p.stop] = True
        assert inside[fp.sliding[:, k]].all()
    for bad in (-0.1, float("nan"), float("inf"), "long", True):
        with pytest.raises(MotionGraphError, match="min_slide"):
            detect_footplants(m, min_slide=bad)


def test_a_toe_rising_slowly_at_push_off_slides_with_its_plant():
    """An active walk at 60 fps lengthened by half in time: after each plant its toe rises
    slowly (0.2 m/s) for 7 frames within 2.5 cm of the floor. Left free (slides from 0.15 s),
    the stretched path carried it on and its capture's plant frames drifted 2.24 cm, the
    capture 1.15 (measured); kept as a slide (from 0.1 s), 1.42."""
    m = load("dataset-2_walk_active_001").resample(60)
    f = factor(m)
    capture = metrics.footplant_drift(m)

    def drift(**detect):
        fp = detect_footplants(m, **detect)
        res = edit_with_constraints(f, f.path.transformed(scale=1.5), timing="time", footplants=fp)
        return metrics.footplant_drift(res.motion, plants=capture.plants).mean, fp
    now, fp = drift()
    before, fp_long = drift(min_slide=0.15)
    assert now < 1.5 < 2.0 < before and capture.mean < now
    assert fp.sliding.sum() > fp_long.sliding.sum() and np.array_equal(fp.contacts, fp_long.contacts)


def test_a_dance_edited_onto_a_circle_keeps_its_toes_sliding_as_captured():
    """The dance clip's toes pivot and slide on the floor between the plants the detector
    holds. Left free, those frames were carried along by the path's changing transform:
    footplant drift 5.3 cm on a circle against the capture's 3.7. Kept as slides (the
    captured trajectory moved with the plant by its one transform) 3.9 cm; without the
    slides the same edit drifts by more than a centimetre more."""
    m = load(DANCE)
    f = factor(m)
    circle = load_curve("circle:radius=3")
    capture = metrics.footplant_drift(m).mean
    with_slides = edit_with_constraints(f, circle, footplants=detect_footplants(m))
    without = edit_with_constraints(f, circle, footplants=detect_footplants(m, min_slide=None))
    assert metrics.footplant_drift(with_slides.motion).mean <= capture + 0.4
    assert metrics.footplant_drift(without.motion).mean > capture + 1.0
    # and the legs do not jerk for it
    assert metrics.pops(with_slides.motion).max <= 1.05 * metrics.pops(m).max


def test_slide_targets_follow_the_captured_trajectory_and_meet_their_plants():
    """On a slide's frames the target is the captured toe moved by the plant's transform
    plus an offset that is constant or blends smoothly between the plants' held positions:
    its frame-to-frame steps are the captured ones (up to the blend's slope), and it meets the
    plant beside it without a jump larger than the captured step there. (Where the foot's
    heel is held, a slide is left to the heel's plant: no target.)"""
    m = load(DANCE)
    f = factor(m)
    fp = detect_footplants(m)
    tr = edit_transform(f, load_curve("circle:radius=3"))
    tg = edit_targets(m, fp, tr)
    P = m.positions[:, fp.joints]
    checked = 0
    for k in range(len(fp.joints)):
        targeted = fp.sliding[:, k] & np.isfinite(tg[:, k, 0])
        heel = [j for j in fp.columns(fp.legs[k]) if fp.roles[j] == "ankle"]
        assert not (targeted & fp.contacts[:, heel].any(axis=1)).any()
        for a, b in runs(targeted):
            if b - a < 4:
                continue
            t = tg[a:b, k]
            c = P[a:b, k]
            # the plant's transform is one yaw: steps turn by it, lengths are kept
            step_t = np.linalg.norm(np.diff(t, axis=0), axis=1)
            step_c = np.linalg.norm(np.diff(c, axis=0), axis=1)
            # the offset blends between two held positions each within the settle (1.5 cm)
            # of the captured toe: a smoothstep's slope is at most 1.5 over the run
            assert np.abs(step_t - step_c).max() <= 1.5 * 0.03 / (b - a + 1) + 0.001
            for edge, inner in ((a - 1, a), (b, b - 1)):
                if 0 <= edge < len(tg) and np.isfinite(tg[edge, k]).all():
                    jump = np.linalg.norm(tg[inner, k] - tg[edge, k])
                    assert jump <= np.linalg.norm(P[inner, k] - P[edge, k]) + 0.004
            checked += 1
    assert checked >= 5


def test_slides_survive_an_annotation_file(tmp_path):
    m = load(DANCE)
    fp = detect_footplants(m)
    out = tmp_path / "dance.plants.json"
    save_footplants(fp, out, skeleton=m.skeleton)
    again = load_footplants(out, m)
    assert np.array_equal(again.contacts, fp.contacts) and np.array_equal(again.sliding, fp.sliding)
    data = json.loads(out.read_text())
    assert any(e.get("kind") == "slide" for e in data["plants"])
    data["plants"][0]["kind"] = "hover"
    out.write_text(json.dumps(data))
    with pytest.raises(MotionGraphError, match="bad entry"):
        load_footplants(out, m)


def test_step_smooth_map_keeps_the_plants_and_smooths_the_correction():
    """The smoothing step alone, on a 120 fps capture: the ankle corrections are low-passed
    (their frame-to-frame second differences shrink by more than half), every plant stays
    within millimetres of its target,
    far frames stay untouched, and under a tenth of a frame it is the identity."""
    from motiongraph.solve import leg_plans, smooth_plans
    m = load("01_01")                      # 120 fps as captured, with the capture's jitter
    fp = detect_footplants(m)
    targets = plant_targets(m, fp) + np.array([0.04, 0.0, -0.03])          # every plant moved a few cm
    plan = leg_plans(m.positions, m.skeleton.legs, fp.joints, targets, nblend=30)
    assert smooth_plans(plan, m.positions, 0.05) is plan
    smooth = smooth_plans(plan, m.positions, 1.5)
    for lp, ls in zip(plan, smooth):
        a = m.positions[:, lp.leg.ankle]
        raw, soft = lp.ankle_target - a, ls.ankle_target - a
        assert np.abs(np.diff(soft, 2, axis=0)).sum() < 0.5 * np.abs(np.diff(raw, 2, axis=0)).sum()
        col = int(np.flatnonzero(fp.joints == lp.leg.ankle)[0])
        on = np.all(np.isfinite(targets[:, col]), axis=-1)
        e = np.linalg.norm(ls.ankle_target[on] - targets[on, col], axis=1)
        # the capture's own jitter (and its glitches: this take reaches 9,700 m/s^2) passes
        # through: a median 0.3 mm, at most 7.5 mm on a glitch frame
        assert np.median(e) < 0.0005 and np.percentile(e, 99) < 0.003 and e.max() < 0.01
        from scipy.ndimage import maximum_filter1d
        quiet = ~maximum_filter1d(lp.support, size=2 * 5 + 1)      # beyond the kernel's reach (3 sigma)
        assert quiet.any() and np.abs(soft[quiet]).max() < 1e-9


def test_a_jittery_120_fps_capture_is_not_amplified_at_the_knee():
    """CMU 01_01 (a standing take at 120 fps whose knees jitter 30-66 m/s^2 frame to frame)
    onto a circle: with the displacement map smoothed no frame passes 200 m/s^2 that the
    capture does not, and the knees' 99th-percentile acceleration stays at the capture's;
    corrected exactly frame by frame, the planted legs absorb the hip's jitter, the knees'
    at 1.16x the capture's (a knee reached 203 m/s^2 before the plants stopped asking the
    knee past the captured extension). The plants are held as well as before (this take
    misses some by up to 5 cm either way, where it reaches out of the legs' reach)."""
    def run(**options):
        cap, _, res, m = _edit_120("01_01", "circle:radius=3", **options)
        p0, p1 = metrics.pops(m).per_frame, metrics.pops(res.motion).per_frame
        knees = [m.skeleton.legs[s].knee for s in ("left", "right")]

        def p99(mm):
            P = mm.positions[:, knees]
            return float(np.percentile(np.linalg.norm(P[2:] - 2 * P[1:-1] + P[:-2], axis=-1).max(axis=1), 99))
        e = res.errors[np.isfinite(res.errors)]
        return int(np.sum((p1 > 200) & ~(p0 > 200))), p99(res.motion) / p99(m), res, float(np.median(e))
    n, knee, res, median = run()
    n0, knee0, res0, median0 = run(smooth=0.0)
    assert n == 0 and knee <= 1.02 and knee0 > 1.1
    assert res.max_error < res0.max_error + 0.001 and median < 0.001


def test_a_pelvis_drop_under_a_tenth_of_a_millimetre_leaves_the_legs_alone(monkeypatch):
    """The pelvis drop's smoothed tail runs on at fractions of a millimetre; a free leg solved
    there, nearly straight, was held at the IK's soft extension where the capture's leg
    straightened and bent back (2.01x the capture's largest acceleration on a held-out
    120 fps walk). Frames whose drop is under MOVE_EPS and that no plant's correction reaches
    keep the input's legs exactly; solved for any drop, they would not."""
    import motiongraph.solve as solve_mod
    from scipy.ndimage import maximum_filter1d
    m = load("dataset-2_walk_normal_001").resample(120.0)
    fp = detect_footplants(m)
    targets = plant_targets(m, fp)
    half = m.num_frames // 2
    targets[half:] = np.nan                                   # plants in the first half only
    targets[:half, :, 1] -= 0.03                              # held 3 cm low: the pelvis drops
    seen = {}
    drop_step = solve_mod.pelvis_drop

    def recording(*a, **k):
        out = drop_step(*a, **k)
        seen["drop"] = out.drop
        return out

    monkeypatch.setattr(solve_mod, "pelvis_drop", recording)
    legs = [j for leg in m.skeleton.legs.values() for j in (leg.hip, leg.knee, leg.ankle)]
    blend = int(round(0.25 * m.fps))
    near = maximum_filter1d(np.isfinite(targets[..., 0]).any(axis=1), size=2 * 2 * blend + 1)

    def tail_change(eps):
        monkeypatch.setattr(solve_mod, "MOVE_EPS", eps)
        r = ConstraintSolver().solve(m, joints=fp.joints, targets=targets)
        tail = (seen["drop"] > 0) & (seen["drop"] < 1e-4) & ~near
        return int(tail.sum()), float(np.abs(r.motion.rotations[tail][:, legs] - m.rotations[tail][:, legs]).max())

    frames, change = tail_change(solve_mod.MOVE_EPS)
    assert frames > 10 and change == 0.0
    assert tail_change(1e-12)[1] > 1e-9


def test_footplants_keep_their_slides_when_cut_and_drop_them_for_new_contacts():
    from motiongraph.constraints import Footplants
    m = load(DANCE)
    fp = detect_footplants(m)
    part = fp[100:900]
    assert np.array_equal(part.sliding, fp.sliding[100:900]) and np.array_equal(part.contacts, fp.contacts[100:900])
    assert not fp.with_contacts(fp.contacts).sliding.any()
    # a slide never lies on a contact frame of its own joint, however it is given
    both = Footplants(fp.joints, fp.legs, fp.roles, fp.contacts, fp.fps, np.ones_like(fp.contacts))
    assert not (both.sliding & both.contacts).any() and both.sliding.sum() == (~fp.contacts).sum()
    with pytest.raises(MotionGraphError, match="sliding"):
        Footplants(fp.joints, fp.legs, fp.roles, fp.contacts, fp.fps, np.ones((3, 4), bool))


def test_a_captured_knee_swivel_glitch_is_not_amplified_by_a_bent_free_leg(monkeypatch):
    """CMU 131_01 at 120 fps lengthened by half in time mode: the lowered pelvis bends the
    free swinging leg more than captured, and the IK keeps the captured thigh's swivel, so
    the capture's one-frame knee glitches (96-98 m/s^2) came back at 202-208 m/s^2. With the
    solved swivel low-passed no frame passes 200 m/s^2 that the capture does not; with it
    left as solved, two do."""
    import motiongraph.solve as solve_mod

    def new_pops():
        _, _, res, m = _edit_120("131_01", "x1.5")
        p0, p1 = metrics.pops(m).per_frame, metrics.pops(res.motion).per_frame
        return int(np.sum((p1 > 200) & ~(p0 > 200))), res
    n, res = new_pops()
    monkeypatch.setattr(solve_mod, "_smooth_swivel", lambda *a, **k: None)
    n0, res0 = new_pops()
    assert n == 0 and n0 >= 1
    assert res.max_error <= res0.max_error + 1e-6          # the plants as well held


def test_swivel_smoothing_turns_the_knee_about_the_hip_ankle_line_only():
    """The swivel filter moves the knee and nothing else: on every solved frame the hip and
    the ankle stay where they were and the foot keeps its world orientation. On a leg the
    solve bent further than captured, a one-frame turn of the thigh about the hip-ankle line
    is largely taken out and a smoothly swivelling leg barely moves; a leg bent as captured
    keeps its swivel, glitch and all (the capture's own)."""
    from motiongraph.kinematics import fk
    from motiongraph.solve import _smooth_swivel, hinge_axes
    m = load("12_01")
    sk, g = m.skeleton, m.fk()
    leg = sk.legs["left"]
    idx = np.arange(100, 220)
    axis = hinge_axes(m, [leg])[leg.hip]

    def bent(angle):                    # the knee flexed further about its hinge on every frame
        rot = np.array(m.rotations)
        rot[:, leg.knee] = quat.mul(quat.from_axis_angle(np.broadcast_to(axis, (m.num_frames, 3)),
                                                          np.full(m.num_frames, angle)), rot[:, leg.knee])
        return rot

    def off_line(P):
        a = P[:, leg.ankle] - P[:, leg.hip]
        a = a / np.linalg.norm(a, axis=1)[:, None]
        k = P[:, leg.knee] - P[:, leg.hip]
        return np.linalg.norm(k - np.sum(k * a, axis=1)[:, None] * a, axis=1)
    rot = max((bent(s * 0.6) for s in (1, -1)), key=lambda r: off_line(fk(sk, r, m.root_translation).positions)[idx].mean())
    smooth_pose = fk(sk, rot, m.root_translation)
    assert off_line(smooth_pose.positions)[idx].mean() > 1.5 * off_line(g.positions)[idx].mean()

    def glitch(rot, t=160, angle=0.3):  # one frame's thigh turned about its hip-ankle line
        rot = np.array(rot)
        G, P = fk(sk, rot, m.root_translation)
        a = P[t, leg.ankle] - P[t, leg.hip]
        turn = quat.from_axis_angle(a / np.linalg.norm(a), np.array(angle))
        hip_w = quat.mul(turn, G[t, leg.hip])
        rot[t, leg.hip] = quat.inv_mul(G[t, sk.parents[leg.hip]], hip_w)
        rot[t, leg.ankle] = quat.inv_mul(quat.mul(hip_w, rot[t, leg.knee]), G[t, leg.ankle])
        return rot

    def filtered(rot):
        before = fk(sk, rot, m.root_translation)
        out = np.array(rot)
        _smooth_swivel(out, sk, leg, idx, g, before.rotations[idx, leg.ankle], 1.5)
        after = fk(sk, out, m.root_translation)
        for j in (leg.hip, leg.ankle):
            np.testing.assert_allclose(after.positions[idx, j], before.positions[idx, j], atol=1e-9)
        assert np.all(np.abs(quat.dot(after.rotations[idx, leg.ankle], before.rotations[idx, leg.ankle])) > 1 - 1e-12)
        return before.positions, after.positions
    t = 160
    before, after = filtered(glitch(rot))
    off = np.linalg.norm(before[t, leg.knee] - smooth_pose.positions[t, leg.knee])
    left = np.linalg.norm(after[t, leg.knee] - smooth_pose.positions[t, leg.knee])
    assert off > 0.02 and left < 0.7 * off
    calm = np.r_[idx[:40], idx[-40:]]              # far from the glitch
    assert np.abs(after[calm, leg.knee] - before[calm, leg.knee]).max() < 0.003
    before, after = filtered(glitch(m.rotations))  # bent as captured: left alone
    assert np.abs(after[idx, leg.knee] - before[idx, leg.knee]).max() < 1e-9


def test_an_edit_lowers_the_pelvis_rather_than_stretch_the_knee_past_its_capture():
    """In a path edit a plant beyond the captured leg extension is a longer stride: asking
    the knee for it (as a cleanup's centimetre of margin would) pulls the leg into the IK's
    soft-reach zone and back at every heel strike. A giant walk lengthened by half at
    120 fps, with a cleanup's 5 mm tolerance: 1.58x the capture's largest acceleration,
    1.73x with the margin too (1.53x with neither)."""
    from motiongraph.solve import EDIT_REACH_SLACK, REACH_SLACK
    assert EDIT_REACH_SLACK < REACH_SLACK
    cap, got, res, _ = _edit_120("dataset-1_walk_giant_001", "x1.5", tolerance=0.005)
    _, got_margin, res_margin, _ = _edit_120("dataset-1_walk_giant_001", "x1.5", tolerance=0.005,
                                             reach_slack=REACH_SLACK)
    assert got / cap < 1.62 and got_margin / cap > 1.68
    assert res.max_error <= res_margin.max_error + 0.001


def test_a_normal_walk_lengthened_by_half_stays_within_one_and_a_half_times_its_acceleration():
    """Issue 14's time-mode target on a shipped walk at 120 fps: the elderly turn lengthened
    by half stays at or under 1.5x the capture's largest acceleration with no warning
    needed (1.42x), where leaving the last 5 mm of each plant's reach to the knee, as a
    cleanup does, took it to 1.54x."""
    cap, got, res, _ = _edit_120("dataset-2_walk-turn-left_elderly_001", "x1.5")
    _, got5, _, _ = _edit_120("dataset-2_walk-turn-left_elderly_001", "x1.5", tolerance=0.005)
    assert got / cap <= 1.5 and got5 / cap > 1.5
    assert not res.reach and res.max_error < 0.01
    # the whole edit, its fast frames refined locally (:func:`motiongraph.spacetime.calm_peaks`): lower still
    _, calmed, whole, _ = _edit_120("dataset-2_walk-turn-left_elderly_001", "x1.5", calm=CALM)
    assert len(whole.calmed) and calmed < got and not whole.reach and whole.max_error < 0.01


def test_a_toe_pivoting_with_no_plant_beside_it_keeps_its_place(monkeypatch):
    """The dance clip spins on its right foot: the toe pivots within 9 cm for 1.4 s (frames
    812-852 at 30 fps) between a heel plant and the next, with no plant of the toe's own
    beside it. Edited onto a circle it stays within its captured travel and the clip drifts
    no more than its capture; left free (the rule off), the edit's turning transform swung
    it 59 cm (measured)."""
    import motiongraph as mg
    import motiongraph.constraints as constraints_mod
    from motiongraph.resources import shipped_clip

    def travel(rule_on):
        m = mg.read_bvh(shipped_clip("dataset-1_dance-short_normal_001"))    # fresh: its anchors are remembered
        if not rule_on:
            monkeypatch.setattr(constraints_mod, "ORPHAN_SLIDE_S", 1e9)
        r = edit_with_constraints(factor(m), load_curve("circle:radius=3"))
        toe = m.skeleton.legs["right"].toe
        span = lambda P: float(np.ptp(P[812:853, toe][:, [0, 2]], axis=0).max())   # noqa: E731
        return span(m.positions), span(r.motion.positions), r, m
    cap, kept, r, m = travel(True)
    assert kept <= 1.1 * cap
    assert metrics.footplant_drift(r.motion).mean <= metrics.footplant_drift(m).mean
    assert travel(False)[1] > 3 * cap
