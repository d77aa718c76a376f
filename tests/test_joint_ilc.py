"""Control- and command-based plant-inversion ILC (DOB paper) and its Appendix."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from ilckit import kernels
from ilckit.analysis.discretize import impulse_invariant, is_minimum_phase, joint_models, relative_degree
from ilckit.errors import ConfigError
from ilckit.gains import PAPER_KD, PAPER_KP
from ilckit.learning.joint_ilc import JointILC
from ilckit.trial import Trial

H = 1e-3


@pytest.mark.parametrize("kp", [1.0, 100.0, 1225.0, 11025.0, 1e5, 1e6])
@pytest.mark.parametrize("dt", [1e-4, 1e-3, 4e-3, 1e-2])
def test_appendix_minimum_phase_for_critically_damped_gains(kp: float, dt: float) -> None:
    """Impulse invariance of critically damped G and G_r: the Appendix's closed forms, minimum phase,
    relative degrees 1 and 0, and G_r's zero at e^{-sqrt(kp) T} (sqrt(kp) T / 2 + 1) in (0, 1)."""
    w = np.sqrt(kp)
    models = joint_models(kp, 2 * w, dt)
    a = np.exp(-w * dt)
    num, den = models["control"]
    np.testing.assert_allclose(den, [1, -2 * a, a * a], rtol=1e-9)
    np.testing.assert_allclose(num, [0, dt * dt * a, 0], atol=1e-12 * dt * dt, rtol=1e-9)
    assert relative_degree(num, den) == 1 and is_minimum_phase(num, den)
    num_r, den_r = models["command"]
    np.testing.assert_allclose(num_r[:2], [dt * 2 * w, dt * a * (dt * -kp - 2 * w)], rtol=1e-9)
    assert relative_degree(num_r, den_r) == 0 and is_minimum_phase(num_r, den_r)
    zero = np.max(np.roots(np.trim_zeros(num_r, "b")).real)
    assert zero == pytest.approx(a * (w * dt / 2 + 1), rel=1e-9) and 0 < zero < 1


def test_impulse_invariance_samples_the_impulse_response() -> None:
    num, den = np.array([3.0, 2.0]), np.array([1.0, 4.0, 13.0])  # an underdamped example
    nz, dz = impulse_invariant(num, den, H)
    _, g = signal.impulse(signal.lti(num, den), T=np.arange(50) * H)
    pulse = np.zeros(50)
    pulse[0] = 1.0
    np.testing.assert_allclose(signal.lfilter(nz, dz, pulse), H * g, rtol=1e-9, atol=1e-12)


def linear_trial(law: JointILC, u: np.ndarray, r: np.ndarray, disturbance: np.ndarray) -> Trial:
    """A 'trial' of the exact discrete model: q~ = G_bar u + G_r_bar r (shifted by the lead) + d'."""
    samples, n = u.shape
    error = disturbance.copy()
    for j in range(n):
        for kind, signal_in in (("control", u[:, j]), ("command", r[:, j])):
            num, den = joint_models(law.kp[j], law.kd[j], H)[kind]
            out = signal.lfilter(num, den, signal_in)
            if kind == "command" and law.lead:  # the sampled loop delays r by one sample
                out = np.concatenate([[0.0], out[:-1]])
            error[:, j] += out
    t = np.arange(samples) * H
    zeros = np.zeros((samples, n))
    arrays = {"t": t, "q": -error, "qd": zeros, "tau": zeros, "q_des": zeros, "qd_des": zeros, "qdd_des": zeros}
    arrays.update(r=r, u_ilc=u)
    return Trial(arrays=arrays, metadata={})


@pytest.mark.parametrize("kind", ["control", "command"])
def test_plant_inversion_converges_in_one_iteration(kind: str) -> None:
    """No noise, no robust filter, the exact model: the second trial's error is below 1e-6 of the first."""
    law = JointILC(PAPER_KP, PAPER_KD, H, kind=kind, q_cutoff_hz=None)
    samples = 3000
    t = np.arange(samples) * H
    disturbance = np.stack(
        [1e-3 * np.sin(2 * np.pi * (1 + j) * t) * np.sin(np.pi * t / t[-1]) ** 2 for j in range(6)], 1
    )
    zeros = np.zeros((samples, 6))
    first = linear_trial(law, zeros, zeros, disturbance)
    correction = law.update(first)
    ref = correction.reference
    second = linear_trial(law, ref.feedforward, ref.offset, disturbance)
    e0 = np.abs(first["q_des"] - first["q"]).max()
    e1 = np.abs(second["q_des"] - second["q"])[:-1].max()  # the last sample has no k + 1 to learn from
    assert e1 < 1e-6 * e0


def test_printed_sign_diverges() -> None:
    """With the paper's printed '+ L q~' the error doubles on the exact model."""
    law = JointILC(PAPER_KP, PAPER_KD, H, kind="control", q_cutoff_hz=None, sign=+1)
    samples = 2000
    t = np.arange(samples) * H
    disturbance = np.tile(1e-3 * np.sin(2 * np.pi * t)[:, None], (1, 6))
    first = linear_trial(law, np.zeros((samples, 6)), np.zeros((samples, 6)), disturbance)
    second = linear_trial(law, law.update(first).reference.feedforward, np.zeros((samples, 6)), disturbance)
    ratio = np.abs(second["q"][:-1]).max() / np.abs(first["q"]).max()
    assert ratio == pytest.approx(2.0, rel=1e-6)


