"""Coarse-to-fine B-spline displacement maps (Lee and Shin 1999) and the solver step using them."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from motiongraph import metrics
from motiongraph.displacement import fit_displacement_map, fit_displacement_maps
from motiongraph.errors import MotionGraphError

from conftest import load


def _ankle_corrections(name: str, scale: float = 1.5):
    """A real clip's per-leg ankle corrections (T, 3) under a time stretch, as the solver
    eases them (before any map), with each leg's planted frames."""
    from motiongraph.constraints import detect_footplants, edit_targets, plant_anchors
    from motiongraph.edit import apply_path, edit_transform, factor
    from motiongraph.solve import leg_plans, rigid_foot_targets
    m = load(name)
    f = factor(m)
    path = f.path.transformed(scale=scale)
    fp = detect_footplants(m)
    tg = edit_targets(m, fp, edit_transform(f, path, timing="time"), anchors=plant_anchors(m, fp))
    edited = apply_path(f, path, timing="time")
    P = edited.positions
    tg = rigid_foot_targets(P, edited.skeleton.legs, fp.joints, tg)
    plan = leg_plans(P, edited.skeleton.legs, fp.joints, tg, int(round(0.25 * m.fps)))
    return [(lp.ankle_target - P[:, lp.leg.ankle], lp.active) for lp in plan]


def test_maps_fitted_together_are_each_fitted_alone_bit_for_bit():
    """Both legs' corrections of a real stretch, and a step that needs the finest level and
    its excess, fitted at once: each map, its levels and residual as fitted alone, though
    they stop at different levels."""
    (left, planted), (right, _) = _ankle_corrections("dataset-2_walk_normal_003")[:2]
    step = np.zeros((len(left), 2))
    step[60:] = 0.05
    values = [left, right, step]
    tols = [np.where(planted, 2e-4, 1e-3), 0.02, 1e-4]           # to the finest and beyond, 4 frames, beyond
    together = fit_displacement_maps(values, tolerances=tols, coarsest=16)
    alone = [fit_displacement_map(v, tolerance=t, coarsest=16) for v, t in zip(values, tols)]
    assert len({m.spacings for m in alone}) > 1          # they stop at different levels
    for a, b in zip(together, alone):
        assert a.spacings == b.spacings and a.residual == b.residual
        assert np.array_equal(a.values, b.values)
    with pytest.raises(MotionGraphError, match="one tolerance a map"):
        fit_displacement_maps(values, tolerances=tols[:1], coarsest=16)
    with pytest.raises(MotionGraphError, match="one length"):
        fit_displacement_maps([step, step[:50]], tolerances=[1e-3, 1e-3], coarsest=16)


def test_the_map_is_within_its_tolerance_on_every_frame_of_a_real_correction():
    for d, active in _ankle_corrections("dataset-2_walk_normal_003"):
        tol = np.where(active, 2e-4, 1e-3)
        fit = fit_displacement_map(d, tolerance=tol, coarsest=8)
        err = np.linalg.norm(fit.values - d, axis=1)
        assert np.all(err <= tol + 1e-12) and fit.residual <= 1e-3 + 1e-12
        assert fit.spacings[0] == 8 and list(fit.spacings) == sorted(fit.spacings, reverse=True)
        assert fit.values.shape == d.shape


def test_smooth_data_need_only_the_coarsest_level():
    t = np.arange(600.0)
    d = np.stack([0.1 * np.sin(t / 80.0), 0.05 * np.cos(t / 60.0)], axis=1)
    fit = fit_displacement_map(d, tolerance=1e-4, coarsest=16)
    assert fit.spacings == (16,)
    assert np.abs(fit.values - d).max() <= 1e-4


def test_jitter_under_the_tolerance_is_left_out_of_the_map():
    """The point of the map: a correction that fights the capture's frame-to-frame jitter
    (a fixed target minus a jittering ankle) becomes smooth, the jitter kept in the limb.
    An identity map would keep every wiggle."""
    rng = np.random.default_rng(0)
    t = np.arange(400.0)
    smooth = 0.08 * np.sin(t / 40.0)
    d = (smooth + rng.normal(0.0, 1e-4, t.shape))[:, None]
    fit = fit_displacement_map(d, tolerance=5e-4, coarsest=16)
    acc_data = np.abs(np.diff(d[:, 0], 2)).max()
    acc_map = np.abs(np.diff(fit.values[:, 0], 2)).max()
    assert acc_map < 0.1 * acc_data
    assert np.abs(fit.values[:, 0] - smooth).max() < 3e-4      # the map follows the signal, not the noise


def test_what_the_finest_knots_cannot_follow_is_met_by_its_excess():
    d = np.zeros((90, 3))
    d[45:, 0] = 0.1                                            # a step no spline follows within 1 mm
    fit = fit_displacement_map(d, tolerance=1e-3, coarsest=8)
    assert fit.spacings[-1] == 1 and fit.residual <= 1e-3 + 1e-12
    assert np.linalg.norm(fit.values - d, axis=1).max() <= 1e-3 + 1e-12


def test_a_short_or_zero_correction():
    assert fit_displacement_map(np.zeros((50, 3)), tolerance=1e-3, coarsest=8).spacings == ()
    short = np.arange(12.0).reshape(4, 3)
    assert np.array_equal(fit_displacement_map(short, tolerance=1e-3, coarsest=8).values, short)


