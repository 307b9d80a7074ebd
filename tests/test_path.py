"""Paths, curves and path editing (Gleicher 2001, sections 3-4) on real clips."""
from __future__ import annotations

import json

import numpy as np
import pytest

import motiongraph as mg
from motiongraph import quat
from motiongraph.curves import load_curve
from motiongraph.edit import apply_path, edit_transform, factor
from motiongraph.errors import CurveError
from motiongraph.path import Path, fit_path
from motiongraph.resources import shipped_clip

from conftest import load


def _ground(m):
    return m.positions[:, m.skeleton.root][:, [0, 2]]


def _speed_profile(m, window_s=0.5):
    g = _ground(m)
    k = int(round(window_s * m.fps))
    return np.linalg.norm(g[k:] - g[:-k], axis=1) / window_s


def test_identity_round_trip(walk):
    f = factor(walk)
    for timing in ("time", "arclength"):
        back = apply_path(f, f.path, timing=timing)
        assert np.abs(back.positions - walk.positions).max() < 1e-9
        # the filled-in pose equals a fresh FK of the edited local transforms
        assert np.abs(mg.fk(back.skeleton, back.rotations, back.root_translation).positions
                      - back.positions).max() < 1e-9


def test_world_rotations_of_some_joints_equal_full_fk(walk):
    """An edit's world rotations made for a few joints alone (a yaw of the captured ones,
    joints above the root static) are fresh FK's, before and after the whole pose is made."""
    e = apply_path(factor(walk), load_curve("circle:radius=3"))
    sk = e.skeleton
    ref = mg.fk(sk, e.rotations, e.root_translation).rotations
    joints = np.array([0, sk.root, sk.num_joints - 1, 3])
    assert sk.root > 0          # the Bandai skeleton: a static joint above the root, read as captured
    part = e.world_rotations(joints)
    assert part.shape == (e.num_frames, 4, 4)
    assert np.abs(np.abs(quat.dot(part, ref[:, joints])) - 1).max() < 1e-12
    assert np.abs(np.abs(quat.dot(e.world_rotations(joints), e.fk().rotations[:, joints])) - 1).max() < 1e-12
    for bad in ([sk.num_joints], [-1], [1.5], "hip", [[0, 1]]):
        with pytest.raises(mg.MotionGraphError, match="joint indices"):
            e.world_rotations(bad)


def test_an_edits_local_rotations_are_made_when_first_read(walk):
    """An edit read for its positions never makes its local rotations (a copy of the whole
    clip's); read, copied or pickled, they are made, read-only, and agree with the positions."""
    import copy
    import pickle
    f = factor(walk)
    circle = load_curve("circle:radius=3")
    e = apply_path(f, circle)
    assert e.num_frames == walk.num_frames and e.positions.shape == walk.positions.shape
    assert "rotations" not in vars(e)                     # positions, frames: no rotations made
    back = pickle.loads(pickle.dumps(apply_path(f, circle)))
    twin = copy.copy(apply_path(f, circle))
    for m in (e, back, twin):
        assert not m.rotations.flags.writeable and not m.root_translation.flags.writeable
        assert np.array_equal(m.rotations, e.rotations)
        assert np.abs(mg.fk(m.skeleton, m.rotations, m.root_translation).positions - e.positions).max() < 1e-9
    assert "rotations" in vars(e)
    lowered = apply_path(f, circle)
    moved = lowered._derive(root_translation=lowered.root_translation - [0.0, 0.01, 0.0])
    assert "rotations" not in vars(moved) and "rotations" not in vars(lowered)   # still to make, shared
    assert np.array_equal(moved._rotations_copy(), e.rotations) and "rotations" not in vars(moved)
    assert np.array_equal(moved.rotations, e.rotations)


def test_arc_edit_keeps_heights_and_speed(walk):
    arc = load_curve("arc:radius=5,angle=90")
    e = apply_path(factor(walk), arc)
    assert np.abs(e.positions[..., 1] - walk.positions[..., 1]).max() < 1e-9
    v0, v1 = _speed_profile(walk), _speed_profile(e)
    # the mean speed on the ground is kept within 1% (arc-length timing)
    assert abs(v1.mean() / v0.mean() - 1.0) < 0.01
    # the character ends where the arc says: distance along the arc = distance walked
    fit = fit_path(e)
    assert abs(fit.path.length - fit_path(walk).path.length) / fit_path(walk).path.length < 0.02


