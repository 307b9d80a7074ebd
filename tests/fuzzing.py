"""Hostile inputs and the command line's contract, shared by ``tests/test_fuzz.py`` and
``scripts/fuzz.py``.

The contract (README): every command exits 0 with finite, bounded output, or exits 2 with
one line on stderr, no traceback, and no output file. Anything else is a defect.
"""
from __future__ import annotations

import contextlib
import io
import json
import random
import re
import warnings
from pathlib import Path

import numpy as np

from motiongraph import bvh
from motiongraph.cli import main
from motiongraph.resources import shipped_clip

SEED_CLIPS = ("dataset-2_walk_normal_001", "02_01")
HUGE = ("1e300", "1e308", "-1e300", "1e-320", "1e-300", "9" * 40, "1e7", "-0", "nan", "inf", "0", "1e-9", "2e9")
_NUMBER = re.compile(rb"-?\d+(\.\d+)?(e-?\d+)?")


def seed_bytes(name: str, frames: int = 24) -> bytes:
    """A real shipped clip cut to ``frames`` frames (small, so a case runs in milliseconds)."""
    text = Path(shipped_clip(name)).read_text()
    head, _, body = text.partition("Frame Time:")
    ft, _, data = body.partition("\n")
    lines = [ln for ln in data.splitlines() if ln.strip()][:frames]
    head = re.sub(r"Frames:\s*\d+", f"Frames: {len(lines)}", head)
    return (head + "Frame Time:" + ft + "\n" + "\n".join(lines) + "\n").encode()


# -- mutations: each takes the bytes and a random.Random ----------------------------------
def flip_bytes(b: bytes, rng: random.Random) -> bytes:
    b = bytearray(b)
    for _ in range(rng.randint(1, 8)):
        b[rng.randrange(len(b))] = rng.randrange(256)
    return bytes(b)


def drop_lines(b: bytes, rng: random.Random) -> bytes:
    lines = b.split(b"\n")
    for _ in range(rng.randint(1, 4)):
        if len(lines) > 1:
            del lines[rng.randrange(len(lines))]
    return b"\n".join(lines)


def duplicate_lines(b: bytes, rng: random.Random) -> bytes:
    lines = b.split(b"\n")
    for _ in range(rng.randint(1, 4)):
        i = rng.randrange(len(lines))
        lines.insert(i, lines[i])
    return b"\n".join(lines)


def swap_tokens(b: bytes, rng: random.Random) -> bytes:
    toks = re.split(rb"(\s+)", b)
    words = [i for i, t in enumerate(toks) if t and not t.isspace()]
    for _ in range(rng.randint(1, 4)):
        i, j = rng.choice(words), rng.choice(words)
        toks[i], toks[j] = toks[j], toks[i]
    return b"".join(toks)


def truncate(b: bytes, rng: random.Random) -> bytes:
    return b[:rng.randrange(len(b))]


def extreme_numbers(b: bytes, rng: random.Random) -> bytes:
    spans = [m.span() for m in _NUMBER.finditer(b)]
    out = bytearray(b)
    for s, e in sorted(rng.sample(spans, min(len(spans), rng.randint(1, 6))), reverse=True):
        out[s:e] = rng.choice(HUGE).encode()
    return bytes(out)


def header_numbers(b: bytes, rng: random.Random) -> bytes:
    """Lie in the header: the frame count, the frame time, a channel count, an offset."""
    text = b.decode("latin-1")
    choice = rng.randrange(4)
    if choice == 0:
        text = re.sub(r"Frames:\s*\d+", f"Frames: {rng.choice(['0', '-3', '2000000000', '1e12', '25', '99'])}", text)
    elif choice == 1:
        text = re.sub(r"Frame Time:\s*\S+", f"Frame Time: {rng.choice(HUGE)}", text)
    elif choice == 2:
        text = re.sub(r"CHANNELS (\d)", lambda m: f"CHANNELS {rng.choice(['0', '7', '-1', '99999999'])}", text, count=1)
    else:
        text = re.sub(r"OFFSET (\S+)", lambda m: f"OFFSET {rng.choice(HUGE)}", text, count=1)
    return text.encode("latin-1")


MUTATIONS = {f.__name__: f for f in (flip_bytes, drop_lines, duplicate_lines, swap_tokens, truncate,
                                     extreme_numbers, header_numbers)}


