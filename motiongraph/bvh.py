"""BVH reading and writing.

Reads any hierarchy (ROOT, JOINT, End Site), 3 or 6 channels per joint, any Euler order
per joint (mixed orders in one file), position channels on non-root joints (constant,
their values replace the OFFSET on that axis; animated along the OFFSET's line, they are
the bone's stretch, ``Motion.stretch``, as :func:`write` writes a solver's lengthened
legs; any other animated translation below the root is refused), LF or CRLF, tabs or
spaces. The MOTION block
is parsed with numpy in one pass.

Units: motions are held in metres, Y up. A file's unit is detected from the skeleton's
size (metres, centimetres, inches, CMU's 0.056444 m, millimetres) unless ``scale=`` (metres
per file unit) or ``units=`` is given, and recorded on the motion (``Motion.units``) so
:func:`write` can write the file back as it was. ``up="z"`` converts a Z-up file.

A foot that ends in an End Site, with no toe joint below it, is read with a toe joint of
no channels there (``LeftFoot_ToeEnd``), so its plants can be found and kept; :func:`write`
writes it back as the End Site.

The trajectory joint (``Skeleton.root``) is the first joint, or, where the top joints are
static (Bandai Namco's ``joint_Root``), the first joint below them whose channels move.
Every problem with a file raises :class:`BVHError` naming the file and line.

Limits (what no real capture exceeds; each refusal names its limit): regular files of at
most ``MAX_FILE_BYTES``; at most ``MAX_FRAMES`` frames, and no more declared than the file
holds; a frame time of ``MIN_FRAME_TIME`` to ``MAX_FRAME_TIME`` seconds; numbers (offsets,
positions, angles) of magnitude at most ``MAX_VALUE`` file units. A UTF-8 byte-order mark
is accepted.
"""
from __future__ import annotations

import re
from pathlib import Path
from typing import NamedTuple

import numpy as np

from . import quat
from .errors import BVHError, MotionGraphError, SkeletonError
from .kinematics import subtree
from .motion import MAX_STRETCH, MIN_STRETCH, UNITS, Motion, Units, expect_motion
from .skeleton import Skeleton
from .util import atomic_write_chunks, read_regular

__all__ = ["read", "write", "dumps", "loads", "detect_units", "standing_axis", "BVHError", "MAX_FILE_BYTES",
           "MAX_FRAMES", "MIN_FRAME_TIME", "MAX_FRAME_TIME", "MAX_VALUE"]

MAX_FILE_BYTES = 1 << 30          # 1 GiB of text: hours of capture at 120 fps
MAX_FRAMES = 10_000_000           # a day at 120 fps
MIN_FRAME_TIME = 1e-5             # 100,000 fps
MAX_FRAME_TIME = 10.0             # 0.1 fps
MAX_VALUE = 1e7                   # file units (cm: 100 km; degrees: many turns)

_CHANNELS = {"xposition", "yposition", "zposition", "xrotation", "yrotation", "zrotation"}
_Z_TO_Y = quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), -np.pi / 2)  # (x, y, z) -> (x, z, -y)

# A standing human is about 1.5-2 m from fingertip to toe (Skeleton.size); pick the
# unit that brings the skeleton closest to that, on a log scale.
_BODY_SIZE_M = 1.75


def detect_units(size: float) -> Units:
    """Guess the unit from the skeleton size measured in file units."""
    if not np.isfinite(size) or size <= 0:
        return UNITS["m"]
    cands = [UNITS[k] for k in ("m", "cm", "mm", "in", "cmu")]
    return min(cands, key=lambda u: abs(np.log(size * u.scale / _BODY_SIZE_M)))


class _Lines:
    def __init__(self, text: str, path):
        self.lines = text.splitlines()
        self.i = 0
        self.path = path

    def error(self, msg, line=None):
        return BVHError(msg, path=self.path, line=line if line is not None else self.i)

    def next_tokens(self):
        """The next non-empty line as tokens (and its 1-based number)."""
        while self.i < len(self.lines):
            self.i += 1
            toks = self.lines[self.i - 1].split()
            if toks:
                return toks
        raise self.error("unexpected end of file", line=len(self.lines))


