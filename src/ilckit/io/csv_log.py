"""Cartesian trial logs as CSV, read into :class:`~ilckit.trial.Trial` records.

Columns (header row; any order; columns it does not read are named in the warnings):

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
from pathlib import Path

import numpy as np

from ilckit.errors import LogError
from ilckit.io.trial_log import (
    LOG_FIX,
    LOG_TIME_TOLERANCE,
    POSE_COLUMNS,
    TWIST_COLUMNS,
    WRENCH_COLUMNS,
    Stream,
    TrialLog,
    cartesian_trial,
    on_time_base,
    time_base,
    unit_quaternions,
)
from ilckit.references import CartesianReference, check_time
from ilckit.trial import Q_DES, QD, TAU, TWIST, U_ILC, WRENCH_EXT, Q, R, T, Trial


def read_table(path: Path) -> tuple[list[str], np.ndarray]:
    """The header and the values of a checked CSV file (finite numbers, rows as long as the header)."""
    if not path.is_file():
        raise LogError(f"log '{path}' does not exist; give the CSV file of one trial")
    try:
        with path.open(newline="", encoding="utf-8-sig") as handle:  # utf-8-sig: a spreadsheet's BOM is dropped
            reader = csv.reader(handle)
            rows = [(reader.line_num, row) for row in reader if row and any(cell.strip() for cell in row)]
    except UnicodeDecodeError:
        raise LogError(
            f"log '{path}' is not a UTF-8 text file; give the trial as CSV (or a bag: .mcap or a rosbag2 directory)"
        ) from None
    except csv.Error as exc:
        raise LogError(f"log '{path}': not a CSV file ({exc})") from None
    if not rows:
        raise LogError(f"log '{path}' is empty; it needs a header row and at least 2 samples")
    header = [h.strip() for h in rows[0][1]]
    while header and not header[-1]:  # trailing commas
        header.pop()
    if "" in header:
        raise LogError(f"log '{path}' line {rows[0][0]}: column {header.index('') + 1} has no name")
    duplicated = sorted({h for h in header if header.count(h) > 1})
    if duplicated:
        raise LogError(f"log '{path}': column(s) {duplicated} appear twice in the header; keep one of each")
    if len(rows) < 3:
        raise LogError(f"log '{path}': only {len(rows) - 1} data row(s); a trial needs at least 2 samples")
    data = np.empty((len(rows) - 1, len(header)))
    for k, (line, row) in enumerate(rows[1:]):
        if len(row) > len(header) and not any(cell.strip() for cell in row[len(header) :]):
            row = row[: len(header)]  # trailing commas
        if len(row) != len(header):
            raise LogError(f"log '{path}' line {line}: {len(row)} values, the header has {len(header)}; fix the row")
        for col, cell in enumerate(row):
            try:
                if "_" in cell:
                    raise ValueError(cell)  # float() would read 1_0 as 10
                data[k, col] = float(cell)
            except ValueError:
                raise LogError(
                    f"log '{path}' line {line}, column '{header[col]}': '{cell.strip()}' is not a number"
                ) from None
    bad = np.argwhere(~np.isfinite(data))
    if bad.size:
        k, col = bad[0]
        raise LogError(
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
        raise LogError(f"log '{path}': missing column(s) {missing}; see ilckit.io.csv_log for the format")
    return data[:, [index[n] for n in names]]


def _unused(header: list[str], used: set[str], warnings: list[str]) -> None:
    """Name the log's columns nothing reads (nothing a user gave is dropped silently)."""
    unused = [name for name in header if name not in used]
    if unused:
        warnings.append(f"columns not used: {', '.join(unused)}")


