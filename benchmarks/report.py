"""Size and writing time of the HTML report of peg-in-hole runs, against the runs' time.

The clips of a report (iteration 0, the first success, the last) are filmed while the run
goes on (:mod:`ilckit.report.clips`) and each iteration's page data is written as it goes
(``report_data/``), so what a user waits for after the run is the report's writing alone; the
preparation's cost is in the run's time. Both are measured, each case in fresh processes (a
report's first write in a process pays its imports, as ``ilckit learn`` does):

- the README's first command, ``ilckit reproduce irlc-peg-in-hole`` (two laws, 16 iterations
  of a 6 s peg-in-hole trial each, and ``--seeds`` plant seeds, 5 by default; the report
  draws the seed-0 runs of both laws): timed whole with ``--no-report``, with ``--no-video``
  and as it is, the report's part read from the moment REPORT.md is written;
- the same with one seed;
- one law's 16-iteration run alone (the recommended settings): a process running the session
  without digests or videos, against one running it with both and then writing its report.

Columns: "run" without any report; "run, preparing" the same run filming and writing digests
(up to REPORT.md for a reproduction); "report" the writing after it; "overhead" is
(run, preparing) + report - run, what the report costs the user in all. Times are medians over
``--repeats`` interleaved runs (this machine's speed drifts over minutes). The targets: a file
under 15 MB, and a report written in under 10 % of the run's time.

    python benchmarks/report.py [--seeds 5] [--repeats 2] [--single-repeats 5] [--single-only]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _reproduce(out: Path, seeds: int, flags: list[str]) -> tuple[float, float]:
    """The command's time, and the report's part of it (from the moment REPORT.md is written)."""
    cmd = [sys.executable, "-m", "ilckit.cli", "reproduce", "irlc-peg-in-hole", "--seeds", str(seeds), "--out",
           str(out), *flags]  # fmt: skip
    start = time.perf_counter()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env)
    assert proc.stdout is not None
    written = None
    for line in proc.stdout:  # "wrote .../REPORT.md" comes when the runs are done, before the HTML
        if re.search(r"wrote .*REPORT\.md", line):
            written = time.perf_counter()
    assert proc.wait() == 0
    end = time.perf_counter()
    return end - start, end - (written or end)


def _session(out: Path, videos: bool) -> float:
    from ilckit.learning import IRLC
    from ilckit.learning.irlc import RECOMMENDED_SETTINGS
    from ilckit.papers.runs import DIVERGENCE_FACTOR
    from ilckit.scenarios import peg_in_hole
    from ilckit.session import Session, StopRules

    scenario = peg_in_hole(seed=0)
    law = IRLC(scenario.controller.stiffness, scenario.controller.damping, **RECOMMENDED_SETTINGS)  # type: ignore[attr-defined,arg-type]
    rules = StopRules(max_iterations=16, success=scenario.success, divergence_factor=DIVERGENCE_FACTOR)
    session = Session(scenario.plant, scenario.controller, law, scenario.desired, rules=rules, out_dir=out,
                      q0=scenario.q0, videos=videos, digests=videos)  # fmt: skip
    start = time.perf_counter()
    session.run()
    return time.perf_counter() - start


def _one(out: Path, report: bool) -> dict[str, float]:
    """One law's run in a fresh process (this script with ``--one``), and its report where ``report``."""
    cmd = [sys.executable, __file__, "--one", str(out), *(["--report"] if report else [])]
    return json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.splitlines()[-1])


def _child(out: Path, report: bool) -> None:
    run = _session(out, videos=report)
    seconds, size = 0.0, 0.0
    if report:
        from ilckit.report import write_report

        start = time.perf_counter()
        size = write_report(out, progress=False).stat().st_size / 1e6
        seconds = time.perf_counter() - start
    print(json.dumps({"run": run, "report": seconds, "size": size}))


def main() -> None:
    """Print one table row per case, with videos and without."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=2, help="runs of each reproduction variant")
    parser.add_argument("--single-repeats", type=int, default=5, help="runs of the single law's case")
    parser.add_argument("--single-only", action="store_true", help="only the single law's case")
    parser.add_argument("--one", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--report", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one is not None:
        _child(args.one, args.report)
        return
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        for seeds in () if args.single_only else dict.fromkeys((args.seeds, 1)):
            label = f"reproduce irlc-peg-in-hole --seeds {seeds}" + (" (README)" if seeds == 5 else "")
            runs: dict[str, list[tuple[float, float]]] = {"bare": [], "plain": [], "full": []}
            for r in range(args.repeats):  # interleaved: the machine's speed drifts over minutes
                for variant, flags in (("bare", ["--no-report"]), ("plain", ["--no-video"]), ("full", [])):
                    runs[variant].append(_reproduce(root / f"{variant}{seeds}_{r}", seeds, flags))
            bare = statistics.median(t for t, _ in runs["bare"])
            for variant, video in (("full", True), ("plain", False)):
                total = statistics.median(t for t, _ in runs[variant])
                report = statistics.median(t for _, t in runs[variant])
                size = (root / f"{variant}{seeds}_0" / "report.html").stat().st_size / 1e6
                rows.append((label, video, bare, total - report, report, size))
        cases = [(_one(root / f"bare{r}", False), _one(root / f"film{r}", True)) for r in range(args.single_repeats)]
        bare = statistics.median(b["run"] for b, _ in cases)
        filmed = statistics.median(f["run"] for _, f in cases)
        report = statistics.median(f["report"] for _, f in cases)
        rows.append(("one law's 16-iteration run", True, bare, filmed, report, cases[0][1]["size"]))
    print("| run | videos | run [s] | run, preparing [s] | report [s] | report / run (< 10 %) | overhead / run "
          "| size [MB] (< 15) |")  # fmt: skip
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for label, video, bare, prepared, seconds, size in rows:
        overhead = prepared + seconds - bare
        print(f"| {label} | {'yes' if video else 'no'} | {bare:.1f} | {prepared:.1f} | {seconds:.2f} "
              f"| {100 * seconds / bare:.1f} % | {100 * overhead / bare:.1f} % | {size:.1f} |")  # fmt: skip


if __name__ == "__main__":
    main()
