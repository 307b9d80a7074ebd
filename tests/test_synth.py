"""Synthesis along target curves on the real shipped library, and the CLI around it."""
from __future__ import annotations

import hashlib
import json
import subprocess
import sys

import numpy as np
import pytest

from motiongraph import bvh, metrics
from motiongraph.curves import load_curve
from motiongraph.errors import MotionGraphError
from motiongraph.library import LibraryBuilder
from motiongraph.memo import memo
from motiongraph.synth import synthesize


@pytest.fixture(scope="module")
def library():
    return LibraryBuilder().build()


@pytest.mark.parametrize("spec", ["circle:radius=4", "sine:length=25,amplitude=2,wavelength=12",
                                  "figure8:radius=5", "wander:length=80,seed=2", "spiral:r0=4,r1=7,turns=1"])
def test_synthesis_follows_and_stays_clean(library, spec):
    curve = load_curve(spec)
    motion, report = synthesize(library, curve, seed=0)
    f = metrics.path_following(motion, curve)
    assert f.mean <= 0.05 and f.p95 <= 0.15, f
    assert f.coverage >= 0.98 and f.fallback < 0.05
    d = metrics.footplant_drift(motion)
    assert d.mean <= 1.0 and d.p95 <= 2.5, d
    assert metrics.pops(motion).max <= 100.0
    assert report["frames"] == motion.num_frames
    assert report["path_deviation_m"]["mean"] == pytest.approx(f.mean, abs=1e-4)
    # the edit's reach: a walk planned to follow the curve needs no deep crouch or stretch
    reach = report["reach"]
    assert 0.0 <= reach["pelvis_drop_max_m"] < 0.1 and reach["deep_crouch_frames"] == 0
    assert reach["stretch_max"] == 0.0 and reach["out_of_reach_frames"] == 0


def test_library_clips_keep_contacts_only_as_their_saved_arrays_do(library):
    """A built library's clips carry no sliding contacts (the saved arrays hold contacts
    only, so a loaded library must plan and clean up with the same plants); detected on the
    same motions, some clips do have slides, so the check is not empty."""
    from motiongraph.constraints import detect_footplants
    assert not any(c.footplants.sliding.any() for c in library.clips)
    assert any(detect_footplants(c.motion).sliding.any() for c in library.clips[:40])


def test_synthesis_is_deterministic(library):
    curve = load_curve("sine:length=20,amplitude=1.5,wavelength=10")
    a = bvh.dumps(synthesize(library, curve, seed=5)[0])
    b = bvh.dumps(synthesize(library, curve, seed=5)[0])
    assert hashlib.sha256(a.encode()).digest() == hashlib.sha256(b.encode()).digest()


def test_impossible_curves_still_get_a_walk(library):
    # corners far sharper than any turn in the library, and a loop tighter than a step
    zigzag = load_curve("circle:radius=0.3")
    motion, report = synthesize(library, zigzag)
    assert motion.num_frames > 0 and np.all(np.isfinite(motion.positions))
    assert "path_deviation_m" in report


@pytest.mark.parametrize("spec", ["circle:radius=0.5", "zigzag:length=12,amplitude=3,wavelength=2"])
def test_a_curve_tighter_than_the_walks_turn_is_warned_about(library, spec):
    """The planner's own measure decides: where the walk as planned departs from the curve's
    shape by more than PLAN_SHAPE_WARN (40-50 cm on a half-metre circle or corners every
    metre, 1-7 cm on the curves the planner can follow), the report and the CLI say so."""
    from motiongraph.synth import PLAN_SHAPE_WARN
    _, report = synthesize(library, load_curve(spec))
    assert report["plan"]["shape_deviation_m"]["mean"] > PLAN_SHAPE_WARN
    assert any("departs from the curve's shape" in w for w in report["warnings"])
    _, fine = synthesize(library, load_curve("sine:length=25,amplitude=2,wavelength=12"))
    assert fine["plan"]["shape_deviation_m"]["mean"] < PLAN_SHAPE_WARN / 2 and fine["warnings"] == []


