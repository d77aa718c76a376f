"""Cartesian trial logs as CSV, read into :class:`~ilckit.trial.Trial` records.

Columns (header row; any order; extra columns are ignored):

- ``t`` [s]; measured TCP pose ``x, y, z`` [m] and ``qx, qy, qz, qw`` (unit quaternion, base
  frame, ROS order);
- optional measured twist ``vx, vy, vz, wx, wy, wz`` [m/s, rad/s, base frame]; without it the
  twist is the central difference of the pose;
- desired pose ``ref_x, ref_y, ref_z, ref_qx, ref_qy, ref_qz, ref_qw`` (xi_R);
- optional commanded reference ``cmd_x ... cmd_qw`` (xi_d^i; absent: equal to the desired pose,
  i.e. iteration 0);
- optional joints ``q1..qn``, ``dq1..dqn``, ``tau1..taun``; optional external wrench
  ``fx, fy, fz, mx, my, mz``.

Every problem raises one :class:`~ilckit.errors.TrajectoryError` naming the file, the row or
column and the fix. Quaternions within 1e-3 of unit norm are renormalized (with a warning),
beyond that refused; sign flips between rows are made continuous.
"""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import numpy as np

from ilckit.errors import TrajectoryError
from ilckit.geometry import reference_twist
from ilckit.io.resample import check_span, resample_linear, resample_poses
from ilckit.references import CartesianReference
from ilckit.trial import Trial

POSE = ("x", "y", "z", "qx", "qy", "qz", "qw")
TWIST = ("vx", "vy", "vz", "wx", "wy", "wz")
WRENCH = ("fx", "fy", "fz", "mx", "my", "mz")
QUAT_TOLERANCE = 1e-3
TIME_TOLERANCE = 0.01  # sample periods may vary by 1 % of the mean
MAX_POSITION = 5.0  # [m]: larger positions look like millimetres
MAX_SPEED, MAX_RATE = 10.0, 100.0  # [m/s], [rad/s]: a faster twist is a unit or logging error


@dataclasses.dataclass
class TrialLog:
    """A parsed log: the trial and the warnings raised while reading it."""

    trial: Trial
    warnings: list[str]


def read_table(path: Path) -> tuple[list[str], np.ndarray]:
    """The header and the values of a checked CSV file (finite numbers, rows as long as the header)."""
    if not path.is_file():
        raise TrajectoryError(f"log '{path}' does not exist; give the CSV file of one trial")
    try:
        with path.open(newline="", encoding="utf-8-sig") as handle:  # utf-8-sig: a spreadsheet's BOM is dropped
            reader = csv.reader(handle)
            rows = [(reader.line_num, row) for row in reader if row and any(cell.strip() for cell in row)]
    except UnicodeDecodeError:
        raise TrajectoryError(
            f"log '{path}' is not a UTF-8 text file; give the trial as CSV (or a bag: .mcap or a rosbag2 directory)"
        ) from None
    except csv.Error as exc:
        raise TrajectoryError(f"log '{path}': not a CSV file ({exc})") from None
    if not rows:
        raise TrajectoryError(f"log '{path}' is empty; it needs a header row and at least 2 samples")
    header = [h.strip() for h in rows[0][1]]
    while header and not header[-1]:  # trailing commas
        header.pop()
    if "" in header:
        raise TrajectoryError(f"log '{path}' line {rows[0][0]}: column {header.index('') + 1} has no name")
    duplicated = sorted({h for h in header if header.count(h) > 1})
    if duplicated:
        raise TrajectoryError(f"log '{path}': column(s) {duplicated} appear twice in the header; keep one of each")
    if len(rows) < 3:
        raise TrajectoryError(f"log '{path}': only {len(rows) - 1} data row(s); a trial needs at least 2 samples")
    data = np.empty((len(rows) - 1, len(header)))
    for k, (line, row) in enumerate(rows[1:]):
        if len(row) > len(header) and not any(cell.strip() for cell in row[len(header) :]):
            row = row[: len(header)]  # trailing commas
        if len(row) != len(header):
            raise TrajectoryError(
                f"log '{path}' line {line}: {len(row)} values, the header has {len(header)}; fix the row"
            )
        for col, cell in enumerate(row):
            try:
                if "_" in cell:
                    raise ValueError(cell)  # float() would read 1_0 as 10
                data[k, col] = float(cell)
            except ValueError:
                raise TrajectoryError(
                    f"log '{path}' line {line}, column '{header[col]}': '{cell.strip()}' is not a number"
                ) from None
    bad = np.argwhere(~np.isfinite(data))
    if bad.size:
        k, col = bad[0]
        raise TrajectoryError(
            f"log '{path}' line {rows[k + 1][0]}, column '{header[col]}': {data[k, col]}; values must be finite"
        )
    return header, data


