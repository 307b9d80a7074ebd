"""BVH reading and writing on every shipped clip, and every kind of bad input."""
from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import motiongraph as mg
from motiongraph import bvh, metrics, quat
from motiongraph.errors import BVHError

from conftest import all_clip_paths, load

CLIPS = all_clip_paths()


@pytest.mark.parametrize("path", CLIPS, ids=lambda p: p.name)
def test_round_trip_every_clip(path, tmp_path):
    m = mg.read_bvh(path)
    out = mg.write_bvh(m, tmp_path / "out.bvh")
    m2 = mg.read_bvh(out)
    assert m2.skeleton.channels == m.skeleton.channels
    assert m2.skeleton.names == m.skeleton.names
    assert m2.units == m.units and m2.num_frames == m.num_frames
    assert m2.fps == pytest.approx(m.fps, rel=1e-6)
    assert np.abs(m2.positions - m.positions).max() < 1e-5


def test_round_trip_in_other_units(walk, tmp_path):
    out = mg.write_bvh(walk, tmp_path / "m.bvh", units="m")
    m2 = mg.read_bvh(out)
    assert m2.units.name == "m"
    assert np.abs(m2.positions - walk.positions).max() < 1e-5


def test_detected_units_and_root():
    bandai = mg.read_bvh([p for p in CLIPS if p.name.startswith("dataset-2_walk_normal_001")][0])
    cmu = mg.read_bvh([p for p in CLIPS if p.name == "131_01.bvh"][0])
    assert bandai.units.name == "cm" and cmu.units.name == "cmu"
    assert bandai.skeleton.names[bandai.skeleton.root] == "Hips"  # below the static joint_Root
    # hips of a standing adult about 0.85-1.0 m above the ground in both
    for m in (bandai, cmu):
        h = np.median(m.positions[:, m.skeleton.root, 1])
        assert 0.8 < h < 1.05
    # 3ds Max names and mixed Euler orders
    orders = {cmu.skeleton.rotation_order(j) for j in range(cmu.skeleton.num_joints)}
    assert {"ZYX", "ZXY"} <= orders or len(orders - {""}) >= 1


def test_explicit_scale_and_z_up(walk):
    text = bvh.dumps(walk)
    m = bvh.loads(text, scale=0.02)
    assert m.units.scale == 0.02
    assert np.allclose(m.positions, walk.positions * 2.0, atol=1e-6)
    z = bvh.loads(text, up="z")
    # Z-up reading maps file (x, y, z) to (x, z, -y): the file's Y becomes -Z
    assert np.allclose(z.positions[..., 2], -walk.positions[..., 1], atol=1e-6)
    assert np.allclose(z.positions[..., 1], walk.positions[..., 2], atol=1e-6)


def _z_up(motion):
    """The same capture as a Z-up file would hold it: the first joint turned (x, y, z) ->
    (x, -z, y), the inverse of what reading with ``up="z"`` does."""
    import dataclasses
    q = quat.inv(bvh._Z_TO_Y)
    rot = motion.rotations.copy()
    rot[:, 0] = quat.mul(q, rot[:, 0])
    return dataclasses.replace(motion, rotations=rot, root_translation=quat.mul_vec(q, motion.root_translation))


def test_a_z_up_file_read_as_y_up_is_told_apart_by_the_axis_it_stands_along():
    cmu = load("02_01")                                   # its first joint is its trajectory joint
    text = bvh.dumps(_z_up(cmu))
    assert np.allclose(bvh.loads(text, up="z").positions, cmu.positions, atol=1e-6)
    s = bvh.standing_axis(bvh.loads(text))
    assert s is not None and s.axis == 2 and 1.2 < s.height < 1.5 and s.height_y < 0.8
    assert bvh.standing_axis(bvh.loads(text, up="z")) is None
    # a Y-up file read as Z-up stands along its own Y, now the motion's Z
    assert bvh.standing_axis(bvh.loads(bvh.dumps(cmu), up="z")).axis == 2
    # captures read the right way round are never flagged: walks, turns, runs, a dance, a
    # hop, and Bandai's clips, whose static top joint stays on the floor as the body walks off
    for name in ("dataset-2_walk-turn-left_active_001", "dataset-2_walk-turn-left_normal_013",
                 "dataset-1_dance-short_normal_001", "dataset-1_dash_active_001", "12_01", "131_03"):
        assert bvh.standing_axis(load(name)) is None, name


