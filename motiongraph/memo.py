"""Derived data remembered beside immutable objects, not inside them.

Motions, paths, factored motions and libraries are frozen dataclasses: plain values that
compare, copy and print as their fields. What is computed from them once and reused (forward
kinematics, a spline, arc-length tables, a pruned graph) is kept here, in a table keyed by
the object's identity and emptied when the object goes (``weakref.finalize``), so no cache
hides in a value's fields, is copied along with it or is sent with it to another process.
"""
from __future__ import annotations

import threading
import weakref

__all__ = ["memo"]

_TABLE: dict = {}                  # id(obj) -> its dict; an entry lives exactly as long as obj
_LOCK = threading.Lock()


def memo(obj) -> dict:
    """The dict of what has been derived from ``obj`` (empty at first; ``obj`` must be
    weakly referable, as a dataclass without slots is). A look-up is one dict access: the
    edit loops ask for a path's spline or a motion's positions dozens of times an edit."""
    d = _TABLE.get(id(obj))
    if d is None:
        with _LOCK:                    # threads of one search may ask at once: one dict each
            d = _TABLE.get(id(obj))
            if d is None:
                d = _TABLE[id(obj)] = {}
                weakref.finalize(obj, _TABLE.pop, id(obj), None)   # before the id can be reused
    return d
