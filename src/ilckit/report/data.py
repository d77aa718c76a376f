"""What a report shows of a run directory, decimated and packed for the page.

A run directory (``ilckit learn``, or one law of ``ilckit reproduce``) holds
``summary.jsonl``, ``trial_NNN.npz`` and, since this version, ``run.json`` and
``plant.xml``. :func:`load_run` reads it into the plain, JSON-ready dict the page's
script draws from.

Decimation keeps what the eye can see: each signal is cut into :data:`BUCKETS` equal
time buckets and each bucket keeps its minimum and its maximum, in the order they
occur, so a 1 ms contact spike survives while 6001 samples become 1092 (546 buckets of 11). The two
points sit at the bucket's start and middle: a time error of at most one bucket
(11 ms for a 6 s trial), invisible at the page's zoom levels. Arrays travel as
base64 float32.
"""

from __future__ import annotations

import base64
import json
import math
from pathlib import Path

import numpy as np

from ilckit.trial import Trial

BUCKETS = 600
#: The arrays a report reads of a trial (the others are not decompressed).
FIELDS = ("t", "q", "q_true", "pose", "ref_pose", "cmd_pose", "wrench_ext", "q_des", "cmd_q", "u_ilc")
POSITION_LABELS = ("x", "y", "z")
POSE_LABELS = ("x", "y", "z", "rx", "ry", "rz")


def pack(values: np.ndarray) -> str:
    """Base64 of ``values`` as little-endian float32 (the page decodes it into a Float32Array)."""
    return base64.b64encode(np.ascontiguousarray(values, dtype="<f4").tobytes()).decode("ascii")


