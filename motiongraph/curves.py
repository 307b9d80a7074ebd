"""Target curves: files and built-in specs, as polylines on the ground plane.

An SVG drawing (``drawing.svg`` or ``drawing.svg#ID``) is read by :mod:`motiongraph.svg`.
A curve file is JSON ``{"points": [[x, z], ...]}`` in metres (X right, Z forward, Y up),
a polyline followed from the first point to the last (other keys are ignored), or a
path written by ``motiongraph path`` (its control points are used as they are); CSV
with ``x,z`` rows (an optional header) is accepted too.

Built-in specs start at the origin heading +Z; positive angles turn left (towards +X):

- ``line:length=L``
- ``arc:radius=R,angle=DEG``           (negative DEG turns right)
- ``circle:radius=R``                  (one full turn, to the left)
- ``sine:length=L,amplitude=A,wavelength=W``
- ``figure8:radius=R``                 (a left circle, then a right circle)
- ``spiral:r0=R0,r1=R1,turns=N``       (radius from R0 to R1, to the left)
- ``wander:length=L,seed=S``           (a smooth random walk; optional ``turn=R`` minimum radius)
- ``zigzag:length=L,amplitude=A,wavelength=W``  (straight legs meeting at corners, a
  triangle wave of peak ``A`` across the forward direction)
"""
from __future__ import annotations

import csv
import io
import json
from pathlib import Path as FilePath

import numpy as np

from .errors import CurveError
from .path import MAX_CURVE_LENGTH, MAX_CURVE_POINTS, Path, validate_points
from .util import MAX_TEXT_BYTES, read_regular

__all__ = ["load_curve", "curve_points", "SPECS"]

_STEP = 0.05  # metres between generated points


def _arc_points(radius: float, angle: float, start=(0.0, 0.0), heading: float = 0.0) -> np.ndarray:
    """Points of a circular arc from ``start`` with initial ``heading``; angle > 0 turns left."""
    n = max(2, int(np.ceil(abs(angle) * radius / _STEP)) + 1)
    phi = np.linspace(0.0, angle, n)
    side = np.sign(angle) if angle != 0 else 1.0
    # local frame: forward +Z, left +X; centre at radius to the turning side
    lx = side * radius * (1.0 - np.cos(phi))
    lz = radius * np.sin(np.abs(phi))
    c, s = np.cos(heading), np.sin(heading)
    x = start[0] + lx * c + lz * s
    z = start[1] - lx * s + lz * c
    return np.stack([x, z], axis=-1)


def _pos(params, key, default=None, positive=True):
    if key not in params:
        if default is None:
            raise CurveError(f"curve spec needs {key}=")
        return default
    v = params[key]
    if positive and not v > 0:
        raise CurveError(f"curve spec: {key} must be positive, got {v:g}")
    return v


def _line(p):
    L = _pos(p, "length")
    return np.stack([np.zeros(2), np.array([0.0, L])])[:, [0, 1]] * np.array([1.0, 1.0])


def _arc(p):
    R = _pos(p, "radius")
    a = np.radians(_pos(p, "angle", positive=False))
    if a == 0:
        raise CurveError("curve spec: angle must not be 0")
    return _arc_points(R, a)


def _circle(p):
    return _arc_points(_pos(p, "radius"), 2 * np.pi)


def _sine(p):
    L, A, W = _pos(p, "length"), _pos(p, "amplitude", positive=False), _pos(p, "wavelength")
    z = np.linspace(0.0, L, max(2, int(np.ceil(L / _STEP)) + 1))
    return np.stack([A * np.sin(2 * np.pi * z / W), z], axis=-1)


def _figure8(p):
    R = _pos(p, "radius")
    a = _arc_points(R, 2 * np.pi)
    b = _arc_points(R, -2 * np.pi)
    return np.concatenate([a, b[1:]])


def _spiral(p):
    r0, r1, turns = _pos(p, "r0"), _pos(p, "r1"), _pos(p, "turns")
    total = 2 * np.pi * turns
    n = max(8, int(np.ceil(total * max(r0, r1) / _STEP)) + 1)
    phi = np.linspace(0.0, total, n)
    r = r0 + (r1 - r0) * phi / total
    # centred at (r0, 0) so it starts at the origin heading about +Z, turning left
    return np.stack([r0 - r * np.cos(phi), r * np.sin(phi)], axis=-1)