def _float(tok, lines):
    try:
        v = float(tok)
    except ValueError:
        raise lines.error(f"expected a number, got {_short(tok)!r}") from None
    if not np.isfinite(v):
        raise lines.error(f"non-finite number {_short(tok)!r}")
    if abs(v) > MAX_VALUE:
        raise lines.error(f"number {_short(tok)} is beyond the {MAX_VALUE:g} that any capture stays within")
    return v


def _short(text, n: int = 40) -> str:
    """Text cut to ``n`` characters for a one-line message."""
    text = str(text)
    return text if len(text) <= n else text[:n - 3] + "..."


def _parse_hierarchy(lines: _Lines):
    names, parents, offsets, channels, ends, end_parents = [], [], [], [], [], []
    toks = lines.next_tokens()
    if toks[0].upper() != "HIERARCHY":
        raise lines.error(f"expected HIERARCHY, got {toks[0]!r}")
    toks = lines.next_tokens()
    if toks[0].upper() != "ROOT":
        raise lines.error(f"expected ROOT, got {toks[0]!r}")

    def parse_joint(name, parent, is_end, opened_line):
        toks = lines.next_tokens()
        if toks != ["{"]:
            raise lines.error(f"expected '{{' after {'End Site' if is_end else name!r}, got {' '.join(toks)!r}")
        toks = lines.next_tokens()
        if toks[0].upper() != "OFFSET":
            raise lines.error(f"expected OFFSET, got {toks[0]!r}")
        if len(toks) != 4:
            raise lines.error(f"OFFSET needs 3 numbers, got {len(toks) - 1}")
        off = [_float(t, lines) for t in toks[1:]]
        if is_end:
            ends.append(off)
            end_parents.append(parent)
            toks = lines.next_tokens()
            if toks != ["}"]:
                raise lines.error(f"expected '}}' closing End Site, got {' '.join(toks)!r}")
            return
        if name in names:
            raise lines.error(f"duplicate joint name {name!r}", line=opened_line)
        j = len(names)
        names.append(name)
        parents.append(parent)
        offsets.append(off)
        toks = lines.next_tokens()
        chans = []
        if toks[0].upper() == "CHANNELS":
            if len(toks) < 2:
                raise lines.error("CHANNELS needs a count")
            try:
                n = int(toks[1])
            except ValueError:
                raise lines.error(f"CHANNELS count must be an integer, got {toks[1]!r}") from None
            chans = toks[2:]
            if n != len(chans):
                raise lines.error(f"CHANNELS says {n} channels but names {len(chans)}")
            for c in chans:
                if c.lower() not in _CHANNELS:
                    raise lines.error(f"unknown channel {c!r}")
            if len({c.lower() for c in chans}) != len(chans):
                raise lines.error("a channel is repeated")
            if sum(c.lower().endswith("rotation") for c in chans) not in (0, 3):
                raise lines.error("a joint needs 0 or 3 rotation channels")
            toks = lines.next_tokens()
        channels.append(tuple(chans))
        while True:
            key = toks[0].upper()
            if key == "}":
                if len(toks) != 1:
                    raise lines.error(f"unexpected {' '.join(toks)!r}")
                return
            if key == "JOINT":
                if len(toks) < 2:
                    raise lines.error("JOINT needs a name")
                parse_joint(" ".join(toks[1:]), j, False, lines.i)
            elif key == "END":
                parse_joint(None, j, True, lines.i)
            elif key in ("MOTION", "ROOT"):
                raise lines.error(f"unbalanced braces: {key} inside joint {name!r} (opened at line {opened_line})")
            else:
                raise lines.error(f"unexpected {toks[0]!r} in joint {name!r}")
            toks = lines.next_tokens()

    if len(toks) < 2:
        raise lines.error("ROOT needs a name")
    parse_joint(" ".join(toks[1:]), -1, False, lines.i)
    return names, parents, offsets, channels, ends, end_parents


def loads(text: str, *, path=None, scale: float | None = None, units: str | None = None,
          up: str = "y", name: str | None = None) -> Motion:
    """Parse BVH text into a :class:`Motion` (see :func:`read`)."""
    text = text[1:] if text.startswith("\ufeff") else text   # a UTF-8 byte-order mark
    try:
        return _loads(text, path=path, scale=scale, units=units, up=up, name=name)
    except BVHError:
        raise
    except MotionGraphError as e:  # a skeleton or motion that the arrays cannot hold
        raise BVHError(str(e), path=path) from None