def test_warnings_blame_what_failed_and_count_frames_right():
    """The gait planner's plan departs from the curve's shape where the curve turns tighter
    than its walks can; the motion graph's has no turning range to blame, so its warning says
    its transitions found no closer walk. One frame is 'frame', not 'frames'."""
    from motiongraph.synth import plan_warnings
    report = {"plan": {"shape_deviation_m": {"mean": 0.3}, "target_turning_deg_per_m": 5.0, "planner": "graph"},
              "footplant_drift_cm": {"mean": 0.3},
              "reach": {"out_of_reach_frames": 1, "missed_max_m": 0.006, "deep_crouch_frames": 1, "pelvis_drop_max_m": 0.2}}
    graph = plan_warnings(report)
    assert "transitions offer no closer walk" in graph[0] and "tighter" not in graph[0]
    assert graph[1].startswith("1 frame's footplants") and graph[2].startswith("1 frame crouches")
    report["plan"]["planner"] = "gait"
    report["reach"].update(out_of_reach_frames=3, deep_crouch_frames=7)
    gait = plan_warnings(report)
    assert "turns tighter than the library's walks can" in gait[0]
    assert gait[1].startswith("3 frames' footplants") and gait[2].startswith("7 frames crouch")
    # and the solver's own reports (edit's stdout and warnings)
    from motiongraph.solve import Crouch, Reach, _span
    assert _span(np.array([5]), "need") == "frame 5 needs" and _span(np.array([5, 6]), "move") == "2 frames (5-6) move"
    assert Reach(np.array([40]), 0.25, 0.2, 0.01).describe().startswith("frame 40 needs the pelvis lowered")
    assert Crouch(np.array([3, 4, 9]), 0.1, 0.08).describe().startswith("3 frames (3-9) crouch:")


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "motiongraph", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd)


def test_cli_synth_and_library(tmp_path, library):
    libdir = tmp_path / "lib"
    r = run("library", "build", "--out", libdir)
    assert r.returncode == 0, r.stderr
    r = run("library", "info", libdir, "--json")
    info = json.loads(r.stdout)
    assert info["graph_clips"] == 20 and info["transitions"] > 0 and info["frames_kept"] > 1000
    # the further normal-style takes are gait-family material only
    assert info["family_clips"] >= 80 and info["clips"] == info["graph_clips"] + info["family_clips"]
    assert info["gait_family"]["cycles"] >= 300 and info["gait_family"]["turning_deg_per_m"][0] < -50
    out = tmp_path / "walk.bvh"
    rep = tmp_path / "walk.json"
    r = run("synth", "--path", "circle:radius=5", "--library", libdir, "--out", out, "--report", rep, "--units", "m")
    assert r.returncode == 0, r.stderr
    assert "warning" not in r.stderr
    m = bvh.read(out)
    assert m.units.name == "m" and m.num_frames > 100
    assert json.loads(rep.read_text())["frames"] == m.num_frames
    r = run("synth", "--path", "circle:radius=0.5", "--library", libdir, "--out", out, "--report", rep)
    assert r.returncode == 0 and "warning: the walk as planned departs from the curve's shape" in r.stderr
    assert json.loads(rep.read_text())["warnings"]


