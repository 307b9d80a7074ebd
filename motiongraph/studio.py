"""Studio: interactive path editing in the browser (``pip install 'motiongraph[studio]'``).

``motiongraph studio [CLIP.bvh ...] [--library DIR] [--port N]`` serves a page on
127.0.0.1. Edit mode: the clip plays as a 3D figure over its fitted path; the path's
control points are handles to drag, and while dragging the edited motion (arc-length or
time timing, footplants cleaned at the chosen instant) updates continuously. Follow
mode: draw a curve and the library synthesises a walk along it. Results are exported as
BVH and the path as JSON into the output folder.

The server keeps each open clip's factored form (path + residual, plants, anchors), so a
drag update costs one edit and one constraint solve (Gleicher 2001 was built for this).

Safety: binds to loopback unless told otherwise; refuses (403) requests whose ``Host`` or
``Origin`` is not this server, so a web page the user visits cannot drive it; reads and
writes files only inside the folders given on the command line (``..``, absolute paths
and links that leave them are refused); validates every request (400 with a message) and
keeps serving; writes files atomically.
"""
from __future__ import annotations

import asyncio
import base64
import json
import math
import secrets
import time
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from .errors import MotionGraphError

__all__ = ["Studio", "make_app", "serve", "StudioError"]

MAX_BODY = 1 << 20          # bytes
MAX_CONTROL_POINTS = 200
MAX_CURVE_POINTS = 5000
MAX_COORD = 10_000.0        # metres
MAX_SESSIONS = 32
MAX_SYNTH_LENGTH = 2000.0    # metres of curve the studio synthesises


class StudioError(MotionGraphError):
    """A request the studio refuses (HTTP status in ``status``)."""

    def __init__(self, message: str, status: int = 400):
        super().__init__(message)
        self.status = status


def _b64(a: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype=np.float32).tobytes()).decode("ascii")


def _points(value, name: str, *, min_len: int, max_len: int) -> np.ndarray:
    if not isinstance(value, list):
        raise StudioError(f"{name} must be a list of [x, z] pairs")
    if not min_len <= len(value) <= max_len:
        raise StudioError(f"{name} needs {min_len} to {max_len} points, got {len(value)}")
    out = np.empty((len(value), 2))
    for n, p in enumerate(value):
        if not (isinstance(p, list) and len(p) == 2 and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                           for v in p)):
            raise StudioError(f"{name}[{n}] must be [x, z] numbers")
        if not all(math.isfinite(v) and abs(v) <= MAX_COORD for v in p):
            raise StudioError(f"{name}[{n}] must be finite and within {MAX_COORD:g} m")
        out[n] = p
    return out


def _choice(body, key, options, default):
    v = body.get(key, default)
    if v not in options:
        raise StudioError(f"{key} must be one of {', '.join(options)}, got {v!r}")
    return v


@dataclass
class _Session:
    name: str
    source: Path
    factored: object
    footplants: object
    history: list = field(default_factory=list)
    last: object = None
    last_path: object = None


