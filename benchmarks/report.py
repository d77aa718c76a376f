"""Size and writing time of the HTML report of peg-in-hole runs, against the runs' time.

The clips of a report (iteration 0, the first success, the last) are filmed while the run
goes on (:mod:`ilckit.report.clips`), so what a user waits for after the run is the report's
writing alone; the filming's cost is in the run's time. Both are measured, each case with the
videos and without:

- the README's first command, ``ilckit reproduce irlc-peg-in-hole`` (two laws, 16 iterations
  of a 6 s peg-in-hole trial each, and ``--seeds`` plant seeds, 5 by default; the report
  draws the seed-0 runs of both laws): the command timed whole with ``--no-report``, then
  with its report (the default), and the report's share read from its own progress;
- the same with one seed;
- one law's 16-iteration run alone (the recommended settings, in this process): the session
  with ``videos=True`` then :func:`ilckit.report.write_report`, against the session without.

"run" is the run without report or filming; "run, filming" the same run filming its clips;
"report" the writing after it; "overhead" is (run, filming) + report - run: what the report
costs the user in all. The targets: a file under 15 MB, and a report written in under 10 % of
the run's time.

    python benchmarks/report.py [--seeds 5] [--repeats 2] [--single-repeats 5] [--single-only]
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _reproduce(out: Path, seeds: int, report: bool) -> tuple[float, float]:
    """The command's time, and the report's part of it (from the moment REPORT.md is written)."""
    cmd = [sys.executable, "-m", "ilckit.cli", "reproduce", "irlc-peg-in-hole", "--seeds", str(seeds), "--out",
           str(out), *([] if report else ["--no-report"])]  # fmt: skip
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
                      q0=scenario.q0, videos=videos)  # fmt: skip
    start = time.perf_counter()
    session.run()
    return time.perf_counter() - start


def main() -> None:
    """Print one table row per case, with videos and without."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=2, help="runs of each reproduction (the fastest is kept)")
    parser.add_argument("--single-repeats", type=int, default=5, help="runs of the single law's case")
    parser.add_argument("--single-only", action="store_true", help="only the single law's case")
    args = parser.parse_args()
    from ilckit.report import write_report

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        for seeds in () if args.single_only else dict.fromkeys((args.seeds, 1)):
            label = f"reproduce irlc-peg-in-hole --seeds {seeds}" + (" (README)" if seeds == 5 else "")
            pairs = []
            for r in range(args.repeats):  # interleaved: the machine's speed drifts over minutes
                bare_run = _reproduce(root / f"bare{seeds}_{r}", seeds, False)[0]
                pairs.append((bare_run, _reproduce(root / f"full{seeds}_{r}", seeds, True)))
            bare, full = min(b for b, _ in pairs), min(f for _, f in pairs)
            page = root / f"full{seeds}_0" / "report.html"
            rows.append((label, bare, full[0] - full[1], full[1], page.stat().st_size / 1e6, True))
            start = time.perf_counter()
            page = write_report(root / f"bare{seeds}_0", root / "plain.html", video=False, progress=False)
            rows.append((label, bare, bare, time.perf_counter() - start, page.stat().st_size / 1e6, False))
        cases = []
        for r in range(args.single_repeats):  # interleaved: the machine's speed drifts over minutes
            bare = _session(root / f"one_bare{r}", videos=False)
            filmed = _session(root / f"one_film{r}", videos=True)
            start = time.perf_counter()
            page = write_report(root / f"one_film{r}", progress=False)
            cases.append((bare, filmed, time.perf_counter() - start, page.stat().st_size / 1e6))
        bare = min(c[0] for c in cases)
        filmed, seconds, size = min((c[1:] for c in cases), key=lambda c: c[0] + c[1])
        rows.append(("one law's 16-iteration run", bare, filmed, seconds, size, True))
        start = time.perf_counter()
        page = write_report(root / "one_bare0", root / "plain.html", video=False, progress=False)
        rows.append(("one law's 16-iteration run", bare, bare, time.perf_counter() - start, page.stat().st_size / 1e6,
                     False))  # fmt: skip
    print("| run | videos | run [s] | run, filming [s] | report [s] | report / run (< 10 %) | overhead / run "
          "| size [MB] (< 15) |")  # fmt: skip
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for label, bare, filmed, seconds, size, video in rows:
        overhead = filmed + seconds - bare
        print(f"| {label} | {'yes' if video else 'no'} | {bare:.1f} | {filmed:.1f} | {seconds:.2f} "
              f"| {100 * seconds / bare:.1f} % | {100 * overhead / bare:.1f} % | {size:.1f} |")  # fmt: skip


if __name__ == "__main__":
    main()
