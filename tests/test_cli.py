"""The command line: outputs, exit codes and one-line errors."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import motiongraph as mg
from motiongraph.cli import main
from motiongraph.resources import shipped_clip


def run(*args):
    return subprocess.run([sys.executable, "-m", "motiongraph", *map(str, args)], capture_output=True, text=True)


def test_info_json(capsys):
    assert main(["info", str(shipped_clip("131_01")), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["units"] == "cmu" and info["joints"] == 31 and info["fps"] == 120
    assert info["feet"]["left"]["ankle"] == "LeftAnkle"
    assert 3.0 < info["distance_m"] < 6.0


def test_convert_units_fps_mirror(tmp_path):
    out = tmp_path / "c.bvh"
    r = run("convert", shipped_clip("02_01"), out, "--units", "cm", "--fps", "30", "--mirror")
    assert r.returncode == 0, r.stderr
    m = mg.read_bvh(out)
    src = mg.read_bvh(shipped_clip("02_01")).resample(30).mirror()
    assert m.units.name == "cm" and m.fps == 30
    assert np.abs(m.positions - src.positions).max() < 1e-5


def test_errors_are_one_line_exit_2(tmp_path):
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT a\n{\n")
    out = tmp_path / "o.bvh"
    for args in [("info", bad), ("info", tmp_path / "missing.bvh"), ("convert", bad, out),
                 ("convert", shipped_clip("02_01"), tmp_path / "no" / "dir.bvh"), ("bogus",), ()]:
        r = run(*args)
        assert r.returncode == 2, (args, r.stdout, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert "Traceback" not in r.stderr
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [bad]


def test_running_out_of_memory_is_one_line_exit_2(monkeypatch, capsys, tmp_path):
    from motiongraph import bvh

    def exhausted(*a, **k):
        raise MemoryError
    monkeypatch.setattr(bvh, "read", exhausted)
    assert main(["convert", str(shipped_clip("02_01")), str(tmp_path / "o.bvh")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("motiongraph: error: out of memory") and len(err.strip().splitlines()) == 1
    assert not list(tmp_path.iterdir())


def test_the_package_and_help_load_no_numerics():
    # names resolve on first use: `import motiongraph` and `--help` start without numpy/scipy
    import subprocess
    import sys
    code = ("import sys, motiongraph, motiongraph.cli\n"
            "try:\n    motiongraph.cli.main(['--help'])\nexcept SystemExit:\n    pass\n"
            "assert not {'numpy', 'scipy'} & set(sys.modules), sorted(m for m in sys.modules if m in ('numpy', 'scipy'))\n"
            "assert motiongraph.read_bvh.__name__ == 'read' and 'numpy' in sys.modules\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_cache_info_loads_no_numerics(tmp_path):
    # `cache info` only lists folders: it must not pay for numpy and scipy's imports
    import os
    import subprocess
    import sys
    code = ("import sys, motiongraph.cli\n"
            "assert motiongraph.cli.main(['cache', 'info']) == 0\n"
            "assert not {'numpy', 'scipy'} & set(sys.modules), sorted(m for m in sys.modules if m in ('numpy', 'scipy'))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env=dict(os.environ, MOTIONGRAPH_CACHE=str(tmp_path)))
    assert r.returncode == 0, r.stderr
    assert str(tmp_path) in r.stdout


def _copy_clip(tmp_path, name="dataset-2_walk_normal_001"):
    import shutil
    dst = tmp_path / f"{name}.bvh"
    shutil.copy(shipped_clip(name), dst)
    return dst


def test_cli_path_writes_a_curve_that_edits_the_clip_onto_itself(tmp_path, capsys):
    from motiongraph import metrics
    clip = _copy_clip(tmp_path)
    assert main(["path", str(clip), "--out", str(tmp_path / "path.json")]) == 0
    data = json.loads((tmp_path / "path.json").read_text())
    assert len(data["control_points"]) >= 4 and "control points" in capsys.readouterr().out
    # the fitted path, given back as the target, is the identity edit (round trip)
    assert main(["edit", str(clip), "--path", str(tmp_path / "path.json"), "--out", str(tmp_path / "same.bvh"),
                 "--no-constraints"]) == 0
    a, b = mg.read_bvh(clip), mg.read_bvh(tmp_path / "same.bvh")
    assert np.abs(a.positions - b.positions).max() < 0.01
    # and with the path moved, the clip moves with it
    data["control_points"] = [[x + 1.0, z] for x, z in data["control_points"]]
    (tmp_path / "moved.json").write_text(json.dumps(data))
    assert main(["edit", str(clip), "--path", str(tmp_path / "moved.json"), "--out", str(tmp_path / "m.bvh"),
                 "--no-constraints"]) == 0
    moved = mg.read_bvh(tmp_path / "m.bvh")
    shift = (moved.positions - a.positions)[:, a.skeleton.root:, 0]   # (joints above the root stay)
    assert np.allclose(shift, 1.0, atol=0.01)
    assert metrics.footplant_drift(moved).mean == pytest.approx(metrics.footplant_drift(a).mean, abs=0.01)


def test_cli_plants_writes_annotations_the_edit_then_uses(tmp_path, capsys):
    clip = _copy_clip(tmp_path)
    assert main(["plants", str(clip)]) == 0
    ann = clip.with_suffix(".plants.json")
    data = json.loads(ann.read_text())
    assert data["format"] == "motiongraph-footplants" and len(data["plants"]) >= 8
    assert "footplants" in capsys.readouterr().out
    out = [tmp_path / f"{k}.bvh" for k in ("with", "without")]
    assert main(["edit", str(clip), "--path", "arc:radius=4,angle=90", "--out", str(out[0])]) == 0
    # the edit reads the annotations beside the clip: remove every plant and it cleans none
    data["plants"] = []
    ann.write_text(json.dumps(data))
    assert main(["edit", str(clip), "--path", "arc:radius=4,angle=90", "--out", str(out[1])]) == 0
    assert main(["edit", str(clip), "--path", "arc:radius=4,angle=90", "--out", str(tmp_path / "raw.bvh"),
                 "--no-constraints"]) == 0
    raw, without = mg.read_bvh(tmp_path / "raw.bvh"), mg.read_bvh(out[1])
    assert np.abs(raw.positions - without.positions).max() < 1e-3
    assert np.abs(mg.read_bvh(out[0]).positions - raw.positions).max() > 0.01


def test_cli_plants_written_elsewhere_are_given_to_the_edit(tmp_path, capsys):
    """Written to a file of its own (not CLIP.plants.json beside the clip), corrected
    footplants reach the edit through --plants, and the message says so (it said the file
    was used for the clip, which no edit read)."""
    clip = _copy_clip(tmp_path)
    ann = tmp_path / "corrected.json"
    assert main(["plants", str(clip), "--out", str(ann)]) == 0
    assert "--plants" in capsys.readouterr().out
    data = json.loads(ann.read_text())
    data["plants"] = []
    ann.write_text(json.dumps(data))
    edit = ["edit", str(clip), "--path", "arc:radius=4,angle=90"]
    assert main(edit + ["--out", str(tmp_path / "none.bvh"), "--plants", str(ann)]) == 0
    assert main(edit + ["--out", str(tmp_path / "found.bvh")]) == 0            # the file is not beside the clip
    assert main(edit + ["--out", str(tmp_path / "raw.bvh"), "--no-constraints"]) == 0
    raw, none = mg.read_bvh(tmp_path / "raw.bvh"), mg.read_bvh(tmp_path / "none.bvh")
    assert np.abs(raw.positions - none.positions).max() < 1e-3
    assert np.abs(mg.read_bvh(tmp_path / "found.bvh").positions - raw.positions).max() > 0.01
    capsys.readouterr()
    data["frames"] = 3
    ann.write_text(json.dumps(data))
    for extra, words in ((["--plants", str(ann)], "made for 3 frames"),
                         (["--plants", str(ann), "--no-constraints"], "exclude each other")):
        assert main(edit + ["--out", str(tmp_path / "bad.bvh")] + extra) == 2
        err = capsys.readouterr().err
        assert words in err and len(err.strip().splitlines()) == 1, err
        assert not (tmp_path / "bad.bvh").exists()


def test_cli_plants_counts_and_saves_a_dancers_sliding_toes(tmp_path, capsys):
    import shutil
    from motiongraph.resources import shipped_clip
    clip = tmp_path / "dance.bvh"
    shutil.copy(shipped_clip("dataset-1_dance-short_normal_001"), clip)
    assert main(["plants", str(clip)]) == 0
    said = capsys.readouterr().out
    data = json.loads(clip.with_suffix(".plants.json").read_text())
    slides = [e for e in data["plants"] if e.get("kind") == "slide"]
    assert slides and f", {len(slides)} sliding toe contacts;" in said
    assert all(e["joint"] == "toe" for e in slides)


def test_cli_plant_time_moves_each_plant_by_its_chosen_instant(tmp_path):
    from motiongraph import metrics
    clip = _copy_clip(tmp_path)
    heel = {}
    captured = metrics.footplant_drift(mg.read_bvh(clip)).mean
    for when in ("begin", "middle", "end"):
        out = tmp_path / f"{when}.bvh"
        assert main(["edit", str(clip), "--path", "circle:radius=3", "--plant-time", when, "--out", str(out)]) == 0
        m = mg.read_bvh(out)
        assert metrics.footplant_drift(m).mean <= captured + 0.05     # no worse than the capture
        heel[when] = m.positions[:, m.skeleton.legs["left"].ankle]
    # on a curve each instant puts the plants somewhere else
    assert np.abs(heel["begin"] - heel["end"]).max() > 0.005
    assert main(["edit", str(clip), "--path", "circle:radius=3", "--plant-time", "later", "--out",
                 str(tmp_path / "x.bvh")]) == 2


def test_cli_refine_holds_plants_and_smooths(tmp_path, capsys):
    clip = _copy_clip(tmp_path, "dataset-2_walk_normal_003")
    outs = {}
    for extra in ([], ["--refine"]):
        out = tmp_path / ("refined.bvh" if extra else "ik.bvh")
        assert main(["edit", str(clip), "--straighten", "--timing", "time", "--out", str(out), *extra]) == 0
        outs[bool(extra)] = mg.read_bvh(out)
    from motiongraph import metrics
    assert metrics.footplant_drift(outs[True]).mean <= 1.0
    P = {k: m.positions for k, m in outs.items()}
    acc = {k: np.percentile(np.linalg.norm(p[2:] - 2 * p[1:-1] + p[:-2], axis=-1), 99) for k, p in P.items()}
    assert acc[True] <= acc[False] * 1.02
    assert np.abs(P[True] - P[False]).max() > 1e-3          # it did something


def test_output_paths_that_are_not_regular_files_are_refused(tmp_path):
    # the temporary-file-and-rename write replaced /dev/null itself with a plain file
    import os
    import subprocess
    import sys
    fifo = tmp_path / "pipe.bvh"
    os.mkfifo(fifo)
    r = subprocess.run([sys.executable, "-m", "motiongraph", "synth", "--path", "circle:radius=3", "--out", str(fifo)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "not a regular file" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert fifo.is_fifo()
    from motiongraph.errors import MotionGraphError
    from motiongraph.util import atomic_write_text
    import pytest
    with pytest.raises(MotionGraphError, match="not a regular file"):
        atomic_write_text(fifo, "x")
    # a link is written through, and stays a link
    target = tmp_path / "target.txt"
    link = tmp_path / "link.txt"
    link.symlink_to(target)
    atomic_write_text(link, "hello")
    assert link.is_symlink() and target.read_text() == "hello"


def test_synth_refuses_negative_seeds_and_non_finite_facings(tmp_path):
    import subprocess
    import sys
    for extra, words in ((["--seed", "-1"], "seed"), (["--start-facing", "nan"], "start_facing"),
                         (["--end-facing", "inf"], "end_facing")):
        r = subprocess.run([sys.executable, "-m", "motiongraph", "synth", "--path", "circle:radius=3", "--out",
                            str(tmp_path / "o.bvh"), *extra], capture_output=True, text=True, timeout=120)
        assert r.returncode == 2 and words in r.stderr and "Traceback" not in r.stderr, r.stderr
        assert not (tmp_path / "o.bvh").exists()


def test_ports_and_worker_counts_out_of_range_are_usage_errors(tmp_path):
    # --port 99999 was a traceback; --workers 999 started 999 Dask processes
    from motiongraph.cli import main
    from motiongraph.resources import shipped_clip
    clip = str(shipped_clip("dataset-2_walk_normal_001"))
    assert main(["studio", "--port", "99999"]) == 2
    assert main(["studio", "--port", "-5"]) == 2
    assert main(["library", "build", clip, "--out", str(tmp_path / "lib"), "--workers", "999"]) == 2
    assert main(["synth-batch", str(tmp_path), "--out", str(tmp_path / "b"), "--workers", "0"]) == 2
    assert not (tmp_path / "lib").exists()


def test_synth_says_when_the_default_library_cannot_be_cached(tmp_path):
    import os
    import subprocess
    import sys
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("x")
    env = dict(os.environ, MOTIONGRAPH_CACHE=str(blocker))
    r = subprocess.run([sys.executable, "-m", "motiongraph", "synth", "--path", "circle:radius=3", "--out",
                        str(tmp_path / "o.bvh")], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0 and (tmp_path / "o.bvh").is_file()
    assert "not cached" in r.stderr and "MOTIONGRAPH_CACHE" in r.stderr
    assert blocker.read_text() == "x"                      # the file in the way is left alone


def test_convert_refuses_a_zero_rate_instead_of_ignoring_it(tmp_path):
    # `--fps 0` was read as "no --fps" and wrote the clip unchanged
    from motiongraph.cli import main
    from motiongraph.resources import shipped_clip
    clip = str(shipped_clip("dataset-2_walk_normal_001"))
    assert main(["convert", clip, str(tmp_path / "c.bvh"), "--fps", "0"]) == 2
    assert not (tmp_path / "c.bvh").exists()
    assert main(["convert", clip, str(tmp_path / "c.bvh"), "--fps", "60"]) == 0


def test_library_inputs_that_are_not_regular_files_or_lie_are_refused(tmp_path):
    """A clip folder holding /dev/zero or a pipe under a .bvh name (hashing the inputs read
    /dev/zero until memory ran out, and waited on the pipe for ever), a folder named .bvh,
    and footplant annotations that are a list, nest without end or give infinite frames:
    each one line on stderr and exit 2, no traceback. A saved library whose arrays are
    /dev/zero is refused too."""
    import os
    lib = tmp_path / "clips"
    lib.mkdir()
    src = Path(shipped_clip("dataset-2_walk_normal_001"))
    (lib / "a.bvh").write_bytes(src.read_bytes())

    def build(*extra):
        r = subprocess.run([sys.executable, "-m", "motiongraph", "library", "build", str(lib), "--out",
                            str(tmp_path / "out"), *extra], capture_output=True, text=True, timeout=120,
                           env={**os.environ, "MOTIONGRAPH_CACHE": str(tmp_path / "cache")})
        return r

    for make in (lambda p: p.symlink_to("/dev/zero"), lambda p: os.mkfifo(p), lambda p: p.mkdir()):
        bad = lib / "z.bvh"
        make(bad)
        r = build()
        assert r.returncode == 2 and "not a regular file" in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "out").exists()
        bad.rmdir() if bad.is_dir() and not bad.is_symlink() else bad.unlink()
    ann = lib / "a.plants.json"
    for text, why in (("[1, 2, 3]", "not a motiongraph footplants file"), ("[" * 100000 + "]" * 100000, "recursion"),
                      ('{"format": "motiongraph-footplants", "frames": 1e400, "plants": []}', "infinity")):
        ann.write_text(text)
        r = build()
        assert r.returncode == 2 and why in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    ann.unlink()
    assert build().returncode == 0
    from motiongraph.errors import LibraryError
    from motiongraph.library import load
    (tmp_path / "out" / "arrays.npz").unlink()
    (tmp_path / "out" / "arrays.npz").symlink_to("/dev/zero")
    with pytest.raises(LibraryError, match="not a regular file"):
        load(tmp_path / "out")


def test_a_file_that_looks_z_up_is_warned_of_with_the_option_that_reads_it(tmp_path):
    import dataclasses
    from motiongraph import bvh, quat
    m = mg.read_bvh(shipped_clip("02_01"))
    q = quat.inv(bvh._Z_TO_Y)
    rot = m.rotations.copy()
    rot[:, 0] = quat.mul(q, rot[:, 0])
    zup = tmp_path / "zup.bvh"
    bvh.write(dataclasses.replace(m, rotations=rot, root_translation=quat.mul_vec(q, m.root_translation)), zup)
    r = run("info", zup)
    assert r.returncode == 0
    warned = [line for line in r.stderr.splitlines() if "warning" in line]
    assert len(warned) == 1 and "stands along Z" in warned[0] and "--up z" in warned[0], r.stderr
    r = run("info", zup, "--up", "z")
    assert r.returncode == 0 and "warning" not in r.stderr, r.stderr
    r = run("info", shipped_clip("02_01"), "--up", "z")
    assert r.returncode == 0 and "without --up z" in r.stderr, r.stderr
    r = run("info", shipped_clip("02_01"))
    assert r.returncode == 0 and "warning" not in r.stderr, r.stderr


def test_legs_the_names_do_not_give_are_named_on_the_command_line(tmp_path):
    import dataclasses
    m = mg.read_bvh(shipped_clip("02_01"))
    odd = tmp_path / "odd.bvh"
    mg.write_bvh(m.with_(skeleton=dataclasses.replace(
        m.skeleton, names=tuple(n.replace("Toe", "Tip") for n in m.skeleton.names))), odd)
    out = tmp_path / "out.bvh"
    r = run("edit", odd, "--straighten", "--out", out)
    assert r.returncode == 2 and "--left-leg" in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not out.exists()
    legs = ["--left-leg", "LeftUpLeg,LeftLeg,LeftFoot,LeftTipBase", "--right-leg", "RightUpLeg,RightLeg,RightFoot,RightTipBase"]
    r = run("edit", odd, "--straighten", "--out", out, *legs)
    assert r.returncode == 0 and out.is_file(), r.stderr
    r = run("edit", odd, "--straighten", "--out", out, *legs[:2])
    assert r.returncode == 2 and "go together" in r.stderr
    r = run("edit", odd, "--straighten", "--out", out, "--left-leg", "LeftUpLeg,LeftFoot,LeftLeg,LeftTipBase", *legs[2:])
    assert r.returncode == 2 and "not a child" in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    # a picture needs no feet: drawn without footplants, with a warning; with the legs named, with them
    page = tmp_path / "view.html"
    r = run("view", odd, "--out", page)
    assert r.returncode == 0 and "no footplants are drawn" in r.stderr and '"plants":0' in page.read_text(), r.stderr
    r = run("view", odd, "--out", page, *legs)
    assert r.returncode == 0 and "warning" not in r.stderr and '"plants":0' not in page.read_text(), r.stderr


def test_the_acceleration_warning_suggests_refine_only_when_it_was_not_used():
    from motiongraph.cli import accel_warnings
    from motiongraph.edit import factor
    from motiongraph.solve import edit_with_constraints
    m = mg.read_bvh(shipped_clip("dataset-2_walk_masculine_001"))
    f = factor(m)
    edited = edit_with_constraints(f, f.path.transformed(scale=2.0), timing="time").motion
    plain, refined = accel_warnings(m, edited), accel_warnings(m, edited, refined=True)
    assert len(plain) == len(refined) == 1 and "faster than 1.5x" in refined[0]
    assert "--refine" in plain[0] and "--refine" not in refined[0]
    assert accel_warnings(m, m) == []


def test_a_t_pose_first_frame_is_a_jump_that_acceleration_warnings_leave_out(capsys):
    """CMU's takes open on a T-pose frame (9,050 m/s^2 at frame 1 of 02_01, its largest
    elsewhere 269): measured against it, no edit of the take could ever warn."""
    from motiongraph import metrics
    from motiongraph.cli import accel_warnings
    m = mg.read_bvh(shipped_clip("02_01"))
    jumps = metrics.jumps(m)
    assert jumps.tolist() == [1]
    own = metrics.smooth_pops(m, jumps)
    assert own.max < 0.05 * metrics.pops(m).max and own.per_frame[1] == 0.0
    for clip in ("dataset-2_walk_normal_001", "dataset-1_dash_active_001", "131_03"):
        assert len(metrics.jumps(mg.read_bvh(shipped_clip(clip)))) == 0, clip
    # a 3 cm jolt of the whole body at frame 100: about 860 m/s^2, 3.2x the take's own
    tr = m.root_translation.copy()
    tr[100, 0] += 0.03
    jolted = m.with_(root_translation=tr)
    (w,) = accel_warnings(m, jolted)
    assert "frames (99-101)" in w and "pose jumps, frame 1, left out" in w, w
    assert accel_warnings(m, m) == []
    assert main(["info", str(shipped_clip("02_01")), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["jumps"] == [{"frame": 1, "accel_m_s2": 9050.1}]


def test_edit_warns_when_it_accelerates_joints_past_the_clips_own(tmp_path):
    """A time-mode stretch to twice the path (the feet must swing twice as far in the same
    time) passes 1.5x the clip's largest acceleration even with the legs refined locally, and
    says on which frames; half again is calmed under it (and says where the legs were
    refined); a circle is neither."""
    from motiongraph.edit import factor
    src = Path(shipped_clip("dataset-2_walk_masculine_001"))
    m = mg.read_bvh(src)
    for scale, name in ((1.5, "long"), (2.0, "longer")):
        (tmp_path / f"{name}.json").write_text(json.dumps(factor(m).path.transformed(scale=scale).to_json()))
    r = run("edit", src, "--path", tmp_path / "long.json", "--timing", "time", "--out", tmp_path / "a.bvh")
    assert r.returncode == 0 and "largest acceleration" not in r.stderr, r.stderr
    assert "legs refined around" in r.stdout, r.stdout
    named = r.stdout.split("legs refined around ")[1]
    assert named.startswith("frame ") or "frames (" in named, r.stdout
    r = run("edit", src, "--path", tmp_path / "long.json", "--timing", "time", "--calm", "0", "--out", tmp_path / "a.bvh")
    assert r.returncode == 0 and "faster than 1.5x the clip's largest acceleration" in r.stderr     # per-frame IK alone
    assert "legs refined" not in r.stdout
    for flag, bad in (("--calm", "0.5"), ("--calm", "nan"), ("--calm", "inf"), ("--max-crouch", "-0.1"),
                      ("--max-crouch", "nan"), ("--max-stretch", "0.9"), ("--max-stretch", "-1")):
        r = run("edit", src, "--path", tmp_path / "long.json", flag, bad, "--out", tmp_path / "c.bvh")
        assert r.returncode == 2 and flag in r.stderr and "Traceback" not in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert not (tmp_path / "c.bvh").exists()
    r = run("edit", src, "--path", tmp_path / "longer.json", "--timing", "time", "--out", tmp_path / "a.bvh")
    assert r.returncode == 0 and "faster than 1.5x the clip's largest acceleration" in r.stderr
    assert "frames (" in r.stderr.split("faster than")[0].splitlines()[-1]
    r = run("edit", src, "--path", "circle:radius=3", "--out", tmp_path / "b.bvh")
    assert r.returncode == 0 and "largest acceleration" not in r.stderr