_FRAME_TIME = re.compile(r"^[ \t]*frame[ \t]+time:[^\n]*(\n|$)", re.I | re.M)


def _loads(text, *, path, scale, units, up, name) -> Motion:
    # Split once: the header is parsed line by line, the MOTION numbers in one numpy call.
    m = _FRAME_TIME.search(text)
    header, body = (text[:m.end()], text[m.end():]) if m else (text, "")
    lines = _Lines(header, path)
    try:
        names, parents, offsets, channels, ends, end_parents = _parse_hierarchy(lines)
    except BVHError:
        raise
    except RecursionError:
        raise lines.error("hierarchy nested too deeply") from None
    toks = lines.next_tokens()
    if toks[0].upper() != "MOTION":
        if toks[0] == "}":
            raise lines.error("unbalanced braces: '}' after the ROOT joint closed")
        raise lines.error(f"expected MOTION, got {toks[0]!r}")
    toks = lines.next_tokens()
    if len(toks) != 2 or toks[0].lower() != "frames:":
        raise lines.error(f"expected 'Frames: N', got {' '.join(toks)!r}")
    try:
        n_frames = int(toks[1])
    except ValueError:
        raise lines.error(f"frame count must be an integer, got {toks[1]!r}") from None
    if n_frames <= 0:
        raise lines.error(f"the file has {n_frames} frames; at least one is needed")
    if n_frames > MAX_FRAMES:
        raise lines.error(f"the file declares {n_frames} frames; the limit is {MAX_FRAMES:,}")
    toks = lines.next_tokens()
    if len(toks) != 3 or toks[0].lower() != "frame" or toks[1].lower() != "time:":
        raise lines.error(f"expected 'Frame Time: SECONDS', got {' '.join(toks)!r}")
    try:
        frame_time = float(toks[2])
    except ValueError:
        raise lines.error(f"Frame Time must be a number, got {_short(toks[2])!r}") from None
    if not (MIN_FRAME_TIME <= frame_time <= MAX_FRAME_TIME):
        raise lines.error(f"Frame Time {_short(toks[2])} is not a plausible frame time "
                          f"({MIN_FRAME_TIME:g} to {MAX_FRAME_TIME:g} s)")
    if lines.i != len(lines.lines):
        raise lines.error("unexpected text before the frame time", line=lines.i + 1)
    data_start = lines.i  # header lines before the first frame

    n_ch = sum(len(c) for c in channels)
    if n_ch == 0:
        raise lines.error("the file has no channels: nothing in it moves", line=data_start)
    # never trust the declared count for an allocation: a frame takes at least two
    # characters per channel in the text
    if n_frames * max(n_ch, 1) * 2 > len(body) + 2 * max(n_ch, 1):
        raise lines.error(f"the file declares {n_frames} frames of {n_ch} channels but holds at most "
                          f"{len(body) // max(2 * n_ch, 2)}", line=data_start)
    values = _parse_numbers(body, n_frames, n_ch, lines, data_start)
    values = values.reshape(n_frames, n_ch) if n_ch else np.zeros((n_frames, 0))

    offsets = np.array(offsets, dtype=float).reshape(-1, 3)
    J = len(names)
    col = 0
    rot_cols, pos_cols = [], []
    for j in range(J):
        rc, pc = {}, {}
        for c in channels[j]:
            axis = "xyz".index(c[0].lower())
            (pc if c.lower().endswith("position") else rc)[axis] = col
            col += 1
        rot_cols.append(rc)
        pos_cols.append(pc)

    root = _find_root(parents, channels, values, rot_cols, pos_cols)
    # Position channels replace the offset on their axis; only the root may move, and the
    # joints below it only along their bone (a stretch, as motiongraph writes one).
    stretch = None
    for j in range(J):
        if j == root or not pos_cols[j]:
            continue
        v = np.repeat(offsets[j][None], n_frames, axis=0)
        for axis, c in pos_cols[j].items():
            v[:, axis] = values[:, c]
        if np.ptp(v, axis=0).max() <= 1e-4 * max(1.0, np.max(np.abs(v))):
            offsets[j] = v[0]
            continue
        s = _stretch_of(v, offsets[j])
        if s is None:
            raise BVHError(f"joint {names[j]!r} has animated position channels that are not a stretch of its "
                           f"bone; only the trajectory joint ({names[root]!r}) may translate", path=path)
        if stretch is None:
            stretch = np.ones((n_frames, J))
        stretch[:, j] = s
    root_tr = np.repeat(offsets[root][None], n_frames, axis=0)
    for axis, c in pos_cols[root].items():
        root_tr[:, axis] = values[:, c]
        offsets[root, axis] = 0.0  # replaced by the channel; files disagree on what they put here

    rotations = np.tile(quat.identity(), (n_frames, J, 1))
    by_order: dict[str, list[int]] = {}
    for j in range(J):
        order = "".join(c[0].upper() for c in channels[j] if c.lower().endswith("rotation"))
        if order:
            by_order.setdefault(order, []).append(j)
    for order, joints in by_order.items():
        cols = np.array([[rot_cols[j]["xyz".index(a.lower())] for a in order] for j in joints])
        rotations[:, joints] = quat.from_euler(order, values[:, cols], degrees=True)

    skeleton = Skeleton(names=names, parents=np.array(parents), offsets=offsets,
                        channels=channels, end_sites=np.array(ends, dtype=float).reshape(-1, 3),
                        end_parents=np.array(end_parents, dtype=int), root=root)
    promoted = _with_toe_ends(skeleton)
    if promoted is not None:
        added = promoted.num_joints - skeleton.num_joints
        skeleton = promoted
        rotations = np.concatenate([rotations, np.tile(quat.identity(), (n_frames, added, 1))], axis=1)
        if stretch is not None:
            stretch = np.concatenate([stretch, np.ones((n_frames, added))], axis=1)
    if scale is not None and units is not None:
        raise BVHError("give scale= or units=, not both", path=path)
    if units is not None:
        if units not in UNITS:
            raise BVHError(f"unknown units {units!r}; expected one of {', '.join(UNITS)}", path=path)
        u = UNITS[units]
    elif scale is not None:
        if not (np.isfinite(scale) and scale > 0):
            raise BVHError(f"scale must be positive, got {scale}", path=path)
        u = next((v for v in UNITS.values() if abs(v.scale - scale) < 1e-12), Units("custom", float(scale)))
    else:
        u = detect_units(skeleton.size())
    skeleton = skeleton.scaled(u.scale)
    root_tr = root_tr * u.scale
    if up.lower() == "z":
        rotations = rotations.copy()
        q0 = _Z_TO_Y
        top = 0
        rotations[:, top] = quat.mul(q0, rotations[:, top])
        if root == top:
            root_tr = quat.mul_vec(q0, root_tr)
        else:
            skeleton = _rotate_top_offset(skeleton, q0)
    elif up.lower() != "y":
        raise BVHError(f"up must be 'y' or 'z', got {up!r}", path=path)
    if name is None:
        name = Path(path).stem if path is not None else ""
    try:
        return Motion(skeleton=skeleton, rotations=quat.normalize(rotations), root_translation=root_tr,
                      fps=_snap_fps(1.0 / frame_time), units=u, name=name, stretch=stretch)
    except MotionGraphError as err:
        raise BVHError(str(err), path=path) from None


