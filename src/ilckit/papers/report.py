"""REPORT.md: every experiment's tables beside the papers', its plots, and what each number is."""

from __future__ import annotations

from pathlib import Path

from ilckit.papers.dob import _paragraph_table1, table1_markdown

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
    from ilckit.papers.irlc import irlc_markdown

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
        from ilckit.papers.isolation import isolation_markdown, isolation_text

        parts.append("## Isolating experiments: why a prediction misses\n")
        parts.append(isolation_markdown(results["isolation"], results))
        parts.append(isolation_text(results["isolation"], results))
    path = out / "REPORT.md"
    path.write_text("\n".join(parts))
    return path
