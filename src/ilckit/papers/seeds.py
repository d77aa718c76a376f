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

from ilckit.papers.aggregate import aggregate
from ilckit.papers.experiments import EXPERIMENTS
from ilckit.papers.runs import ReportPrep

#: Relative run time of one seed of an experiment (measured on 2 cores), to start the longest first.
WEIGHT = {
    "isolation": 4.0, "irlc-snap-fit": 2.0, "irlc-vs-ilc": 2.0, "irlc-impedance-change": 2.0, "irlc-peg-in-hole": 1.5,
}  # fmt: skip


def _run(name: str, out: str, seed: int, kwargs: dict[str, object], videos: bool, report: bool) -> dict[str, object]:
    prep = ReportPrep(drawn=report and seed == 0, videos=videos)
    return EXPERIMENTS[name](Path(out), progress=False, seed=seed, report=prep, **kwargs)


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
    (:class:`ilckit.papers.runs.ReportPrep`).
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