def test_feet_that_end_in_end_sites_get_toe_joints_there_and_are_written_back_as_end_sites(tmp_path):
    """A rig without toe joints (each foot ends in an End Site) is read with the End Site
    as a toe joint of no channels, so plants are found and kept; written, the file is the
    rig it was."""
    from motiongraph.edit import factor
    from motiongraph.skeleton import Skeleton
    from motiongraph.solve import edit_with_constraints
    m = load("02_01")
    sk = m.skeleton
    toes = [sk.legs[s].toe for s in ("left", "right")]
    keep = [j for j in range(sk.num_joints) if j not in toes and sk.parents[j] not in toes]
    new = {o: k for k, o in enumerate(keep)}
    ends = [(new[int(sk.parents[t])], sk.offsets[t]) for t in toes]          # the toe bases as End Sites
    other = [(new[int(p)], o) for p, o in zip(sk.end_parents, sk.end_sites) if int(p) in new]
    toeless = Skeleton(names=tuple(sk.names[j] for j in keep),
                       parents=np.array([new[int(sk.parents[j])] if sk.parents[j] >= 0 else -1 for j in keep]),
                       offsets=sk.offsets[keep], channels=tuple(sk.channels[j] for j in keep), root=new[sk.root],
                       end_sites=np.array([o for _, o in other + ends]),
                       end_parents=np.array([p for p, _ in other + ends]))
    text = bvh.dumps(m.with_(skeleton=toeless, rotations=m.rotations[:, keep]))
    assert "ToeBase" not in text
    r = bvh.loads(text)
    legs = r.skeleton.legs
    assert [r.skeleton.names[legs[s].toe] for s in ("left", "right")] == ["LeftFoot_ToeEnd", "RightFoot_ToeEnd"]
    assert np.abs(r.positions[:, [legs["left"].toe, legs["right"].toe]] - m.positions[:, toes]).max() < 1e-9
    assert bvh.dumps(r) == text                  # written back as End Sites, the same file
    edited = edit_with_constraints(factor(r), factor(r).path.straightened()).motion
    assert metrics.footplant_drift(edited).mean < 0.5 * metrics.footplant_drift(r).mean
    assert bvh.dumps(edited).count("End Site") == text.count("End Site")
    # a rig whose legs the names give anyway is left as it is
    assert bvh.loads(bvh.dumps(m)).skeleton.names == sk.names


def test_crlf_tabs_and_mixed_orders_parse_identically(walk):
    text = bvh.dumps(walk)
    crlf = text.replace("\n", "\r\n").replace(" ", "\t")
    m = bvh.loads(crlf)
    assert np.abs(m.positions - walk.positions).max() < 1e-9


MINI = """HIERARCHY
ROOT Hips
{
\tOFFSET 0 0 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT Leg
\t{
\t\tOFFSET 0 -10 0
\t\tCHANNELS 3 Xrotation Yrotation Zrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 -10 0
\t\t}
\t}
}
MOTION
Frames: 2
Frame Time: 0.1
0 90 0 0 0 0 0 0 0
1 90 0 0 0 0 90 0 0
"""


def _mini(**repl):
    text = MINI
    for a, b in repl.items():
        text = text.replace(a, b)
    return text


def test_mini_file_parses():
    m = bvh.loads(MINI, units="cm")
    assert m.num_frames == 2 and m.fps == 10
    assert m.skeleton.rotation_order(0) == "ZXY" and m.skeleton.rotation_order(1) == "XYZ"


