"""The studio server: every refusal, the edit round trip, exports, and a browser drag."""
from __future__ import annotations

import asyncio
import base64
import contextlib
import json
import os
import shutil
import socket
import threading
import time

import numpy as np
import pytest

aiohttp = pytest.importorskip("aiohttp", reason="aiohttp is not installed (the studio extra)")
from aiohttp.test_utils import TestClient, TestServer  # noqa: E402

import motiongraph as mg  # noqa: E402
from motiongraph.resources import shipped_clip  # noqa: E402
from motiongraph.studio import Studio, free_port, make_app  # noqa: E402

CLIP = "dataset-2_walk_normal_003"


@pytest.fixture()
def folders(tmp_path):
    clips = tmp_path / "clips"
    clips.mkdir()
    shutil.copy(shipped_clip(CLIP), clips / f"{CLIP}.bvh")
    secret = tmp_path / "secret"
    secret.mkdir()
    shutil.copy(shipped_clip(CLIP), secret / "private.bvh")
    os.symlink(secret / "private.bvh", clips / "link.bvh")
    out = tmp_path / "out"
    out.mkdir()
    return clips, secret, out


def run(coro):
    return asyncio.run(coro)


async def _client(studio, origin=True):
    port = free_port()
    headers = {"Origin": f"http://127.0.0.1:{port}"} if origin else {}
    client = TestClient(TestServer(make_app(studio), host="127.0.0.1", port=port), headers=headers)
    await client.start_server()
    return client


def _decode(b64):
    return np.frombuffer(base64.b64decode(b64), np.float32)


def test_refusals_and_the_server_keeps_serving(folders):
    clips, secret, out = folders
    studio = Studio([], roots=[clips], out_dir=out)

    async def go():
        c = await _client(studio)
        try:
            r = await c.get("/api/clips", headers={"Host": "evil.example:80"})
            assert r.status == 403
            r = await c.post("/api/open", json={"clip": f"{CLIP}.bvh"}, headers={"Origin": "http://evil.example"})
            assert r.status == 403
            for name, code in [("../secret/private.bvh", 403), (str(secret / "private.bvh"), 403),
                               ("link.bvh", 403), ("nothing.bvh", 404), ("", 400)]:
                r = await c.post("/api/open", json={"clip": name})
                assert r.status == code, (name, r.status, await r.text())
                assert "error" in await r.json()
            r = await c.post("/api/open", data=b"{not json", headers={"Content-Type": "application/json"})
            assert r.status == 400 and "malformed JSON" in (await r.json())["error"]
            r = await c.post("/api/open", data=b"[1, 2]")
            assert r.status == 400
            r = await c.post("/api/open", data=b"x" * (2 << 20))
            assert r.status == 413
            r = await c.post("/api/open", json={"clip": f"{CLIP}.bvh"})
            assert r.status == 200
            opened = await r.json()
            sid, cp = opened["session"], opened["control_points"]
            bad_cps = [
                ('{"session": "%s", "control_points": [[NaN, 0]]}' % sid, "NaN"),
                (json.dumps({"session": sid, "control_points": [[1e9, 0]] * len(cp)}), "within"),
                (json.dumps({"session": sid, "control_points": [[0, 0]] * 500}), "points"),
                (json.dumps({"session": sid, "control_points": [[0, 0]] * (len(cp) - 1)}), "the path has"),
                (json.dumps({"session": sid, "control_points": cp, "timing": "fast"}), "timing"),
                (json.dumps({"session": sid, "control_points": [["a", 0]] * len(cp)}), "numbers"),
                (json.dumps({"session": "nope", "control_points": cp}), "unknown session"),
            ]
            for body, words in bad_cps:
                r = await c.post("/api/edit", data=body.encode())
                assert r.status in (400, 404), (body[:60], r.status)
                assert words in (await r.json())["error"]
            for name in ["../x", "a/b", ".hidden", "", "x" * 200]:
                r = await c.post("/api/export", json={"session": sid, "name": name})
                assert r.status == 400, name
            r = await c.post("/api/synth", json={"points": [[0, 0]]})
            assert r.status == 400
            # still serving
            r = await c.get("/api/clips")
            assert r.status == 200 and f"{CLIP}.bvh" in (await r.json())["clips"]
            assert "link.bvh" not in (await r.json())["clips"]
        finally:
            await c.close()

    run(go())
    assert list(out.iterdir()) == []


