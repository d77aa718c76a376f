"""The ``[safety]`` bounds of a learned correction: refused, or clipped with a warning.

A Cartesian correction is bounded per iteration (``max_step``, per DOF) and kept in a
workspace box; a joint correction is bounded per iteration, per joint. A refused update
raises :class:`~ilckit.errors.ConfigError` before anything is written.
"""

from __future__ import annotations

import numpy as np

from ilckit.errors import ConfigError
from ilckit.geometry import DOFS
from ilckit.trial import CMD_POSE
from ilckit.validate import per_dof

DOF = DOFS
#: The Cartesian defaults: per-iteration step [m] x3, [rad] x3, and the workspace box [m] in the base frame.
CARTESIAN_LIMITS = {
    "max_step": (0.03, 0.03, 0.03, 0.1, 0.1, 0.1),
    "workspace_min": (-1.0, -1.0, 0.0),
    "workspace_max": (1.0, 1.0, 1.3),
}
#: The joint laws' default step per iteration: u_ILC [rad/s^2] (ctrl-ilc), r [rad] (cmd-ilc).
JOINT_STEP_DEFAULTS = {"ctrl-ilc": 50.0, "cmd-ilc": 0.01}


def cartesian_limits(section: dict[str, object]) -> dict[str, np.ndarray]:
    """``[safety]``'s bounds, each defaulting to :data:`CARTESIAN_LIMITS`, checked consistent."""
    limits = {
        key: np.asarray(per_dof(f"[safety].{key}", section[key], len(default)) if key in section else default, float)
        for key, default in CARTESIAN_LIMITS.items()
    }
    if np.any(limits["max_step"] <= 0):
        raise ConfigError(f"[safety].max_step = {limits['max_step'].tolist()}: every bound must be > 0 [m, rad]")
    if np.any(limits["workspace_min"] >= limits["workspace_max"]):
        raise ConfigError("[safety]: workspace_min must be below workspace_max on every axis [m]")
    return limits


def cartesian(section: dict[str, object], correction, trial, clip: bool, warnings: list[str]):  # type: ignore[no-untyped-def]
    """The correction's reference and step within the step bound and the workspace box.

    Clipping clips the step, then the positions to the box; the final reference is checked
    against both bounds again (a commanded reference outside the box cannot satisfy both).

    Returns:
        (reference, step): a :class:`~ilckit.references.CartesianReference` and its (n, 6) step.

    Raises:
        ConfigError: A bound is broken and ``clip`` is False, or clipping cannot satisfy both.
    """
    from ilckit.geometry import pose_error_series, quat_to_matrix, so3_exp
    from ilckit.references import CartesianReference

    limits = cartesian_limits(section)
    bound, low, high = limits["max_step"], limits["workspace_min"], limits["workspace_max"]
    reference, step, t, cmd = correction.reference, correction.step, trial.t, trial[CMD_POSE]
    if not (np.all(np.isfinite(step)) and np.all(np.isfinite(reference.position))):
        source = trial.metadata.get("source", "?")
        raise ConfigError(f"log '{source}': the update is not finite; check the log's values (twist, poses)")
    over = np.abs(step) > bound
    if np.any(over):
        k, j = np.argwhere(over)[0]
        message = f"step on {DOF[j]} of {step[k, j]:.4g} at t = {t[k]:.3f} s exceeds [safety].max_step {bound[j]:.4g}"
        if not clip:
            raise ConfigError(message + "; pass --clip to clip it, or raise the bound")
        warnings.append("clipped: " + message)
        step = np.clip(step, -bound, bound)
        reference = CartesianReference(t, cmd[:, :3] + step[:, :3], so3_exp(step[:, 3:]) @ quat_to_matrix(cmd[:, 3:]))
    position = reference.position
    outside = (position < low) | (position > high)
    if np.any(outside):
        k, j = np.argwhere(outside)[0]
        box = f"[{low[j]}, {high[j]}]"
        message = f"reference {DOF[j]} = {position[k, j]:.4g} m at t = {t[k]:.3f} s leaves the [safety] workspace {box}"
        if not clip:
            raise ConfigError(message + "; pass --clip to clip it, or widen the workspace")
        warnings.append("clipped: " + message)
        reference = CartesianReference(t, np.clip(position, low, high), reference.rotation)
        step = pose_error_series(reference.poses, cmd)
        over = np.abs(step) > bound * (1 + 1e-9)
        if np.any(over):
            k, j = np.argwhere(over)[0]
            raise ConfigError(
                f"clipping to the workspace makes the step on {DOF[j]} {step[k, j]:.4g} at t = {t[k]:.3f} s, beyond "
                f"[safety].max_step {bound[j]:.4g}: the commanded reference itself leaves the workspace; fix the log "
                "or the box"
            )
    return reference, step


def joint(
    section: dict[str, object],
    method: str,
    learned: np.ndarray,
    previous: np.ndarray,
    step: np.ndarray,
    t: np.ndarray,
    clip: bool,
    warnings: list[str],
) -> np.ndarray:
    """The next joint correction ``learned`` (``previous + step``), its step within ``[safety].max_step`` per joint.

    Args:
        section: ``[safety]`` of the gains file.
        method: ``ctrl-ilc`` or ``cmd-ilc`` (its default bound, :data:`JOINT_STEP_DEFAULTS`).
        learned: The law's next correction, (n, joints).
        previous: The correction the trial ran, (n, joints).
        step: The law's step, (n, joints).
        t: Time [s], (n,), for messages.
        clip: Clip a step beyond the bound (with a warning) instead of refusing it.
        warnings: The update's warnings, appended to.

    Raises:
        ConfigError: A step breaks the bound and ``clip`` is False.
    """
    n = step.shape[1]
    bound = per_dof("[safety].max_step", section["max_step"], n) if "max_step" in section else None
    bound = np.full(n, JOINT_STEP_DEFAULTS[method]) if bound is None else bound
    over = np.abs(step) > bound
    if np.any(over):
        k, j = np.argwhere(over)[0]
        message = (
            f"step on joint {j + 1} of {step[k, j]:.4g} at t = {t[k]:.3f} s exceeds [safety].max_step {bound[j]:.4g}"
        )
        if not clip:
            raise ConfigError(message + "; pass --clip to clip it, or raise the bound")
        warnings.append("clipped: " + message)
        return previous + np.clip(step, -bound, bound)
    return learned
