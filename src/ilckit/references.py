"""Reference trajectories sampled on the control grid, and the built-in ones.

A :class:`CartesianReference` is the impedance reference xi_d (TCP position and
rotation per sample, plus an optional feedforward wrench, IRLC eq. 10); a
:class:`JointReference` is the computed-torque reference q_d with its
derivatives, plus the learning inputs of the DOB paper: the command offset r and
the control feedforward u_ILC.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import math
import weakref
from pathlib import Path

import numpy as np

from ilckit import kernels
from ilckit.errors import TrajectoryError
from ilckit.geometry import matrix_to_quat, quat_to_matrix
from ilckit.trial import QD, Q, T

TIME_TOLERANCE = 1e-6  # relative spread of sample periods accepted as uniform


def check_dt(dt: float) -> None:
    """Raise unless ``dt`` is a finite, positive sample period."""
    if not (isinstance(dt, int | float) and np.isfinite(dt) and dt > 0):
        raise TrajectoryError(f"dt = {dt}: the sample period must be > 0 [s], e.g. 0.001")


def check_time(
    t: np.ndarray,
    field: str = "t",
    *,
    tolerance: float | None = TIME_TOLERANCE,
    row: str = "sample {}",
    first_row: int = 0,
    fix: str = "resample to a uniform grid",
) -> float:
    """Validate an increasing time base, evenly sampled within ``tolerance``, and return its mean period [s].

    The one time-base check: a reference the simulator follows is held to :data:`TIME_TOLERANCE`
    (1e-6 of a period), a robot's log to :data:`ilckit.io.trial_log.LOG_TIME_TOLERANCE` (1 %, its
    clock jitters); ``tolerance=None`` checks finite and increasing only (a log about to be
    resampled). Messages name ``field`` and the offending sample as ``row.format(index +
    first_row)`` (``row="line {}", first_row=2`` for a CSV file with a header line); ``fix`` is
    the advice for an uneven time base.

    Raises:
        TrajectoryError: Too short, non-finite, non-increasing or (with a tolerance) non-uniform.
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise TrajectoryError(f"{field}: need at least 2 samples in a 1-D time column, got shape {t.shape}")
    passes = kernels.time_steps(t)
    if passes is not None and passes[0] < 0 and passes[1] < 0:  # finite and increasing
        h, low, high = passes[2:]
        if tolerance is None or max(high - h, h - low) <= tolerance * max(h, 1e-12) + 1e-12:
            return h
    if not np.all(np.isfinite(t)):
        bad = int(np.flatnonzero(~np.isfinite(t))[0])
        raise TrajectoryError(f"{field}: {row.format(bad + first_row)} is {t[bad]}; times must be finite numbers [s]")
    steps = np.diff(t)
    if np.any(steps <= 0):
        k = int(np.flatnonzero(steps <= 0)[0])
        raise TrajectoryError(
            f"{field}: sample period {steps[k]:.6g} s at {row.format(k + first_row)} is not positive (time "
            f"{t[k + 1]:.6g} at {row.format(k + 1 + first_row)} does not increase after {t[k]:.6g}); "
            "times must increase"
        )
    h = float(np.mean(steps))
    if tolerance is not None and np.max(np.abs(steps - h)) > tolerance * max(h, 1e-12) + 1e-12:
        k = int(np.argmax(np.abs(steps - h)))
        raise TrajectoryError(
            f"{field}: sample periods range from {steps.min():.6g} to {steps.max():.6g} s against a mean of {h:.6g} s "
            f"({steps[k]:.6g} s from {row.format(k + first_row)} to {row.format(k + 1 + first_row)}); {fix}"
        )
    return h


#: Arrays that ilckit made and froze itself (:func:`frozen`): a reference keeps them without a copy.
_FROZEN: weakref.WeakValueDictionary[int, np.ndarray] = weakref.WeakValueDictionary()


def frozen(array: np.ndarray) -> np.ndarray:
    """Make a new array that nothing else refers to read-only, so that a reference may keep it without a copy.

    For arrays the caller has just created (a law's result): no view of them may exist, or
    the view could still change them. Any other array given to a reference is copied.
    """
    if array.base is not None:
        raise ValueError("frozen: give an array that owns its data (not a view)")
    array.setflags(write=False)
    _FROZEN[id(array)] = array
    return array


