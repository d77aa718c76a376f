"""Experiments that isolate why a prediction of the calibrated plants misses a paper's number.

Each variant changes one thing of a reproduction and nothing else, and names the miss it
explains. None of them is a calibration: the plants stay as ``ilckit calibrate`` fitted
them, and a variant that reaches a paper's number is an explanation, never a new default.

- ``ql-paper-gc`` (IRLC vs Q/L: Q/L succeeds within a few iterations where the paper needed
  14): the same Q/L law inverting the paper's G_c instead of the model identified on the
  plant: how much of Q/L's count the inverted model decides.
- ``peg-beta-0.25``, ``peg-beta-1`` (the peg-in-hole's success flips between iterations):
  the paper's law with only beta changed: whether the flipping comes with the learning gain
  (on the calibrated Panda there is no torque noise to cause it).
- ``snap-fit-long``, ``snap-fit-soft-latch`` (the snap-fit needs more than the paper's 8
  iterations on most seeds): the paper's law for 20 iterations, and on a latch of half the
  force (spring and preload halved). The paper gives no latch force; the simulated switch's
  13-22 N is a design value of the scenario.
- ``table1-noise-off`` (the ILC rows of Table 1 do not improve on CT+DOB on some joints): the
  same Table 1 with the calibrated noise off. If ILC then falls far below CT+DOB, what it
  could not remove is the non-repetitive noise.
- ``panda-nominal-identification`` (the calibration misses y's delta): the identification
  on the arm with no mismatch at all (no rotor inertia, no mass error, no friction).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ilckit.assembly import build
from ilckit.papers.runs import DRAWN, ReportPrep, learning_spec, run_learning
from ilckit.spec import RunSpec

#: The reproduction each variant explains, and what it changes (``{n}``: its iterations).
VARIANTS: dict[str, tuple[str, str]] = {
    "ql-paper-gc": ("irlc-vs-ilc", "Q/L ILC inverting the paper's G_c instead of the identified one"),
    "peg-beta-0.25": ("irlc-peg-in-hole", "the paper's law with beta 0.25 instead of 0.5"),
    "peg-beta-1": ("irlc-peg-in-hole", "the paper's law with beta 1 instead of 0.5"),
    "snap-fit-long": ("irlc-snap-fit", "the paper's law, {n} iterations"),
    "snap-fit-soft-latch": ("irlc-snap-fit", "the paper's law on a latch of half the force (spring and preload)"),
    "table1-noise-off": ("dob-ilc-table1", "Table 1 with the plant's non-repetitive torque noise off"),
    "panda-nominal-identification": ("calibration", "the G_c identification on the arm without any mismatch"),
}
#: Each learning variant's iterations (``--iterations`` replaces them all).
ITERATIONS = {"ql-paper-gc": 16, "peg-beta-0.25": 16, "peg-beta-1": 16, "snap-fit-long": 20, "snap-fit-soft-latch": 12}
#: The soft latch's spring and preload, as a fraction of the scenario's.
SOFT_LATCH = 0.5


def _law_summary(run: object) -> dict[str, object]:
    rows = run.rows  # type: ignore[attr-defined]
    success = [bool(r["success"]) for r in rows]
    return {
        "iterations_to_success": next((i for i, ok in enumerate(success) if ok), None),
        "success": success,
        "peak_contact_force_N": [float(r["peak_contact_force_N"]) for r in rows],
        "mean_force_change_per_iteration_N": [float(r.get("mean_force_change_from_0_N", 0.0)) for r in rows],
        "dV": [r.get("dV") for r in rows],
        "stop_reason": run.stop_reason,  # type: ignore[attr-defined]
    }


def _learn(spec: RunSpec, folder: Path, report: ReportPrep) -> dict[str, object]:
    run = run_learning(build(spec), folder, label=folder.name, progress=False, report=report)
    return {**_law_summary(run), "iterations": spec.iterations}


def decoupled_y(q: np.ndarray) -> dict[str, float]:
    """The Panda's y as a lone mass at ``q``: M_xi's yy entry [kg] and its delta under the paper's K and D."""
    from ilckit.gains import PAPER_DAMPING, PAPER_STIFFNESS
    from ilckit.model import NominalModel
    from ilckit.robots import get_robot

    m_xi, _, _ = NominalModel(get_robot("panda")).cartesian_dynamics(q, np.zeros_like(q))
    mass = float(m_xi[1, 1])
    return {"mass_kg": mass, "delta": float(PAPER_DAMPING[1] / (2 * np.sqrt(PAPER_STIFFNESS[1] * mass)))}


