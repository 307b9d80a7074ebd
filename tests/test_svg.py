"""Curves drawn in SVG: transforms, units, axes (a left turn on the page is a left turn for
the walker), an Inkscape-format file, and bad drawings refused."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("svgelements", reason="svgelements is not installed (the svg extra)")

from motiongraph.curves import load_curve  # noqa: E402
from motiongraph.errors import CurveError  # noqa: E402
from motiongraph.svg import svg_points  # noqa: E402

ARC = """<svg xmlns="http://www.w3.org/2000/svg" width="400" height="400" viewBox="0 0 400 400">
  <g transform="translate(60,40)"><g transform="translate(40,260)">
    <path id="turn" d="M 0 0 L 0 -100 A 100 100 0 0 0 -100 -200" fill="none" stroke="black"/>
  </g></g>
  <path id="other" d="M 0 0 L 50 0"/>
</svg>"""

INKSCAPE = """<?xml version="1.0" encoding="UTF-8" standalone="no"?>
<svg width="210mm" height="297mm" viewBox="0 0 210 297" version="1.1" id="svg5"
   inkscape:version="1.2.2 (b0a8486541, 2022-12-01)" sodipodi:docname="walk.svg"
   xmlns:inkscape="http://www.inkscape.org/namespaces/inkscape"
   xmlns:sodipodi="http://sodipodi.sourceforge.net/DTD/sodipodi-0.dtd"
   xmlns="http://www.w3.org/2000/svg" xmlns:svg="http://www.w3.org/2000/svg">
  <sodipodi:namedview id="namedview7" pagecolor="#ffffff" inkscape:document-units="mm"/>
  <defs id="defs2"/>
  <g inkscape:label="Layer 1" inkscape:groupmode="layer" id="layer1" transform="translate(20,30)">
    <path style="fill:none;stroke:#000000;stroke-width:0.264583px"
       d="m 50,200 c 0,-50 40,-80 80,-80 q 30,0 30,-40" id="path123" inkscape:label="walk here"/>
  </g>
</svg>"""


def test_an_arc_in_transformed_groups_is_read_to_a_millimetre(tmp_path):
    f = tmp_path / "arc.svg"
    f.write_text(ARC)
    p = svg_points(f"{f}#turn", step=0.01)       # no units stated: 1 cm per user unit
    assert np.allclose(p[0], [-1.0, -3.0], atol=1e-3) and np.allclose(p[-1], [0.0, -1.0], atol=1e-3)
    straight = p[:, 1] <= -2.0
    assert np.allclose(p[straight, 0], -1.0, atol=1e-3)
    bend = ~straight
    assert np.allclose(np.linalg.norm(p[bend] - [0.0, -2.0], axis=1), 1.0, atol=1e-3)
    assert np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)) == pytest.approx(1 + np.pi / 2, abs=1e-3)
    # the first path of the document when no id is given; --svg-scale sets metres per unit
    assert np.allclose(svg_points(str(f))[0], [-1.0, -3.0], atol=1e-3)
    assert np.allclose(svg_points(f"{f}#turn", scale=0.02)[0], [-2.0, -6.0], atol=1e-3)


def test_a_left_turn_on_the_page_is_a_left_turn_for_the_walker(tmp_path):
    f = tmp_path / "arc.svg"
    f.write_text(ARC)
    curve = load_curve(f"{f}#turn")
    h = curve.heading(np.linspace(*curve.domain, 50))
    assert 0.4 * np.pi < h[-1] - h[0] < 0.6 * np.pi     # about a quarter turn, positive: to the left


def test_an_inkscape_drawing_in_millimetres(tmp_path):
    f = tmp_path / "walk.svg"
    f.write_text(INKSCAPE)
    p = svg_points(str(f))
    assert np.allclose(p[0], [-0.070, -0.230], atol=1e-4) and np.allclose(p[-1], [-0.180, -0.110], atol=1e-4)


@pytest.mark.parametrize("text, suffix, pattern", [
    ('<svg xmlns="http://www.w3.org/2000/svg"></svg>', "", "no path"),
    (ARC, "#missing", "no path or shape with id"),
    ('<svg xmlns="http://www.w3.org/2000/svg"><path d="M 5 5"/></svg>', "", "no length"),
    ("<svg", "", "not a readable SVG"),
])
def test_bad_drawings_are_refused(tmp_path, text, suffix, pattern):
    f = tmp_path / "bad.svg"
    f.write_text(text)
    with pytest.raises(CurveError, match=pattern):
        load_curve(f"{f}{suffix}")
    r = subprocess.run([sys.executable, "-m", "motiongraph", "synth", "--path", f"{f}{suffix}", "--out",
                        str(tmp_path / "o.bvh")], capture_output=True, text=True)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "o.bvh").exists()


def test_an_svg_that_makes_the_reader_warn_still_fails_in_one_line(tmp_path):
    # a cubic with 1e308 control points: svgelements' length quadrature warned on stderr
    # (four lines of IntegrationWarning) before the one-line error
    import subprocess
    import sys
    from motiongraph.resources import shipped_clip
    f = tmp_path / "huge.svg"
    f.write_text('<svg xmlns="http://www.w3.org/2000/svg"><path d="M0 0 C 1e308 1e308 -1e308 1e308 0 100"/></svg>')
    r = subprocess.run([sys.executable, "-m", "motiongraph", "edit", str(shipped_clip("dataset-2_walk_normal_001")),
                        "--path", str(f), "--out", str(tmp_path / "o.bvh")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not (tmp_path / "o.bvh").exists()