def _columns(
    path: Path, index: dict[str, int], data: np.ndarray, names: tuple[str, ...], *, required: bool
) -> np.ndarray | None:
    missing = [n for n in names if n not in index]
    if len(missing) == len(names) and not required:
        return None
    if missing:
        raise TrajectoryError(f"log '{path}': missing column(s) {missing}; see ilckit.io.csv_log for the format")
    return data[:, [index[n] for n in names]]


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
        raise TrajectoryError(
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
        raise TrajectoryError(
            f"{source}: {label} positions reach {np.abs(pose[:, :3]).max():.4g}; positions are in metres "
            "(did the log store millimetres?)"
        )
    return pose


def _open(path: Path, *, uniform: bool = True) -> tuple[list[str], dict[str, int], np.ndarray, np.ndarray, float]:
    """Header, column index, values, time column and mean sample period of a checked log."""
    header, data = read_table(path)
    index = {name: i for i, name in enumerate(header)}
    if "t" not in index:
        raise TrajectoryError(f"log '{path}': no 't' column; the first column should be the time [s]")
    return (header, index, data, *check_time(f"log '{path}'", data[:, index["t"]], uniform=uniform))


def check_time(source: str, t: np.ndarray, *, uniform: bool = True, row: str = "line {}", first_row: int = 2):  # type: ignore[no-untyped-def]
    """The time column and its mean sample period, checked increasing and (if ``uniform``) evenly sampled."""
    steps = np.diff(t)
    if np.any(steps <= 0):
        k = int(np.flatnonzero(steps <= 0)[0])
        raise TrajectoryError(
            f"{source} {row.format(k + first_row + 1)}: time {t[k + 1]} does not increase after {t[k]}; "
            "timestamps must increase"
        )
    h = float(np.mean(steps))
    if uniform and np.max(np.abs(steps - h)) > TIME_TOLERANCE * h:
        k = int(np.argmax(np.abs(steps - h)))
        raise TrajectoryError(
            f"{source} {row.format(k + first_row + 1)}: sample period {steps[k]:.6g} s against a mean of {h:.6g} s; "
            "resample the log to a uniform time base (or pass --resample)"
        )
    return t, h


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
        return check_time(label, t, row="sample {}", first_row=1)
    t, h = check_time(label, t, uniform=False, row="sample {}", first_row=1)
    if np.max(np.abs(np.diff(t) - h)) > TIME_TOLERANCE * h:
        t = t[0] + h * np.arange(int(np.floor((t[-1] - t[0]) / h + 1e-9)) + 1)
    return t, h


def on_time_base(source: str, name: str, stream: Stream, t: np.ndarray, h: float, resample: bool) -> np.ndarray:
    """A stream's values at ``t``: as logged when its samples are at ``t`` (1 % of a period), else resampled.

    Raises:
        TrajectoryError: The stream is on another time base and ``resample`` is False (with the numbers).
    """
    if len(stream.t) == len(t) and np.max(np.abs(stream.t - t)) <= TIME_TOLERANCE * h:
        return stream.values
    if not resample and len(stream.t) == len(t):
        raise TrajectoryError(
            f"{source}: {name}'s {len(t)} samples are up to {np.max(np.abs(stream.t - t)):.3g} s off the reference's "
            f"times (tolerance {TIME_TOLERANCE * h:.3g} s); pass --resample to resample it onto the reference's "
            "time base"
        )
    if not resample:
        period = float(np.mean(np.diff(stream.t))) if len(stream.t) > 1 else float("nan")
        raise TrajectoryError(
            f"{source}: {name} has {len(stream.t)} samples every {period:.6g} s over "
            f"{stream.t[-1] - stream.t[0]:.6g} s, the reference {len(t)} every {h:.6g} s over "
            f"{t[-1] - t[0]:.6g} s; pass --resample to resample it onto the reference's time base"
        )
    check_span(stream.t, t, f"{source}: {name}")
    if stream.kind == "pose":
        return resample_poses(stream.t, stream.values, t)
    return resample_linear(stream.t, stream.values, t)


def read_joint_log(path: str | Path, *, desired: np.ndarray | None = None, resample: bool = False) -> TrialLog:
    """Read a joint trial log.

    Columns: ``t``, ``qd1..qdn`` desired, ``q1..qn`` measured, optional ``r1..rn`` (command
    offset) or ``u1..un`` (feedforward) used in the trial [rad, rad/s^2].

    Args:
        path: The CSV file.
        desired: A reference's time base (N,) to put the trial on (see ``resample``).
        resample: Resample a log on another or an irregular time base (linear); otherwise refuse it.

    Raises:
        TrajectoryError: One message naming the file, the row or column, and the fix.
    """
    path = Path(path)
    header, index, data, t_log, _ = _open(path, uniform=not resample)
    source = f"log '{path}'"
    n = len([c for c in header if c.startswith("qd") and c[2:].isdigit()])
    if n == 0:
        raise TrajectoryError(f"log '{path}': no desired joint columns qd1..qdn; see ilckit.io.csv_log for the format")
    streams = {}
    for prefix, name in (("qd", "q_des"), ("q", "q"), ("r", "r"), ("u", "u_ilc")):
        values = _columns(path, index, data, tuple(f"{prefix}{i}" for i in range(1, n + 1)), required=prefix[0] == "q")
        if values is not None:
            streams[name] = Stream(t_log, values)
    t, h = time_base(source, streams, "q", desired, resample)
    arrays = {name: on_time_base(source, name, s, t, h, resample) for name, s in streams.items()}
    zeros = np.zeros((len(t), n))
    qd_des = np.gradient(arrays["q_des"], h, axis=0)
    arrays = {
        "t": t, "qd": np.gradient(arrays["q"], h, axis=0), "tau": zeros, "qd_des": qd_des,
        "qdd_des": np.gradient(qd_des, h, axis=0), "r": zeros, "u_ilc": zeros, **arrays,
    }  # fmt: skip
    warnings = [] if len(t) == len(t_log) and np.allclose(t, t_log) else [f"resampled onto {len(t)} samples"]
    metadata = {
        "source": str(path),
        "reference_kind": "joint",
        "dt": h,
        "has_r": "r" in streams,
        "has_u": "u_ilc" in streams,
    }
    return TrialLog(Trial(arrays=arrays, metadata=metadata), warnings)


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
    base = "cmd_pose" if "cmd_pose" in streams else "ref_pose" if "ref_pose" in streams else "pose"
    for name, stream in streams.items():
        bad = np.flatnonzero(~np.all(np.isfinite(stream.values), axis=1))
        if bad.size:
            raise TrajectoryError(f"{source}: {name} sample {bad[0] + 1} is NaN or infinite; values must be finite")
    if "twist" in streams:
        speed = np.abs(streams["twist"].values)
        limit = np.array([MAX_SPEED] * 3 + [MAX_RATE] * 3)
        if np.any(speed > limit):
            k, j = np.argwhere(speed > limit)[0]
            raise TrajectoryError(
                f"{source}: twist {TWIST[j]} = {streams['twist'].values[k, j]:.4g} at sample {k + 1} is beyond "
                f"{limit[j]:g} {'m/s' if j < 3 else 'rad/s'}; the twist is in m/s and rad/s"
            )
    t, h = time_base(source, streams, base, None if desired is None else desired.t, resample)
    values = {name: on_time_base(source, name, s, t, h, resample) for name, s in streams.items()}
    if any(len(s.t) != len(t) or np.max(np.abs(s.t - t)) > TIME_TOLERANCE * h for s in streams.values()):
        warnings.append(f"resampled onto the reference's time base ({len(t)} samples every {h:.6g} s)")
    ref = desired.poses if desired is not None else values["ref_pose"]
    pose = values["pose"]
    has_twist = "twist" in values
    if not has_twist:
        values["twist"] = reference_twist(pose, h)  # central differences of the measured pose
        warnings.append("no twist columns: velocities from central differences of the pose")
    n = values["q"].shape[1] if "q" in values else 0
    arrays = {
        "t": t,
        **{name: values.get(name, np.zeros((len(t), n))) for name in ("q", "qd", "tau")},
        "pose": pose,
        "twist": values["twist"],
        "ref_pose": ref,
        "cmd_pose": values.get("cmd_pose", ref.copy()),
        "cmd_wrench": np.zeros((len(t), 6)),
        "wrench_ext": values.get("wrench_ext", np.zeros((len(t), 6))),
    }
    info = {
        "source": source,
        "reference_kind": "cartesian",
        "dt": h,
        "has_wrench": "wrench_ext" in values,
        "has_cmd": "cmd_pose" in values,
        "has_twist": has_twist,
    }
    return TrialLog(Trial(arrays=arrays, metadata={**info, **(metadata or {})}), warnings)


def read_cartesian_log(
    path: str | Path, *, desired: CartesianReference | None = None, resample: bool = False
) -> TrialLog:
    """Read a Cartesian trial log (see the module docstring).

    Args:
        path: The CSV file.
        desired: The task's reference: its time base and poses are the trial's desired pose
            (the log's ``ref_*`` columns are then optional and unused).
        resample: Resample a log with another sample period or length than ``desired``, or an
            irregular one, onto the reference's time base (linear positions, slerp orientations);
            otherwise such a log is refused with the numbers.

    Raises:
        TrajectoryError: One message naming the file, the row or column, and the fix.
    """
    path = Path(path)
    header, index, data, t, _ = _open(path, uniform=not resample)
    source = f"log '{path}'"
    warnings: list[str] = []
    streams = {
        "pose": Stream(
            t, unit_quaternions(source, _columns(path, index, data, POSE, required=True), "measured", warnings), "pose"
        )
    }  # type: ignore[arg-type]
    for prefix, name, label in (("ref_", "ref_pose", "desired"), ("cmd_", "cmd_pose", "commanded")):
        raw = _columns(
            path, index, data, tuple(f"{prefix}{n}" for n in POSE), required=name == "ref_pose" and desired is None
        )
        if raw is not None and name == "ref_pose" and desired is not None:
            warnings.append("the log's ref_* columns are not used: --reference is the desired pose")
        elif raw is not None:
            streams[name] = Stream(t, unit_quaternions(source, raw, label, warnings), "pose")
    for names, name in ((TWIST, "twist"), (WRENCH, "wrench_ext")):
        raw = _columns(path, index, data, names, required=False)
        if raw is not None:
            streams[name] = Stream(t, raw)
    n = len([c for c in header if c.startswith("q") and c[1:].isdigit()])
    for prefix, name in (("q", "q"), ("dq", "qd"), ("tau", "tau")):
        raw = _columns(path, index, data, tuple(f"{prefix}{i}" for i in range(1, n + 1)), required=False) if n else None
        if raw is not None:
            streams[name] = Stream(t, raw)
    return cartesian_trial(
        source, streams, warnings, desired=desired, resample=resample, metadata={"source": str(path)}
    )


def write_cartesian_log(trial: Trial, path: str | Path) -> Path:
    """Export a Cartesian trial as a CSV log of the format above (full double precision)."""
    path = Path(path)
    columns: dict[str, np.ndarray] = {"t": trial.t}
    for prefix, name in (("", "pose"), ("ref_", "ref_pose"), ("cmd_", "cmd_pose")):
        for i, col in enumerate(POSE):
            columns[f"{prefix}{col}"] = trial[name][:, i]
    for i, col in enumerate(TWIST):
        columns[col] = trial["twist"][:, i]
    for prefix, name in (("q", "q"), ("dq", "qd"), ("tau", "tau")):
        if name in trial:
            for j in range(trial[name].shape[1]):
                columns[f"{prefix}{j + 1}"] = trial[name][:, j]
    if "wrench_ext" in trial:
        for i, col in enumerate(WRENCH):
            columns[col] = trial["wrench_ext"][:, i]
    table = np.column_stack(list(columns.values()))
    lines = [",".join(columns)] + [",".join(repr(float(v)) for v in row) for row in table]
    path.write_text("\n".join(lines) + "\n")
    return path


def write_joint_log(trial: Trial, path: str | Path) -> Path:
    """Export a joint trial as a CSV log of :func:`read_joint_log`'s format (full double precision)."""
    path = Path(path)
    n = trial["q"].shape[1]
    columns: dict[str, np.ndarray] = {"t": trial.t}
    for prefix, name in (("qd", "q_des"), ("q", "q"), ("r", "r"), ("u", "u_ilc")):
        for j in range(n):
            columns[f"{prefix}{j + 1}"] = trial[name][:, j]
    table = np.column_stack(list(columns.values()))
    lines = [",".join(columns)] + [",".join(repr(float(v)) for v in row) for row in table]
    path.write_text("\n".join(lines) + "\n")
    return path
