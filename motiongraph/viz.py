"""Pictures of motion: a top-down view of the ground path, the target curve and the
footplants, and a strip of stick figures in perspective (matplotlib, the ``viz`` extra).

Rendering uses the non-interactive Agg backend and writes files atomically.
"""
from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from .errors import MotionGraphError
from .util import atomic_write_bytes

__all__ = ["available", "render_png", "render_gif", "viewer_html", "write_viewer"]


def available() -> bool:
    try:
        import matplotlib  # noqa: F401
        return True
    except ImportError:
        return False


def _plt():
    try:
        import matplotlib
        matplotlib.use("Agg", force=True)
        import matplotlib.pyplot as plt
        return plt
    except ImportError:
        raise MotionGraphError("pictures need matplotlib: pip install 'motiongraph[viz]'") from None


def _bones(skeleton):
    return [(int(p), j) for j, p in enumerate(skeleton.parents) if p >= 0 and j > skeleton.root
            or (p >= 0 and j == skeleton.root and p > 0)]


def _project(points, eye_yaw: float, eye_pitch: float = 0.35, distance: float = 6.0):
    """A simple perspective projection of (..., 3) points seen from a camera on a circle."""
    c, s = np.cos(eye_yaw), np.sin(eye_yaw)
    x = c * points[..., 0] - s * points[..., 2]
    zc = s * points[..., 0] + c * points[..., 2]
    y = points[..., 1]
    cp, sp = np.cos(eye_pitch), np.sin(eye_pitch)
    yy = cp * y - sp * zc
    depth = sp * y + cp * zc + distance
    f = distance / np.maximum(depth, 0.1)
    return np.stack([x * f, yy * f], axis=-1)


def render_png(motion, out, *, target=None, footplants=None, frames: int = 8, size=(1200, 800), title=None) -> Path:
    """Top-down path (with ``target`` and footplants) above a strip of ``frames`` poses."""
    plt = _plt()
    fp = _plants(motion) if footplants is None else footplants
    P = motion.positions
    root = motion.skeleton.root
    dpi = 100
    fig = plt.figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
    ax = fig.add_axes([0.06, 0.36, 0.9, 0.58])
    if target is not None:
        tp = target.sample(0.05)
        ax.plot(tp[:, 0], tp[:, 1], color="#999999", lw=4, alpha=0.6, label="target")
    ax.plot(P[:, root, 0], P[:, root, 2], color="#1f5fbf", lw=1.2, label="root")
    colours = {"left": "#d62728", "right": "#2ca02c"}
    for f, (leg, role) in enumerate(zip(fp.legs, fp.roles)):
        if role != "toe":
            continue
        c = fp.contacts[:, f]
        pts = P[c, fp.joints[f]]
        ax.scatter(pts[:, 0], pts[:, 2], s=4, color=colours[leg], label=f"{leg} toe planted")
    ax.set_aspect("equal", adjustable="datalim")
    ax.invert_xaxis()  # seen from above (Y up, right-handed): +X points left when +Z is up
    ax.set_xlabel("x (m), seen from above")
    ax.set_ylabel("z (m)")
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title or motion.name or "motion")
    strip = fig.add_axes([0.02, 0.02, 0.96, 0.3])
    strip.set_axis_off()
    idx = np.linspace(0, motion.num_frames - 1, max(1, frames)).astype(int)
    bones = _bones(motion.skeleton)
    for n, t in enumerate(idx):
        pose = P[t] - np.array([P[t, root, 0], 0.0, P[t, root, 2]])
        q = _project(pose, eye_yaw=0.6) + np.array([n * 1.6, 0.0])
        for a, b in bones:
            strip.plot(q[[a, b], 0], q[[a, b], 1], color="#333333", lw=1.5)
        strip.text(n * 1.6, -0.25, f"{t / motion.fps:.1f} s", ha="center", fontsize=7)
    strip.set_aspect("equal")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    return atomic_write_bytes(out, buf.getvalue())


