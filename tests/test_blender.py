"""The Blender add-on: packaged by ``motiongraph blender-addon``, run headless in Debian's
Blender (``blender -b``) when it is installed, skipped otherwise."""
import ast
import json
import math
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from motiongraph.addon import ADDON_MODULE, addon_zip
from motiongraph.cli import main

HERE = Path(__file__).parent


def test_addon_zip_is_an_installable_module_and_deterministic(tmp_path, capsys):
    out = tmp_path / "motiongraph_blender.zip"
    assert main(["blender-addon", "--out", str(out)]) == 0
    assert out.read_bytes() == addon_zip()          # the same bytes on every run
    with zipfile.ZipFile(out) as z:
        names = z.namelist()
        assert f"{ADDON_MODULE}/__init__.py" in names
        tree = ast.parse(z.read(f"{ADDON_MODULE}/__init__.py"))
        for n in names:
            compile(z.read(n), n, "exec")           # every module is valid Python
    info = [n for n in tree.body if isinstance(n, ast.Assign) and n.targets[0].id == "bl_info"]
    assert info and ast.literal_eval(info[0].value)["blender"] >= (3, 0, 0)
    assert "Install" in capsys.readouterr().out


def test_addon_refuses_a_folder_as_output(tmp_path, capsys):
    assert main(["blender-addon", "--out", str(tmp_path)]) == 2
    assert "folder" in capsys.readouterr().err


def _motiongraph_exe():
    exe = Path(sys.executable).parent / "motiongraph"
    return str(exe) if exe.is_file() else shutil.which("motiongraph")


@pytest.fixture(scope="module")
def blender_run(tmp_path_factory):
    blender = shutil.which("blender")
    if blender is None:
        pytest.skip("Blender is not installed (Debian: apt-get install blender)")
    try:
        probe = subprocess.run([blender, "-b", "--factory-startup", "--python-expr", "import bpy"],
                               capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired):
        probe = None
    if probe is None or probe.returncode != 0:
        pytest.skip("Blender is installed but does not start headless here")
    exe = _motiongraph_exe()
    if exe is None:
        pytest.skip("the motiongraph command is not installed")
    tmp = tmp_path_factory.mktemp("blender")
    zip_path = tmp / "motiongraph_blender.zip"
    zip_path.write_bytes(addon_zip())
    env = dict(os.environ, BLENDER_USER_SCRIPTS=str(tmp / "scripts"), BLENDER_USER_CONFIG=str(tmp / "config"),
               MOTIONGRAPH_EXE=exe)
    result = tmp / "result.json"
    done = subprocess.run([blender, "-b", "--factory-startup", "--python", str(HERE / "blender_walk.py"), "--",
                           str(zip_path), str(result)], env=env, capture_output=True, text=True, timeout=600)
    if not result.is_file():
        pytest.fail(f"Blender wrote no result (exit {done.returncode}):\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}")
    r = json.loads(result.read_text())
    if "crash" in r:
        pytest.fail(r["crash"])
    return r


@pytest.mark.parametrize("name", ["Circle4", "SCurve", "NurbsCm"])
def test_walk_follows_the_curve_in_world_coordinates(blender_run, name):
    case = blender_run["cases"][name]
    assert "error" not in case, case.get("error")
    assert case["made"] == [f"{name}_walk"]                     # one armature, nothing else
    assert case["max_dist"] <= 0.05, case["max_dist"]            # the root within 5 cm, every frame
    assert case["height_min"] > 0.5                             # standing, not lying on the floor
    along = case["along"]
    assert case["scale"] == pytest.approx(100.0 if name == "NurbsCm" else 1.0)   # metres to Blender units
    if name != "SCurve":                                        # closed: unwrap the seam at the start
        along = [a + sum(1 for p, q in zip(along[:i + 1], along[1:i + 1]) if q - p < -0.5)
                 for i, a in enumerate(along)]
    steps = [q - p for p, q in zip(along, along[1:])]
    assert min(steps) > -0.01                                   # never walks back along the curve
    assert along[0] < 0.03 and along[-1] > 0.97                 # from its start to its end
    assert math.isclose(case["fps"], case["report"]["fps"], rel_tol=1e-4)
    assert case["frames"] == case["report"]["frames"]
    assert "deviation" in case["panel_text"] and "drift" in case["panel_text"]


@pytest.mark.parametrize("label, words", [
    ("vertical", "not on the ground"), ("no points", "no points"), ("too short", "at least"),
    ("missing", "no curve object"), ("bad library", "not a motiongraph library"),
    ("no executable", "executable not found"), ("bad preferences", "from the add-on preferences"),
])
def test_bad_curves_and_setups_get_a_clear_error_and_no_armature(blender_run, label, words):
    case = blender_run["errors"][label]
    assert case["error"] is not None and words in case["error"], case["error"]
    assert case["made"] == []


def test_the_executable_comes_from_the_preferences_and_the_environment_overrides_them(blender_run):
    for how in ("preferences", "environment"):
        case = blender_run["executable"][how]
        assert case["error"] is None and len(case["made"]) == 1 and case["made"][0].startswith("Line_walk"), (how, case)