@pytest.mark.parametrize("kwargs, words", [
    (dict(values=np.full((10, 3), np.nan), tolerance=1e-3, coarsest=4), "finite"),
    (dict(values=np.zeros((10, 3)), tolerance=0.0, coarsest=4), "tolerance"),
    (dict(values=np.zeros((10, 3)), tolerance=np.inf, coarsest=4), "tolerance"),
    (dict(values=np.zeros((10, 3)), tolerance=1e-3, coarsest=1), "coarsest"),
    (dict(values=np.zeros((10, 3)), tolerance=1e-3, coarsest=8, finest=1), "finest"),
    (dict(values=np.zeros((0, 3)), tolerance=1e-3, coarsest=4), "T >= 1"),
    (dict(values=np.zeros((10, 3)), tolerance=np.ones(4), coarsest=4), "tolerance"),
])
def test_bad_arguments_are_refused(kwargs, words):
    with pytest.raises(MotionGraphError, match=words):
        fit_displacement_map(**kwargs)


def _giant_x15(**options):
    from motiongraph.edit import factor
    from motiongraph.solve import ConstraintSolver, edit_with_constraints
    m = load("dataset-1_walk_giant_001")
    f = factor(m)
    options.setdefault("calm", None)        # the per-frame solve judged on its own, not locally refined
    res = edit_with_constraints(f, f.path.transformed(scale=1.5), timing="time", solver=ConstraintSolver(**options))
    return metrics.pops(res.motion).max / metrics.pops(m).max, res


def test_the_solver_fits_its_displacement_maps_and_the_knee_is_calmer_for_it(monkeypatch):
    """A giant walk at 30 fps lengthened by half in time: with the legs' corrections fitted
    as B-spline maps its largest acceleration is 1.44x the capture's, plants within a
    millimetre; with the corrections as eased, frame by frame, 1.52x (measured)."""
    import motiongraph.solve as solve_mod
    ratio, res = _giant_x15()
    assert ratio < 1.47 and res.max_error < 0.001
    plain, unfitted = _giant_x15(map_tolerance=None)
    assert plain > 1.5
    # the plants held as before (0.015 against 0.011 cm)
    assert metrics.footplant_drift(res.motion).mean < metrics.footplant_drift(unfitted.motion).mean + 0.01
    monkeypatch.setattr(solve_mod, "fit_plans", lambda plan, *a, **k: plan)     # the step a no-op
    assert _giant_x15()[0] > 1.5


def test_map_tolerance_is_validated():
    with pytest.raises(MotionGraphError, match="map_tolerance"):
        _giant_x15(map_tolerance=0.0)
    with pytest.raises(MotionGraphError, match="map_tolerance"):
        _giant_x15(map_tolerance=float("nan"))


def test_the_foot_s_turn_is_fitted_as_a_map_too(monkeypatch):
    """A left turn at 120 fps lengthened by a fifth in time: with the foot's turn (the
    rotation that lays a flat foot on its heel and toe targets) fitted as a B-spline map as
    well, the largest acceleration is 0.90x the capture's; with the turn as eased, 0.97x
    (measured). The plants are held alike."""
    import motiongraph as mg
    import motiongraph.solve as solve_mod
    from motiongraph.edit import factor
    from motiongraph.resources import shipped_clip
    m = mg.read_bvh(shipped_clip("dataset-2_walk-turn-left_normal_001")).resample(120)
    f = factor(m)
    cap = metrics.pops(m).max

    def edit():
        return solve_mod.edit_with_constraints(f, f.path.transformed(scale=1.2), timing="time")
    fitted = edit()
    monkeypatch.setitem(solve_mod.fit_plans.__kwdefaults__, "turn_tolerance", None)
    eased = edit()
    assert metrics.pops(fitted.motion).max < 0.92 * cap < metrics.pops(eased.motion).max - 0.03 * cap
    assert fitted.max_error < 0.002
    assert abs(metrics.footplant_drift(fitted.motion).mean - metrics.footplant_drift(eased.motion).mean) < 0.01


@settings(max_examples=60, deadline=None)
@given(T=st.integers(min_value=1, max_value=300), D=st.integers(min_value=1, max_value=4),
       scale=st.floats(min_value=1e-6, max_value=10.0), tol=st.floats(min_value=1e-7, max_value=1.0),
       coarsest=st.integers(min_value=2, max_value=400), seed=st.integers(min_value=0, max_value=2**16))
def test_any_data_are_met_within_tolerance(T, D, scale, tol, coarsest, seed):
    """Whatever the data (noise, steps, any length and spacing), the map is finite, has the
    data's shape and is within tolerance on every frame."""
    rng = np.random.default_rng(seed)
    d = scale * np.cumsum(rng.normal(size=(T, D)), axis=0) * (rng.random((T, 1)) < 0.7)
    fit = fit_displacement_map(d, tolerance=tol, coarsest=coarsest)
    assert fit.values.shape == d.shape and np.all(np.isfinite(fit.values))
    slack = 1e-12 * max(1.0, float(np.abs(d).max()))            # rounding at the data's magnitude
    assert np.linalg.norm(fit.values - d, axis=1).max() <= tol + slack and fit.residual <= tol + slack
