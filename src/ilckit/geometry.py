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


def quat_to_matrix(quat: np.ndarray) -> np.ndarray:
    """Rotation matrices of unit quaternions (x, y, z, w), (..., 4) -> (..., 3, 3)."""
    q = np.asarray(quat, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.empty(q.shape[:-1] + (3, 3))
    out[..., 0, 0] = 1 - 2 * (y * y + z * z)
    out[..., 0, 1] = 2 * (x * y - z * w)
    out[..., 0, 2] = 2 * (x * z + y * w)
    out[..., 1, 0] = 2 * (x * y + z * w)
    out[..., 1, 1] = 1 - 2 * (x * x + z * z)
    out[..., 1, 2] = 2 * (y * z - x * w)
    out[..., 2, 0] = 2 * (x * z - y * w)
    out[..., 2, 1] = 2 * (y * z + x * w)
    out[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return out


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


def pose_error(
    position_target: np.ndarray, rotation_target: np.ndarray, position: np.ndarray, rotation: np.ndarray
) -> np.ndarray:
    """Pose error (p_t - p, log(R_t R^T)) in the base frame, (..., 6); see the module docstring."""
    out = np.empty(np.broadcast_shapes(np.shape(position_target), np.shape(position))[:-1] + (6,))
    out[..., :3] = position_target - position
    out[..., 3:] = so3_log(rotation_target @ np.swapaxes(rotation, -1, -2))
    return out
