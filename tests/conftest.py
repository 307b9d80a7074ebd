"""Shared fixtures: real clips from the shipped library (never ../shared)."""
from __future__ import annotations

import os
import tempfile
from functools import lru_cache

import pytest

import motiongraph as mg
from motiongraph.resources import shipped_clip, shipped_library_dir, shipped_manifest


# the suite (and the command lines it runs) caches built libraries in a folder of its own,
# never in the user's cache
os.environ["MOTIONGRAPH_CACHE"] = tempfile.mkdtemp(prefix="motiongraph-test-cache-")


@lru_cache(maxsize=None)
def load(name: str) -> mg.Motion:
    return mg.read_bvh(shipped_clip(name))


def all_clip_paths():
    root = shipped_library_dir()
    return [root / c["file"] for c in shipped_manifest()["clips"]]


@pytest.fixture(scope="session")
def walk() -> mg.Motion:
    """A steady straight Bandai walk, 30 fps."""
    return load("dataset-2_walk_normal_003")


@pytest.fixture(scope="session")
def cmu_walk() -> mg.Motion:
    """A steady straight CMU walk, 120 fps."""
    return load("12_01")
