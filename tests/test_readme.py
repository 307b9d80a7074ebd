"""The README's Python tour runs as written (in a scratch folder)."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parent.parent / "README.md"


def test_the_python_tour_runs(tmp_path, monkeypatch, capsys):
    if not README.is_file():
        pytest.skip("no README beside the tests")
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    tour = next(b for b in blocks if "import motiongraph as mg" in b)
    monkeypatch.chdir(tmp_path)
    exec(compile(tour, "README.md (Python tour)", "exec"), {"__name__": "readme"})
    assert (tmp_path / "mirrored.bvh").is_file()
    out = capsys.readouterr().out
    assert "273 30.0" in out
