"""Every reproduction over several plant seeds, on both cores: one lucky seed is no reproduction.

Seed k draws the plant's link masses and inertias (and its noise stream); the learning
results are reported per seed and as the median and range of the first successful
iteration, with the fraction of the iterations after it that still succeed. Seed 0's run
keeps its folder, plots and report as before; seeds 1.. run in ``seeds/seed_K``.
"""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

LAWS = ("paper_law", "recommended", "irlc", "ilc")
#: Relative run time of one seed of an experiment (measured on 2 cores), to start the longest first.
WEIGHT = {
    "isolation": 4.0, "irlc-snap-fit": 2.0, "irlc-vs-ilc": 2.0, "irlc-impedance-change": 2.0, "irlc-peg-in-hole": 1.5,
}  # fmt: skip


def _run(name: str, out: str, seed: int, kwargs: dict[str, object], videos: bool, report: bool) -> dict[str, object]:
    from ilckit.papers import EXPERIMENTS
    from ilckit.papers.runs import for_report

    with for_report(drawn=report and seed == 0, videos=videos):
        return EXPERIMENTS[name](Path(out), progress=False, seed=seed, **kwargs)


def kept_fraction(success: list[bool]) -> float | None:
    """Share of the iterations after the first success that succeed too (None without a success or after it)."""
    first = next((i for i, ok in enumerate(success) if ok), None)
    later = success[first + 1 :] if first is not None else []
    return None if not later else float(np.mean(later))


def aggregate(summaries: list[dict[str, object]]) -> dict[str, object]:
    """Per law: first success per seed, its median and range, the kept fraction, the stop reasons."""
    out: dict[str, object] = {"seeds": list(range(len(summaries)))}
    learned = [k for k, v in summaries[0].items() if isinstance(v, dict) and "success" in v and k not in LAWS]
    for law in [*LAWS, *learned]:  # the laws of a reproduction, then any other learning run (isolation variants)
        if law not in summaries[0]:
            continue
        per_seed = [s[law] for s in summaries]  # type: ignore[index]
        firsts = [p["iterations_to_success"] for p in per_seed]
        found = [f for f in firsts if f is not None]
        kept = [kept_fraction(p["success"]) for p in per_seed]
        out[law] = {
            "iterations_to_success": firsts,
            "median": float(np.median(found)) if found else None,
            "range": [min(found), max(found)] if found else None,
            "succeeded": len(found),
            "kept_fraction": kept,
            "stop_reason": [p.get("stop_reason", "") for p in per_seed],
        }
    if "rows" in summaries[0]:  # the RA605 table: the median of each number over the seeds
        out["rows_median"] = _rows_median([s["rows"] for s in summaries])
    for key, value in summaries[0].items():  # a table inside an isolation variant
        if isinstance(value, dict) and "rows" in value:
            out[key] = {"rows_median": _rows_median([s[key]["rows"] for s in summaries])}  # type: ignore[index]
    return out


def _rows_median(rows: list[object]) -> dict[str, dict[str, list[float]]]:
    """The median over the seeds of each number of a Table 1 (``{row: {rms_deg, max_deg}}`` per seed)."""
    return {
        row: {m: np.median([r[row][m] for r in rows], axis=0).tolist() for m in ("rms_deg", "max_deg")}  # type: ignore[index]
        for row in rows[0]  # type: ignore[attr-defined]
    }


def run_over_seeds(
    names: list[str],
    out: Path,
    *,
    seeds: int,
    kwargs: dict[str, dict[str, object]],
    progress=None,  # type: ignore[no-untyped-def]
    videos: bool = False,
    report: bool = True,
) -> dict[str, dict[str, object]]:
    """Run each experiment for seeds 0..seeds-1 on a process per usable core; seed 0's summary with ``seeds`` added.

    ``kwargs`` holds each experiment's keyword arguments by name (its plant, the iterations);
    ``report`` prepares seed 0's runs for the report as they go (their digests), ``videos`` films them too
    (:func:`ilckit.papers.runs.for_report`).
    """
    # the longest jobs first, so that the last ones to finish are short and both cores stay busy
    jobs = sorted(((name, seed) for name in names for seed in range(seeds)), key=lambda j: -WEIGHT.get(j[0], 1))
    workers = max(1, min(len(os.sched_getaffinity(0)), len(jobs)))
    results: dict[tuple[str, int], dict[str, object]] = {}
    context = multiprocessing.get_context("forkserver")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        futures = {}
        for name, seed in jobs:
            folder = out / name if seed == 0 else out / name / "seeds" / f"seed_{seed}"
            futures[pool.submit(_run, name, str(folder), seed, kwargs.get(name, {}), videos, report)] = (name, seed)
        for done, future in enumerate(as_completed(futures), start=1):
            results[futures[future]] = future.result()
            if progress is not None:
                progress(done, len(jobs))
    summaries = {}
    for name in names:
        summary = dict(results[(name, 0)])
        summary["seeds"] = aggregate([results[(name, seed)] for seed in range(seeds)])
        summaries[name] = summary
    return summaries
