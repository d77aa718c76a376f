"""The IRLC paper's experiments (peg-in-hole, changed impedance, snap-fit, IRLC vs Q/L ILC) and their reports."""

from __future__ import annotations

from pathlib import Path

from ilckit.assembly import build
from ilckit.franka import FRANKA_ROS_COLLISION
from ilckit.geometry import DOFS
from ilckit.learning.irlc import PAPER_SETTINGS, RECOMMENDED_SETTINGS
from ilckit.learning.laws import build_law
from ilckit.papers import plots, render
from ilckit.papers.runs import DRAWN, ReportPrep, learning_spec, run_learning

#: The paper's figures for the report.
PAPER_FIGURES = {
    "irlc-peg-in-hole": {"iterations_to_success": 2},
    "irlc-impedance-change": {"further_iterations": 3},
    "irlc-snap-fit": {"iterations_to_success": 8},
    "irlc-vs-ilc": {
        "irlc_iterations_to_success": 2, "ilc_iterations_to_success": 14, "irlc_mean_force_change_N": 4.4,
        "ilc_mean_force_change_N": 21.2, "identified_position": (3.78, 0.64), "identified_orientation": (2.58, 1.44),
    },
}  # fmt: skip


def reproduce_peg_in_hole(
    out: Path, *, iterations: int = 16, progress: bool = True, seed: int = 0, plant: str = "calibrated",
    report: ReportPrep = DRAWN,
) -> dict[str, object]:  # fmt: skip
    """IRLC on the peg-in-hole: the paper's law and the recommended settings (IRLC paper Sec. IV-B)."""
    from ilckit.scenarios.peg import HOLE_XY, TOP_Z

    options = {"figure": "peg_fig3_positions.png", "lookat": (HOLE_XY[0], HOLE_XY[1], TOP_Z)}
    return _two_laws("peg-in-hole", plant, out, iterations=iterations, progress=progress, seed=seed, report=report,
                     **options)  # fmt: skip


def reproduce_snap_fit(
    out: Path, *, iterations: int = 12, progress: bool = True, seed: int = 0, plant: str = "calibrated",
    report: ReportPrep = DRAWN,
) -> dict[str, object]:  # fmt: skip
    """IRLC on the snap-fit of a switch: the paper's law and the recommended settings (IRLC paper Sec. IV-C)."""
    from ilckit.scenarios.snap_fit import FIXTURE_XY, TOP_Z

    options = {"figure": "snap_fig10_positions.png", "lookat": (FIXTURE_XY[0], FIXTURE_XY[1], TOP_Z)}
    return _two_laws("snap-fit", plant, out, iterations=iterations, progress=progress, seed=seed, report=report,
                     **options)  # fmt: skip


def _two_laws(
    scenario: str,
    plant: str,
    out: Path,
    *,
    iterations: int,
    progress: bool,
    seed: int,
    figure: str,
    lookat: tuple[float, float, float],
    report: ReportPrep,
) -> dict[str, object]:
    out.mkdir(parents=True, exist_ok=True)
    runs = []
    for key, settings in (("paper_law", PAPER_SETTINGS), ("recommended", RECOMMENDED_SETTINGS)):
        run = build(learning_spec(scenario, plant=plant, seed=seed, iterations=iterations, law=settings))
        runs.append(run_learning(run, out / key, label=key, progress=progress, report=report))
    summary: dict[str, object] = {run.name: run.summary() for run in runs}
    fresh = build(learning_spec(scenario, plant=plant, seed=seed, iterations=iterations)).scenario
    summary["parameters"] = fresh.parameters  # type: ignore[union-attr]
    summary["plots"] = [
        str(plots.plot_insertion(runs, out / figure, zoom=(3.0, 6.0))),
        str(plots.plot_indices(runs, out / figure.replace("positions", "V_dV_force"))),
    ]
    still = render.render_stills(fresh, runs, out / figure.replace("positions", "still"), lookat)
    if still.endswith(".png"):
        summary["plots"].append(still)  # type: ignore[attr-defined]
    else:
        summary["render_note"] = still
    return summary


