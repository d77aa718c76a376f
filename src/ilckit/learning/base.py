"""The learning-law interface: recorded trials in, the next trial's input out.

A law sees only :class:`~ilckit.trial.Trial` records, never the simulator, so the
same law runs on a simulated trial or on a real robot's log.
"""

from __future__ import annotations

import abc
import dataclasses

import numpy as np

from ilckit import kernels
from ilckit.errors import ConfigError, LogError
from ilckit.geometry import offset_poses, pose_error_series, quat_to_matrix
from ilckit.references import CartesianReference, JointReference, frozen
from ilckit.trial import CMD_POSE, POSE, REF_POSE, Trial


@dataclasses.dataclass(frozen=True)
class Correction:
    """What a law hands to the next trial.

    Attributes:
        reference: The complete reference for trial i + 1 (impedance reference xi_d with
            its feedforward wrench, or joint reference with command offset r and
            feedforward u_ILC).
        step: The change this update made per sample and DOF, (N, dof): [m] and [rad]
            (rotation vector) for a Cartesian reference, [N] / [N m] for a feedforward
            wrench, [rad] for r, [rad/s^2] for u_ILC.
        kind: ``"reference"``, ``"wrench"``, ``"offset"`` or ``"feedforward"``: which input changed.
        info: Scalar diagnostics of the update (JSON-ready).
    """

    reference: CartesianReference | JointReference
    step: np.ndarray
    kind: str
    info: dict[str, object] = dataclasses.field(default_factory=dict)

    @property
    def max_step(self) -> np.ndarray:
        """Largest absolute change per DOF over the trial, (dof,)."""
        return kernels.abs_max_columns(self.step)


class LearningLaw(abc.ABC):
    """A law ``update(trial) -> Correction``; state between trials lives in the law."""

    name = "law"

    @abc.abstractmethod
    def update(self, trial: Trial) -> Correction:
        """The correction for the next trial, from the record of this one."""

    def reset(self) -> None:  # noqa: B027 - a hook; stateless laws have nothing to forget
        """Forget what was learned from earlier trials (a session calls this before it starts)."""

    def settings(self) -> dict[str, object]:
        """The law's parameters, JSON-ready."""
        return {"method": self.name}


def require_arrays(trial: Trial, names: tuple[str, ...], law: str, *, checked: tuple[str, ...] = ()) -> None:
    """Raise a clear error if the trial lacks arrays the law needs, or they have other lengths or NaN.

    Args:
        trial: The trial.
        names: The arrays the law reads.
        law: Its name, for the message.
        checked: Arrays whose values are known finite (a compiled kernel that read them said so).
    """
    missing = [n for n in names if n not in trial]
    if missing:
        raise LogError(f"{law}: the trial lacks {missing}; record a {law} trial (see ilckit.trial)")
    samples = len(trial.t)
    for name in names:
        if len(trial[name]) != samples:
            raise LogError(f"{law}: trial array '{name}' has {len(trial[name])} samples, 't' has {samples}")
        if name not in checked and not kernels.all_finite(trial[name]):
            raise LogError(f"{law}: trial array '{name}' has NaN or infinite values; the log is damaged")


#: What :func:`cartesian_errors` checks for NaN on its way.
POSE_ARRAYS = (POSE, REF_POSE, CMD_POSE)


def cartesian_errors(trial: Trial, names: tuple[str, ...], law: str) -> tuple[np.ndarray, np.ndarray]:
    """The checked trial's tracking error xi_R - xi and offset xi_d - xi_R as rows per DOF, (6, N) each.

    :func:`require_arrays` on ``names``; the compiled pass that computes the errors checks the pose
    arrays on its way (only if it finds a NaN does the slower check run, to name the array).
    """
    require_arrays(trial, names, law, checked=POSE_ARRAYS)
    ref, cmd = trial[REF_POSE], trial[CMD_POSE]
    fast = kernels.pose_errors(ref, trial[POSE], cmd)
    if fast is not None:
        return fast
    require_arrays(trial, POSE_ARRAYS, law)  # raises if the pass found inf or NaN
    error = np.ascontiguousarray(pose_error_series(ref, trial[POSE]).T)
    return error, np.ascontiguousarray(pose_error_series(cmd, ref).T)


def positive_scalar(name: str, value: float) -> float:
    """A finite number > 0, else a ConfigError naming it."""
    if not (isinstance(value, int | float) and np.isfinite(value) and value > 0):
        raise ConfigError(f"{name} = {value}: must be a finite number > 0")
    return float(value)


def reference_through(t: np.ndarray, poses: np.ndarray, feedforward: np.ndarray) -> CartesianReference:
    """The Cartesian reference through (N, 7) poses (x, y, z, qx, qy, qz, qw) with a feedforward wrench (N, 6)."""
    return CartesianReference(t, poses[:, :3], quat_to_matrix(poses[:, 3:]), feedforward=feedforward)


def offset_reference(
    t: np.ndarray,
    base: np.ndarray,
    offset: np.ndarray,
    feedforward: np.ndarray,
    *,
    against: np.ndarray | None = None,
    poses: bool = False,
) -> tuple[CartesianReference, np.ndarray | None, np.ndarray | None]:
    """The reference through ``offset_poses(base, offset)`` (N, 7) and (N, 6), with its feedforward wrench.

    Returns:
        (reference, step, moved): ``step`` = ``pose_error_series(moved, against)`` if ``against``
        is given (else None), ``moved`` the (N, 7) poses if ``poses`` (else None). One compiled
        pass (:func:`ilckit.kernels.offset_reference`) when the kernels are available.
    """
    fast = kernels.offset_reference(base, offset, against=against, poses=poses)
    if fast is None:
        moved = offset_poses(base, offset)
        step = None if against is None else pose_error_series(moved, against)
        return reference_through(t, moved, feedforward), step, moved if poses else None
    reference = CartesianReference(t, frozen(fast["position"]), frozen(fast["rotation"]), feedforward=feedforward)
    return reference, fast.get("step"), fast.get("poses")


def matched_denominator(b: np.ndarray, a: np.ndarray) -> np.ndarray:
    """``a`` padded with trailing zeros to the length of ``b`` (``np.pad``'s result, without its overhead)."""
    return np.concatenate([a, np.zeros(len(b) - len(a))]) if len(b) > len(a) else a
