"""Size and writing time of the HTML report of a peg-in-hole reproduction, against the run's time.

The run is the README's first command, ``ilckit reproduce irlc-peg-in-hole`` (16 iterations of a
6 s peg-in-hole trial for each of two laws; ``--seeds`` plant seeds, 5 by default as in the
README), timed as a whole with ``--no-report``. The report is then written from its folder in
this process (:func:`ilckit.report.write_report`, what ``reproduce`` does at its end), with the
videos and without; the targets are a file under 15 MB written in under 10 % of the run's time.

    python benchmarks/report.py [--seeds 5] [--repeats 3]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main() -> None:
    """Print the run time, the report's time with and without videos, their ratios and the file size."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=3, help="report writes timed (the fastest is kept)")
    args = parser.parse_args()
    from ilckit.report import write_report

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "results"
        cmd = [sys.executable, "-m", "ilckit.cli", "reproduce", "irlc-peg-in-hole", "--seeds", str(args.seeds),
               "--quiet", "--no-report", "--out", str(out)]  # fmt: skip
        start = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        run = time.perf_counter() - start
        rows = []
        for video in (True, False):
            times = []
            for _ in range(args.repeats):
                start = time.perf_counter()
                path = write_report(out, Path(tmp) / "report.html", video=video, progress=False)
                times.append(time.perf_counter() - start)
            rows.append((video, min(times), path.stat().st_size / 1e6))
    print(f"run: ilckit reproduce irlc-peg-in-hole --seeds {args.seeds}: {run:.1f} s")
    print("| report | written in [s] | share of the run | size [MB] |")
    print("| --- | --- | --- | --- |")
    for video, seconds, size in rows:
        label = "with videos (5 clips)" if video else "without videos"
        print(f"| {label} | {seconds:.2f} | {100 * seconds / run:.1f} % (target < 10 %) | {size:.1f} (target < 15) |")


if __name__ == "__main__":
    main()