def reproduce_isolation(
    out: Path,
    *,
    iterations: int | None = None,
    progress: bool = True,
    seed: int = 0,
    plant: str = "calibrated",
    ra605_plant: str = "calibrated",
    report: ReportPrep = DRAWN,
) -> dict[str, object]:
    """Every variant of :data:`VARIANTS` on one plant seed (``plant``: the Panda's, ``ra605_plant``: the RA605's).

    ``iterations`` replaces every learning run's count, Table 1's ILC iterations included. The
    identification without mismatch does not depend on the seed: it runs for seed 0 only.
    """
    from ilckit.calibration.panda import identify
    from ilckit.learning.irlc import PAPER_SETTINGS
    from ilckit.papers.dob import reproduce_dob_table1
    from ilckit.progress import Progress
    from ilckit.sim.plants import get_plant

    out.mkdir(parents=True, exist_ok=True)
    count = {name: iterations or n for name, n in ITERATIONS.items()}
    panda, ra605 = get_plant("panda", plant), get_plant("ra605", ra605_plant)
    names = [name for name in VARIANTS if seed == 0 or name != "panda-nominal-identification"]
    bar = Progress(len(names), "isolation", enabled=progress)
    summary: dict[str, object] = {
        "parameters": {
            "plant": panda.name, "ra605_plant": ra605.name, "seed": seed,
            "panda_torque_noise_Nm": panda.torque_noise, "iterations": count,
        },
    }  # fmt: skip

    def done(name: str, value: dict[str, object]) -> None:
        explains, change = VARIANTS[name]
        summary[name] = {"explains": explains, "change": change.format(n=count.get(name, "")), **value}
        bar.update(len(summary) - 1)

    common = {"plant": plant, "seed": seed}
    spec = learning_spec("peg-in-hole", **common, iterations=count["ql-paper-gc"], method="ilc", law={"model": "paper"})
    done("ql-paper-gc", _learn(spec, out / "ql-paper-gc", report))
    for name, beta in (("peg-beta-0.25", 0.25), ("peg-beta-1", 1.0)):
        spec = learning_spec("peg-in-hole", **common, iterations=count[name], law={**PAPER_SETTINGS, "beta": beta})
        done(name, _learn(spec, out / name, report))
    spec = learning_spec("snap-fit", **common, iterations=count["snap-fit-long"], law=PAPER_SETTINGS)
    done("snap-fit-long", _learn(spec, out / "snap-fit-long", report))
    spec = learning_spec(
        "snap-fit", **common, iterations=count["snap-fit-soft-latch"], law=PAPER_SETTINGS,
        scenario_options={"latch_scale": SOFT_LATCH},
    )  # fmt: skip
    done("snap-fit-soft-latch", _learn(spec, out / "snap-fit-soft-latch", report))
    quiet = dataclasses.replace(ra605, name=f"{ra605.name}, noise off", torque_noise=0.0)
    table = reproduce_dob_table1(
        out / "table1-noise-off",
        progress=False,
        seed=seed,
        plant=quiet,  # type: ignore[arg-type]
        iterations=iterations or 5,
        figures=False,  # its numbers only: the isolation report has no figures of it
    )
    done("table1-noise-off", {"rows": table["rows"], "rms_per_iteration_deg": table["rms_per_iteration_deg"]})
    if "panda-nominal-identification" in names:
        nominal = dataclasses.replace(panda, name="nominal arm", armature=(0.0,) * 6, mass_spread=0.0,
                                      sigmoid_scale=None, torque_noise=0.0)  # fmt: skip
        ident = identify(nominal, seed=seed, protocol="step")
        done("panda-nominal-identification", {
            "identified": ident.rows(), "coupling": np.round(ident.coupling, 4).tolist(),
            "decoupled_y": decoupled_y(ident.q),
        })  # fmt: skip
    bar.close()
    return summary