def test_cli_synth_refuses_bad_input(tmp_path):
    bad_json = tmp_path / "bad.json"
    bad_json.write_text('{"points": [[0, 0], [NaN, 2]]}')
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "library.json").write_text("{}")
    cases = [
        ("--path", bad_json, "--out", tmp_path / "a.bvh"),
        ("--path", "circle:radius=-2", "--out", tmp_path / "a.bvh"),
        ("--path", tmp_path / "missing.json", "--out", tmp_path / "a.bvh"),
        ("--path", "circle:radius=4", "--library", tmp_path / "nolib", "--out", tmp_path / "a.bvh"),
        ("--path", "circle:radius=4", "--library", broken, "--out", tmp_path / "a.bvh"),
        ("--path", "circle:radius=4", "--out", tmp_path / "no" / "such" / "dir.bvh"),
    ]
    for args in cases:
        r = run("synth", *args)
        assert r.returncode == 2, (args, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr, r.stderr
    assert not (tmp_path / "a.bvh").exists()


def test_demo_from_another_folder(tmp_path):
    r = run("demo", "--out", tmp_path / "demo", "--path", "sine:length=15,amplitude=1,wavelength=8", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "demo" / "demo.bvh").is_file() and (tmp_path / "demo" / "report.json").is_file()
    assert "path deviation" in r.stdout


def test_facing_conditions_are_reported(library):
    curve = load_curve("line:length=8")
    motion, report = synthesize(library, curve, start_facing=np.radians(20), end_facing=np.radians(-20))
    f = report["facing"]
    assert {"start_deg", "end_deg", "start_error_deg", "end_error_deg"} <= set(f)
    assert abs(f["start_error_deg"]) <= 180 and abs(f["end_error_deg"]) <= 180
    # the walk still follows and stays clean with the soft conditions
    assert report["path_deviation_m"]["mean"] < 0.05 and report["footplant_drift_cm"]["mean"] < 1.0


def test_a_style_of_its_own(library):
    # stylised takes form their own strongly connected components; choosing the style keeps them
    info = library.info()
    assert info["frames_kept_by_style"]["giant"] > 100
    motion, report = synthesize(library, load_curve("sine:length=15,amplitude=1,wavelength=8"), styles=["giant"])
    assert set(report["clips_used"]) == {"dataset-1_walk_giant_001"}
    assert report["cyclic_repeats"] >= 1
    assert report["path_deviation_m"]["mean"] < 0.05


def test_a_style_or_category_the_library_lacks_is_named_with_those_it_has(library):
    """`synth --style nosuch` said the motion graph was empty "for these categories"; a
    style or category no clip has is named, with the library's own, and a combination no
    walkable part of the graph holds says which."""
    curve = load_curve("line:length=5")
    with pytest.raises(MotionGraphError, match=r"style 'nosuch' in the library \(it has active, chimpira"):
        synthesize(library, curve, styles=["nosuch"])
    with pytest.raises(MotionGraphError, match=r"category 'run' in the library \(it has turn-left, turn-right, walk\)"):
        synthesize(library, curve, categories=["run"])
    with pytest.raises(MotionGraphError, match="categories turn-left and styles giant"):
        synthesize(library, curve, categories=["turn-left"], styles=["giant"])
    motion, report = synthesize(library, curve, styles="giant")          # one style as a string
    assert set(report["clips_used"]) == {"dataset-1_walk_giant_001"}


def test_the_public_calls_say_what_they_expected_and_what_they_got(library, walk):
    """A curve spec where a Path is wanted, a Motion where a factored motion is, the
    (library, how) pair of `library.cached()`: one MotionGraphError naming both (they were
    AttributeErrors from deep inside)."""
    from motiongraph.edit import apply_path, coverage, factor
    from motiongraph.planner import GraphPlanner
    from motiongraph.solve import edit_with_constraints
    from motiongraph.steer import Planner
    f = factor(walk)
    for call, words in ((lambda: apply_path(f, "circle:radius=3"), r"new_path: expected a motiongraph.path.Path, got str"
                                                                     r" \(motiongraph.curves.load_curve\('circle:radius=3'\)"),
                        (lambda: edit_with_constraints(f, np.zeros((4, 2))), "got ndarray"),
                        (lambda: coverage(walk, f.path), "expected a factored motion .* got Motion"),
                        (lambda: factor("walk.bvh"), "factor: expected a Motion .* got str"),
                        (lambda: synthesize(library, "circle:radius=4"), "curve: expected a motiongraph.path.Path, got str"),
                        (lambda: synthesize((library, "cached"), load_curve("line:length=3")), "library: .* got tuple"),
                        (lambda: metrics.path_following(walk, "line:length=3"), "target: expected .* got str"),
                        (lambda: metrics.footplant_drift(walk.positions), "motion: expected a Motion .* got ndarray"),
                        (lambda: bvh.write("walk", "never.bvh"), "motion: expected a Motion .* got str"),
                        (lambda: GraphPlanner().plan(library, "circle:radius=4"), "target: expected a motiongraph.path.Path, got str"),
                        (lambda: Planner().plan(library, load_curve("line:length=3")), "family: expected a GaitFamily"),
                        (lambda: walk.resample("30"), "fps: expected a number of frames a second, got str")):
        with pytest.raises(MotionGraphError, match=words):
            call()


def test_planners_are_objects_with_checked_parameters(library):
    from motiongraph.planner import GraphPlanner, RandomGraphPlanner
    from motiongraph.steer import Planner
    for bad, words in (({"horizon": 0.0}, "horizon must be a finite number > 0, got 0.0"),
                       ({"window": float("nan")}, "window must be a finite number > 0"),
                       ({"dwell": -0.1}, "dwell must be a finite number >= 0"),
                       ({"pull": 1.5}, "pull must be from 0 to 1, got 1.5"),
                       ({"transition_penalty": "0.5"}, "transition_penalty must be a finite number >= 0, got '0.5'"),
                       ({"facing_weight": True}, "facing_weight must be")):
        with pytest.raises(MotionGraphError, match=words):
            GraphPlanner(**bad)
    with pytest.raises(MotionGraphError, match="RandomGraphPlanner: horizon"):
        RandomGraphPlanner(horizon=-1.0)
    curve = load_curve("arc:radius=5,angle=90")
    with pytest.raises(MotionGraphError, match="planner: expected one of auto, gait, graph, a steer.Planner or a "
                                               "planner.GraphPlanner, got 'steer'"):
        synthesize(library, curve, planner="steer")
    for bad in (float("nan"), "90", True):
        with pytest.raises(MotionGraphError, match="end_facing: expected a heading in radians"):
            synthesize(library, curve, end_facing=bad)
    # a planner object is used with its own parameters: the gait planner's, and the graph's
    # with a shorter horizon, plan otherwise than their defaults
    a, ra = synthesize(library, curve, planner="graph", raw=True, clean=False)
    b, rb = synthesize(library, curve, planner=GraphPlanner(horizon=1.0), raw=True, clean=False)
    assert ra["planner"] == rb["planner"] == "graph" and not np.array_equal(a.positions[-1], b.positions[-1])
    c, rc = synthesize(library, curve, planner=GraphPlanner(), raw=True, clean=False)
    assert np.array_equal(a.positions, c.positions)
    _, rd = synthesize(library, curve, raw=True, clean=False)
    _, rg = synthesize(library, curve, planner=Planner(rates_deg=(0.0,)), raw=True, clean=False)   # cannot steer
    assert rd["planner"] == rg["planner"] == "gait"
    assert rg["plan"]["bend_deg_per_m"] > 2 * rd["plan"]["bend_deg_per_m"], (rg["plan"], rd["plan"])


def test_the_library_cache(tmp_path, monkeypatch):
    from motiongraph.library import cache_dir, cached
    monkeypatch.setenv("MOTIONGRAPH_CACHE", str(tmp_path / "cache"))
    assert cache_dir() == tmp_path / "cache"
    lib, how = cached()
    assert how == "built"
    again, how = cached()
    assert how == "cached" and again.key == lib.key and len(again.transitions) == len(lib.transitions)
    (folder,) = (tmp_path / "cache" / "libraries").iterdir()
    (folder / "arrays.npz").write_bytes(b"not a library")      # corrupted: rebuilt, and said so
    _, how = cached()
    assert how.startswith("rebuilt (the cached copy could not be read: ") and "arrays.npz" in how, how
    assert cached()[1] == "cached"
    # a cache that cannot be written still gives a library
    monkeypatch.setenv("MOTIONGRAPH_CACHE", str(tmp_path / "file"))
    (tmp_path / "file").write_text("in the way")
    lib2, how = cached()
    assert how.startswith("built, not cached") and lib2.key == lib.key
    # the command line
    monkeypatch.setenv("MOTIONGRAPH_CACHE", str(tmp_path / "cache"))
    r = run("cache", "info")
    assert r.returncode == 0 and "1 libraries" in r.stdout
    assert (tmp_path / "cache" / "hashes.json").is_file()      # the shipped clips' hashes by stat stamp
    r = run("cache", "clear")
    assert r.returncode == 0 and not any((tmp_path / "cache" / "libraries").glob("*"))
    assert not (tmp_path / "cache" / "hashes.json").exists()


def test_a_warm_cache_reads_no_clip_again_and_a_rewritten_clip_is_rebuilt(tmp_path, monkeypatch):
    import os
    import shutil
    from pathlib import Path
    import motiongraph.library as L
    from motiongraph.resources import shipped_clip
    monkeypatch.setenv("MOTIONGRAPH_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(L, "RACY_NS", 0)          # the copies were written just now
    clips = tmp_path / "clips"
    clips.mkdir()
    for n in ("dataset-2_walk_normal_001", "dataset-2_walk-turn-left_normal_001"):
        shutil.copy(shipped_clip(n), clips / f"{n}.bvh")
    read = []
    real = L.read_regular

    def counted(path, *a, **k):
        read.append(Path(path).name)
        return real(path, *a, **k)
    monkeypatch.setattr(L, "read_regular", counted)

    def hashed():
        got = sorted(n for n in read if n.endswith(".bvh"))
        read.clear()
        return got
    lib, how = L.cached([clips])
    assert how == "built"
    assert hashed() == sorted(p.name for p in clips.iterdir())    # each hashed once: the build's key from the index
    again, how = L.cached([clips])
    assert how == "cached" and again.key == lib.key
    assert hashed() == []                                           # the key came from the stat stamps
    saved, rebuilt = L.load_or_build(tmp_path / "lib", [clips])   # a library folder's key: the same index
    assert rebuilt and saved.key == lib.key and hashed() == []
    assert L.load_or_build(tmp_path / "lib", [clips])[1] is False and hashed() == []
    # the same size and modification time, other bytes: the change time gives it away
    f = clips / "dataset-2_walk_normal_001.bvh"
    st = f.stat()
    text = f.read_bytes()
    cut = text.index(b"Frame Time")
    at = text.index(b"1", cut + 40)
    f.write_bytes(text[:at] + b"2" + text[at + 1:])
    os.utime(f, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert f.stat().st_size == st.st_size and f.stat().st_mtime_ns == st.st_mtime_ns
    changed, how = L.cached([clips])
    assert how == "built" and changed.key != lib.key
    (tmp_path / "cache" / "hashes.json").write_text("{not json")      # unreadable: hashed afresh
    assert L.cached([clips])[1] == "cached"


def test_a_clip_changed_moments_before_it_is_hashed_is_hashed_again(tmp_path, monkeypatch):
    # git's "racy" case: a file rewritten within the stamps' resolution of its hashing could
    # change again unseen, so its hash is not kept; one changed long enough before is
    import shutil
    from pathlib import Path
    import motiongraph.library as L
    from motiongraph.resources import shipped_clip
    monkeypatch.setenv("MOTIONGRAPH_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(L, "RACY_NS", 60 * 10 ** 9)              # a minute: the copies are all fresh
    clips = tmp_path / "clips"
    clips.mkdir()
    shutil.copy(shipped_clip("dataset-2_walk_normal_001"), clips / "a.bvh")
    assert L.cached([clips])[1] == "built"
    read = []
    real = L.read_regular
    monkeypatch.setattr(L, "read_regular", lambda path, *a, **k: read.append(Path(path).name) or real(path, *a, **k))
    assert L.cached([clips])[1] == "cached" and "a.bvh" in read          # hashed again, not trusted
    monkeypatch.setattr(L, "RACY_NS", 0)
    L.cached([clips])                                                       # now old enough: recorded
    read.clear()
    assert L.cached([clips])[1] == "cached" and "a.bvh" not in read


def test_saved_arrays_are_read_as_views_of_the_checked_bytes():
    import io
    import zipfile
    from motiongraph.library import _npz_arrays
    arrays = {"a": np.arange(12.0).reshape(3, 4), "f": np.asfortranarray(np.arange(6, dtype=np.int32).reshape(2, 3)),
              "e": np.zeros((0, 3)), "s": np.array(2.5), "b": np.array([True, False])}
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    data = buf.getvalue()
    got = _npz_arrays(data, list(arrays))
    for k, v in arrays.items():
        assert got[k].dtype == v.dtype and np.array_equal(got[k], v), k
        assert not got[k].flags.writeable
    assert np.shares_memory(got["a"], np.frombuffer(data, np.uint8))      # no copy
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)                                      # compressed: read through numpy
    assert np.array_equal(_npz_arrays(buf.getvalue(), ["f"])["f"], arrays["f"])
    with pytest.raises((ValueError, zipfile.BadZipFile)):
        _npz_arrays(data[:len(data) // 2], ["a"])
    with pytest.raises(KeyError):
        _npz_arrays(data, ["missing"])
    buf = io.BytesIO()
    np.savez(buf, o=np.array([{"x": 1}], dtype=object))
    with pytest.raises(ValueError, match="object array"):
        _npz_arrays(buf.getvalue(), ["o"])


def test_the_cached_gait_family_is_the_built_one(tmp_path, monkeypatch):
    import numpy as np
    from motiongraph.gait import WALKING_CATEGORIES
    from motiongraph.library import cached
    monkeypatch.setenv("MOTIONGRAPH_CACHE", str(tmp_path / "cache"))
    built, how = cached()
    assert how == "built"
    import motiongraph.gait as gait

    def no_rebuild(*a, **k):
        raise AssertionError("a warm cache must not rebuild the gait family")
    with monkeypatch.context() as mp:
        mp.setattr(gait, "family_from_clips", no_rebuild)
        warm, how = cached()
        assert how == "cached" and ("family", None, WALKING_CATEGORIES) in memo(warm)   # loaded
        b = warm.family()
    a = built.family()
    for name in ("rotations", "time", "step", "contacts", "successor"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    curve = load_curve("arc:radius=5,angle=90")
    assert bvh.dumps(synthesize(built, curve)[0]) == bvh.dumps(synthesize(warm, curve)[0])
    (folder,) = (tmp_path / "cache" / "libraries").iterdir()
    (folder / "family.npz").write_bytes(b"broken")
    again, how = cached()                      # a corrupted family is made and saved again
    assert how == "cached" and np.array_equal(again.family().rotations, a.rotations)
    from motiongraph.library import load, load_family
    assert load_family(load(folder), folder)   # the saved copy is whole again


def test_a_walk_of_many_short_pieces_still_reaches_the_end_of_the_curve(tmp_path):
    # three walks cut to 2 s each: the graph planner's walk is 40 blended pieces, and its
    # own length (along the root's track) runs ahead of the path the edit fits to it.
    # Stopped at the curve's length, the result ended a metre short (96-97% covered); the
    # walk is now planned past the end and trimmed by its fitted path
    import shutil
    from motiongraph.resources import shipped_clip
    rows = ["file,category,style,start,stop"]
    for n in ("dataset-1_walk_giant_001", "dataset-1_walk_chimpira_001", "dataset-2_walk_masculine_001"):
        shutil.copy(shipped_clip(n), tmp_path / f"{n}.bvh")
        rows.append(f"{n}.bvh,walk,normal,30,90")
    (tmp_path / "manifest.csv").write_text("\n".join(rows) + "\n")
    lib = LibraryBuilder().build([tmp_path])
    line = load_curve("line:length=30")
    m, r = synthesize(lib, line, planner="graph")
    assert r["end_gap_m"] < 0.1 and r["path_deviation_m"]["coverage"] > 0.99
    assert abs(metrics.end_gap(m, line) - r["end_gap_m"]) < 1e-3
    from motiongraph.planner import GraphPlanner
    short, rs = synthesize(lib, line, planner=GraphPlanner(overrun=0.0))     # stopped at the length
    assert rs["end_gap_m"] > 0.5
    with pytest.raises(MotionGraphError, match="overrun"):
        GraphPlanner(overrun=-1.0)


def test_a_jittered_hand_drawn_curve_is_covered_to_its_end(library, tmp_path):
    # a 119 m curve drawn with a shaky hand (30 cm jitter every 30 cm): the gait planner's
    # steps run ahead of the smooth path fitted to them; 1 m of overrun left it 1.4 m short
    rng = np.random.default_rng(5)
    pts = np.cumsum(rng.normal(size=(300, 2)) * 0.3 + [0.3, 0.0], axis=0)
    (tmp_path / "shaky.json").write_text(json.dumps({"points": pts.tolist()}))
    curve = load_curve(tmp_path / "shaky.json")
    m, r = synthesize(library, curve)
    assert r["planner"] == "gait" and r["end_gap_m"] < 0.3
    from motiongraph.steer import Planner
    _, old = synthesize(library, curve, planner=Planner(overrun=1.0))
    assert old["end_gap_m"] > 1.0


def test_plants_of_a_frame_or_two_where_pieces_meet_are_not_held(library, tmp_path):
    """Where a gait walk's blend passes to a cycle whose toe leaves a frame later, its
    contacts mark a lifting toe planted for a frame or two (14 such on a 300 m wander).
    Held, the toe was pulled 3.5 cm back at a 90-degree corner with the leg at full stretch,
    and a figure-eight's plants drifted 0.78 cm at p95; dropped as the detector drops them,
    3.3 mm and 0.05 cm."""
    corners = tmp_path / "corners.csv"
    corners.write_text("x,z\n0,0\n5,0\n5,5\n10,5\n10,0\n15,0\n15,5\n")
    _, report = synthesize(library, load_curve(str(corners)), seed=0, planner="gait")
    assert report["constraint_error_mm"] < 10.0, report["constraint_error_mm"]
    motion, report = synthesize(library, load_curve("figure8:radius=5"), seed=0, planner="gait")
    assert metrics.footplant_drift(motion).p95 < 0.3


def test_a_walk_out_and_back_is_followed_out_and_back(library, tmp_path):
    """The path-following measure matches each frame to the curve in order: the return
    half of a walk out and back along one line was matched to the way out it retraces
    (coverage 68%, "fallback" 5.7 m)."""
    there_and_back = tmp_path / "back.json"
    there_and_back.write_text("[[0, 0], [0, 5], [0, 0.5]]")
    curve = load_curve(str(there_and_back))
    motion, report = synthesize(library, curve, seed=0)
    f = metrics.path_following(motion, curve)
    assert f.coverage > 0.95 and f.mean < 0.05, f
    assert report["path_deviation_m"]["coverage"] == pytest.approx(f.coverage, abs=1e-4)
    with pytest.raises(MotionGraphError, match="back"):
        metrics.path_following(motion, curve, back=float("nan"))


@pytest.mark.parametrize("spec", ["circle:radius=4", "sine:length=40,amplitude=2,wavelength=16",
                                  "zigzag:length=30,amplitude=2,wavelength=10", "wander:length=100,seed=1"])
def test_the_graph_planner_beats_random_transitions_through_its_graph(library, spec):
    """The motion-graph planner's plan, judged before any path edit, against random
    transitions through the same pruned graph (same start, placement and blending), on the
    synthesis benchmark's quick curves and a 100 m wander: 0.006-0.08 of random's deviation
    at equal arc length, nearer the end, and turning with the curve on 85-100% of its clear
    turns against random's 35-47%. While the search valued a walk whose clip ran out within
    its horizon at a constant error (near zero just after landing), it hopped between the
    straight tails of the turns: 0.19-0.79 of random's deviation, agreement 39-61%."""
    from motiongraph.planner import RandomGraphPlanner
    curve = load_curve(spec)
    planned, _ = synthesize(library, curve, seed=0, planner="graph", raw=True, clean=False)
    walked, _ = synthesize(library, curve, seed=0, planner=RandomGraphPlanner(), raw=True, clean=False)
    again, _ = synthesize(library, curve, seed=0, planner=RandomGraphPlanner(), raw=True, clean=False)
    assert np.array_equal(walked.positions, again.positions)          # seeded
    q, r = metrics.plan_quality(planned, curve), metrics.plan_quality(walked, curve)
    assert q.deviation_mean < 0.2 * r.deviation_mean and q.end_gap < 0.3 * r.end_gap, (q, r)
    assert q.turn_agreement > r.turn_agreement + 0.2, (q, r)


def test_the_graph_planner_keeps_near_wandering_curves(library):
    """Six 60 m wanders (seeds 0-5), the motion-graph plan before any path edit: its mean
    deviation at equal arc length 0.25 m. Valuing a walk whose clip ran out within the
    horizon at its mean error so far, the search kept landing just before a run's end and
    hopping on (9.7 m); at its last frame's error, 4.8 m."""
    dev = []
    for seed in range(6):
        curve = load_curve(f"wander:length=60,seed={seed}")
        planned, _ = synthesize(library, curve, seed=0, planner="graph", raw=True, clean=False)
        dev.append(metrics.plan_quality(planned, curve).deviation_mean)
    assert np.mean(dev) < 1.0, dev


@pytest.mark.parametrize("angle", [180, -180])
def test_the_graph_planner_turns_both_ways_on_the_shipped_library(library, angle):
    """Half circles of radius 6 m to the left and to the right, planned through the shipped
    library's motion graph (whose left turns are two 90-degree takes against four to the
    right) and judged before any path edit: turns with the curve on 93% and 87% of its
    clear turns, 0.42 and 0.57 m from it at equal arc length. The left one turned with it on
    40% and strayed 8.8 m while the search took a walk whose clip ran out within its horizon
    to go on at a constant error rather than straight on (it hopped between the turns'
    straight tails, and turned right)."""
    curve = load_curve(f"arc:radius=6,angle={angle}")
    planned, _ = synthesize(library, curve, seed=0, planner="graph", raw=True, clean=False)
    q = metrics.plan_quality(planned, curve)
    assert q.turn_agreement >= 0.85 and q.deviation_mean < 1.0 and q.shape_mean < 0.15, q


def test_the_planners_anchored_target_is_the_moved_curve_wherever_it_is_looked_up():
    """The search's target, anchored on the walk (turned and moved all but ``pull`` of the
    way), is made once per step from the anchor on and grown as far as looked up: the same
    points as moving each looked-up point, ahead, far ahead, behind the anchor and past the
    end (along the end tangent)."""
    from motiongraph.planner import _Target
    curve = load_curve("wander:length=40,seed=2")
    t = _Target(curve)
    t.anchor(5.0, np.array([1.0, -2.0]), 0.7, pull=0.25)
    i = int(t.index(5.0))
    dth = 0.75 * float(np.angle(np.exp(1j * (0.7 - t.heading[i]))))
    c, sn = np.cos(dth), np.sin(dth)
    shift = 0.75 * (np.array([1.0, -2.0]) - t.raw[i])
    s = np.array([5.0, 7.3, 14.9, 31.0, 2.0, 39.99, 40.0, 43.5])
    rel = t.raw[t.index(s)] - t.raw[i]
    want = np.stack([c * rel[:, 0] + sn * rel[:, 1], -sn * rel[:, 0] + c * rel[:, 1]], axis=-1) + t.raw[i] + shift
    e = t.end_dir
    want[-1] += 3.5 * np.array([c * e[0] + sn * e[1], -sn * e[0] + c * e[1]])
    ahead = s != 2.0
    for order in (slice(None), slice(None, None, -1)):     # near first (then grown), or far first
        t.anchor(5.0, np.array([1.0, -2.0]), 0.7, pull=0.25)
        for k in np.flatnonzero(ahead)[order]:
            assert np.allclose(t.at(s[k:k + 1]), want[k:k + 1], atol=1e-12), s[k]
        assert np.allclose(t.at(s[ahead][order]), want[ahead][order], atol=1e-12)
        assert np.allclose(t.at(s[order].reshape(2, 4)), want[order].reshape(2, 4, 2), atol=1e-12)   # one behind


def test_a_walk_carried_straight_on_keeps_its_speed_and_heading():
    from motiongraph.planner import _straight_ahead
    last = np.array([[1.0, 2.0], [0.0, 0.0]])
    step = np.array([[0.0, 0.5], [0.0, 0.0]])          # the second has stopped: it stays put
    pts, s = _straight_ahead(last, step, np.array([3.0, 1.0]), np.array([0.2, 0.1]), np.array([[0, 1, 2], [0, 1, 2]]))
    assert np.allclose(pts[0], [[1.0, 2.0], [1.0, 2.2], [1.0, 2.4]]) and np.allclose(s[0], [3.0, 3.2, 3.4])
    assert np.array_equal(pts[1], np.zeros((3, 2)))  # a stopped walk: no direction, no NaN


def test_an_assembled_walk_has_no_plant_shorter_than_detection_keeps(library):
    """Blended seams switch each contact from one clip's to the other's mid-blend, and a
    toe lifting in one while still down in the other was planted for a frame or two; the
    assembled contacts keep no run shorter than a detected plant (0.1 s)."""
    from motiongraph.blend import assemble
    from motiongraph.constraints import runs
    from motiongraph.planner import GraphPlanner
    lengths = []
    for spec in ("sine:length=40,amplitude=2,wavelength=16", "zigzag:length=30,amplitude=2,wavelength=10"):
        p = GraphPlanner().plan(library, load_curve(spec))
        c = assemble(library.clips, p.pieces, k=library.window, start=p.start).contacts
        lengths += [int(b - a) for f in range(c.shape[1]) for a, b in runs(c[:, f])]
    assert min(lengths) >= round(0.1 * library.fps), sorted(lengths)[:5]
