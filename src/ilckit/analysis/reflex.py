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

from ilckit.franka import CollisionThresholds, lowpass_gain
from ilckit.trial import Trial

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
    from scipy.signal import lfilter

    dt = float(trial.t[1] - trial.t[0]) if len(trial.t) > 1 else 1e-3
    g = lowpass_gain(cutoff_hz, dt)
    smooth = lambda x: lfilter([g], [1.0, g - 1.0], np.asarray(x, dtype=float), axis=0)  # noqa: E731
    return smooth(trial["wrench_ext"]), smooth(trial["tau_ext"])


def first_reflex(trial: Trial, thresholds: CollisionThresholds, cutoff_hz: float = ESTIMATE_CUTOFF_HZ) -> Reflex | None:
    """The first sample where a modelled estimate exceeds its threshold in magnitude, or None."""
    return _crossing(trial.t, *estimates(trial, cutoff_hz), thresholds)


def _crossing(t: np.ndarray, wrench: np.ndarray, torque: np.ndarray, thresholds: CollisionThresholds) -> Reflex | None:
    n = min(torque.shape[1], len(thresholds.torque))
    limits = np.concatenate([np.asarray(thresholds.force, float), np.asarray(thresholds.torque, float)[:n]])
    values = np.hstack([wrench, torque[:, :n]])
    over = np.abs(values) > limits
    rows = np.flatnonzero(over.any(axis=1))
    if rows.size == 0:
        return None
    k = int(rows[0])
    j = int(np.flatnonzero(over[k])[0])
    name = WRENCH_NAMES[j] if j < 6 else f"tau_{j - 5}"
    return Reflex(k, float(t[k]), name, float(values[k, j]), float(limits[j]))


def reflex_summary(
    trial: Trial, thresholds: CollisionThresholds, cutoff_hz: float = ESTIMATE_CUTOFF_HZ
) -> dict[str, object]:
    """A trial's reflex record (JSON-ready): the thresholds, the estimate's model, the peaks and the first crossing."""
    wrench, torque = estimates(trial, cutoff_hz)
    crossed = _crossing(trial.t, wrench, torque, thresholds)
    return {
        "thresholds": thresholds.as_dict(),
        "estimate": f"contact wrench and joint torques, first-order low-pass at {cutoff_hz:g} Hz",
        "peak_force_N": float(np.linalg.norm(wrench[:, :3], axis=1).max(initial=0.0)),
        "peak_joint_torque_Nm": [float(v) for v in np.abs(torque).max(axis=0, initial=0.0)],
        "crossed": None if crossed is None else {**dataclasses.asdict(crossed), "text": crossed.describe()},
    }
