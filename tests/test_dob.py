"""The disturbance observer's filters against scipy and against eq. (5)'s closed form."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from ilckit.control.dob import PAPER_CUTOFFS, DisturbanceObserver, butterworth2, continuous_filters, discrete_filters
from ilckit.errors import ConfigError

H = 1e-3


@pytest.mark.parametrize("cutoff", PAPER_CUTOFFS)
def test_continuous_filters_equal_eq5(cutoff: float) -> None:
    """Q s^2 / (1 - Q) and -Q / (1 - Q) built from Q(s) equal the shared-denominator form, on a frequency grid."""
    num_q, num_u, den = continuous_filters(cutoff)
    q_num, q_den = butterworth2(cutoff)
    s = 1j * np.logspace(-1, 3, 200)
    q = np.polyval(q_num, s) / np.polyval(q_den, s)
    np.testing.assert_allclose(np.polyval(num_q, s) / np.polyval(den, s), q * s**2 / (1 - q), rtol=1e-9)
    np.testing.assert_allclose(np.polyval(num_u, s) / np.polyval(den, s), -q / (1 - q), rtol=1e-9)
    # Q is a 2nd-order Butterworth: |Q(j wc)| = 1/sqrt(2)
    wc = 2 * np.pi * cutoff
    assert abs(abs(np.polyval(q_num, 1j * wc) / np.polyval(q_den, 1j * wc)) - 2**-0.5) < 1e-12


@pytest.mark.parametrize("cutoff", PAPER_CUTOFFS)
def test_discrete_filters_match_bilinear_frequency_response(cutoff: float) -> None:
    """The discrete filters equal the continuous ones at the Tustin-warped frequency (2/h) tan(w h / 2)."""
    bq, bu, a = discrete_filters(cutoff, H)
    num_q, num_u, den = continuous_filters(cutoff)
    w = np.linspace(1.0, 0.9 * np.pi / H, 300)
    z = np.exp(1j * w * H)
    s = 1j * (2 / H) * np.tan(w * H / 2)
    hz_q = np.polyval(bq[::-1], 1 / z) / np.polyval(a[::-1], 1 / z)
    np.testing.assert_allclose(hz_q, np.polyval(num_q, s) / np.polyval(den, s), rtol=1e-7)
    hz_u = np.polyval(bu[::-1], 1 / z) / np.polyval(a[::-1], 1 / z)
    np.testing.assert_allclose(hz_u, np.polyval(num_u, s) / np.polyval(den, s), rtol=1e-7)
    # the observer's integrator sits exactly at z = 1
    assert abs(np.polyval(a, 1.0)) < 1e-12


def test_step_matches_scipy_lfilter() -> None:
    """The per-joint recursion equals scipy.signal.lfilter on both inputs (linearity)."""
    rng = np.random.default_rng(0)
    samples = 500
    q_err = rng.normal(size=(samples, 6)) * 1e-3
    u = rng.normal(size=(samples, 6))
    dob = DisturbanceObserver(PAPER_CUTOFFS, H)
    out = np.array([dob.step(q_err[k], u[k]).copy() for k in range(samples)])
    for j, cutoff in enumerate(PAPER_CUTOFFS):
        bq, bu, a = discrete_filters(cutoff, H)
        expected = signal.lfilter(bq, a, q_err[:, j]) + signal.lfilter(bu, a, u[:, j])
        np.testing.assert_allclose(out[:, j], expected, rtol=1e-9, atol=1e-9)


def test_observer_recovers_a_constant_disturbance() -> None:
    """Closed loop of eq. (3) with a double integrator: d constant -> u_DOB converges to d (error 0)."""
    dob = DisturbanceObserver([15.0], H)
    d, kp, kd = 3.0, 1600.0, 80.0
    e = ed = 0.0
    for _ in range(4000):
        u_fb = kp * e + kd * ed
        u_dob = dob.step(np.array([e]), np.array([-u_fb]))[0]
        edd = -u_fb - u_dob + d  # eq. (3) with u_ILC = 0
        ed += H * edd
        e += H * ed
    assert abs(u_dob - d) < 1e-6 and abs(e) < 1e-8


def test_disabled_observer_outputs_zero() -> None:
    dob = DisturbanceObserver(PAPER_CUTOFFS, H, enabled=False)
    np.testing.assert_array_equal(dob.step(np.ones(6), np.ones(6)), np.zeros(6))


def test_cutoff_errors() -> None:
    with pytest.raises(ConfigError, match="cutoff"):
        DisturbanceObserver([15.0, -1.0], H)
    with pytest.raises(ConfigError, match="Nyquist"):
        DisturbanceObserver([600.0], H)
