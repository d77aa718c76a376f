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

A :class:`~ilckit.session.Session` writes each iteration's page data as it goes
(:func:`write_digest`: ``report_data/iteration_NNN.json``), so a report reads those
instead of decompressing every trial (0.3 s for 16 peg-in-hole trials). A digest is used
only if it names the trial file's size and modification time as they are, and was
written by the code as it is (ilckit's version and a hash of this module and of
:mod:`ilckit.geometry`, whose pose errors it draws); otherwise the trial is read.
"""

from __future__ import annotations

import base64
import json
from pathlib import Path

import numpy as np

from ilckit.errors import ConfigError
from ilckit.spec import SPEC_FILE, RunSpec
from ilckit.trial import CMD_POSE, CMD_WRENCH, POSE, Q_DES, Q_TRUE, REF_POSE, U_ILC, WRENCH_EXT, Q, R, T, Trial

BUCKETS = 600
#: The arrays a report reads of a trial (the others are not decompressed).
FIELDS = (T, Q, Q_TRUE, POSE, REF_POSE, CMD_POSE, CMD_WRENCH, WRENCH_EXT, Q_DES, R, U_ILC)
POSE_LABELS = ("x", "y", "z", "rx", "ry", "rz")
DIGESTS = "report_data"


def _version() -> str:
    """What a digest must have been written by: ilckit's version and the code of this module and of the pose errors."""
    import hashlib

    from ilckit import __version__

    here = Path(__file__)
    code = here.read_bytes() + (here.parent.parent / "geometry.py").read_bytes()  # decimation, the pose errors
    return f"{__version__}+{hashlib.sha1(code).hexdigest()[:12]}+{BUCKETS}"


_VERSION = _version()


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


def read_rows(folder: Path) -> list[dict[str, object]]:
    """The rows of ``summary.jsonl`` (a line cut by a kill ends them; rows that are not objects too)."""
    rows = []
    for line in (folder / "summary.jsonl").read_text(encoding="utf-8", errors="replace").splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            break
        if not isinstance(row, dict):
            break
        rows.append(row)
    return rows


def read_info(folder: Path) -> dict[str, object]:
    """``run.json`` (the law's settings and conditions), or {} with ``unreadable`` where it is cut or not an object."""
    path = folder / "run.json"
    if not path.is_file():
        return {}
    try:
        info = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError):
        return {"unreadable": f"'{path}' is not valid JSON"}
    return info if isinstance(info, dict) else {"unreadable": f"'{path}' is not a JSON object"}


def read_spec(folder: Path) -> dict[str, object]:
    """``run.toml``'s settings, one row per key (a table's keys as ``law.beta``), or {} where there is none.

    A spec that cannot be read is said in the row ``unreadable``.
    """
    try:
        spec = RunSpec.load(folder / SPEC_FILE)
    except ConfigError as exc:
        return {} if not (folder / SPEC_FILE).exists() else {"unreadable": str(exc)}
    rows: dict[str, object] = {}
    for key, value in spec.to_dict().items():
        if isinstance(value, dict):
            rows.update({f"{key}.{k}": v for k, v in value.items()})
        else:
            rows[key] = value
    return rows


def trajectory_of(spec: dict[str, object]) -> str:
    """What a run followed, from its spec's rows: ``scenario peg-in-hole``, ``point-to-point, 4 s`` ('' unknown)."""
    if spec.get("scenario"):
        return f"scenario {spec['scenario']}"
    if spec.get("duration") is not None:
        return f"{spec.get('reference') or 'the default reference'}, {spec['duration']:g} s"
    return ""


def _force(trial: Trial) -> list[str] | None:
    """Fx, Fy, Fz and |F| of the external wrench [N], or None where the trial has none."""
    force = trial[WRENCH_EXT][:, :3]
    if not np.any(force):
        return None
    return _series(np.column_stack([force, np.linalg.norm(force, axis=1)]))