def test_time_mode_stretch_speeds_up(walk):
    f = factor(walk)
    longer = f.path.transformed(scale=1.5)
    fast = apply_path(f, longer, timing="time")
    same = apply_path(f, longer, timing="arclength")
    v0 = _speed_profile(walk).mean()
    assert _speed_profile(fast).mean() == pytest.approx(1.5 * v0, rel=0.03)
    assert _speed_profile(same).mean() == pytest.approx(v0, rel=0.01)


def test_straighten_a_turning_walk():
    m = load("dataset-2_walk-turn-left_normal_002")
    f = factor(m)
    straight = f.path.straightened()
    assert straight.length == pytest.approx(f.path.length, rel=1e-3)
    e = apply_path(f, straight)
    fit = fit_path(e).path
    pts = fit.sample(0.05)
    start = straight.point(np.array([straight.domain[0]]))[0]
    h = straight.heading(np.array([straight.domain[0]]))[0]
    d = np.array([np.sin(h), np.cos(h)])
    rel = pts - start
    off_line = np.abs(rel[:, 0] * d[1] - rel[:, 1] * d[0])
    assert off_line.max() < 0.05
    # the original turned by about 90 degrees; the straightened one does not turn
    hh = fit.heading(np.linspace(*fit.domain, 50))
    assert np.ptp(hh) < np.radians(8)


def test_heading_follows_tangent_and_residual_is_kept(walk):
    f = factor(walk)
    u = np.linspace(*f.path.domain, 200)
    p = f.path.point(u)
    d = np.gradient(p, axis=0)
    tangent = np.arctan2(d[:, 0], d[:, 1])
    assert np.abs(np.angle(np.exp(1j * (f.path.heading(u) - tangent))))[2:-2].max() < 1e-3
    # in any order of u: the same heading, speed and derivative at each u
    perm = np.random.default_rng(0).permutation(len(u))
    for got, want in zip(f.path.tangent(u[perm]), f.path.tangent(u)):
        assert np.array_equal(got, want[perm])
    # after an edit onto a circle the character faces the circle as it faced its own path
    circle = load_curve("circle:radius=4")
    e = apply_path(f, circle)
    face0 = quat.yaw(f.motion.fk().rotations[:, walk.skeleton.root]) - quat.yaw(f.frame_rotation)
    fe = factor(e, circle)  # expressed on the circle it now follows
    tr = edit_transform(f, circle)
    face1 = quat.yaw(e.fk().rotations[:, walk.skeleton.root]) - quat.yaw(quat.mul(tr.rotation, f.frame_rotation))
    assert np.abs(np.angle(np.exp(1j * (face1 - face0)))).max() < 1e-9
    assert fe.path is circle


def test_pause_does_not_spin_the_frame(walk):
    # a real walk with a 2 s pause inserted (the character holds one captured pose)
    hold = walk[100:101]
    paused = mg.concatenate([walk[:100]] + [hold] * 60 + [walk[100:]])
    fit = fit_path(paused)
    h = fit.path.heading(fit.u)
    assert np.ptp(np.degrees(h[95:165])) < 5.0
    # a real start-walk-stop capture: through its final rest (root under 0.1 m/s for
    # the last 1.5 s) the heading drifts a little with the spline but does not spin
    m = load("131_01").resample(30)
    fit = fit_path(m)
    h = np.degrees(fit.path.heading(fit.u))
    v = np.linalg.norm(np.gradient(_ground(m), axis=0), axis=1) * m.fps
    assert v[-45:].max() < 0.15
    assert np.ptp(h[-45:]) < 20.0
    assert np.abs(np.diff(h[-45:])).max() < 1.0


def test_direct_manipulation_hits_target(walk):
    path = fit_path(walk).path
    u = 0.6 * path.domain[1]
    target = path.point(np.array([u]))[0] + np.array([0.8, -0.3])
    dragged = path.dragged(u, target)
    assert np.allclose(dragged.point(np.array([u]))[0], target, atol=1e-9)
    # minimum-norm change: only the control points whose basis covers u move
    moved = np.linalg.norm(dragged.control_points - path.control_points, axis=1) > 1e-12
    assert moved.sum() <= 4


