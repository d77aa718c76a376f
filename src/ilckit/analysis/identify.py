"""Identification of a per-DOF second-order model from one trial (IRLC paper, eq. 38).

    G_c(s) = gain wn^2 / (s^2 + 2 delta wn s + wn^2)

is fitted from the commanded reference (input) to the measured pose (output) of one
trial, per DOF, by bounded least squares on the simulated output error (the model
starts at rest at the first sample; wn in [0.1, 200] rad/s, delta in [0.05, 20], the
static gain in [0.2, 5]). Rotations are expressed as rotation vectors relative to the
reference's first orientation, in the base frame.

A fit reports its quality: the fit error (RMS output error over the RMS output
excursion), the static gain, and the parameters that ended at a bound. A fit is
*flagged* when a parameter lies within 1 % of a bound (the data did not determine it:
a first-order-like response drives delta to 20, a response the model cannot follow
drives wn to a bound) or when its fit error exceeds :data:`FIT_ERROR_LIMIT`. A learning
law must not invert a flagged model (see :class:`ilckit.learning.QLILC`).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy import linalg, optimize, signal

from ilckit.geometry import pose_error_series
from ilckit.trial import CMD_POSE, POSE, Trial

#: The IRLC paper's identified G_c (eq. 38): (wn [rad/s], delta) of the position and orientation DOFs.
PAPER_GC = ((3.78, 0.64), (2.58, 1.44))
#: Bounds of the fitted parameters: wn [rad/s], delta, static gain.
WN_BOUNDS = (0.1, 200.0)
DELTA_BOUNDS = (0.05, 20.0)
GAIN_BOUNDS = (0.2, 5.0)
#: A fit whose RMS output error exceeds this share of the RMS output excursion is flagged
#: [a second-order model that explains less than 99 % of the output's variance is not the plant].
FIT_ERROR_LIMIT = 0.1
#: A parameter within this relative distance of a bound counts as at the bound.
BOUND_TOLERANCE = 0.01


@dataclasses.dataclass(frozen=True)
class SecondOrderFit:
    """One DOF's fitted model.

    Attributes:
        wn: Natural frequency [rad/s].
        delta: Damping ratio.
        gain: Static gain (1 for an impedance-controlled robot in free space).
        fit_error: RMS output error of the fit divided by the RMS output excursion.
        excited: False if the input barely moved (the fit is then the fallback).
        at_bound: Names of the parameters that ended at a bound of the search
            (``wn``, ``delta``, ``gain``).
    """

    wn: float
    delta: float
    gain: float
    fit_error: float
    excited: bool
    at_bound: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "at_bound", tuple(self.at_bound))  # a JSON list reads back as a tuple

    @property
    def flagged(self) -> bool:
        """True if the data did not determine the model: a parameter at a bound, or a poor fit."""
        return bool(self.at_bound) or (self.excited and not self.fit_error <= FIT_ERROR_LIMIT)

    def problem(self) -> str:
        """Why the fit is flagged or unusable, in a few words ('' for a good fit)."""
        if not self.excited:
            return "the input did not move it (not identified)"
        reasons = [f"{name} at its bound" for name in self.at_bound]
        if not self.fit_error <= FIT_ERROR_LIMIT:
            reasons.append(f"fit error {self.fit_error:.2f} > {FIT_ERROR_LIMIT}")
        return ", ".join(reasons)

    def transfer_function(self) -> tuple[np.ndarray, np.ndarray]:
        """(num, den) of G_c(s) in descending powers of s."""
        w2 = self.wn**2
        return np.array([self.gain * w2]), np.array([1.0, 2 * self.delta * self.wn, w2])


def zoh_second_order(wn: float, delta: float, gain: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """ZOH discretization (b, a) of G_c in powers of z^-1 (b[0] = 0), as ``scipy.signal.cont2discrete``.

    The same state-space exponential (the companion form ``tf2ss`` builds, ``expm`` of the
    augmented matrix), then the transfer function of the 2-state system in closed form:
    a = (1, -tr A_d, det A_d), b = (0, c b_d, c (a_10 b_0 - a_00 b_1)). Nine times faster
    than ``cont2discrete``, whose ``ss2tf`` forms b as a difference of two determinants near 1
    (relative error up to 1e-7 for slow, lightly damped models; here below 1e-15).
    """
    w2 = wn * wn
    augmented = np.zeros((3, 3))
    augmented[0, 0], augmented[0, 1], augmented[0, 2], augmented[1, 0] = -2 * delta * wn, -w2, 1.0, 1.0
    (a00, a01, b0), (a10, a11, b1), _ = linalg.expm(dt * augmented)
    c1 = gain * w2  # output row (0, gain wn^2)
    return np.array([0.0, c1 * b1, c1 * (a10 * b0 - a00 * b1)]), np.array([1.0, -(a00 + a11), a00 * a11 - a01 * a10])


def simulate_second_order(
    wn: float, delta: float, gain: float, u: np.ndarray, dt: float, *, rest: float | None = None
) -> np.ndarray:
    """ZOH response of G_c to u, starting at rest at the input ``rest`` (default u[0]), (N,)."""
    b, a = zoh_second_order(wn, delta, gain, dt)
    rest = float(u[0]) if rest is None else rest
    return gain * rest + signal.lfilter(b, a, u - rest)


def fit_second_order(
    u: np.ndarray, y: np.ndarray, dt: float, *, fit_gain: bool = False, fallback: tuple[float, float] = (3.78, 0.64)
) -> SecondOrderFit:
    """Fit wn, delta (and the gain if asked) of eq. (38) to input u and output y, (N,) each."""
    excursion = float(np.ptp(u))
    if excursion < 1e-6:
        return SecondOrderFit(fallback[0], fallback[1], 1.0, float("nan"), False)
    y0 = y - y[0] + u[0]  # the robot starts where the model starts

    def residual(x: np.ndarray) -> np.ndarray:
        wn, delta = np.exp(x[0]), np.exp(x[1])
        gain = x[2] if fit_gain else 1.0
        return simulate_second_order(wn, delta, gain, u, dt) - y0

    lower = [np.log(WN_BOUNDS[0]), np.log(DELTA_BOUNDS[0])] + ([GAIN_BOUNDS[0]] if fit_gain else [])
    upper = [np.log(WN_BOUNDS[1]), np.log(DELTA_BOUNDS[1])] + ([GAIN_BOUNDS[1]] if fit_gain else [])
    # multi-start: the output error has local minima (an over-damped fit can mimic a slow lag)
    starts = [(fallback[0], fallback[1])] + [(w, z) for w in (1.0, 3.0, 10.0) for z in (0.3, 0.7, 1.5)]
    result = min(
        (
            optimize.least_squares(
                residual, [np.log(w), np.log(z)] + ([1.0] if fit_gain else []), bounds=(lower, upper), method="trf"
            )
            for w, z in starts
        ),
        key=lambda r: r.cost,
    )
    wn, delta = float(np.exp(result.x[0])), float(np.exp(result.x[1]))
    gain = float(result.x[2]) if fit_gain else 1.0
    error = float(np.sqrt(np.mean(result.fun**2)) / max(np.sqrt(np.mean((y0 - y0.mean()) ** 2)), 1e-12))
    values = {"wn": (wn, WN_BOUNDS), "delta": (delta, DELTA_BOUNDS)}
    if fit_gain:
        values["gain"] = (gain, GAIN_BOUNDS)
    at_bound = tuple(
        name
        for name, (value, (low, high)) in values.items()
        if value <= low * (1 + BOUND_TOLERANCE) or value >= high * (1 - BOUND_TOLERANCE)
    )
    return SecondOrderFit(wn, delta, gain, error, True, at_bound)


def identify_cartesian(
    trial: Trial,
    *,
    fit_gain: bool = True,
    fallback: tuple[tuple[float, float], tuple[float, float]] = PAPER_GC,
) -> list[SecondOrderFit]:
    """Per-DOF fits (x, y, z, rx, ry, rz) from the commanded to the measured pose of a trial.

    The static gain is fitted too by default: uncompensated friction and gravity errors
    make the robot stop short of the reference, and a unit-gain fit would then distort
    wn and delta. The fallbacks (the paper's identified values for position and
    orientation) are used for DOFs the trial does not excite.
    """
    start = np.tile(trial[CMD_POSE][:1], (len(trial.t), 1))
    u = pose_error_series(trial[CMD_POSE], start)  # commanded pose relative to its start
    y = pose_error_series(trial[POSE], start)
    return [
        fit_second_order(u[:, i], y[:, i], trial.dt, fit_gain=fit_gain, fallback=fallback[0 if i < 3 else 1])
        for i in range(6)
    ]


def paper_models() -> list[SecondOrderFit]:
    """The IRLC paper's identified G_c for x, y, z, rx, ry, rz (unit gain), as fits."""
    return [SecondOrderFit(*PAPER_GC[0 if i < 3 else 1], 1.0, 0.0, True) for i in range(6)]
