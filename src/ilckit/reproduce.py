"""Reproductions of both papers' experiments: numbers, plots and a report paragraph each.

Each ``reproduce_*`` function runs one experiment into a folder and returns a JSON-ready
summary with the keys the command line prints (``ilckit reproduce NAME --json``).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ilckit.learning import JointILC  # noqa: E402
from ilckit.progress import Progress  # noqa: E402
from ilckit.runner import run_trial  # noqa: E402
from ilckit.scenarios.joint_tracking import JointTracking  # noqa: E402

#: The DOB paper's Table 1 [deg], joints 1-6.
PAPER_TABLE1 = {
    "CT": {
        "max_deg": [0.041, 0.090, 0.409, 0.312, 0.293, 0.391],
        "rms_deg": [0.022, 0.025, 0.174, 0.131, 0.124, 0.098],
    },
    "CT+DOB": {
        "max_deg": [0.026, 0.058, 0.123, 0.156, 0.137, 0.115],
        "rms_deg": [0.008, 0.023, 0.051, 0.063, 0.047, 0.045],
    },
    "CT+DOB+Ctrl-ILC": {
        "max_deg": [0.031, 0.039, 0.092, 0.107, 0.114, 0.111],
        "rms_deg": [0.006, 0.015, 0.030, 0.050, 0.039, 0.036],
    },
    "CT+DOB+Cmd-ILC": {
        "max_deg": [0.033, 0.040, 0.092, 0.109, 0.118, 0.123],
        "rms_deg": [0.007, 0.015, 0.032, 0.049, 0.040, 0.036],
    },
}


def _errors_deg(trial: object) -> np.ndarray:
    return np.degrees(trial["q_des"] - trial["q"])  # type: ignore[index]


def table_row(trial: object) -> dict[str, list[float]]:
    """One row of Table 1 from a trial: RMS and maximum joint error [deg] per joint."""
    error = _errors_deg(trial)
    return {"rms_deg": np.sqrt(np.mean(error**2, axis=0)).tolist(), "max_deg": np.abs(error).max(axis=0).tolist()}


def reproduce_dob_table1(
    out: Path,
    *,
    iterations: int = 5,
    duration: float | None = None,
    progress: bool = True,
    seed: int = 0,
    plant: str = "calibrated",
) -> dict[str, object]:
    """CT, CT+DOB and CT+DOB with control- and command-based ILC on the RA605 (DOB paper Table 1, Figs. 7-8)."""
    out.mkdir(parents=True, exist_ok=True)
    setup = JointTracking(seed, plant=plant) if duration is None else JointTracking(seed, duration, plant=plant)
    reference = setup.reference
    bar = Progress(2 + 2 * (iterations + 1), "dob-ilc-table1", enabled=progress)
    done = 0
    trials: dict[str, object] = {}
    for name, dob in (("CT", False), ("CT+DOB", True)):
        trials[name] = run_trial(setup.plant(), setup.controller(dob), reference, progress=False)
        done += 1
        bar.update(done)
    per_iteration: dict[str, list[list[float]]] = {}
    for key, kind, row in (("ctrl-ilc", "control", "CT+DOB+Ctrl-ILC"), ("cmd-ilc", "command", "CT+DOB+Cmd-ILC")):
        plant, controller = setup.plant(), setup.controller(True)
        law = JointILC(controller.kp, controller.kd, setup.dt, kind=kind)
        command, history = reference, []
        for _ in range(iterations + 1):
            trial = run_trial(plant, controller, command, desired=reference, progress=False)
            history.append(np.sqrt(np.mean(_errors_deg(trial) ** 2, axis=0)).tolist())
            command = law.update(trial).reference
            done += 1
            bar.update(done)
        per_iteration[key] = history
        trials[row] = trial
    bar.close()
    rows = {name: table_row(t) for name, t in trials.items()}
    summary: dict[str, object] = {
        "rows": rows,
        "rms_per_iteration_deg": per_iteration,
        "paper": PAPER_TABLE1,
        "iterations": iterations,
        "parameters": setup.parameters(),
        "plots": [str(_plot_table1(out, trials, per_iteration)), str(_plot_rms_per_iteration(out, per_iteration))],
    }
    summary["checks"] = _table1_checks(rows, per_iteration)
    (out / "dob-ilc-table1.json").write_text(json.dumps(summary, indent=1))
    return summary


def _table1_checks(
    rows: dict[str, dict[str, list[float]]], per_iteration: dict[str, list[list[float]]]
) -> dict[str, object]:
    rms = {k: np.array(v["rms_deg"]) for k, v in rows.items()}
    ordering = [
        bool(rms["CT"][j] > rms["CT+DOB"][j] > max(rms["CT+DOB+Ctrl-ILC"][j], rms["CT+DOB+Cmd-ILC"][j]))
        for j in range(6)
    ]
    converged = {}
    for key, history in per_iteration.items():
        h = np.array(history)
        # "essentially converged after the first iteration": iteration 1 within 2x of the best later iteration
        converged[key] = [bool(h[1, j] <= 2.0 * h[1:, j].min()) for j in range(h.shape[1])]
    return {"rms_ordering_per_joint": ordering, "converged_after_first_iteration": converged}


def _plot_table1(out: Path, trials: dict[str, object], per_iteration: dict[str, list[list[float]]]) -> Path:
    fig, axes = plt.subplots(3, 2, figsize=(12, 9), sharex=True)
    for j, ax in enumerate(axes.ravel()):
        for name, trial in trials.items():
            ax.plot(trial.t, _errors_deg(trial)[:, j], lw=0.8, label=name)  # type: ignore[attr-defined]
        ax.set(title=f"joint {j + 1}", ylabel="error [deg]")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle("RA605 tracking errors of the four controllers (cf. DOB paper Fig. 8)")
    fig.tight_layout()
    path = out / "dob_fig8_errors.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _plot_rms_per_iteration(out: Path, per_iteration: dict[str, list[list[float]]]) -> Path:
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for ax, (key, history) in zip(axes, per_iteration.items(), strict=True):
        h = np.array(history)
        for j in range(h.shape[1]):
            ax.plot(range(len(h)), h[:, j], "o-", label=f"joint {j + 1}")
        ax.set(title=f"{key}: RMS error per iteration (cf. DOB paper Fig. 7)", xlabel="iteration", ylabel="RMS [deg]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, ncol=2)
    fig.tight_layout()
    path = out / "dob_fig7_rms_per_iteration.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def table1_markdown(summary: dict[str, object]) -> str:
    """Our Table 1 beside the paper's, as a Markdown table."""
    rows = summary["rows"]  # type: ignore[index]
    lines = [
        "| controller | metric | " + " | ".join(f"joint {j}" for j in range(1, 7)) + " |",
        "|---|---|" + "---|" * 6,
    ]
    for name in PAPER_TABLE1:
        for metric in ("max_deg", "rms_deg"):
            ours, paper = rows[name][metric], PAPER_TABLE1[name][metric]  # type: ignore[index]
            cells = " | ".join(f"{o:.3f} ({p:.3f})" for o, p in zip(ours, paper, strict=True))
            lines.append(f"| {name} | {metric.split('_')[0].upper()} | {cells} |")
    return "\n".join(lines) + "\n\nEach cell: ilckit (paper), degrees.\n"