def test_path_edits_and_json_round_trip(walk, tmp_path):
    path = fit_path(walk).path
    moved = path.moved(2, (0.5, 0.0))
    assert np.allclose(moved.control_points[2], path.control_points[2] + [0.5, 0.0])
    rot = path.transformed(rotation=np.pi / 2)
    assert rot.length == pytest.approx(path.length, rel=1e-9)
    f = tmp_path / "p.json"
    f.write_text(json.dumps(path.to_json()))
    again = load_curve(f)
    assert np.allclose(again.control_points, path.control_points)
    bare = tmp_path / "bare.json"                 # a bare list of points, as {"points": ...}
    bare.write_text("[[0, 0], [0, 3], [2, 5]]")
    assert load_curve(bare).length == pytest.approx(Path.from_polyline([[0, 0], [0, 3], [2, 5]], spacing=0.5).length)
    line = Path.line((1.0, 2.0), 0.3, 5.0, n_intervals=3)
    u = np.linspace(0, 5, 11)
    assert np.allclose(line.point(u), np.array([1.0, 2.0]) + np.outer(u, [np.sin(0.3), np.cos(0.3)]))


@pytest.mark.parametrize("spec, length", [
    ("line:length=10", 10.0), ("circle:radius=4", 2 * np.pi * 4), ("arc:radius=5,angle=-90", 2.5 * np.pi),
    ("figure8:radius=3", 4 * np.pi * 3), ("sine:length=20,amplitude=1,wavelength=10", None),
    ("spiral:r0=2,r1=6,turns=2", None), ("wander:length=50,seed=3", 50.0),
])
def test_curve_specs(spec, length):
    p = load_curve(spec)
    h0 = p.heading(np.array([p.domain[0]]))[0]
    assert np.allclose(p.point(np.array([p.domain[0]]))[0], 0.0, atol=0.02)
    if not spec.startswith(("sine", "spiral")):
        assert abs(h0) < 0.05  # starts heading +Z
    if length is not None:
        assert p.length == pytest.approx(length, rel=0.01)


def test_circle_turns_left():
    p = load_curve("circle:radius=4")
    # a quarter of the way round, a left (counter-clockwise from above) circle is at +X
    q = p.point(p.param_at_length(np.array([p.length / 4])))[0]
    assert q[0] == pytest.approx(4.0, abs=0.05) and q[1] == pytest.approx(4.0, abs=0.05)


@pytest.mark.parametrize("content, suffix, pattern", [
    ('{"points": []}', ".json", "no points"),
    ('{"points": [[1, 2]]}', ".json", "only one point"),
    ('{"points": [[0, 0], [NaN, 1]]}', ".json", "NaN or infinite"),
    ('{"points": [[0, 0], [Infinity, 1]]}', ".json", "NaN or infinite"),
    ('{"points": [[1, 1], [1, 1], [1, 1]]}', ".json", "all equal"),
    ('{"points": [[0, 0], [1, "a"]]}', ".json", "must be numbers"),
    ('{"pts": [[0, 0], [1, 1]]}', ".json", 'no "points"'),
    ('[[1, 2]]', ".json", "only one point"),
    ('"a string"', ".json", "got str"),
    ("not json", ".json", "not JSON"),
    ("x,z\n0,0\n1,abc\n", ".csv", "expected x,z"),
    ("x,z\n", ".csv", "no points"),
])
def test_bad_curve_files(tmp_path, content, suffix, pattern):
    f = tmp_path / f"c{suffix}"
    f.write_text(content)
    with pytest.raises(CurveError, match=pattern):
        load_curve(f)


@pytest.mark.parametrize("spec", ["circle:radius=0", "circle", "blob:size=3", "arc:radius=3",
                                  "line:length=nan", "sine:length=5,amplitude=1,wavelength=x",
                                  "no-such-file.json"])
def test_bad_curve_specs(spec):
    with pytest.raises(CurveError):
        load_curve(spec)


def test_a_curve_path_that_is_a_folder_or_device_says_so(tmp_path):
    (tmp_path / "drawn").mkdir()
    for what in (tmp_path / "drawn", "/dev/null"):
        with pytest.raises(CurveError, match="not a regular file"):
            load_curve(what)
    with pytest.raises(CurveError, match="no such curve file"):
        load_curve(tmp_path / "missing")


def test_csv_curve(tmp_path):
    f = tmp_path / "c.csv"
    f.write_text("x,z\n0,0\n0,5\n5,5\n")
    p = load_curve(f)
    assert 9.0 < p.length < 10.1  # the corner is rounded


