"""Rotations: quaternions (ROS order x, y, z, w), SO(3) log and exp, pose errors.

Convention used throughout ilckit: a pose is a position p [m] and a rotation
matrix R (base frame <- TCP frame). The pose error of a target (p_t, R_t) against
the actual (p, R) is

    e = (p_t - p,  log(R_t R^T))

where log maps a rotation to its rotation vector (axis times angle, |angle| <= pi)
expressed in the base frame. It is the error that a spring in the base frame
pulls along; its time derivative for a fixed target is minus the angular
velocity (to first order), which is why twists are (v, omega) in the base frame.
"""

from __future__ import annotations

import numpy as np

from ilckit import kernels


def quat_to_matrix(quat: np.ndarray) -> np.ndarray:
    """Rotation matrices of unit quaternions (x, y, z, w), (..., 4) -> (..., 3, 3).

    The quaternions are normalized first. Products are formed once on contiguous
    components (the same IEEE operations as the textbook formula, so the same bits).
    """
    q = np.asarray(quat, dtype=float)
    fast = kernels.quat_to_matrix(q.reshape(-1, 4)) if q.ndim >= 1 and q.shape[-1] == 4 else None
    if fast is not None:
        return fast.reshape(q.shape[:-1] + (3, 3))
    x, y, z, w = _components(q)
    norm = x * x
    norm += y * y
    norm += z * z
    norm += w * w
    np.sqrt(norm, out=norm)
    for c in (x, y, z, w):
        c /= norm
    xx, yy, zz = x * x, y * y, z * z
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    out = np.empty((len(x), 3, 3))
    out[:, 0, 0] = 1 - 2 * (yy + zz)
    out[:, 0, 1] = 2 * (xy - zw)
    out[:, 0, 2] = 2 * (xz + yw)
    out[:, 1, 0] = 2 * (xy + zw)
    out[:, 1, 1] = 1 - 2 * (xx + zz)
    out[:, 1, 2] = 2 * (yz - xw)
    out[:, 2, 0] = 2 * (xz - yw)
    out[:, 2, 1] = 2 * (yz + xw)
    out[:, 2, 2] = 1 - 2 * (xx + yy)
    return out.reshape(q.shape[:-1] + (3, 3))


def _components(q: np.ndarray) -> list[np.ndarray]:
    """The last axis of ``q`` as contiguous 1-D copies (arithmetic on them is faster than on strided views)."""
    flat = q.reshape(-1, q.shape[-1])
    return [np.array(flat[:, i]) for i in range(q.shape[-1])]


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products a b of quaternions (x, y, z, w), (..., 4) -> (..., 4): R(a b) = R(a) R(b)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    shape = np.broadcast_shapes(a.shape, b.shape)
    x1, y1, z1, w1 = _components(np.broadcast_to(a, shape))
    x2, y2, z2, w2 = _components(np.broadcast_to(b, shape))
    out = np.empty((4, len(x1)))
    x, y, z, w = out
    np.multiply(w1, x2, out=x)
    x += x1 * w2
    x += y1 * z2
    x -= z1 * y2
    np.multiply(w1, y2, out=y)
    y += y1 * w2
    y += z1 * x2
    y -= x1 * z2
    np.multiply(w1, z2, out=z)
    z += z1 * w2
    z += x1 * y2
    z -= y1 * x2
    np.multiply(w1, w2, out=w)
    w -= x1 * x2
    w -= y1 * y2
    w -= z1 * z2
    return out.T.reshape(shape)


def rotvec_to_quat(rotvec: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w) of rotation vectors, (..., 3) -> (..., 4); the rotation is :func:`so3_exp`'s."""
    v = np.asarray(rotvec, dtype=float)
    x, y, z = _components(v)
    angle = x * x
    angle += y * y
    angle += z * z
    np.sqrt(angle, out=angle)
    np.maximum(angle, _TINY, out=angle)  # sin(angle / 2) / angle -> 1/2 (exactly) as angle -> 0
    half = 0.5 * angle
    out = np.empty((4, len(x)))
    scale = np.sin(half)
    scale /= angle
    np.multiply(x, scale, out=out[0])
    np.multiply(y, scale, out=out[1])
    np.multiply(z, scale, out=out[2])
    np.cos(half, out=out[3])
    return out.T.reshape(v.shape[:-1] + (4,))