def _experiments() -> dict[str, Callable[..., dict[str, object]]]:
    from ilckit.reproduce_irlc import (
        reproduce_impedance_change,
        reproduce_irlc_vs_ilc,
        reproduce_peg_in_hole,
        reproduce_snap_fit,
    )
    from ilckit.reproduce_isolation import reproduce_isolation

    return {
        "irlc-peg-in-hole": reproduce_peg_in_hole,
        "irlc-impedance-change": reproduce_impedance_change,
        "irlc-snap-fit": reproduce_snap_fit,
        "irlc-vs-ilc": reproduce_irlc_vs_ilc,
        "dob-ilc-table1": reproduce_dob_table1,
        "isolation": reproduce_isolation,
    }


EXPERIMENTS: dict[str, Callable[..., dict[str, object]]] = _experiments()


def _paragraph_table1(summary: dict[str, object], isolation: dict[str, object] | None = None) -> str:
    checks = summary["checks"]  # type: ignore[index]
    ordering = checks["rms_ordering_per_joint"]  # type: ignore[index]
    converged = {k: all(v) for k, v in checks["converged_after_first_iteration"].items()}  # type: ignore[index]
    rows = summary["rows"]  # type: ignore[index]
    dob = np.array(rows["CT+DOB"]["rms_deg"])  # type: ignore[index]
    joints = lambda mask: ", ".join(str(j + 1) for j in np.flatnonzero(mask)) or "none"  # noqa: E731
    text = (
        f"RMS of CT > CT+DOB > CT+DOB+ILC (both kinds) holds on joints {joints(ordering)} of 6 (the paper: all). "
        + (
            "Both ILCs converge at their first iteration, as in the paper. "
            if all(converged.values())
            else "Not every joint of "
            + " and ".join(k for k, ok in converged.items() if not ok)
            + " converges at its first iteration (the paper: both did). "
        )
    )
    ctrl = np.array(rows["CT+DOB+Ctrl-ILC"]["rms_deg"])  # type: ignore[index]
    cmd = np.array(rows["CT+DOB+Cmd-ILC"]["rms_deg"])  # type: ignore[index]
    if np.any(ctrl >= dob) or np.any(cmd >= dob):
        worst = float(max((ctrl / dob).max(), (cmd / dob).max()))
        text += (
            f"Ctrl-ILC is not below CT+DOB on joints {joints(ctrl >= dob)}, Cmd-ILC on joints {joints(cmd >= dob)} "
            f"(up to {worst:.2f}x). Where the plant's error is mostly non-repetitive torque noise, a law that learns "
            "from the previous trial adds that trial's noise within its band to the next: at unit in-band gain, "
            "about sqrt(2) times its RMS. (Table 1's CT and CT+DOB rows, the calibration's targets, cannot tell "
            "repetitive from non-repetitive error.) "
        )
    quiet = (isolation or {}).get("table1-noise-off")
    if quiet:
        seeds = (isolation or {}).get("seeds", {}).get("table1-noise-off", {})  # type: ignore[attr-defined]
        table = seeds.get("rows_median") or quiet["rows"]  # type: ignore[index]
        q_dob = np.array(table["CT+DOB"]["rms_deg"])
        q_ilc = np.maximum(table["CT+DOB+Ctrl-ILC"]["rms_deg"], table["CT+DOB+Cmd-ILC"]["rms_deg"])
        ratio = q_ilc / q_dob
        where = "every joint" if np.all(ratio < 1) else f"joints {joints(ratio < 1)} only"
        text += (
            f"In the isolating run with the noise off (table1-noise-off), both ILCs end below CT+DOB on {where}, "
            f"at {ratio.min():.0%}-{ratio.max():.0%} of its RMS. "
        )
    return text


