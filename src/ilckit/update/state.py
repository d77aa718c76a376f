"""The files between two updates: the output and its sidecar, and the state a later call continues from.

An update writes NEXT (``.csv``, or ``.mcap`` / ``.bag`` for a Cartesian law) and NEXT's ``.json``
sidecar, which keeps the law's state under ``"state"``: the method, the file it wrote (the
correction the next trial runs, with its SHA-256) and, for the Q/L ILC, the identified model.
The next call reads it from ``--state`` only, never implicitly: rerunning an update must not
wind it up. Nothing is written before every check has passed, and both files are committed
together (:func:`ilckit.io.outputs.commit_files`).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ilckit.errors import ConfigError, LogError
from ilckit.io.bag.schema import FRAME_ID
from ilckit.io.formats import FORMATS, format_of
from ilckit.io.outputs import commit_files, sha256, sidecar_path, strict_json
from ilckit.trial import REF_POSE
from ilckit.update.options import UpdateOptions


def check_out(options: UpdateOptions, cartesian: bool) -> Path:
    """``options.out``, refused before any work if it is the wrong kind, an input, or exists without ``force``."""
    out = Path(options.out)
    writers = [f for f in FORMATS.entries() if f.writes_reference and f.suffix and (cartesian or f.joint_reference)]
    if out.suffix not in [f.suffix for f in writers]:
        kinds = [f"a {f.suffix} ({f.next_description})" if cartesian else f"a {f.suffix}" for f in writers]
        kinds = ", ".join(kinds[:-1]) + " or " + kinds[-1] if len(kinds) > 1 else kinds[0]
        raise ConfigError(f"--out '{out}': give {kinds} file name")
    inputs = {
        flag: Path(value).resolve()
        for flag, value in (
            ("--log", options.log), ("--previous-log", options.previous_log), ("--reference", options.reference),
            ("--state", options.state), ("--config", options.config),
        )
        if value
    }  # fmt: skip
    for target in (out, sidecar_path(out)):
        for flag, path in inputs.items():
            if target.resolve() == path or path in target.resolve().parents:
                raise ConfigError(f"--out '{out}' would overwrite {flag} '{path}'; write the next reference elsewhere")
        if target.is_dir():
            raise ConfigError(f"--out '{out}': '{target}' is a directory; give a file name")
        if target.exists() and not options.force:
            what = "exists" if target == out else f"has a sidecar '{target}' already"
            raise ConfigError(f"--out '{out}' {what}; pass --force to replace it, or choose another name")
    side = sidecar_path(out)
    if side.exists():
        try:
            owner = json.loads(side.read_text())["state"]["file"]
        except (ValueError, KeyError, TypeError, UnicodeDecodeError):
            owner = out.name
        if owner != out.name:
            raise ConfigError(f"--out '{out}': the sidecar '{side}' belongs to '{owner}'; choose another name")
    return out


def load_state(options: UpdateOptions) -> tuple[dict[str, object] | None, Path | None]:
    """The previous update's state and its path, from ``--state`` (None, None without it)."""
    if not options.state:
        return None, None
    path = Path(options.state)
    if not path.is_file():
        raise ConfigError(f"--state '{path}' does not exist; give the .json sidecar the previous update wrote")
    try:
        sidecar = json.loads(path.read_text())
        state = sidecar["state"]
        method = state["method"]
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError) as exc:
        raise ConfigError(f"--state '{path}': not an ilckit update sidecar ({exc!r} missing or invalid)") from None
    if not isinstance(state, dict) or not isinstance(state.get("file"), str):
        raise ConfigError(f"--state '{path}': its state has no 'file'; give the .json the previous update wrote")
    if method != options.method:
        raise ConfigError(f"--state '{path}' is the state of --method {method}, not {options.method}")
    return state, path


def state_reference(state: dict[str, object], path: Path, columns: tuple[str, ...], warnings: list[str]):  # type: ignore[no-untyped-def]
    """(t, values) of the file a previous update wrote: the correction this trial ran."""
    file = path.parent / str(state["file"])
    if not file.is_file():
        raise ConfigError(f"--state '{path}': its reference file '{file}' is gone; give the log's commanded columns")
    if sha256(file) != state.get("sha256"):
        warnings.append(f"'{file}' changed since ilckit wrote it: using it as it is now")
    try:
        return format_of(file).function("next_reader")(
            file, topic=str(state.get("topic")), columns=columns, context=f"--state '{path}'"
        )
    except LogError as exc:
        raise ConfigError(str(exc)) from None


def write(options: UpdateOptions, out: Path, trial, columns: dict[str, np.ndarray], sidecar: dict, *, poses=None):  # type: ignore[no-untyped-def]
    """Write NEXT in its format and its sidecar, both or neither.

    The format is :mod:`ilckit.io.formats`'s for NEXT's suffix: the CSV of ``columns``, or a bag
    of ``poses`` and the desired pose.
    """
    write_next = format_of(out).function("writer")

    def next_file(path: Path) -> None:
        write_next(
            path, trial.t, columns=columns, poses=poses, stamp0_ns=int(trial.metadata.get("stamp0_ns", 0)),
            topic=options.cmd_topic, frame_id=options.frame_id or str(trial.metadata.get("frame_id") or FRAME_ID),
            desired=trial[REF_POSE] if poses is not None else None, desired_topic=options.desired_topic,
        )  # fmt: skip
        sidecar["state"]["sha256"] = sha256(path)

    commit_files([(out, next_file), (sidecar_path(out), lambda p: p.write_text(strict_json(sidecar, indent=1) + "\n"))])
