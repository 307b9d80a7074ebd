"""Run inside Blender by tests/test_blender.py: ``blender -b --factory-startup --python
tests/blender_walk.py -- ADDON.zip RESULT.json``.

Installs the add-on from its zip as a user would, walks a Bezier circle and a transformed
S-shaped Bezier, tries bad curves, and writes what it measured as JSON for the test to judge.
"""
import json
import math
import sys
import traceback

import bpy
from mathutils import Vector

zip_path, result_path = sys.argv[sys.argv.index("--") + 1:][:2]
result = {"cases": {}, "errors": {}}


def dense_curve(obj, n=24):
    """World points of the first spline, densely sampled (the add-on's own sampler is not used)."""
    from mathutils.geometry import interpolate_bezier
    sp = obj.data.splines[0]
    mw = obj.matrix_world
    pts = list(sp.bezier_points)
    pairs = list(zip(pts, pts[1:])) + ([(pts[-1], pts[0])] if sp.use_cyclic_u else [])
    out = []
    for a, b in pairs:
        out += interpolate_bezier(mw @ a.co, mw @ a.handle_right, mw @ b.handle_left, mw @ b.co, 200)[:-1]
    if sp.use_cyclic_u:
        return out + [out[0]]
    last = mw @ pts[-1].co
    return out + [last]


def extended(pts, metres=0.5, n=50):
    """The curve with straight extensions along its end tangents, so that a walker a step
    past an end is measured by its sideways distance, not by how far past it is."""
    t0 = (pts[0] - pts[1]).normalized()
    t1 = (pts[-1] - pts[-2]).normalized()
    head = [pts[0] + t0 * (metres * (n - i) / n) for i in range(n)]
    tail = [pts[-1] + t1 * (metres * (i + 1) / n) for i in range(n)]
    return head + pts + tail


def measure(arm, curve_pts, closed, metres_per_unit=1.0):
    scene = bpy.context.scene
    probe = curve_pts if closed else extended(curve_pts)
    # the motion's root: the first bone, in hierarchy order, whose position is keyed
    moving = {fc.data_path.split('"')[1] for fc in arm.animation_data.action.fcurves if fc.data_path.endswith("location")}
    root = [pb for pb in arm.pose.bones if pb.name in moving][0]
    cum = [0.0]
    for a, b in zip(curve_pts, curve_pts[1:]):
        cum.append(cum[-1] + (b - a).length)
    dists, along, heights = [], [], []
    for f in range(scene.frame_start, scene.frame_end + 1):
        scene.frame_set(f)
        p = arm.matrix_world @ root.head
        ground = Vector((p.x, p.y, curve_pts[0].z))
        k = min(range(len(curve_pts)), key=lambda i: (curve_pts[i] - ground).length_squared)
        along.append(cum[k] / cum[-1])
        dists.append(min((q - ground).length for q in probe) * metres_per_unit)
        heights.append(p.z)
    return {"frames": scene.frame_end - scene.frame_start + 1, "fps": scene.render.fps / scene.render.fps_base,
            "max_dist": max(dists), "dists": dists, "mean_dist": sum(dists) / len(dists), "along": along,
            "bones": len(arm.data.bones), "scale": arm.scale[0], "report": json.loads(arm["motiongraph_report"]),
            "panel_text": bpy.context.scene.motiongraph.last_report, "height_min": min(heights)}


def walk(name, **kw):
    before = {o.name for o in bpy.data.objects}
    try:
        bpy.ops.motiongraph.walk_along_curve(curve=name, **kw)
    except RuntimeError as e:
        made = [o.name for o in bpy.data.objects if o.name not in before]
        return None, str(e), made
    made = [o for o in bpy.data.objects if o.name not in before]
    return made, None, [o.name for o in made]


