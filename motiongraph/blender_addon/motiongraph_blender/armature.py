"""Build an armature and its action from the BVH that ``motiongraph synth`` writes.

Blender's own BVH importer is not used: Debian's Blender 3.4 opens files with mode 'rU',
which Python 3.11 refuses. This reader takes the hierarchy and frames, makes one bone per
joint (pointing at its first child, roll 0) and keys every frame at once with
``keyframe_points.foreach_set``.

A BVH joint rotates about its parent's axes, with identity frames at rest; a Blender bone
rotates about its own rest frame B. The key for rotation R is B^-1 R B, and for a
translation t (the channel value less the joint's offset) it is B^-1 t.
"""
import math

import bpy
from mathutils import Quaternion, Vector

_AXES = {"X": Vector((1, 0, 0)), "Y": Vector((0, 1, 0)), "Z": Vector((0, 0, 1))}
MAX_FRAMES = 2_000_000
_LINEAR = 1                 # the enum value of interpolation "LINEAR"


class BVHProblem(Exception):
    """A BVH file this importer cannot read; the message says where."""


class _Joint:
    __slots__ = ("name", "parent", "offset", "channels", "end", "children", "column")

    def __init__(self, name, parent):
        self.name, self.parent = name, parent
        self.offset, self.channels, self.end, self.children, self.column = (0.0, 0.0, 0.0), [], None, [], 0


def read_bvh(path):
    """``(joints, frame_time, frames)``: joints in file order, seconds per frame and rows of floats."""
    with open(path, encoding="utf-8") as f:
        text = f.read()
    head, sep, motion = text.partition("MOTION")
    if not sep:
        raise BVHProblem(f"{path}: no MOTION section")
    toks = head.split()
    joints, stack, i, column = [], [], 0, 0
    pending = None
    while i < len(toks):
        t = toks[i]
        if t in ("ROOT", "JOINT"):
            pending = _Joint(toks[i + 1], stack[-1] if stack else None)
            i += 2
        elif t == "End":
            pending = "end"
            i += 2
        elif t == "{":
            if pending == "end":
                stack.append("end")
            else:
                if pending.parent is not None:
                    pending.parent.children.append(pending)
                joints.append(pending)
                stack.append(pending)
            pending = None
            i += 1
        elif t == "}":
            stack.pop()
            i += 1
        elif t == "OFFSET":
            off = tuple(float(v) for v in toks[i + 1:i + 4])
            if stack[-1] == "end":
                stack[-2].end = off
            else:
                stack[-1].offset = off
            i += 4
        elif t == "CHANNELS":
            n = int(toks[i + 1])
            stack[-1].channels = toks[i + 2:i + 2 + n]
            stack[-1].column = column
            column += n
            i += 2 + n
        else:
            i += 1
    if not joints:
        raise BVHProblem(f"{path}: no joints")
    lines = motion.strip().splitlines()
    try:
        n_frames = int(lines[0].split(":")[1])
        frame_time = float(lines[1].split(":")[1])
    except (IndexError, ValueError):
        raise BVHProblem(f"{path}: bad Frames or Frame Time line") from None
    if not 0 < n_frames <= MAX_FRAMES or not 0 < frame_time < 60:
        raise BVHProblem(f"{path}: {n_frames} frames at {frame_time} s each is out of range")
    frames = [[float(v) for v in line.split()] for line in lines[2:2 + n_frames]]
    if len(frames) != n_frames or any(len(r) != column for r in frames):
        raise BVHProblem(f"{path}: expected {n_frames} frames of {column} values")
    return joints, frame_time, frames


def _local_rotation(joint, row):
    q = Quaternion()
    for k, c in enumerate(joint.channels):
        if c.lower().endswith("rotation"):
            q = q @ Quaternion(_AXES[c[0].upper()], math.radians(row[joint.column + k]))
    return q


def _local_translation(joint, row):
    """The channel translation less the offset, or None for a joint with no position channels."""
    vals = {c[0].upper(): row[joint.column + k] for k, c in enumerate(joint.channels)
            if c.lower().endswith("position")}
    if not vals:
        return None
    return Vector((vals.get("X", joint.offset[0]), vals.get("Y", joint.offset[1]),
                   vals.get("Z", joint.offset[2]))) - Vector(joint.offset)


