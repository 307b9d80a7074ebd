"""Where things live on disk: the shipped clip library (installed or in a source checkout)
and the cache of built libraries."""
from __future__ import annotations

import json
import os
import sys
from importlib import resources
from pathlib import Path

from .errors import LibraryError

__all__ = ["shipped_library_dir", "shipped_manifest", "shipped_clip", "cache_dir"]


def shipped_library_dir() -> Path:
    """Folder of the shipped clips: the installed package data ``motiongraph.data``, or
    ``library/`` beside the package in a source checkout."""
    try:
        p = Path(str(resources.files("motiongraph.data")))
        if (p / "manifest.json").is_file():
            return p
    except (ModuleNotFoundError, TypeError):
        pass
    p = Path(__file__).resolve().parent.parent / "library"
    if (p / "manifest.json").is_file():
        return p
    raise LibraryError("the shipped clip library is missing from this installation")


def shipped_manifest() -> dict:
    """The parsed ``manifest.json`` of the shipped library."""
    return json.loads((shipped_library_dir() / "manifest.json").read_text())


def shipped_clip(name: str) -> Path:
    """Path of a shipped clip by file stem (``"dataset-2_walk_normal_001"``) or manifest path."""
    root = shipped_library_dir()
    for clip in shipped_manifest()["clips"]:
        if clip["file"] == name or Path(clip["file"]).stem == name:
            return root / clip["file"]
    raise LibraryError(f"no shipped clip called {name!r}")


def cache_dir() -> Path:
    """Where built libraries are cached: ``$MOTIONGRAPH_CACHE``, else the platform's
    convention (``$XDG_CACHE_HOME`` or ``~/.cache`` on Linux, ``~/Library/Caches`` on macOS,
    ``%LOCALAPPDATA%`` on Windows), in a ``motiongraph`` folder."""
    env = os.environ.get("MOTIONGRAPH_CACHE")
    if env:
        return Path(env).expanduser()
    home = Path.home()
    if sys.platform == "darwin":
        base = home / "Library" / "Caches"
    elif os.name == "nt":
        base = Path(os.environ.get("LOCALAPPDATA") or home / "AppData" / "Local")
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME") or home / ".cache")
    return base / "motiongraph"