#: What each reproduced number is: the plants are calibrated on the feedback-only measurements, the rest is predicted.
STATUS = {
    "irlc-peg-in-hole": "predicted",
    "irlc-impedance-change": "predicted",
    "irlc-snap-fit": "predicted",
    "irlc-vs-ilc": "predicted (Q/L's G_c: the calibration experiment, calibrated on the paper's)",
    "dob-ilc-table1": "CT, CT+DOB rows: calibrated on; ILC rows and Fig. 7: predicted",
    "isolation": "experiments: one change each, explaining a miss (never a calibration)",
}


def _status_table(results: dict[str, dict[str, object]]) -> list[str]:
    lines = [
        "| experiment | plant | what the numbers are |",
        "|---|---|---|",
    ]
    for name, summary in results.items():
        plant = summary.get("parameters", {}).get("plant", "calibrated")  # type: ignore[attr-defined]
        lines.append(f"| {name} | {plant} | {STATUS.get(name, 'predicted')} |")
    return [*lines, "\nThe plants are calibrated on the papers' feedback-only measurements (`ilckit calibrate`); "
            "every learning result is a prediction, never a calibration target.\n"]  # fmt: skip


def _seeds_markdown(summary: dict[str, object]) -> list[str]:
    seeds = summary.get("seeds")
    if not seeds:
        return []
    count = len(seeds["seeds"])  # type: ignore[index]
    lines = [
        f"Over {count} plant seeds (predicted): first successful iteration per seed, its median and range, and the "
        "share of later iterations that still succeed.\n",
        "| law | first success per seed | median (range) | later iterations still succeeding | stopped |",
        "|---|---|---|---|---|",
    ]
    for law, value in seeds.items():  # type: ignore[attr-defined]
        if not isinstance(value, dict) or "median" not in value:
            continue
        firsts = ", ".join("-" if f is None else str(f) for f in value["iterations_to_success"])
        spread = "none" if value["median"] is None else f"{value['median']:g} ({value['range'][0]}-{value['range'][1]})"
        kept = ", ".join("-" if k is None else f"{k:.0%}" for k in value["kept_fraction"])
        stops = sum(str(r).startswith("diverged") for r in value["stop_reason"])
        lines.append(f"| {law} | {firsts} | {spread} | {kept} | {stops} of {count} diverged |")
    return [*lines, ""]


