"""Computed torque + PD (DOB paper eqs. 2, 4) and the disturbance observer (eq. 5) on the RA605."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ilckit.control import ComputedTorque, DisturbanceObserver, pd_gains
from ilckit.errors import ConfigError
from ilckit.gains import PAPER_BANDWIDTH, PAPER_KD, PAPER_KP
from ilckit.model import NominalModel
from ilckit.references import JointReference
from ilckit.runner import run_trial
from ilckit.sim.plant import Plant
from ilckit.sim.typical import typical_mismatch

H = 1e-3


def critically_damped_step(t: np.ndarray, wn: float) -> np.ndarray:
    """Step response of (kd s + kp) / (s^2 + kd s + kp) with kp = wn^2, kd = 2 wn: 1 - e^{-wn t} (1 - wn t)."""
    t = np.clip(t, 0.0, None)
    return 1.0 - np.exp(-wn * t) * (1.0 - wn * t)


def test_paper_gains_are_critically_damped() -> None:
    kp, kd = pd_gains(PAPER_BANDWIDTH)
    np.testing.assert_allclose(kp, PAPER_KP)
    np.testing.assert_allclose(kd, PAPER_KD)


@pytest.mark.parametrize("joint", range(6))
def test_offset_step_matches_gr(ra605, ra605_model: NominalModel, joint: int) -> None:
    """A step in the command offset r gives q~ = G_r(s) r (eq. 9) within 1 % RMS of the step, no mismatch.

    The step enters at sample k0; r_dot is its central difference (an impulse spread over
    samples k0-1 and k0), so the continuous model starts half a sample before k0.
    """
    samples, k0, step = 1101, 100, 0.002
    t = np.arange(samples) * H
    offset = np.zeros((samples, 6))
    offset[k0:, joint] = step
    reference = JointReference(t, np.repeat(ra605.q_home[None], samples, 0), offset=offset)
    controller = ComputedTorque(ra605_model)
    trial = run_trial(Plant(ra605), controller, reference)
    error = trial["q_des"][:, joint] - trial["q_true"][:, joint]
    model = step * critically_damped_step(t - (k0 - 0.5) * H, np.sqrt(controller.kp[joint]))
    assert np.sqrt(np.mean((error - model) ** 2)) / step < 0.01


def test_dob_cuts_constant_disturbance_error_tenfold(ra605, ra605_model: NominalModel) -> None:
    """With mismatch and a constant torque disturbance, the DOB cuts the steady-state error at least 10x."""
    samples = 3001
    t = np.arange(samples) * H
    reference = JointReference(t, np.repeat(ra605.q_home[None], samples, 0))
    mismatch = dataclasses.replace(
        typical_mismatch(ra605, 1), coulomb=None, torque_offset=(20.0, 20.0, 10.0, 3.0, 3.0, 1.0)
    )
    steady = []
    for dob in (None, DisturbanceObserver(dt=H)):
        trial = run_trial(Plant(ra605, mismatch=mismatch), ComputedTorque(ra605_model, dob=dob), reference)
        steady.append(np.abs(trial["q_des"] - trial["q_true"])[-500:].mean(axis=0))
    assert np.all(steady[0] > 10 * steady[1])


def test_dob_reduces_tracking_error_under_typical_mismatch(ra605, ra605_model: NominalModel) -> None:
    """The paper's Table 1 ordering: CT + DOB has a smaller RMS error than CT alone on every joint."""
    from ilckit.references import sinusoid_mixture

    reference = sinusoid_mixture(ra605.q_home, 3.0, H)
    rms = []
    for dob in (None, DisturbanceObserver(dt=H)):
        trial = run_trial(
            Plant(ra605, mismatch=typical_mismatch(ra605, 0)), ComputedTorque(ra605_model, dob=dob), reference
        )
        rms.append(np.sqrt(np.mean((trial["q_des"] - trial["q"]) ** 2, axis=0)))
    assert np.all(rms[1] < rms[0])


def test_ilc_feedforward_enters_as_g(ra605, ra605_model: NominalModel) -> None:
    """u_ILC enters eq. (2) with a minus sign: tau changes by -M0(q) u_ILC."""
    samples = 3
    t = np.arange(samples) * H
    q = np.repeat(ra605.q_home[None], samples, 0)
    u = np.tile([1.0, -2.0, 0.5, 3.0, -1.0, 2.0], (samples, 1))
    taus = []
    for reference in (JointReference(t, q), JointReference(t, q, feedforward=u)):
        controller = ComputedTorque(ra605_model)
        controller.start(reference, samples)
        taus.append(controller.torque(ra605.q_home, np.zeros(6), 1).copy())
    np.testing.assert_allclose(taus[1] - taus[0], -ra605_model.mass_matrix(ra605.q_home) @ u[1], atol=1e-9)


def test_gain_errors(ra605_model: NominalModel, panda_model: NominalModel) -> None:
    with pytest.raises(ConfigError, match="kp"):
        ComputedTorque(ra605_model, kp=[1, 1, 1, 1, 1, -1], kd=[1] * 6)
    with pytest.raises(ConfigError, match="both kp and kd"):
        ComputedTorque(ra605_model, kp=[1] * 6)
    with pytest.raises(ConfigError, match="bandwidth"):
        ComputedTorque(panda_model)
    with pytest.raises(ConfigError, match="bandwidth"):
        ComputedTorque(ra605_model, bandwidth=[10, 10, 0, 10, 10, 10])
    with pytest.raises(ConfigError, match="cut-offs"):
        ComputedTorque(ra605_model, dob=DisturbanceObserver([10.0, 10.0]))
    with pytest.raises(ConfigError, match="discretized"):
        ComputedTorque(ra605_model, dob=DisturbanceObserver(dt=2e-3))


def test_reference_errors(ra605_model: NominalModel) -> None:
    from ilckit.references import CartesianReference

    controller = ComputedTorque(ra605_model)
    t = np.arange(3) * H
    with pytest.raises(ConfigError, match="joint reference"):
        controller.start(CartesianReference(t, np.zeros((3, 3)), np.repeat(np.eye(3)[None], 3, 0)), 3)
    with pytest.raises(ConfigError, match="joints"):
        controller.start(JointReference(t, np.zeros((3, 5))), 3)
    with pytest.raises(ConfigError, match="samples"):
        controller.start(JointReference(t, np.zeros((3, 6))), 4)
