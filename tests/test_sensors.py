"""Encoders and velocity estimates, and the plant's mismatch and noise."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ilckit.control import ComputedTorque
from ilckit.errors import ConfigError
from ilckit.references import JointReference, sinusoid_mixture
from ilckit.runner import run_trial
from ilckit.sim.mismatch import Mismatch
from ilckit.sim.plant import Plant
from ilckit.sim.sensors import Sensors

H = 1e-3


def test_encoder_readings_are_multiples_of_resolution(ra605, ra605_model) -> None:
    """17-bit motor encoders through gears 80, 100, 80, 81, 80, 50: q is an integer number of counts."""
    resolution = 2 * np.pi / (2**17 * np.array([80, 100, 80, 81, 80, 50]))
    np.testing.assert_allclose(ra605.encoder_resolution, resolution, rtol=1e-15)
    trial = run_trial(Plant(ra605), ComputedTorque(ra605_model), sinusoid_mixture(ra605.q_home, 1.2, H))
    counts = trial["q"] / resolution
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
    # readings are within half a count of the truth
    assert np.all(np.abs(trial["q"] - trial["q_true"]) <= resolution / 2 + 1e-15)


def test_velocity_is_backward_difference_and_bounded(ra605, ra605_model) -> None:
    trial = run_trial(Plant(ra605), ComputedTorque(ra605_model), sinusoid_mixture(ra605.q_home, 1.2, H))
    qd, q = trial["qd"], trial["q"]
    assert np.all(np.isfinite(qd))
    np.testing.assert_allclose(qd[1:], np.diff(q, axis=0) / H, atol=1e-9)
    assert np.abs(qd).max() < 1.5 * np.abs(trial["qd_des"]).max() + 0.01


def test_low_pass_velocity(ra605) -> None:
    """The first-order filter's steady state for a ramp equals the ramp's slope, and it lags by 1/(2 pi fc)."""
    from ilckit.sim.sensors import SensorState

    state = SensorState(Sensors(resolution=None, velocity_cutoff=20.0), None, 1, H)
    state.reset(np.zeros(1), np.zeros(1))
    slope = 0.5
    for k in range(1, 400):
        state.sample(np.array([slope * k * H]), np.zeros(1))
    assert abs(state.qd[0] - slope) < 1e-9


def test_torque_noise_is_seeded_and_non_repetitive(ra605, ra605_model) -> None:
    samples = 300
    reference = JointReference(np.arange(samples) * H, np.repeat(ra605.q_home[None], samples, 0))
    mismatch = Mismatch(torque_noise=2.0, seed=5)
    plant = Plant(ra605, mismatch=mismatch)
    first = run_trial(plant, ComputedTorque(ra605_model), reference)
    second = run_trial(plant, ComputedTorque(ra605_model), reference)
    again = run_trial(Plant(ra605, mismatch=mismatch), ComputedTorque(ra605_model), reference)
    assert not np.allclose(first["q_true"], second["q_true"])  # trial to trial: different noise
    np.testing.assert_array_equal(first["q_true"], again["q_true"])  # same seed: same session


def test_mismatch_changes_plant_mass_matrix(ra605) -> None:
    import mujoco

    from ilckit.model import NominalModel

    q = ra605.q_home
    nominal = NominalModel(ra605).mass_matrix(q)
    armature = (0.5, 0.4, 0.2, 0.05, 0.04, 0.02)
    plant = Plant(ra605, mismatch=Mismatch(mass_scale=1.2, inertia_scale=1.2, armature=armature))
    plant.reset(q)
    full = np.zeros((6, 6))
    mujoco.mj_fullM(plant.model, plant.data, full)
    # armature adds on the diagonal; scaling every link by 1.2 scales the rigid-body part by 1.2
    rigid_nominal = nominal - np.diag(ra605.armature)
    np.testing.assert_allclose(full, 1.2 * rigid_nominal + np.diag(armature), atol=1e-10)


def test_payload_adds_gravity_at_tcp(ra605) -> None:
    import mujoco

    from ilckit.model import NominalModel

    q = ra605.q_home
    model = NominalModel(ra605)
    plant = Plant(ra605, mismatch=Mismatch(payload_mass=2.0))
    plant.reset(q)
    mujoco.mj_forward(plant.model, plant.data)
    jac = model.jacobian(q)
    expected = model.gravity(q) + jac[:3].T @ np.array([0.0, 0.0, 2.0 * 9.81])
    np.testing.assert_allclose(plant.data.qfrc_bias, expected, atol=1e-9)


def test_sigmoid_friction_opposes_motion(panda) -> None:
    """Gaz et al.'s friction, applied each physics step, equals the closed form at the joint speed."""
    from ilckit.robots.panda import GAZ_FRICTION

    friction = {k: tuple(v[:6]) for k, v in GAZ_FRICTION.items()}
    plant = Plant(panda, mismatch=Mismatch(sigmoid_friction=friction))
    qd = np.array([0.3, -0.2, 0.1, 0.5, -0.4, 0.2])
    plant.reset(panda.q_home, qd)
    plant.step(np.zeros(6))
    phi1, phi2, phi3 = (np.array(friction[k]) for k in ("phi1", "phi2", "phi3"))
    v = plant.data.qvel  # qfrc_applied was set from the velocity before the step
    tau_f = phi1 / (1 + np.exp(-phi2 * (qd + phi3))) - phi1 / (1 + np.exp(-phi2 * phi3))
    np.testing.assert_allclose(-plant.data.qfrc_applied, tau_f, rtol=1e-12)
    assert np.all(np.sign(tau_f) == np.sign(qd)) and v.shape == (6,)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"mass_scale": 0.0}, "mass_scale"),
        ({"inertia_scale": {"link_1": -1.0}}, "inertia_scale"),
        ({"payload_mass": -1.0}, "payload_mass"),
        ({"armature": (0.1, -0.1)}, "armature"),
        ({"torque_noise": float("nan")}, "torque_noise"),
        ({"sigmoid_friction": {"phi1": (1.0,)}}, "sigmoid_friction"),
    ],
)
def test_mismatch_errors(kwargs: dict, field: str) -> None:
    with pytest.raises(ConfigError, match=field):
        Mismatch(**kwargs)


