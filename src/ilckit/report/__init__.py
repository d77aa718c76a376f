"""``ilckit report``: one self-contained, interactive HTML file of a learning run, a reproduction or a sweep.

:func:`write_report` finds what ``folder`` holds:

- a learning run (``summary.jsonl``, ``trial_NNN.npz``; ``ilckit learn``);
- a reproduction (``REPORT.md`` with one run directory per law; ``ilckit reproduce``):
  REPORT.md's tables, the paper's numbers next to ilckit's, then each law's run (the
  ``seeds`` folders are summarised in those tables, not drawn);
- a sweep (``sweep.json``, ``results.csv``; ``ilckit sweep``): the heat map, each cell
  linked to its settings' rows.

Each run gets an iteration control over its time plots (pose error per DOF, desired /
commanded / measured pose, external force, the correction the law applied), V and Delta
V, success per iteration, the law's settings and IRLC's conditions with beta_max, and
videos of iteration 0, the first success and the last: those the run filmed as it went
(:mod:`ilckit.report.clips`) as they are, the others rendered now (:mod:`ilckit.report.video`).
"""

from __future__ import annotations

import base64
import hashlib
import html
import json
import os
import re
import time
from pathlib import Path

from ilckit.errors import ConfigError
from ilckit.trial import POSE, Q_TRUE, Q, T

__all__ = ["find_runs", "write_report"]

#: How long a report waits at most for the clips its runs are still filming [s] (three 6 s clips take 1 s).
WAIT = 120.0


def find_runs(folder: Path) -> tuple[str, list[Path]]:
    """What ``folder`` is (``run``, ``reproduction`` or ``sweep``) and its run directories.

    Raises:
        ConfigError: It is none of them.
    """
    if not folder.is_dir():
        raise ConfigError(f"report: '{folder}' is not a folder; give the --out folder of learn, reproduce or sweep")
    if (folder / "sweep.json").is_file():
        return "sweep", []
    if (folder / "summary.jsonl").is_file():
        return "run", [folder]
    runs = sorted(p.parent for p in folder.rglob("summary.jsonl") if "seeds" not in p.relative_to(folder).parts)
    if (folder / "REPORT.md").is_file() or runs:
        return "reproduction", runs
    raise ConfigError(
        f"report: '{folder}' holds no learning run (summary.jsonl), reproduction (REPORT.md) or sweep (sweep.json); "
        "give the --out folder of ilckit learn, reproduce or sweep"
    )


def _text(path: Path) -> str:
    return path.read_text(encoding="utf-8", errors="replace")


def _replay(folder: Path, i: int) -> dict[str, object]:
    """What :class:`~ilckit.report.video.Videos` needs to film iteration ``i`` of the run in ``folder``."""
    from ilckit.trial import Trial

    trial = Trial.load(folder / f"trial_{i:03d}.npz", (Q_TRUE, POSE))
    return {"xml": _text(folder / "plant.xml"), "q": trial[Q_TRUE], "t": trial[T], "tcp": trial[POSE][:, :3]}


def _markdown(path: Path) -> str:
    """REPORT.md as HTML, its PNG images inlined as data URIs (after rendering: a long URI slows the parser)."""
    from markdown_it import MarkdownIt

    page = MarkdownIt("commonmark", {"html": True}).enable("table").render(path.read_text())  # ilckit's own file

    def inline(match: re.Match[str]) -> str:
        image = path.parent / html.unescape(match.group(1))
        if not image.is_file() or image.suffix.lower() != ".png":
            return match.group(0)
        return f'src="data:image/png;base64,{base64.b64encode(image.read_bytes()).decode("ascii")}"'

    return re.sub(r'src="([^"]+)"', inline, page)


