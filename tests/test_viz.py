"""Pictures, animations and the browser viewer, checked as images and in a real browser."""
from __future__ import annotations

import os
import shutil
import subprocess
import zlib
import struct

import numpy as np
import pytest

from motiongraph import viz
from motiongraph.curves import load_curve

from conftest import load


def _png_pixels(path):
    """Width, height and non-background share of a PNG (decoded with zlib, no extra deps)."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, chunks = 8, {}
    idat = b""
    while pos < len(data):
        n = struct.unpack(">I", data[pos:pos + 4])[0]
        kind = data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            chunks["ihdr"] = body
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    w, h, depth, ctype = struct.unpack(">IIBB", chunks["ihdr"][:10])
    raw = zlib.decompress(idat)
    ch = {2: 3, 6: 4}[ctype]
    stride = w * ch + 1
    rows = np.frombuffer(raw, np.uint8).reshape(h, stride)
    # undo the PNG filters
    img = np.zeros((h, w * ch), np.int32)
    for y in range(h):
        f, line = rows[y, 0], rows[y, 1:].astype(np.int32)
        prev = img[y - 1] if y else np.zeros(w * ch, np.int32)
        if f == 0:
            img[y] = line
        elif f == 1:
            out = line.copy()
            for x in range(ch, w * ch):
                out[x] = (out[x] + out[x - ch]) & 255
            img[y] = out
        elif f == 2:
            img[y] = (line + prev) & 255
        else:
            out = line.copy()
            for x in range(w * ch):
                a = out[x - ch] if x >= ch else 0
                b = prev[x]
                if f == 3:
                    out[x] = (out[x] + (a + b) // 2) & 255
                else:
                    c = prev[x - ch] if x >= ch else 0
                    pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
                    out[x] = (out[x] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
            img[y] = out
    rgb = img.reshape(h, w, ch)[..., :3]
    return w, h, float(np.mean(np.any(rgb < 200, axis=-1)))


@pytest.mark.skipif(not viz.available(), reason="matplotlib (the viz extra) is not installed")
def test_render_png_has_the_figure(tmp_path):
    m = load("dataset-2_walk_normal_003")
    out = viz.render_png(m, tmp_path / "a.png", target=load_curve("line:length=10"), size=(600, 400))
    w, h, ink = _png_pixels(out)
    assert (w, h) == (600, 400)
    assert 0.01 < ink < 0.5  # the path, the footplants and the figures are drawn


@pytest.mark.skipif(not viz.available(), reason="matplotlib (the viz extra) is not installed")
def test_render_gif_frame_count(tmp_path):
    m = load("dataset-2_walk_normal_003")[:60]  # 2 s at 30 fps
    out = viz.render_gif(m, tmp_path / "a.gif", fps=10)
    data = out.read_bytes()
    assert data[:6] in (b"GIF89a", b"GIF87a")
    assert data.count(b"\x21\xf9\x04") == 20  # one graphic-control block per frame


def test_viewer_is_self_contained(tmp_path):
    m = load("dataset-2_walk_normal_003")[:90]
    html = viz.viewer_html(m, target=load_curve("line:length=5"))
    assert "http://" not in html and "https://" not in html and "<script src" not in html
    assert "__DATA__" not in html


def _chromium():
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe:
        return exe
    if os.geteuid() != 0 or not shutil.which("apt-get"):
        return None
    subprocess.run(["apt-get", "update", "-qq"], capture_output=True, timeout=600)
    subprocess.run(["apt-get", "install", "-y", "-qq", "chromium"], capture_output=True, timeout=900)
    return shutil.which("chromium")


def test_viewer_in_a_real_browser(tmp_path):
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed (test extra)")
    exe = _chromium()
    if exe is None:
        pytest.skip("no chromium here and it cannot be installed (not root or no apt-get)")
    m = load("dataset-2_walk_normal_003")
    page_file = viz.write_viewer(m, tmp_path / "view.html", target=load_curve("line:length=10"))
    errors = []
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=exe, args=[
            "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
            "--disable-component-update", "--disable-sync"])
        page = browser.new_page(viewport={"width": 800, "height": 600})
        page.on("console", lambda msg: errors.append(msg.text) if msg.type == "error" else None)
        page.on("pageerror", lambda exc: errors.append(str(exc)))
        page.goto(page_file.as_uri())
        page.wait_for_function("window.motiongraphViewer !== undefined")
        slider = page.locator("#slider")
        slider.fill("10")
        slider.dispatch_event("input")
        first = page.screenshot()
        slider.fill("150")
        slider.dispatch_event("input")
        second = page.screenshot()
        label = page.locator("#time").inner_text()
        browser.close()
    assert not errors, errors
    assert first != second  # the slider moved the figure
    assert label == f"{150 / m.fps:.2f} s"