def _learning(summary: dict[str, object], name: str) -> dict[str, object]:
    """Per seed (or seed 0 alone): first successes, median and range, kept fractions, stop reasons."""
    from ilckit.papers.aggregate import aggregate

    seeds = summary.get("seeds", {}).get(name)  # type: ignore[attr-defined]
    if seeds is None:
        seeds = aggregate([summary])[name]  # type: ignore[index]
    return seeds  # type: ignore[return-value]


def _spread(value: dict[str, object]) -> str:
    """Table cells: first success per seed | median (range), k of N | kept per seed | stops."""
    firsts = value["iterations_to_success"]
    per_seed = ", ".join("-" if f is None else str(f) for f in firsts)  # type: ignore[attr-defined]
    found = f"{value['succeeded']} of {len(firsts)} succeeded"  # type: ignore[arg-type]
    median = "none" if value["median"] is None else f"{value['median']:g} ({value['range'][0]}-{value['range'][1]})"  # type: ignore[index]
    kept = ", ".join("-" if k is None else f"{k:.0%}" for k in value["kept_fraction"])  # type: ignore[attr-defined]
    stops = sum(str(r).startswith("diverged") for r in value["stop_reason"])  # type: ignore[attr-defined]
    return f"{per_seed} | {median}; {found} | {kept} | {stops} diverged"


#: The unchanged run each group of variants is compared with: (experiment, law, label, paper's count).
REFERENCE = (
    ("irlc-vs-ilc", "ilc", "Q/L with the identified G_c", 14),
    ("irlc-peg-in-hole", "paper_law", "the paper's law (beta 0.5)", 2),
    ("irlc-snap-fit", "paper_law", "the paper's law", 8),
)


def isolation_markdown(summary: dict[str, object], results: dict[str, dict[str, object]]) -> str:
    """The report's section: each variant, the miss it explains, its numbers beside the unchanged run's."""
    lines = [
        "Each experiment changes one thing of a reproduction (on the same plants) and names the miss it "
        "explains; none is used to tune anything.\n",
        "| variant | explains | change | first success per seed | median (range); seeds | later iterations still "
        "succeeding | divergence guard |",
        "|---|---|---|---|---|---|---|",
    ]
    for name in ITERATIONS:
        if name in summary:
            explains, change = summary[name]["explains"], summary[name]["change"]  # type: ignore[index]
            lines.append(f"| {name} | {explains} | {change} | {_spread(_learning(summary, name))} |")
    rows = []
    for experiment, law, label, paper in REFERENCE:
        if experiment in results and law in results[experiment]:
            source = results[experiment]
            original = source.get("seeds", {}).get(law) or _learning(source, law)  # type: ignore[attr-defined]
            iterations = len(source[law]["success"])  # type: ignore[index]
            rows.append(f"| {label}, {iterations} iterations | {experiment} | {_spread(original)} | {paper} |")
    if rows:
        lines += [
            "\nThe unchanged runs, for comparison:\n",
            "| run | experiment | first success per seed | median (range); seeds | later iterations still succeeding "
            "| divergence guard | paper |",
            "|---|---|---|---|---|---|---|",
            *rows,
        ]
    if "table1-noise-off" in summary:
        aggregated = summary.get("seeds", {}).get("table1-noise-off", {}).get("rows_median")  # type: ignore[attr-defined]
        table = aggregated or summary["table1-noise-off"]["rows"]  # type: ignore[index]
        over = f"median over {len(summary['seeds']['seeds'])} seeds" if aggregated else "seed 0"  # type: ignore[index]
        lines += [f"\nTable 1 with the noise off (RMS [deg], {over}):\n",
                  "| row | " + " | ".join(f"joint {j}" for j in range(1, 7)) + " |", "|---|" + "---|" * 6]  # fmt: skip
        for row, values in table.items():  # type: ignore[union-attr]
            lines.append(f"| {row} | " + " | ".join(f"{v:.4f}" for v in values["rms_deg"]) + " |")
    if "panda-nominal-identification" in summary:
        ident = summary["panda-nominal-identification"]["identified"]  # type: ignore[index]
        lines += ["\nThe G_c identification on the Panda without any mismatch (wn [rad/s] / delta):\n",
                  "| " + " | ".join(r["dof"] for r in ident) + " |", "|" + "---|" * len(ident),  # type: ignore[index]
                  "| " + " | ".join(f"{r['wn']:.2f} / {r['delta']:.2f}" for r in ident) + " |"]  # type: ignore[index]  # fmt: skip
    return "\n".join(lines) + "\n"


