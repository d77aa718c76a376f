"""The DOB paper's Table 1 and Figs. 7-8 on the simulated RA605: CT, CT+DOB and both ILCs, and their report section."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ilckit.analysis.metrics import joint_errors_deg
from ilckit.learning.laws import build_law, gains_of
from ilckit.papers import plots
from ilckit.papers.runs import DRAWN, ReportPrep
from ilckit.progress import Progress
from ilckit.runner import run_trial
from ilckit.scenarios.joint_tracking import JointTracking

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


def table_row(trial: object) -> dict[str, list[float]]:
    """One row of Table 1 from a trial: RMS and maximum joint error [deg] per joint."""
    error = joint_errors_deg(trial)
    return {"rms_deg": np.sqrt(np.mean(error**2, axis=0)).tolist(), "max_deg": np.abs(error).max(axis=0).tolist()}


def reproduce_dob_table1(
    out: Path,
    *,
    iterations: int = 5,
    duration: float | None = None,
    progress: bool = True,
    seed: int = 0,
    plant: str = "calibrated",
    figures: bool = True,
    report: ReportPrep = DRAWN,
) -> dict[str, object]:
    """CT, CT+DOB and CT+DOB with control- and command-based ILC on the RA605 (DOB paper Table 1, Figs. 7-8).

    ``figures=False`` skips the plots (a run whose numbers only feed another report). ``report``: as every
    reproduction takes it; Table 1's rows are plain trials, no learning run a report draws, so nothing is prepared.
    """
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
    for key, row in (("ctrl-ilc", "CT+DOB+Ctrl-ILC"), ("cmd-ilc", "CT+DOB+Cmd-ILC")):
        plant, controller = setup.plant(), setup.controller(True)
        law = build_law(key, {}, gains_of(controller))
        command, history = reference, []
        for _ in range(iterations + 1):
            trial = run_trial(plant, controller, command, desired=reference, progress=False)
            history.append(np.sqrt(np.mean(joint_errors_deg(trial) ** 2, axis=0)).tolist())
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
        "plots": [
            str(plots.plot_table1(out, trials, per_iteration)),
            str(plots.plot_rms_per_iteration(out, per_iteration)),
        ]
        if figures
        else [],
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