def correction_kind(trial: Trial) -> str:
    """What a run's law changes, from one of its later trials.

    ``pose`` or ``wrench`` for Cartesian laws (IRLC eq. 16 or 13); ``offset`` (a command offset r:
    the robot tracks q_des - r) or ``feedforward`` (u_ILC) for joint laws.
    """
    if CMD_POSE in trial:
        return "wrench" if CMD_WRENCH in trial and np.any(trial[CMD_WRENCH]) else "pose"
    if U_ILC in trial and np.any(trial[U_ILC]):
        return "feedforward"
    return "offset"


#: The correction's unit per DOF, by kind (the page's axis labels).
CORRECTION_UNITS = {"pose": ["mm"] * 3 + ["mrad"] * 3, "wrench": ["N"] * 3 + ["N m"] * 3}


def _shared_signals(trial: Trial) -> dict[str, object]:
    """One iteration's decimated signals that do not depend on what the law corrects.

    Cartesian: the error xi_R - xi (mm, mrad), desired ``ref_pose``, commanded ``cmd_pose`` (the learned
    reference), measured, the external force. Joints: the error q_des - q, desired, measured (mrad), the force.
    """
    if CMD_POSE in trial:  # Cartesian: positions in mm, rotations in mrad
        from ilckit.geometry import pose_error_series

        return {
            "error": _series(pose_error_series(trial[REF_POSE], trial[POSE]), 1000.0),
            "desired": _series(trial[REF_POSE][:, :3], 1000.0),
            "commanded": _series(trial[CMD_POSE][:, :3], 1000.0),
            "measured": _series(trial[POSE][:, :3], 1000.0),
            "force": _force(trial),
        }
    return {  # joints: mrad
        "error": _series(trial[Q_DES] - trial[Q], 1000.0),
        "desired": _series(trial[Q_DES], 1000.0),
        "measured": _series(trial[Q], 1000.0),
        "force": _force(trial),
    }


def _kind_signals(trial: Trial, kind: str) -> dict[str, object]:
    """The correction of ``kind``, decimated; for joints the commanded trace too.

    Cartesian: ``cmd_pose - ref_pose`` (mm, mrad) or the learned wrench ``cmd_wrench`` (N, N m). Joints: with a
    command offset r (command-based ILC) the robot tracks q_des - r, which is the commanded trace, and the
    correction is -r (mrad); with u_ILC (control-based ILC, added to the acceleration as -u_ILC) the correction
    is -u_ILC [rad/s^2] and there is no commanded trace.
    """
    if CMD_POSE in trial:
        if kind == "wrench":
            wrench = trial[CMD_WRENCH] if CMD_WRENCH in trial else np.zeros((len(trial.t), 6))
            return {"correction": _series(wrench)}
        from ilckit.geometry import pose_error_series

        return {"correction": _series(pose_error_series(trial[CMD_POSE], trial[REF_POSE]), 1000.0)}
    if kind == "feedforward":
        return {"commanded": None, "correction": _series(-trial[U_ILC])}
    offset = trial[R] if R in trial else np.zeros_like(trial[Q])
    return {"commanded": _series(trial[Q_DES] - offset, 1000.0), "correction": _series(-offset, 1000.0)}


def digest(trial: Trial) -> dict[str, object]:
    """What the page draws of ``trial``, for every correction kind its law may turn out to have.

    The signals the kinds share are kept once (``signals``); ``kinds`` holds, per kind, those
    that differ (the correction; for joints the commanded trace too).
    """
    cartesian = CMD_POSE in trial
    kinds = ("pose", "wrench") if cartesian else ("offset", *(("feedforward",) if U_ILC in trial else ()))
    return {
        "version": _VERSION,
        "kind": correction_kind(trial),
        "signals": _shared_signals(trial),
        "kinds": {kind: _kind_signals(trial, kind) for kind in kinds},
        "t": pack(decimate_time(trial.t)),
        "duration": float(trial.t[-1]),
        "dof": int(trial[Q].shape[1]),
        "cartesian": cartesian,
        "robot": trial.metadata.get("robot", {}).get("name"),
        "warnings": list(trial.metadata.get("warnings", [])),
    }


def _signals(record: dict[str, object], kind: str) -> dict[str, object]:
    """A digest's signals for ``kind`` (its first kind where it has not that one: a trial without u_ilc)."""
    kinds: dict[str, dict[str, object]] = record["kinds"]  # type: ignore[assignment]
    return {**record["signals"], **kinds.get(kind, next(iter(kinds.values())))}  # type: ignore[dict-item]


