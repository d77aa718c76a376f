"""Metrics of recorded trials: tracking errors, force changes, contact forces."""

from __future__ import annotations

import numpy as np

from ilckit.analysis.irlc import pose_error_series
from ilckit.trial import Trial


def tracking_error(trial: Trial) -> np.ndarray:
    """Desired minus measured per sample: (N, 6) pose error for Cartesian trials, (N, n) joints otherwise."""
    if "ref_pose" in trial:
        return pose_error_series(trial["ref_pose"], trial["pose"])
    return trial["q_des"] - trial["q"]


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
    if "ref_pose" in trial:
        norm = np.linalg.norm(e[:, :3], axis=1)
        out.update(
            position_rms_mm=float(1000 * np.sqrt(np.mean(norm**2))),
            position_max_mm=float(1000 * norm.max()),
            final_position_error_mm=float(1000 * norm[-1]),
        )
    return out


def input_force(trial: Trial) -> np.ndarray:
    """The impedance input force F of eq. (8) per sample (without gravity), (N, 6)."""
    return trial["term_force"]


def force_change(previous: Trial, current: Trial) -> np.ndarray:
    """||Delta F|| per sample between two trials' input forces (the paper's Fig. 7), (N,)."""
    return np.linalg.norm(input_force(current) - input_force(previous), axis=1)


def peak_contact_force(trial: Trial) -> float:
    """Largest external force norm ||F_ext[:3]|| over the trial [N]."""
    return float(np.linalg.norm(trial["wrench_ext"][:, :3], axis=1).max())