def test_a_clip_that_steps_on_the_spot_edits_without_snapping_round():
    # CMU 131_01 steps about on the spot, then walks off: its path barely advances and its
    # tangent swings round where it moves on. The edit must not turn the body in one frame.
    from motiongraph import metrics
    from motiongraph.curves import load_curve
    from motiongraph.edit import apply_path, continuous_heading, factor
    m = load("131_01")
    f = factor(m)
    # its tangent swings by about 120 degrees at once; the frame turns over 0.4 s instead
    assert np.abs(np.diff(f.frame_heading)).max() < np.radians(10)
    edited = apply_path(f, load_curve("circle:radius=3"))
    assert metrics.pops(edited).max < 1.2 * metrics.pops(m).max
    # the identity edit stays exact
    assert np.abs(apply_path(f, f.path).positions - m.positions).max() < 1e-9
    # a jump is spread, its total kept; smooth headings are untouched
    h = np.r_[np.zeros(50), np.full(50, 2.0)]
    s = continuous_heading(h, 30.0)
    assert s[0] == 0 and s[-1] == pytest.approx(2.0) and np.abs(np.diff(s)).max() < 0.5
    smooth = np.linspace(0, 1, 100)
    assert np.array_equal(continuous_heading(smooth, 30.0), smooth)


def test_coverage_of_edits_is_reported_and_warned(tmp_path):
    import subprocess
    import sys
    from motiongraph.curves import load_curve
    from motiongraph.edit import coverage, factor
    m = load("dataset-2_walk_normal_001")
    f = factor(m)
    long_curve, short_curve = load_curve("circle:radius=4"), load_curve("arc:radius=3,angle=60")
    c = coverage(f, long_curve)
    assert c.covered == pytest.approx(f.path.length / long_curve.length, rel=0.02) and c.overshoot == 0
    c = coverage(f, short_curve)
    assert c.covered == 1.0 and c.overshoot == pytest.approx(f.path.length - short_curve.length, abs=0.05)
    assert coverage(f, short_curve, timing="time").overshoot == pytest.approx(0.0, abs=1e-6)
    assert coverage(f, f.path.straightened()).covered == pytest.approx(1.0, abs=1e-3)

    def run(*args):
        return subprocess.run([sys.executable, "-m", "motiongraph", "edit", str(shipped_clip("dataset-2_walk_normal_001")),
                               *args, "--out", str(tmp_path / "e.bvh")], capture_output=True, text=True)
    r = run("--path", "circle:radius=4")
    assert r.returncode == 0 and "covers only 40%" in r.stderr and "covering 40%" in r.stdout
    r = run("--path", "arc:radius=3,angle=60")
    assert r.returncode == 0 and "m past the end" in r.stderr
    r = run("--path", "arc:radius=3,angle=60", "--timing", "time")
    assert r.returncode == 0 and r.stderr == ""


@pytest.mark.parametrize("spec, pattern", [
    ("circle:radius=1e9", "limit is 20 km"), ("arc:radius=5,angle=1e9", "limit is 20 km"),
    ("wander:length=1e7", "limit is 20 km"), ("sine:length=10,amplitude=1,wavelength=1e-9", "limit is 20 km"),
    ("zigzag:length=30,amplitude=1,wavelength=0.01", "limit is 20 km|at least 0.5 m"),
    ("wander:length=3,seed=-2", "seed must be a whole number"), ("wander:length=3,seed=1.5", "seed must be"),
])
def test_curve_specs_are_bounded_before_any_point_is_made(spec, pattern):
    with pytest.raises(CurveError, match=pattern):
        load_curve(spec)


@pytest.mark.parametrize("data, pattern", [
    ({"points": [[True, False], [1, 2]]}, "must be numbers"),
    ({"points": [["0", "0"], ["1", "2"]]}, "must be numbers"),
    ({"points": [[1, 1], [1, 1], [1, 1]]}, "all equal"),
    ({"points": [[0, 0], [1e300, 2]]}, "beyond 1000 km"),
    ({"points": [[0, 0], [0, 25000]]}, "limit is 20 km"),
    ({"points": [[0, 0], [1, 2, 3]]}, "pairs"),
    ({"control_points": [[0, 0], [1e300, 0], [2, 0], [3, 0]], "domain": [0, 1]}, "within 1000 km"),
    ({"control_points": [[0, 0], [1, 0], [2, 0], [3, 0]], "domain": [1, 0]}, "domain must increase"),
    ({"control_points": [[0, 0], [0, 0], [0, 0], [0, 0]], "domain": [0, 1]}, "no length"),
])
def test_hostile_curve_files_are_refused(tmp_path, data, pattern):
    f = tmp_path / "c.json"
    f.write_text(json.dumps(data))
    with pytest.raises(CurveError, match=pattern):
        load_curve(f)