def isolation_text(summary: dict[str, object], results: dict[str, dict[str, object]]) -> str:
    """What the variants show, one sentence each, from their numbers (only for the variants that ran)."""

    def law(name: str, source: dict[str, object] | None = None, key: str | None = None) -> dict[str, object] | None:
        if source is None:
            return _learning(summary, name) if name in summary else None
        if key not in source:
            return None
        return source.get("seeds", {}).get(key) or _learning(source, key)  # type: ignore[attr-defined,return-value]

    def kept(value: dict[str, object]) -> float | None:
        fractions = [k for k in value["kept_fraction"] if k is not None]  # type: ignore[attr-defined]
        return float(np.mean(fractions)) if fractions else None

    def seeds(value: dict[str, object]) -> str:
        return f"{value['succeeded']} of {len(value['iterations_to_success'])} seeds"  # type: ignore[arg-type]

    def median(value: dict[str, object]) -> str:
        return "none" if value["median"] is None else f"{value['median']:g}"

    text = []
    ql, identified = law("ql-paper-gc"), law("", results.get("irlc-vs-ilc", {}), "ilc")
    if ql is not None and identified is not None:
        text.append(
            f"Q/L ILC inverting the paper's G_c first succeeds on {seeds(ql)}, at a median of {median(ql)} iterations "
            f"(the paper: 14), against {median(identified)} with the model identified on the same plant: how many "
            "iterations Q/L needs depends on the model it inverts. Whether the paper's robot was as far from its own "
            "model (identified on a trial that barely turns the hand) is a hypothesis this does not test."
        )
    slow, fast = law("peg-beta-0.25"), law("peg-beta-1")
    middle = law("", results.get("irlc-peg-in-hole", {}), "paper_law")
    if slow is not None and fast is not None and None not in (kept(slow), kept(fast)):
        values = [
            (0.25, slow),
            *([(0.5, middle)] if middle is not None and kept(middle) is not None else []),
            (1, fast),
        ]
        listing = "; ".join(f"beta {b:g}: first success median {median(v)}, {kept(v):.0%} kept" for b, v in values)
        trend = all(kept(a) >= kept(b) for (_, a), (_, b) in zip(values, values[1:], strict=False))  # type: ignore[operator]
        noise = summary.get("parameters", {}).get("panda_torque_noise_Nm")  # type: ignore[attr-defined]
        text.append(
            f"The peg-in-hole with the paper's law, by learning gain ({listing}): "
            + ("the larger beta, the less a success is kept" if trend else "no monotone trend with beta")
            + ("; the plant has no torque noise, so the flipping is the learning's own." if noise == 0.0 else ".")
        )
    long, soft = law("snap-fit-long"), law("snap-fit-soft-latch")
    if long is not None and soft is not None:
        n_long = summary["snap-fit-long"].get("iterations")  # type: ignore[union-attr]
        text.append(
            f"Given {n_long} iterations the paper's law snaps the switch on {seeds(long)} (median {median(long)}); "
            f"on a latch of half the force, on {seeds(soft)} (median {median(soft)}; the paper: 8). The paper gives no "
            "latch force; the simulated switch's 13-22 N is the scenario's design value, kept as it is."
        )
    if "panda-nominal-identification" in summary:
        entry = summary["panda-nominal-identification"]
        y, lone = entry["identified"][1], entry["decoupled_y"]  # type: ignore[index]
        text.append(
            f"On the Panda without any mismatch, y identifies at wn {y['wn']:.2f}, delta {y['delta']:.2f} (the paper: "
            f"3.78, 0.64), where its Cartesian inertia alone ({lone['mass_kg']:.1f} kg) under K 150 / D 50 would give "
            f"delta {lone['delta']:.2f}: the y step turns the hand through the arm's coupled inertia "
            f"({entry['coupling'][1][3]:.2f} rad of rx per m), so y's response has two modes."  # type: ignore[index]
        )
    return "\n\n".join(text) + ("\n" if text else "")
