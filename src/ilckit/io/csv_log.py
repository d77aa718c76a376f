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

from ilckit.analysis.irlc import reference_twist
from ilckit.errors import TrajectoryError
from ilckit.trial import Trial

POSE = ("x", "y", "z", "qx", "qy", "qz", "qw")
TWIST = ("vx", "vy", "vz", "wx", "wy", "wz")
WRENCH = ("fx", "fy", "fz", "mx", "my", "mz")
QUAT_TOLERANCE = 1e-3
TIME_TOLERANCE = 0.01  # sample periods may vary by 1 % of the mean
MAX_POSITION = 5.0  # [m]: larger positions look like millimetres


@dataclasses.dataclass
class TrialLog:
    """A parsed log: the trial and the warnings raised while reading it."""

    trial: Trial
    warnings: list[str]


def _read_table(path: Path) -> tuple[list[str], np.ndarray]:
    if not path.is_file():
        raise TrajectoryError(f"log '{path}' does not exist; give the CSV file of one trial")
    with path.open(newline="") as handle:
        rows = [row for row in csv.reader(handle) if row and any(cell.strip() for cell in row)]
    if not rows:
        raise TrajectoryError(f"log '{path}' is empty; it needs a header row and at least 2 samples")
    header = [h.strip() for h in rows[0]]
    duplicated = sorted({h for h in header if header.count(h) > 1})
    if duplicated:
        raise TrajectoryError(f"log '{path}': column(s) {duplicated} appear twice in the header; keep one of each")
    if len(rows) < 3:
        raise TrajectoryError(f"log '{path}': only {len(rows) - 1} data row(s); a trial needs at least 2 samples")
    data = np.empty((len(rows) - 1, len(header)))
    for line, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise TrajectoryError(
                f"log '{path}' line {line}: {len(row)} values, the header has {len(header)}; fix the row"
            )
        for col, cell in enumerate(row):
            try:
                data[line - 2, col] = float(cell)
            except ValueError:
                raise TrajectoryError(
                    f"log '{path}' line {line}, column '{header[col]}': '{cell.strip()}' is not a number"
                ) from None
    bad = np.argwhere(~np.isfinite(data))
    if bad.size:
        line, col = bad[0]
        raise TrajectoryError(
            f"log '{path}' line {line + 2}, column '{header[col]}': {data[line, col]}; values must be finite"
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


def _unit_quaternions(path: Path, pose: np.ndarray, label: str, warnings: list[str]) -> np.ndarray:
    pose = pose.copy()
    norm = np.linalg.norm(pose[:, 3:], axis=1)
    worst = int(np.argmax(np.abs(norm - 1.0)))
    if abs(norm[worst] - 1.0) > QUAT_TOLERANCE:
        raise TrajectoryError(
            f"log '{path}' line {worst + 2}: the {label} quaternion has norm {norm[worst]:.6g}; give unit quaternions "
            f"(within {QUAT_TOLERANCE})"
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
            f"log '{path}': {label} positions reach {np.abs(pose[:, :3]).max():.4g}; positions are in metres "
            "(did the log store millimetres?)"
        )
    return pose


def _open(path: Path) -> tuple[list[str], dict[str, int], np.ndarray, np.ndarray, float]:
    """Header, column index, values, time column and mean sample period of a checked log."""
    header, data = _read_table(path)
    index = {name: i for i, name in enumerate(header)}
    return (header, index, data, *_time(path, index, data))


def _time(path: Path, index: dict[str, int], data: np.ndarray) -> tuple[np.ndarray, float]:
    """The time column and its mean sample period, checked increasing and uniform."""
    if "t" not in index:
        raise TrajectoryError(f"log '{path}': no 't' column; the first column should be the time [s]")
    t = data[:, index["t"]]
    steps = np.diff(t)
    if np.any(steps <= 0):
        k = int(np.flatnonzero(steps <= 0)[0])
        raise TrajectoryError(
            f"log '{path}' line {k + 3}: time {t[k + 1]} does not increase after {t[k]}; timestamps must increase"
        )
    h = float(np.mean(steps))
    if np.max(np.abs(steps - h)) > TIME_TOLERANCE * h:
        k = int(np.argmax(np.abs(steps - h)))
        raise TrajectoryError(
            f"log '{path}' line {k + 3}: sample period {steps[k]:.6g} s against a mean of {h:.6g} s; "
            "resample the log to a uniform time base (or pass --resample)"
        )
    return t, h


def read_joint_log(path: str | Path) -> TrialLog:
    """Read a joint trial log.

    Columns: ``t``, ``qd1..qdn`` desired, ``q1..qn`` measured, optional ``r1..rn`` (command
    offset) or ``u1..un`` (feedforward) used in the trial [rad, rad/s^2].

    Raises:
        TrajectoryError: One message naming the file, the row or column, and the fix.
    """
    path = Path(path)
    header, index, data, t, h = _open(path)
    n = len([c for c in header if c.startswith("qd") and c[2:].isdigit()])
    if n == 0:
        raise TrajectoryError(f"log '{path}': no desired joint columns qd1..qdn; see ilckit.io.csv_log for the format")
    desired = _columns(path, index, data, tuple(f"qd{i}" for i in range(1, n + 1)), required=True)
    measured = _columns(path, index, data, tuple(f"q{i}" for i in range(1, n + 1)), required=True)
    offset = _columns(path, index, data, tuple(f"r{i}" for i in range(1, n + 1)), required=False)
    feedforward = _columns(path, index, data, tuple(f"u{i}" for i in range(1, n + 1)), required=False)
    zeros = np.zeros((len(t), n))
    qd_des = np.gradient(desired, h, axis=0)  # type: ignore[arg-type]
    arrays = {
        "t": t, "q": measured, "qd": np.gradient(measured, h, axis=0), "tau": zeros, "q_des": desired,  # type: ignore[arg-type]
        "qd_des": qd_des, "qdd_des": np.gradient(qd_des, h, axis=0),
        "r": zeros if offset is None else offset, "u_ilc": zeros if feedforward is None else feedforward,
    }  # fmt: skip
    return TrialLog(Trial(arrays=arrays, metadata={"source": str(path), "reference_kind": "joint", "dt": h}), [])


def read_cartesian_log(path: str | Path) -> TrialLog:
    """Read a Cartesian trial log (see the module docstring).

    Raises:
        TrajectoryError: One message naming the file, the row or column, and the fix.
    """
    path = Path(path)
    header, index, data, t, h = _open(path)
    warnings: list[str] = []
    pose = _unit_quaternions(path, _columns(path, index, data, POSE, required=True), "measured", warnings)  # type: ignore[arg-type]
    ref = _unit_quaternions(
        path, _columns(path, index, data, tuple(f"ref_{n}" for n in POSE), required=True), "desired", warnings
    )  # type: ignore[arg-type]
    cmd_raw = _columns(path, index, data, tuple(f"cmd_{n}" for n in POSE), required=False)
    cmd = ref.copy() if cmd_raw is None else _unit_quaternions(path, cmd_raw, "commanded", warnings)
    twist = _columns(path, index, data, TWIST, required=False)
    if twist is None:
        twist = reference_twist(pose, h)  # central differences of the measured pose
        warnings.append("no twist columns: velocities from central differences of the pose")
    wrench = _columns(path, index, data, WRENCH, required=False)
    n = len([c for c in header if c.startswith("q") and c[1:].isdigit()])
    joints = {}
    for prefix, name in (("q", "q"), ("dq", "qd"), ("tau", "tau")):
        cols = tuple(f"{prefix}{i}" for i in range(1, n + 1))
        values = _columns(path, index, data, cols, required=False) if n else None
        joints[name] = np.zeros((len(t), n)) if values is None else values
    arrays = {
        "t": t,
        **joints,
        "pose": pose,
        "twist": twist,
        "ref_pose": ref,
        "cmd_pose": cmd,
        "cmd_wrench": np.zeros((len(t), 6)),
        "wrench_ext": np.zeros((len(t), 6)) if wrench is None else wrench,
    }
    metadata = {"source": str(path), "reference_kind": "cartesian", "dt": h, "has_wrench": wrench is not None}
    return TrialLog(Trial(arrays=arrays, metadata=metadata), warnings)


def write_cartesian_log(trial: Trial, path: str | Path) -> Path:
    """Export a Cartesian trial as a CSV log of the format above (full double precision)."""
    path = Path(path)
    columns: dict[str, np.ndarray] = {"t": trial.t}
    for prefix, name in (("", "pose"), ("ref_", "ref_pose"), ("cmd_", "cmd_pose")):
        for i, col in enumerate(POSE):
            columns[f"{prefix}{col}"] = trial[name][:, i]
    for i, col in enumerate(TWIST):
        columns[col] = trial["twist"][:, i]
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