def test_deep_json_and_special_curve_files_are_refused(tmp_path):
    import os
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100000 + "]" * 100000)
    with pytest.raises(CurveError, match="nested too deeply"):
        load_curve(deep)
    pipe = tmp_path / "pipe.json"
    os.mkfifo(pipe)
    with pytest.raises(CurveError, match="not a regular file"):
        load_curve(pipe)


def test_curve_specs_name_their_parameters_and_offsets_must_be_numbers():
    import numpy as np
    import pytest
    from motiongraph.curves import CurveError, load_curve
    from motiongraph.edit import apply_path, coverage, factor
    from motiongraph.errors import MotionGraphError
    with pytest.raises(CurveError, match="circle takes radius, not 'raduis'"):   # a typo is not ignored
        load_curve("circle:raduis=3")
    from conftest import load
    f = factor(load("dataset-2_walk_normal_001")[:90])
    for call in (apply_path, coverage):
        with pytest.raises(MotionGraphError, match="offset"):
            call(f, load_curve("circle:radius=3"), offset=float("nan"))
    assert np.isfinite(apply_path(f, load_curve("circle:radius=3"), offset=2.0).rotations).all()


def test_curve_files_with_too_many_points_are_refused_before_parsing(tmp_path):
    # 3 million CSV rows took 1.4 GB and 10 s to parse before the point limit was checked
    import pytest
    from motiongraph.curves import CurveError, load_curve
    from motiongraph.path import MAX_CURVE_POINTS
    f = tmp_path / "long.csv"
    f.write_text("x,z\n" + "0.1,0.2\n" * (MAX_CURVE_POINTS + 10))
    with pytest.raises(CurveError, match="at most 1,000,000"):
        load_curve(f)
    g = tmp_path / "long.json"
    g.write_text('{"points": [' + ",".join(["[0.1,0.2]"] * (MAX_CURVE_POINTS + 10)) + "]}")
    with pytest.raises(CurveError, match="at most 1,000,000"):
        load_curve(g)


def test_frame_heading_turns_smoothly_through_stretches_where_the_path_stalls():
    """The dance clip's fitted path stalls (|dP/du| under the hold speed) and its tangent
    swings round meanwhile: holding it and letting go turned the frame at 760 degrees a
    second, and a circle edit swung the arms to 1.45x the capture's largest acceleration. The
    smoothed heading keeps the edit at the capture's, and the identity edit exact."""
    from motiongraph import metrics
    from motiongraph.curves import load_curve
    from motiongraph.edit import apply_path, factor, smooth_heading
    m = load("dataset-1_dance-short_normal_001")
    f = factor(m)
    assert np.degrees(np.abs(np.diff(f.frame_heading))).max() * m.fps < 400
    edited = apply_path(f, load_curve("circle:radius=3"))
    assert metrics.pops(edited).max < 1.1 * metrics.pops(m).max
    assert np.abs(apply_path(f, f.path).positions - m.positions).max() < 1e-9
    # a stalling stretch at 120 fps (a smoothing time of 0.15 s left 2.3x here)
    part = m[1300:1550].resample(120.0)
    bent = apply_path(factor(part), load_curve("circle:radius=3"))
    assert metrics.pops(bent).max < 1.3 * metrics.pops(part).max
    # the smoother: confident samples kept (a slow turn passes), a gap without confidence
    # bridged smoothly between its sides
    t = np.linspace(0.0, 4.0, 121)
    h = 0.3 * t
    assert np.abs(smooth_heading(h, np.ones_like(t), 30.0) - h).max() < 1e-9
    c = np.ones_like(t)
    c[50:70] = 0.0
    noisy = h.copy()
    noisy[50:70] = np.random.default_rng(0).uniform(-3, 3, 20)
    s = smooth_heading(noisy, c, 30.0)
    assert np.abs(s - h).max() < 0.05 and np.abs(np.diff(s, 2)).max() < 0.01
    # the banded solve is the dense normal equations', however short
    rng = np.random.default_rng(2)
    for T in (3, 4, 7):
        hh, cc = rng.normal(size=T), rng.uniform(0.1, 1.0, T)
        D = np.diff(np.eye(T), 2, axis=0)
        want = np.linalg.solve(np.diag(cc) + (0.15 * 30.0) ** 4 * D.T @ D, cc * hh)
        assert np.allclose(smooth_heading(hh, cc, 30.0, seconds=0.15), want, atol=1e-10)
    from motiongraph.errors import MotionGraphError
    with pytest.raises(MotionGraphError, match="expected headings"):
        smooth_heading(np.zeros(5), np.ones(4), 30.0)
    with pytest.raises(MotionGraphError, match="finite"):
        smooth_heading(np.r_[0.0, np.nan, 0.0], np.ones(3), 30.0)


