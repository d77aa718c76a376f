"""Size and writing time of the HTML report of peg-in-hole runs, against the runs' time.

Three runs, each timed as a whole with ``--no-report``, then reported from its folder in this
process (:func:`ilckit.report.write_report`, what ``reproduce`` and ``learn`` do at their end),
with the videos and without:

- the README's first command, ``ilckit reproduce irlc-peg-in-hole`` (two laws, 16 iterations
  of a 6 s peg-in-hole trial each, and ``--seeds`` plant seeds, 5 by default; the report
  draws the seed-0 runs of both laws);
- the same with one seed (the two runs the report draws, and nothing else);
- one law's run alone (the recommended settings' folder of the one-seed reproduction; its
  time is taken as half of that reproduction's).

The targets: a file under 15 MB written in under 10 % of the run's time.

    python benchmarks/report.py [--seeds 5] [--repeats 3]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _reproduce(out: Path, seeds: int) -> float:
    cmd = [sys.executable, "-m", "ilckit.cli", "reproduce", "irlc-peg-in-hole", "--seeds", str(seeds), "--quiet",
           "--no-report", "--out", str(out)]  # fmt: skip
    start = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> None:
    """Print one table row per run and report kind."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=3, help="report writes timed (the fastest is kept)")
    args = parser.parse_args()
    from ilckit.report import write_report

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        many, one = Path(tmp) / "many", Path(tmp) / "one"
        cases = [
            (f"reproduce irlc-peg-in-hole --seeds {args.seeds} (README)", many, _reproduce(many, args.seeds)),
        ]
        run_one = _reproduce(one, 1)
        cases.append(("reproduce irlc-peg-in-hole --seeds 1", one, run_one))
        cases.append(("one law's 16-iteration run (half of the above)", one / "irlc-peg-in-hole" / "recommended",
                      run_one / 2))  # fmt: skip
        for label, folder, run in cases:
            for video in (True, False):
                times = []
                for _ in range(args.repeats):
                    start = time.perf_counter()
                    path = write_report(folder, Path(tmp) / "report.html", video=video, progress=False)
                    times.append(time.perf_counter() - start)
                rows.append((label, run, video, min(times), path.stat().st_size / 1e6))
    print("| run | run [s] | report | written in [s] | share of the run (< 10 %) | size [MB] (< 15) |")
    print("| --- | --- | --- | --- | --- | --- |")
    for label, run, video, seconds, size in rows:
        kind = "with videos" if video else "without videos"
        print(f"| {label} | {run:.1f} | {kind} | {seconds:.2f} | {100 * seconds / run:.1f} % | {size:.1f} |")


if __name__ == "__main__":
    main()