def reproduce_impedance_change(
    out: Path, *, iterations: int = 8, progress: bool = True, seed: int = 0, plant: str = "calibrated",
    report: ReportPrep = DRAWN,
) -> dict[str, object]:  # fmt: skip
    """Changed impedance (Sec. IV-B-2): each law's last peg-in-hole reference, K 150 -> 200 N/m, D 50 -> 70."""
    out.mkdir(parents=True, exist_ok=True)
    runs = []
    stiffness, damping = (200.0, 200.0, 200.0, 15.0, 15.0, 15.0), (70.0, 70.0, 70.0, 10.0, 10.0, 10.0)
    for key, settings in (("paper_law", PAPER_SETTINGS), ("recommended", RECOMMENDED_SETTINGS)):
        before = max(iterations, 16)  # long enough for both laws to succeed before the change
        base = build(learning_spec("peg-in-hole", plant=plant, seed=seed, iterations=before, law=settings))
        learned = run_learning(base, out / f"{key}_before", label=f"{key} (K 150)", progress=progress, report=report)
        last = learned.trial(len(learned.rows) - 1)
        start = build(learning_spec("peg-in-hole", plant=plant, seed=seed, iterations=1, law=settings)).law
        reference = start.update(last).reference  # type: ignore[union-attr]
        changed = learning_spec(
            "peg-in-hole", plant=plant, seed=seed, iterations=iterations, law=settings,
            gains={"stiffness": list(stiffness), "damping": list(damping)},
        )  # fmt: skip
        note = f"trial 0 commanded the reference learned in ../{key}_before (not in this spec)"
        runs.append(
            run_learning(
                build(changed), out / key, label=key, progress=progress, start=reference, report=report, note=note
            )  # fmt: skip
        )
    summary: dict[str, object] = {run.name: run.summary() for run in runs}
    summary["parameters"] = {
        "stiffness": stiffness,
        "damping": damping,
        "start": "each law's reference after its peg-in-hole run",
        "plant": base.scenario.parameters["plant"],  # type: ignore[union-attr]
    }
    summary["plots"] = [str(plots.plot_insertion(runs, out / "impedance_fig8_positions.png", zoom=(3.5, 6.0)))]
    return summary


def reproduce_irlc_vs_ilc(
    out: Path, *, iterations: int = 16, progress: bool = True, seed: int = 0, plant: str = "calibrated",
    report: ReportPrep = DRAWN,
) -> dict[str, object]:  # fmt: skip
    """IRLC against the Q/L ILC on the peg-in-hole (Sec. IV-B-1): iterations to success and ||Delta F||.

    The paper identified the Q/L law's G_c from its iteration 0. On the simulated task that trial
    does not move the rotations and its fits are flagged, so the Q/L law's model is identified
    per DOF by the calibration experiment (:mod:`ilckit.calibration.panda`) on the same plant and
    seed; a DOF whose fit is still flagged takes the paper's G_c, named in the summary.
    """
    from ilckit.analysis.identify import fit_row
    from ilckit.calibration.panda import identify
    from ilckit.sim.plants import get_plant

    out.mkdir(parents=True, exist_ok=True)
    spec = get_plant("panda", plant)  # the plant itself, not its name: a file's plant may share a built-in's name
    irlc_run = build(learning_spec("peg-in-hole", plant=plant, seed=seed, iterations=iterations, law=PAPER_SETTINGS))
    irlc = run_learning(irlc_run, out / "irlc", label="irlc", progress=progress, report=report)
    # the step protocol until the scenarios' unknowns are fixed by the paper's observations (issue 24, items 3-6)
    ilc_law = build_law("ilc", {"model": "identified+paper"}, fits=identify(spec, seed=seed, protocol="step").fits)
    ilc_run = build(learning_spec("peg-in-hole", plant=plant, seed=seed, iterations=iterations, method="ilc",
                                  law={"model": "identified+paper"}))  # fmt: skip
    note = "the Q/L law's G_c came from the calibration experiment on this plant and seed (not in this spec)"
    ilc = run_learning(ilc_run, out / "ilc", label="ilc", progress=progress, report=report, law=ilc_law, note=note)
    summary: dict[str, object] = {}
    for run in (irlc, ilc):
        final = run.iterations_to_success if run.iterations_to_success is not None else len(run.rows) - 1
        summary[run.name] = {
            "iterations_to_success": run.iterations_to_success,
            "success": run.success,
            "mean_force_change_N": float(run.rows[final].get("mean_force_change_from_0_N", 0.0)),  # type: ignore[arg-type]
            "mean_force_change_per_iteration_N": [r.get("mean_force_change_from_0_N", 0.0) for r in run.rows],
            "settings": run.settings,
        }
    fits = ilc_law.fits or []
    summary["identified"] = [  # the models Q/L inverts: the paper's G_c where it replaced a flagged fit
        {"dof": d, **fit_row(f), "paper_model": d in ilc_law.replaced} for d, f in zip(DOFS, fits, strict=False)
    ]
    summary["criterion_margin"] = ilc_law.criterion() if fits else None
    summary["parameters"] = {"plant": spec.name, "calibrated_on": spec.calibrated_on or "(an estimate)", "seed": seed}
    summary["plots"] = [str(plots.plot_error_and_force([irlc, ilc], out / "irlc_vs_ilc_fig6_fig7.png"))]
    return summary