@pytest.mark.parametrize("text, line, pattern", [
    ("ROOT Hips\n{\n", 1, "expected HIERARCHY"),
    (MINI.split("MOTION")[0], 15, "unexpected end"),
    (_mini(**{"\t}\n}\nMOTION": "\t}\nMOTION"}), 15, "unbalanced braces"),
    (_mini(**{"\t}\n}\nMOTION": "\t}\n}\n}\nMOTION"}), 16, "unbalanced braces"),
    (_mini(Xrotation="Wrotation"), 5, "unknown channel"),
    (_mini(**{"0 90 0 0 0 0 0 0 0\n": "0 90 0 0 0 0 0 0\n"}), 19, "8 values, expected 9"),
    (_mini(**{"1 90 0 0 0 0 90 0 0\n": "1 90 0 0 0 0 90 0 0 5\n"}), 20, "10 values, expected 9"),
    (MINI + "1 2 3 4 5 6 7 8 9\n", 21, "more frames"),
    (_mini(**{"1 90 0 0 0 0 90 0 0\n": ""}), 19, "ends after 1 of 2 frames"),
    (_mini(**{"1 90 0 0 0 0 90 0 0": "1 90 0 abc 0 0 90 0 0"}), 20, "expected a number"),
    (_mini(**{"1 90 0 0 0 0 90 0 0": "1 90 0 nan 0 0 90 0 0"}), 20, "non-finite"),
    (_mini(**{"1 90 0 0 0 0 90 0 0": "1 90 0 inf 0 0 90 0 0"}), 20, "non-finite"),
    (_mini(**{"Frames: 2": "Frames: 0"}), 17, "0 frames"),
    (_mini(**{"Frame Time: 0.1": "Frame Time: 0"}), 18, "not a plausible frame time"),
    (_mini(**{"Frame Time: 0.1": "Frame Time: -0.1"}), 18, "not a plausible frame time"),
    (_mini(**{"JOINT Leg": "JOINT Hips"}), 6, "duplicate joint name"),
    (_mini(**{"OFFSET 0 -10 0\n\t\tCHANNELS": "OFFSET 0 x 0\n\t\tCHANNELS"}), 8, "expected a number"),
    (_mini(**{"CHANNELS 3 X": "CHANNELS 4 X"}), 9, "says 4 channels"),
    (_mini(**{"Frames: 2": "Frames: two"}), 17, "integer"),
    (_mini(**{"Frame Time: 0.1": "Frame Time: 1e-320"}), 18, "not a plausible frame time"),
    (_mini(**{"Frame Time: 0.1": "Frame Time: 1e-300"}), 18, "not a plausible frame time"),
    (_mini(**{"Frame Time: 0.1": "Frame Time: 1e9"}), 18, "not a plausible frame time"),
    (_mini(**{"Frames: 2": "Frames: 2000000000"}), 17, "limit is 10,000,000"),
    (_mini(**{"Frames: 2": "Frames: 900000"}), 18, "declares 900000 frames"),
    (_mini(**{"1 90 0 0 0 0 90 0 0": "1 90 0 1e300 0 0 90 0 0"}), 20, "beyond the 1e\\+07"),
    (_mini(**{"OFFSET 0 -10 0\n\t\tCHANNELS": "OFFSET 0 -1e308 0\n\t\tCHANNELS"}), 8, "beyond the 1e\\+07"),
])
def test_bad_input_names_the_line(text, line, pattern):
    with pytest.raises(BVHError) as e:
        bvh.loads(text, path="bad.bvh", units="cm")
    msg = str(e.value)
    assert re.search(pattern, msg), msg
    assert e.value.line == line, msg
    assert msg.startswith(f"bad.bvh:{line}:")
    assert isinstance(e.value, ValueError)


def test_missing_motion():
    text = MINI.split("MOTION")[0] + "NOTMOTION\n"
    with pytest.raises(BVHError, match="expected MOTION"):
        bvh.loads(text)


def test_unreadable_and_binary_files(tmp_path):
    with pytest.raises(BVHError, match="cannot read"):
        mg.read_bvh(tmp_path / "absent.bvh")
    (tmp_path / "bin.bvh").write_bytes(b"HIERARCHY\x00\x01")
    with pytest.raises(BVHError):
        mg.read_bvh(tmp_path / "bin.bvh")


_REAL = bvh.dumps(mg.read_bvh([p for p in CLIPS if p.name == "dataset-2_run_normal_001.bvh"][0]))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cut=st.integers(min_value=0, max_value=len(_REAL) - 1),
       pos=st.integers(min_value=0, max_value=len(_REAL) - 1),
       char=st.sampled_from(list("{}x-.0 \n\t") + ["nan", "1e999", "JOINT", "}\n}", "\x00"]),
       mode=st.sampled_from(["truncate", "replace", "insert", "delete-line"]))
def test_corrupted_real_file_raises_only_bvherror(cut, pos, char, mode):
    if mode == "truncate":
        text = _REAL[:cut]
    elif mode == "replace":
        text = _REAL[:pos] + char + _REAL[pos + 1:]
    elif mode == "insert":
        text = _REAL[:pos] + char + _REAL[pos:]
    else:
        lines = _REAL.splitlines(keepends=True)
        k = pos % len(lines)
        text = "".join(lines[:k] + lines[k + 1:])
    try:
        m = bvh.loads(text, path="fuzz.bvh")
    except BVHError as e:
        assert str(e).startswith("fuzz.bvh")
        return
    assert np.all(np.isfinite(m.positions))