try:
    bpy.ops.preferences.addon_install(filepath=zip_path, overwrite=True)
    bpy.ops.preferences.addon_enable(module="motiongraph_blender")

    bpy.ops.curve.primitive_bezier_circle_add(radius=4.0, location=(0, 0, 0))
    circle = bpy.context.active_object
    circle.name = "Circle4"

    # an S: left bend, then right bend, with explicit handles, under a moved, turned, scaled object
    cu = bpy.data.curves.new("S", type="CURVE")
    sp = cu.splines.new("BEZIER")
    sp.bezier_points.add(2)
    spec = [((0, 0, 0), (-1, -1, 0), (1, 1, 0)), ((3, 2, 0), (2, 2, 0), (4, 2, 0)), ((6, 4, 0), (5, 3, 0), (7, 5, 0))]
    for bp, (co, left, right) in zip(sp.bezier_points, spec):
        bp.handle_left_type = bp.handle_right_type = "FREE"
        bp.co, bp.handle_left, bp.handle_right = co, left, right
    s_obj = bpy.data.objects.new("SCurve", cu)
    bpy.context.scene.collection.objects.link(s_obj)
    s_obj.location = (2.0, -1.0, 0.0)
    s_obj.rotation_euler = (0.0, 0.0, math.radians(30))
    s_obj.scale = (1.5, 1.5, 1.5)
    bpy.context.view_layer.update()

    # a NURBS circle drawn in centimetres (Blender evaluates it; one unit is 1 cm)
    bpy.ops.curve.primitive_nurbs_circle_add(radius=400.0, location=(100.0, 50.0, 0))
    bpy.context.active_object.name = "NurbsCm"
    bpy.context.view_layer.update()
    # Blender's NURBS circle runs clockwise seen from above, from its lowest point
    ring = [Vector((100.0 + 400.0 * math.cos(a), 50.0 + 400.0 * math.sin(a), 0.0))
            for a in (-math.pi / 2 - 2 * math.pi * i / 2000 for i in range(2001))]

    for name, kw in (("Circle4", {}), ("SCurve", {}), ("NurbsCm", {"units": "cm"})):
        made, err, names = walk(name, seed=0, **kw)
        if err:
            result["cases"][name] = {"error": err, "made": names}
            continue
        arm = [o for o in made if o.type == "ARMATURE"][0]
        obj = bpy.data.objects[name]
        if name == "NurbsCm":
            result["cases"][name] = measure(arm, ring, True, metres_per_unit=0.01)
        else:
            result["cases"][name] = measure(arm, dense_curve(obj), obj.data.splines[0].use_cyclic_u)
        result["cases"][name]["made"] = names

    # bad curves and a bad setup
    cu = bpy.data.curves.new("Up", type="CURVE")
    sp = cu.splines.new("POLY")
    sp.points.add(1)
    sp.points[0].co = (0, 0, 0, 1)
    sp.points[1].co = (0, 0, 3, 1)
    up = bpy.data.objects.new("Vertical", cu)
    bpy.context.scene.collection.objects.link(up)
    empty = bpy.data.objects.new("Empty", bpy.data.curves.new("Nothing", type="CURVE"))
    bpy.context.scene.collection.objects.link(empty)
    tiny = bpy.data.curves.new("Tiny", type="CURVE")
    sp = tiny.splines.new("POLY")
    sp.points.add(1)
    sp.points[1].co = (0.1, 0, 0, 1)
    tiny_obj = bpy.data.objects.new("Tiny", tiny)
    bpy.context.scene.collection.objects.link(tiny_obj)
    for label, name, kw in (("vertical", "Vertical", {}), ("no points", "Empty", {}), ("too short", "Tiny", {}),
                            ("missing", "NoSuchCurve", {}),
                            ("bad library", "Circle4", {"library": "/nonexistent/library"})):
        made, err, names = walk(name, **kw)
        result["errors"][label] = {"error": err, "made": names}
    import os
    exe = os.environ.pop("MOTIONGRAPH_EXE")
    line = bpy.data.curves.new("Line", type="CURVE")
    sp = line.splines.new("POLY")
    sp.points.add(1)
    sp.points[1].co = (2.5, 0, 0, 1)
    bpy.context.scene.collection.objects.link(bpy.data.objects.new("Line", line))
    prefs = bpy.context.preferences.addons["motiongraph_blender"].preferences
    prefs.executable = exe                              # the preferences, with no MOTIONGRAPH_EXE
    made, err, names = walk("Line")
    result["executable"] = {"preferences": {"error": err, "made": names}}
    prefs.executable = "/nonexistent/from-preferences"
    os.environ["MOTIONGRAPH_EXE"] = exe                 # the environment overrides the preferences
    made, err, names = walk("Line")
    result["executable"]["environment"] = {"error": err, "made": names}
    os.environ["MOTIONGRAPH_EXE"] = "/nonexistent/motiongraph"
    made, err, names = walk("Circle4")
    result["errors"]["no executable"] = {"error": err, "made": names}
    del os.environ["MOTIONGRAPH_EXE"]
    made, err, names = walk("Circle4")
    result["errors"]["bad preferences"] = {"error": err, "made": names}
except Exception:
    result["crash"] = traceback.format_exc()
with open(result_path, "w") as f:
    json.dump(result, f)