def test_paths_made_in_python_keep_to_the_coordinate_bound():
    """A path moved or scaled past 1000 km (1e300 overflowed the arc length with warnings
    and still edited) is refused, like a curve file that far out."""
    from motiongraph.path import Path
    p = load_curve("circle:radius=3")
    with pytest.raises(CurveError, match="within 1000 km"):
        p.with_control_points(p.control_points * 1e300)
    with pytest.raises(CurveError, match="within 1000 km"):
        p.transformed(translation=(2e6, 0.0))
    with pytest.raises(CurveError, match="within 1000 km"):
        Path(control_points=np.full((5, 2), 1e7), domain=(0.0, 1.0))
    assert p.transformed(translation=(9e5, 0.0)).length == pytest.approx(p.length, rel=1e-6)


def test_even_spacing_is_linspace_bit_for_bit():
    from motiongraph.path import _even
    rng = np.random.default_rng(0)
    for _ in range(500):
        u0 = float(rng.normal() * 10.0 ** rng.integers(-3, 4))
        u1 = u0 + float(rng.random() * 10.0 ** rng.integers(-3, 4)) + 1e-9
        n = int(rng.integers(2, 3000))
        assert np.array_equal(_even(u0, u1, n), np.linspace(u0, u1, n))


def test_paths_run_on_straight_past_their_ends_along_their_end_tangents():
    """Past either end a path continues along its spline's end derivative (taken from the
    control polygon's end legs, without evaluating the spline), and the arc length and its
    inverse continue linearly at the end speeds."""
    rng = np.random.default_rng(3)
    for n in (4, 5, 13, 40):
        p = Path(control_points=np.cumsum(rng.normal(size=(n, 2)), axis=0), domain=(0.3, 7.1))
        d = p.spline(np.array([0.3, 7.1]), 1)
        np.testing.assert_allclose(p.derivative(np.array([0.3, 7.1])), d, atol=1e-12)
        past = p.point(np.array([0.3 - 0.5, 7.1 + 0.25]))
        np.testing.assert_allclose(past, [p.point(np.array([0.3]))[0] - 0.5 * d[0],
                                          p.point(np.array([7.1]))[0] + 0.25 * d[1]], atol=1e-12)
        s = np.array([-0.4, p.length + 0.3])
        np.testing.assert_allclose(p.param_at_length(s), [0.3 - 0.4 / np.hypot(*d[0]), 7.1 + 0.3 / np.hypot(*d[1])],
                                   atol=1e-9)


def test_arc_length_tables_from_the_kept_basis_match_the_spline():
    """Paths of the same knots share one basis for their arc-length tables (up to
    TABLE_BASIS_MAX control points; longer ones evaluate the spline): either way the table
    is the spline's own chord lengths, and paths of other knots get their own basis."""
    from motiongraph.path import TABLE_BASIS_MAX
    rng = np.random.default_rng(5)
    for n in (4, 13, TABLE_BASIS_MAX, TABLE_BASIS_MAX + 9):
        for domain in ((0.0, 9.3), (1.5, 4.0)):
            p = Path(control_points=np.cumsum(rng.normal(size=(n, 2)), axis=0), domain=domain)
            uu, s = p._table()
            d = np.diff(p.spline(uu), axis=0)
            np.testing.assert_allclose(s, np.r_[0.0, np.cumsum(np.hypot(d[:, 0], d[:, 1]))], rtol=1e-12, atol=1e-12)
            assert uu[0] == domain[0] and uu[-1] == domain[1]