def _sweep(folder: Path) -> tuple[dict[str, object], str, str]:
    """The heat map's data, the settings table (HTML) and a title."""
    import math

    from ilckit.sweep.grid import Axis
    from ilckit.sweep.heatmap import heatmap_table
    from ilckit.sweep.results import ResultsFile, parse_row

    try:
        meta = json.loads((folder / "sweep.json").read_text(encoding="utf-8"))
        axes = [Axis(a["name"], tuple(a["values"])) for a in meta["grid"]]
        columns, heatmap = list(meta["columns"]), dict(meta["heatmap"])
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError) as exc:
        record = folder / "sweep.json"
        raise ConfigError(f"report: '{record}' is not a sweep's record ({exc}); rerun the sweep") from None
    # rows of an earlier grid in the same folder (a resumed sweep keeps them) are not on this heat map
    rows = [
        row for row in (parse_row(r) for r in ResultsFile(folder / "results.csv", columns).load())
        if all(row.get(a.name) in a.values for a in axes)
    ]  # fmt: skip
    if not rows:
        raise ConfigError(f"report: sweep '{folder}' has no finished setting in results.csv yet")
    metric, reduce = heatmap["metric"], heatmap.get("reduce", "best")
    values, texts = heatmap_table(rows, axes, metric, reduce)
    x_axis, y_axis = axes[0], axes[1] if len(axes) > 1 else Axis("", ("",))
    cells: dict[str, list[int]] = {}  # "ix|iy" (the heat map's column and row) -> the rows of that cell
    for k, row in enumerate(rows):
        ix = x_axis.values.index(row[x_axis.name])  # type: ignore[arg-type]
        iy = y_axis.values.index(row[y_axis.name]) if y_axis.name else 0  # type: ignore[arg-type]
        cells.setdefault(f"{ix}|{iy}", []).append(k)
    head = "<tr><th>#</th>" + "".join(f"<th>{html.escape(c)}</th>" for c in columns) + "</tr>"
    body = "".join(
        f"<tr id='row-{k}'><td>{k}</td>"
        + "".join(f"<td>{html.escape(str(row.get(c)))}</td>" for c in columns)
        + "</tr>"
        for k, row in enumerate(rows)
    )
    table = f"<h2>every setting</h2><table id='sweep-table'>{head}{body}</table>"
    sweep = {
        "x": list(x_axis.values), "y": list(y_axis.values), "x_name": x_axis.name, "y_name": y_axis.name or " ",
        "z": [[None if not math.isfinite(v) else v for v in line] for line in values], "text": texts,
        "cells": cells, "title": f"{meta['scenario']}: {metric} ({reduce} over the other axes)",
        "lower_is_better": True,
    }  # fmt: skip
    return sweep, table, f"sweep of {meta['scenario']} ({meta.get('status', '')})"


class _Films:
    """The clips of each run (iteration 0, the first success, the last), as data URIs.

    Clips filmed during the run (``clips/``, :mod:`ilckit.report.clips`) are used as they are;
    the others render now, in the background (:class:`~ilckit.report.video.Videos`), while the
    caller loads the data. A clip shared by two runs (the same trial of the same plant: both laws'
    iteration 0) is rendered once.
    """

    def __init__(self, dirs: list[Path], notes: list[str]) -> None:
        from ilckit.report.clips import chosen, clip_path, drawable, gl_failure, requested
        from ilckit.report.data import read_rows
        from ilckit.report.video import Videos

        self.dirs, self.notes = dirs, notes
        self.wanted: list[dict[int, str]] = []  # per run: iteration -> caption
        missing = [str(d) for d in dirs if not (d / "plant.xml").is_file()]
        if missing:
            notes.append(f"no plant.xml in {', '.join(missing)} (runs before this version): no video of those")
        shapeless = [str(d) for d in dirs if (d / "plant.xml").is_file() and not drawable(_text(d / "plant.xml"))]
        if shapeless:
            notes.append(f"no video of {', '.join(shapeless)}: its plant has no shapes to draw (the URDF has none)")
        for run_dir in dirs:
            filmable = (run_dir / "plant.xml").is_file() and str(run_dir) not in shapeless
            self.wanted.append(chosen(read_rows(run_dir)) if filmable else {})
        self.jobs: list[dict[str, object]] = []
        self.rendering: dict[tuple[int, int], int] = {}  # (run, iteration) -> job
        seen: dict[str, int] = {}
        for k, run_dir in enumerate(dirs):
            asked, failed = requested(run_dir), gl_failure(run_dir)
            for i in self.wanted[k]:
                if clip_path(run_dir, i).is_file() or i in asked or failed:
                    continue  # filmed, or filming, during the run; or its renderer found no OpenGL context
                job = _replay(run_dir, i)
                key = hashlib.sha1(job[Q].tobytes() + str(job["xml"]).encode()).hexdigest()  # type: ignore[union-attr]
                if key not in seen:
                    seen[key] = len(self.jobs)
                    self.jobs.append(job)
                self.rendering[(k, i)] = seen[key]
        self.pending = Videos(self.jobs, workers=max(1, min(2, (os.cpu_count() or 1) - 1))) if self.jobs else None

    def result(self) -> list[list[dict[str, str]]]:
        """Per run: ``{"src": data URI, "caption"}`` of each clip there is; why the others are not, in the notes."""
        from ilckit.report.clips import collect

        uris: dict[tuple[int, int], str | None] = {}
        late: list[tuple[int, int]] = []  # requested during the run but not filmed there (it was interrupted)
        run_notes = []
        deadline = time.monotonic() + WAIT  # for every run's clips together
        for k, run_dir in enumerate(self.dirs):
            asked = [i for i in self.wanted[k] if (k, i) not in self.rendering]
            ready, missing, note = collect(run_dir, asked, deadline=deadline)
            if note:
                run_notes.append(note)
            uris.update({(k, i): _uri(path.read_bytes()) for i, path in ready.items()})
            uris.update({(k, i): None for i in asked if i not in ready})
            late += [(k, i) for i in missing]
        job_uris, note = self.pending.result() if self.pending is not None else ([], "")
        if late:  # rendered now, after the wait (rare: a run killed while filming, or another MUJOCO_GL)
            from ilckit.report.video import Videos

            late_uris, late_note = Videos([_replay(self.dirs[k], i) for k, i in late]).result()
            uris.update(dict(zip(late, late_uris, strict=True)))
            note = note or late_note
        uris.update({key: job_uris[job] for key, job in self.rendering.items()})
        for line in dict.fromkeys([*run_notes, note]):
            if line:
                self.notes.append(line)
        return [
            [{"src": uris[(k, i)], "caption": c} for i, c in wanted.items() if uris.get((k, i))]  # type: ignore[misc]
            for k, wanted in enumerate(self.wanted)
        ]