def write_report(out: Path, results: dict[str, dict[str, object]]) -> Path:
    """Write ``REPORT.md`` for the experiments run: tables beside the paper, plots, one paragraph each."""
    out.mkdir(parents=True, exist_ok=True)
    parts = [
        "# ilckit reproduction report\n",
        "Every number is from the simulation in this folder; the paper's value is in brackets.\n",
    ]
    from ilckit.reproduce_irlc import irlc_markdown

    titles = {
        "irlc-peg-in-hole": "IRLC paper, Sec. IV-B: peg-in-hole",
        "irlc-impedance-change": "IRLC paper, Sec. IV-B-2: changed impedance",
        "irlc-snap-fit": "IRLC paper, Sec. IV-C: snap-fit",
        "irlc-vs-ilc": "IRLC paper, Sec. IV-B-1: IRLC against Q/L ILC",
    }
    parts += _status_table(results)
    for name, title in titles.items():
        if name in results:
            parts.append(f"## {title}\n")
            parts += _seeds_markdown(results[name])
            parts.append(irlc_markdown(name, results[name], out))
    if "dob-ilc-table1" in results:
        summary = results["dob-ilc-table1"]
        parts.append("## DOB paper, Table 1: RA605 joint tracking (iteration 5 for the ILC rows)\n")
        parts.append(table1_markdown(summary))
        for plot in summary["plots"]:  # type: ignore[attr-defined]
            parts.append(f"![{Path(plot).stem}]({Path(plot).relative_to(out)})\n")
        parts.append(_paragraph_table1(summary, results.get("isolation")) + "\n")
        parts.append("<details><summary>set-up parameters</summary>\n")
        parts += [f"- `{k}`: {v}" for k, v in summary["parameters"].items()]  # type: ignore[attr-defined]
        parts.append("\n</details>\n")
    if "isolation" in results:
        from ilckit.reproduce_isolation import isolation_markdown, isolation_text

        parts.append("## Isolating experiments: why a prediction misses\n")
        parts.append(isolation_markdown(results["isolation"], results))
        parts.append(isolation_text(results["isolation"], results))
    path = out / "REPORT.md"
    path.write_text("\n".join(parts))
    return path
