"""Rotation utilities against scipy's independent implementation."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ilckit import kernels
from ilckit.geometry import (
    matrix_to_quat,
    offset_poses,
    pose_error_series,
    quat_error,
    quat_multiply,
    quat_to_matrix,
    rotvec_to_quat,
    so3_exp,
    so3_log,
)


def test_quaternions_match_scipy() -> None:
    rotations = Rotation.random(200, random_state=3)
    quat = rotations.as_quat()  # scipy: (x, y, z, w)
    quat *= np.where(quat[:, 3:] < 0, -1, 1)
    np.testing.assert_allclose(quat_to_matrix(quat), rotations.as_matrix(), atol=1e-12)
    np.testing.assert_allclose(matrix_to_quat(rotations.as_matrix()), quat, atol=1e-12)


def test_log_exp_match_scipy_rotvec() -> None:
    rotations = Rotation.random(200, random_state=4)
    np.testing.assert_allclose(so3_log(rotations.as_matrix()), rotations.as_rotvec(), atol=1e-10)
    np.testing.assert_allclose(so3_exp(rotations.as_rotvec()), rotations.as_matrix(), atol=1e-12)
    tiny = np.array([1e-10, -2e-10, 3e-10])
    np.testing.assert_allclose(so3_log(so3_exp(tiny)), tiny, atol=1e-18)


def test_pose_error_convention() -> None:
    """e_rot = log(R_t R^T) is the base-frame rotation that carries R onto R_t."""
    r = Rotation.random(random_state=5).as_matrix()
    delta = np.array([0.1, -0.2, 0.05])
    target = so3_exp(delta) @ r
    error = pose_error_series(np.array([[1, 1, 1, *matrix_to_quat(target)]]), np.array([[0, 0, 0, *matrix_to_quat(r)]]))
    np.testing.assert_allclose(error[0], [1, 1, 1, *delta], atol=1e-12)


def test_quat_to_matrix_is_the_textbook_formula_to_the_bit() -> None:
    """Normalize, then R = I + 2 w [v]x + 2 [v]x^2 written out, as ilckit computed it before (same operations)."""
    quat = np.random.default_rng(6).normal(size=(500, 4))
    q = quat / np.linalg.norm(quat, axis=-1, keepdims=True)
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    expected = np.stack([np.stack(row, -1) for row in rows], -2)
    with kernels.reference():  # the numpy code: the same operations, so the same bits
        assert np.array_equal(quat_to_matrix(quat), expected)
        assert np.array_equal(quat_to_matrix(quat[0]), expected[0])
    # the compiled kernel scales by 2 / |q|^2 instead of normalizing: equal to rounding (entries are <= 1)
    np.testing.assert_allclose(quat_to_matrix(quat), expected, rtol=0, atol=2e-15)
    assert quat_to_matrix(quat.reshape(5, 100, 4)).shape == (5, 100, 3, 3)


def test_quaternion_products_exp_and_error_match_the_matrices() -> None:
    """R(a b) = R(a) R(b); R(rotvec_to_quat(v)) = so3_exp(v); quat_error(t, a) = so3_log(R_t R_a^T), all to 1e-14."""
    rng = np.random.default_rng(7)
    a, b = Rotation.random(300, random_state=8).as_quat(), Rotation.random(300, random_state=9).as_quat()
    np.testing.assert_allclose(quat_to_matrix(quat_multiply(a, b)), quat_to_matrix(a) @ quat_to_matrix(b), atol=1e-14)
    axis = rng.normal(size=(300, 3))
    rotvec = (
        axis / np.linalg.norm(axis, axis=1, keepdims=True) * np.exp(rng.uniform(np.log(1e-12), np.log(3.1), (300, 1)))
    )
    rotvec[0] = 0.0
    np.testing.assert_allclose(quat_to_matrix(rotvec_to_quat(rotvec)), so3_exp(rotvec), atol=1e-15)
    target = quat_multiply(rotvec_to_quat(rotvec), a)
    expected = so3_log(quat_to_matrix(target) @ np.swapaxes(quat_to_matrix(a), 1, 2))
    np.testing.assert_allclose(quat_error(target, a), expected, atol=2e-15)
    np.testing.assert_allclose(quat_error(target, a), rotvec, atol=2e-15)
    # either sign and any scale of a quaternion is the same rotation
    np.testing.assert_allclose(quat_error(-2.0 * target, 0.5 * a), rotvec, atol=2e-15)
    np.testing.assert_array_equal(quat_error(a, a), np.zeros((300, 3)))
    half_turn = quat_error(np.array([0.0, 0.0, 1.0, 0.0]), np.array([0.0, 0.0, 0.0, 1.0]))
    np.testing.assert_allclose(half_turn, [0.0, 0.0, np.pi], atol=1e-15)


def test_offset_poses_inverts_the_pose_error() -> None:
    rng = np.random.default_rng(10)
    poses = np.hstack([rng.normal(size=(200, 3)), Rotation.random(200, random_state=11).as_quat()])
    offset = np.hstack([rng.normal(size=(200, 3)), 0.5 * rng.normal(size=(200, 3))])
    moved = offset_poses(poses, offset)
    np.testing.assert_allclose(np.linalg.norm(moved[:, 3:], axis=1), 1.0, atol=1e-15)
    np.testing.assert_allclose(pose_error_series(moved, poses), offset, atol=1e-14)
