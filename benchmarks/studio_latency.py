"""Studio latency: a drag update of a 550-frame clip with every footplant enforced, at the
server and from mouse move to redrawn figure in a real headless browser (Debian's
chromium driven by Playwright). The paper's reference: 30 Hz unconstrained (33 ms) and
5-10 Hz constrained (100-200 ms) on a 2001 PC. Baseline in the same run: the same edits
called directly in Python, no server or browser. Targets: under 25 ms at the server, under
50 ms mouse to figure. JSON line last.

Usage: python benchmarks/studio_latency.py [--moves 60]
"""
from __future__ import annotations

import argparse
import asyncio
import json
import shutil
import socket
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))


def plain_edits(clip, moves: int) -> np.ndarray:
    """Baseline in the same run: the studio's work for each drag update (path edit, every
    footplant enforced, positions for drawing) called directly, no server or browser, on
    the same clip with a control point moved as the drag moves it. Milliseconds each,
    after one warm-up edit."""
    import motiongraph as mg
    from motiongraph.constraints import footplants_for
    from motiongraph.edit import factor
    from motiongraph.path import Path as CurvePath
    from motiongraph.solve import edit_with_constraints
    m = mg.read_bvh(clip)
    f = factor(m)
    fp = footplants_for(m, clip)
    base = f.path.control_points
    k = len(base) // 2
    out = []
    for n in range(moves + 1):
        cp = base.copy()
        cp[k] += 0.01 * np.array([40 * np.sin(n / 8), 30 * np.cos(n / 11)])   # about the drag's reach
        t = time.perf_counter()
        r = edit_with_constraints(f, CurvePath(control_points=cp, domain=f.path.domain), footplants=fp)
        r.motion.positions
        if n:                                   # the first is the warm-up
            out.append(1000 * (time.perf_counter() - t))
    return np.array(out)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--moves", type=int, default=60)
    a = ap.parse_args()
    import aiohttp.web
    from playwright.sync_api import sync_playwright

    import motiongraph as mg
    from motiongraph.studio import Studio, make_app
    from path_edit import clip_550

    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        print("no chromium: apt-get install chromium")
        return 2
    folder = Path(tempfile.mkdtemp())
    mg.write_bvh(clip_550(), folder / "clip550.bvh")
    studio = Studio([], roots=[folder], out_dir=folder)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    loop = asyncio.new_event_loop()
    ready = threading.Event()

    def serve():
        asyncio.set_event_loop(loop)
        runner = aiohttp.web.AppRunner(make_app(studio, port=port))
        loop.run_until_complete(runner.setup())
        loop.run_until_complete(aiohttp.web.TCPSite(runner, "127.0.0.1", port).start())
        ready.set()
        loop.run_forever()

    threading.Thread(target=serve, daemon=True).start()
    ready.wait(10)
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=exe, args=["--no-sandbox", "--disable-gpu", "--disable-quic",
                                                               "--no-first-run", "--disable-background-networking",
                                                               "--disable-component-update", "--disable-sync"])
        page = browser.new_page(viewport={"width": 1000, "height": 640}, bypass_csp=True)
        page.goto(f"http://127.0.0.1:{port}/")
        page.wait_for_function("window.studioReady === true")
        page.select_option("#clip", "clip550.bvh")
        page.click("#open")
        page.wait_for_function("document.getElementById('status').textContent.includes('Drag a handle')")
        box = page.locator("#plan").bounding_box()
        hx, hy = page.evaluate("""() => { const plan = document.getElementById('plan');
            const d = plan.getContext('2d').getImageData(0, 0, plan.width, plan.height).data; let best = null;
            for (let y = 0; y < plan.height; y += 2) for (let x = 0; x < plan.width; x += 2) { const o = (y * plan.width + x) * 4;
              if (d[o] > 240 && d[o + 1] > 190 && d[o + 1] < 215 && d[o + 2] < 80) best = [x, y]; } return best; }""")
        page.mouse.move(box["x"] + hx, box["y"] + hy)
        page.mouse.down()
        t0 = time.perf_counter()
        for n in range(1, a.moves + 1):
            page.mouse.move(box["x"] + hx + 40 * np.sin(n / 8), box["y"] + hy + 30 * np.cos(n / 11))
            page.wait_for_timeout(16)  # about one display frame between mouse events
        page.mouse.up()
        page.wait_for_timeout(300)
        wall = time.perf_counter() - t0
        stats = page.evaluate("window.studioStats")
        browser.close()
    loop.call_soon_threadsafe(loop.stop)
    srv = np.array(stats["server"])
    lat = np.array(stats["latencies"])
    plain = plain_edits(folder / "clip550.bvh", a.moves)
    print(f"550-frame clip, every footplant enforced; {a.moves} mouse moves in {wall:.1f} s, {len(srv)} updates")
    print(f"{'measure':34s} {'median ms':>10s} {'p95 ms':>8s} {'target':>8s} {'paper (2001)':>13s}")
    print(f"{'server: edit + constraint solve':34s} {np.median(srv):10.1f} {np.percentile(srv, 95):8.1f} {'25':>8s} {'100-200':>13s}")
    print(f"{'mouse move -> redrawn figure':34s} {np.median(lat):10.1f} {np.percentile(lat, 95):8.1f} {'50':>8s} {'':>13s}")
    print(f"{'baseline: the same edit, no server':34s} {np.median(plain):10.1f} {np.percentile(plain, 95):8.1f} "
          f"{'':>8s} {'':>13s}")
    print(f"the server and browser add {np.median(lat) - np.median(plain):.1f} ms (median) to the edit itself")
    print(json.dumps({"updates": int(len(srv)), "server_ms_median": round(float(np.median(srv)), 2),
                      "server_ms_p95": round(float(np.percentile(srv, 95)), 2),
                      "mouse_to_figure_ms_median": round(float(np.median(lat)), 2),
                      "mouse_to_figure_ms_p95": round(float(np.percentile(lat, 95)), 2),
                      "plain_edit_ms_median": round(float(np.median(plain)), 2),
                      "plain_edit_ms_p95": round(float(np.percentile(plain, 95)), 2)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
