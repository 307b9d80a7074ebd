"""Ground points of a Blender curve object, in world coordinates.

Bezier splines are evaluated segment by segment (``mathutils.geometry.interpolate_bezier``),
poly splines are taken as they are, NURBS splines through Blender's own evaluation
(``to_mesh``), so what is sampled is what the viewport draws. The object's world matrix
is applied. Only the first spline of a curve is walked.

Blender is Z-up; motiongraph is Y-up and right-handed, with the ground in X and Z. A
Blender point (X, Y, Z) is the motiongraph point (X, Z, -Y); the walker's armature is
turned back by +90 degrees about X, so it stands on the curve in Blender's world.
"""
import math

from mathutils import Vector
from mathutils.geometry import interpolate_bezier

SAMPLE_SPACING = 0.02       # metres between samples of a Bezier segment (at least 8, at most 4000 a segment)
MIN_LENGTH = 0.5            # metres on the ground: less than a step
MAX_SLOPE = 0.05            # height spread allowed, as a share of the ground length


class CurveProblem(Exception):
    """A curve that cannot be walked; the message says why."""


def _bezier_points(spline, mw, metres_per_unit):
    pts = list(spline.bezier_points)
    pairs = list(zip(pts, pts[1:]))
    if spline.use_cyclic_u and len(pts) > 1:
        pairs.append((pts[-1], pts[0]))
    out = []
    for a, b in pairs:
        ctrl = [mw @ a.co, mw @ a.handle_right, mw @ b.handle_left, mw @ b.co]
        polygon = sum((q - p).length for p, q in zip(ctrl, ctrl[1:])) * metres_per_unit
        n = min(4000, max(8, math.ceil(polygon / SAMPLE_SPACING))) if math.isfinite(polygon) else 8
        seg = interpolate_bezier(*ctrl, n + 1)
        out.extend(seg if not out else seg[1:])
    return out or [mw @ p.co for p in pts]


def _poly_points(spline, mw):
    out = [mw @ Vector(p.co[:3]) for p in spline.points]
    if spline.use_cyclic_u and len(out) > 1:
        out.append(out[0].copy())
    return out


def _evaluated_points(obj, depsgraph):
    """Vertices of the evaluated curve in order along its first edge chain."""
    ev = obj.evaluated_get(depsgraph)
    mesh = ev.to_mesh()
    try:
        verts = [obj.matrix_world @ v.co for v in mesh.vertices]
        nxt = {}
        for e in mesh.edges:
            a, b = e.vertices
            nxt.setdefault(a, []).append(b)
            nxt.setdefault(b, []).append(a)
    finally:
        ev.to_mesh_clear()
    if not verts:
        return []
    # vertices come in spline order: start at the first end (or vertex 0 of a loop) and step
    # to the neighbour that follows it, so the walk goes the way the spline was drawn
    ends = sorted(v for v, n in nxt.items() if len(n) == 1)
    start = ends[0] if ends else 0
    order, seen, cur = [start], {start}, start
    while True:
        step = sorted((n for n in nxt.get(cur, []) if n not in seen), key=lambda n: (n - cur) % len(verts))
        if not step:
            break
        cur = step[0]
        order.append(cur)
        seen.add(cur)
    if not ends and len(order) > 1:
        order.append(start)         # a closed loop
    return [verts[i] for i in order]


def ground_points(obj, depsgraph, metres_per_unit=1.0):
    """``(points, height)``: motiongraph ground points ``[[x, z], ...]`` in metres and the
    curve's mean height in Blender units. Raises CurveProblem for curves that cannot be walked."""
    if obj is None:
        raise CurveProblem("no curve chosen")
    if obj.type != "CURVE":
        raise CurveProblem(f"'{obj.name}' is a {obj.type.lower()} object, not a curve")
    splines = list(obj.data.splines)
    if not splines:
        raise CurveProblem(f"curve '{obj.name}' has no points")
    spline = splines[0]
    mw = obj.matrix_world
    if spline.type == "BEZIER":
        pts = _bezier_points(spline, mw, float(metres_per_unit))
    elif spline.type == "POLY":
        pts = _poly_points(spline, mw)
    else:
        pts = _evaluated_points(obj, depsgraph)
    if len(pts) < 2:
        raise CurveProblem(f"curve '{obj.name}' has fewer than two points")
    if not all(math.isfinite(c) for p in pts for c in p):
        raise CurveProblem(f"curve '{obj.name}' has points that are not finite numbers")
    s = float(metres_per_unit)
    ground = 0.0
    for a, b in zip(pts, pts[1:]):
        ground += math.hypot(b.x - a.x, b.y - a.y) * s
    zs = [p.z for p in pts]
    rise = (max(zs) - min(zs)) * s
    if ground < MIN_LENGTH:
        if rise > MIN_LENGTH:
            raise CurveProblem(f"curve '{obj.name}' is not on the ground: it rises {rise:.2f} m and covers "
                               f"{ground:.2f} m of ground; draw it in the XY plane (top view)")
        raise CurveProblem(f"curve '{obj.name}' is {ground:.2f} m long on the ground; a walk needs at least "
                           f"{MIN_LENGTH} m")
    if rise > max(0.02, MAX_SLOPE * ground):
        raise CurveProblem(f"curve '{obj.name}' is not on the ground: its height varies by {rise:.2f} m over "
                           f"{ground:.2f} m; draw it flat in the XY plane (top view)")
    height = sum(zs) / len(zs)
    return [[p.x * s, -p.y * s] for p in pts], height