def quat_error(target: np.ndarray, actual: np.ndarray) -> np.ndarray:
    """log(R_t R^T) from quaternions (x, y, z, w), (..., 4) -> (..., 3), as :func:`so3_log` of the matrices.

    The quaternion of R_t R^T is q_t q^*, taken with w >= 0; its rotation vector is
    2 atan(|v| / w) v / |v| (|v| -> 0: 2 v / w). Neither input needs to be normalized.
    """
    target, actual = np.asarray(target, dtype=float), np.asarray(actual, dtype=float)
    shape = np.broadcast_shapes(target.shape, actual.shape)
    xt, yt, zt, wt = _components(np.broadcast_to(target, shape))
    xa, ya, za, wa = _components(np.broadcast_to(actual, shape))
    w = wt * wa
    w += xt * xa
    w += yt * ya
    w += zt * za
    v = np.empty((3, len(w)))
    x, y, z = v
    np.multiply(wa, xt, out=x)
    x -= wt * xa
    x -= yt * za
    x += zt * ya
    np.multiply(wa, yt, out=y)
    y -= wt * ya
    y -= zt * xa
    y += xt * za
    np.multiply(wa, zt, out=z)
    z -= wt * za
    z -= xt * ya
    z += yt * xa
    norm = x * x
    norm += y * y
    norm += z * z
    np.sqrt(norm, out=norm)
    np.maximum(norm, _TINY, out=norm)  # atan(n / w) / n -> 1 / w (to rounding) as n -> 0
    sign = (w < 0).astype(float)  # q and -q are one rotation: take w >= 0, as matrix_to_quat does
    sign *= -2.0
    sign += 1.0
    with np.errstate(divide="ignore"):  # w = 0 is a half turn: atan(inf) = pi / 2
        half = np.abs(w)
        np.divide(norm, half, out=half)
    np.arctan(half, out=half)
    half *= 2.0
    half /= norm
    half *= sign
    v *= half
    return v.T.reshape(shape[:-1] + (3,))