def _first(value: int | None, count: int) -> str:
    return f"iteration {value}" if value is not None else f"none in {count} iterations"


def _irlc_section(name: str, summary: dict[str, object]) -> list[str]:
    paper_value = PAPER_FIGURES[name].get("further_iterations", PAPER_FIGURES[name].get("iterations_to_success"))
    target = "further iterations to success" if name == "irlc-impedance-change" else "first successful iteration"
    lines = [
        f"| | {target} | success per iteration | peak contact force per iteration [N] | final position error [mm] |",
        "|---|---|---|---|---|",
    ]
    for key in ("paper_law", "recommended"):
        s = summary[key]  # type: ignore[index]
        ok = "".join("x" if v else "." for v in s["success"])
        forces = ", ".join(f"{f:.0f}" for f in s["peak_contact_force_N"])
        errors = ", ".join(f"{e:.1f}" for e in s["final_position_error_mm"])
        first = _first(s["iterations_to_success"], len(s["success"]))
        lines.append(f"| {key} | {first} (paper: {paper_value}) | `{ok}` | {forces} | {errors} |")
    paper_law, recommended = summary["paper_law"], summary["recommended"]  # type: ignore[index]
    dv = [d for d in paper_law["dV"][1:] if d is not None]
    dv_rec = [d for d in recommended["dV"][1:] if d is not None]
    options = ", ".join(f"{k}={v}" for k, v in RECOMMENDED_SETTINGS.items() if k not in PAPER_SETTINGS)
    first_paper = _first(paper_law["iterations_to_success"], len(paper_law["success"]))
    first_recommended = _first(recommended["iterations_to_success"], len(recommended["success"]))
    text = (
        f"First success with the paper's law: {first_paper} (paper: {paper_value}); Delta V < 0 at "
        f"{sum(d < 0 for d in dv)} of {len(dv)} iterations "
        f"(recommended: {sum(d < 0 for d in dv_rec)} of {len(dv_rec)}). "
        "First success with the recommended settings "
        f"({options}): {first_recommended}; largest peak contact force "
        f"{max(recommended['peak_contact_force_N']):.0f} N, against {max(paper_law['peak_contact_force_N']):.0f} N "
        "with the paper's law. "
    )
    zsteps = [abs(step[2]) for step in paper_law["max_step"]]
    if max(zsteps) > 0.005 and not all(paper_law["success"][-3:]):
        text += (
            "While the peg is blocked on the top face, the paper's law keeps integrating the blocked error: the "
            f"reference moves up to {1000 * max(zsteps):.1f} mm deeper per failed trial (windup), which presses the "
            "peg onto the face and drives the contact forces up. "
        )
    if any(d >= 0 for d in dv_rec):
        text += (
            "Delta V is not negative at every iteration of the recommended settings: they lie outside conditions "
            "(18)-(20) in rotation (R 0.34; `ilckit check irlc --R 2.5,2.5,2.5,0.34,0.34,0.34`), and in contact the "
            "leak changes the update the theorem analyses, so the theorem does not promise a decreasing V. "
        )
    if (
        name == "irlc-snap-fit"
        and recommended["iterations_to_success"] is None
        and paper_law["iterations_to_success"] is not None
    ):
        text += (
            "The snap-fit needs an insertion force (13-22 N at the latch) that an impedance with K = 150 N/m only "
            "produces when the reference runs about 0.1 m below the latch; the paper's law builds that offset by "
            "integrating the blocked error, and the recommended contact-aware leak removes exactly that, so for a "
            "task that must press, the paper's law (or a feedforward force) is the right choice. "
        )
    text += reflex_sentence(summary)
    return [*lines, "\n" + text + "\n"]


