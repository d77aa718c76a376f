"""Parameter sweeps: one learning session per setting of a grid, run in parallel processes or on Ray.

Modules: :mod:`~ilckit.sweep.grid` (parameters and grids), :mod:`~ilckit.sweep.settings` (one
setting's session), :mod:`~ilckit.sweep.results` (``results.csv``), :mod:`~ilckit.sweep.backends`
(processes, Ray), :mod:`~ilckit.sweep.heatmap`; :func:`run_sweep` ties them together.

A *grid* is a list of axes, each a sweepable parameter of the scenario with its values
(:func:`parse_grid`); a *setting* is one combination of values plus the plant's seed. Every
setting runs its own :class:`~ilckit.session.Session` in a worker (the scenario's MuJoCo and
Pinocchio objects are built there) and yields one row of ``results.csv``.

Seeds: a setting's plant seed is the grid's ``seed`` value if ``seed`` is an axis, else the
sweep's ``seed`` for every setting. Every setting thus runs on the same mismatched plant with
the same noise stream (common random numbers: the differences between cells come from the
parameters only), and a row depends on its setting alone, never on the worker or the order,
so the process and Ray backends give identical rows.

Results file: the header is written once; each finished setting is appended as one line with
one ``os.write`` and an fsync, so a kill can cut at most the line being written, which the
next run drops (:class:`ResultsFile`). Rerunning the same command resumes: settings already
in the file are skipped (identified by their parameter values and seed; the scenario and the
fixed options are in ``sweep.json`` and must match). The grid may change between runs (a
refined or extended grid over the same parameters): only the new settings run, and rows of
earlier grids stay in the file. When the sweep finishes, the file is rewritten (atomically)
in grid order.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from collections.abc import Sequence
from pathlib import Path

from ilckit.errors import ConfigError
from ilckit.sweep.backends import ray_connection, run_processes, run_ray, start_daemon, usable_cpus
from ilckit.sweep.grid import PARAMETERS, Axis, option_flag, parameters, parse_grid, scenario_names
from ilckit.sweep.heatmap import heatmap_table, import_plotting, plot_heatmap
from ilckit.sweep.results import ResultsFile, failure_message, format_value, parse_row, row_key, write_atomic
from ilckit.sweep.settings import Outcome, Setting, SweepConfig, run_setting, settings_of

__all__ = [
    "PARAMETERS", "Axis", "ResultsFile", "Setting", "SweepConfig", "SweepResult", "format_value", "scenario_names",
    "heatmap_table", "parse_grid", "parse_row", "run_setting", "run_sweep", "settings_of",
]  # fmt: skip


@dataclasses.dataclass
class SweepResult:
    """What :func:`run_sweep` did.

    Attributes:
        rows: The parsed rows of the grid's settings, in grid order (fewer if some failed).
        ran: Settings run now.
        skipped: Settings found finished in ``results.csv``.
        failures: One line per setting whose worker raised (their rows are missing; rerun to retry).
        peak_rss_mib: Peak resident memory per worker process [MiB], by process id.
        seconds: Wall time of the settings run now [s].
        out: The sweep folder (``results.csv``, ``sweep.json``, the heat map).
        heatmap: The heat map's path (None if no row yet).
    """

    rows: list[dict[str, object]]
    ran: int
    skipped: int
    failures: list[str]
    peak_rss_mib: dict[int, float]
    seconds: float
    out: Path
    heatmap: Path | None


def _check_resumable(out: Path, config: SweepConfig, axes: Sequence[Axis]) -> None:
    """Refuse a folder holding a different sweep (scenario, fixed options or parameters)."""
    import json

    meta, csv_path = out / "sweep.json", out / "results.csv"
    if not meta.exists():
        if csv_path.exists() and csv_path.stat().st_size > 0:
            raise ConfigError(f"--out '{out}' holds a results.csv without sweep.json; choose a new --out")
        return
    try:
        previous = json.loads(meta.read_text())
        scenario, identity, names = previous["scenario"], previous["config"], {g["name"] for g in previous["grid"]}
    except (ValueError, KeyError, TypeError):
        raise ConfigError(f"'{meta}' is not a sweep description ilckit can read; choose a new --out") from None
    if scenario != config.scenario:
        raise ConfigError(
            f"--out '{out}' holds a sweep of scenario {scenario}, not {config.scenario}; choose a new --out"
        )
    current = config.identity()
    for name in [*current, *(k for k in identity if k not in current and k != "seed")]:  # either side's options
        value = current.get(name)
        if identity.get(name) != value:
            raise ConfigError(
                f"{option_flag(name)} {'(not given)' if value is None else value}: the sweep in '{out}' used "
                f"{identity.get(name)}; "
                "rerun with the same options to resume it, or choose a new --out"
            )
    wanted = {a.name for a in axes} - {"seed"}
    if names - {"seed"} != wanted:
        raise ConfigError(
            f"--grid sweeps {', '.join(sorted(wanted))}; the sweep in '{out}' swept "
            f"{', '.join(sorted(names - {'seed'}))}: a resumed grid must sweep the same parameters; choose a new --out"
        )


def run_sweep(
    config: SweepConfig, axes: Sequence[Axis], out: str | Path, *, workers: int = 1, backend: str = "process",
    ray_address: str | None = None, heatmap: str = "iterations_to_success", reduce: str = "best",
    progress: bool = False,
) -> SweepResult:  # fmt: skip
    """Run (or resume) a sweep into ``out``: ``results.csv``, ``sweep.json`` and ``heatmap.png``.

    See the module docstring for the seeds, the results file and resuming.

    Raises:
        ConfigError: Bad options, a folder holding another sweep or in use, Ray missing.
    """
    import importlib.util

    if workers < 1:
        raise ConfigError(f"--workers {workers}: use at least 1")
    if backend not in ("process", "ray"):
        raise ConfigError(f"--backend {backend}: choose process or ray")
    if ray_address is not None and backend != "ray":
        raise ConfigError("--ray-address applies to --backend ray")
    if backend == "ray" and importlib.util.find_spec("ray") is None:
        raise ConfigError("--backend ray needs Ray, which is not installed: pip install ilckit[ray]")
    metrics = ["iterations_to_success", config.error_column, "peak_force_N", "mean_delta_force_N"]
    if config.space == "joint":
        metrics = metrics[:2]
    if heatmap not in metrics:
        raise ConfigError(f"--heatmap {heatmap}: choose one of {', '.join(metrics)} for {config.scenario}")
    if reduce not in ("best", "mean"):
        raise ConfigError(f"--reduce {reduce}: choose best or mean")
    for axis in axes:
        if axis.name not in parameters(config.scenario, config.method):
            raise ConfigError(f"--grid: scenario {config.scenario} has no parameter '{axis.name}'")
    out = Path(out)
    try:
        return _run(config, axes, out, workers, backend, ray_address, progress, heatmap, reduce)
    except OSError as exc:  # the folder cannot be made or written (permissions, a full disk)
        where = exc.filename or out
        raise ConfigError(
            f"--out '{out}': cannot write '{where}' ({exc.strerror or exc}); choose a writable folder"
        ) from None


def _run(config, axes, out, workers, backend, ray_address, progress, heatmap, reduce) -> SweepResult:  # type: ignore[no-untyped-def]
    """:func:`run_sweep` after its checks."""
    import fcntl
    import json

    from ilckit.progress import Progress

    out.mkdir(parents=True, exist_ok=True)
    with contextlib.ExitStack() as stack:
        lock = stack.enter_context((out / ".sweep.lock").open("w"))
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ConfigError(
                f"--out '{out}' is in use by another running sweep; wait for it or choose a new folder"
            ) from None
        _check_resumable(out, config, axes)
        columns = [a.name for a in axes if a.name != "seed"] + ["seed"] + config.result_columns()
        results = ResultsFile(out / "results.csv", columns)
        rows = [parse_row(r) for r in results.load()]
        settings = settings_of(axes, config.seed)
        done: dict[tuple[object, ...], int] = {}
        for line, row in enumerate(rows, start=2):
            key = row_key(row, axes)
            if key in done:
                raise ConfigError(
                    f"'{results.path}' lines {done[key]} and {line} are the same setting; delete one and rerun"
                )
            done[key] = line
        todo = [s for s in settings if s.key not in done]
        if backend == "ray" and todo:  # connect (or start) before writing anything
            stack.enter_context(ray_connection(workers, ray_address))
        units = {name: p.unit for name, p in parameters(config.scenario, config.method).items()}
        meta: dict[str, object] = {
            "format": 1, "scenario": config.scenario, "config": config.identity(), "seed": config.seed,
            "grid": [{"name": a.name, "unit": units[a.name], "values": list(a.values)}
                     for a in axes],
            "columns": results.columns, "settings": [dict(s.key) for s in settings], "status": "running",
            "backend": backend, "workers": workers if backend == "ray" and ray_address else min(workers, usable_cpus()),
            "heatmap": {"path": "heatmap.png", "metric": heatmap, "reduce": reduce},
        }  # fmt: skip
        write_atomic(out / "sweep.json", json.dumps(meta, indent=1) + "\n")
        failures: list[str] = []
        peaks: dict[int, float] = {}
        cpu_seconds = 0.0
        start = time.perf_counter()
        if todo:
            # the heat map's imports (about 0.6 s) while the workers start, not after the last one
            start_daemon(import_plotting)  # blocks Ctrl-C: the sweep's own thread must get it
            bar = Progress(len(todo), f"sweep {config.scenario}: {len(todo)} settings", enabled=progress)
            bar.update(0)  # show the bar before the first setting finishes
            if backend == "ray":
                runner = run_ray(config, todo, workers, ray_address)
            else:
                runner = run_processes(config, todo, workers)
            stack.enter_context(contextlib.closing(runner))  # a failure below stops the workers too
            stack.callback(bar.close)
            for count, (setting, outcome) in enumerate(runner, start=1):
                if isinstance(outcome, Outcome):
                    results.append(outcome.row)
                    rows.append(parse_row({c: format_value(outcome.row.get(c)) for c in results.columns}))
                    peaks[outcome.pid] = max(peaks.get(outcome.pid, 0.0), outcome.peak_rss_mib)
                    cpu_seconds += outcome.cpu_seconds
                    first = outcome.row["iterations_to_success"]
                    result = "no success" if first is None else f"success at {first}"
                    bar.label = f"sweep {config.scenario}: {count}/{len(todo)} done, last {result}"
                else:
                    failures.append(failure_message(setting, outcome))  # type: ignore[arg-type]
                bar.update(count)
        seconds = time.perf_counter() - start
        order = {s.key: i for i, s in enumerate(settings)}
        keyed = [(order.get(row_key(r, axes), len(order)), i, r) for i, r in enumerate(rows)]
        rows = [r for _, _, r in sorted(keyed, key=lambda item: item[:2])]
        results.rewrite(rows)
        current = [r for r in rows if row_key(r, axes) in order]
        path = None
        if current:
            path = plot_heatmap(
                current,
                axes,
                out / "heatmap.png",
                scenario=config.scenario,
                units=units,
                metric=heatmap,
                reduce=reduce,
                iterations=config.iterations,
            )
        meta.update(
            status="complete" if len(current) == len(settings) else "incomplete", failures=failures,
            worker_peak_rss_MiB=sorted(round(v, 1) for v in peaks.values()), seconds=round(seconds, 3),
            worker_cpu_seconds=round(cpu_seconds, 3),
        )  # fmt: skip
        write_atomic(out / "sweep.json", json.dumps(meta, indent=1) + "\n")
    return SweepResult(
        current, len(todo) - len(failures), len(settings) - len(todo), failures, peaks, seconds, out, path
    )
