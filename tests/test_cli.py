"""The command line: outputs, exit codes and one-line errors."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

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