def reflex_sentence(summary: dict[str, object]) -> str:
    """Where a real Panda's collision reflex (franka_ros's default thresholds) would have stopped the runs' trials."""
    parts = []
    for key, label in (("paper_law", "the paper's law"), ("recommended", "the recommended settings")):
        reflex = summary[key].get("reflex") or []  # type: ignore[union-attr]
        hit = [i for i, r in enumerate(reflex) if r]
        if hit:
            parts.append(f"{label} at iterations {', '.join(map(str, hit))} (first: {reflex[hit[0]]})")
        elif reflex:
            parts.append(f"no iteration of {label}")
    if not parts:
        return ""
    LIMITS = FRANKA_ROS_COLLISION  # noqa: N806
    return (
        f"A real Panda with franka_ros's default collision thresholds ({LIMITS.force[0]:g} N, {LIMITS.force[3]:g} N m; "
        f"{max(LIMITS.torque):g}-{min(LIMITS.torque):g} N m per joint) would have stopped {'; '.join(parts)}: raise "
        "the thresholds before learning this task on the robot (README, What your robot runs). "
    )


def _vs_section(summary: dict[str, object]) -> list[str]:
    paper = PAPER_FIGURES["irlc-vs-ilc"]
    lines = [
        "| method | first success (paper) | mean ||Delta F|| at the final iteration [N] (paper) |",
        "|---|---|---|",
    ]
    for key in ("irlc", "ilc"):
        s = summary[key]  # type: ignore[index]
        first = _first(s["iterations_to_success"], len(s["success"]))
        force = f"{s['mean_force_change_N']:.1f} ({paper[f'{key}_mean_force_change_N']})"
        lines.append(f"| {key} | {first} ({paper[f'{key}_iterations_to_success']}) | {force} |")
    fits = ", ".join(
        f"{f['dof']}: wn {f['wn']:.2f} rad/s, delta {f['delta']:.2f}"
        + (" (flagged: the paper's G_c)" if f.get("paper_model") else "")
        for f in summary["identified"]  # type: ignore[attr-defined]
    )
    lines.append(
        f"\nQ/L's G_c(s), identified per DOF by the calibration experiment on the same plant ({fits}); "
        "paper: 3.78 rad/s, 0.64 (position), 2.58 rad/s, 1.44 (orientation).\n"
    )
    ilc = summary["ilc"]  # type: ignore[index]
    worst = max(ilc["mean_force_change_per_iteration_N"])
    if worst > 100:
        first = ilc["iterations_to_success"]
        opening = f"first succeeds at iteration {first} and then diverges" if first is not None else "diverges"
        lines.append(
            f"\nThe Q/L ILC {opening} (mean ||Delta F|| up to {worst:.3g} N): "
            "its "
            "criterion (40) holds on the identified model, but the model identified from iteration 0 is not the plant. "
            "With the rotor inertia the impedance is underdamped, the uncompensated joint friction shapes the "
            "approach, and the best second-order fits of the free motion are far from a mass-spring-damper (see the "
            "identified values), so the inverse amplifies what it mis-models.\n"
        )
    lines.append(
        "\nOn an exactly known linear plant, plant-inversion Q/L ILC removes the tracking error in one iteration "
        "(tests/test_ql_ilc.py), so it learns fast wherever the robot behaves like the G_c it inverts; contact "
        "and the coupling between axes, which the per-DOF model leaves out, are what remain. How many iterations it "
        "needs depends on how far that G_c is from the robot: the isolating run `ql-paper-gc` gives the same law "
        "the paper's G_c instead of the identified one (`ilckit reproduce isolation`). The paper does not give "
        "its H(z).\n"
    )
    return lines


def irlc_markdown(name: str, summary: dict[str, object], out: Path) -> str:
    """The report section of one IRLC experiment: a table beside the paper, plots, one paragraph."""
    lines = _vs_section(summary) if name == "irlc-vs-ilc" else _irlc_section(name, summary)
    for plot in summary.get("plots", []):  # type: ignore[attr-defined]
        lines.append(f"![{Path(plot).stem}]({Path(plot).relative_to(out)})\n")
    if "render_note" in summary:
        lines.append(f"({summary['render_note']})\n")
    if "parameters" in summary:
        lines.append("<details><summary>scenario parameters</summary>\n")
        lines += [f"- `{k}`: {v}" for k, v in summary["parameters"].items()]  # type: ignore[attr-defined]
        lines.append("\n</details>\n")
    return "\n".join(lines) + "\n"
