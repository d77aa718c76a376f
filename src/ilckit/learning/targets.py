"""The inputs the baseline laws (P-, PD-type, norm-optimal ILC) learn on, and their Corrections.

Each law acts on one of two inputs: the impedance reference offset xi_d - xi_R per Cartesian
DOF (error e = xi_R - xi, s = +1), or the joint command offset r or feedforward u_ILC (error
q~ = q_d - q, s = -1 because a positive input raises q~, see :mod:`ilckit.learning.joint_ilc`).
"""

from __future__ import annotations

import numpy as np

from ilckit.errors import ConfigError
from ilckit.learning.base import Correction, cartesian_errors, offset_reference, require_arrays
from ilckit.references import JointReference, frozen
from ilckit.trial import CMD_POSE, CMD_WRENCH, POSE, Q_DES, QD_DES, QDD_DES, REF_POSE, U_ILC, Q, R, T, Trial

TARGETS = ("reference", "offset", "feedforward")
#: What the laws read of a Cartesian trial.
CARTESIAN_INPUTS = (T, POSE, REF_POSE, CMD_POSE, CMD_WRENCH)


def inputs(trial: Trial, target: str) -> tuple[np.ndarray, np.ndarray, float]:
    """(u, e, s) for the chosen input of a trial; (N, dof) arrays, the Cartesian ones as views of rows per DOF."""
    if target == "reference":  # (6, N) rows: numpy's loops then run along time
        error, offset = cartesian_errors(trial, CARTESIAN_INPUTS, "ilc baseline")
        return offset.T, error.T, 1.0
    require_arrays(trial, (T, Q, Q_DES, R, U_ILC), "ilc baseline")
    u = trial[R] if target == "offset" else trial[U_ILC]
    return u, trial[Q_DES] - trial[Q], -1.0


def correction(trial: Trial, target: str, u_new: np.ndarray, u_old: np.ndarray, info: dict[str, object]) -> Correction:
    """The Correction of a new input ``u_new`` (the trial's was ``u_old``) on ``target``."""
    if target == "reference":
        reference, step, _ = offset_reference(
            trial.t, trial[REF_POSE], u_new, trial[CMD_WRENCH], against=trial[CMD_POSE]
        )
        return Correction(reference=reference, step=step, kind="reference", info=info)  # type: ignore[arg-type]
    frozen(u_new)  # the reference's own: it keeps it without a copy
    offset = u_new if target == "offset" else trial[R]
    feedforward = u_new if target == "feedforward" else trial[U_ILC]
    joint = JointReference(
        t=trial.t, q=trial[Q_DES], qd=trial[QD_DES], qdd=trial[QDD_DES], offset=offset, feedforward=feedforward
    )
    return Correction(reference=joint, step=u_new - u_old, kind=target, info=info)


def advance(values: np.ndarray, lead: int) -> np.ndarray:
    """values(k + lead), in ``values``' memory layout.

    The last ``lead`` samples, with nothing measured ahead of them, hold the last one.
    """
    if not lead:
        return values
    out = np.empty_like(values)
    out[:-lead], out[-lead:] = values[lead:], values[-1]
    return out


def gains(name: str, value: object, n: int) -> np.ndarray:
    """``value`` as n finite gains >= 0 (one value applies to every DOF)."""
    array = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    if not np.all(np.isfinite(array)) or np.any(array < 0):
        raise ConfigError(f"{name} = {value}: give finite gains >= 0, one or {n} values")
    return array
