"""Discretizations and frequency checks of the DOB paper's joint models.

Per joint, the computed-torque + PD loop is q~ = G(s) u_ILC + G_r(s) r with

    G(s) = 1 / (s^2 + kd s + kp),   G_r(s) = (kd s + kp) / (s^2 + kd s + kp)   (eqs. 7, 9)

Impulse invariance (the paper's choice, Appendix) samples the impulse response and
scales it by T: G_bar(z) = T sum_k g(kT) z^-k. For G = C (sI - A)^-1 B this is the
discrete system (A_d, B_d, C_d, D_d) = (e^{AT}, B, T C e^{AT}, T C B).
"""

from __future__ import annotations

import numpy as np
from scipy import linalg, signal


def _companion(num: np.ndarray, den: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    a, b, c, d = signal.tf2ss(num, den)
    return a, b, c, d


def impulse_invariant(num: np.ndarray, den: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Impulse-invariant discretization of a strictly proper G(s), as (num_z, den_z) in descending powers of z.

    The denominator is prod (z - e^{p T}) over the poles p; the numerator follows from the
    first samples h_k = T g(kT) by N = D H truncated, with coefficients that cancel to
    round-off set to exactly 0 (they are zeros at z = 0, not of G).
    """
    a, b, c, d = _companion(np.asarray(num, float), np.asarray(den, float))
    if np.any(np.abs(d) > 0):
        raise ValueError("impulse invariance needs a strictly proper G(s)")
    n = a.shape[0]
    phi = linalg.expm(a * dt)
    den_z = np.real(np.poly(np.exp(np.linalg.eigvals(a) * dt)))
    h, state = np.empty(n + 1), b[:, 0].copy()
    for k in range(n + 1):
        h[k] = dt * float(c[0] @ state)
        state = phi @ state
    num_z = np.array([sum(den_z[m] * h[i - m] for m in range(i + 1)) for i in range(n + 1)])
    scale = np.array([sum(abs(den_z[m] * h[i - m]) for m in range(i + 1)) for i in range(n + 1)])
    num_z[np.abs(num_z) <= 1e-9 * scale] = 0.0
    return num_z, den_z


def joint_models(kp: float, kd: float, dt: float) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Impulse-invariant G_bar and G_r_bar of one joint: {"control": (num, den), "command": (num, den)}."""
    den = np.array([1.0, kd, kp])
    return {
        "control": impulse_invariant(np.array([1.0]), den, dt),
        "command": impulse_invariant(np.array([kd, kp]), den, dt),
    }


def relative_degree(num: np.ndarray, den: np.ndarray) -> int:
    """Poles minus zeros of a discrete transfer function (leading zero coefficients ignored)."""
    num = np.trim_zeros(np.asarray(num, float), "f")
    return (len(np.trim_zeros(np.asarray(den, float), "f")) - 1) - (len(num) - 1)


def is_minimum_phase(num: np.ndarray, den: np.ndarray, tol: float = 1e-12) -> bool:
    """All finite zeros strictly inside the unit circle."""
    zeros = np.roots(np.trim_zeros(np.asarray(num, float), "f"))
    return bool(np.all(np.abs(zeros) < 1.0 - tol))


def frequency_response(num: np.ndarray, den: np.ndarray, dt: float, freqs_hz: np.ndarray) -> np.ndarray:
    """G(e^{j w T}) at the given frequencies [Hz] of a (num, den) in descending powers of z."""
    z = np.exp(2j * np.pi * np.asarray(freqs_hz) * dt)
    return np.polyval(num, z) / np.polyval(den, z)


def zoh_model(transfer: tuple[np.ndarray, np.ndarray], dt: float) -> tuple[np.ndarray, np.ndarray]:
    """ZOH discretization of a continuous (num, den) as (b, a) in powers of z^-1."""
    b, a, _ = signal.cont2discrete(transfer, dt, method="zoh")
    return np.ravel(b), np.ravel(a)
