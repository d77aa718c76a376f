"""Disturbance observer of the computed-torque + DOB paper, eq. (5).

Per joint, with u = u_ILC - u_fb and q~ = q_d - q,

    u_DOB(s) = Q s^2 / (1 - Q) q~(s) - Q / (1 - Q) u(s),

where Q(s) = wc^2 / (s^2 + sqrt(2) wc s + wc^2) is a 2nd-order Butterworth low-pass.
Both terms share the denominator s^2 + sqrt(2) wc s, so

    u_DOB(s) = wc^2 (s^2 q~(s) - u(s)) / (s^2 + sqrt(2) wc s),

which is realized as one two-input filter per joint, discretized at h with the
bilinear (Tustin) transform, which keeps the observer's integrator (the pole at
s = 0) exactly at z = 1. No double differentiator is implemented.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import signal

from ilckit import loop_fields as lf
from ilckit.gains import PAPER_DOB_CUTOFFS
from ilckit.validate import positive_diagonal

#: The paper's Q_DOB cut-off frequencies [Hz] for the RA605 joints 1-6 (:data:`ilckit.gains.PAPER_DOB_CUTOFFS`).
PAPER_CUTOFFS = PAPER_DOB_CUTOFFS


def butterworth2(cutoff_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Continuous Q(s) = wc^2 / (s^2 + sqrt(2) wc s + wc^2) as (num, den)."""
    wc = 2.0 * math.pi * cutoff_hz
    return np.array([wc * wc]), np.array([1.0, math.sqrt(2.0) * wc, wc * wc])


def continuous_filters(cutoff_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(num_q, num_u, den) of u_DOB = (num_q q~ + num_u u) / den, eq. (5), descending powers of s."""
    wc = 2.0 * math.pi * cutoff_hz
    return np.array([wc * wc, 0.0, 0.0]), np.array([-wc * wc]), np.array([1.0, math.sqrt(2.0) * wc, 0.0])


def discrete_filters(cutoff_hz: float, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tustin discretization of :func:`continuous_filters`: (b_q, b_u, a) in powers of z^-1."""
    num_q, num_u, den = continuous_filters(cutoff_hz)
    bq, a = signal.cont2discrete((num_q, den), dt, method="bilinear")[:2]
    bu = np.ravel(signal.cont2discrete((num_u, den), dt, method="bilinear")[0])  # the same den: the same a
    return np.ravel(bq), np.concatenate([np.zeros(3 - bu.size), bu]), np.ravel(a)


class DisturbanceObserver:
    """Eq. (5) for n joints, one cut-off each, stepped once per control period.

    Args:
        cutoff_hz: Butterworth cut-off per joint [Hz].
        dt: Control period h [s].
        enabled: When False, :meth:`step` returns zeros.
    """

    def __init__(self, cutoff_hz: object = PAPER_CUTOFFS, dt: float = 1e-3, *, enabled: bool = True) -> None:
        n = np.size(cutoff_hz)
        self.cutoff_hz = positive_diagonal("dob cutoff", cutoff_hz, n, "Hz")
        nyquist = 0.5 / dt
        if np.any(self.cutoff_hz >= nyquist):
            from ilckit.errors import ConfigError

            raise ConfigError(f"dob cutoff {self.cutoff_hz.max()} Hz must be below the Nyquist frequency {nyquist} Hz")
        self.dt = dt
        self.enabled = enabled
        coeffs = [discrete_filters(f, dt) for f in self.cutoff_hz]
        self.bq = np.array([c[0] for c in coeffs]).T  # (3, n)
        self.bu = np.array([c[1] for c in coeffs]).T
        self.a = np.array([c[2] for c in coeffs]).T
        self._s1 = np.zeros(n)
        self._s2 = np.zeros(n)
        self._out = np.zeros(n)

    def reset(self) -> None:
        """Zero the filter states (start of a trial)."""
        self._s1[:] = 0.0
        self._s2[:] = 0.0
        self._out[:] = 0.0

    def step(self, q_error: np.ndarray, u: np.ndarray) -> np.ndarray:
        """u_DOB(k) from q~(k) [rad] and u(k) = u_ILC - u_fb [rad/s^2] (transposed direct form II)."""
        if not self.enabled:
            return self._out
        bq, bu, a = self.bq, self.bu, self.a
        y = bq[0] * q_error + bu[0] * u + self._s1
        self._s1[:] = bq[1] * q_error + bu[1] * u - a[1] * y + self._s2
        self._s2[:] = bq[2] * q_error + bu[2] * u - a[2] * y
        self._out[:] = y
        return self._out

    #: What the compiled loop reads of the observer (:mod:`ilckit.loop_fields`); ``loop_state()`` gives the values.
    LOOP_FIELDS = (
        lf.flag("enabled"),
        *(lf.read(name, 3, "n", help="the filters' coefficients") for name in ("bq", "bu", "a")),
        *(lf.written(name, "n", help="state") for name in ("s1", "s2", "out")),
    )

    def loop_state(self) -> dict[str, object]:
        """What the compiled loop needs of the observer: its filters and the state it advances.

        The arrays it writes are this object's own: see :mod:`ilckit.native`.
        """
        f64 = np.ascontiguousarray
        return {
            "enabled": bool(self.enabled),
            "bq": f64(self.bq, dtype=float),
            "bu": f64(self.bu, dtype=float),
            "a": f64(self.a, dtype=float),
            "s1": self._s1,
            "s2": self._s2,
            "out": self._out,
        }

    def metadata(self) -> dict[str, object]:
        """Cut-offs and state, JSON-ready."""
        return {"enabled": self.enabled, "cutoff_hz": self.cutoff_hz.tolist(), "discretization": "bilinear"}