class Studio:
    """The studio's state: allowed folders, open clips, the library for follow mode."""

    def __init__(self, clips=(), *, roots=(), out_dir=None, library=None):
        roots = [Path(r).resolve() for r in roots]
        for c in clips:
            roots.append(Path(c).resolve().parent)
        self.roots = list(dict.fromkeys(roots))
        self.out_dir = Path(out_dir).resolve() if out_dir else (self.roots[0] if self.roots else Path.cwd().resolve())
        if self.out_dir not in self.roots:
            self.roots.append(self.out_dir)
        self.clips = [Path(c).resolve() for c in clips]
        self.library = library
        self.sessions: dict[str, _Session] = {}

    # -- files ------------------------------------------------------------------------
    def confine(self, name: str, *, must_exist: bool = True) -> Path:
        """The file ``name`` (relative to an allowed folder) or a 403."""
        if not isinstance(name, str) or not name or len(name) > 400 or "\x00" in name:
            raise StudioError("file name must be a short relative path", 400)
        p = Path(name)
        if p.is_absolute() or ".." in p.parts:
            raise StudioError(f"{name!r}: absolute paths and '..' are refused", 403)
        for root in self.roots:
            cand = root / p
            try:
                real = cand.resolve(strict=must_exist)
            except (OSError, RuntimeError):
                continue
            if real.is_relative_to(root) and (not must_exist or real.is_file()):
                return real
            if cand.exists() or cand.is_symlink():  # a link (or ..) that resolves outside
                raise StudioError(f"{name!r}: leaves the allowed folders", 403)
        raise StudioError(f"{name!r}: no such file in the allowed folders", 404)

    def list_clips(self) -> list:
        out = []
        for root in self.roots:
            for f in sorted(root.glob("*.bvh")):
                try:
                    if f.resolve().is_relative_to(root):
                        out.append(str(f.relative_to(root)))
                except OSError:
                    continue
        return sorted(dict.fromkeys(out))

    # -- editing ------------------------------------------------------------------------
    def open(self, body: dict) -> dict:
        from . import bvh
        from .constraints import footplants_for
        from .edit import factor
        path = self.confine(body.get("clip", ""))
        knots = body.get("knots")
        if knots is not None and not (isinstance(knots, int) and 1 <= knots <= 100):
            raise StudioError("knots must be a whole number from 1 to 100")
        m = bvh.read(path)
        if m.num_frames > 20000:
            raise StudioError(f"{path.name}: {m.num_frames} frames is more than the studio edits live (20000)")
        f = factor(m, knots=knots)
        fp = footplants_for(m, path)
        sid = self._add_session(_Session(path.name, path, f, fp))
        p = f.path
        return {"session": sid, "name": path.name, "frames": m.num_frames, "fps": m.fps,
                "joints": m.skeleton.num_joints, "parents": [int(x) for x in m.skeleton.parents],
                "root": m.skeleton.root, "positions": _b64(m.positions),
                "contacts": [[int(j) for j in fp.joints[fp.contacts[t]]] for t in range(m.num_frames)],
                "control_points": p.control_points.tolist(), "domain": list(p.domain),
                "path": p.sample(0.1).tolist()}

    def _session(self, body) -> _Session:
        sid = body.get("session")
        if not isinstance(sid, str) or not 0 < len(sid) <= 64:
            raise StudioError("session must be the id a previous open or synth returned")
        s = self.sessions.get(sid)
        if s is None:
            raise StudioError("unknown session: open a clip first", 404)
        return s

    def _add_session(self, session: _Session) -> str:
        """Keep at most MAX_SESSIONS open (the oldest is dropped), return the new id."""
        while len(self.sessions) >= MAX_SESSIONS:
            self.sessions.pop(next(iter(self.sessions)))
        sid = secrets.token_hex(8)
        self.sessions[sid] = session
        return sid

    def edit(self, body: dict) -> dict:
        from .edit import apply_path
        from .path import Path as CurvePath
        from .solve import edit_with_constraints
        t0 = time.perf_counter()
        s = self._session(body)
        base = s.factored.path
        if body.get("straighten"):
            new = base.straightened()
        else:
            cp = _points(body.get("control_points"), "control_points", min_len=4, max_len=MAX_CONTROL_POINTS)
            if len(cp) != len(base.control_points):
                raise StudioError(f"control_points: the path has {len(base.control_points)}, got {len(cp)}")
            new = CurvePath(control_points=cp, domain=base.domain)
        timing = _choice(body, "timing", ("arclength", "time"), "arclength")
        instant = _choice(body, "instant", ("begin", "middle", "end"), "middle")
        clean = body.get("constraints", True)
        if not isinstance(clean, bool):
            raise StudioError("constraints must be true or false")
        if clean:
            r = edit_with_constraints(s.factored, new, timing=timing, instant=instant, footplants=s.footplants)
            motion, err = r.motion, r.max_error
        else:
            motion, err = apply_path(s.factored, new, timing=timing), None
        pos = motion.positions
        s.last, s.last_path = motion, new
        ms = 1000 * (time.perf_counter() - t0)
        return {"positions": _b64(pos), "control_points": new.control_points.tolist(),
                "path": new.sample(0.1).tolist(), "server_ms": ms,
                "constraint_error_mm": None if err is None else 1000 * err}

    def synth(self, body: dict) -> dict:
        from .path import Path as CurvePath
        from .synth import synthesize
        if self.library is None:
            from .library import cached
            self.library = cached()[0]
        pts = _points(body.get("points"), "points", min_len=2, max_len=MAX_CURVE_POINTS)
        # limits first, before any work (the lock serialises every endpoint)
        if float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1))) > MAX_SYNTH_LENGTH:
            raise StudioError(f"the curve is longer than {MAX_SYNTH_LENGTH / 1000:g} km; draw a shorter one")
        seed = body.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2 ** 32:
            raise StudioError("seed must be a whole number from 0 to 4294967295")
        try:
            curve = CurvePath.from_polyline(pts)
        except MotionGraphError as e:
            raise StudioError(str(e)) from None
        motion, report = synthesize(self.library, curve, seed=seed)
        from .constraints import detect_footplants
        fp = detect_footplants(motion)
        from .edit import factor
        sid = self._add_session(_Session("synthesized.bvh", self.out_dir / "synthesized.bvh", factor(motion), fp,
                                         last=motion, last_path=curve))
        return {"session": sid, "frames": motion.num_frames, "fps": motion.fps, "joints": motion.skeleton.num_joints,
                "parents": [int(x) for x in motion.skeleton.parents], "root": motion.skeleton.root,
                "positions": _b64(motion.positions),
                "contacts": [[int(j) for j in fp.joints[fp.contacts[t]]] for t in range(motion.num_frames)],
                "path": curve.sample(0.1).tolist(),
                "report": {k: report[k] for k in ("frames", "seconds", "path_deviation_m", "footplant_drift_cm",
                                                  "max_accel_m_s2", "time_s")}}

    def export(self, body: dict) -> dict:
        from . import bvh
        from .util import atomic_write_text
        s = self._session(body)
        name = body.get("name", "")
        if not isinstance(name, str) or not name or "/" in name or "\\" in name or name.startswith(".") \
                or len(name) > 100 or not all(c.isalnum() or c in "-_." for c in name):
            raise StudioError("name must be a plain file name (letters, digits, - _ .)")
        motion = s.last if s.last is not None else s.factored.motion
        path = s.last_path if s.last_path is not None else s.factored.path
        stem = name[:-4] if name.endswith(".bvh") else name
        # never overwrite: an existing export keeps its name and this one is numbered
        base, n = stem, 1
        while (self.out_dir / f"{stem}.bvh").exists() or (self.out_dir / f"{stem}.path.json").exists() \
                or (self.out_dir / f"{stem}.bvh").is_symlink() or (self.out_dir / f"{stem}.path.json").is_symlink():
            n += 1
            if n > 999:
                raise StudioError(f"{base}: 999 exports of this name already; choose another name", 409)
            stem = f"{base}-{n}"
        out_bvh = self.out_dir / f"{stem}.bvh"
        out_json = self.out_dir / f"{stem}.path.json"
        bvh.write(motion, out_bvh)
        data = path.to_json()
        data["source"] = s.name
        atomic_write_text(out_json, json.dumps(data, indent=1) + "\n")
        return {"bvh": str(out_bvh), "path": str(out_json), "renamed": stem != base,
                "message": f"saved as {stem}" + (f" ({base} exists already)" if stem != base else "")}