def _digest_path(folder: Path, i: int) -> Path:
    return folder / DIGESTS / f"iteration_{i:03d}.json"


def _stamp(path: Path) -> list[int]:
    info = path.stat()
    return [info.st_size, info.st_mtime_ns]


def write_digest(folder: Path, i: int, trial: Trial) -> None:
    """Write iteration ``i``'s page data next to its trial file (written before; whole or not at all)."""
    path = _digest_path(folder, i)
    path.parent.mkdir(exist_ok=True)
    from ilckit.io.outputs import write_whole

    write_whole(path, json.dumps({**digest(trial), "trial": _stamp(folder / f"trial_{i:03d}.npz")}))


def discard_digests(folder: Path) -> None:
    """Remove the digests of ``folder`` (a fresh run starts there); other files in ``report_data/`` stay."""
    import contextlib

    for pattern in ("iteration_*.json", ".iteration_*.json.*.partial"):
        for path in (folder / DIGESTS).glob(pattern):
            with contextlib.suppress(OSError):
                path.unlink()
    with contextlib.suppress(OSError):
        (folder / DIGESTS).rmdir()  # only if it is empty now


def _read_digest(folder: Path, i: int) -> dict[str, object] | None:
    """Iteration ``i``'s digest, or None where there is none or it does not describe its trial as it is."""
    try:
        record = json.loads(_digest_path(folder, i).read_text(encoding="utf-8"))
        if not isinstance(record, dict):
            return None
        fresh = record["trial"] == _stamp(folder / f"trial_{i:03d}.npz")
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return record if fresh and record.get("version") == _VERSION else None


def load_run(folder: Path, name: str) -> dict[str, object]:
    """A run directory as the page's data (see the module docstring)."""
    rows = read_rows(folder)
    if not rows:
        from ilckit.errors import ConfigError

        raise ConfigError(f"report: '{folder}' has no iteration in summary.jsonl; run ilckit learn into it first")
    try:
        numbers = [int(row["iteration"]) for row in rows]  # type: ignore[call-overload]
    except (KeyError, TypeError, ValueError):
        from ilckit.errors import ConfigError

        raise ConfigError(f"report: '{folder / 'summary.jsonl'}' has rows without an iteration number") from None
    digests = [_read_digest(folder, i) or digest(Trial.load(folder / f"trial_{i:03d}.npz", FIELDS)) for i in numbers]
    first = digests[0]
    cartesian = bool(first["cartesian"])
    kind = str(digests[-1]["kind"])
    iterations = [{"iteration": i, **_signals(record, kind)} for i, record in zip(numbers, digests, strict=True)]
    info = read_info(folder)
    spec = read_spec(folder)
    dof = int(first["dof"])  # type: ignore[call-overload]
    labels = list(POSE_LABELS) if cartesian else [f"q{j + 1}" for j in range(dof)]
    keep = ("iteration", "error_norm", "V", "dV", "success", "peak_contact_force_N", "position_rms_mm",
            "final_position_error_mm", "rms", "stop_reason", "reflex", "reflex_t_s", "stopped")  # fmt: skip
    return {
        "name": name,
        "folder": str(folder),
        "kind": "cartesian" if cartesian else "joint",
        "labels": labels,
        "units": {
            "error": ["mm"] * 3 + ["mrad"] * 3 if cartesian else ["mrad"] * dof,
            "pose": "mm" if cartesian else "mrad",
            "correction": CORRECTION_UNITS.get(kind) or [{"offset": "mrad"}.get(kind, "rad/s^2")] * dof,
        },
        "correction_kind": kind,
        "t": first[T],
        "duration": first["duration"],
        "rows": [{k: row.get(k) for k in keep if k in row} for row in rows],
        "settings": info.get("settings"),
        "law": info.get("law"),
        "conditions": info.get("conditions"),
        "spec": spec,
        "trajectory": trajectory_of(spec),
        "robot": first["robot"],
        "warnings": [*first["warnings"], *[str(info[k]) for k in ("unreadable",) if k in info]],  # type: ignore[misc]
        "iterations": iterations,
    }
