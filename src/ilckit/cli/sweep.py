"""``ilckit sweep``: one learning session per setting of a parameter grid, in parallel, into a resumable folder."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ilckit.cli.common import check_output_dir
from ilckit.controllers import franka_names
from ilckit.learning.laws import LAWS

EPILOG = """\
grid items (space-separated): NAME=START:STOP:COUNT (inclusive, evenly spaced) or NAME=v1,v2,...

sweepable parameters, peg-in-hole and snap-fit (IRLC):
{irlc}
  unswept ones keep the --base law's values (recommended: beta 0.5, R 2.5, R_rot 0.34,
  contact_threshold 3, leak 0.5; paper: beta 0.5, R 2.5, R_rot 0.92, no contact threshold),
  stiffness 150, damping 50, clearance 0.75.
sweepable parameters, joint-tracking (RA605, CT + DOB + plant-inversion ILC):
{joint}
  unswept ones: the paper's per-joint cut-offs (20, 13, 20, 10, 13, 13 Hz), lead 1.
every other registered scenario: its numeric options and its law's (--method: any law of its
space), from their declarations{others}

results.csv has one row per setting: the parameters, seed, iterations_to_success (index of the
first successful iteration, empty if none), final_error_mm (RMS position-error norm of the last
iteration; final_error_mrad for joint-tracking), mean_delta_force_N (mean over time of
||F - F_0|| at the first success, else at the last iteration), diverged, peak_force_N (largest
contact force over all iterations), iterations, stop_reason, seconds. Every setting runs on the
plant of --seed (or of its seed on the grid). Rerun the same command to resume after a kill:
finished settings are skipped.

