"""The nominal Pinocchio model against MuJoCo's plant without mismatch, and IRLC eqs. (3)-(5)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from ilckit.model import NominalModel
from ilckit.sim.plant import Plant
from tests.conftest import robot

TOL = 1e-6  # issue contract: Pinocchio vs MuJoCo to 1e-6


def random_configurations(r, count: int = 20, seed: int = 7) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo = np.maximum(r.q_min, -np.pi)
    hi = np.minimum(r.q_max, np.pi)
    return rng.uniform(lo, hi, size=(count, r.dof))


def assert_model_is_plant(r, count: int = 20) -> tuple[NominalModel, Plant]:  # type: ignore[no-untyped-def]
    """Pinocchio's M, G, J and TCP pose equal MuJoCo's (no mismatch) to TOL at seeded configurations."""
    model = NominalModel(r)
    plant = Plant(r)
    m, d = plant.model, plant.data
    full = np.zeros((r.dof, r.dof))
    jacp, jacr = np.zeros((3, r.dof)), np.zeros((3, r.dof))
    for q in random_configurations(r, count=count):
        d.qpos[:] = q
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, full)
        mujoco.mj_jacSite(m, d, jacp, jacr, plant.ee_site)
        np.testing.assert_allclose(model.mass_matrix(q), full, atol=TOL, rtol=0)
        np.testing.assert_allclose(model.gravity(q), d.qfrc_bias, atol=TOL, rtol=0)
        np.testing.assert_allclose(model.jacobian(q), np.vstack([jacp, jacr]), atol=TOL, rtol=0)
        position, rotation = model.pose(q)
        np.testing.assert_allclose(position, d.site_xpos[plant.ee_site], atol=TOL, rtol=0)
        np.testing.assert_allclose(rotation, d.site_xmat[plant.ee_site].reshape(3, 3), atol=TOL, rtol=0)
    return model, plant


@pytest.mark.parametrize("name", ["panda", "ra605"])
def test_pinocchio_matches_mujoco(name: str) -> None:
    assert_model_is_plant(robot(name))


@pytest.mark.parametrize("name", ["panda", "ra605"])
def test_bias_forces_match_mujoco_at_speed(name: str) -> None:
    """C(q, qd) qd + G(q) from Pinocchio equals MuJoCo's qfrc_bias at non-zero velocity."""
    r = robot(name)
    model, plant = NominalModel(r), Plant(r)
    rng = np.random.default_rng(3)
    for q in random_configurations(r, 5):
        qd = rng.uniform(-1, 1, r.dof)
        plant.data.qpos[:], plant.data.qvel[:] = q, qd
        mujoco.mj_forward(plant.model, plant.data)
        expected = plant.data.qfrc_bias
        np.testing.assert_allclose(model.coriolis(q, qd) @ qd + model.gravity(q), expected, atol=TOL, rtol=0)
        np.testing.assert_allclose(model.inverse_dynamics(q, qd, np.zeros(r.dof)), expected, atol=TOL, rtol=0)


def test_jacobian_matches_finite_differences(panda_model: NominalModel) -> None:
    """Rows of J against central differences of the pose (rotation via the SO(3) log), step 1e-6."""
    from ilckit.geometry import so3_log

    q = panda_model.robot.q_home
    jac = panda_model.jacobian(q)
    eps = 1e-6
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = eps
        p1, r1 = panda_model.pose(q + dq)
        p0, r0 = panda_model.pose(q - dq)
        np.testing.assert_allclose((p1 - p0) / (2 * eps), jac[:3, j], atol=1e-7)
        np.testing.assert_allclose(so3_log(r1 @ r0.T) / (2 * eps), jac[3:, j], atol=1e-7)


def test_jacobian_dot_matches_finite_differences(ra605_model: NominalModel) -> None:
    q = ra605_model.robot.q_home
    qd = np.array([0.3, -0.2, 0.4, 0.5, -0.6, 0.7])
    eps = 1e-6
    numeric = (ra605_model.jacobian(q + eps * qd) - ra605_model.jacobian(q - eps * qd)) / (2 * eps)
    np.testing.assert_allclose(ra605_model.jacobian_dot(q, qd), numeric, atol=1e-7)


def test_cartesian_dynamics_eqs_3_to_5(panda_model: NominalModel) -> None:
    """M_xi, C_xi, G_xi reproduce the joint dynamics: J^T (M_xi xi_dd + C_xi xi_d + G_xi) = M qdd + C qd + G."""
    q = np.array([0.1, 0.4, -0.1, -2.0, 0.2, 2.4])
    qd = np.array([0.2, -0.3, 0.1, 0.4, -0.2, 0.3])
    qdd = np.array([1.0, -0.5, 0.3, 0.2, -0.4, 0.6])
    m_xi, c_xi, g_xi = panda_model.cartesian_dynamics(q, qd)
    jac = panda_model.jacobian(q)
    xi_dot = jac @ qd
    xi_ddot = jac @ qdd + panda_model.jacobian_dot(q, qd) @ qd
    lhs = jac.T @ (m_xi @ xi_ddot + c_xi @ xi_dot + g_xi)
    np.testing.assert_allclose(lhs, panda_model.inverse_dynamics(q, qd, qdd), atol=1e-9)
    assert np.all(np.linalg.eigvalsh(m_xi) > 0)  # eq. (6)


def test_cartesian_inertia_calibration(panda_model: NominalModel) -> None:
    """ROBOT_DATA calibration: translational Lambda eigenvalues about 4.9, 10.6, 10.9 kg at the given q."""
    q = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 1.9])
    m_xi, _, _ = panda_model.cartesian_dynamics(q, np.zeros(6))
    np.testing.assert_allclose(np.linalg.eigvalsh(m_xi[:3, :3]), [4.9, 10.6, 10.9], atol=0.06)


def test_inverse_kinematics_round_trip(panda_model: NominalModel) -> None:
    q_target = np.array([0.2, 0.5, -0.1, -1.9, 0.1, 2.3])
    position, rotation = panda_model.pose(q_target)
    q = panda_model.inverse_kinematics(position, rotation, panda_model.robot.q_home)
    p, r = panda_model.pose(q)
    np.testing.assert_allclose(p, position, atol=1e-9)
    np.testing.assert_allclose(r, rotation, atol=1e-9)


def test_inverse_kinematics_unreachable(panda_model: NominalModel) -> None:
    from ilckit.errors import KinematicsError

    with pytest.raises(KinematicsError, match="not reachable"):
        panda_model.inverse_kinematics(np.array([3.0, 0, 0]), np.eye(3), panda_model.robot.q_home, iters=30)


def test_failures_that_are_not_settings_have_their_own_kind(panda_model: NominalModel) -> None:
    """A singular Jacobian and an unreachable pose are KinematicsError, a solve that does not finish SolverError:
    IlckitErrors (the command line prints one line, exit 2) and RuntimeErrors, not ConfigErrors."""
    from ilckit.errors import ConfigError, IlckitError, KinematicsError, SolverError

    for kind in (KinematicsError, SolverError):
        assert issubclass(kind, IlckitError) and issubclass(kind, RuntimeError) and not issubclass(kind, ConfigError)
    q = np.zeros(6)  # the Panda stretched upright: joints 1, 3 and 5 on one line, the TCP Jacobian loses rank
    assert np.linalg.cond(panda_model.jacobian(q)) > 1e8
    with pytest.raises(KinematicsError, match="the Jacobian is singular at q"):
        panda_model.cartesian_dynamics(q, np.zeros(6))