def _stretch_of(v: np.ndarray, rest: np.ndarray):
    """Per-frame factors s (T,) with ``v = s * rest`` (translations (T, 3) of a joint, its
    rest ``OFFSET``), or None when ``v`` leaves the bone's line or the factors are out of
    :data:`MIN_STRETCH`-:data:`MAX_STRETCH` (file units; written with six decimals)."""
    n2 = float(rest @ rest)
    if n2 <= 1e-12:
        return None
    s = v @ rest / n2
    off = np.linalg.norm(v - s[:, None] * rest, axis=1)
    if off.max() > 1e-4 * np.sqrt(n2) + 2e-6 or s.min() < MIN_STRETCH or s.max() > MAX_STRETCH:
        return None
    return s


def _snap_fps(fps: float) -> float:
    """Frame times are written with few digits (0.0333333): snap to a whole rate when close."""
    r = round(fps)
    return float(r) if r > 0 and abs(fps - r) < 1e-4 * fps else fps


def _rotate_top_offset(skeleton, q0):
    from dataclasses import replace
    off = skeleton.offsets.copy()
    off[0] = quat.mul_vec(q0, off[0])
    return replace(skeleton, offsets=off)


def _find_root(parents, channels, values, rot_cols, pos_cols) -> int:
    """The first joint, or the first moving joint below a chain of static single-child joints."""
    J = len(parents)
    j = 0
    while True:
        cols = list(rot_cols[j].values()) + list(pos_cols[j].values())
        static = len(cols) == 0 or bool(np.all(np.ptp(values[:, cols], axis=0) < 1e-6))
        kids = [k for k in range(J) if parents[k] == j]
        if static and len(kids) == 1 and pos_cols[kids[0]]:
            j = kids[0]
            continue
        return j


