"""Draw docs/from-blender.png: the add-on walking a Bezier curve, rendered in Blender.

    motiongraph blender-addon --out /tmp/motiongraph_blender.zip
    blender -b --factory-startup --python scripts/blender_picture.py -- /tmp/motiongraph_blender.zip docs/from-blender.png

The add-on is installed from its zip and run as a user would; each pose in the picture is
the imported armature at one frame, its bones drawn as tubes (armatures do not render).
"""
import math
import sys

import bpy

zip_path, out = sys.argv[sys.argv.index("--") + 1:][:2]
bpy.ops.preferences.addon_install(filepath=zip_path, overwrite=True)
bpy.ops.preferences.addon_enable(module="motiongraph_blender")
for o in list(bpy.data.objects):
    bpy.data.objects.remove(o)
scene = bpy.context.scene

# a curve as an animator draws it: an S across the floor
cu = bpy.data.curves.new("Path", type="CURVE")
sp = cu.splines.new("BEZIER")
spec = [((0, 0, 0), (-1.5, 0, 0), (1.5, 0, 0)), ((4, 2.5, 0), (2.5, 2.5, 0), (5.5, 2.5, 0)),
        ((8, 0, 0), (6.5, 0, 0), (9.5, 0, 0)), ((12, 2.5, 0), (10.5, 2.5, 0), (13.5, 2.5, 0))]
sp.bezier_points.add(len(spec) - 1)
for bp, (co, left, right) in zip(sp.bezier_points, spec):
    bp.handle_left_type = bp.handle_right_type = "FREE"
    bp.co, bp.handle_left, bp.handle_right = co, left, right
cu.bevel_depth, cu.bevel_resolution = 0.02, 2
path = bpy.data.objects.new("Path", cu)
scene.collection.objects.link(path)
path.color = (0.85, 0.2, 0.15, 1.0)
bpy.context.view_layer.update()

bpy.ops.motiongraph.walk_along_curve(curve="Path", seed=0)
arm = bpy.data.objects["Path_walk"]

frames = list(range(scene.frame_start, scene.frame_end + 1, 30))
for n, f in enumerate(frames):
    scene.frame_set(f)
    body = bpy.data.curves.new(f"pose{f}", type="CURVE")
    body.dimensions, body.bevel_depth, body.bevel_resolution = "3D", 0.03, 2
    for pb in arm.pose.bones:
        # no tube for the link from a root left at the origin (the BVH moves its hips instead)
        if pb.parent is None or not 1e-3 < (pb.head - pb.parent.head).length < 0.6:
            continue
        s = body.splines.new("POLY")
        s.points.add(1)
        for p, v in zip(s.points, (pb.parent.head, pb.head)):
            w = arm.matrix_world @ v
            p.co = (w.x, w.y, w.z, 1.0)
    o = bpy.data.objects.new(f"pose{f}", body)
    scene.collection.objects.link(o)
    t = n / max(1, len(frames) - 1)
    o.color = (0.15 + 0.1 * t, 0.35 + 0.2 * t, 0.75 - 0.3 * t, 1.0)
arm.hide_render = True

bpy.ops.mesh.primitive_plane_add(size=40, location=(6, 1.25, -0.001))
bpy.context.active_object.color = (0.93, 0.93, 0.9, 1.0)

cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
scene.collection.objects.link(cam)
cam.location = (6.0, -9.5, 7.5)
cam.rotation_euler = (math.radians(55), 0.0, 0.0)
cam.data.lens = 32
scene.camera = cam

scene.render.engine = "BLENDER_WORKBENCH"
scene.display.shading.color_type = "OBJECT"
scene.display.shading.light = "STUDIO"
scene.display.shading.show_shadows = True
scene.display.shading.show_cavity = True
scene.render.resolution_x, scene.render.resolution_y = 1200, 560
scene.render.filepath = out
scene.frame_set(scene.frame_start)
bpy.ops.render.render(write_still=True)
print("frames", scene.frame_end, "poses", len(frames), "report", scene.motiongraph.last_report)