def build_armature(context, path, name, scale=1.0, location=(0.0, 0.0, 0.0)):
    """Make an armature object from the BVH at ``path``, keyed on every frame from 1.

    ``scale`` multiplies the file's units into Blender units; the object is turned by +90
    degrees about X (Y-up to Z-up) and placed at ``location``. Returns the object. Nothing
    is left in the file if reading fails.
    """
    joints, frame_time, frames = read_bvh(path)
    data = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, data)
    try:
        _make_bones(context, obj, joints)
        _key_frames(obj, joints, frames, name)
    except Exception:
        action = obj.animation_data.action if obj.animation_data else None
        bpy.data.objects.remove(obj)
        bpy.data.armatures.remove(data)
        if action is not None:
            bpy.data.actions.remove(action)
        raise
    obj.rotation_euler = (math.pi / 2, 0.0, 0.0)
    obj.scale = (scale, scale, scale)
    obj.location = location
    scene = context.scene
    fps = 1.0 / frame_time
    scene.render.fps = max(1, round(fps))
    scene.render.fps_base = scene.render.fps / fps
    scene.frame_start, scene.frame_end = 1, len(frames)
    scene.frame_set(1)
    return obj


def _make_bones(context, obj, joints):
    context.scene.collection.objects.link(obj)
    prev_active = context.view_layer.objects.active
    context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        heads = {}
        for j in joints:
            base = heads[j.parent.name] if j.parent else Vector((0, 0, 0))
            heads[j.name] = base + Vector(j.offset)
        for j in joints:
            b = obj.data.edit_bones.new(j.name)
            b.head = heads[j.name]
            tail = None
            for c in j.children:
                if (heads[c.name] - b.head).length > 1e-4:
                    tail = heads[c.name]
                    break
            if tail is None and j.end is not None and Vector(j.end).length > 1e-4:
                tail = b.head + Vector(j.end)
            if tail is None:
                up = (b.head - heads[j.parent.name]) if j.parent else Vector((0, 1, 0))
                tail = b.head + (up.normalized() if up.length > 1e-4 else Vector((0, 1, 0))) * 0.05
            b.tail = tail
            b.roll = 0.0
            if j.parent is not None:
                b.parent = obj.data.edit_bones[j.parent.name]
                b.use_connect = False
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
        context.view_layer.objects.active = prev_active


def _key_frames(obj, joints, frames, name):
    action = bpy.data.actions.new(name)
    obj.animation_data_create().action = action
    n = len(frames)
    xs = [float(f + 1) for f in range(n)]
    for j in joints:
        rest = obj.data.bones[j.name].matrix_local.to_quaternion()
        rest_inv = rest.inverted()
        pb = obj.pose.bones[j.name]
        pb.rotation_mode = "QUATERNION"
        quats, prev = [], None
        for row in frames:
            q = rest_inv @ _local_rotation(j, row) @ rest
            if prev is not None and q.dot(prev) < 0:
                q.negate()              # one hemisphere, so keys interpolate the short way
            quats.append(q)
            prev = q
        _fcurves(action, j.name, "rotation_quaternion", xs, [tuple(q) for q in quats])
        trans = [_local_translation(j, row) for row in frames]
        if trans[0] is not None and any(t.length > 1e-7 for t in trans):
            _fcurves(action, j.name, "location", xs, [tuple(rest_inv @ t) for t in trans])


def _fcurves(action, bone, prop, xs, values):
    path = f'pose.bones["{bone}"].{prop}'
    for k in range(len(values[0])):
        fc = action.fcurves.new(path, index=k, action_group=bone)
        fc.keyframe_points.add(len(xs))
        co = [0.0] * (2 * len(xs))
        co[0::2] = xs
        co[1::2] = [v[k] for v in values]
        fc.keyframe_points.foreach_set("co", co)
        fc.keyframe_points.foreach_set("interpolation", [_LINEAR] * len(xs))
        fc.update()