def test_edit_round_trip_and_export(folders):
    clips, _, out = folders
    studio = Studio([], roots=[clips], out_dir=out)
    original = mg.read_bvh(clips / f"{CLIP}.bvh")

    async def go():
        c = await _client(studio)
        try:
            opened = await (await c.post("/api/open", json={"clip": f"{CLIP}.bvh"})).json()
            sid, cp = opened["session"], opened["control_points"]
            same = await (await c.post("/api/edit", json={"session": sid, "control_points": cp,
                                                          "constraints": False})).json()
            pos = _decode(same["positions"]).reshape(original.positions.shape)
            assert np.abs(pos - original.positions).max() < 1e-4  # the identity edit
            moved = [list(p) for p in cp]
            moved[len(cp) // 2][0] += 1.0
            r = await (await c.post("/api/edit", json={"session": sid, "control_points": moved,
                                                       "instant": "begin"})).json()
            assert r["constraint_error_mm"] < 10.0
            assert np.abs(_decode(r["positions"]).reshape(pos.shape) - pos).max() > 0.1
            st = await (await c.post("/api/edit", json={"session": sid, "straighten": True})).json()
            assert len(st["control_points"]) == len(cp)
            saved = await (await c.post("/api/export", json={"session": sid, "name": "curved"})).json()
            return saved
        finally:
            await c.close()

    saved = run(go())
    assert sorted(p.name for p in out.iterdir()) == ["curved.bvh", "curved.path.json"]
    assert mg.read_bvh(saved["bvh"]).num_frames == original.num_frames
    assert json.loads((out / "curved.path.json").read_text())["format"] == "motiongraph-path"


@contextlib.contextmanager
def _serving(studio):
    """The studio served on a free loopback port from a thread; yields the port."""
    port = free_port()
    loop = asyncio.new_event_loop()
    box = {}

    def serve():
        asyncio.set_event_loop(loop)
        runner = aiohttp.web.AppRunner(make_app(studio, port=port))
        loop.run_until_complete(runner.setup())
        loop.run_until_complete(aiohttp.web.TCPSite(runner, "127.0.0.1", port).start())
        box["r"] = runner
        loop.run_forever()

    threading.Thread(target=serve, daemon=True).start()
    for _ in range(100):
        if "r" in box:
            break
        time.sleep(0.05)
    try:
        yield port
    finally:
        loop.call_soon_threadsafe(loop.stop)


def test_studio_in_a_real_browser(folders):
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed (test extra)")
    from test_viz import _chromium
    exe = _chromium()
    if exe is None:
        pytest.skip("no chromium here and it cannot be installed (not root or no apt-get)")
    clips, _, out = folders
    studio = Studio([], roots=[clips], out_dir=out)
    errors = []
    with _serving(studio) as port, sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=exe, args=[
            "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync"])
        page = browser.new_page(viewport={"width": 1000, "height": 640})   # its own CSP in force
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(f"http://127.0.0.1:{port}/")
        page.wait_for_function("() => window.studioReady === true")
        page.select_option("#clip", f"{CLIP}.bvh")
        page.click("#open")
        page.wait_for_function("() => document.getElementById('status').textContent.includes('Drag a handle')")
        page.click("#play")  # pause, so screenshots differ only by the edit
        before = page.locator("#top").screenshot()
        box = page.locator("#plan").bounding_box()
        # a handle's position: the handles are the only pixels drawn in their yellow
        hx, hy = page.evaluate("""() => {
            const plan = document.getElementById('plan');
            const ctx = plan.getContext('2d');
            const d = ctx.getImageData(0, 0, plan.width, plan.height).data;
            let best = null;
            for (let y = 0; y < plan.height; y += 2) for (let x = 0; x < plan.width; x += 2) {
                const o = (y * plan.width + x) * 4;
                if (d[o] > 240 && d[o + 1] > 190 && d[o + 1] < 215 && d[o + 2] < 80) { best = [x, y]; }
            }
            return best; }""")
        page.mouse.move(box["x"] + hx, box["y"] + hy)
        page.mouse.down()
        for n in range(1, 11):
            page.mouse.move(box["x"] + hx + 6 * n, box["y"] + hy + 3 * n)
            page.wait_for_timeout(30)
        page.mouse.up()
        page.wait_for_function("() => window.studioStats.updates > 0")
        page.wait_for_timeout(200)
        after = page.locator("#top").screenshot()
        stats = page.evaluate("window.studioStats")
        browser.close()
    assert not errors, errors
    assert not stats["errors"], stats["errors"]
    assert stats["updates"] >= 1
    assert before != after