def _parse_numbers(body: str, n_frames: int, n_ch: int, lines: _Lines, data_start: int) -> np.ndarray:
    """All numbers of the MOTION block in one numpy pass; on any problem, find the line."""
    expected = n_frames * n_ch
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            vals = np.fromstring(body, sep=" ") if body.strip() else np.zeros(0)
        except ValueError:  # a token that is not a number: find it below
            vals = np.zeros(0)
    ok = vals.size == expected and np.all(np.isfinite(vals)) and (vals.size == 0 or np.abs(vals).max() <= MAX_VALUE)
    if ok:  # a stray token makes fromstring raise or stop short, so a full count is clean
        return vals
    # Slow path: diagnose per line.
    data = body.splitlines()
    frame = 0
    for k, line in enumerate(data):
        toks = line.split()
        if not toks:
            continue
        lineno = data_start + k + 1
        for t in toks:
            try:
                v = float(t)
            except ValueError:
                raise BVHError(f"expected a number, got {_short(t)!r}", path=lines.path, line=lineno) from None
            if not np.isfinite(v):
                raise BVHError(f"non-finite value {_short(t)!r}", path=lines.path, line=lineno)
            if abs(v) > MAX_VALUE:
                raise BVHError(f"value {_short(t)} is beyond the {MAX_VALUE:g} that any capture stays within",
                               path=lines.path, line=lineno)
        if len(toks) != n_ch:
            raise BVHError(f"frame {frame + 1} has {len(toks)} values, expected {n_ch}",
                           path=lines.path, line=lineno)
        frame += 1
        if frame > n_frames:
            raise BVHError(f"more frames than the {n_frames} declared", path=lines.path, line=lineno)
    raise BVHError(f"file ends after {frame} of {n_frames} frames", path=lines.path,
                   line=data_start + len(data))


def read(path, *, scale: float | None = None, units: str | None = None, up: str = "y") -> Motion:
    """Read a BVH file into a :class:`Motion` in metres, Y up.

    Parameters
    ----------
    path : file path.
    scale : metres per file unit (keyword-only); default: detected from the skeleton.
    units : one of ``"m"``, ``"cm"``, ``"mm"``, ``"in"``, ``"cmu"`` instead of ``scale``.
    up : ``"y"`` (default) or ``"z"`` for a Z-up file.

    Raises
    ------
    BVHError
        On any malformed, truncated or non-finite content, naming the file and line.
    """
    p = Path(path)
    try:
        raw = read_regular(p, MAX_FILE_BYTES, "BVH file")
    except OSError as e:
        raise BVHError(f"cannot read: {e.strerror or e}", path=p) from None
    except MotionGraphError as e:          # not a regular file, or too large (the message names it)
        err = BVHError(str(e))
        err.path = p
        raise err from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    if "\x00" in text:
        raise BVHError("not a text file (NUL byte)", path=p)
    return loads(text, path=p, scale=scale, units=units, up=up)


def _fmt(a: np.ndarray) -> list[str]:
    """Rows of ``a`` (T, C) as text, six decimals each (one format per row, not per value)."""
    fmt = " ".join(["%.6f"] * a.shape[1])
    return [fmt % tuple(row) for row in a.tolist()]


#: frames formatted at a time when a motion is written (a few MB of text each)
WRITE_ROWS = 2048