def _wander(p):
    L = _pos(p, "length")
    seed = p.get("seed", 0)
    if seed < 0 or seed != int(seed):
        raise CurveError(f"curve spec: seed must be a whole number of 0 or more, got {seed:g}")
    seed = int(seed)
    rmin = _pos(p, "turn", 4.0)
    rng = np.random.default_rng(seed)
    n = max(2, int(np.ceil(L / _STEP)) + 1)
    # curvature: smoothed noise, limited to 1 / rmin
    k = rng.normal(size=n + 400)
    kernel = np.exp(-0.5 * (np.arange(-200, 201) * _STEP / 3.0) ** 2)
    k = np.convolve(k, kernel / kernel.sum(), mode="valid")[:n]
    k = k / (np.abs(k).max() + 1e-12) / rmin
    heading = np.cumsum(k) * _STEP
    heading -= heading[0]
    x = np.r_[0.0, np.cumsum(np.sin(heading[:-1]) * _STEP)]
    z = np.r_[0.0, np.cumsum(np.cos(heading[:-1]) * _STEP)]
    return np.stack([x, z], axis=-1)


def _zigzag(p):
    L, A, W = _pos(p, "length"), _pos(p, "amplitude"), _pos(p, "wavelength")
    corners = np.arange(0.0, L + W / 4 - 1e-9, W / 4)
    corners = np.r_[corners[corners < L], L]
    x = A * np.interp(corners % W, [0, W / 4, 3 * W / 4, W], [0.0, 1.0, -1.0, 0.0])
    return np.stack([x, corners], axis=-1)


SPECS = {"line": _line, "arc": _arc, "circle": _circle, "sine": _sine, "figure8": _figure8,
         "spiral": _spiral, "wander": _wander, "zigzag": _zigzag}


_LENGTH = {
    "line": lambda p: p.get("length", 0.0),
    "arc": lambda p: abs(p.get("radius", 0.0) * np.radians(p.get("angle", 0.0))),
    "circle": lambda p: 2 * np.pi * p.get("radius", 0.0),
    "sine": lambda p: p.get("length", 0.0) * np.sqrt(1 + (2 * np.pi * p.get("amplitude", 0.0)
                                                          / max(p.get("wavelength", 1.0), 1e-9)) ** 2),
    "figure8": lambda p: 4 * np.pi * p.get("radius", 0.0),
    "spiral": lambda p: 2 * np.pi * p.get("turns", 0.0) * max(p.get("r0", 0.0), p.get("r1", 0.0)),
    "wander": lambda p: p.get("length", 0.0),
    "zigzag": lambda p: p.get("length", 0.0) * np.sqrt(1 + (4 * p.get("amplitude", 0.0)
                                                            / max(p.get("wavelength", 1.0), 1e-9)) ** 2),
}


#: the parameters each built-in curve takes
SPEC_KEYS = {"line": ("length",), "arc": ("radius", "angle"), "circle": ("radius",),
             "sine": ("length", "amplitude", "wavelength"), "figure8": ("radius",),
             "spiral": ("r0", "r1", "turns"), "wander": ("length", "seed", "turn"),
             "zigzag": ("length", "amplitude", "wavelength")}


def _parse_spec(spec: str):
    kind, _, rest = spec.partition(":")
    if kind not in SPECS:
        raise CurveError(f"unknown curve {kind!r}: expected a file or one of {', '.join(SPECS)}")
    params = {}
    for item in filter(None, rest.split(",")):
        key, eq, val = item.partition("=")
        if not eq:
            raise CurveError(f"curve spec {spec!r}: expected key=value, got {item!r}")
        try:
            v = float(val)
        except ValueError:
            raise CurveError(f"curve spec {spec!r}: {key} must be a number, got {val!r}") from None
        if not np.isfinite(v):
            raise CurveError(f"curve spec {spec[:60]!r}: {key} must be finite")
        if abs(v) > 1e9:
            raise CurveError(f"curve spec {spec[:60]!r}: {key}={val[:20]} is beyond the 1e9 any curve needs")
        key = key.strip()
        if key not in SPEC_KEYS[kind]:
            raise CurveError(f"curve spec {spec[:60]!r}: {kind} takes {', '.join(SPEC_KEYS[kind])}, not {key[:20]!r}")
        params[key] = v
    return kind, params