def _buckets(n: int, buckets: int) -> tuple[int, int]:
    """Bucket count and size (samples) for ``n`` samples: equal buckets, the last padded with its final value."""
    size = max(2, -(-n // max(1, buckets)))  # at least two samples: a min and a max
    return -(-n // size), size


def decimate_time(t: np.ndarray, buckets: int = BUCKETS) -> np.ndarray:
    """The shared x of :func:`decimate`: each bucket's start time and middle time, (2 * count,)."""
    count, size = _buckets(len(t), buckets)
    start = np.arange(count) * size
    mid = np.minimum(start + size // 2, len(t) - 1)
    return np.column_stack([t[np.minimum(start, len(t) - 1)], t[mid]]).ravel()


def decimate(y: np.ndarray, buckets: int = BUCKETS) -> np.ndarray:
    """Min and max of each bucket of ``y`` (N,), in their order of occurrence, (2 * count,)."""
    count, size = _buckets(len(y), buckets)
    padded = np.concatenate([y, np.full(count * size - len(y), y[-1])]).reshape(count, size)
    lo, hi = padded.argmin(axis=1), padded.argmax(axis=1)
    rows = np.arange(count)
    first = np.where(lo <= hi, padded[rows, lo], padded[rows, hi])
    second = np.where(lo <= hi, padded[rows, hi], padded[rows, lo])
    return np.column_stack([first, second]).ravel()


def _series(array: np.ndarray, scale: float = 1.0) -> list[str]:
    return [pack(decimate(scale * array[:, j])) for j in range(array.shape[1])]


def _clean(value: object) -> object:
    """JSON for a browser: NaN and infinities become null (JSON.parse refuses them)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    return value


def read_rows(folder: Path) -> list[dict[str, object]]:
    """The rows of ``summary.jsonl`` (a line cut by a kill ends them)."""
    rows = []
    for line in (folder / "summary.jsonl").read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            break
    return rows


def _force(trial: Trial) -> list[str] | None:
    """Fx, Fy, Fz and |F| of the external wrench [N], or None where the trial has none."""
    force = trial["wrench_ext"][:, :3]
    if not np.any(force):
        return None
    return _series(np.column_stack([force, np.linalg.norm(force, axis=1)]))


def iteration_signals(trial: Trial) -> dict[str, object]:
    """One iteration's decimated signals: error, desired / commanded / measured, force, correction."""
    if "cmd_pose" in trial:  # Cartesian: positions in mm, rotations in mrad
        from ilckit.geometry import pose_error_series

        error = pose_error_series(trial["ref_pose"], trial["pose"])
        scale = np.array([1000.0] * 3 + [1000.0] * 3)
        correction = pose_error_series(trial["cmd_pose"], trial["ref_pose"])
        return {
            "error": _series(error * scale),
            "desired": _series(trial["ref_pose"][:, :3], 1000.0),
            "commanded": _series(trial["cmd_pose"][:, :3], 1000.0),
            "measured": _series(trial["pose"][:, :3], 1000.0),
            "force": _series(
                np.column_stack([trial["wrench_ext"][:, :3], np.linalg.norm(trial["wrench_ext"][:, :3], axis=1)])
            ),  # fmt: skip
            "correction": _series(correction * scale),
        }
    scale = 1000.0  # joints: mrad
    if "u_ilc" in trial and np.any(trial["u_ilc"]):
        correction, unit = trial["u_ilc"], "N m"
    elif "cmd_q" in trial:
        correction, unit = (trial["cmd_q"] - trial["q_des"]) * scale, "mrad"
    else:
        correction, unit = np.zeros_like(trial["q"]), ""
    return {
        "error": _series(trial["q_des"] - trial["q"], scale),
        "desired": _series(trial["q_des"], scale),
        "commanded": _series(trial["cmd_q"], scale) if "cmd_q" in trial else None,
        "measured": _series(trial["q"], scale),
        "force": _series(
            np.column_stack([trial["wrench_ext"][:, :3], np.linalg.norm(trial["wrench_ext"][:, :3], axis=1)])
        )  # fmt: skip
        if np.any(trial["wrench_ext"])
        else None,
        "correction": _series(correction),
        "correction_unit": unit,
    }


def load_run(folder: Path, name: str) -> dict[str, object]:
    """A run directory as the page's data (see the module docstring)."""
    rows = read_rows(folder)
    if not rows:
        from ilckit.errors import ConfigError

        raise ConfigError(f"report: '{folder}' has no iteration in summary.jsonl; run ilckit learn into it first")
    first = Trial.load(folder / f"trial_{int(rows[0]['iteration']):03d}.npz", FIELDS)  # type: ignore[call-overload]
    cartesian = "cmd_pose" in first
    iterations = []
    for row in rows:
        path = folder / f"trial_{int(row['iteration']):03d}.npz"  # type: ignore[call-overload]
        trial = first if row is rows[0] else Trial.load(path, FIELDS)
        iterations.append({"iteration": row["iteration"], **iteration_signals(trial)})
    info = json.loads((folder / "run.json").read_text()) if (folder / "run.json").is_file() else {}
    dof = first["q"].shape[1]
    labels = list(POSE_LABELS) if cartesian else [f"q{j + 1}" for j in range(dof)]
    keep = ("iteration", "error_norm", "V", "dV", "success", "peak_contact_force_N", "position_rms_mm",
            "final_position_error_mm", "rms", "stop_reason")  # fmt: skip
    return _clean(
        {
            "name": name,
            "folder": str(folder),
            "kind": "cartesian" if cartesian else "joint",
            "labels": labels,
            "units": {
                "error": ["mm"] * 3 + ["mrad"] * 3 if cartesian else ["mrad"] * dof,
                "pose": "mm" if cartesian else "mrad",
            },  # fmt: skip
            "t": pack(decimate_time(first["t"])),
            "duration": float(first["t"][-1]),
            "rows": [{k: row.get(k) for k in keep if k in row} for row in rows],
            "settings": info.get("settings"),
            "law": info.get("law"),
            "conditions": info.get("conditions"),
            "robot": first.metadata.get("robot", {}).get("name"),
            "warnings": first.metadata.get("warnings", []),
            "iterations": iterations,
        }
    )  # type: ignore[return-value]
