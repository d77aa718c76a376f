"""The format-neutral trial-log layer: logged signals checked and put on one time base, as a Trial.

The CSV reader (:mod:`ilckit.io.csv_log`) and the ROS 2 bag reader (:mod:`ilckit.io.bag`) parse
their formats into :class:`Stream` objects (one signal on its own time base) and hand them here:
times are checked (increasing, evenly sampled unless resampled), quaternions made unit and
continuous, units sanity-checked, and the streams put on one time base as a
:class:`~ilckit.trial.Trial`. Every problem raises one :class:`~ilckit.errors.TrajectoryError`
naming the source, the sample and the fix.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ilckit.errors import LogError
from ilckit.geometry import reference_twist
from ilckit.io.resample import check_span, resample_linear, resample_poses
from ilckit.references import CartesianReference, check_time
from ilckit.trial import CMD_POSE, POSE, QD, REF_POSE, TAU, TWIST, WRENCH_EXT, Q, Trial

POSE_COLUMNS = ("x", "y", "z", "qx", "qy", "qz", "qw")
TWIST_COLUMNS = ("vx", "vy", "vz", "wx", "wy", "wz")
WRENCH_COLUMNS = ("fx", "fy", "fz", "mx", "my", "mz")
QUAT_TOLERANCE = 1e-3
LOG_TIME_TOLERANCE = 0.01  # a log's sample periods may vary by 1 % of the mean (its clock jitters)
LOG_FIX = "resample the log to a uniform time base (or pass --resample)"
MAX_POSITION = 5.0  # [m]: larger positions look like millimetres
MAX_SPEED, MAX_RATE = 10.0, 100.0  # [m/s], [rad/s]: a faster twist is a unit or logging error


@dataclasses.dataclass
class TrialLog:
    """A parsed log: the trial and the warnings raised while reading it."""

    trial: Trial
    warnings: list[str]


def unit_quaternions(
    source: str, pose: np.ndarray, label: str, warnings: list[str], row: str = "line {}", first_row: int = 2
) -> np.ndarray:
    """Checked poses: unit quaternions (renormalized within tolerance), continuous signs, metres.

    Args:
        source: How messages name the input, e.g. ``log 'trial.csv'``.
        pose: (N, 7) positions and ROS-order quaternions.
        label: Which pose this is (``measured``, ``desired``, ``commanded``).
        warnings: Appended to for renormalized quaternions and sign flips.
        row: How a sample is named in messages, with ``{}`` for its number.
        first_row: The number of the first sample (2 for a CSV file's first data line).
    """
    pose = pose.copy()
    with np.errstate(over="ignore"):  # a 1e300 cell overflows to inf: refused below, without a RuntimeWarning
        norm = np.linalg.norm(pose[:, 3:], axis=1)
    worst = int(np.argmax(np.abs(norm - 1.0)))
    if abs(norm[worst] - 1.0) > QUAT_TOLERANCE:
        raise LogError(
            f"{source} {row.format(worst + first_row)}: the {label} quaternion has norm {norm[worst]:.6g}; give unit "
            f"quaternions (within {QUAT_TOLERANCE})"
        )
    if np.any(np.abs(norm - 1.0) > 1e-9):
        warnings.append(f"{label} quaternions renormalized (largest deviation {abs(norm[worst] - 1.0):.2e})")
    pose[:, 3:] /= norm[:, None]
    flips = np.einsum("ij,ij->i", pose[1:, 3:], pose[:-1, 3:]) < 0
    if np.any(flips):
        sign = np.cumprod(np.where(np.concatenate([[False], flips]), -1.0, 1.0))
        pose[:, 3:] *= sign[:, None]
        warnings.append(f"{label} quaternion sign flips at {int(flips.sum())} row(s) made continuous")
    if np.abs(pose[:, :3]).max() > MAX_POSITION:
        raise LogError(
            f"{source}: {label} positions reach {np.abs(pose[:, :3]).max():.4g}; positions are in metres "
            "(did the log store millimetres?)"
        )
    return pose


@dataclasses.dataclass(frozen=True)
class Stream:
    """One logged signal on its own time base: ``kind`` is ``"pose"`` (slerp) or ``"linear"``."""

    t: np.ndarray
    values: np.ndarray
    kind: str = "linear"


def time_base(source: str, streams: dict[str, Stream], base: str, target: np.ndarray | None, resample: bool):  # type: ignore[no-untyped-def]
    """The time base every stream goes onto, and its period.

    ``target`` (a reference's time base) if given, else the stream ``base``'s time; with
    ``resample`` an irregular base becomes the uniform grid of its mean period.
    """
    t = streams[base].t if target is None else np.asarray(target, dtype=float)
    label = f"{source} ({base})" if target is None else f"{source}: the reference"
    if not resample:
        return t, check_time(t, label, tolerance=LOG_TIME_TOLERANCE, row="sample {}", first_row=1, fix=LOG_FIX)
    h = check_time(t, label, tolerance=None, row="sample {}", first_row=1)  # finite and increasing: resampled next
    if np.max(np.abs(np.diff(t) - h)) > LOG_TIME_TOLERANCE * h:
        t = t[0] + h * np.arange(int(np.floor((t[-1] - t[0]) / h + 1e-9)) + 1)
    return t, h


def on_time_base(source: str, name: str, stream: Stream, t: np.ndarray, h: float, resample: bool) -> np.ndarray:
    """A stream's values at ``t``: as logged when its samples are at ``t`` (1 % of a period), else resampled.

    Raises:
        TrajectoryError: The stream is on another time base and ``resample`` is False (with the numbers).
    """
    if len(stream.t) == len(t) and np.max(np.abs(stream.t - t)) <= LOG_TIME_TOLERANCE * h:
        return stream.values
    if not resample and len(stream.t) == len(t):
        raise LogError(
            f"{source}: {name}'s {len(t)} samples are up to {np.max(np.abs(stream.t - t)):.3g} s off the reference's "
            f"times (tolerance {LOG_TIME_TOLERANCE * h:.3g} s); pass --resample to resample it onto the reference's "
            "time base"
        )
    if not resample:
        period = float(np.mean(np.diff(stream.t))) if len(stream.t) > 1 else float("nan")
        raise LogError(
            f"{source}: {name} has {len(stream.t)} samples every {period:.6g} s over "
            f"{stream.t[-1] - stream.t[0]:.6g} s, the reference {len(t)} every {h:.6g} s over "
            f"{t[-1] - t[0]:.6g} s; pass --resample to resample it onto the reference's time base"
        )
    check_span(stream.t, t, f"{source}: {name}")
    if stream.kind == "pose":
        return resample_poses(stream.t, stream.values, t)
    return resample_linear(stream.t, stream.values, t)


def cartesian_trial(
    source: str,
    streams: dict[str, Stream],
    warnings: list[str],
    *,
    desired: CartesianReference | None = None,
    resample: bool = False,
    metadata: dict[str, object] | None = None,
) -> TrialLog:
    """A Cartesian trial from checked logged streams, all put on one time base.

    Args:
        source: How messages name the input.
        streams: ``pose`` (measured, required), ``ref_pose`` (desired; required without
            ``desired``), ``cmd_pose`` (commanded; absent: the desired pose, iteration 0),
            ``twist``, ``q``, ``qd``, ``tau``, ``wrench_ext`` (optional).
        warnings: The reader's warnings so far; resampling adds one.
        desired: A reference whose time base and poses are the trial's desired pose.
        resample: Resample streams on another time base onto the reference's; otherwise refuse them.
        metadata: Extra metadata for the trial.
    """
    base = "cmd_pose" if CMD_POSE in streams else "ref_pose" if REF_POSE in streams else "pose"
    for name, stream in streams.items():
        bad = np.flatnonzero(~np.all(np.isfinite(stream.values), axis=1))
        if bad.size:
            raise LogError(f"{source}: {name} sample {bad[0] + 1} is NaN or infinite; values must be finite")
    if TWIST in streams:
        speed = np.abs(streams[TWIST].values)
        limit = np.array([MAX_SPEED] * 3 + [MAX_RATE] * 3)
        if np.any(speed > limit):
            k, j = np.argwhere(speed > limit)[0]
            raise LogError(
                f"{source}: twist {TWIST_COLUMNS[j]} = {streams[TWIST].values[k, j]:.4g} at sample {k + 1} is beyond "
                f"{limit[j]:g} {'m/s' if j < 3 else 'rad/s'}; the twist is in m/s and rad/s"
            )
    t, h = time_base(source, streams, base, None if desired is None else desired.t, resample)
    values = {name: on_time_base(source, name, s, t, h, resample) for name, s in streams.items()}
    if any(len(s.t) != len(t) or np.max(np.abs(s.t - t)) > LOG_TIME_TOLERANCE * h for s in streams.values()):
        warnings.append(f"resampled onto the reference's time base ({len(t)} samples every {h:.6g} s)")
    ref = desired.poses if desired is not None else values[REF_POSE]
    pose = values[POSE]
    has_twist = TWIST in values
    if not has_twist:
        values[TWIST] = reference_twist(pose, h)  # central differences of the measured pose
        warnings.append("no twist columns: velocities from central differences of the pose")
    n = values[Q].shape[1] if Q in values else 0
    for name, what in (("qd", "velocities (dq1..dqn, a Franka state's dq)"), ("tau", "torques (tau1..taun, tau_J)")):
        if n and name not in values:
            warnings.append(f"the log has joints but no joint {what}: zero in the trial")
    arrays = {
        "t": t,
        **{name: values.get(name, np.zeros((len(t), n))) for name in (Q, QD, TAU)},
        "pose": pose,
        "twist": values[TWIST],
        "ref_pose": ref,
        "cmd_pose": values.get("cmd_pose", ref.copy()),
        "cmd_wrench": np.zeros((len(t), 6)),
        "wrench_ext": values.get("wrench_ext", np.zeros((len(t), 6))),
    }
    info = {
        "source": source,
        "reference_kind": "cartesian",
        "dt": h,
        "has_wrench": WRENCH_EXT in values,
        "has_cmd": CMD_POSE in values,
        "has_twist": has_twist,
    }
    return TrialLog(Trial(arrays=arrays, metadata={**info, **(metadata or {})}), warnings)
