"""The plan judged on its own (before any path edit): plan measures, the gait family, the
steering planner, endings, and the solver's floor guard, on the shipped real clips."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from motiongraph import bvh, metrics
from motiongraph.constraints import detect_footplants, plant_targets
from motiongraph.curves import load_curve
from motiongraph.edit import apply_path, factor
from motiongraph.graph import align_point_clouds
from motiongraph.library import LibraryBuilder
from motiongraph.path import trim_to_length
from motiongraph.resources import shipped_clip
from motiongraph.solve import ConstraintSolver
from motiongraph.steer import Planner, RandomPlanner
from motiongraph.synth import synthesize


@pytest.fixture(scope="module")
def library():
    return LibraryBuilder().build()


@pytest.fixture(scope="module")
def family(library):
    return library.family()


def smooth_limit(q):
    return max(4.0, 0.35 * q.target_turning_deg_per_m)


# -- plan measures ------------------------------------------------------------------------
def test_plan_measures_tell_a_follower_from_a_straight_walk():
    walk = bvh.read(shipped_clip("dataset-2_walk_normal_001"))
    circle = load_curve("arc:radius=4,angle=120")
    follower = apply_path(factor(walk), circle)          # the captured walk bent onto the arc
    n = trim_to_length(follower, circle.length)
    good = metrics.plan_quality(follower[:n], circle)
    straight = apply_path(factor(walk), load_curve(f"line:length={circle.length:.3f}"))
    bad = metrics.plan_quality(straight[:n], circle)
    assert good.turn_agreement >= 0.9 and good.bend_deg_per_m < 3.0 and good.shape_mean < 0.05, good
    # a straight walk leaves all of the target's turning to the path edit
    assert bad.bend_deg_per_m > 0.8 * bad.target_turning_deg_per_m, bad
    assert bad.shape_mean > 5 * good.shape_mean and bad.deviation_mean > 1.0, bad
    assert good.target_turning_deg_per_m == pytest.approx(np.degrees(1 / 4), rel=0.15)


def test_turning_per_metre_of_a_circle():
    s = np.linspace(0, 2 * np.pi * 5, 2000)
    pts = np.stack([5 - 5 * np.cos(s / 5), 5 * np.sin(s / 5)], axis=-1)
    k = metrics.turning_per_metre(pts, s[1] - s[0])
    assert np.allclose(k[50:-50], 1 / 5, rtol=1e-3)


# -- the gait family ------------------------------------------------------------------------
def test_family_turns_both_ways_and_plays_captured_cycles_back(library, family):
    assert family.num_cycles >= 20
    rates = np.degrees(np.r_[family.half_rate(0), family.half_rate(1)])
    assert rates.min() < -40 and rates.max() > 40
    # the longest chain of captured successors, played step by step, is its take
    chains = []
    for c in range(family.num_cycles):
        if c in set(family.successor):
            continue
        ch = [c]
        while family.successor[ch[-1]] >= 0:
            ch.append(int(family.successor[ch[-1]]))
        chains.append(ch)
    ch = max(chains, key=len)
    assert len(ch) >= 4
    r = family.render(np.array([[c, c] for c in ch for _ in (0, 1)]), np.ones((2 * len(ch), 2)) * [1.0, 0.0])
    src = library.clips[family.clip[ch[0]]].motion
    a, n = family.start[ch[0]], r.motion.num_frames - 1
    sk = src.skeleton
    S = src.positions[a:a + n, sk.root:]
    P = r.motion.positions[:n, sk.root:]
    th, x0, z0 = align_point_clouds(S[:3].reshape(-1, 3), P[:3].reshape(-1, 3))
    c, s = np.cos(th), np.sin(th)
    P = np.stack([c * P[..., 0] + s * P[..., 2] + x0, P[..., 1], -s * P[..., 0] + c * P[..., 2] + z0], axis=-1)
    assert np.abs(P - S).max() < 0.02            # within 2 cm over the whole chain
    assert np.array_equal(r.contacts[:n], library.clips[family.clip[ch[0]]].footplants.contacts[a:a + n])


def test_a_family_whose_cycles_miss_an_event_builds_without_warnings(library):
    """No regular cycle of the elderly takes gives its heel lift-offs in order (two of the
    five contact events); their median over the cycles was taken anyway, and numpy's
    "All-NaN slice" warning reached the user's terminal on `synth --style elderly`. Such an
    event keeps its even phase."""
    import warnings

    from motiongraph.gait import family_from_clips
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fam = family_from_clips(library.clips, style="elderly")
    assert fam.num_cycles >= 1


def test_render_refuses_bad_slots(family):
    from motiongraph.errors import MotionGraphError
    with pytest.raises(MotionGraphError, match="cycle indices"):
        family.render(np.array([[family.num_cycles, 0]]), np.array([[1.0, 0.0]]))
    with pytest.raises(MotionGraphError, match="sum to 1"):
        family.render(np.array([[0, 1]]), np.array([[0.7, 0.7]]))


def test_render_blends_a_block_of_frames_at_a_time_to_the_same_bits(family, monkeypatch):
    from motiongraph import gait
    p = Planner().plan(family, load_curve("circle:radius=4"))
    whole = family.render(p.cycles, p.weights, start=p.start, heading=p.heading)
    monkeypatch.setattr(gait, "RENDER_ROWS", 7)
    blocks = family.render(p.cycles, p.weights, start=p.start, heading=p.heading)
    assert whole.motion.num_frames > 7 * 20
    assert np.array_equal(blocks.motion.rotations, whole.motion.rotations)
    assert np.array_equal(blocks.motion.root_translation, whole.motion.root_translation)


# -- the planner, judged on the raw walk ---------------------------------------------------
def raw_walk(family, curve, planner):
    p = planner.plan(family, curve)
    r = family.render(p.cycles, p.weights, start=p.start, heading=p.heading)
    return r.motion[:trim_to_length(r.motion, curve.length)]


STEER_CURVES = ["circle:radius=4", "sine:length=30,amplitude=2,wavelength=12"]


@pytest.mark.parametrize("spec", STEER_CURVES)
def test_planned_walk_steers_on_smooth_curves(family, spec):
    curve = load_curve(spec)
    q = metrics.plan_quality(raw_walk(family, curve, Planner()), curve)
    assert q.turn_agreement >= 0.9, q
    assert q.bend_deg_per_m <= smooth_limit(q), q
    assert q.shape_mean <= 0.15, q
    # and it follows the curve itself, not only its shape
    assert q.deviation_mean <= 0.5, q


def test_planned_walk_on_a_zigzag(family):
    curve = load_curve("zigzag:length=30,amplitude=1.5,wavelength=12")
    q = metrics.plan_quality(raw_walk(family, curve, Planner()), curve)
    assert q.turn_agreement >= 0.9, q
    # corners: even a perfect follower cannot turn on the spot, so the bound is 0.5 x
    assert q.bend_deg_per_m <= 0.5 * q.target_turning_deg_per_m, q
    assert q.shape_mean <= 0.15, q


@pytest.mark.parametrize("spec", STEER_CURVES)
def test_random_rates_fail_the_steering_bounds(family, spec):
    curve = load_curve(spec)
    q = metrics.plan_quality(raw_walk(family, curve, RandomPlanner()), curve)
    assert not (q.turn_agreement >= 0.9 and q.bend_deg_per_m <= smooth_limit(q) and q.shape_mean <= 0.15), q


def test_advance_integrates_each_slot_as_the_render_plays_it(family):
    # the planner integrates the walk a window of slots at a time; a frame that falls on a
    # slot's start by rounding plays one slot in the render and the other in the window, and
    # moved differently in each (its whole path from its own slot's cycles): the planner's
    # idea of the walk drifted from the walk (a 300 m wander ended 6.6 m from where the plan
    # thought it was)
    p = Planner().plan(family, load_curve("wander:length=60,seed=1"))
    r = family.render(p.cycles, p.weights, start=p.start, heading=p.heading)
    ground = r.motion.positions[:, r.motion.skeleton.root][:, [0, 2]]
    state, starts, worst = (0, *p.start, p.heading), [0.0], 0.0
    for n in range(len(p.cycles)):
        starts.append(starts[-1] + float(family.slot_durations(p.cycles[n:n + 1], p.weights[n:n + 1],
                                                               first=n % 2)[0]))
    for done in range(len(p.cycles) - 1):
        lo = max(0, done - 1)
        state = family.advance(p.cycles[lo:done + 2], p.weights[lo:done + 2], done - lo, state, first=lo,
                               t0=starts[lo])
        worst = max(worst, float(np.hypot(*(np.array(state[1:3]) - ground[state[0] - 1]))))
    assert worst < 1e-9


def test_planner_keeps_the_walks_arc_length_over_200_m(family):
    # the target is compared with the walk at equal arc length; each slot of the render walks
    # its own step, start to end, as the planner's tables have it (a frame whose interval
    # began in the previous slot took its whole step from its own cycle's margin: the walk's
    # length ran 0.8 mm a step, 0.3 m in 200 m, behind the planner's, a lag every later step
    # paid for and no choice could mend)
    from motiongraph.path import fit_path
    p = Planner().plan(family, load_curve("line:length=200"))
    r = family.render(p.cycles, p.weights, start=p.start, heading=p.heading)
    assert abs(p.length - fit_path(r.motion).path.length) <= 0.1


def test_children_over_the_bound_are_not_scored_and_the_plan_is_the_same(family, monkeypatch):
    # the search drops children whose cheap terms (rate change, switch) already pass the
    # bound before scoring their positions: the same plan, fewer rows scored
    class ScoresAll(Planner):
        def _children(self, seq, state, prev, cost, h, other, bound=np.inf):
            return super()._children(seq, state, prev, cost, h, other)

    scored = {}

    def counting(name, score):
        def wrapped(self, seq, *a):
            scored[name] = scored.get(name, 0) + len(seq)
            return score(self, seq, *a)
        return wrapped

    score = Planner._score
    for spec in ("wander:length=40,seed=2", "zigzag:length=20,amplitude=2,wavelength=10"):
        curve = load_curve(spec)
        monkeypatch.setattr(Planner, "_score", counting("pruned", score))
        a = Planner().plan(family, curve)
        monkeypatch.setattr(Planner, "_score", counting("all", score))
        b = ScoresAll().plan(family, curve)
        assert np.array_equal(a.cycles, b.cycles) and np.array_equal(a.weights, b.weights) and a.error == b.error
    assert scored["pruned"] < 0.8 * scored["all"], scored


def test_planned_walk_stays_on_a_long_curve(family):
    # hundreds of metres: the walk as planned (no path edit) ends where the curve ends
    curve = load_curve("wander:length=300,seed=11")
    q = metrics.plan_quality(raw_walk(family, curve, Planner()), curve)
    assert q.end_gap <= 0.3 and q.deviation_mean <= 0.2, q


def test_planner_is_deterministic_and_seeded(family):
    curve = load_curve("wander:length=40,seed=3")
    a, b = Planner().plan(family, curve, seed=1), Planner().plan(family, curve, seed=1)
    assert np.array_equal(a.cycles, b.cycles) and np.array_equal(a.weights, b.weights)


def test_planner_parameters_are_validated_when_it_is_made():
    from motiongraph.errors import MotionGraphError
    from motiongraph.steer import RandomPlanner
    for bad, words in (({"horizon": 0}, "Planner: horizon must be a whole number >= 1, got 0"),
                       ({"samples": 2.0}, "samples must be a whole number"), ({"beam": True}, "beam must be"),
                       ({"width": -3}, "width must be"), ({"heading_weight": float("nan")}, "heading_weight must be"),
                       ({"switch_penalty": -1.0}, "switch_penalty must be a finite number >= 0"),
                       ({"overrun": -0.5}, "overrun must be None or metres >= 0"),
                       ({"rates_deg": ()}, "rates_deg must be turning rates"),
                       ({"rates_deg": ("fast",)}, "rates_deg must be"), ({"rates_deg": (float("inf"),)}, "rates_deg")):
        with pytest.raises(MotionGraphError, match=words):
            Planner(**bad)
    with pytest.raises(MotionGraphError, match="RandomPlanner: horizon"):
        RandomPlanner(horizon=0)


# -- synthesis reports and endings -----------------------------------------------------------
def test_walk_ends_where_a_figure_eight_ends(library):
    curve = load_curve("figure8:radius=3")
    motion, report = synthesize(library, curve)
    assert report["end_gap_m"] <= 0.3
    assert metrics.end_gap(motion, curve) == pytest.approx(report["end_gap_m"], abs=1e-3)
    assert report["path_deviation_m"]["coverage"] >= 0.98
    plan = report["plan"]
    for key in ("deviation_m", "shape_deviation_m", "bend_deg_per_m", "turn_agreement", "end_gap_m",
                "pieces", "seconds", "transition_blend_frame_share"):
        assert key in plan
    assert plan["planner"] == "gait" and plan["turn_agreement"] >= 0.9


def test_raw_walk_starts_on_the_curve_and_is_not_path_edited(library):
    curve = load_curve("arc:radius=5,angle=-120")
    raw, rep = synthesize(library, curve, raw=True)
    edited, _ = synthesize(library, curve)
    g = raw.positions[:, raw.skeleton.root][:, [0, 2]]
    assert np.linalg.norm(g[0] - curve.point(np.array([curve.domain[0]]))[0]) < 0.2
    d = g[15] - g[0]
    h0 = curve.heading(np.array([curve.domain[0]]))[0]
    assert abs(np.angle(np.exp(1j * (np.arctan2(d[0], d[1]) - h0)))) < np.radians(15)
    assert rep["raw"] is True and raw.num_frames == edited.num_frames
    assert not np.allclose(raw.root_translation, edited.root_translation, atol=0.01)
    assert rep["footplant_drift_cm"]["mean"] <= 1.0      # seams cleaned even without the edit


def test_graph_planner_still_available(library):
    motion, report = synthesize(library, load_curve("sine:length=15,amplitude=1,wavelength=8"), planner="graph")
    assert report["planner"] == "graph" and report["pieces"] >= 1
    assert report["path_deviation_m"]["mean"] < 0.05


# -- the solver's floor guard ------------------------------------------------------------------
def test_cleanup_never_lowers_a_swinging_foot():
    walk = bvh.read(shipped_clip("dataset-2_walk_normal_002"))
    fp = detect_footplants(walk)
    targets = plant_targets(walk, fp) + np.array([0.0, -0.02, 0.0])   # plants 2 cm lower
    legs = walk.skeleton.legs
    from scipy.ndimage import distance_transform_edt
    # the swing, 0.1 s clear of the leg's plants (next to a plant the foot must still leave it)
    free = {leg: distance_transform_edt(~fp.contacts[:, fp.columns(leg)].any(axis=1)) >= 0.1 * walk.fps
            for leg in ("left", "right")}

    def worst_drop(motion):
        worst = 0.0
        for leg in ("left", "right"):
            for role in ("ankle", "toe"):
                j = getattr(legs[leg], role)
                col = [c for c in fp.columns(leg) if fp.roles[c] == role][0]
                level = np.nanmin(targets[:, col, 1])
                want = np.minimum(walk.positions[:, j, 1], level + 0.03)
                worst = max(worst, float(np.max((want - motion.positions[:, j, 1])[free[leg]])))
        return worst

    guarded = ConstraintSolver().solve(walk, joints=fp.joints, targets=targets)
    bare = ConstraintSolver(clearance=None).solve(walk, joints=fp.joints, targets=targets)
    assert worst_drop(guarded.motion) < 0.004
    assert worst_drop(bare.motion) > 0.01                    # without the guard the feet scuff
    assert guarded.max_error < 0.01 and metrics.pops(guarded.motion).max < 100


# -- command line -------------------------------------------------------------------------------
def test_cli_synth_raw_and_planner(tmp_path):
    out, rep = tmp_path / "raw.bvh", tmp_path / "raw.json"
    r = subprocess.run([sys.executable, "-m", "motiongraph", "synth", "--path", "circle:radius=4", "--raw",
                        "--out", str(out), "--report", str(rep)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "as planned" in r.stdout and "turns with the curve" in r.stdout
    report = json.loads(rep.read_text())
    assert report["raw"] is True and report["plan"]["turn_agreement"] >= 0.9
    r = subprocess.run([sys.executable, "-m", "motiongraph", "synth", "--path", "circle:radius=4", "--planner",
                        "nope", "--out", str(tmp_path / "x.bvh")], capture_output=True, text=True)
    assert r.returncode == 2 and not (tmp_path / "x.bvh").exists()


def test_planner_reports_progress(family):
    curve = load_curve("wander:length=80,seed=5")
    seen = []
    Planner().plan(family, curve, progress=lambda done, total: seen.append((done, total)))
    assert len(seen) >= 2 and all(t == pytest.approx(curve.length) for _, t in seen)
    assert [d for d, _ in seen] == sorted(d for d, _ in seen) and seen[-1][0] > 0.5 * curve.length


@pytest.mark.parametrize("width", [1, 8, 32])
def test_a_narrow_search_width_still_plans(family, width):
    # with few partial walks kept a level, the width can cut every prefix of the walk that
    # set the bound; the search then falls back to that walk (it stopped with an empty
    # argmin before, at every one of these widths)
    for spec in ("circle:radius=3", "zigzag:length=30,amplitude=2,wavelength=10"):
        curve = load_curve(spec)
        p = Planner(width=width).plan(family, curve)
        assert p.length >= curve.length
        wide = Planner().plan(family, curve)
        assert np.isfinite(p.error) and p.error >= 0 and np.isfinite(wide.error)