def render_gif(motion, out, *, target=None, fps: float = 15.0, size=(480, 360), max_seconds: float | None = None) -> Path:
    """A stick-figure animation with a ground grid and the path trail.

    Frames are drawn with Pillow (a matplotlib dependency) directly, a few milliseconds
    each; ``.gif`` is written by Pillow, ``.mp4`` by piping the frames to ``ffmpeg`` when it
    is installed.
    """
    try:
        from PIL import Image, ImageDraw
    except ImportError:
        raise MotionGraphError("animations need Pillow: pip install 'motiongraph[viz]'") from None
    suffix = Path(out).suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise MotionGraphError(f"animations are .gif or .mp4, not {suffix or 'no extension'}")
    import shutil
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise MotionGraphError("mp4 needs ffmpeg on the PATH; write a .gif instead")
    P = motion.positions
    root = motion.skeleton.root
    step = max(1, int(round(motion.fps / fps)))
    idx = np.arange(0, motion.num_frames, step)
    if max_seconds is not None:
        idx = idx[idx < max_seconds * motion.fps]
    bones = _bones(motion.skeleton)
    W, H = size
    scale = min(W, H) / 2.2

    def to_px(q):
        return np.stack([W / 2 + q[..., 0] * scale, H * 0.8 - q[..., 1] * scale], axis=-1)

    g = np.arange(-5, 6, 1.0)
    tp = target.sample(0.1) if target is not None else None
    frames = []
    for t in idx:
        centre = np.array([P[t, root, 0], 0.0, P[t, root, 2]])
        img = Image.new("RGB", (W, H), (246, 246, 242))
        d = ImageDraw.Draw(img)
        off = centre[[0, 2]] % 1.0
        for v in g:
            for a, b in (([v - off[0], 0, -5], [v - off[0], 0, 5]), ([-5, 0, v - off[1]], [5, 0, v - off[1]])):
                seg = to_px(_project(np.array([a, b]), 0.6))
                d.line([tuple(seg[0]), tuple(seg[1])], fill=(210, 210, 204), width=1)
        if tp is not None:
            tq = to_px(_project(np.stack([tp[:, 0], np.zeros(len(tp)), tp[:, 1]], -1) - centre, 0.6))
            d.line([tuple(p) for p in tq], fill=(160, 160, 160), width=3)
        trail = P[:t + 1:max(1, step), root] * np.array([1, 0, 1]) - centre
        if len(trail) > 1:
            d.line([tuple(p) for p in to_px(_project(trail, 0.6))], fill=(31, 95, 191), width=2)
        q = to_px(_project(P[t] - centre, 0.6))
        for a, b in bones:
            d.line([tuple(q[a]), tuple(q[b])], fill=(30, 30, 30), width=3)
        frames.append(img)
    if not frames:
        raise MotionGraphError("no frames to animate")
    import io
    if suffix == ".gif":
        buf = io.BytesIO()
        frames[0].save(buf, format="GIF", save_all=True, append_images=frames[1:], duration=int(round(1000 / fps)),
                       loop=0, optimize=False)
        return atomic_write_bytes(out, buf.getvalue())
    import subprocess
    import tempfile
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir) / "anim.mp4"
        cmd = ["ffmpeg", "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{W}x{H}",
               "-r", f"{fps:g}", "-i", "-", "-pix_fmt", "yuv420p", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", str(tmp)]
        proc = subprocess.run(cmd, input=b"".join(f.tobytes() for f in frames), capture_output=True)
        if proc.returncode != 0:
            raise MotionGraphError(f"ffmpeg failed: {proc.stderr.decode(errors='replace').strip()[:200]}")
        return atomic_write_bytes(out, tmp.read_bytes())


def _plants(motion):
    """The motion's detected footplants, or none where its feet are not found (a picture
    of a rig whose legs the names do not give is still a picture)."""
    from .constraints import Footplants, detect_footplants
    from .errors import SkeletonError
    try:
        return detect_footplants(motion)
    except SkeletonError:
        return Footplants(np.zeros(0, dtype=int), (), (), np.zeros((motion.num_frames, 0), dtype=bool), motion.fps)


def viewer_html(motion, *, target=None, footplants=None) -> str:
    """A self-contained HTML page (no network, everything inlined) playing the motion as a
    3D stick figure on a canvas: orbit camera, play/pause, time slider, ground path and
    footplants."""
    import base64
    import json as _json
    from importlib import resources
    fp = _plants(motion) if footplants is None else footplants
    P = np.asarray(motion.positions, dtype=np.float32)
    planted = [[int(j) for j in fp.joints[fp.contacts[t]]] for t in range(motion.num_frames)]
    marks = []
    for f in range(len(fp.joints)):
        if fp.roles[f] != "toe":
            continue
        from .constraints import runs
        for a, b in runs(fp.contacts[:, f]):
            marks.append([int((a + b) // 2), int(fp.joints[f])])
    marks.sort()
    data = {
        "name": motion.name or "motion", "frames": motion.num_frames, "joints": motion.skeleton.num_joints,
        "fps": motion.fps, "parents": [int(p) for p in motion.skeleton.parents], "root": motion.skeleton.root,
        "positions": base64.b64encode(P.tobytes()).decode("ascii"), "contacts": planted, "plant_marks": marks,
        "plants": len(fp.plants()), "centre": [float(v) for v in P[:, motion.skeleton.root].mean(axis=0)],
        "target": target.sample(0.1).round(4).tolist() if target is not None else None,
    }
    template = resources.files("motiongraph").joinpath("static/viewer.html").read_text()
    payload = _json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    return template.replace("__DATA__", payload)


def write_viewer(motion, out, *, target=None, footplants=None) -> Path:
    """Write :func:`viewer_html` to ``out`` atomically."""
    from .util import atomic_write_text
    return atomic_write_text(out, viewer_html(motion, target=target, footplants=footplants))
