"""Rotation utilities against scipy's independent implementation."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ilckit.geometry import matrix_to_quat, pose_error, quat_to_matrix, so3_exp, so3_log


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
    error = pose_error(np.ones(3), target, np.zeros(3), r)
    np.testing.assert_allclose(error, [1, 1, 1, *delta], atol=1e-12)
