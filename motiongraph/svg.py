"""Target curves drawn in SVG (Inkscape, Illustrator): ``drawing.svg`` or ``drawing.svg#ID``.

Read with svgelements (``pip install 'motiongraph[svg]'``): lines, cubic and quadratic
Beziers, arcs and the basic shapes, with element and group transforms applied. The first
path of the document is used, or the element with the given id.

Scale: the document's own units where its width states them (``210mm``, ``8in``, ...);
otherwise 1 cm per user unit; ``scale=`` (``--svg-scale``) gives metres per user unit.

Axes: the page is seen from above with its top pointing along +Z; page right is -X (in
this library's right-handed, Y-up frame, a walker facing +Z has +X on its left). So what
looks like a left turn on the page is a left turn for the walker.
"""
from __future__ import annotations

import io
import re
from pathlib import Path as FilePath

import numpy as np

from .errors import CurveError
from .util import MAX_TEXT_BYTES, read_regular

__all__ = ["svg_points", "is_svg"]

_PHYSICAL = re.compile(r"^\s*[\d.eE+-]+\s*(mm|cm|in|pt|pc|q)\s*$", re.I)
_M_PER_PX = 0.0254 / 96.0       # svgelements works in CSS pixels at 96 per inch


def is_svg(spec: str) -> bool:
    """True for ``*.svg`` and ``*.svg#ID`` curve arguments."""
    return str(spec).lower().split("#", 1)[0].endswith(".svg")


def svg_points(spec: str, *, scale: float | None = None, step: float = 0.05) -> np.ndarray:
    """Ground points (N, 2) in metres, about ``step`` metres apart, of the chosen path."""
    try:
        from svgelements import SVG, Path, Shape
    except ImportError:
        raise CurveError("SVG curves need svgelements: pip install 'motiongraph[svg]'") from None
    file, _, ident = str(spec).partition("#")
    f = FilePath(file)
    if not f.exists():
        raise CurveError(f"{file}: no such SVG file")
    try:                               # bounded, and never a pipe or device: the one reader of inputs
        raw = read_regular(f, MAX_TEXT_BYTES, "curve file", CurveError)
    except OSError as e:
        raise CurveError(f"{file}: cannot read: {e.strerror or e}") from None
    if scale is not None and not (np.isfinite(scale) and 0 < scale <= 1e3):
        raise CurveError(f"--svg-scale must be a positive number of metres per unit, got {scale}")
    import warnings
    with warnings.catch_warnings():     # svgelements and scipy's quadrature warn on odd drawings
        warnings.simplefilter("ignore")
        return _svg_points(svg_parse=SVG.parse, Path=Path, Shape=Shape, raw=raw, file=file, ident=ident, scale=scale,
                           step=step)


def _svg_points(*, svg_parse, Path, Shape, raw, file, ident, scale, step) -> np.ndarray:
    try:
        svg = svg_parse(io.BytesIO(raw), reify=True)
        shapes = [e for e in svg.elements() if isinstance(e, Shape)]
    except Exception as e:  # svgelements raises many kinds on malformed documents
        raise CurveError(f"{file}: not a readable SVG ({type(e).__name__}: {str(e)[:80]})") from None
    if ident:
        chosen = [e for e in shapes if getattr(e, "id", None) == ident]
        if not chosen:
            raise CurveError(f"{file}: no path or shape with id {ident[:40]!r}")
    else:
        chosen = [e for e in shapes if isinstance(e, Path)] or shapes
        if not chosen:
            raise CurveError(f"{file}: no path in the drawing")
    try:
        path = Path(chosen[0])
        length_px = float(path.length(error=1e-4))
    except Exception as e:
        raise CurveError(f"{file}: cannot read the path ({type(e).__name__}: {str(e)[:80]})") from None
    if not np.isfinite(length_px) or length_px <= 0:
        raise CurveError(f"{file}: the path has no length")
    m_per_px = _metres_per_px(svg, scale)
    length = length_px * m_per_px
    if length > 20_000.0:
        raise CurveError(f"{file}: the path is {length / 1000:.1f} km long at this scale; the limit is 20 km")
    n = int(min(max(8, np.ceil(length / step) + 1), 200_000))
    pts = np.array([(p.x, p.y) for p in (path.point(t) for t in np.linspace(0.0, 1.0, n))], dtype=float)
    if not np.all(np.isfinite(pts)):
        raise CurveError(f"{file}: the path has non-finite coordinates")
    # page seen from above, its top along +Z: ground x = -page x, ground z = -page y
    return np.stack([-pts[:, 0], -pts[:, 1]], axis=-1) * m_per_px


def _metres_per_px(svg, scale):
    """Metres per CSS pixel of the parsed document."""
    width = str(svg.values.get("width", "") or "")
    vb = getattr(svg, "viewbox", None)
    px_per_unit = 1.0
    if vb is not None and getattr(vb, "width", None) and getattr(svg, "width", None):
        px_per_unit = float(svg.width) / float(vb.width)
    if scale is not None:
        return float(scale) / px_per_unit
    if _PHYSICAL.match(width):
        return _M_PER_PX
    return 0.01 / px_per_unit              # no stated units: 1 cm per user unit
