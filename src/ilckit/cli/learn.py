"""``ilckit learn``: a learning session from the command line, with a run directory and plots."""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from ilckit.cli.common import (
    add_setup_arguments,
    check_output_dir,
    floats,
    spec_from_args,
)
from ilckit.cli.report import add_report_options
from ilckit.errors import ConfigError
from ilckit.learning.laws import LAWS
from ilckit.registry import Option, by_flag, flag_help
from ilckit.scenarios.registry import SCENARIOS
from ilckit.spec import SPEC_FILE, RunSpec

#: What --spec leaves to the command line: where the run goes, how it shows, and its stop rules.
SPEC_KEEPS = {"spec", "out", "resume", "quiet", "no_report", "no_video"}
#: The stop rules: --spec and --resume take them from the command line (they end a run, they do not change a trial).
STOP_RULES = {"iterations": "iterations", "tolerance": "tolerance", "divergence_factor": "divergence_factor",
              "stop_step": "stop_step"}  # fmt: skip


def given(args: argparse.Namespace) -> set[str]:
    """The destinations of the flags typed on the command line (a unique prefix counts as its flag)."""
    dests: dict[str, str] = args.flag_dests
    out = set()
    for token in args.argv:
        if not token.startswith("--"):
            continue
        flag = token.split("=", 1)[0]
        matches = [d for f, d in dests.items() if f == flag] or [d for f, d in dests.items() if f.startswith(flag)]
        if len(set(matches)) == 1:
            out.add(matches[0])
    return out


def stop_rules(args: argparse.Namespace) -> dict[str, object]:
    """The stop rules the command line gives (for --spec and --resume: the flags typed only)."""
    typed = given(args)
    values = {
        "iterations": args.iterations, "tolerance": args.tolerance, "divergence_factor": args.divergence_factor,
        "stop_step": None if args.stop_step is None else tuple(floats(args.stop_step, "stop-step")),
    }  # fmt: skip
    return {k: v for k, v in values.items() if k in typed}


def law_flags() -> dict[str, list[tuple[str, Option]]]:
    """Every law option by its flag: flag -> [(law, option), ...] (one flag serves the laws that share it)."""
    return by_flag(LAWS.entries())


def _dest(flag: str) -> str:
    return flag[2:].replace("-", "_")


def law_options(args: argparse.Namespace, method: str) -> dict[str, object]:
    """The law flags given, by option name, for ``method``; a flag of another law is refused, not dropped."""
    out: dict[str, object] = {}
    for flag, owners in law_flags().items():
        text = getattr(args, _dest(flag), None)
        if text is None:
            continue
        option = next((o for name, o in owners if name == LAWS.canonical(method)), None)
        if option is None:
            laws = ", ".join(name for name, _ in owners)
            raise ConfigError(f"{flag} applies to --method {laws}, not to --method {method}")
        out[option.name] = option.parse(text)
    return out


def spec_of(args: argparse.Namespace) -> RunSpec:
    """The run's spec: ``--spec``'s file as written (its stop rules changed by those typed), else the flags."""
    if args.iterations is not None and args.iterations < 1:
        raise ConfigError(f"--iterations {args.iterations}: run at least 1 trial")
    if args.spec is not None:
        changed = sorted(given(args) - SPEC_KEEPS - set(STOP_RULES))
        if changed:
            flags = ", ".join("--" + k.replace("_", "-") for k in changed)
            raise ConfigError(
                f"--spec reruns its run as written; {flags} would change it: edit the run.toml instead (only the stop "
                "rules --iterations, --tolerance, --divergence-factor, --stop-step can be given with it)"
            )
        return RunSpec.load(args.spec).replace(**stop_rules(args))
    method = args.method
    if method is None:
        if args.scenario is None:
            raise ConfigError("give --method NAME (a learning law), --scenario NAME or --spec run.toml")
        method = SCENARIOS[args.scenario].method
    return spec_from_args(
        args, method=method, law=law_options(args, method), iterations=args.iterations, tolerance=args.tolerance,
        divergence_factor=args.divergence_factor,
        stop_step=None if args.stop_step is None else tuple(floats(args.stop_step, "stop-step")),
    )  # fmt: skip


def same_run(a: RunSpec, b: RunSpec) -> bool:
    """Whether two specs run the same trials (their stop rules aside): what --resume continues."""
    drop = {**dict.fromkeys(STOP_RULES), "stop_on_success": None}
    return {k: v for k, v in a.to_dict().items() if k not in drop} == {
        k: v for k, v in b.to_dict().items() if k not in drop
    }


