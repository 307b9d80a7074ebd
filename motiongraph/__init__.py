"""motiongraph: path editing, motion graphs and path-following synthesis from motion capture.

Conventions: metres, seconds, Y up, right-handed, ground plane X-Z; quaternions are
scalar-last ``(x, y, z, w)`` (scipy's order) everywhere; arrays are batched over frames.
"""
from . import quat
from .bvh import read as read_bvh, write as write_bvh
from .errors import BVHError, CurveError, LibraryError, MotionGraphError, SkeletonError
from .kinematics import fk
from .motion import Motion, Units, concatenate
from .skeleton import Leg, Skeleton
from .synth import synthesize

__version__ = "0.1.0"

__all__ = [
    "quat", "read_bvh", "write_bvh", "fk", "Motion", "Units", "concatenate", "Skeleton", "Leg",
    "BVHError", "CurveError", "LibraryError", "MotionGraphError", "SkeletonError", "synthesize",
]