def _open(path: Path, *, uniform: bool = True) -> tuple[list[str], dict[str, int], np.ndarray, np.ndarray, float]:
    """Header, column index, values, time column and mean sample period of a checked log."""
    header, data = read_table(path)
    index = {name: i for i, name in enumerate(header)}
    if T not in index:
        raise LogError(f"log '{path}': no 't' column; the first column should be the time [s]")
    t = data[:, index[T]]
    tolerance = LOG_TIME_TOLERANCE if uniform else None  # not uniform: resampled next
    return (
        header,
        index,
        data,
        t,
        check_time(t, f"log '{path}'", tolerance=tolerance, row="line {}", first_row=2, fix=LOG_FIX),
    )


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
        raise LogError(f"log '{path}': no desired joint columns qd1..qdn; see ilckit.io.csv_log for the format")
    streams = {}
    for prefix, name in ((QD, Q_DES), (Q, Q), (R, R), ("u", "u_ilc")):
        values = _columns(path, index, data, tuple(f"{prefix}{i}" for i in range(1, n + 1)), required=prefix[0] == "q")
        if values is not None:
            streams[name] = Stream(t_log, values)
    t, h = time_base(source, streams, "q", desired, resample)
    arrays = {name: on_time_base(source, name, s, t, h, resample) for name, s in streams.items()}
    read = ("qd", "q", *(prefix for prefix, name in ((R, R), ("u", "u_ilc")) if name in streams))
    used = {"t", *(f"{prefix}{i}" for prefix in read for i in range(1, n + 1))}
    zeros = np.zeros((len(t), n))
    qd_des = np.gradient(arrays[Q_DES], h, axis=0)
    arrays = {
        "t": t, "qd": np.gradient(arrays[Q], h, axis=0), "tau": zeros, "qd_des": qd_des,
        "qdd_des": np.gradient(qd_des, h, axis=0), "r": zeros, "u_ilc": zeros, **arrays,
    }  # fmt: skip
    warnings = [] if len(t) == len(t_log) and np.allclose(t, t_log) else [f"resampled onto {len(t)} samples"]
    _unused(header, used, warnings)
    metadata = {
        "source": str(path),
        "reference_kind": "joint",
        "dt": h,
        "has_r": R in streams,
        "has_u": U_ILC in streams,
    }
    return TrialLog(Trial(arrays=arrays, metadata=metadata), warnings)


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
            t,
            unit_quaternions(source, _columns(path, index, data, POSE_COLUMNS, required=True), "measured", warnings),
            "pose",
        )
    }  # type: ignore[arg-type]
    for prefix, name, label in (("ref_", "ref_pose", "desired"), ("cmd_", "cmd_pose", "commanded")):
        raw = _columns(
            path,
            index,
            data,
            tuple(f"{prefix}{n}" for n in POSE_COLUMNS),
            required=name == "ref_pose" and desired is None,
        )
        if raw is not None and name == "ref_pose" and desired is not None:
            warnings.append("the log's ref_* columns are not used: --reference is the desired pose")
        elif raw is not None:
            streams[name] = Stream(t, unit_quaternions(source, raw, label, warnings), "pose")
    for names, name in ((TWIST_COLUMNS, "twist"), (WRENCH_COLUMNS, "wrench_ext")):
        raw = _columns(path, index, data, names, required=False)
        if raw is not None:
            streams[name] = Stream(t, raw)
    n = len([c for c in header if c.startswith("q") and c[1:].isdigit()])
    used = {
        "t",
        *POSE_COLUMNS,
        *(f"{p}{c}" for p in ("ref_", "cmd_") for c in POSE_COLUMNS),
        *TWIST_COLUMNS,
        *WRENCH_COLUMNS,
    }
    for prefix, name in ((Q, Q), ("dq", "qd"), (TAU, TAU)):
        names = tuple(f"{prefix}{i}" for i in range(1, n + 1))
        raw = _columns(path, index, data, names, required=False) if n else None
        if raw is not None:
            streams[name] = Stream(t, raw)
            used.update(names)
    _unused(header, used, warnings)
    return cartesian_trial(
        source, streams, warnings, desired=desired, resample=resample, metadata={"source": str(path)}
    )


def write_cartesian_log(trial: Trial, path: str | Path) -> Path:
    """Export a Cartesian trial as a CSV log of the format above (full double precision)."""
    path = Path(path)
    columns: dict[str, np.ndarray] = {"t": trial.t}
    for prefix, name in (("", "pose"), ("ref_", "ref_pose"), ("cmd_", "cmd_pose")):
        for i, col in enumerate(POSE_COLUMNS):
            columns[f"{prefix}{col}"] = trial[name][:, i]
    for i, col in enumerate(TWIST_COLUMNS):
        columns[col] = trial[TWIST][:, i]
    for prefix, name in ((Q, Q), ("dq", "qd"), (TAU, TAU)):
        if name in trial:
            for j in range(trial[name].shape[1]):
                columns[f"{prefix}{j + 1}"] = trial[name][:, j]
    if WRENCH_EXT in trial:
        for i, col in enumerate(WRENCH_COLUMNS):
            columns[col] = trial[WRENCH_EXT][:, i]
    table = np.column_stack(list(columns.values()))
    lines = [",".join(columns)] + [",".join(repr(float(v)) for v in row) for row in table]
    path.write_text("\n".join(lines) + "\n")
    return path


def write_joint_log(trial: Trial, path: str | Path) -> Path:
    """Export a joint trial as a CSV log of :func:`read_joint_log`'s format (full double precision)."""
    path = Path(path)
    n = trial[Q].shape[1]
    columns: dict[str, np.ndarray] = {"t": trial.t}
    for prefix, name in ((QD, Q_DES), (Q, Q), (R, R), ("u", "u_ilc")):
        for j in range(n):
            columns[f"{prefix}{j + 1}"] = trial[name][:, j]
    table = np.column_stack(list(columns.values()))
    lines = [",".join(columns)] + [",".join(repr(float(v)) for v in row) for row in table]
    path.write_text("\n".join(lines) + "\n")
    return path