def _finite(name: str, array: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    array = np.asarray(array, dtype=float)
    if array.shape != shape:
        raise TrajectoryError(f"{name} has shape {array.shape}, expected {shape}")
    if not kernels.all_finite(array):
        row = int(np.flatnonzero(~np.all(np.isfinite(array.reshape(len(array), -1)), axis=1))[0])
        raise TrajectoryError(f"{name} has NaN or infinite values at sample {row}; every value must be finite")
    if _FROZEN.get(id(array)) is array:
        return array  # made and frozen by ilckit (frozen): no one can change it under the reference
    return frozen(array.copy())


def _unpickle_frozen(reference: object, state: dict[str, object]) -> None:
    """A pickled or deep-copied reference's arrays frozen again, so trials may keep them without a copy."""
    for key, value in state.items():
        object.__setattr__(reference, key, frozen(np.array(value)) if isinstance(value, np.ndarray) else value)


@dataclasses.dataclass(frozen=True)
class CartesianReference:
    """TCP pose reference on a uniform time grid.

    Attributes:
        t: Sample times [s], (N,).
        position: TCP positions [m] in the base frame, (N, 3).
        rotation: TCP rotations (base <- TCP), (N, 3, 3).
        feedforward: Feedforward wrench F_ff [N, N m] in the base frame, (N, 6).
    """

    t: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    feedforward: np.ndarray | None = None

    def __post_init__(self) -> None:
        check_time(self.t, "reference.t")
        n = len(self.t)
        object.__setattr__(self, "t", _finite("reference.t", self.t, (n,)))
        object.__setattr__(self, "position", _finite("reference.position", self.position, (n, 3)))
        object.__setattr__(self, "rotation", _finite("reference.rotation", self.rotation, (n, 3, 3)))
        ff = np.zeros((n, 6)) if self.feedforward is None else self.feedforward
        object.__setattr__(self, "feedforward", _finite("reference.feedforward", ff, (n, 6)))

    @property
    def dt(self) -> float:
        """Sample period [s]."""
        return check_time(self.t)

    @functools.cached_property
    def poses(self) -> np.ndarray:
        """(x, y, z, qx, qy, qz, qw) per sample, (N, 7), read-only.

        Computed once (the reference cannot change): every trial of a session records its
        commanded and desired poses without converting the rotations again.
        """
        return frozen(np.hstack([self.position, matrix_to_quat(self.rotation)]))

    def __getstate__(self) -> dict[str, object]:
        """Pickle the fields only: :attr:`poses` is recomputed (and frozen) where the copy is used."""
        return {key: value for key, value in self.__dict__.items() if key != "poses"}

    def __setstate__(self, state: dict[str, object]) -> None:
        _unpickle_frozen(self, state)

    @classmethod
    def from_poses(cls, t: np.ndarray, poses: np.ndarray, feedforward: np.ndarray | None = None) -> CartesianReference:
        """From (x, y, z, qx, qy, qz, qw) rows; quaternions are normalized."""
        poses = np.asarray(poses, dtype=float)
        if poses.ndim != 2 or poses.shape[1] != 7:
            raise TrajectoryError(f"reference poses have shape {poses.shape}, expected (N, 7): x y z qx qy qz qw")
        _finite("reference poses", poses, poses.shape)
        norms = np.linalg.norm(poses[:, 3:], axis=1)
        if np.any(norms < 1e-9):
            raise TrajectoryError(
                f"reference quaternion at sample {int(np.argmin(norms))} is zero; give unit quaternions"
            )
        return cls(
            t=np.asarray(t, float),
            position=poses[:, :3],
            rotation=quat_to_matrix(poses[:, 3:]),
            feedforward=feedforward,
        )


@dataclasses.dataclass(frozen=True)
class JointReference:
    """Joint reference q_d with derivatives, and the ILC inputs of the DOB paper.

    Attributes:
        t: Sample times [s], (N,).
        q: Desired joint positions [rad], (N, n).
        qd: Desired joint velocities [rad/s], (N, n).
        qdd: Desired joint accelerations [rad/s^2], (N, n).
        offset: Command offset r of command-based ILC [rad], (N, n) (DOB eq. 4).
        feedforward: Control feedforward u_ILC [rad/s^2], (N, n) (DOB eq. 2).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray | None = None
    qdd: np.ndarray | None = None
    offset: np.ndarray | None = None
    feedforward: np.ndarray | None = None

    def __post_init__(self) -> None:
        h = check_time(self.t, "reference.t")
        q = np.asarray(self.q, dtype=float)
        if q.ndim != 2 or q.shape[0] != len(self.t):
            raise TrajectoryError(f"reference.q has shape {q.shape}, expected ({len(self.t)}, n_joints)")
        shape = q.shape
        object.__setattr__(self, "t", _finite("reference.t", self.t, (shape[0],)))
        object.__setattr__(self, "q", _finite("reference.q", q, shape))
        qd = np.gradient(q, h, axis=0) if self.qd is None else self.qd
        object.__setattr__(self, "qd", _finite("reference.qd", qd, shape))
        qdd = np.gradient(self.qd, h, axis=0) if self.qdd is None else self.qdd
        object.__setattr__(self, "qdd", _finite("reference.qdd", qdd, shape))
        for field in ("offset", "feedforward"):
            value = getattr(self, field)
            object.__setattr__(
                self, field, _finite(f"reference.{field}", np.zeros(shape) if value is None else value, shape)
            )

    @property
    def dt(self) -> float:
        """Sample period [s]."""
        return check_time(self.t)

    def __setstate__(self, state: dict[str, object]) -> None:
        _unpickle_frozen(self, state)


def minimum_jerk(s: np.ndarray) -> np.ndarray:
    """The quintic 10 s^3 - 15 s^4 + 6 s^5 on s in [0, 1] (zero speed and acceleration at both ends)."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s)


#: The built-in point-to-point motion [m]: 5 cm forward, 15 cm sideways, 5 cm up from the
#: robot's home pose. For the Panda it keeps the TCP Jacobian's condition number below 23
#: and the translational Cartesian inertia below 11.5 kg along the whole path.
POINT_TO_POINT_DISPLACEMENT = (0.05, 0.15, 0.05)
#: The built-in references by name: what they are.
BUILTIN_REFERENCES = {
    "point-to-point": "minimum-jerk TCP motion by (0.05, 0.15, 0.05) m from the robot's home pose, fixed orientation",
    "sinusoids": "per joint, 4 sinusoids at 0.5, 1, 2, 3 Hz around home, ramped in and out (computed-torque paper)",
}
#: Each built-in reference's one default duration [s] (simulate, learn and check alike).
REFERENCE_DURATIONS = {"point-to-point": 4.0, "sinusoids": 10.0}
#: The built-in point-to-point motion's hold at the start and settling at the end, as fractions of its
#: duration (0.2 s and 1.8 s of the default 4 s), so a shorter or longer one keeps its shape.
POINT_TO_POINT_TIMING = {"hold": 0.05, "settle": 0.45}


def point_to_point(
    start: np.ndarray,
    rotation: np.ndarray,
    displacement: np.ndarray,
    duration: float,
    dt: float,
    *,
    hold: float = 0.5,
    settle: float | None = None,
) -> CartesianReference:
    """A minimum-jerk translation by ``displacement`` [m] at fixed orientation.

    The TCP rests for ``hold`` seconds, moves, then rests for ``settle`` seconds
    (default: ``hold``) until ``duration``.
    """
    check_dt(dt)
    settle = hold if settle is None else settle
    if not duration > hold + settle:
        raise TrajectoryError(
            f"duration = {duration} s: must exceed the hold before and the settle after ({hold + settle} s)"
        )
    n = int(round(duration / dt)) + 1
    t = np.arange(n) * dt
    s = minimum_jerk((t - hold) / (duration - hold - settle))
    position = np.asarray(start)[None, :] + s[:, None] * np.asarray(displacement)[None, :]
    return CartesianReference(t=t, position=position, rotation=np.repeat(rotation[None], n, axis=0))


#: The DOB paper's test trajectory: per joint, 4 sinusoids up to 3 Hz (amplitudes in [rad]).
SINUSOID_FREQUENCIES = (0.5, 1.0, 2.0, 3.0)  # [Hz]
SINUSOID_AMPLITUDES = (0.06, 0.03, 0.012, 0.006)  # [rad]


def sinusoid_mixture(
    q0: np.ndarray, duration: float, dt: float, *, ramp: float = 0.5, scale: object = None
) -> JointReference:
    """Each joint follows q0 + s_j sum_i A_i sin(2 pi f_i t + phi_j,i) under a smooth ramp-in/out.

    Frequencies 0.5, 1, 2, 3 Hz with amplitudes 0.06, 0.03, 0.012, 0.006 rad, times the
    joint's factor s_j (``scale``: one or one per joint, default 1); the phase of
    joint j's i-th sinusoid is (j + 1) i pi / 4 so that joints differ. The window is a
    minimum-jerk ramp over ``ramp`` seconds at each end, so the trial starts and ends at
    rest. Derivatives are analytic.
    """
    check_dt(dt)
    if not duration > 2 * ramp:
        raise TrajectoryError(f"duration = {duration} s: must exceed twice the ramp ({2 * ramp} s)")
    n = int(round(duration / dt)) + 1
    t = np.arange(n) * dt
    if not duration > 2 * ramp:
        raise TrajectoryError(f"duration = {duration} s: must exceed twice the ramp ({2 * ramp} s)")
    # window w(t) and its derivatives (minimum-jerk up, flat, minimum-jerk down)
    w, wd, wdd = _window(t, duration, ramp)
    dof = len(q0)
    factors = np.broadcast_to(np.asarray(1.0 if scale is None else scale, dtype=float), (dof,))
    q, qd, qdd = (np.zeros((n, dof)) for _ in range(3))
    for j in range(dof):
        s = sd = sdd = 0.0
        for i, (f, a) in enumerate(zip(SINUSOID_FREQUENCIES, SINUSOID_AMPLITUDES, strict=True)):
            om, ph = 2 * math.pi * f, (j + 1) * (i + 1) * math.pi / 4
            s = s + a * np.sin(om * t + ph)
            sd = sd + a * om * np.cos(om * t + ph)
            sdd = sdd - a * om * om * np.sin(om * t + ph)
        s, sd, sdd = factors[j] * s, factors[j] * sd, factors[j] * sdd
        q[:, j] = q0[j] + w * s
        qd[:, j] = wd * s + w * sd
        qdd[:, j] = wdd * s + 2 * wd * sd + w * sdd
    return JointReference(t=t, q=q, qd=qd, qdd=qdd)


def _window(t: np.ndarray, duration: float, ramp: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    def mj(s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        inside = (s > 0) & (s < 1)
        s = np.clip(s, 0, 1)
        return (
            s**3 * (10 - 15 * s + 6 * s * s),
            np.where(inside, 30 * s**2 * (1 - s) ** 2, 0.0),
            np.where(inside, 60 * s * (1 - s) * (1 - 2 * s), 0.0),
        )

    up, upd, updd = mj(t / ramp)
    down, downd, downdd = mj((duration - t) / ramp)
    w = up * down
    wd = upd / ramp * down - up * downd / ramp
    wdd = updd / ramp**2 * down - 2 * upd * downd / ramp**2 + up * downdd / ramp**2
    return w, wd, wdd


def load_reference_csv(path: str | Path) -> CartesianReference | JointReference:
    """Read a reference CSV with a header row.

    A Cartesian file has ``t, x, y, z, qx, qy, qz, qw`` (quaternion in ROS order); a
    joint file has ``t, q1 ... qn`` (or ``qd1 ... qdn``, the desired joints of a trial log).

    Raises:
        TrajectoryError: Missing file, unknown columns, non-numbers, NaN or a bad time base.
    """
    path = Path(path)
    if not path.is_file():
        raise TrajectoryError(f"reference file '{path}' does not exist; give a CSV path or a built-in name")
    try:
        with path.open(newline="", encoding="utf-8-sig") as handle:  # utf-8-sig: a spreadsheet's BOM is dropped
            rows = [row for row in csv.reader(handle) if row]
    except (UnicodeDecodeError, csv.Error) as exc:
        raise TrajectoryError(f"reference file '{path}' is not a UTF-8 CSV file ({exc})") from None
    if len(rows) < 3:
        raise TrajectoryError(f"reference file '{path}': need a header row and at least 2 samples")
    header = [h.strip() for h in rows[0]]
    for line, row in enumerate(rows[1:], start=2):
        if row and len(row) != len(header):
            raise TrajectoryError(
                f"reference file '{path}': line {line} has {len(row)} values; every row must have "
                f"{len(header)} values like the header"
            )
    try:
        data = np.array([[float(v) for v in row] for row in rows[1:] if row], dtype=float)
    except ValueError as exc:
        raise TrajectoryError(f"reference file '{path}': {exc}; every value must be a number") from exc
    if data.ndim != 2 or data.shape[1] != len(header):
        raise TrajectoryError(f"reference file '{path}': every row must have {len(header)} values like the header")
    col = {name: i for i, name in enumerate(header)}
    if T not in col:
        raise TrajectoryError(f"reference file '{path}': no 't' column; the header must start with t")
    cart = ["x", "y", "z", "qx", "qy", "qz", "qw"]
    if all(c in col for c in cart):
        return CartesianReference.from_poses(data[:, col[T]], data[:, [col[c] for c in cart]])
    for prefix in (Q, QD):
        names = [f"{prefix}{i}" for i in range(1, 100) if f"{prefix}{i}" in col]
        if names:
            return JointReference(t=data[:, col[T]], q=data[:, [col[c] for c in names]])
    raise TrajectoryError(
        f"reference file '{path}': columns {header} are neither Cartesian (t,x,y,z,qx,qy,qz,qw) nor joint (t,q1..qn)"
    )
