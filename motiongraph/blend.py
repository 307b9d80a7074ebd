"""Blending transitions and assembling walks through a motion graph.

Kovar, Gleicher and Pighin 2002, section 3.2: over the ``k`` frames of a transition
``(A, i, B, j)`` the frames ``A[i + p]`` and ``B[j - k + 1 + p]`` (B moved by the alignment
transform) are blended with the weight of A

    alpha(p) = 2 ((p + 1) / k)^3 - 3 ((p + 1) / k)^2 + 1,   p = 0 .. k - 1,

which has zero slope at both ends: the root by interpolating the aligned root positions,
the root and joint rotations by slerp. Footplants are carried through (a joint planted in
either clip at the seam stays planted) and cleaned afterwards by the constraint solver.

A *walk* is a list of :class:`Piece` (frame ranges of clips) joined by transitions;
:func:`assemble` places each clip by chaining the alignments, so position and heading
are continuous at every seam, and returns one :class:`~motiongraph.motion.Motion`.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import quat
from .constraints import drop_short_plants
from .errors import MotionGraphError
from .kinematics import local_from_world_root, root_world

__all__ = ["alpha", "Piece", "Placement", "Assembled", "blend_transition", "assemble", "compose", "apply_2d"]


def alpha(k: int) -> np.ndarray:
    """Blend weights of the outgoing clip over ``k`` frames (1 -> 0, zero end slopes)."""
    x = (np.arange(k) + 1.0) / k
    return 2 * x ** 3 - 3 * x ** 2 + 1


class Placement(NamedTuple):
    """A rigid 2D transform on the ground: ``p -> Ry(theta) p + (tx, 0, tz)``."""

    theta: float
    tx: float
    tz: float


IDENTITY = Placement(0.0, 0.0, 0.0)


def compose(outer: Placement, inner: Placement) -> Placement:
    """``outer`` after ``inner``."""
    c, s = np.cos(outer.theta), np.sin(outer.theta)
    tx = c * inner.tx + s * inner.tz + outer.tx
    tz = -s * inner.tx + c * inner.tz + outer.tz
    return Placement(outer.theta + inner.theta, float(tx), float(tz))


def apply_2d(pl: Placement, rotation: np.ndarray, position: np.ndarray):
    """A placement applied to world root rotations (N, 4) and positions (N, 3)."""
    return (quat.yaw_mul(pl.theta, rotation),
            quat.yaw_rotate(pl.theta, position) + np.array([pl.tx, 0.0, pl.tz]))


class Piece(NamedTuple):
    """Frames ``start <= f < stop`` of clip ``clip``; ``transition`` (the graph's
    :class:`~motiongraph.graph.Transition`) joins it to the previous piece, None for the first
    piece or a plain continuation."""

    clip: int
    start: int
    stop: int
    transition: object = None


class Assembled(NamedTuple):
    """An assembled walk: the motion, its contacts (T, F) (its pieces', switching mid-blend,
    runs shorter than a detected plant dropped: :func:`motiongraph.constraints.drop_short_plants`),
    and for each frame the clip and source frame it came from (-1 inside blends) and whether
    it is a blend frame."""

    motion: object
    contacts: np.ndarray
    clip: np.ndarray
    frame: np.ndarray
    blended: np.ndarray


def blend_transition(ma, i: int, mb, j: int, k: int, place_b: Placement, place_a: Placement = IDENTITY):
    """The ``k`` blended frames of a transition: local rotations (k, J, 4) with the root's
    world rotation and position in the last two outputs."""
    sk = ma.skeleton
    a = slice(i, i + k)
    b = slice(j - k + 1, j + 1)
    ra_q, ra_p = root_world(sk, ma.rotations[a], ma.root_translation[a])
    rb_q, rb_p = root_world(sk, mb.rotations[b], mb.root_translation[b])
    ra_q, ra_p = apply_2d(place_a, ra_q, ra_p)
    rb_q, rb_p = apply_2d(place_b, rb_q, rb_p)
    w = alpha(k)
    root_q = quat.slerp(ra_q, rb_q, 1.0 - w)
    root_p = w[:, None] * ra_p + (1.0 - w[:, None]) * rb_p
    rot = quat.slerp(ma.rotations[a], mb.rotations[b], (1.0 - w)[:, None])
    return rot, root_q, root_p


def assemble(clips, pieces, *, k: int, start: Placement = IDENTITY, name: str = "walk") -> Assembled:
    """Concatenate pieces of clips, blending across transitions.

    ``clips`` are objects with ``.motion`` and ``.footplants`` (library clips). Each piece
    after a transition is placed by the previous piece's placement composed with the
    transition's alignment; a piece that continues its clip keeps the placement.
    """
    if not pieces:
        raise MotionGraphError("assemble: the walk is empty")
    m0 = clips[pieces[0].clip].motion
    sk = m0.skeleton
    rots, rqs, rps, contacts, src_clip, src_frame, blended = [], [], [], [], [], [], []
    place = start
    for n, piece in enumerate(pieces):
        c = clips[piece.clip]
        m = c.motion
        if piece.transition is not None:
            t = piece.transition
            prev = clips[t.a]
            if n == 0 or pieces[n - 1].clip != t.a or pieces[n - 1].stop != t.i:
                raise MotionGraphError("assemble: a transition does not leave where the previous piece ends")
            if t.b != piece.clip or t.j + 1 != piece.start:
                raise MotionGraphError("assemble: a piece does not start where its transition lands")
            new_place = compose(place, Placement(t.theta, t.tx, t.tz))
            rot, rq, rp = blend_transition(prev.motion, t.i, m, t.j, k, new_place, place)
            rots.append(rot)
            rqs.append(rq)
            rps.append(rp)
            ca = prev.footplants.contacts[t.i:t.i + k]
            cb = c.footplants.contacts[t.j - k + 1:t.j + 1]
            w = alpha(k)[:, None]
            contacts.append(np.where(w >= 0.5, ca, cb) | (ca & cb))
            src_clip.append(np.full(k, -1))
            src_frame.append(np.full(k, -1))
            blended.append(np.ones(k, bool))
            place = new_place
        if piece.stop <= piece.start:  # left again at the landing frame: only the blends play
            continue
        sl = slice(piece.start, piece.stop)
        rq, rp = root_world(sk, m.rotations[sl], m.root_translation[sl])
        rq, rp = apply_2d(place, rq, rp)
        rots.append(m.rotations[sl])
        rqs.append(rq)
        rps.append(rp)
        contacts.append(c.footplants.contacts[sl])
        src_clip.append(np.full(piece.stop - piece.start, piece.clip))
        src_frame.append(np.arange(piece.start, piece.stop))
        blended.append(np.zeros(piece.stop - piece.start, bool))
    rot = np.concatenate(rots)
    rq = np.concatenate(rqs)
    rp = np.concatenate(rps)
    lq, lp = local_from_world_root(sk, rot[0], rq, rp)
    rot = np.array(rot)
    rot[:, sk.root] = lq
    motion = m0.with_(rotations=quat.normalize(rot), root_translation=lp, name=name)
    return Assembled(motion, drop_short_plants(np.concatenate(contacts), m0.fps), np.concatenate(src_clip),
                     np.concatenate(src_frame), np.concatenate(blended))