def test_convergence_criterion_with_paper_filters() -> None:
    """||Q (1 - z L G)||_inf per joint: ~0 on the law's own model, < 1 against the ZOH discretization."""
    for kind in ("control", "command"):
        report = JointILC(PAPER_KP, PAPER_KD, H, kind=kind).convergence()
        assert all(v < 1e-6 for v in report.model)  # exact inversion of the law's own model
        assert all(report.holds) and max(report.zoh) < 0.2


def test_robust_filter_is_zero_phase() -> None:
    law = JointILC(PAPER_KP, PAPER_KD, H, kind="control")
    t = np.arange(4000) * H
    slow = np.sin(2 * np.pi * 1.0 * t)
    out = law.robust_filter(np.tile(slow[:, None], (1, 6)))
    inner = slice(400, -400)
    for j in range(6):  # at 1 Hz, far below every cut-off: no lag, magnitude within 0.1 %
        np.testing.assert_allclose(out[inner, j], slow[inner], atol=1e-3)


@pytest.mark.parametrize("order", [2, 3])
def test_zero_phase_is_sosfiltfilt(order: int) -> None:
    """The robust filter runs scipy's sosfiltfilt arithmetic with zi designed once, on several rows at a time.

    Section after section rather than sample by sample, and with lfilter's order of additions
    (sosfilt adds the state last): equal to rounding, 1e-12 relative.
    """
    sos = signal.butter(order, 13.0 / 500.0, output="sos")
    rows = np.random.default_rng(2).normal(size=(3, 2000)).cumsum(axis=1)
    sections = [(s[:3], s[3:], zi) for s, zi in zip(sos, signal.sosfilt_zi(sos), strict=True)]
    for padlen in (3 * (2 * len(sos) + 1), 0):
        expected = signal.sosfiltfilt(sos, rows, axis=-1, padlen=padlen)
        scale = np.abs(expected).max()
        with kernels.reference():  # scipy's lfilter section by section
            reference = kernels.zero_phase(kernels.cascade(sections), rows, padlen)
        compiled = kernels.zero_phase(kernels.cascade(sections), rows, padlen)
        np.testing.assert_allclose(reference, expected, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(compiled, expected, rtol=0, atol=1e-12 * scale)
    law = JointILC(PAPER_KP, PAPER_KD, H, kind="command")  # cut-offs 20, 13, 20, 10, 13, 13 Hz: 3 groups of joints
    values = rows[:2].T @ np.random.default_rng(3).normal(size=(2, 6))
    for j, cutoff in enumerate(law.q_cutoff):
        single = signal.butter(3, cutoff / 500.0, output="sos")
        padlen = 3 * (2 * len(single) + 1)
        expected = signal.sosfiltfilt(single, values[:, j], padlen=padlen)
        atol = 1e-12 * np.abs(expected).max()
        np.testing.assert_allclose(law.robust_filter(values)[:, j], expected, rtol=0, atol=atol)


def test_bad_parameters() -> None:
    with pytest.raises(ConfigError, match="kind"):
        JointILC(PAPER_KP, PAPER_KD, kind="both")
    with pytest.raises(ConfigError, match="kd"):
        JointILC(PAPER_KP, PAPER_KD[:5])
    with pytest.raises(ConfigError, match="lead"):
        JointILC(PAPER_KP, PAPER_KD, lead=2)
    with pytest.raises(ConfigError, match="Nyquist"):
        JointILC(PAPER_KP, PAPER_KD, q_cutoff_hz=[600.0] * 6)
    law = JointILC(PAPER_KP, PAPER_KD)
    trial = linear_trial(law, np.zeros((10, 6)), np.zeros((10, 6)), np.zeros((10, 6)))
    trial.arrays["t"] = trial.arrays["t"] * 2
    with pytest.raises(ConfigError, match="sample period"):
        law.update(trial)


@pytest.mark.parametrize("kind", ["control", "command"])
def test_a_constant_error_gives_a_constant_step_without_a_start_up_spike(kind: str) -> None:
    """Steady-state initial conditions: for q~ = const, step = sign q~ / G(1) (the model's DC gain) at every sample."""
    law = JointILC(PAPER_KP, PAPER_KD, H, kind=kind, q_cutoff_hz=None)
    samples, n = 1500, len(PAPER_KP)
    error = np.tile(np.linspace(1e-3, -2e-3, n), (samples, 1))
    zeros = np.zeros((samples, n))
    t = np.arange(samples) * H
    arrays = {"t": t, "q": -error, "qd": zeros, "tau": zeros, "q_des": zeros, "qd_des": zeros, "qdd_des": zeros}
    step = law.update(Trial(arrays={**arrays, "r": zeros, "u_ilc": zeros}, metadata={})).step
    for j in range(n):
        num, den = joint_models(law.kp[j], law.kd[j], H)[kind]
        dc = np.sum(num) / np.sum(den)  # G(z = 1)
        np.testing.assert_allclose(step[:, j], law.sign * error[0, j] / dc, rtol=1e-9)
