"""When a real Franka's collision reflex would have stopped a trial.

Above its upper collision thresholds a Franka stops the motion with a reflex (libfranka's
``setCollisionBehavior``: "forces or torques above the upper threshold are registered as
collision and cause the robot to stop moving"). It compares its own estimates of the external
load, ``tau_ext_hat_filtered`` per joint and ``O_F_ext_hat_K`` at the TCP in the base frame,
component by component, against the thresholds (:class:`~ilckit.franka.CollisionThresholds`).

How ilckit models those estimates (the robot's own are not published): the trial's external
joint torques ``tau_ext`` and TCP wrench ``wrench_ext`` (what the contacts apply, which a model-based
estimate from link-side torque sensors sees when its model is right) through a causal first-order
low-pass of cut-off :data:`ESTIMATE_CUTOFF_HZ`, discretized as libfranka discretizes its command
filter (gain h / (h + 1 / (2 pi f_c)), starting from zero). The cut-off is not published; 50 Hz
(a time constant of 3.2 ms) is ilckit's choice because a collision reflex must act within a few
milliseconds, and it is named in every result. It matters: the peg-in-hole's first impact on
the calibrated ``panda7`` (a 42 N spike decaying in about 10 ms) reads 38 N unfiltered, 27 N at
50 Hz, 20 N at 20 Hz and 14 N at 10 Hz. The nominal and
acceleration thresholds of both stacks' defaults are equal, so the motion phase is not modelled.
Reads trials only.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ilckit import kernels
from ilckit.franka import CollisionThresholds, lowpass_gain
from ilckit.trial import TAU_EXT, WRENCH_EXT, Trial

#: Cut-off of the modelled external-load estimate [Hz] (an assumption: see the module docstring).
ESTIMATE_CUTOFF_HZ = 50.0
WRENCH_NAMES = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")


@dataclasses.dataclass(frozen=True)
class Reflex:
    """The first sample at which an estimate crossed its threshold.

    Attributes:
        sample: Index of the sample.
        t: Its time [s].
        signal: ``Fx`` ... ``Mz`` (the TCP wrench) or ``tau_1`` ... (a joint).
        value: The estimate there [N, N m] (signed).
        threshold: The threshold it crossed [N, N m].
    """

    sample: int
    t: float
    signal: str
    value: float
    threshold: float

    def describe(self) -> str:
        """``t = 4.137 s, Fz -23.1 N beyond 20 N``."""
        unit = "N" if self.signal in WRENCH_NAMES[:3] else "N m"
        return f"t = {self.t:.3f} s, {self.signal} {self.value:.1f} {unit} beyond {self.threshold:g} {unit}"


def estimates(trial: Trial, cutoff_hz: float = ESTIMATE_CUTOFF_HZ) -> tuple[np.ndarray, np.ndarray]:
    """The modelled ``O_F_ext_hat_K`` (N, 6) and ``tau_ext_hat_filtered`` (N, n) of a trial with ``wrench_ext``."""
    rows = _estimate_rows(trial, cutoff_hz)
    return rows[:6].T, rows[6:].T


def _estimate_rows(trial: Trial, cutoff_hz: float) -> np.ndarray:
    """The estimates as rows (6 + n, N)."""
    rows = np.concatenate([np.asarray(trial[WRENCH_EXT], dtype=float).T, np.asarray(trial[TAU_EXT], dtype=float).T])
    return _smooth(trial, rows, cutoff_hz)


def _smooth(trial: Trial, rows: np.ndarray, cutoff_hz: float) -> np.ndarray:
    """The modelled estimate of each row (m, N) of signals: one first-order pass from zero.

    The pass is :func:`ilckit.kernels.lfilter` (compiled; scipy's ``lfilter`` its reference).
    """
    dt = float(trial.t[1] - trial.t[0]) if len(trial.t) > 1 else 1e-3
    g = lowpass_gain(cutoff_hz, dt)
    return kernels.lfilter(np.array([[g, 0.0]]), np.array([[1.0, g - 1.0]]), rows, np.zeros((len(rows), 1)))


def collision_thresholds(controller: object, robot: object) -> CollisionThresholds | None:
    """The thresholds a trial's reflex uses by default: the controller's (a Franka profile's), else the robot's."""
    own = getattr(controller, "collision", None)
    return own if own is not None else getattr(robot, "collision", None)


def first_reflex(trial: Trial, thresholds: CollisionThresholds, cutoff_hz: float = ESTIMATE_CUTOFF_HZ) -> Reflex | None:
    """The first sample where a modelled estimate exceeds its threshold in magnitude, or None.

    The filter has unit gain at rest and a positive impulse response, so an estimate never
    exceeds its signal's largest magnitude: only the signals that do exceed a threshold are
    filtered (a free-space trial filters none).
    """
    wrench, torque = np.asarray(trial[WRENCH_EXT], dtype=float), np.asarray(trial[TAU_EXT], dtype=float)
    n = min(torque.shape[1], len(thresholds.torque))
    limits = np.concatenate([np.asarray(thresholds.force, float), np.asarray(thresholds.torque, float)[:n]])
    peaks = np.concatenate([np.abs(wrench).max(axis=0, initial=0.0), np.abs(torque[:, :n]).max(axis=0, initial=0.0)])
    candidates = np.flatnonzero(peaks > limits)
    if candidates.size == 0:
        return None
    smooth = _smooth(trial, np.stack([wrench[:, j] if j < 6 else torque[:, j - 6] for j in candidates]), cutoff_hz)
    over = np.abs(smooth) > limits[candidates][:, None]
    samples = np.flatnonzero(over.any(axis=0))
    if samples.size == 0:
        return None
    k = int(samples[0])
    i = int(np.flatnonzero(over[:, k])[0])
    j = int(candidates[i])
    name = WRENCH_NAMES[j] if j < 6 else f"tau_{j - 5}"
    return Reflex(k, float(trial.t[k]), name, float(smooth[i, k]), float(limits[j]))


def reflex_summary(
    trial: Trial, thresholds: CollisionThresholds, cutoff_hz: float = ESTIMATE_CUTOFF_HZ
) -> dict[str, object]:
    """A trial's reflex record (JSON-ready): the thresholds, the estimate's model and the first crossing (or None)."""
    crossed = first_reflex(trial, thresholds, cutoff_hz)
    return {
        "thresholds": thresholds.as_dict(),
        "estimate": f"contact wrench and joint torques, first-order low-pass at {cutoff_hz:g} Hz",
        "crossed": None if crossed is None else {**dataclasses.asdict(crossed), "text": crossed.describe()},
    }
