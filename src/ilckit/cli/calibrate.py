"""``ilckit calibrate panda|ra605``: a paper's measurement of the robot, run on a plant, beside the paper's.

Panda: G_c identified under the IRLC paper's impedance, by the paper's protocol
(``--protocol initial-trial``: the peg-in-hole's first trial, before its first contact) or the
step experiment (``--protocol step``, a diagnostic). JSON ``identified``: ``{dof, wn, delta,
gain, fit_error, flagged}`` for x..rz; ``pooled``: ``{"translation": {...}, "rotation": {...}}``
with the paper's model and the tolerance (the targets); ``protocol``; and ``paper``. RA605: the
CT and CT+DOB rows of the DOB paper's Table 1 (JSON ``rows``: ``{"CT": {"rms_deg": [6],
"max_deg": [6]}, "CT+DOB": {...}}``, and ``paper``).
``--fit`` searches the plant's physical parameters within documented bounds and writes
the result as a named plant (``--out DIR``: ``plant_NAME.json`` and ``fit_log.csv``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from ilckit.cli.common import check_output_dir
from ilckit.errors import ConfigError
from ilckit.robots import with_named_plants


def _panda(args: argparse.Namespace, spec: object, bar: object) -> dict[str, object]:
    from ilckit.calibration import panda

    ident = panda.identify(spec, seed=args.seed, progress=bar.update, protocol=args.protocol)  # type: ignore[attr-defined]
    out: dict[str, object] = {
        "protocol": ident.protocol,
        "identified": ident.rows(),
        "pooled": ident.pooled_rows(),
        "paper": panda.paper_rows(),
        "within_tolerance": ident.within_tolerance(),
        "targets": "pooled" if ident.protocol == "initial-trial" else "every DOF",
        "tolerance": {"position": panda.TOLERANCE[0], "orientation": panda.TOLERANCE[1]},
        "pose_m": ident.pose.tolist(),
        "q_rad": ident.q.tolist(),
    }
    if ident.coupling is not None:
        out["coupling"] = ident.coupling.round(4).tolist()
    if ident.window is not None:
        out["window_s"] = list(ident.window)
    return out


def _ra605(args: argparse.Namespace, spec: object, bar: object) -> dict[str, object]:
    from ilckit.calibration import ra605

    rows = ra605.table_rows(spec, seed=args.seed)  # type: ignore[arg-type]
    bar.update(2)  # type: ignore[attr-defined]
    return {
        "rows": rows,
        "paper": ra605.paper_rows(),
        "ratios": ra605.ratios(rows).round(4).tolist(),
        "within_factor": ra605.within_factor(rows),
        "factor": ra605.FACTOR,
    }


def _print_panda(summary: dict[str, object]) -> None:
    print("dof           wn [rad/s] (paper)   delta (paper)   gain   fit error   flagged")
    for ours, paper in zip(summary["identified"], summary["paper"], strict=True):  # type: ignore[call-overload]
        if not ours["excited"]:
            print(f"{ours['dof']:11s}         - ({paper['wn']:.2f})          - ({paper['delta']:.2f})       -"
                  "          -    not excited")  # fmt: skip
            continue
        flag = "FLAGGED: " + ours["problem"] if ours["flagged"] else "no"
        print(
            f"{ours['dof']:11s}   {ours['wn']:7.2f} ({paper['wn']:.2f})      {ours['delta']:5.2f} "
            f"({paper['delta']:.2f})    {ours['gain']:5.2f}  {ours['fit_error']:8.3f}    {flag}"
        )
    for group, row in summary["pooled"].items():  # type: ignore[attr-defined]
        paper = row["paper"]
        if row["fit_error"] is None:
            print(f"{group:11s}         - ({paper['wn']:.2f})          - ({paper['delta']:.2f})       -          -"
                  f"    not excited (pooled)")  # fmt: skip
            continue
        flag = ("FLAGGED: " + row["problem"]) if row["flagged"] else "no"
        print(
            f"{group:11s}   {row['wn']:7.2f} ({paper['wn']:.2f})      {row['delta']:5.2f} ({paper['delta']:.2f})"
            f"    {row['gain']:5.2f}  {row['fit_error']:8.3f}    {flag} (pooled; target within {row['tolerance']:.0%})"
        )
    tol = summary["tolerance"]
    verdict = "within" if summary["within_tolerance"] else "NOT within"
    print(
        f"{verdict} tolerance on {summary['targets']} (position {tol['position']:.0%}, "  # type: ignore[index]
        f"orientation {tol['orientation']:.0%}, unflagged)"  # type: ignore[index]
    )


def _print_ra605(summary: dict[str, object]) -> None:
    print("row      metric  " + "  ".join(f"joint {j} (paper)" for j in range(1, 7)))
    for row, values in summary["rows"].items():  # type: ignore[attr-defined]
        for metric in ("rms_deg", "max_deg"):
            paper = summary["paper"][row][metric]  # type: ignore[index]
            cells = "  ".join(f"{o:6.3f} ({p:.3f})" for o, p in zip(values[metric], paper, strict=True))
            print(f"{row:8s} {metric.split('_')[0].upper():6s}  {cells}")
    verdict = "within" if summary["within_factor"] else "NOT within"
    print(f"{verdict} a factor {summary['factor']} of the paper on all 24 numbers [deg]")


def _plot(robot: str, summary: dict[str, object], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if robot == "panda":
        fig, axes = plt.subplots(1, 2, figsize=(10, 4))
        for ax, key, label in zip(axes, ("wn", "delta"), ("wn [rad/s]", "delta"), strict=True):
            dofs = [r["dof"] for r in summary["identified"]]  # type: ignore[attr-defined]
            x = np.arange(len(dofs))
            ours = [r[key] if r["excited"] else np.nan for r in summary["identified"]]  # type: ignore[attr-defined]
            ax.bar(x - 0.2, ours, 0.4, label="ilckit (none: not excited)")
            ax.bar(x + 0.2, [r[key] for r in summary["paper"]], 0.4, label="paper")  # type: ignore[attr-defined]
            ax.set_xticks(x, dofs)
            ax.set(ylabel=label, title=f"identified G_c: {key}")
            ax.legend()
    else:
        fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
        for ax, row in zip(axes, ("CT", "CT+DOB"), strict=True):
            x = np.arange(6)
            ours, paper = summary["rows"][row], summary["paper"][row]  # type: ignore[index]
            ax.bar(x - 0.3, ours["rms_deg"], 0.2, label="RMS ilckit")
            ax.bar(x - 0.1, paper["rms_deg"], 0.2, label="RMS paper")
            ax.bar(x + 0.1, ours["max_deg"], 0.2, label="MAX ilckit")
            ax.bar(x + 0.3, paper["max_deg"], 0.2, label="MAX paper")
            ax.set_xticks(x, [f"joint {j}" for j in range(1, 7)])
            ax.set(title=f"{row}: tracking error [deg]", yscale="log")
        axes[0].legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def cmd_calibrate(args: argparse.Namespace) -> int:
    """Run the measurement (and with ``--fit`` the search), print paper and simulation side by side."""
    from ilckit.assembly import named_plant
    from ilckit.progress import Progress

    if args.seed < 0:
        raise ConfigError(f"--seed {args.seed}: must be an integer >= 0")
    if args.fit and not args.out:
        raise ConfigError("--fit writes the fitted plant and its search log: give --out DIR")
    if args.out:
        check_output_dir(args.out, "out")
    if not args.name.replace("-", "").replace("_", "").isalnum():
        raise ConfigError(f"--name '{args.name}': use letters, digits, - and _ only")
    spec = named_plant(args.robot, args.plant)
    quiet = args.quiet or args.json
    out = Path(args.out) if args.out else None
    fit_info: dict[str, object] = {}
    if args.fit:
        from ilckit.calibration import panda, ra605
        from ilckit.calibration.search import compass_search

        module = panda if args.robot == "panda" else ra605
        bar = Progress(args.max_evaluations, f"calibrate {args.robot} --fit", enabled=not quiet)
        result = compass_search(
            module.objective, module.fit_parameters(), max_evaluations=args.max_evaluations,
            progress=lambda n, _best: bar.update(n),
        )  # fmt: skip
        bar.close()
        spec = module.spec_from(result.best, args.name)
        out = Path(args.out)  # --fit has --out (checked above)
        out.mkdir(parents=True, exist_ok=True)
        fit_info = {
            "fitted": result.best,
            "objective": result.objective,
            "evaluations": len(result.log),
            "plant_file": str(spec.save(out / f"plant_{args.name}.json")),
            "log": str(result.write_log(out / "fit_log.csv")),
        }
    steps = (6 if args.protocol == "step" else 1) if args.robot == "panda" else 2
    bar = Progress(steps, f"calibrate {args.robot}", enabled=not quiet)
    measure = _panda if args.robot == "panda" else _ra605
    summary = {"robot": args.robot, "plant": spec.name, "seed": args.seed, **measure(args, spec, bar), **fit_info}
    bar.close()
    summary["calibrated_on"] = spec.calibrated_on
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        summary["plot"] = str(_plot(args.robot, summary, out / f"calibrate_{args.robot}.png"))
        (out / f"calibrate_{args.robot}.json").write_text(json.dumps(summary, indent=1) + "\n")
    if args.json:
        print(json.dumps(summary))
        return 0
    where = (
        "the peg-in-hole's first trial, before its first contact"
        if args.protocol == "initial-trial" else "steps at the insertion pose"
    ) + ", K 150 / D 50 and 15 / 10" if args.robot == "panda" else "the paper's trajectory"  # fmt: skip
    print(f"{args.robot}, plant '{spec.name}', seed {args.seed}: the paper's measurement, {where}")
    (_print_panda if args.robot == "panda" else _print_ra605)(summary)
    for key in ("plant_file", "log", "plot"):
        if key in summary:
            print(f"  {key.replace('_', ' ')}: {summary[key]}")
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``calibrate``."""
    p = sub.add_parser("calibrate", help="a paper's measurement of the robot on a simulated plant, beside the paper")
    p.add_argument("robot", choices=with_named_plants(), help="a built-in robot with named plants")
    p.add_argument("--plant", default="calibrated", help="calibrated (default), estimate, or a plant JSON file")
    p.add_argument("--seed", type=int, default=0, help="plant seed (mass draws, noise)")
    p.add_argument(
        "--protocol", choices=("initial-trial", "step"), default="initial-trial",
        help="panda: the paper's identification from the task's first trial (default), or steps (a diagnostic)",
    )  # fmt: skip
    p.add_argument("--fit", action="store_true", help="search the plant's physical parameters to match the paper")
    p.add_argument("--name", default="fitted", help="name of the fitted plant (default fitted)")
    p.add_argument("--max-evaluations", type=int, default=120, help="--fit: measurements at most (default 120)")
    p.add_argument("--out", help="folder for the JSON, the plot and, with --fit, the plant file and search log")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_calibrate)
