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
    from .constraints import detect_footplants
    fp = detect_footplants(motion) if footplants is None else footplants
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
    ax.set_xlabel("x (m)")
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
    """A stick-figure animation with a ground grid and the path trail (Pillow writer)."""
    plt = _plt()
    from matplotlib import animation
    P = motion.positions
    root = motion.skeleton.root
    step = max(1, int(round(motion.fps / fps)))
    idx = np.arange(0, motion.num_frames, step)
    if max_seconds is not None:
        idx = idx[idx < max_seconds * motion.fps]
    bones = _bones(motion.skeleton)
    dpi = 80
    fig = plt.figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
    ax = fig.add_axes([0, 0, 1, 1])
    ax.set_axis_off()
    lines = [ax.plot([], [], color="#222222", lw=2)[0] for _ in bones]
    trail, = ax.plot([], [], color="#1f5fbf", lw=1)
    grid = [ax.plot([], [], color="#cccccc", lw=0.6)[0] for _ in range(22)]
    tline = None
    if target is not None:
        tline, = ax.plot([], [], color="#999999", lw=2, alpha=0.7)
    ax.set_xlim(-2.4, 2.4)
    ax.set_ylim(-1.2, 2.4)

    def draw(t):
        centre = np.array([P[t, root, 0], 0.0, P[t, root, 2]])
        q = _project(P[t] - centre, eye_yaw=0.6)
        for ln, (a, b) in zip(lines, bones):
            ln.set_data(q[[a, b], 0], q[[a, b], 1])
        tr = P[:t + 1, root] * np.array([1, 0, 1]) - centre
        tq = _project(tr, eye_yaw=0.6)
        trail.set_data(tq[:, 0], tq[:, 1])
        g = np.arange(-5, 6, 1.0)
        for n, v in enumerate(g):
            a = np.array([[v - centre[0] % 1, 0, -5], [v - centre[0] % 1, 0, 5]])
            b = np.array([[-5, 0, v - centre[2] % 1], [5, 0, v - centre[2] % 1]])
            grid[2 * n].set_data(*_project(a, 0.6).T)
            grid[2 * n + 1].set_data(*_project(b, 0.6).T)
        if tline is not None:
            tp = target.sample(0.1)
            tp3 = np.stack([tp[:, 0], np.zeros(len(tp)), tp[:, 1]], -1) - centre
            tline.set_data(*_project(tp3, 0.6).T)
        return lines

    anim = animation.FuncAnimation(fig, draw, frames=list(idx), blit=False)
    suffix = Path(out).suffix.lower()
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d) / f"anim{suffix}"
        if suffix == ".gif":
            anim.save(tmp, writer=animation.PillowWriter(fps=fps))
        else:
            if not animation.writers.is_available("ffmpeg"):
                plt.close(fig)
                raise MotionGraphError("mp4 needs ffmpeg; write a .gif instead")
            anim.save(tmp, writer=animation.FFMpegWriter(fps=fps))
        plt.close(fig)
        return atomic_write_bytes(out, tmp.read_bytes())


def viewer_html(motion, *, target=None, footplants=None) -> str:
    """A self-contained HTML page (no network, everything inlined) playing the motion as a
    3D stick figure on a canvas: orbit camera, play/pause, time slider, ground path and
    footplants."""
    import base64
    import json as _json
    from importlib import resources
    from .constraints import detect_footplants
    fp = detect_footplants(motion) if footplants is None else footplants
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
