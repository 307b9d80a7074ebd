"""Joint maps between skeleton families, and retargeting across them.

Captures come with different skeletons: Bandai Namco's (``Hips``, ``UpperLeg_L``,
``Shoulder_L`` ...), CMU's and SFU's (``LHipJoint``, ``LeftUpLeg``, ``LowerBack``, finger
joints ...), Mixamo's (``mixamorig:LeftUpLeg`` ...). :func:`infer_map` finds the body parts
of :data:`PARTS` on any of them, from the hierarchy first and names second: the legs as the
footplant detector finds them (thigh, knee, ankle, toe), the spine as the path from the
root to the head, the chest as the spine joint the arms hang from, and each arm as the
chain from the chest down to the joint named hand or wrist. A manifest may override any
part by joint name.

:func:`retarget_mapped` moves a motion onto another skeleton through such maps. Rest
poses differ between families (Bandai's zero pose is not a T-pose), so rotations are
carried relative to a reference pose of each skeleton, the mean pose of its walking
clips, facing +Z (:func:`~motiongraph.motion.mirror_reference`): at the source's mean pose
the target takes its own mean pose, and every departure from it is copied in world space,
``W_t = W_s R_s^-1 R_t``. Target joints with no counterpart keep their mean local
rotation. The root's path and height are scaled by the ratio of leg lengths, and the
source's footplants are re-established on the target by the constraint solver.
"""
from __future__ import annotations

import re

import numpy as np

from . import quat
from .errors import SkeletonError

__all__ = ["PARTS", "infer_map", "retarget_mapped", "pose_reference"]

PARTS = ("hips", "spine", "chest", "neck", "head",
         "left_shoulder", "left_upper_arm", "left_forearm", "left_hand",
         "right_shoulder", "right_upper_arm", "right_forearm", "right_hand",
         "left_upper_leg", "left_lower_leg", "left_foot", "left_toe",
         "right_upper_leg", "right_lower_leg", "right_foot", "right_toe")
REQUIRED = tuple(p for p in PARTS if p not in ("left_shoulder", "right_shoulder", "neck", "spine"))

_HAND = re.compile(r"hand|wrist", re.I)
_HEAD = re.compile(r"head", re.I)
_FINGERISH = re.compile(r"finger|thumb|index|middle|ring|pinky|end", re.I)


def _chain_up(sk, j, stop):
    out = []
    while j >= 0 and j != stop:
        out.append(int(j))
        j = int(sk.parents[j])
    return out[::-1]


def infer_map(skeleton, overrides: dict | None = None) -> dict:
    """``{part: joint index}`` for the parts of :data:`PARTS` found on ``skeleton``.

    ``overrides`` maps parts to joint names. Raises :class:`SkeletonError` naming the
    required parts that cannot be found."""
    sk = skeleton
    names = list(sk.names)
    forced = {}
    for part, name in (overrides or {}).items():
        if part not in PARTS:
            raise SkeletonError(f"joint map: unknown part {part!r} (parts: {', '.join(PARTS)})")
        if name not in names:
            raise SkeletonError(f"joint map: {part} -> {name!r}, but the skeleton has no joint of that name")
        forced[part] = names.index(name)
    found = {}
    legs = sk.legs
    for side in ("left", "right"):
        leg = legs[side]
        found.update({f"{side}_upper_leg": leg.hip, f"{side}_lower_leg": leg.knee, f"{side}_foot": leg.ankle,
                      f"{side}_toe": leg.toe})
    root = sk.root
    found["hips"] = root
    # the head: a joint named head, else the end of the longest chain that is not a leg or arm
    heads = [j for j, n in enumerate(names) if _HEAD.search(n) and not _FINGERISH.search(n)]
    head = min(heads, key=lambda j: len(_chain_up(sk, j, -1))) if heads else None
    head = forced.get("head", head)
    hands = {}
    for side, sign in (("left", 1), ("right", -1)):
        cand = [j for j, n in enumerate(names) if _HAND.search(n) and not _FINGERISH.search(n)
                and sk.side(j) == sign]
        if cand:
            hands[side] = min(cand, key=lambda j: len(_chain_up(sk, j, -1)))
        if f"{side}_hand" in forced:
            hands[side] = forced[f"{side}_hand"]
    if "chest" in forced:
        found["chest"] = forced["chest"]
    if head is not None:
        spine = _chain_up(sk, head, root)              # root's child .. head
        found["head"] = head
        # the chest: the deepest spine joint that is an ancestor of both hands
        chest = None
        if len(hands) == 2:
            anc = [set(_chain_up(sk, hands[s], -1)) for s in ("left", "right")]
            common = [j for j in spine if j in anc[0] and j in anc[1]]
            chest = common[-1] if common else None
        chest = forced.get("chest", chest)
        if chest is not None and chest in spine:
            found["chest"] = chest
            below = spine[:spine.index(chest)]
            if below:
                found["spine"] = below[0]
            above = spine[spine.index(chest) + 1:-1]
            if above:
                found["neck"] = above[0]
    for side, hand in hands.items():
        found[f"{side}_hand"] = hand
        arm = _chain_up(sk, hand, found.get("chest", -1))   # chest's child .. hand
        if len(arm) >= 2:
            found[f"{side}_forearm"] = arm[-2]
        if len(arm) >= 3:
            found[f"{side}_upper_arm"] = arm[-3]
        if len(arm) >= 4:
            found[f"{side}_shoulder"] = arm[-4]
    found.update(forced)
    missing = [p for p in REQUIRED if p not in found]
    if missing:
        raise SkeletonError("cannot map this skeleton: no " + ", ".join(p.replace("_", " ") for p in missing)
                            + " found (name the joints in the manifest's joint_map)")
    return found