def cmd_learn(args: argparse.Namespace) -> int:
    """Run a learning session and write the run directory."""
    from ilckit.assembly import build
    from ilckit.plotting import plot_learning
    from ilckit.progress import Progress
    from ilckit.report.observers import report_observers
    from ilckit.session import Session

    check_output_dir(args.out, "out")
    out = Path(args.out)
    if (out / "summary.jsonl").exists() and not args.resume:
        raise ConfigError(f"--out '{out}' already holds a run; add --resume to continue it or choose a new folder")
    run = build(spec_of(args))
    if run.law is None:
        raise ConfigError(f"--spec '{args.spec}' names no method: add method = NAME (ilckit learn --help lists them)")
    if args.resume and (out / SPEC_FILE).exists() and not same_run(RunSpec.load(out), run.spec):
        raise ConfigError(f"--resume: '{out / SPEC_FILE}' is another run's; rerun it with --spec {out / SPEC_FILE}")
    for warning in run.warnings:  # what the set-up assumed, as simulate says
        print(f"warning: {warning}", file=sys.stderr)
    method = run.spec.method
    bar = Progress(run.rules.max_iterations, f"learn {method}", enabled=not args.quiet)
    unit = "mm" if run.space == "cartesian" else "mrad"

    def report(row: dict[str, object]) -> None:
        error = 1000 * float(row["error_norm"])  # type: ignore[arg-type]
        bar.label = f"learn {method}: iteration {row['iteration']}, RMS error {error:.2f} {unit}"
        bar.update(int(row["iteration"]) + 1)  # type: ignore[call-overload]

    out.mkdir(parents=True, exist_ok=True)
    (out / SPEC_FILE).write_text(run.spec.to_toml())
    session = Session(
        run.plant, run.controller, run.law, run.desired, rules=run.rules, out_dir=out, q0=run.q0,  # type: ignore[arg-type]
        on_iteration=report, stop_at_reflex=run.spec.stop_at_reflex,
        observers=report_observers(videos=not (args.no_report or args.no_video), digests=not args.no_report),
    )  # fmt: skip
    result = session.run(resume=args.resume)
    bar.close()
    figure = plot_learning(out)
    print(f"trajectory: {run.trajectory}")
    print(f"stopped: {result.stop_reason}; best iteration {result.best_iteration}")
    line = reflex_line(result.rows, run.controller, run.robot)
    if line:
        print(line)
    print(f"wrote {out / 'summary.jsonl'}, {out / SPEC_FILE} and {len(result.rows)} trials; plots: {figure}")
    if not args.no_report:
        from ilckit.report import write_report

        print(f"report: {write_report(out, video=not args.no_video, progress=not args.quiet)}")
    return 0


def reflex_line(rows: list[dict[str, object]], controller: object, robot: object) -> str:
    """Where a real robot's collision reflex would have stopped the run's trials, in one line ('' without one)."""
    from ilckit.analysis.reflex import collision_thresholds

    thresholds = collision_thresholds(controller, robot)
    hit = [r for r in rows if r.get("reflex")]
    if thresholds is None or not hit:
        return ""
    where = f"the collision reflex ({thresholds.source} thresholds)"
    iterations = ", ".join(str(r["iteration"]) for r in hit)
    if hit[-1].get("stopped"):
        return f"reflex: {where} stopped trial {hit[-1]['iteration']} at {hit[-1]['reflex']} (--stop-at-reflex)"
    return f"reflex: {where} would have stopped iterations {iterations} of {len(rows)}; first: {hit[0]['reflex']}"


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``learn``: the set-up flags, the stop rules, and every registered law's options."""
    p = sub.add_parser("learn", help="run a learning session (trial, update, trial, ...) into a run directory")
    add_setup_arguments(p)
    laws = "; ".join(f"{e.name}: {e.description}" for e in LAWS.entries())
    p.add_argument("--method", choices=LAWS.names(), metavar="NAME", help=f"learning law ({laws})".replace("%", "%%"))
    p.add_argument("--spec", metavar="RUN.TOML", help="rerun the run a run.toml (or its folder) specifies")
    p.add_argument("--iterations", type=int, help="trials to run at most (default 6; a scenario's own)")
    p.add_argument("--out", required=True, help="run directory (trial_NNN.npz, summary.jsonl, run.toml, learning.png)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out")
    add_report_options(p)
    p.add_argument("--tolerance", type=float, help="stop when the RMS error norm falls below this [m or rad]")
    p.add_argument("--divergence-factor", type=float, default=3.0, help="stop if the error norm grows this much")
    p.add_argument("--stop-step", help="stop if a reference step exceeds this per DOF [m, rad]")
    g = p.add_argument_group("learning laws (each flag names the laws it applies to)")
    for flag, owners in law_flags().items():
        if flag in p._option_string_actions:  # a plug-in law's option named like a set-up flag: run.toml sets it
            names = ", ".join(name for name, _ in owners)
            warnings.warn(
                f"law {names}: option flag {flag} is taken by learn's own; set it in run.toml's [law]", stacklevel=2
            )
            continue
        option = owners[0][1]
        same = all(o.choices == option.choices for _, o in owners)
        g.add_argument(flag, dest=_dest(flag), choices=option.choices if same else None, help=flag_help(owners))
    p.set_defaults(func=cmd_learn, flag_dests={f: a.dest for f, a in p._option_string_actions.items()})