def make_app(studio: Studio, *, host: str = "127.0.0.1", port: int = 8765):
    """The aiohttp application serving ``studio``."""
    try:
        from aiohttp import web
    except ImportError:
        raise MotionGraphError("the studio needs aiohttp: pip install 'motiongraph[studio]'") from None
    page = resources.files("motiongraph").joinpath("static/studio.html").read_text()

    def allowed_hosts(request):
        # the port this connection actually reached, never the one the request claims
        sock = request.transport.get_extra_info("sockname") if request.transport is not None else None
        p = sock[1] if sock and len(sock) > 1 else port
        return {f"127.0.0.1:{p}", f"localhost:{p}", f"[::1]:{p}", f"{host}:{p}"}

    @web.middleware
    async def guard(request, handler):
        hosts = allowed_hosts(request)
        if request.headers.get("Host", "") not in hosts:
            return web.json_response({"error": "foreign Host refused"}, status=403)
        origin = request.headers.get("Origin")
        origins = {f"http://{h}" for h in hosts}
        if origin is not None and origin not in origins:
            return web.json_response({"error": "foreign Origin refused"}, status=403)
        if request.method not in ("GET", "HEAD") and origin is None:
            return web.json_response({"error": "a request that changes state needs this page's Origin"}, status=403)
        try:
            return await handler(request)
        except StudioError as e:
            return web.json_response({"error": str(e)}, status=e.status)
        except MotionGraphError as e:
            return web.json_response({"error": str(e)}, status=400)
        except web.HTTPException:
            raise
        except Exception as e:  # the server keeps serving
            return web.json_response({"error": f"internal error: {type(e).__name__}: {e}"}, status=500)

    async def body_of(request) -> dict:
        if request.content_length is not None and request.content_length > MAX_BODY:
            raise StudioError(f"request body over {MAX_BODY} bytes", 413)
        try:
            raw = await request.read()     # the whole body, however many writes it comes in
        except web.HTTPRequestEntityTooLarge:
            raise StudioError(f"request body over {MAX_BODY} bytes", 413) from None
        if len(raw) > MAX_BODY:
            raise StudioError(f"request body over {MAX_BODY} bytes", 413)
        try:
            body = json.loads(raw.decode("utf-8"), parse_constant=lambda c: (_ for _ in ()).throw(
                StudioError(f"{c} is not allowed")))
        except (UnicodeDecodeError, json.JSONDecodeError) as e:
            raise StudioError(f"malformed JSON: {e}") from None
        except RecursionError:
            raise StudioError("JSON nested too deeply") from None
        if not isinstance(body, dict):
            raise StudioError("the request body must be a JSON object")
        return body

    lock = asyncio.Lock()

    def endpoint(fn):
        async def handler(request):
            body = await body_of(request)
            async with lock:  # one computation at a time; numpy releases the GIL inside
                result = await asyncio.get_running_loop().run_in_executor(None, fn, body)
            return web.json_response(result, dumps=lambda o: json.dumps(o, separators=(",", ":")))
        return handler

    async def index(request):
        return web.Response(text=page, content_type="text/html",
                            headers={"Content-Security-Policy": "default-src 'self'; script-src 'unsafe-inline' 'self'; "
                                                                "style-src 'unsafe-inline'; connect-src 'self'",
                                     "X-Frame-Options": "DENY"})

    async def no_icon(request):
        return web.Response(status=204)

    async def clips(request):
        return web.json_response({"clips": studio.list_clips(), "out": str(studio.out_dir)})

    app = web.Application(middlewares=[guard], client_max_size=MAX_BODY)
    app.router.add_get("/", index)
    app.router.add_get("/api/clips", clips)
    app.router.add_get("/favicon.ico", no_icon)
    app.router.add_post("/api/open", endpoint(studio.open))
    app.router.add_post("/api/edit", endpoint(studio.edit))
    app.router.add_post("/api/synth", endpoint(studio.synth))
    app.router.add_post("/api/export", endpoint(studio.export))
    return app


def free_port(host: str = "127.0.0.1") -> int:
    """A port free on ``host`` now (what ``--port 0`` asks for), so the address printed, opened
    and checked against requests' Host headers is the one served."""
    import socket
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def serve(studio: Studio, *, host: str = "127.0.0.1", port: int = 8765, open_browser: bool = True):
    from aiohttp import web
    port = free_port(host) if port == 0 else port
    app = make_app(studio, host=host, port=port)
    url = f"http://{'127.0.0.1' if host in ('127.0.0.1', '0.0.0.0') else host}:{port}/"
    print(f"motiongraph studio on {url} (Ctrl-C to stop); saving into {studio.out_dir}")
    if open_browser:
        import webbrowser
        try:
            webbrowser.open(url)
        except Exception:
            pass
    web.run_app(app, host=host, port=port, print=None)
