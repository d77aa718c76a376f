"""Metrics of recorded trials: tracking errors, force changes, contact forces."""

from __future__ import annotations

import numpy as np

from ilckit.geometry import pose_error_series
from ilckit.trial import POSE, Q_DES, REF_POSE, TERM_FORCE, WRENCH_EXT, Q, Trial


def tracking_error(trial: Trial) -> np.ndarray:
    """Desired minus measured per sample: (N, 6) pose error for Cartesian trials, (N, n) joints otherwise."""
    if REF_POSE in trial:
        return pose_error_series(trial[REF_POSE], trial[POSE])
    return trial[Q_DES] - trial[Q]


def error_summary(trial: Trial) -> dict[str, object]:
    """RMS, maximum and final absolute error per DOF, and the position error norm (Cartesian).

    Units: [m] and [rad] for Cartesian DOFs (x, y, z, rx, ry, rz), [rad] for joints.
    """
    e = tracking_error(trial)
    out: dict[str, object] = {
        "rms": np.sqrt(np.mean(e**2, axis=0)).tolist(),
        "max": np.abs(e).max(axis=0).tolist(),
        "final": np.abs(e[-1]).tolist(),
    }
    if REF_POSE in trial:
        norm = np.linalg.norm(e[:, :3], axis=1)
        out.update(
            position_rms_mm=float(1000 * np.sqrt(np.mean(norm**2))),
            position_max_mm=float(1000 * norm.max()),
            final_position_error_mm=float(1000 * norm[-1]),
        )
    return out


def input_force(trial: Trial) -> np.ndarray:
    """The impedance input force F of eq. (8) per sample (without gravity), (N, 6)."""
    return trial[TERM_FORCE]


def force_change(previous: Trial | np.ndarray, current: Trial) -> np.ndarray:
    """||Delta F|| per sample between two trials' input forces (the paper's Fig. 7), (N,).

    Args:
        previous: The earlier trial, or its :func:`input_force` (N, 6) (all a learning
            session keeps of an earlier trial).
        current: The later trial.
    """
    before = previous if isinstance(previous, np.ndarray) else input_force(previous)
    return row_norms(input_force(current) - before)


def peak_contact_force(trial: Trial) -> float:
    """Largest external force norm ||F_ext[:3]|| over the trial [N]."""
    return float(row_norms(trial[WRENCH_EXT][:, :3]).max())


def row_norms(values: np.ndarray) -> np.ndarray:
    """Euclidean norm of each row of a (N, m) array, (N,): ``np.linalg.norm(values, axis=1)``, several times faster.

    The squares are summed column by column, the order in which numpy sums rows of fewer than
    8 entries, so for those the result is the same to the bit.
    """
    total = values[:, 0] * values[:, 0]
    for j in range(1, values.shape[1]):
        total += values[:, j] * values[:, j]
    return np.sqrt(total, out=total)


def joint_errors_deg(trial: Trial) -> np.ndarray:
    """The joint tracking error q_d - q per sample and joint [deg], (N, n) (the DOB paper's Table 1 and Fig. 8)."""
    return np.degrees(trial[Q_DES] - trial[Q])