def dumps(motion: Motion, *, units: str | float | None = None) -> str:
    """BVH text of a motion, in its original units and channel layout by default.

    ``units`` may name a unit (``"m"``, ``"cm"``, ...) or give metres per unit.
    """
    return "".join(_text_pieces(motion, units))


def _text_pieces(motion: Motion, units):
    """The BVH text of :func:`dumps` in pieces: the header, then :data:`WRITE_ROWS` frames
    at a time. Everything that can fail is checked before the first piece is returned."""
    header, values = _layout(motion, units)
    rows = max(1, int(WRITE_ROWS))

    def pieces():
        yield header
        for start in range(0, len(values), rows):
            yield "\n".join(_fmt(values[start:start + rows])) + "\n"
    return pieces()


def _layout(motion: Motion, units) -> tuple[str, np.ndarray]:
    """The header text (through ``Frame Time``, with its newline) and the channel values
    (T, C) in file units."""
    if units is None:
        scale = motion.units.scale
    elif isinstance(units, str):
        if units not in UNITS:
            raise BVHError(f"unknown units {units!r}; expected one of {', '.join(UNITS)}")
        scale = UNITS[units].scale
    else:
        scale = float(units)
        if not (np.isfinite(scale) and scale > 0):
            raise BVHError(f"units: expected metres per file unit > 0, got {units}")
    sk = motion.skeleton
    inv = 1.0 / scale
    out = ["HIERARCHY"]
    # a stretched bone is written as its joint's translation, along the bone, per frame
    stretch = motion.stretch
    channels = list(sk.channels)
    if stretch is not None:
        for j in np.flatnonzero(np.any(stretch != 1.0, axis=0)):
            if not sk.has_position_channels(j):
                channels[j] = ("Xposition", "Yposition", "Zposition") + tuple(channels[j])
    ends_of = {}
    for e, p in enumerate(sk.end_parents):
        ends_of.setdefault(int(p), []).append(e)

    def emit(j, depth):
        ind = "\t" * depth
        if j != 0 and not channels[j] and not sk.children(j) and j not in ends_of and sk.names[j].endswith(TOE_END):
            eo = sk.offsets[j] * inv                      # a foot's End Site read as its toe
            out.extend([f"{ind}End Site", f"{ind}{{", f"{ind}\tOFFSET {eo[0]:.6f} {eo[1]:.6f} {eo[2]:.6f}",
                        f"{ind}}}"])
            return
        kw = "ROOT" if j == 0 else "JOINT"
        off = (motion.root_translation[0] if j == sk.root else sk.offsets[j]) * inv
        out.append(f"{ind}{kw} {sk.names[j]}")
        out.append(f"{ind}{{")
        out.append(f"{ind}\tOFFSET {off[0]:.6f} {off[1]:.6f} {off[2]:.6f}")
        if channels[j]:
            out.append(f"{ind}\tCHANNELS {len(channels[j])} {' '.join(channels[j])}")
        for c in sk.children(j):
            emit(c, depth + 1)
        for e in ends_of.get(j, []):
            eo = sk.end_sites[e] * inv
            out.append(f"{ind}\tEnd Site")
            out.append(f"{ind}\t{{")
            out.append(f"{ind}\t\tOFFSET {eo[0]:.6f} {eo[1]:.6f} {eo[2]:.6f}")
            out.append(f"{ind}\t}}")
        out.append(f"{ind}}}")

    emit(0, 0)
    T = motion.num_frames
    cols = []
    euler = {}
    for j in range(sk.num_joints):
        order = sk.rotation_order(j)
        if order:
            # continuous curves for animation editors: adding 360 degrees to one Euler angle
            # leaves the rotation as it is, so each channel is unwrapped over time
            euler[j] = np.unwrap(quat.to_euler(order, motion.rotations[:, j], degrees=True), period=360.0, axis=0)
    for j in range(sk.num_joints):
        order = sk.rotation_order(j)
        for c in channels[j]:
            axis = "xyz".index(c[0].lower())
            if c.lower().endswith("position"):
                if j == sk.root:
                    src = motion.root_translation[:, axis]
                elif stretch is not None:
                    src = sk.offsets[j, axis] * stretch[:, j]
                else:
                    src = np.full(T, sk.offsets[j, axis])
                cols.append(src * inv)
            else:
                cols.append(euler[j][:, order.index(c[0].upper())])
    values = np.stack(cols, axis=1) if cols else np.zeros((T, 0))
    out.append("MOTION")
    out.append(f"Frames: {T}")
    out.append(f"Frame Time: {1.0 / motion.fps:.8f}")
    return "\n".join(out) + "\n", values


