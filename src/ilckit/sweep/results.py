"""``results.csv``: one fsynced line appended per finished setting, read back for resuming."""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Sequence
from pathlib import Path

from ilckit.errors import ConfigError, IlckitError
from ilckit.sweep.grid import Axis
from ilckit.sweep.settings import Setting


class ResultsFile:
    """``results.csv``: a header, then one line per finished setting, safe against a kill mid-write.

    Args:
        path: The CSV file.
        columns: Its columns; an existing file must have the same set (its order is kept).
    """

    def __init__(self, path: Path, columns: Sequence[str]) -> None:
        self.path = path
        self.columns = list(columns)

    def load(self) -> list[dict[str, str]]:
        """The finished rows (none for a missing file), each checked; drops a trailing line cut by a kill.

        Nothing is changed before every check has passed: a refused file stays as it was.
        """
        if not self.path.exists() or self.path.stat().st_size == 0:
            return []
        data = self.path.read_bytes()
        complete = data[: data.rfind(b"\n") + 1]  # an unterminated last line was cut by a kill: it reruns
        try:
            text = complete.decode()
        except UnicodeDecodeError as exc:
            line = complete[: exc.start].count(b"\n") + 1
            raise ConfigError(
                f"'{self.path}' line {line} is not text (byte {exc.object[exc.start]:#x}); repair or delete that "
                "line and rerun"
            ) from None
        lines = list(csv.reader(io.StringIO(text)))
        if not lines:
            lines = [next(csv.reader(io.StringIO(data.decode(errors="replace"))), [])]
        if set(lines[0]) != set(self.columns) or len(lines[0]) != len(self.columns):
            raise ConfigError(
                f"'{self.path}' has the columns {', '.join(lines[0])}, this sweep writes {', '.join(self.columns)}; "
                "choose a new --out"
            )
        for number, fields in enumerate(lines[1:], start=2):
            if len(fields) != len(self.columns):
                raise ConfigError(
                    f"'{self.path}' line {number} has {len(fields)} fields, not {len(self.columns)}: the file was "
                    "edited; repair or delete that line and rerun"
                )
            try:
                parse_row(dict(zip(lines[0], fields, strict=True)))
            except ValueError as exc:
                raise ConfigError(
                    f"'{self.path}' line {number}: {exc}; the file was edited: repair or delete that line and rerun"
                ) from None
        self.columns = lines[0]
        if len(complete) < len(data):
            with self.path.open("r+b") as handle:
                handle.truncate(len(complete))
        return [dict(zip(self.columns, fields, strict=True)) for fields in lines[1:]]

    def _line(self, row: dict[str, object]) -> str:
        buffer = io.StringIO()
        csv.writer(buffer, lineterminator="\n").writerow([format_value(row.get(c)) for c in self.columns])
        return buffer.getvalue()

    def append(self, row: dict[str, object]) -> None:
        """Append one row with a single write, then fsync (a new or empty file gets its header first)."""
        if not self.path.exists() or self.path.stat().st_size == 0:
            self.rewrite([])
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)
        try:
            os.write(fd, self._line(row).encode())
            os.fsync(fd)
        finally:
            os.close(fd)

    def rewrite(self, rows: Sequence[dict[str, object]]) -> None:
        """Replace the file by the header and ``rows`` (atomically: a temporary file, then rename)."""
        text = ",".join(self.columns) + "\n" + "".join(self._line(r) for r in rows)
        write_atomic(self.path, text)


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename (never a half-written file)."""
    tmp = path.with_name(f".{path.name}.tmp")
    with tmp.open("w") as handle:
        handle.write(text)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)


def format_value(value: object) -> str:
    """A CSV field: '' for None, True/False, ints as ints, floats exactly (shortest round trip)."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    return str(value).replace("\n", " ")


INTEGER_COLUMNS = ("seed", "iterations_to_success", "iterations", "lead")


def parse_row(row: dict[str, str]) -> dict[str, object]:
    """A results row with its types: ints, floats, bools, None for empty fields."""
    out: dict[str, object] = {}
    for name, text in row.items():
        if text == "":
            out[name] = None
        elif name == "diverged":
            out[name] = text == "True"
        elif name in ("stop_reason", "successes"):
            out[name] = text
        else:
            try:
                out[name] = int(text) if name in INTEGER_COLUMNS else float(text)
            except ValueError:
                raise ValueError(f"column {name}: '{text}' is not a number") from None
    return out


def row_key(row: dict[str, object], axes: Sequence[Axis]) -> tuple[object, ...]:
    """The :attr:`Setting.key` of a parsed results row, for the parameters of ``axes``."""
    names = [axis.name for axis in axes if axis.name != "seed"]
    try:
        return (*((n, row[n]) for n in names), ("seed", int(row["seed"])))  # type: ignore[call-overload]
    except (KeyError, TypeError, ValueError):
        return ("unreadable", id(row))


def failure_message(setting: Setting, error: BaseException) -> str:
    """One line for a setting whose worker raised."""
    kind = "" if isinstance(error, IlckitError) else f"{type(error).__name__}: "
    return f"{setting.label()}: {kind}{error}".splitlines()[0]
