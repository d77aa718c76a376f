"""What the controller knows: the nominal rigid-body model, from Pinocchio.

All Jacobians are of the end-effector (TCP) frame in the base-aligned convention
(Pinocchio's ``LOCAL_WORLD_ALIGNED``): rows 0-2 map joint speeds to the linear
velocity of the TCP origin, rows 3-5 to the angular velocity, both in the base
frame. The pose error convention is that of :mod:`ilckit.geometry`.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ilckit.errors import ConfigError, KinematicsError
from ilckit.geometry import matrix_to_quat
from ilckit.robots.base import Robot

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class NominalModel:
    """Rigid-body dynamics of a :class:`~ilckit.robots.Robot` as the controller knows it.

    The model includes the robot's nominal armature (reflected rotor inertia) on the
    diagonal of M(q). Gravity is (0, 0, -9.81) m/s^2 in the base frame.

    Args:
        robot: The robot description.
        kinematics_only: Why its dynamics are not to be used (its URDF's mass properties failed
            a check; ``ilckit update`` still checks joints with its kinematics), or "".
    """

    def __init__(self, robot: Robot, *, kinematics_only: str = "") -> None:
        self.robot = robot
        self.kinematics_only = kinematics_only
        self.model = pin.buildModelFromXML(robot.tree.to_urdf())
        self.model.armature = np.asarray(robot.armature, dtype=float).copy()
        self.data = self.model.createData()
        # the link's frame: a joint may carry the link's name (SO-100's "gripper"), and its frame differs
        self.ee_id = self.model.getFrameId(robot.ee_frame, pin.FrameType.BODY)
        self.nq = self.model.nq

    def _check(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.nq,):
            raise ConfigError(f"q has shape {q.shape}, expected ({self.nq},)")
        return q

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia M(q) [kg m^2], (n, n), symmetric."""
        m = pin.crba(self.model, self.data, self._check(q))
        return np.triu(m) + np.triu(m, 1).T

    def coriolis(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Coriolis matrix C(q, qd) with dM/dt - 2C skew-symmetric, (n, n)."""
        return pin.computeCoriolisMatrix(self.model, self.data, self._check(q), np.asarray(qd, float)).copy()

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Gravity torques G(q) [N m], (n,)."""
        return pin.computeGeneralizedGravity(self.model, self.data, self._check(q)).copy()

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """M(q) qdd + C(q, qd) qd + G(q) [N m], (n,)."""
        return pin.rnea(self.model, self.data, self._check(q), np.asarray(qd, float), np.asarray(qdd, float)).copy()

    def pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """TCP position [m], (3,), and rotation (base <- TCP), (3, 3)."""
        pin.framesForwardKinematics(self.model, self.data, self._check(q))
        placement = self.data.oMf[self.ee_id]
        return placement.translation.copy(), placement.rotation.copy()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """TCP Jacobian J(q), (6, n), base-aligned (see the module docstring)."""
        pin.computeJointJacobians(self.model, self.data, self._check(q))
        pin.updateFramePlacements(self.model, self.data)
        return pin.getFrameJacobian(self.model, self.data, self.ee_id, LWA)

    def jacobian_dot(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Time derivative dJ/dt(q, qd), (6, n), same convention as :meth:`jacobian`."""
        pin.computeJointJacobiansTimeVariation(self.model, self.data, self._check(q), np.asarray(qd, float))
        pin.updateFramePlacements(self.model, self.data)
        return pin.getFrameJacobianTimeVariation(self.model, self.data, self.ee_id, LWA)

    def cartesian_dynamics(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """M_xi, C_xi and G_xi of IRLC eqs. (3)-(5).

        M_xi = J^-T M J^-1, C_xi = J^-T (C - M J^-1 dJ/dt) J^-1, G_xi = J^-T G, for a
        square, full-rank J (a non-redundant 6-DOF arm). A redundant arm (J is 6 x n, n > 6)
        takes the dynamically consistent inverse J# = M^-1 J^T M_xi in place of J^-1, with
        M_xi = (J M^-1 J^T)^-1 (Khatib's operational-space inertia): the same formulas, the
        6 x 6 dynamics the TCP shows when the nullspace carries no load. For a square J the
        two are the same.

        Raises:
            ConfigError: J has fewer than 6 columns.
            KinematicsError: J is singular at q.
        """
        jac = self.jacobian(q)
        if jac.shape[1] < jac.shape[0]:
            raise ConfigError(f"cartesian_dynamics needs at least 6 joints; this robot's Jacobian is {jac.shape}")
        if np.linalg.cond(jac) > 1e8:
            raise KinematicsError(f"cartesian_dynamics: the Jacobian is singular at q = {np.round(q, 4).tolist()}")
        m = self.mass_matrix(q)
        if jac.shape[0] == jac.shape[1]:
            jinv = np.linalg.inv(jac)
        else:  # the dynamically consistent inverse
            m_inv_jt = np.linalg.solve(m, jac.T)
            jinv = m_inv_jt @ np.linalg.inv(jac @ m_inv_jt)
        m_xi = jinv.T @ m @ jinv
        c_xi = jinv.T @ (self.coriolis(q, qd) - m @ jinv @ self.jacobian_dot(q, qd)) @ jinv
        g_xi = jinv.T @ self.gravity(q)
        return m_xi, c_xi, g_xi

    def pose_trajectory(self, q: np.ndarray, qd: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """TCP poses (x, y, z, qx, qy, qz, qw), (N, 7), and twists (v, omega), (N, 6), of joint samples."""
        q = np.asarray(q, dtype=float)
        poses = np.empty((len(q), 7))
        twists = np.zeros((len(q), 6))
        rotations = np.empty((len(q), 3, 3))
        for k, qk in enumerate(q):
            pin.computeJointJacobians(self.model, self.data, qk)
            pin.updateFramePlacements(self.model, self.data)
            placement = self.data.oMf[self.ee_id]
            poses[k, :3] = placement.translation
            rotations[k] = placement.rotation
            if qd is not None:
                twists[k] = pin.getFrameJacobian(self.model, self.data, self.ee_id, LWA) @ qd[k]
        poses[:, 3:] = matrix_to_quat(rotations)
        return poses, twists

    def inverse_kinematics(
        self,
        position: np.ndarray,
        rotation: np.ndarray,
        q_init: np.ndarray,
        *,
        tol: float = 1e-10,
        iters: int = 200,
        bounds: tuple[np.ndarray, np.ndarray] | None = None,
        position_only: bool = False,
        damping: float = 1e-8,
    ) -> np.ndarray:
        """Joint positions that put the TCP at (position, rotation), by damped Newton steps.

        Args:
            position: TCP position [m], (3,).
            rotation: TCP rotation (base <- TCP), (3, 3); ignored with ``position_only``.
            q_init: Start [rad], (n,).
            tol: Stop when the norm of the error (position [m], rotation vector [rad]) is below it.
            iters: Newton steps at most.
            bounds: (lower, upper) joint limits to clip every step into, or None.
            position_only: Ask for the position alone (an arm with fewer than six joints).
            damping: Levenberg-Marquardt damping of J J^T.

        Raises:
            KinematicsError: No solution within ``iters`` steps (pose out of reach).
        """
        q = self._check(q_init).copy()
        rows = slice(0, 3) if position_only else slice(0, 6)
        for _ in range(iters):
            p, r = self.pose(q)
            err = np.concatenate([position - p, pin.log3(rotation @ r.T)])[rows]
            if np.linalg.norm(err) < tol:
                return q
            jac = self.jacobian(q)[rows]
            q += jac.T @ np.linalg.solve(jac @ jac.T + damping * np.eye(len(err)), err)
            if bounds is not None:
                np.clip(q, bounds[0], bounds[1], out=q)
        raise KinematicsError(
            f"inverse kinematics: pose p = {np.round(position, 4).tolist()} is not reachable from "
            f"q = {np.round(q_init, 3).tolist()} (residual {np.linalg.norm(err):.2e}); move the target"
        )


def cartesian_signals(model: NominalModel, q: np.ndarray, qd: np.ndarray, tau_ext: np.ndarray) -> dict[str, np.ndarray]:
    """TCP pose, twist and external wrench per sample from joint data (nominal kinematics).

    Pinocchio alone (the compiled loop's :func:`ilckit.native.cartesian_signals` is its fast twin):
    ``ilckit update --robot ... --twist-from-joints`` uses it on a log without loading the simulator.
    """
    samples = len(q)
    pose = np.empty((samples, 7))
    rotation = np.empty((samples, 3, 3))
    jac = np.empty((samples, 6, q.shape[1]))
    m, d, fid = model.model, model.data, model.ee_id
    for k in range(samples):
        pin.computeJointJacobians(m, d, q[k])
        placement = pin.updateFramePlacement(m, d, fid)
        jac[k] = pin.getFrameJacobian(m, d, fid, LWA)
        pose[k, :3] = placement.translation
        rotation[k] = placement.rotation
    pose[:, 3:] = matrix_to_quat(rotation)
    twist = np.einsum("kij,kj->ki", jac, qd)
    # tau_ext = J^T F_ext  ->  F_ext = (J^T)^-1 tau_ext at a square J with |det J| > 1e-9, else least squares
    # (a redundant arm, a singular sample), sample by sample; no external torque, no wrench
    jac_t = np.swapaxes(jac, 1, 2)
    wrench = np.zeros((samples, 6))
    loaded = np.any(tau_ext != 0, axis=1)
    solve = loaded & (jac.shape[1] == jac.shape[2])
    if np.any(solve):
        solve[solve] = np.abs(np.linalg.det(jac[solve])) > 1e-9
        wrench[solve] = np.linalg.solve(jac_t[solve], tau_ext[solve][:, :, None])[:, :, 0]
    least = loaded & ~solve
    if np.any(least):
        wrench[least] = np.einsum("kij,kj->ki", np.linalg.pinv(jac_t[least], rcond=1e-10), tau_ext[least])
    return {"pose": pose, "twist": twist, "wrench_ext": wrench}
