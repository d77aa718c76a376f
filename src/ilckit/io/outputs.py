"""Writing the next reference: CSV on the trial's time base plus a JSON sidecar, atomically."""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ilckit.errors import ConfigError


def sha256(path: str | Path) -> str:
    """SHA-256 (hex) of a file's bytes, or of a directory's files (a rosbag2 bag) in name order."""
    path = Path(path)
    digest = hashlib.sha256()
    for file in sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]:
        with file.open("rb") as handle:
            for chunk in iter(lambda: handle.read(1 << 20), b""):  # noqa: B023 - used at once
                digest.update(chunk)
    return digest.hexdigest()


def continuous_quaternions(poses: np.ndarray) -> np.ndarray:
    """Poses (x, y, z, qx, qy, qz, qw) with each quaternion's sign chosen to continue the previous row's."""
    out = np.array(poses, dtype=float)
    for k in range(1, len(out)):
        if out[k, 3:] @ out[k - 1, 3:] < 0:
            out[k, 3:] *= -1.0
    return out


def strict_json(value: object, **kwargs: object) -> str:
    """JSON text with NaN and infinities as null (strict JSON has no NaN), numpy scalars as numbers."""

    def clean(v: object) -> object:
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, list | tuple):
            return [clean(x) for x in v]
        if isinstance(v, float | np.floating):
            return float(v) if np.isfinite(v) else None
        if isinstance(v, np.integer | np.bool_):
            return v.item()
        return v

    return json.dumps(clean(value), allow_nan=False, **kwargs)  # type: ignore[arg-type]


def sidecar_path(out: Path) -> Path:
    """The JSON sidecar next to ``out`` (``next.csv`` -> ``next.json``)."""
    return out.with_suffix(".json")


def write_whole(path: Path, data: str | bytes) -> None:
    """``data`` (text as UTF-8) into ``path`` whole or not at all.

    It is written beside ``path`` as ``.NAME.PID.partial`` and renamed into place, so a reader
    never sees it cut and a kill leaves ``path`` as it was; a failure leaves no partial file.

    Raises:
        OSError: It cannot be written.
    """
    partial = path.with_name(f".{path.name}.{os.getpid()}.partial")
    try:
        if isinstance(data, bytes):
            partial.write_bytes(data)
        else:
            partial.write_text(data, encoding="utf-8")
        partial.replace(path)
    finally:
        partial.unlink(missing_ok=True)


def commit_files(contents: list[tuple[Path, Callable[[Path], None]]]) -> None:
    """Write each file to a fresh temporary file beside its target, then rename them all into place.

    ``contents`` pairs a target with a function that writes a given path. A failure at any
    point removes every temporary file and leaves the targets as they were. The files get the
    permissions of a file created normally (0666 less the umask), not mkstemp's 0600.

    Raises:
        ConfigError: A target's directory cannot be created or written (the reason in the message).
    """
    umask = os.umask(0)
    os.umask(umask)
    pending: list[tuple[Path, Path]] = []
    target = contents[0][0] if contents else Path()
    try:
        for target, write in contents:
            target.parent.mkdir(parents=True, exist_ok=True)
            fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=f".tmp{target.suffix}", dir=target.parent)
            os.close(fd)
            pending.append((Path(name), target))
            write(Path(name))
            os.chmod(name, 0o666 & ~umask)
        for tmp, target in pending:
            os.replace(tmp, target)
    except OSError as exc:
        raise ConfigError(
            f"cannot write '{target}': {exc.strerror or exc}; check the path and its permissions"
        ) from None
    finally:
        for tmp, _ in pending:
            tmp.unlink(missing_ok=True)


def csv_text(t: np.ndarray, columns: dict[str, np.ndarray]) -> str:
    """``t`` and the columns as CSV text with a header row, full double precision."""
    table = np.column_stack([t, *columns.values()])
    return ",".join(["t", *columns]) + "\n" + "\n".join(",".join(repr(float(v)) for v in row) for row in table) + "\n"