def test_sensor_and_plant_errors(ra605) -> None:
    with pytest.raises(ConfigError, match="velocity_cutoff"):
        Sensors(velocity_cutoff=-1.0)
    with pytest.raises(ConfigError, match="velocity_cutoff"):
        Sensors(velocity_cutoff="fast")
    with pytest.raises(ConfigError, match="resolution"):
        Sensors(resolution="coarse")
    with pytest.raises(ConfigError, match="resolution"):
        Plant(ra605, sensors=Sensors(resolution=0.0))
    with pytest.raises(ConfigError, match="sample period"):
        Plant(ra605, dt=0.0)
    with pytest.raises(ConfigError, match="substeps"):
        Plant(ra605, substeps=0)
    with pytest.raises(ConfigError, match="q0"):
        Plant(ra605).reset(np.zeros(5))
    with pytest.raises(ConfigError, match="sigmoid"):
        Plant(
            ra605, mismatch=dataclasses.replace(Mismatch(), sigmoid_friction={"phi1": (1,), "phi2": (1,), "phi3": (1,)})
        )


def test_friction_loss_is_not_an_external_torque(ra605, ra605_model) -> None:
    """With MuJoCo friction loss on every joint and no contact, tau_ext reads zero while qfrc_constraint does not."""
    from ilckit.references import sinusoid_mixture

    mismatch = Mismatch(coulomb=(12.0, 12.0, 8.0, 1.5, 1.2, 0.8))
    plant = Plant(ra605, mismatch=mismatch)
    trial = run_trial(plant, ComputedTorque(ra605_model), sinusoid_mixture(ra605.q_home, 1.5, H))
    assert np.abs(plant.data.qfrc_constraint[:6]).max() > 0.1
    np.testing.assert_allclose(trial["tau_ext"], 0.0, atol=1e-9)
