"""Fuzzing the command line with hostile BVH files and curves (a bounded CI sample; a long
campaign is ``python scripts/fuzz.py``). Every case must keep the contract: exit 0 with
finite, bounded output, or exit 2 with one line and no output file."""
from __future__ import annotations

import random

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fuzzing import MUTATIONS, SEED_CLIPS, Outcome, bvh_case, curve_case, random_curve_json, random_spec, seed_bytes

SEEDS = {name: seed_bytes(name) for name in SEED_CLIPS}
FAST = settings(max_examples=90, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


@FAST
@given(clip=st.sampled_from(SEED_CLIPS), mutation=st.sampled_from(sorted(MUTATIONS)),
       command=st.sampled_from(["info", "convert", "info", "convert", "edit"]), seed=st.integers(0, 2 ** 32 - 1))
def test_mutated_bvh_keeps_the_contract(tmp_path_factory, clip, mutation, command, seed):
    data = MUTATIONS[mutation](SEEDS[clip], random.Random(seed))
    outcome, detail = bvh_case(data, command, tmp_path_factory.mktemp("bvh"))
    assert outcome != Outcome.DEFECT, (mutation, command, seed, detail)


@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(seed=st.integers(0, 2 ** 32 - 1), as_spec=st.booleans())
def test_hostile_curves_keep_the_contract(tmp_path_factory, seed, as_spec):
    rng = random.Random(seed)
    curve = random_spec(rng) if as_spec else random_curve_json(rng)
    outcome, detail = curve_case(curve, tmp_path_factory.mktemp("curve"))
    assert outcome != Outcome.DEFECT, (curve if as_spec else "json", seed, detail)


@pytest.mark.parametrize("curve", ["circle:radius=1e9", "wander:length=1e7", "line:length=25000",
                                   "arc:radius=5,angle=1e9", "figure8:radius=nan"])
def test_hostile_synth_curves_are_refused(tmp_path, curve):
    outcome, detail = curve_case(curve, tmp_path, command="synth")
    assert outcome == Outcome.REFUSED, detail


def test_unmutated_seeds_are_accepted(tmp_path):
    for name, data in SEEDS.items():
        for command in ("info", "convert", "edit"):
            outcome, detail = bvh_case(data, command, tmp_path)
            assert outcome == Outcome.ACCEPTED, (name, command, detail)