def _uri(webm: bytes) -> str:
    return "data:video/webm;base64," + base64.b64encode(webm).decode("ascii")


def write_report(
    folder: str | Path, out: str | Path | None = None, *, video: bool = True, progress: bool | None = None
) -> Path:
    """Write the report of ``folder`` (see the module docstring) to ``out`` (default ``folder/report.html``).

    The file is written to a temporary name and renamed, so an existing report is never
    left half-written.

    Raises:
        ConfigError: ``folder`` holds nothing to report, or ``out`` cannot be written.
    """
    from ilckit.progress import Progress
    from ilckit.report.data import load_run
    from ilckit.report.page import render_page

    folder = Path(folder)
    kind, dirs = find_runs(folder)
    target = Path(out) if out is not None else folder / "report.html"
    bar = Progress(len(dirs) + 2, f"report {folder.name}", enabled=progress is not False)
    notes: list[str] = []
    runs = []
    if not video:
        notes.append("videos not rendered (--no-video)")
    films = _Films(dirs, notes) if video and dirs else None  # the missing clips render while the data load
    for k, run_dir in enumerate(dirs):
        name = str(run_dir.relative_to(folder)) if run_dir != folder else folder.name
        runs.append(load_run(run_dir, name))
        bar.update(k + 1)
    videos = films.result() if films is not None else [[] for _ in runs]
    bar.update(len(dirs) + 1)
    markdown_html, sweep, table = "", None, ""
    title = f"ilckit report: {folder.name}"
    if kind == "reproduction" and (folder / "REPORT.md").is_file():
        markdown_html = _markdown(folder / "REPORT.md")
    if kind == "sweep":
        sweep, table, title = _sweep(folder)
    from ilckit import __version__

    subtitle = f"{folder.resolve()}; written {time.strftime('%Y-%m-%d %H:%M')} by ilckit {__version__}"
    text = render_page(
        title, subtitle, runs, videos, notes, markdown_html=markdown_html, sweep=sweep, sweep_table=table
    )
    from ilckit.io.outputs import write_whole

    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        write_whole(target, text)
    except OSError as exc:
        raise ConfigError(f"report: cannot write '{target}' ({exc.strerror}); choose another --out") from exc
    bar.update(len(dirs) + 2)
    bar.close()
    return target