example: ilckit sweep --scenario peg-in-hole --grid beta=0.25:1:4 R=1:4:4 --workers 2 --out sweeps/peg
"""


def _listing(scenario: str, only: dict[str, str] | None = None) -> str:
    from ilckit.sweep import PARAMETERS

    lines = []
    for name, p in PARAMETERS[scenario].items():
        unit = f" [{p.unit}]" if p.unit else ""
        note = (only or {}).get(name, "")
        lines.append(f"  {name + unit:<22} {p.allowed():<20} {p.meaning}{note}")
    return "\n".join(lines)


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run or resume the sweep and print where its results are."""
    from ilckit.sweep import SweepConfig, parse_grid, run_sweep
    from ilckit.sweep.backends import usable_cpus

    config = SweepConfig.for_scenario(
        args.scenario, iterations=args.iterations, seed=args.seed, base=args.base, contact_mode=args.contact_mode,
        controller=args.controller,
        method=args.method, duration=args.duration, success_rms_mrad=args.success_rms,
        divergence_factor=args.divergence_factor, stop_on_success=args.stop_on_success,
    )  # fmt: skip
    axes = parse_grid(args.grid, args.scenario, config.method)
    check_output_dir(args.out, "out")
    result = run_sweep(
        config, axes, Path(args.out), workers=args.workers, backend=args.backend, ray_address=args.ray_address,
        heatmap=args.heatmap, reduce=args.reduce, progress=not args.quiet,
    )  # fmt: skip
    total = result.ran + result.skipped + len(result.failures)
    workers = args.workers if args.backend == "ray" and args.ray_address else min(args.workers, usable_cpus())
    peak = f"; peak worker RSS {max(result.peak_rss_mib.values()):.0f} MiB" if result.peak_rss_mib else ""
    print(
        f"ran {result.ran} of {total} settings ({result.skipped} already in results.csv) with {workers} "
        f"{args.backend} worker(s) in {result.seconds:.1f} s{peak}"
    )
    done = [r for r in result.rows if r["iterations_to_success"] is not None]
    if done:
        best = min(done, key=lambda r: r["iterations_to_success"])  # type: ignore[arg-type,return-value]
        names = [a.name for a in axes]
        where = " ".join(f"{n}={best[n]:g}" for n in names)  # type: ignore[str-format]
        first = best["iterations_to_success"]
        print(f"{len(done)} of {len(result.rows)} settings succeeded; earliest: iteration {first} at {where}")
    elif result.rows:
        print(f"none of {len(result.rows)} settings succeeded")
    files = [str(result.out / "results.csv"), str(result.out / "sweep.json")]
    print(f"wrote {', '.join(files)}" + (f"; heat map: {result.heatmap}" if result.heatmap else ""))
    if result.failures:
        print(
            f"ilckit: {len(result.failures)} setting(s) failed, first: {result.failures[0]}; "
            "rerun the same command to retry them",
            file=sys.stderr,
        )
        return 1
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``sweep``."""
    from ilckit.sweep import scenario_names
    from ilckit.sweep.backends import usable_cpus

    others = [name for name in scenario_names() if name not in ("peg-in-hole", "snap-fit", "joint-tracking")]
    epilog = EPILOG.format(
        irlc=_listing("peg-in-hole", {"clearance": " (peg-in-hole only)"}),
        joint=_listing("joint-tracking"),
        others="".join(f"\n{name} (its own law):\n{_listing(name)}" for name in others) or " (none installed).",
    )
    p = sub.add_parser(
        "sweep",
        help="run a learning session for every setting of a parameter grid, in parallel (resumable)",
        epilog=epilog,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--scenario", required=True, choices=scenario_names(), help="the task every setting learns")
    p.add_argument(
        "--grid", required=True, nargs="+", action="extend", metavar="NAME=START:STOP:COUNT",
        help="grid axes: NAME=START:STOP:COUNT or NAME=v1,v2,... (see below)",
    )  # fmt: skip
    p.add_argument("--workers", type=int, default=usable_cpus(), help="settings run at once (default: the usable CPUs)")
    p.add_argument("--out", required=True, help="sweep folder: results.csv, sweep.json, heatmap.png")
    p.add_argument("--backend", choices=("process", "ray"), default="process", help="local processes or Ray")
    p.add_argument("--ray-address", help="Ray cluster to use (default: start a local instance with --workers CPUs)")
    p.add_argument("--iterations", type=int, help="trials per setting at most (default 16, 12, 5 by scenario)")
    p.add_argument("--seed", type=int, default=0, help="plant seed of every setting unless seed is on the grid")
    p.add_argument(
        "--divergence-factor", type=float, default=3.0,
        help="a session stops as diverged when its error norm grows this much over its best (default 3)",
    )  # fmt: skip
    p.add_argument("--stop-on-success", action="store_true", help="stop each session at its first success")
    p.add_argument(
        "--heatmap", default="iterations_to_success", help="column of the heat map (default iterations_to_success)"
    )
    p.add_argument("--reduce", choices=("best", "mean"), default="best", help="heat map over axes 3+: lowest or mean")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    g = p.add_argument_group("peg-in-hole, snap-fit (IRLC)")
    g.add_argument("--base", choices=("recommended", "paper"), help="law the grid varies (default recommended)")
    g.add_argument("--contact-mode", choices=("leak", "freeze"), help="above the contact threshold (default: base's)")
    g.add_argument(
        "--controller", choices=franka_names(),
        help="the controller every trial runs: a Franka profile, franka_example_controllers' example as each stack "
        "ships it, with its published K and D (default: the paper's eq. 8)",
    )  # fmt: skip
    g = p.add_argument_group("joint-tracking (RA605, computed torque + DOB + plant-inversion ILC)")
    g.add_argument(
        "--method", choices=LAWS.names(), metavar="NAME",
        help="joint-tracking: ctrl-ilc (default) or cmd-ilc; another registered scenario: any law of its space",
    )  # fmt: skip
    g.add_argument("--duration", type=float, help="trial length [s] (default 10)")
    g.add_argument("--success-rms", type=float, help="success: RMS joint-error norm at most this [mrad] (default 0.5)")
    p.set_defaults(func=cmd_sweep)
