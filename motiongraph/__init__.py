"""motiongraph: path editing, motion graphs and path-following synthesis from motion capture.

Conventions: metres, seconds, Y up, right-handed, ground plane X-Z; quaternions are
scalar-last ``(x, y, z, w)`` (scipy's order) everywhere; arrays are batched over frames.

Names are imported on first use (PEP 562), so ``import motiongraph`` and the command
line's ``--help`` start without loading numpy and scipy.
"""
from __future__ import annotations

import importlib

__version__ = "0.1.0"

# public name -> (module, attribute); None: the module itself
_LAZY = {
    "quat": (".quat", None), "read_bvh": (".bvh", "read"), "write_bvh": (".bvh", "write"),
    "fk": (".kinematics", "fk"), "Motion": (".motion", "Motion"), "Units": (".motion", "Units"),
    "concatenate": (".motion", "concatenate"), "Skeleton": (".skeleton", "Skeleton"), "Leg": (".skeleton", "Leg"),
    "BVHError": (".errors", "BVHError"), "CurveError": (".errors", "CurveError"),
    "LibraryError": (".errors", "LibraryError"), "MotionGraphError": (".errors", "MotionGraphError"),
    "SkeletonError": (".errors", "SkeletonError"), "synthesize": (".synth", "synthesize"),
}

__all__ = list(_LAZY)


def __getattr__(name: str):
    if name not in _LAZY:
        raise AttributeError(f"module 'motiongraph' has no attribute {name!r}")
    module, attr = _LAZY[name]
    value = importlib.import_module(module, __name__)
    value = value if attr is None else getattr(value, attr)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
