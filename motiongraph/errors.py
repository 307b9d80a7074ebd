"""Exception types. Every error motiongraph raises for bad input is a ``ValueError``
subclass carrying a one-line message; the CLI prints it and exits 2."""
from __future__ import annotations

__all__ = ["MotionGraphError", "BVHError", "CurveError", "LibraryError", "SkeletonError"]


class MotionGraphError(ValueError):
    """Base class of motiongraph's input errors."""


class BVHError(MotionGraphError):
    """A BVH file could not be read; the message names the file and line."""

    def __init__(self, message: str, *, path=None, line: int | None = None):
        where = ""
        if path is not None:
            where = f"{path}"
            if line is not None:
                where += f":{line}"
            where += ": "
        elif line is not None:
            where = f"line {line}: "
        super().__init__(where + message)
        self.path = path
        self.line = line


class CurveError(MotionGraphError):
    """A target curve or path specification is unusable."""


class LibraryError(MotionGraphError):
    """A clip library is missing, inconsistent or corrupted."""


class SkeletonError(MotionGraphError):
    """Skeletons do not match, or a needed joint (a foot, a toe) is not there."""
