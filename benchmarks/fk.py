"""Forward kinematics of 10,000 frames of a 31-joint skeleton (a real CMU clip, tiled):
motiongraph's batched FK against the same recursion written with generic quaternion
helpers on (T, J, 4) arrays, and against a per-frame Python loop (timed on a sample).

Usage: python benchmarks/fk.py. Target: under 50 ms for ours. JSON line last.
"""
from __future__ import annotations

import json
import sys

import numpy as np

import motiongraph as mg
from _timing import best_of
from motiongraph import quat
from motiongraph.resources import shipped_clip


def generic(sk, rot, tr):
    T, J = rot.shape[:2]
    G = np.empty_like(rot)
    P = np.empty((T, J, 3))
    for j in range(J):
        p = sk.parents[j]
        t = tr if j == sk.root else sk.offsets[j]
        if p < 0:
            G[:, j], P[:, j] = rot[:, j], t
        else:
            G[:, j] = quat.mul(G[:, p], rot[:, j])
            P[:, j] = P[:, p] + quat.mul_vec(G[:, p], t)
    return P


def per_frame(sk, rot, tr):
    out = []
    for t in range(len(rot)):
        out.append(generic(sk, rot[t:t + 1], tr[t:t + 1])[0])
    return np.array(out)




def main():
    m = mg.read_bvh(shipped_clip("01_01"))
    n = 10_000
    reps = int(np.ceil(n / m.num_frames))
    rot = np.tile(m.rotations, (reps, 1, 1))[:n]
    tr = np.tile(m.root_translation, (reps, 1))[:n]
    sk = m.skeleton
    ours = best_of(lambda: mg.fk(sk, rot, tr), 5)
    gen = best_of(lambda: generic(sk, rot, tr), 5)
    sample = 500
    loop = best_of(lambda: per_frame(sk, rot[:sample], tr[:sample]), repeat=2) * n / sample
    assert np.allclose(mg.fk(sk, rot[:100], tr[:100]).positions, generic(sk, rot[:100], tr[:100]))
    print(f"{n} frames x {sk.num_joints} joints")
    print(f"{'method':44s} {'ms':>9s} {'x ours':>8s}")
    for name, t in (("batched, component-major (ours)", ours), ("batched, generic quaternion helpers", gen),
                    ("per-frame Python loop (extrapolated)", loop)):
        print(f"{name:44s} {1000 * t:9.1f} {t / ours:8.1f}")
    print(json.dumps({"frames": n, "joints": sk.num_joints, "ours_ms": round(1000 * ours, 2),
                      "generic_ms": round(1000 * gen, 2), "per_frame_loop_ms": round(1000 * loop, 1)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
