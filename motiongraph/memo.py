"""Derived data remembered beside immutable objects, not inside them.

Motions, paths, factored motions and libraries are frozen dataclasses: plain values that
compare, copy and print as their fields. What is computed from them once and reused (forward
kinematics, a spline, arc-length tables, a pruned graph) is kept here, in a table keyed by
the object itself and dropped with it (a weak reference), so no cache hides in a value's
fields, is copied along with it or is sent with it to another process.
"""
from __future__ import annotations

import threading
import weakref

__all__ = ["memo"]

_TABLE: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
_LOCK = threading.Lock()


def memo(obj) -> dict:
    """The dict of what has been derived from ``obj`` (empty at first; ``obj`` must be
    hashable by identity and weakly referable, as a ``dataclass(frozen=True, eq=False)`` is)."""
    d = _TABLE.get(obj)
    if d is None:
        with _LOCK:                    # threads of one search may ask at once: one dict each
            d = _TABLE.setdefault(obj, {})
    return d
