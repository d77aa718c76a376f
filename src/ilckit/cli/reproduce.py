"""``ilckit reproduce NAME --out DIR [--json]``: the papers' experiments in simulation."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ilckit.cli.common import check_output_dir
from ilckit.cli.report import add_report_options
from ilckit.errors import ConfigError
from ilckit.robots import with_named_plants

#: Experiments by name; those without a function are not rebuilt yet.
NAMES = ("irlc-peg-in-hole", "irlc-impedance-change", "irlc-snap-fit", "irlc-vs-ilc", "dob-ilc-table1", "isolation")


#: The robots each experiment runs (the others: the Panda).
ROBOTS = {"dob-ilc-table1": ("ra605",), "isolation": ("panda", "ra605")}


def robot_plants(items: list[str] | None) -> dict[str, str]:
    """The plant of each robot from ``--plant`` items: NAME (both robots), ROBOT=NAME|FILE, or FILE (its robot).

    Raises:
        ConfigError: An unknown robot, name or file, or a robot given twice; nothing has run yet.
    """
    from ilckit.assembly import named_plant, plant_file_robot

    plants: dict[str, str] = {}
    for item in items or []:
        robot, sep, plant = item.partition("=")
        if not sep:
            robot, plant = "", item
        if robot and robot not in with_named_plants():
            raise ConfigError(f"--plant {item}: robot '{robot}' has no named plants; write panda=... or ra605=...")
        if not robot and (plant.endswith(".json") or Path(plant).is_file()):
            robot = plant_file_robot(plant)  # a file holds one robot's plant: it applies to that robot
        for name in [robot] if robot else with_named_plants():
            if name in plants:
                raise ConfigError(f"--plant {item}: the {name}'s plant is given twice; give each robot one plant")
            named_plant(name, plant)  # refused here, before anything runs
            plants[name] = plant
    return {name: plants.get(name, "calibrated") for name in with_named_plants()}


def plant_kwargs(name: str, plants: dict[str, str]) -> dict[str, object]:
    """The plant keyword arguments of one experiment: ``plant`` (its robot's), and the RA605's for isolation."""
    robots = ROBOTS.get(name, ("panda",))
    out: dict[str, object] = {"plant": plants[robots[0]]}
    if len(robots) > 1:
        out["ra605_plant"] = plants["ra605"]
    return out


def cmd_reproduce(args: argparse.Namespace) -> int:
    """Run one experiment (or all available) and write its numbers, plots and REPORT.md."""
    from ilckit.papers.experiments import EXPERIMENTS
    from ilckit.papers.report import write_report
    from ilckit.papers.runs import ReportPrep

    check_output_dir(args.out, "out")
    names = [n for n in NAMES if n in EXPERIMENTS] if args.name == "all" else [args.name]
    for name in names:
        if name not in EXPERIMENTS:
            available = ", ".join(EXPERIMENTS)
            raise ConfigError(
                f"reproduce: '{name}' is not rebuilt in this version of ilckit yet; available: {available}"
            )
    out = Path(args.out)
    if args.iterations is not None and args.iterations < 1:
        raise ConfigError(f"--iterations {args.iterations}: run at least 1 learning iteration")
    if args.seeds < 1:
        raise ConfigError(f"--seeds {args.seeds}: run at least 1 plant seed")
    plants = robot_plants(args.plant)
    common: dict[str, object] = {"iterations": args.iterations} if args.iterations is not None else {}
    kwargs = {name: {**common, **plant_kwargs(name, plants)} for name in names}
    show = not args.quiet and not args.json
    videos = not (args.no_report or args.no_video)  # the report's clips are filmed as the runs go
    if args.seeds == 1:
        prep = ReportPrep(drawn=not args.no_report, videos=videos)
        results = {name: EXPERIMENTS[name](out / name, progress=show, report=prep, **kwargs[name]) for name in names}
    else:
        from ilckit.papers.seeds import run_over_seeds
        from ilckit.progress import Progress

        bar = Progress(len(names) * args.seeds, f"reproduce over {args.seeds} seeds", enabled=show)
        results = run_over_seeds(
            names,
            out,
            seeds=args.seeds,
            kwargs=kwargs,
            progress=lambda done, _n: bar.update(done),
            videos=videos,
            report=not args.no_report,
        )
        bar.close()
    report = write_report(out, results)
    if args.json:
        print(json.dumps(results[names[0]] if len(names) == 1 else results))
    else:
        _print_results(results)
        print(f"wrote {report}")
    if not args.no_report:  # after the results: a report that cannot be written loses none of them
        from ilckit.report import write_report as write_html

        page = write_html(out, video=not args.no_video, progress=show)
        if not args.json:
            print(f"wrote {page}")
    return 0


def _print_results(results: dict[str, dict[str, object]]) -> None:
    """Each law's first success (seed 0, and over the seeds) and the plots."""
    for name, summary in results.items():
        laws = [k for k, v in summary.items() if isinstance(v, dict) and "iterations_to_success" in v]
        for law in laws:
            first = summary[law]["iterations_to_success"]  # type: ignore[index]
            text = f"first success at iteration {first}" if first is not None else "no success"
            seeds = summary.get("seeds", {}).get(law)  # type: ignore[attr-defined]
            if seeds:
                spread = "none" if seeds["median"] is None else f"median {seeds['median']:g}, range {seeds['range']}"
                text += f" (seed 0); over {len(seeds['iterations_to_success'])} seeds: {spread}"
            print(f"{name} {law}: {text}")
            reflex = [r for r in summary[law].get("reflex") or [] if r]  # type: ignore[union-attr]
            if reflex:
                count = len(summary[law]["reflex"])  # type: ignore[index]
                print(f"  reflex: a real Panda (franka_ros's collision thresholds) would stop {len(reflex)} of "
                      f"{count} trials (seed 0), the first at {reflex[0]}")  # fmt: skip
        for plot in summary.get("plots", []):  # type: ignore[attr-defined]
            print(f"  plot: {plot}")


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``reproduce``."""
    p = sub.add_parser("reproduce", help="rebuild a paper's experiment in simulation and report it beside the paper")
    p.add_argument("name", choices=(*NAMES, "all"), help="experiment")
    p.add_argument("--out", required=True, help="output folder (numbers, plots, REPORT.md)")
    p.add_argument("--iterations", type=int, help="learning iterations (default: the experiment's)")
    p.add_argument("--seeds", type=int, default=5, help="plant seeds 0..N-1, run on every usable core (default 5)")
    p.add_argument(
        "--plant", action="append", metavar="[ROBOT=]NAME|FILE",
        help="the plants (repeatable): calibrated (default), estimate, panda=FILE, ra605=FILE, or a plant JSON "
        "file (for its own robot; the other keeps calibrated)",
    )  # fmt: skip
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_report_options(p)
    p.set_defaults(func=cmd_reproduce)
