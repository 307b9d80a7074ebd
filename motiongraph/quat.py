"""Quaternion helpers over broadcasting ``(..., 4)`` / ``(..., 3)`` arrays.

Convention (used everywhere in motiongraph): quaternions are stored
**scalar-last**, ``(x, y, z, w)``, the order of :class:`scipy.spatial.transform.Rotation`,
so arrays can be handed to ``Rotation.from_quat`` without reordering. Rotations are
active and compose right-to-left: ``mul(a, b)`` applies ``b`` first, then ``a``, and
``mul_vec(q, v)`` rotates the vector ``v`` by ``q``.

Every function is pure (never writes to its inputs) and broadcasts, so the same call
serves one pose ``(J, 4)`` or a whole clip ``(T, J, 4)``.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = [
    "identity", "normalize", "mul", "inv", "inv_mul", "mul_inv", "mul_vec", "inv_mul_vec",
    "from_yaw", "yaw", "from_axis_angle", "between", "from_euler", "to_euler", "to_matrix",
    "canonical", "log", "exp", "slerp", "unroll", "yaw_mul", "yaw_rotate",
]


def identity(shape=()) -> np.ndarray:
    """Identity quaternions of the given batch ``shape``: array ``shape + (4,)``."""
    q = np.zeros(tuple(np.atleast_1d(shape)) + (4,) if shape != () else (4,))
    q[..., 3] = 1.0
    return q


def length(v: np.ndarray) -> np.ndarray:
    """Euclidean lengths along the last axis, ``v.shape[:-1]`` (``np.linalg.norm(v,
    axis=-1)`` at a third of its cost on the few-hundred-row batches of a solve)."""
    v = np.asarray(v, dtype=float)
    return np.sqrt(np.einsum("...i,...i->...", v, v))


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot products along the last axis of arrays that broadcast."""
    a, b = np.broadcast_arrays(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    return np.einsum("...i,...i->...", a, b)


def wrap(angle: np.ndarray) -> np.ndarray:
    """Angles (radians) wrapped into ``[-pi, pi)``."""
    return np.remainder(np.asarray(angle, dtype=float) + np.pi, 2.0 * np.pi) - np.pi


def normalize(q: np.ndarray, eps: float = 1e-12) -> np.ndarray:
    """Unit quaternions (or vectors) along the last axis."""
    q = np.asarray(q, dtype=float)
    return q / np.maximum(length(q), eps)[..., None]


def mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` (apply ``b`` then ``a``)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    ax, ay, az, aw = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bx, by, bz, bw = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = aw * bx + ax * bw + ay * bz - az * by
    out[..., 1] = aw * by - ax * bz + ay * bw + az * bx
    out[..., 2] = aw * bz + ax * by - ay * bx + az * bw
    out[..., 3] = aw * bw - ax * bx - ay * by - az * bz
    return out


def inv(q: np.ndarray) -> np.ndarray:
    """Inverse of unit quaternions (the conjugate)."""
    q = np.asarray(q, dtype=float)
    return q * np.array([-1.0, -1.0, -1.0, 1.0])


def inv_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``inv(a) * b`` (the conjugate's signs written into the product; no inverse formed)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    ax, ay, az, aw = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bx, by, bz, bw = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = aw * bx - ax * bw - ay * bz + az * by
    out[..., 1] = aw * by + ax * bz - ay * bw - az * bx
    out[..., 2] = aw * bz - ax * by + ay * bx - az * bw
    out[..., 3] = aw * bw + ax * bx + ay * by + az * bz
    return out


def mul_inv(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a * inv(b)``."""
    return mul(a, inv(b))


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross products of vectors (..., 3) that broadcast: ``np.cross`` written out, without
    its axis handling (a third of the time on the small batches of a solve)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(np.shape(a), np.shape(b)))
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def mul_vec(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v`` (..., 3) by unit quaternions ``q`` (..., 4)."""
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    vx, vy, vz = v[..., 0], v[..., 1], v[..., 2]
    # v + 2w (u x v) + u x 2(u x v), u = (x, y, z), written out (no stacked temporaries)
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    out = np.empty(np.broadcast_shapes(q.shape[:-1], v.shape[:-1]) + (3,))
    out[..., 0] = vx + w * tx + (y * tz - z * ty)
    out[..., 1] = vy + w * ty + (z * tx - x * tz)
    out[..., 2] = vz + w * tz + (x * ty - y * tx)
    return out


def inv_mul_vec(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v`` by the inverse of ``q``."""
    return mul_vec(inv(q), v)


def from_axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Quaternions rotating by ``angle`` (radians, (...)) about unit ``axis`` (..., 3)."""
    axis = normalize(axis)
    half = 0.5 * np.asarray(angle, dtype=float)
    out = np.empty(np.broadcast_shapes(axis.shape[:-1], half.shape) + (4,))
    out[..., :3] = axis * np.sin(half)[..., None]
    out[..., 3] = np.cos(half)
    return out


def from_yaw(theta: np.ndarray) -> np.ndarray:
    """Rotations by ``theta`` radians about +Y (a heading), shape ``theta.shape + (4,)``."""
    half = 0.5 * np.asarray(theta, dtype=float)
    z = np.zeros_like(half)
    return np.stack([z, np.sin(half), z, np.cos(half)], axis=-1)


def yaw(q: np.ndarray, forward=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Heading angle (radians about +Y) of the rotated ``forward`` axis projected on X-Z.

    ``atan2(x, z)`` of the rotated vector, so ``yaw(from_yaw(t)) == t`` for the default
    forward axis +Z.
    """
    f = mul_vec(q, np.broadcast_to(np.asarray(forward, dtype=float), np.shape(q)[:-1] + (3,)))
    return np.arctan2(f[..., 0], f[..., 2])


def between(a: np.ndarray, b: np.ndarray, eps: float = 1e-12) -> np.ndarray:
    """Shortest-arc rotations taking directions ``a`` onto ``b`` (..., 3)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    # (a x b, |a||b| + a.b) is the half-way rotation scaled by 2 |a||b| cos^2(half angle):
    # normalised once, with no unit vectors formed first
    ab = length(a) * length(b)
    c = cross(a, b)
    q = np.empty(c.shape[:-1] + (4,))
    q[..., :3] = c
    q[..., 3] = ab + dot(a, b)
    q[..., 3] = np.where(ab > 0.0, q[..., 3], 1.0)        # a zero vector: no rotation
    # Opposite vectors: rotate by pi about any axis orthogonal to a.
    opposite = q[..., 3] < eps * ab
    if np.any(opposite):
        ao = np.broadcast_to(a, c.shape)[opposite]
        ortho = np.cross(ao, np.array([1.0, 0.0, 0.0]))
        weak = np.linalg.norm(ortho, axis=-1) < 1e-6
        ortho[weak] = np.cross(ao[weak], np.array([0.0, 1.0, 0.0]))
        q[opposite] = np.concatenate([normalize(ortho), np.zeros(ortho.shape[:-1] + (1,))], axis=-1)
    return normalize(q)


def from_euler(order: str, angles: np.ndarray, *, degrees: bool = True) -> np.ndarray:
    """Quaternions from intrinsic Euler angles in BVH channel ``order`` (e.g. ``"ZXY"``).

    ``angles[..., k]`` is the angle about axis ``order[k]``; the rotation is
    ``R(order[0]) @ R(order[1]) @ R(order[2])`` (BVH semantics, scipy's upper-case order).
    """
    angles = np.asarray(angles, dtype=float)
    order = order.upper()
    if len(order) != 3 or set(order) - set("XYZ"):
        raise ValueError(f"Euler order: expected three of X, Y, Z such as 'ZXY', got {order!r}")
    half = 0.5 * (np.deg2rad(angles) if degrees else angles)
    c, s = np.cos(half), np.sin(half)
    q = None
    for k, axis in enumerate(order):
        e = np.zeros(angles.shape[:-1] + (4,))
        e[..., "XYZ".index(axis)] = s[..., k]
        e[..., 3] = c[..., k]
        q = e if q is None else mul(q, e)
    return q


def to_euler(order: str, q: np.ndarray, *, degrees: bool = True) -> np.ndarray:
    """Intrinsic Euler angles in ``order`` from quaternions; inverse of :func:`from_euler`."""
    q = np.asarray(q, dtype=float)
    flat = q.reshape(-1, 4)
    import warnings
    with warnings.catch_warnings():  # gimbal lock is exact enough for BVH output
        warnings.simplefilter("ignore", UserWarning)
        e = Rotation.from_quat(flat).as_euler(order.upper(), degrees=degrees)
    return e.reshape(q.shape[:-1] + (3,))


def to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) from quaternions (..., 4)."""
    q = np.asarray(q, dtype=float)
    return Rotation.from_quat(q.reshape(-1, 4)).as_matrix().reshape(q.shape[:-1] + (3, 3))


def canonical(q: np.ndarray) -> np.ndarray:
    """The representative with ``w >= 0`` (``q`` and ``-q`` are one rotation)."""
    q = np.asarray(q, dtype=float)
    return np.where(q[..., 3:4] < 0.0, -q, q)


def mean(q: np.ndarray) -> np.ndarray:
    """The mean rotation (..., 4) of quaternions ``q`` (N, ..., 4) over their first axis:
    each put in the hemisphere of the first, summed and normalised (the chordal mean, good
    for rotations that do not spread far)."""
    q = np.asarray(q, dtype=float)
    q = q * np.sign(np.sum(q * q[:1], axis=-1, keepdims=True) + 1e-300)
    return normalize(q.sum(axis=0))


def log(q: np.ndarray) -> np.ndarray:
    """Rotation vectors (axis * angle, radians) of unit quaternions, shortest arc."""
    q = canonical(q)
    v = q[..., :3]
    s = length(v)[..., None]
    angle = 2.0 * np.arctan2(s, q[..., 3:4])
    scale = np.where(s > 1e-12, angle / np.maximum(s, 1e-300), 2.0)
    return v * scale


def exp(r: np.ndarray) -> np.ndarray:
    """Unit quaternions from rotation vectors (inverse of :func:`log`)."""
    r = np.asarray(r, dtype=float)
    angle = length(r)[..., None]
    half = 0.5 * angle
    k = np.where(angle > 1e-12, np.sin(half) / np.maximum(angle, 1e-300), 0.5)
    out = np.empty(r.shape[:-1] + (4,))
    out[..., :3] = r * k
    out[..., 3:] = np.cos(half)
    return out


def slerp(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical interpolation from ``a`` (t=0) to ``b`` (t=1), shortest arc; ``t`` (...)."""
    t = np.asarray(t, dtype=float)[..., None]
    d = mul(inv(a), b)
    return mul(a, exp(log(d) * t))


def unroll(q: np.ndarray, axis: int = 0) -> np.ndarray:
    """Flip signs along ``axis`` (time) so consecutive quaternions lie in one hemisphere."""
    q = np.moveaxis(np.asarray(q, dtype=float), axis, 0).copy()
    if len(q) > 1:
        dots = np.sum(q[1:] * q[:-1], axis=-1)
        flips = np.cumprod(np.where(dots < 0.0, -1.0, 1.0), axis=0)
        q[1:] *= flips[..., None]
    return np.moveaxis(q, 0, axis)


def yaw_mul(theta: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``from_yaw(theta) * q`` without forming the yaw quaternion (``theta`` broadcasts
    against ``q[..., 0]``)."""
    q = np.asarray(q, dtype=float)
    half = 0.5 * np.asarray(theta, dtype=float)
    c, s = np.cos(half), np.sin(half)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.empty(np.broadcast_shapes(c.shape, x.shape) + (4,))
    out[..., 0] = c * x + s * z
    out[..., 1] = c * y + s * w
    out[..., 2] = c * z - s * x
    out[..., 3] = c * w - s * y
    return out


def yaw_rotate(theta: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Vectors ``v`` (..., 3) rotated by ``theta`` radians about +Y."""
    v = np.asarray(v, dtype=float)
    theta = np.asarray(theta, dtype=float)
    c, s = np.cos(theta), np.sin(theta)
    x, z = v[..., 0], v[..., 2]
    out = np.empty(np.broadcast_shapes(c.shape, x.shape) + (3,))
    out[..., 0] = c * x + s * z
    out[..., 1] = v[..., 1]
    out[..., 2] = c * z - s * x
    return out