def pose_reference(motions) -> tuple:
    """``(world, local)`` (J, 4) each: the mean pose of ``motions`` (one skeleton), world
    rotations facing +Z (:func:`~motiongraph.motion.mirror_reference`) and local rotations."""
    from .motion import mirror_reference
    motions = list(motions)
    return mirror_reference(motions), quat.mean(np.concatenate([m.rotations for m in motions]))


def retarget_mapped(motion, target, target_reference, *, source_map: dict | None = None,
                    target_map: dict | None = None, clean: bool = True):
    """``motion`` moved onto skeleton ``target`` through joint maps (see the module).

    ``target_reference`` is :func:`pose_reference` of motions on ``target``. Returns
    ``(motion, ratio)``, ``ratio`` the target's leg length over the source's."""
    from .classify import leg_length
    from .constraints import detect_footplants, plant_targets
    from .solve import ConstraintSolver
    src, tgt = motion.skeleton, target
    smap = source_map if source_map is not None else infer_map(src)
    tmap = target_map if target_map is not None else infer_map(tgt)
    parts = [p for p in PARTS if p in smap and p in tmap]
    Rs, _ = pose_reference([motion])
    Rt, Lt = target_reference
    g = motion.fk()
    T = motion.num_frames
    by_target = {tmap[p]: smap[p] for p in parts}
    W = np.empty((T, tgt.num_joints, 4))
    local = np.empty_like(W)
    for j in range(tgt.num_joints):
        p = int(tgt.parents[j])
        if j in by_target:
            s = by_target[j]
            W[:, j] = quat.mul(quat.mul(g.rotations[:, s], quat.inv(Rs[s])), Rt[j])
        elif p >= 0:
            W[:, j] = quat.mul(W[:, p], np.broadcast_to(Lt[j], (T, 4)))
        else:
            W[:, j] = np.broadcast_to(Lt[j], (T, 4))
        local[:, j] = W[:, j] if p < 0 else quat.inv_mul(W[:, p], W[:, j])
    ratio = leg_length(tgt) / max(leg_length(src), 1e-9)
    hips = g.positions[:, smap["hips"]] * ratio
    # the target root's translation is in its parent's frame (static joints above it)
    p = int(tgt.parents[tgt.root])
    if p >= 0:
        from .kinematics import fk
        up = fk(tgt, local, np.zeros((T, 3)))
        hips = quat.inv_mul_vec(up.rotations[:, p], hips - up.positions[:, p])
    out = motion.with_(skeleton=tgt, rotations=quat.normalize(local), root_translation=hips)
    if not clean:
        return out, ratio
    fp = detect_footplants(motion)
    fp_t = fp.__class__(np.array([tmap[_part_of(smap, int(j))] for j in fp.joints]), fp.legs, fp.roles,
                        fp.contacts, fp.fps)
    return ConstraintSolver().solve(out, joints=fp_t.joints, targets=plant_targets(out, fp_t)).motion, ratio


def _part_of(m: dict, joint: int) -> str:
    for part, j in m.items():
        if j == joint:
            return part
    raise SkeletonError(f"joint {joint} is in no part of the map")

