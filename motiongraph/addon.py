"""The Blender add-on, written as an installable zip (``motiongraph blender-addon``).

The add-on's source ships inside this package (``motiongraph/blender_addon/``) and is
never imported here: it needs Blender's ``bpy``. The zip holds one folder,
``motiongraph_blender/``, and is byte-for-byte the same on every run (fixed timestamps,
sorted entries), so it can be checked in or checksummed.
"""
from __future__ import annotations

import io
import zipfile
from importlib import resources
from pathlib import Path

from .util import atomic_write_bytes

__all__ = ["ADDON_MODULE", "addon_files", "addon_zip", "write_addon"]

ADDON_MODULE = "motiongraph_blender"
_EPOCH = (1980, 1, 1, 0, 0, 0)


def addon_files() -> dict[str, bytes]:
    """``{name inside the zip: bytes}`` of the add-on's modules."""
    root = resources.files("motiongraph") / "blender_addon" / ADDON_MODULE
    files = {f"{ADDON_MODULE}/{p.name}": p.read_bytes() for p in root.iterdir()
             if p.name.endswith(".py")}
    if f"{ADDON_MODULE}/__init__.py" not in files:
        raise FileNotFoundError("the Blender add-on's source is missing from this installation")
    return files


def addon_zip() -> bytes:
    """The add-on as zip bytes, the same on every call."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in sorted(addon_files().items()):
            info = zipfile.ZipInfo(name, date_time=_EPOCH)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            z.writestr(info, data)
    return buf.getvalue()


def write_addon(out) -> Path:
    """Write the add-on zip to ``out`` atomically; returns the path."""
    return atomic_write_bytes(Path(out), addon_zip())