def curve_points(spec_or_file) -> np.ndarray:
    """The polyline (N, 2) of a curve spec or file, validated."""
    loaded = load_curve(spec_or_file)
    return loaded.sample(_STEP)


def load_curve(spec_or_file, *, spacing: float = 0.5, svg_scale: float | None = None) -> Path:
    """A :class:`~motiongraph.path.Path` from a curve file (JSON ``{"points": [[x, z], ...]}``
    or the bare list, a path written by ``motiongraph path``, CSV of ``x,z`` rows, or SVG as
    ``drawing.svg`` / ``drawing.svg#ID``, :mod:`motiongraph.svg`) or a built-in spec.

    Raises :class:`CurveError` for an unreadable or malformed file, no points, one point,
    NaN or infinite values, or points that are all equal.
    """
    text = str(spec_or_file)
    from .svg import is_svg, svg_points
    if is_svg(text):
        return Path.from_polyline(validate_points(svg_points(text, scale=svg_scale)), spacing=spacing)
    f = FilePath(text)
    if f.suffix.lower() in (".json", ".csv") or f.is_file():
        try:
            raw = read_regular(f, MAX_TEXT_BYTES, "curve file", CurveError).decode("utf-8")
        except (OSError, UnicodeDecodeError) as e:
            raise CurveError(f"{f}: cannot read: {getattr(e, 'strerror', None) or e}") from None
        # count before parsing: a point costs a few hundred bytes as Python lists
        rough = raw.count("\n") if f.suffix.lower() == ".csv" else raw.count("[") - 1
        if rough > MAX_CURVE_POINTS + 1:
            raise CurveError(f"{f}: about {rough:,} points; a curve may have at most {MAX_CURVE_POINTS:,}")
        if f.suffix.lower() == ".csv":
            return Path.from_polyline(_csv_points(raw, f), spacing=spacing)
        try:
            data = json.loads(raw)
        except json.JSONDecodeError as e:
            raise CurveError(f"{f}: not JSON ({e.msg} at line {e.lineno})") from None
        except RecursionError:
            raise CurveError(f"{f}: JSON nested too deeply to be a curve") from None
        if isinstance(data, list):          # a bare list of [x, z] points
            data = {"points": data}
        if not isinstance(data, dict):
            raise CurveError(f"{f}: expected a JSON object with \"points\" (or a list of [x, z] points), "
                             f"got {type(data).__name__}")
        if "control_points" in data and "domain" in data:
            try:
                return Path.from_json(data)
            except CurveError as e:
                raise CurveError(f"{f}: {e}") from None
        if "points" not in data:
            raise CurveError(f"{f}: no \"points\" key")
        try:
            return Path.from_polyline(data["points"], spacing=spacing)
        except CurveError as e:
            raise CurveError(f"{f}: {e}") from None
    if ":" not in text:
        if f.exists():      # a folder, a pipe, a device: read_regular's words for it
            read_regular(f, MAX_TEXT_BYTES, "curve file", CurveError)
        raise CurveError(f"{text}: no such curve file, and not a curve spec like circle:radius=4")
    kind, params = _parse_spec(text)
    # bound the size before generating a point (a radius of 1e9 would ask for terabytes)
    length = float(_LENGTH[kind](params))
    if not np.isfinite(length) or length > MAX_CURVE_LENGTH:
        raise CurveError(f"{text[:60]}: the curve would be {length / 1000:.3g} km long; the limit is "
                         f"{MAX_CURVE_LENGTH / 1000:g} km")
    for key in ("wavelength",):
        if key in params and params[key] < 0.5:
            raise CurveError(f"{text[:60]}: {key} must be at least 0.5 m, got {params[key]:g}")
    return Path.from_polyline(SPECS[kind](params), spacing=spacing)


def _csv_points(raw: str, f) -> np.ndarray:
    rows = [r for r in csv.reader(io.StringIO(raw)) if r and any(c.strip() for c in r)]
    if rows and not _is_number(rows[0][0]):
        rows = rows[1:]  # header
    pts = []
    for k, r in enumerate(rows):
        if len(r) < 2 or not (_is_number(r[0]) and _is_number(r[1])):
            raise CurveError(f"{f}: row {k + 1}: expected x,z numbers, got {','.join(r)!r}")
        pts.append((float(r[0]), float(r[1])))
    try:
        return validate_points(np.array(pts).reshape(-1, 2))
    except CurveError as e:
        raise CurveError(f"{f}: {e}") from None


def _is_number(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False
