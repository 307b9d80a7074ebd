"""Skeletons: joint hierarchy, rest offsets (metres) and the semantic joints.

A :class:`Skeleton` is immutable and holds arrays: ``parents`` (J,) in topological
order (a parent always precedes its children, the first joint has parent -1),
``offsets`` (J, 3) in metres, and the BVH channel layout so a clip can be written back
as it was read. ``root`` is the joint that carries the trajectory: for most files the
first joint, for Bandai Namco files ``Hips`` below a static ``joint_Root``.

Feet, toes, legs and left/right symmetry are found from the naming schemes in use
(Bandai ``Foot_L``/``Toes_L``, MotionBuilder ``LeftFoot``/``LeftToeBase``, 3ds Max
``LeftAnkle``/``LeftToe``, CMU ``LHipJoint``) and can be overridden explicitly.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from .errors import SkeletonError
from .memo import memo

__all__ = ["Skeleton", "Leg", "mirror_name"]


class Leg(NamedTuple):
    """Joint indices of one leg: hip (thigh root), knee, ankle (heel) and toe."""

    hip: int
    knee: int
    ankle: int
    toe: int


# (left pattern, left text, right pattern, right text): a name matching one side's
# pattern has its counterpart where that match is replaced by the other side's text.
_SIDE_RULES = [
    (r"Left", "Left", r"Right", "Right"),
    (r"left", "left", r"right", "right"),
    (r"LEFT", "LEFT", r"RIGHT", "RIGHT"),
    (r"_L(?=$|[_\d.])", "_L", r"_R(?=$|[_\d.])", "_R"),
    (r"\.L(?=$|[_\d.])", ".L", r"\.R(?=$|[_\d.])", ".R"),
    (r"_l(?=$|[_\d.])", "_l", r"_r(?=$|[_\d.])", "_r"),
    (r"^L(?=[A-Z_])", "L", r"^R(?=[A-Z_])", "R"),
    (r"^l(?=[a-z_])", "l", r"^r(?=[a-z_])", "r"),
    (r"^l(?=[A-Z])", "l", r"^r(?=[A-Z])", "r"),                  # DAZ: lFoot, rFoot
    (r"(?<=\s)L(?=\s)", "L", r"(?<=\s)R(?=\s)", "R"),          # 3ds Max Biped: Bip01 L Foot
]

# a foot's toe joint is its child named with one of these (Unreal's ball_l), or, below a
# joint named "ankle", with "foot" (SMPL's L_Ankle -> L_Foot, left_ankle -> left_foot)
_TOE_WORDS = ("toe", "ball")


def _counterparts(name: str):
    """Candidate (counterpart, side) pairs for ``name``, side +1 left, -1 right."""
    for lpat, ltext, rpat, rtext in _SIDE_RULES:
        if re.search(lpat, name):
            yield re.sub(lpat, rtext, name, count=1), 1
        if re.search(rpat, name):
            yield re.sub(rpat, ltext, name, count=1), -1


def mirror_name(name: str, names) -> tuple[str, int]:
    """The left/right counterpart of ``name`` among ``names`` and its side.

    Returns ``(counterpart, side)`` with side +1 for a left joint, -1 for right and 0
    for a joint on the mid-line (its own counterpart).
    """
    names = set(names)
    for cand, side in _counterparts(name):
        if cand != name and cand in names:
            return cand, side
    return name, 0


@dataclass(frozen=True, eq=False)
class Skeleton:
    """A joint hierarchy.

    Parameters
    ----------
    names : tuple of str, (J,)
    parents : int array (J,), -1 for the first joint; parents precede children.
    offsets : float array (J, 3), metres, each joint's rest translation from its parent.
    channels : tuple of tuples of BVH channel names per joint (layout for writing).
    end_sites : float array (E, 3), metres; ``end_parents`` (E,) their joints.
    root : index of the joint carrying the trajectory.
    legs : optional explicit ``{"left": Leg, "right": Leg}`` overriding name detection.
    """

    names: tuple
    parents: np.ndarray
    offsets: np.ndarray
    channels: tuple
    end_sites: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    end_parents: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    root: int = 0
    legs_override: tuple | None = None

    def __post_init__(self):
        parents = np.asarray(self.parents, dtype=int)
        offsets = np.asarray(self.offsets, dtype=float)
        J = len(self.names)
        if parents.shape != (J,) or offsets.shape != (J, 3):
            raise SkeletonError(f"skeleton arrays: expected parents ({J},) and offsets ({J}, 3), "
                                f"got {parents.shape} and {offsets.shape}")
        if J == 0:
            raise SkeletonError("skeleton has no joints")
        if parents[0] != -1 or np.any(parents[1:] >= np.arange(1, J)) or np.any(parents[1:] < 0):
            raise SkeletonError("skeleton parents must be topologically ordered with one root")
        if len(set(self.names)) != J:
            raise SkeletonError("skeleton joint names must be unique")
        if not 0 <= int(self.root) < J:
            raise SkeletonError(f"root must be a joint index in 0..{J - 1}, got {self.root}")
        # the joints before the root form the single chain above it (a static frame)
        for j in range(int(self.root)):
            if int(parents[j + 1]) != j:
                raise SkeletonError("joints before the root must be a single chain of its ancestors")
        parents.setflags(write=False)
        offsets = offsets.copy()
        offsets.setflags(write=False)
        object.__setattr__(self, "parents", parents)
        object.__setattr__(self, "offsets", offsets)
        object.__setattr__(self, "names", tuple(self.names))
        object.__setattr__(self, "channels", tuple(tuple(c) for c in self.channels))
        es = np.asarray(self.end_sites, dtype=float).reshape(-1, 3)
        ep = np.asarray(self.end_parents, dtype=int).reshape(-1)
        object.__setattr__(self, "end_sites", es)
        object.__setattr__(self, "end_parents", ep)

    # -- basic queries ---------------------------------------------------------
    @property
    def num_joints(self) -> int:
        return len(self.names)

    def __len__(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        """Index of the joint called ``name``; ``SkeletonError`` naming the joints if absent."""
        try:
            return self.names.index(name)
        except ValueError:
            raise SkeletonError(f"no joint named {str(name)[:40]!r}; joints are {_names(self.names)}") from None

    def children(self, j: int) -> list[int]:
        return [int(c) for c in np.flatnonzero(self.parents == j)]

    def ancestors(self, j: int) -> list[int]:
        """The joints above ``j``, its parent first (``[]`` for a top joint)."""
        out = []
        p = int(self.parents[j])
        while p >= 0:
            out.append(p)
            p = int(self.parents[p])
        return out

    def rotation_order(self, j: int) -> str:
        """Euler order of joint ``j``'s rotation channels, e.g. ``"ZXY"`` (``""`` if none)."""
        return "".join(c[0].upper() for c in self.channels[j] if c.lower().endswith("rotation"))

    def has_position_channels(self, j: int) -> bool:
        return any(c.lower().endswith("position") for c in self.channels[j])

    def is_compatible(self, other: "Skeleton", atol: float = 1e-4) -> bool:
        """Same joint names, hierarchy and (to ``atol`` metres) rest offsets."""
        return (self.names == other.names and np.array_equal(self.parents, other.parents)
                and self.root == other.root
                and np.allclose(self.offsets, other.offsets, atol=atol))

    def scaled(self, factor: float) -> "Skeleton":
        return replace(self, offsets=self.offsets * factor, end_sites=self.end_sites * factor)

    # -- semantic joints ---------------------------------------------------------
    @property
    def mirror_map(self) -> np.ndarray:
        """For each joint, the index of its left/right counterpart (itself on the mid-line)."""
        return np.array([self.names.index(mirror_name(n, self.names)[0]) for n in self.names])

    def side(self, j: int) -> int:
        """+1 left, -1 right, 0 mid-line."""
        return mirror_name(self.names[j], self.names)[1]

    @property
    def legs(self) -> dict:
        """``{"left": Leg, "right": Leg}`` found from joint names, or the override.

        A leg's ankle is the first joint of its side named with "foot" or "ankle" that has a
        toe child (named with "toe" or "ball", or, below an "ankle", "foot"); its knee and hip
        are the ankle's parent and grandparent. Sides come from the names' left/right
        markers (Left/Right, _L/_R, .L/.R, _l/_r, a leading L/R or l/r, Biped's " L "),
        where the other side's joint exists: CMU, Bandai Namco, Mixamo, Blender, Xsens,
        OptiTrack, Vicon, Unreal (foot_l/ball_l), DAZ (lFoot/lToe), 3ds Max Biped (Bip01 L
        Foot/Toe0) and SMPL (L_Ankle/L_Foot) names. Found once per skeleton (a new dict
        each call)."""
        cache = memo(self)                # beside the value, not in it
        found = cache.get("legs")
        if found is None:
            found = cache["legs"] = self._find_legs()
        return dict(found)

    def _find_legs(self) -> dict:
        if self.legs_override is not None:
            left, right = self.legs_override
            return {"left": Leg(*left), "right": Leg(*right)}
        found = {}
        for j, name in enumerate(self.names):
            low = name.lower()
            if not ("foot" in low or "ankle" in low) or "end" in low:
                continue
            s = self.side(j)
            if s == 0:
                continue
            key = "left" if s > 0 else "right"
            if key in found:
                continue
            words = _TOE_WORDS + (("foot",) if "ankle" in low else ())
            toes = [c for c in self.children(j) if any(w in self.names[c].lower() for w in words)]
            if not toes:
                continue
            knee = int(self.parents[j])
            hip = int(self.parents[knee]) if knee >= 0 else -1
            if hip < 0:
                continue
            found[key] = Leg(hip=hip, knee=knee, ankle=j, toe=toes[0])
        if set(found) != {"left", "right"}:
            toeless = [self.names[j] for j in range(self.num_joints)
                       if any(w in self.names[j].lower() for w in ("foot", "ankle")) and not self.children(j)]
            why = (f"; {', '.join(toeless[:4])} {'has' if len(toeless) == 1 else 'have'} no joint below (an End "
                   f"Site is not a joint): the solver needs a toe joint on each foot") if toeless else ""
            raise SkeletonError(f"could not find both feet from joint names ({_names(self.names)}){why}; name "
                                f"them with --left-leg/--right-leg HIP,KNEE,ANKLE,TOE (Skeleton.with_legs)")
        return found

    def with_legs(self, left, right) -> "Skeleton":
        """A copy with explicit legs, each ``(hip, knee, ankle, toe)`` as indices or names,
        each joint the parent of the next. Raises :class:`SkeletonError` naming what is
        wrong."""
        def idx(v):
            if isinstance(v, str):
                return self.index(v)
            j = int(v)
            if not 0 <= j < self.num_joints:
                raise SkeletonError(f"joint index {j} out of range for {self.num_joints} joints")
            return j
        legs = []
        for side, leg in (("left", left), ("right", right)):
            leg = tuple(leg)
            if len(leg) != 4:
                raise SkeletonError(f"{side} leg: expected 4 joints (hip, knee, ankle, toe), got {len(leg)}")
            j = tuple(idx(v) for v in leg)
            for (a, an), (b, bn) in zip(zip(j, ("hip", "knee", "ankle")), zip(j[1:], ("knee", "ankle", "toe"))):
                if int(self.parents[b]) != a:
                    raise SkeletonError(f"{side} leg: the {bn} {self.names[b]!r} is not a child of the {an} "
                                        f"{self.names[a]!r}")
            legs.append(j)
        if set(legs[0]) & set(legs[1]):
            raise SkeletonError("the left and right legs share joints")
        return replace(self, legs_override=(legs[0], legs[1]))

    def leg_joints(self) -> np.ndarray:
        return np.array([j for leg in self.legs.values() for j in leg])

    def size(self) -> float:
        """Length of the longest chain between two leaves through their common ancestor,
        in the skeleton's unit: a unit-free measure of the body size (fingertip to toe)."""
        J = self.num_joints
        lengths = np.linalg.norm(self.offsets, axis=1)
        j = self.root
        while j >= 0:  # the trajectory joint and the static joints above it
            lengths[j] = 0.0
            j = int(self.parents[j])
        # deepest chain below each joint
        down = np.zeros(J)
        best = 0.0
        for j in range(J - 1, -1, -1):
            kids = self.children(j)
            chains = sorted((down[c] + lengths[c] for c in kids), reverse=True)
            if kids:
                down[j] = chains[0]
                best = max(best, chains[0] + (chains[1] if len(chains) > 1 else 0.0))
        return float(best)


def _names(names, most: int = 8) -> str:
    """Joint names for a one-line message: the first few and how many more."""
    shown = [str(n)[:24] for n in names[:most]]
    return ", ".join(shown) + (f" and {len(names) - most} more" if len(names) > most else "")
