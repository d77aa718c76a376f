"""Q/L ILC of the IRLC paper's comparison (eqs. 37-40) and the second-order identification (eq. 38)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from ilckit.analysis.identify import SecondOrderFit, fit_second_order, simulate_second_order, zoh_second_order
from ilckit.errors import ConfigError
from ilckit.learning.ql_ilc import QLILC
from ilckit.references import minimum_jerk
from ilckit.trial import Trial

H = 1e-3
PAPER_POSITION = SecondOrderFit(3.78, 0.64, 1.0, 0.0, True)
PAPER_ROTATION = SecondOrderFit(2.58, 1.44, 1.0, 0.0, True)


def test_identification_recovers_a_known_model() -> None:
    t = np.arange(4000) * H
    u = 0.2 * minimum_jerk((t - 0.2) / 2.0)
    y = simulate_second_order(3.78, 0.64, 1.0, u, H)
    fit = fit_second_order(u, y, H)
    assert fit.wn == pytest.approx(3.78, rel=1e-6) and fit.delta == pytest.approx(0.64, rel=1e-6)
    fit = fit_second_order(u, 0.9 * y, H, fit_gain=True)
    assert fit.gain == pytest.approx(0.9, rel=1e-6) and fit.fit_error < 1e-6
    flat = fit_second_order(np.zeros(100), np.zeros(100), H)
    assert not flat.excited and (flat.wn, flat.delta) == (3.78, 0.64)


@pytest.mark.parametrize("wn", [0.1, 3.78, 200.0])
@pytest.mark.parametrize("delta", [0.05, 0.64, 1.0, 20.0])
def test_zoh_discretization_equals_cont2discrete(wn: float, delta: float) -> None:
    """The closed-form transfer function of expm's state-space ZOH, against scipy's (whose numerator loses up to
    1e-7 relative for slow models: it is a difference of two determinants near 1) and against the step response."""
    b, a = zoh_second_order(wn, delta, 0.8, H)
    b_ref, a_ref, _ = signal.cont2discrete(SecondOrderFit(wn, delta, 0.8, 0.0, True).transfer_function(), H, "zoh")
    np.testing.assert_allclose(a, np.ravel(a_ref), rtol=0, atol=1e-15)
    np.testing.assert_allclose(b, np.ravel(b_ref), rtol=2e-7, atol=0)
    # the sampled step response of the continuous system, 0.8 (1 - e^{-A t} ...) at t = h, 2h, from scipy's lsim
    system = signal.lti(*SecondOrderFit(wn, delta, 0.8, 0.0, True).transfer_function())
    _, step = signal.step(system, T=np.array([0.0, H, 2 * H]))
    np.testing.assert_allclose(signal.lfilter(b, a, np.ones(3)), step, rtol=1e-9, atol=1e-300)


def linear_trial(plants: list[SecondOrderFit], offset: np.ndarray, desired: np.ndarray, t: np.ndarray) -> Trial:
    """Each DOF of the 'robot' is exactly its second-order plant from the commanded to the measured pose."""
    cmd = desired + offset
    # the robot starts at rest at the desired pose every trial
    measured = np.stack(
        [simulate_second_order(p.wn, p.delta, p.gain, cmd[:, i], H, rest=desired[0, i]) for i, p in enumerate(plants)],
        1,
    )
    quat = np.tile([0.0, 0.0, 0.0, 1.0], (len(t), 1))

    def pose(xyz: np.ndarray) -> np.ndarray:
        return np.hstack([xyz[:, :3], quat])

    zeros = np.zeros((len(t), 6))
    arrays = {"t": t, "q": zeros, "qd": zeros, "tau": zeros, "pose": pose(measured), "ref_pose": pose(desired)}
    arrays.update(cmd_pose=pose(cmd), cmd_wrench=zeros, twist=zeros)
    return Trial(arrays=arrays, metadata={})


def run(law: QLILC, plants: list[SecondOrderFit], iterations: int) -> list[float]:
    t = np.arange(4000) * H
    desired = np.zeros((len(t), 6))
    desired[:, :3] = 0.2 * minimum_jerk((t - 0.2) / 2.0)[:, None] * np.array([1.0, 0.5, -0.3])
    offset = np.zeros_like(desired)
    norms = []
    for _ in range(iterations):
        trial = linear_trial(plants, offset, desired, t)
        norms.append(float(np.linalg.norm(trial["ref_pose"][:, :3] - trial["pose"][:, :3])))
        new = law.update(trial).reference
        offset = np.zeros_like(desired)
        offset[:, :3] = new.position - desired[:, :3]
    return norms


def test_error_decreases_monotonically_when_criterion_holds() -> None:
    plants = [PAPER_POSITION] * 3 + [PAPER_ROTATION] * 3
    law = QLILC(fits=plants)
    law.design(H)
    assert min(law.criterion()) > 0  # eq. (40) holds on the exact model
    norms = run(law, plants, 8)
    assert all(b < a for a, b in zip(norms, norms[1:], strict=False))
    assert norms[-1] < 0.05 * norms[0]


def test_error_grows_when_criterion_is_violated() -> None:
    """The law believes the plant has 0.3 times its true gain: |1 - G L| > |Q|^-1 at low frequency."""
    true = [SecondOrderFit(3.78, 0.64, 1.0, 0.0, True)] * 3 + [PAPER_ROTATION] * 3
    believed = [SecondOrderFit(3.78, 0.64, 0.3, 0.0, True)] * 3 + [PAPER_ROTATION] * 3
    law = QLILC(fits=believed)
    law.design(H)
    assert min(law.criterion(plant=true)[:3]) < 0
    norms = run(law, true, 6)
    assert norms[-1] > 2 * norms[0] and all(b > a for a, b in zip(norms[1:], norms[2:], strict=False))


def test_filters_of_the_paper_model() -> None:
    """ZOH of G_c has one zero near -1; G~ replaces it by its static gain, so G~^-1 is a 2-sample-lead FIR."""
    law = QLILC(fits=[PAPER_POSITION] * 6)
    law.design(H)
    f = law.filters[0]
    b, a, _ = signal.cont2discrete(PAPER_POSITION.transfer_function(), H, method="zoh")
    zero = np.roots(np.trim_zeros(np.ravel(b), "f"))
    assert len(zero) == 1 and -1 < zero[0] < -0.99
    assert f.lead == 2 and len(f.inverse[1]) == 1
    # static gains match: G~(1) = G(1) = 1
    np.testing.assert_allclose(np.sum(f.inverse[0]) / f.inverse[1][0], 1.0, rtol=1e-9)
    # H(z) is a high-pass: 0 at DC, 1 at Nyquist
    bh, ah = f.high_pass
    assert abs(np.polyval(bh[::-1], 1.0) / np.polyval(ah[::-1], 1.0)) < 1e-12
    assert abs(np.polyval(bh[::-1], -1.0) / np.polyval(ah[::-1], -1.0)) == pytest.approx(1.0)


def test_bad_parameters() -> None:
    with pytest.raises(ConfigError, match="h_cutoff_hz"):
        QLILC(h_cutoff_hz=0.0)
    with pytest.raises(ConfigError, match="6 per-DOF"):
        QLILC(fits=[PAPER_POSITION])
    with pytest.raises(ConfigError, match="identify"):
        QLILC().criterion()
    law = QLILC(q_cutoff_hz=600.0, fits=[PAPER_POSITION] * 6)
    with pytest.raises(ConfigError, match="Nyquist"):
        law.design(H)


def test_criterion_uses_g_with_its_delay() -> None:
    """Eq. (40) margin against an independent evaluation with scipy.signal.freqz of the full ZOH G(z)."""
    law = QLILC(fits=[PAPER_POSITION] * 6)
    law.design(H)
    f = law.filters[0]
    b, a, _ = signal.cont2discrete(PAPER_POSITION.transfer_function(), H, method="zoh")
    w = np.linspace(1e-3, 0.5 / H, 4000) * 2 * np.pi * H
    _, g = signal.freqz(np.ravel(b), np.ravel(a), worN=w)
    _, inv = signal.freqz(*f.inverse, worN=w)
    _, hp = signal.freqz(*f.high_pass, worN=w)
    _, q = signal.freqz(*f.low_pass, worN=w)
    z = np.exp(1j * w)
    expected = np.min(1 / np.abs(q) ** 2 - np.abs(1 - g * z**f.lead * inv * (1 - hp)))
    assert law.criterion()[0] == pytest.approx(expected, abs=1e-9)
    assert law.criterion()[0] == pytest.approx(0.0612, abs=5e-4)  # the paper's model: the worst point near 8 Hz


def test_a_constant_error_gives_a_constant_step_without_a_start_up_spike() -> None:
    """Steady-state initial conditions: for e = const, every filter sits at its DC gain, so step = e / gain."""
    t = np.arange(2000) * H
    plants = [SecondOrderFit(3.78, 0.64, 0.8, 0.0, True)] * 3 + [SecondOrderFit(2.58, 1.44, 1.0, 0.0, True)] * 3
    law = QLILC(fits=plants)
    quat = np.tile([0.0, 0.0, 0.0, 1.0], (len(t), 1))
    ref = np.hstack([np.tile([0.4, 0.0, 0.3], (len(t), 1)), quat])
    pose = ref.copy()
    pose[:, :3] -= [1e-3, -2e-3, 5e-4]  # the robot sits a constant distance from its reference
    zeros = np.zeros((len(t), 6))
    arrays = {"t": t, "q": zeros, "qd": zeros, "tau": zeros, "pose": pose, "ref_pose": ref, "cmd_pose": ref}
    step = law.update(Trial(arrays={**arrays, "cmd_wrench": zeros, "twist": zeros}, metadata={})).step
    # (1 - H) passes a constant, G~^-1 has DC gain 1 / gain, Q has DC gain 1
    np.testing.assert_allclose(step[:, :3], np.tile([1e-3, -2e-3, 5e-4], (len(t), 1)) / 0.8, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(step[:, 3:], 0.0, atol=1e-15)
