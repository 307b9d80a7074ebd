"""motiongraph for Blender: walk a captured character along a curve you draw.

The add-on runs the ``motiongraph`` command line of an installed copy (``pip install
motiongraph``); it needs no Python packages inside Blender. Which executable: the
``MOTIONGRAPH_EXE`` environment variable, else the add-on's preferences, else
``motiongraph`` on PATH.

``bpy.ops.motiongraph.walk_along_curve(curve="NAME", library="", style="", seed=0,
units="m")`` samples the named curve (Bezier, NURBS or poly, object transform applied),
puts it on motiongraph's ground plane, runs ``motiongraph synth`` and imports the walk
as an armature with its action, the root following the curve in world coordinates. The
panel is in the 3D view's sidebar, tab "Motiongraph".
"""
import json
import os
import shlex
import shutil
import subprocess
import tempfile

import bpy
from bpy.props import EnumProperty, IntProperty, PointerProperty, StringProperty

from . import armature, curves

bl_info = {
    "name": "motiongraph: walk along a curve",
    "author": "motiongraph developers",
    "version": (0, 1, 0),
    "blender": (3, 0, 0),
    "location": "View3D > Sidebar > Motiongraph",
    "description": "Synthesise a captured walk along a curve with the motiongraph command line",
    "category": "Animation",
}

UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}
_UNIT_ITEMS = [(k, k, f"one Blender unit is one {k}") for k in UNITS]
SYNTH_TIMEOUT = 3600.0


class MotiongraphPreferences(bpy.types.AddonPreferences):
    bl_idname = __name__

    executable: StringProperty(
        name="motiongraph executable", subtype="FILE_PATH", default="",
        description="the motiongraph command (empty: MOTIONGRAPH_EXE, else 'motiongraph' on PATH)")

    def draw(self, context):
        self.layout.prop(self, "executable")


def find_executable(context):
    """The motiongraph command as an argument list, or raise RuntimeError saying what was tried."""
    env = os.environ.get("MOTIONGRAPH_EXE", "").strip()
    prefs = context.preferences.addons.get(__name__)
    pref = prefs.preferences.executable.strip() if prefs else ""
    for where, value in (("MOTIONGRAPH_EXE", env), ("the add-on preferences", pref)):
        if value:
            cmd = [value] if os.path.isfile(value) else shlex.split(value)
            if not cmd or shutil.which(cmd[0]) is None:
                raise RuntimeError(f"motiongraph executable not found: {value!r} (from {where})")
            return cmd
    found = shutil.which("motiongraph")
    if found is None:
        raise RuntimeError("motiongraph executable not found on PATH; pip install motiongraph, or set it in the "
                           "add-on preferences or MOTIONGRAPH_EXE")
    return [found]


def run_synth(cmd, points, *, library="", style="", seed=0):
    """Run ``motiongraph synth`` on ground points; returns ``(bvh_path, report, tmpdir)``."""
    tmp = tempfile.mkdtemp(prefix="motiongraph-blender-")
    curve_file = os.path.join(tmp, "curve.json")
    with open(curve_file, "w", encoding="utf-8") as f:
        json.dump({"points": points}, f)
    bvh, rep = os.path.join(tmp, "walk.bvh"), os.path.join(tmp, "report.json")
    args = cmd + ["synth", "--path", curve_file, "--out", bvh, "--report", rep, "--units", "m",
                  "--seed", str(int(seed))]
    if library:
        args += ["--library", bpy.path.abspath(library)]
    if style:
        args += ["--style", style]
    try:
        done = subprocess.run(args, capture_output=True, text=True, timeout=SYNTH_TIMEOUT)
    except OSError as e:
        shutil.rmtree(tmp, ignore_errors=True)
        raise RuntimeError(f"could not run motiongraph: {e}") from None
    except subprocess.TimeoutExpired:
        shutil.rmtree(tmp, ignore_errors=True)
        raise RuntimeError(f"motiongraph synth took longer than {SYNTH_TIMEOUT:.0f} s") from None
    if done.returncode != 0:
        shutil.rmtree(tmp, ignore_errors=True)
        lines = [ln for ln in (done.stderr or done.stdout or "").strip().splitlines() if ln.strip()]
        raise RuntimeError(f"motiongraph synth failed: {lines[-1] if lines else f'exit {done.returncode}'}")
    with open(rep, encoding="utf-8") as f:
        report = json.load(f)
    return bvh, report, tmp