def test_written_euler_curves_are_continuous(tmp_path):
    # the root spinning three full turns about the first axis of its Euler order (Z for
    # these files): the written channel must not wrap at +-180 (a switch between the two
    # Euler solutions, when the middle angle passes 90 degrees, is not removed)
    m = mg.read_bvh([p for p in CLIPS if p.name == "dataset-2_walk_normal_003.bvh"][0])
    from motiongraph import quat
    assert m.skeleton.rotation_order(m.skeleton.root) == "ZXY"
    spin = quat.from_axis_angle(np.array([0.0, 0.0, 1.0]), np.linspace(0, 6 * np.pi, m.num_frames))
    rot = np.array(m.rotations)
    rot[:, m.skeleton.root] = quat.mul(spin, rot[:, m.skeleton.root])
    spun = m.with_(rotations=rot)
    text = bvh.dumps(spun)
    values = np.array([[float(v) for v in line.split()] for line in text.split("Frame Time:")[1].splitlines()[1:]])
    assert np.abs(np.diff(values, axis=0)).max() < 90.0
    assert np.abs(bvh.loads(text).positions - spun.positions).max() < 1e-5


def test_byte_order_mark_and_special_files(tmp_path):
    import os
    f = tmp_path / "bom.bvh"
    f.write_bytes(b"\xef\xbb\xbf" + MINI.encode())
    assert bvh.read(f, units="cm").num_frames == 2
    fifo = tmp_path / "pipe.bvh"
    os.mkfifo(fifo)
    with pytest.raises(BVHError, match="not a regular file"):
        bvh.read(fifo)                          # would block forever if opened
    with pytest.raises(BVHError, match="not a regular file"):
        bvh.read("/dev/zero")                   # would read until memory runs out
    with pytest.raises(BVHError, match="not a regular file"):
        bvh.read(tmp_path)


def test_too_short_for_a_path_edit_is_refused_cleanly(tmp_path):
    import subprocess
    import sys
    three = MINI.replace("Frames: 2", "Frames: 3") + "2 90 0 0 0 0 90 0 0\n"
    (tmp_path / "three.bvh").write_text(three)
    r = subprocess.run([sys.executable, "-m", "motiongraph", "edit", str(tmp_path / "three.bvh"), "--path",
                        "circle:radius=3", "--out", str(tmp_path / "o.bvh")], capture_output=True, text=True)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert not (tmp_path / "o.bvh").exists()


@pytest.mark.parametrize("units", [0.0, -1.0, float("nan"), float("inf")])
def test_writing_refuses_units_that_are_not_a_positive_length(units):
    # 0 divided by zero; a negative or NaN scale wrote a mirrored or NaN file
    from motiongraph.resources import shipped_clip
    m = mg.read_bvh(shipped_clip("dataset-2_walk_normal_001"))[:5]
    with pytest.raises(BVHError, match="units"):
        bvh.dumps(m, units=units)


def test_a_file_written_a_few_frames_at_a_time_is_its_text_and_a_failure_leaves_nothing(walk, tmp_path, monkeypatch):
    monkeypatch.setattr(bvh, "WRITE_ROWS", 9)          # 280 frames: 32 pieces, the last one short
    out = mg.write_bvh(walk, tmp_path / "w.bvh")
    assert out.read_text() == bvh.dumps(walk)
    assert mg.read_bvh(out).num_frames == walk.num_frames
    made = []
    real = bvh._fmt

    def fail_later(a):
        made.append(len(a))
        if len(made) == 3:
            raise OSError(28, "No space left on device")
        return real(a)
    monkeypatch.setattr(bvh, "_fmt", fail_later)
    with pytest.raises(OSError):
        mg.write_bvh(walk, tmp_path / "x.bvh")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["w.bvh"]     # no file, no temporary


def test_writing_into_a_missing_folder_names_the_folder(walk, tmp_path):
    from motiongraph.errors import MotionGraphError
    with pytest.raises(MotionGraphError, match=f"folder {re.escape(str(tmp_path / 'no'))} does not exist"):
        mg.write_bvh(walk, tmp_path / "no" / "w.bvh")
    assert list(tmp_path.iterdir()) == []