def test_hardened_requests(folders, monkeypatch):
    clips, _, out = folders
    studio = Studio([], roots=[clips], out_dir=out)

    async def go():
        c = await _client(studio)
        port = c.server.port
        try:
            sid = (await (await c.post("/api/open", json={"clip": f"{CLIP}.bvh"})).json())["session"]
            # 400, never 500, for bodies that are JSON but not requests
            for path, body in (("/api/edit", {"session": []}), ("/api/edit", {}), ("/api/export", {}),
                               ("/api/export", {"session": {"x": 1}, "name": "a"}), ("/api/synth", {"seed": -1,
                               "points": [[0, 0], [0, 5]]}), ("/api/synth", {"seed": True, "points": [[0, 0], [0, 5]]})):
                r = await c.post(path, json=body)
                assert r.status == 400, (path, body, r.status, await r.text())
            r = await c.post("/api/open", data=("[" * 50000 + "]" * 50000).encode())
            assert r.status == 400
            # limits before work: a 3 km curve is refused at once
            t = time.perf_counter()
            r = await c.post("/api/synth", json={"points": [[0, 0], [0, 3000]]})
            assert r.status == 400 and "2 km" in (await r.json())["error"] and time.perf_counter() - t < 1.0
            # Host and Origin against the port actually bound, the scheme included
            for headers in ({"Host": "127.0.0.1:1"}, {"Host": f"127.0.0.1:{port}.evil.com"}):
                r = await c.get("/api/clips", headers=headers)
                assert r.status == 403, headers
            r = await c.post("/api/open", json={"clip": f"{CLIP}.bvh"}, headers={"Origin": f"evil://127.0.0.1:{port}"})
            assert r.status == 403
            # exports never overwrite: the second is numbered and says so
            first = await (await c.post("/api/export", json={"session": sid, "name": "take"})).json()
            before = (out / "take.bvh").read_bytes()
            second = await (await c.post("/api/export", json={"session": sid, "name": "take"})).json()
            assert not first["renamed"] and second["renamed"] and "take-2" in second["message"]
            assert (out / "take.bvh").read_bytes() == before and (out / "take-2.bvh").is_file()
        finally:
            await c.close()
        # a state-changing request without an Origin is refused
        bare = await _client(studio, origin=False)
        try:
            r = await bare.post("/api/open", json={"clip": f"{CLIP}.bvh"})
            assert r.status == 403 and "Origin" in (await r.json())["error"]
            assert (await bare.get("/api/clips")).status == 200
        finally:
            await bare.close()
    run(go())
    # sessions are capped however they are made
    import motiongraph.studio as st
    monkeypatch.setattr(st, "MAX_SESSIONS", 3)
    for _ in range(5):
        studio.open({"clip": f"{CLIP}.bvh"})
    assert len(studio.sessions) == 3


def test_a_body_in_two_writes_is_read_whole(folders):
    clips, _, out = folders
    studio = Studio([], roots=[clips], out_dir=out)
    with _serving(studio) as port:
        body = json.dumps({"clip": f"{CLIP}.bvh"}).encode()
        head = (f"POST /api/open HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nOrigin: http://127.0.0.1:{port}\r\n"
                f"Content-Type: application/json\r\nContent-Length: {len(body)}\r\nConnection: close\r\n\r\n").encode()
        with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
            s.sendall(head + body[:7])
            time.sleep(0.5)
            s.sendall(body[7:])
            reply = b""
            while True:
                chunk = s.recv(65536)
                if not chunk:
                    break
                reply += chunk
        assert reply.startswith(b"HTTP/1.1 200"), reply[:200]


def test_studio_on_port_0_serves_the_port_it_prints(folders):
    """`studio --port 0` printed http://127.0.0.1:0/ and checked requests against port 0;
    now a free port is chosen at start, printed and served."""
    import re
    import subprocess
    import sys
    import urllib.request
    clips, _, out = folders
    clip = clips / f"{CLIP}.bvh"
    p = subprocess.Popen([sys.executable, "-u", "-m", "motiongraph", "studio", str(clip), "--port", "0", "--no-browser",
                          "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        line = p.stdout.readline()
        m = re.search(r"http://127\.0\.0\.1:(\d+)/", line)
        assert m and int(m.group(1)) > 0, line
        for _ in range(100):
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{m.group(1)}/", timeout=5) as r:
                    assert r.status == 200
                break
            except OSError:
                time.sleep(0.1)
        else:
            pytest.fail("the printed port did not answer")
    finally:
        p.kill()
        p.wait()