TOE_END = "_ToeEnd"   # the name given to a foot's End Site read as its toe joint


def _with_toe_ends(sk: Skeleton) -> Skeleton | None:
    """Where the legs cannot be found because the feet end in End Sites (no toe joint:
    Perception Neuron's rigs, many older exports), the skeleton with each such foot's End
    Site read as a toe joint with no channels, named the foot's name plus ``TOE_END``
    (:func:`write` writes it back as the End Site it was); None where the legs are found
    as they are, or cannot be found either way."""
    try:
        sk.legs
        return None
    except SkeletonError:
        pass
    feet = [j for j in range(sk.num_joints)
            if any(w in sk.names[j].lower() for w in ("foot", "ankle")) and not sk.children(j)
            and np.count_nonzero(sk.end_parents == j) == 1]
    if not feet:
        return None
    ends = [int(np.flatnonzero(sk.end_parents == j)[0]) for j in feet]
    keep = np.setdiff1d(np.arange(len(sk.end_parents)), ends)
    names = tuple(sk.names) + tuple(sk.names[j] + TOE_END for j in feet)
    if len(set(names)) != len(names):
        return None
    out = Skeleton(names=names, parents=np.r_[sk.parents, feet].astype(int),
                   offsets=np.concatenate([sk.offsets, sk.end_sites[ends]]),
                   channels=tuple(sk.channels) + ((),) * len(feet), end_sites=sk.end_sites[keep],
                   end_parents=sk.end_parents[keep], root=sk.root)
    try:
        out.legs
    except SkeletonError:
        return None
    return out


class Standing(NamedTuple):
    """The axis (0, 1, 2: X, Y, Z) a body stands along, its height along it and along Y (m)."""

    axis: int
    height: float
    height_y: float


def standing_axis(motion: Motion, *, samples: int = 500) -> Standing | None:
    """Where a motion as read does not stand along +Y: the axis it does stand along, or
    None where it stands along Y (or cannot tell).

    The body (the trajectory joint and the joints below it: a static top joint such as
    Bandai Namco's ``joint_Root`` stays behind on the floor) stands along the axis it is
    tallest along (the median over frames of its extent, highest joint to lowest), where that is at least 1.5x its extent along Y and
    its lowest joint stays on one level along it (a floor: the spread of that level under
    a quarter of the height). A Z-up file read as Y-up stands along Z (a CMU walk: 1.34 m
    along Z, 0.56 m along Y); a walk, a run or a turn read the right way round never
    passes the test. A body lying down (a crawl on the spot) may; the answer is a hint to
    check the file's up axis, never a correction. At most ``samples`` frames are looked at.
    """
    T = motion.num_frames
    if T == 0:
        return None
    step = max(1, -(-T // max(1, int(samples))))
    body = subtree(motion.skeleton, [motion.skeleton.root])   # the trajectory joint and the joints below it
    p = (motion[::step].positions if step > 1 else motion.positions)[:, body]
    ext = np.median(p.max(axis=1) - p.min(axis=1), axis=0)
    axis = int(np.argmax(ext))
    if axis == 1 or not ext[axis] > 1.5 * ext[1]:
        return None
    floor = p[..., axis].min(axis=1)
    if not np.std(floor) < 0.25 * ext[axis]:
        return None
    return Standing(axis, float(ext[axis]), float(ext[1]))


def write(motion: Motion, path, *, units: str | float | None = None) -> Path:
    """Write a motion as standard BVH (readable by Blender and three.js's BVHLoader).

    The file is written to a temporary name and renamed, so a failure leaves nothing, and
    its frames are formatted :data:`WRITE_ROWS` at a time, so the text is never held whole.
    """
    expect_motion(motion)
    return atomic_write_chunks(path, (piece.encode("utf-8") for piece in _text_pieces(motion, units)))