# -- curves ----------------------------------------------------------------------------------
SPEC_KINDS = {"line": ["length"], "arc": ["radius", "angle"], "circle": ["radius"],
              "sine": ["length", "amplitude", "wavelength"], "figure8": ["radius"],
              "spiral": ["r0", "r1", "turns"], "wander": ["length", "seed"],
              "zigzag": ["length", "amplitude", "wavelength"]}
SPEC_VALUES = ("1e9", "-2", "0", "1e-9", "3", "30", "nan", "inf", "1e300", "x", "", "25000", "0.3", "-90", "720")


def random_spec(rng: random.Random) -> str:
    kind = rng.choice(list(SPEC_KINDS) + ["blob"])
    keys = SPEC_KINDS.get(kind, ["radius"])
    parts = [f"{k}={rng.choice(SPEC_VALUES)}" for k in keys if rng.random() < 0.9]
    return f"{kind}:" + ",".join(parts)


def random_curve_json(rng: random.Random):
    """A JSON document that may or may not be a curve."""
    def value():
        return rng.choice([0, 1.5, -3, 1e300, 1e-300, True, False, "0", None, [], {}, 2.5e6, 7])
    n = rng.choice([0, 1, 2, 5, 40])
    pts = [[value(), value()] if rng.random() < 0.8 else [value()] * rng.randint(0, 3) for _ in range(n)]
    kind = rng.randrange(4)
    if kind == 0:
        return {"points": pts}
    if kind == 1:
        return {"control_points": pts, "domain": [value(), value()]}
    if kind == 2:
        return pts
    return {"points": [[float(i), float(i % 3)] for i in range(rng.randint(2, 50))]}


# -- the contract ----------------------------------------------------------------------------
class Outcome:
    ACCEPTED, REFUSED, DEFECT = "accepted", "refused", "defect"


def run_cli(args, out: Path | None = None):
    """``(outcome, detail)`` of one in-process command-line run against the contract."""
    err, std = io.StringIO(), io.StringIO()
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(std):
            try:
                code = main([str(a) for a in args])
            except SystemExit as e:  # argparse
                code = e.code
            except BaseException as e:  # anything escaping main is a defect
                return Outcome.DEFECT, f"{type(e).__name__}: {str(e)[:200]}"
    msg = err.getvalue()
    if code == 2:
        lines = [ln for ln in msg.strip().splitlines() if ln.strip()]
        if len(lines) != 1 or "Traceback" in msg:
            return Outcome.DEFECT, f"exit 2 with {len(lines)} lines: {msg[:300]!r}"
        if out is not None and out.exists():
            return Outcome.DEFECT, "exit 2 but an output file was written"
        return Outcome.REFUSED, lines[0]
    if code != 0:
        return Outcome.DEFECT, f"exit {code}: {msg[:300]!r}"
    if "Traceback" in msg or "Warning" in msg:
        return Outcome.DEFECT, f"exit 0 with {msg[:300]!r}"
    if out is not None:
        try:
            m = bvh.read(out)
        except Exception as e:  # our own output must read back
            return Outcome.DEFECT, f"output does not read back: {str(e)[:200]}"
        p = m.positions
        if not np.all(np.isfinite(p)) or np.abs(p).max() > 1e6 or not np.isfinite(m.fps):
            return Outcome.DEFECT, "output holds non-finite or unbounded values"
    return Outcome.ACCEPTED, ""


def bvh_case(data: bytes, command: str, folder: Path):
    """Write ``data`` as a BVH file and run ``command`` (info, convert or edit) on it."""
    src = folder / "case.bvh"
    src.write_bytes(data)
    out = folder / "out.bvh"
    if out.exists():
        out.unlink()
    if command == "info":
        return run_cli(["info", src])
    if command == "convert":
        return run_cli(["convert", src, out], out)
    return run_cli(["edit", src, "--path", "arc:radius=3,angle=60", "--out", out], out)


def curve_case(curve, folder: Path, command: str = "edit"):
    """Run ``edit`` (a real clip onto the curve) or ``synth`` with ``curve``: a spec string,
    or a JSON-able object written to a file."""
    if not isinstance(curve, str):
        f = folder / "curve.json"
        f.write_text(json.dumps(curve))
        curve = f
    out = folder / "out.bvh"
    if out.exists():
        out.unlink()
    if command == "synth":
        return run_cli(["synth", "--path", curve, "--out", out], out)
    return run_cli(["edit", shipped_clip("dataset-2_walk_normal_001"), "--path", curve, "--no-constraints",
                    "--out", out], out)
