"""Cartesian impedance control, IRLC eq. (8): statics against K^-1 F, dynamics against a mass-spring-damper."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from ilckit.control import CartesianImpedance
from ilckit.errors import ConfigError
from ilckit.model import NominalModel
from ilckit.references import CartesianReference
from ilckit.runner import run_trial
from ilckit.sim.plant import Plant

K = np.array([150.0, 150.0, 150.0, 15.0, 15.0, 15.0])
D = np.array([50.0, 50.0, 50.0, 10.0, 10.0, 10.0])


def constant_reference(position: np.ndarray, rotation: np.ndarray, seconds: float) -> CartesianReference:
    samples = int(round(seconds / 1e-3)) + 1
    t = np.arange(samples) * 1e-3
    return CartesianReference(t, np.repeat(position[None], samples, 0), np.repeat(rotation[None], samples, 0))


def test_static_deflection_equals_compliance(panda, panda_model: NominalModel) -> None:
    """Under a constant external force at the TCP the rest deflection is K^-1 F, within 1 %."""
    position, rotation = panda_model.pose(panda.q_home)
    force = np.array([3.0, -2.0, 4.0, 0.0, 0.0, 0.0])
    trial = run_trial(
        Plant(panda), CartesianImpedance(panda_model, K, D), constant_reference(position, rotation, 8.0), wrench=force
    )
    deflection = trial["pose"][-1, :3] - position
    np.testing.assert_allclose(deflection, force[:3] / K[:3], rtol=0.01)
    # the external wrench estimate J^-T tau_ext recovers the applied wrench
    np.testing.assert_allclose(trial["wrench_ext"][-1], force, atol=1e-3)


def test_static_rotation_under_moment(panda, panda_model: NominalModel) -> None:
    """A pure moment about z rotates the TCP by K_rot^-1 M about z (rotation vector in the base frame)."""
    position, rotation = panda_model.pose(panda.q_home)
    wrench = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.6])
    trial = run_trial(
        Plant(panda), CartesianImpedance(panda_model, K, D), constant_reference(position, rotation, 6.0), wrench=wrench
    )
    error = trial["term_pose_error"][-1]  # xi_d - xi
    np.testing.assert_allclose(-error[3:], wrench[3:] / K[3:], rtol=0.01, atol=2e-4)


@pytest.mark.parametrize("axis", [0, 2])
def test_step_response_matches_second_order_model(panda, panda_model: NominalModel, axis: int) -> None:
    """A 1 cm reference step follows k / (m s^2 + d s + k), m the apparent mass Lambda_ii, within 5 % RMS."""
    q0 = panda.q_home
    position, rotation = panda_model.pose(q0)
    jac, mass = panda_model.jacobian(q0), panda_model.mass_matrix(q0)
    apparent_mass = np.linalg.inv(jac @ np.linalg.solve(mass, jac.T))[axis, axis]
    step = 0.01
    reference = constant_reference(position, rotation, 4.0)
    target = np.array(reference.position)
    target[:, axis] += step
    reference = CartesianReference(reference.t, target, reference.rotation)
    trial = run_trial(Plant(panda), CartesianImpedance(panda_model, K, D), reference, q0=q0)
    measured = trial["pose"][:, axis] - position[axis]
    _, model_response = signal.step(signal.lti([K[axis]], [apparent_mass, D[axis], K[axis]]), T=trial.t)
    rms = np.sqrt(np.mean((measured - step * model_response) ** 2)) / step
    assert rms < 0.05


def test_torques_saturate_at_limits(panda, panda_model: NominalModel) -> None:
    position, rotation = panda_model.pose(panda.q_home)
    reference = constant_reference(position + np.array([0.0, 0.0, 5.0]), rotation, 0.01)  # an absurd 5 m offset
    controller = CartesianImpedance(panda_model, K * 100, D)
    controller.start(reference, len(reference.t))
    tau = controller.torque(panda.q_home, np.zeros(6), 0)
    assert np.all(np.abs(tau) <= panda.tau_max + 1e-12)
    assert np.any(np.isclose(np.abs(tau), panda.tau_max))


def test_feedforward_force_adds_j_transpose_f(panda, panda_model: NominalModel) -> None:
    """Eq. (10): F_ff enters the torque as J^T F_ff."""
    position, rotation = panda_model.pose(panda.q_home)
    base = constant_reference(position, rotation, 0.01)
    ff = np.tile([1.0, -2.0, 3.0, 0.1, 0.2, -0.3], (len(base.t), 1))
    with_ff = CartesianReference(base.t, base.position, base.rotation, feedforward=ff)
    tau = []
    for reference in (base, with_ff):
        controller = CartesianImpedance(panda_model, K, D)
        controller.start(reference, len(reference.t))
        tau.append(controller.torque(panda.q_home, np.zeros(6), 0).copy())
    np.testing.assert_allclose(tau[1] - tau[0], panda_model.jacobian(panda.q_home).T @ ff[0], atol=1e-10)


@pytest.mark.parametrize(
    ("field", "kwargs"),
    [
        ("stiffness", {"stiffness": [150, 150, -1, 15, 15, 15]}),
        ("stiffness", {"stiffness": [150, 150, 150]}),
        ("damping", {"damping": [50, 50, 50, 10, 10, 0]}),
        ("damping", {"damping": [50, 50, 50, 10, 10, float("nan")]}),
    ],
)
def test_gains_must_be_positive_definite(panda_model: NominalModel, field: str, kwargs: dict) -> None:
    with pytest.raises(ConfigError, match=field):
        CartesianImpedance(panda_model, **kwargs)


def test_needs_cartesian_reference(panda_model: NominalModel) -> None:
    from ilckit.references import JointReference

    controller = CartesianImpedance(panda_model)
    reference = JointReference(np.arange(3) * 1e-3, np.zeros((3, 6)))
    with pytest.raises(ConfigError, match="Cartesian"):
        controller.start(reference, 3)