def offset_poses(poses: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """Poses moved by a pose offset, (p + d_p, Exp(d_r) R) per sample, (N, 7) and (N, 6) -> (N, 7).

    The inverse of the pose error: the error of the result against ``poses`` is ``offset``
    (for rotations below a half turn). Quaternions come out unit but with either sign of w.
    """
    fast = kernels.offset_poses(poses, offset)
    if fast is not None:
        return fast
    out = np.empty((len(poses), 7))
    for i in range(3):  # column by column: numpy is slow on arrays only 3 wide
        np.add(poses[:, i], offset[:, i], out=out[:, i])
    quat = quat_multiply(rotvec_to_quat(offset[:, 3:]), poses[:, 3:]).T  # (4, N), contiguous rows
    for i in range(4):
        out[:, 3 + i] = quat[i]
    return out


#: The six Cartesian DOFs in the order of a pose error, twist or wrench: base-frame translation, then rotation.
DOFS = ("x", "y", "z", "rx", "ry", "rz")
#: Lower bound on the angles divided by above: small enough to be exact, large enough not to underflow.
_TINY = 1e-150


def matrix_to_quat(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w) with w >= 0 of rotation matrices, (..., 3, 3) -> (..., 4).

    Shepperd's method, vectorized: each matrix divides by the largest of 4w^2, 4x^2,
    4y^2, 4z^2, so no branch loses precision.
    """
    r = np.asarray(rotation, dtype=float)
    m = r.reshape(-1, 3, 3)
    m00, m11, m22 = m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]
    # 4 candidate (unnormalized) quaternions, one per pivot, as rows (x, y, z, w)
    cand = np.empty((4, m.shape[0], 4))
    cand[0] = np.stack(
        [m[:, 2, 1] - m[:, 1, 2], m[:, 0, 2] - m[:, 2, 0], m[:, 1, 0] - m[:, 0, 1], 1 + m00 + m11 + m22], 1
    )
    cand[1] = np.stack(
        [1 + m00 - m11 - m22, m[:, 0, 1] + m[:, 1, 0], m[:, 0, 2] + m[:, 2, 0], m[:, 2, 1] - m[:, 1, 2]], 1
    )
    cand[2] = np.stack(
        [m[:, 0, 1] + m[:, 1, 0], 1 - m00 + m11 - m22, m[:, 1, 2] + m[:, 2, 1], m[:, 0, 2] - m[:, 2, 0]], 1
    )
    cand[3] = np.stack(
        [m[:, 0, 2] + m[:, 2, 0], m[:, 1, 2] + m[:, 2, 1], 1 - m00 - m11 + m22, m[:, 1, 0] - m[:, 0, 1]], 1
    )
    pick = np.argmax(np.stack([m00 + m11 + m22, m00, m11, m22], 1), axis=1)
    out = cand[pick, np.arange(m.shape[0])]
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    out *= np.where(out[:, 3:4] < 0, -1.0, 1.0)
    return out.reshape(r.shape[:-2] + (4,))


def so3_exp(rotvec: np.ndarray) -> np.ndarray:
    """Rotation matrices of rotation vectors (Rodrigues), (..., 3) -> (..., 3, 3)."""
    v = np.asarray(rotvec, dtype=float)
    angle = np.linalg.norm(v, axis=-1)[..., None, None]
    k = np.zeros(v.shape[:-1] + (3, 3))
    k[..., 0, 1], k[..., 0, 2], k[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    k[..., 1, 0], k[..., 2, 0], k[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    small = angle < 1e-8
    safe = np.where(small, 1.0, angle)
    a = np.where(small, 1.0 - angle**2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - angle**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    return np.eye(3) + a * k + b * (k @ k)


def so3_log(rotation: np.ndarray) -> np.ndarray:
    """Rotation vectors (axis times angle in [0, pi]) of rotation matrices, (..., 3, 3) -> (..., 3)."""
    r = np.asarray(rotation, dtype=float)
    # via the quaternion: robust near 0 and near pi
    q = matrix_to_quat(r)
    vec, w = q[..., :3], q[..., 3]
    norm = np.linalg.norm(vec, axis=-1)
    angle = 2.0 * np.arctan2(norm, w)
    small = norm < 1e-12
    scale = np.where(small, 2.0 / np.where(w == 0, 1.0, w), angle / np.where(small, 1.0, norm))
    return vec * scale[..., None]


def pose_error_series(target: np.ndarray, actual: np.ndarray) -> np.ndarray:
    """(p_t - p, log(R_t R^T)) per sample of two (N, 7) pose arrays, (N, 6).

    The rotation error is taken on the quaternions (:func:`~ilckit.geometry.quat_error`),
    which equals :func:`~ilckit.geometry.so3_log` of the matrices to rounding.
    """
    fast = kernels.pose_error(target, actual)
    if fast is not None:
        return fast
    out = np.empty((len(target), 6))
    for i in range(3):  # column by column: numpy is slow on arrays only 3 wide
        np.subtract(target[:, i], actual[:, i], out=out[:, i])
    rotation = quat_error(target[:, 3:], actual[:, 3:]).T  # (3, N), contiguous rows
    for i in range(3):
        out[:, 3 + i] = rotation[i]
    return out


def reference_twist(poses: np.ndarray, dt: float) -> np.ndarray:
    """Twist (v, omega) of a pose trajectory by central differences (one-sided at the ends), (N, 6)."""
    out = np.zeros((len(poses), 6))
    out[:, :3] = np.gradient(poses[:, :3], dt, axis=0)
    quat = poses[:, 3:]
    if len(poses) > 2:
        out[1:-1, 3:] = quat_error(quat[2:], quat[:-2]) / (2 * dt)
    out[0, 3:] = quat_error(quat[1], quat[0]) / dt
    out[-1, 3:] = quat_error(quat[-1], quat[-2]) / dt
    return out