def summary(report):
    d, drift = report["path_deviation_m"], report["footplant_drift_cm"]
    return (f"{report['frames']} frames ({report['seconds']:.1f} s) along {report['target_length_m']:.1f} m; "
            f"deviation {100 * d['mean']:.1f} cm mean, {100 * d['p95']:.1f} cm p95; "
            f"footplant drift {drift['mean']:.2f} cm mean")


class MOTIONGRAPH_OT_walk_along_curve(bpy.types.Operator):
    """Synthesise a captured walk along a curve with motiongraph and import it as an armature"""
    bl_idname = "motiongraph.walk_along_curve"
    bl_label = "Walk Along Curve"
    bl_options = {"REGISTER", "UNDO"}

    curve: StringProperty(name="Curve", description="name of the curve object to walk along")
    library: StringProperty(name="Library", subtype="DIR_PATH", default="",
                            description="a library built with 'motiongraph library build' (empty: the shipped one)")
    style: StringProperty(name="Style", default="", description="clip style, e.g. normal (empty: any)")
    seed: IntProperty(name="Seed", default=0, min=0)
    units: EnumProperty(name="Units", items=_UNIT_ITEMS, default="m", description="what one Blender unit is")

    def execute(self, context):
        name = self.curve or (context.active_object.name if context.active_object else "")
        obj = bpy.data.objects.get(name) if name else None
        if obj is None:
            self.report({"ERROR"}, f"no curve object called '{name}'" if name else "no curve chosen")
            return {"CANCELLED"}
        scale = UNITS[self.units]
        try:
            points, height = curves.ground_points(obj, context.evaluated_depsgraph_get(), scale)
            cmd = find_executable(context)
            bvh, report, tmp = run_synth(cmd, points, library=self.library, style=self.style, seed=self.seed)
        except (curves.CurveProblem, RuntimeError, ValueError, OSError) as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        try:
            arm = armature.build_armature(context, bvh, f"{obj.name}_walk", scale=1.0 / scale,
                                          location=(0.0, 0.0, height))
        except (armature.BVHProblem, ValueError, OSError, KeyError) as e:
            self.report({"ERROR"}, f"could not import the walk: {e}")
            return {"CANCELLED"}
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        arm["motiongraph_report"] = json.dumps(report)
        text = summary(report)
        context.scene.motiongraph.last_report = text
        for o in context.selected_objects:
            o.select_set(False)
        arm.select_set(True)
        context.view_layer.objects.active = arm
        self.report({"INFO"}, f"{arm.name}: {text}")
        return {"FINISHED"}


class MotiongraphSettings(bpy.types.PropertyGroup):
    curve: PointerProperty(name="Curve", type=bpy.types.Object, poll=lambda self, o: o.type == "CURVE")
    library: StringProperty(name="Library", subtype="DIR_PATH", default="")
    style: StringProperty(name="Style", default="")
    seed: IntProperty(name="Seed", default=0, min=0)
    units: EnumProperty(name="Units", items=_UNIT_ITEMS, default="m")
    last_report: StringProperty(name="Last walk", default="")


class MOTIONGRAPH_PT_panel(bpy.types.Panel):
    bl_label = "Walk Along Curve"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Motiongraph"

    def draw(self, context):
        s = context.scene.motiongraph
        col = self.layout.column()
        for prop in ("curve", "library", "style", "seed", "units"):
            col.prop(s, prop)
        op = col.operator(MOTIONGRAPH_OT_walk_along_curve.bl_idname)
        op.curve = s.curve.name if s.curve else ""
        op.library, op.style, op.seed, op.units = s.library, s.style, s.seed, s.units
        if s.last_report:
            box = col.box()
            for part in s.last_report.split("; "):
                box.label(text=part)


_CLASSES = (MotiongraphPreferences, MotiongraphSettings, MOTIONGRAPH_OT_walk_along_curve, MOTIONGRAPH_PT_panel)


def register():
    for c in _CLASSES:
        bpy.utils.register_class(c)
    bpy.types.Scene.motiongraph = PointerProperty(type=MotiongraphSettings)


def unregister():
    del bpy.types.Scene.motiongraph
    for c in reversed(_CLASSES):
        bpy.utils.unregister_class(c)
