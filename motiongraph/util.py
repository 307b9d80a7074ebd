"""Small shared helpers: atomic file writes, bounded reads of regular files, a bounded memo."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

__all__ = ["atomic_write_text", "atomic_write_bytes", "atomic_write_chunks", "make_folder", "smoothstep", "read_regular",
           "MAX_TEXT_BYTES", "remembered", "is_real", "is_whole"]


def is_real(v) -> bool:
    """``v`` is a finite real number (Python or numpy; a bool or a numeric string is not): the
    check an algorithm object runs on each numeric parameter before its own range."""
    import numpy as np
    return not isinstance(v, bool) and isinstance(v, (int, float, np.integer, np.floating)) and bool(np.isfinite(v))


def is_whole(v) -> bool:
    """``v`` is an integer (Python or numpy; a bool or a float such as 30.0 is not)."""
    import numpy as np
    return not isinstance(v, bool) and isinstance(v, (int, np.integer))


#: the most a JSON or CSV input (a curve, a manifest, footplant annotations) may hold
MAX_TEXT_BYTES = 64 << 20


def read_regular(path, limit: int, what: str = "file", error=None) -> bytes:
    """The bytes of the regular file ``path`` (links followed), at most ``limit`` bytes.

    A pipe, device, socket or folder is refused before it is opened (reading ``/dev/zero``
    or a FIFO would never end), and a file that grows past ``limit`` while being read is
    refused too. Raises ``error`` (a ``MotionGraphError`` class; that one by default) with
    a message naming the file; ``OSError`` as ``open`` does.
    """
    import stat
    from .errors import MotionGraphError
    error = MotionGraphError if error is None else error
    path = Path(path)
    if not stat.S_ISREG(path.stat().st_mode):
        raise error(f"{path}: not a regular file (a pipe, device or folder); give a {what}")
    with open(path, "rb", buffering=0) as f:
        data = f.read(limit + 1)
    if len(data) > limit:
        raise error(f"{path}: larger than the {limit >> 20} MiB limit for a {what}")
    return data


def atomic_write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename,
    so readers never see a half-written file and a failure leaves nothing behind."""
    return atomic_write_chunks(path, (data,))


def atomic_write_chunks(path, chunks) -> Path:
    """As :func:`atomic_write_bytes`, the bytes given piece by piece (an iterable of
    ``bytes``), so a large file is never held whole in memory; an error while the pieces
    are made leaves nothing behind either."""
    from .errors import MotionGraphError
    path = Path(path)
    if path.is_symlink():              # write where the link points, keep the link
        path = path.resolve()
    if path.exists() and not path.is_file():
        # a rename would put a plain file in place of a device, pipe or socket (/dev/null)
        raise MotionGraphError(f"cannot write {path}: not a regular file (a device, pipe, socket or folder)")
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():          # else mkstemp's error names the temporary file
        raise MotionGraphError(f"cannot write {path}: folder {folder} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)  # as a plain open() would, not mkstemp's 0600
        with os.fdopen(fd, "wb") as f:
            for piece in chunks:
                f.write(piece)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return path


def atomic_write_text(path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def make_folder(folder) -> Path:
    """``folder`` created if needed; a one-line ``MotionGraphError`` if it cannot be."""
    from .errors import MotionGraphError
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise MotionGraphError(f"cannot create {folder}: {e.strerror or e}") from None
    if not folder.is_dir():
        raise MotionGraphError(f"{folder} is not a folder")
    return folder


def smoothstep(x):
    """``3x^2 - 2x^3`` of ``x`` clipped to 0..1: an ease with zero slope at both ends."""
    import numpy as np
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def remembered(table: dict, key, make, size: int):
    """``table[key]``, made by ``make()`` the first time and kept; at most ``size`` entries,
    the oldest dropped first (another thread may have dropped it already: that is fine)."""
    hit = table.get(key)
    if hit is None:
        hit = make()
        if len(table) >= size:
            try:
                table.pop(next(iter(table)), None)
            except (RuntimeError, StopIteration):
                pass
        table[key] = hit
    return hit
