"""Sweep speed-up from 1 to 2 workers, and the peak resident memory per worker.

Each sweep runs as its own ``python -m ilckit.cli sweep`` child process, cold, as a user's
command would, and its whole wall time is measured (interpreter start, worker start-up,
the settings, the heat map). The peak RSS per worker is what each worker process reports
(``getrusage(RUSAGE_SELF).ru_maxrss``, written to sweep.json), checked against the largest
VmHWM of /proc/PID/status over the processes below the sweep's (forkserver and workers;
RUSAGE_CHILDREN would miss the workers, which are the forkserver's children, not ours).
"cores on average" is the workers' CPU time over the settings' wall time: how much of the
machine the sweep actually got (2 workers on 2 idle cores: close to 2).

1. speed: the same 8 peg-in-hole settings (beta 0.5, 0.75 x R 2, 3 x contact threshold
   0, 3 N; 16 iterations each, the reproduction's count) with --workers 1 and 2, interleaved,
   --repeats times each; the shortest run of each counts; the rows must be identical.
2. memory: 100 peg-in-hole settings (beta 0.2..1.5 x R 1..4, 10 x 10) of 2 iterations with 2 workers.

    python benchmarks/sweep_speedup.py [--iterations 16] [--repeats 2] [--memory-settings 100] [--only speed|memory]

The machine may be loaded by other work: the load average and the parallel capacity (two
CPU-bound processes against one, 2.0 on two idle cores) are printed before and after; rerun
if the capacity is well below 2.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BURN = "x = 0\nfor i in range(8_000_000):\n    x += i"


def parallel_capacity() -> float:
    """How much faster 2 CPU-bound processes finish 2 units of work than 1 does: 2.0 on 2 idle cores."""

    def burn(count: int) -> float:
        start = time.perf_counter()
        running = [subprocess.Popen([sys.executable, "-c", BURN], stdout=subprocess.DEVNULL) for _ in range(count)]
        for process in running:
            process.wait()
        return time.perf_counter() - start

    return 2 * burn(1) / burn(2)


def descendants(root: int) -> list[int]:
    """``root`` and every process below it (forkserver, workers, resource tracker), from /proc."""
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            children.setdefault(int(stat.rsplit(")", 1)[1].split()[1]), []).append(int(entry))
    found, stack = [], [root]
    while stack:
        pid = stack.pop()
        found.append(pid)
        stack.extend(children.get(pid, []))
    return found


def high_water_mib(pid: int) -> float:
    """VmHWM (peak resident set) of a live process [MiB], 0 if it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return 0.0


def sweep(out: Path, grid: list[str], iterations: int, workers: int) -> tuple[float, dict, float]:
    """Run one sweep as a child process: (wall time [s], its sweep.json, largest VmHWM below the sweep [MiB])."""
    command = [sys.executable, "-m", "ilckit.cli", "sweep", "--scenario", "peg-in-hole", "--grid", *grid]
    command += ["--iterations", str(iterations), "--workers", str(workers), "--out", str(out), "--quiet"]
    start = time.perf_counter()
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL)
    peaks: dict[int, float] = {}
    while process.poll() is None:  # sample the process tree's high-water marks
        for pid in descendants(process.pid):
            if pid != process.pid:
                peaks[pid] = max(peaks.get(pid, 0.0), high_water_mib(pid))
        time.sleep(0.25)
    wall = time.perf_counter() - start
    if process.returncode:
        raise SystemExit(f"the sweep failed with exit code {process.returncode}")
    return wall, json.loads((out / "sweep.json").read_text()), max(peaks.values(), default=0.0)


def rows(out: Path) -> list[dict[str, str]]:
    with (out / "results.csv").open() as handle:
        return [{k: v for k, v in row.items() if k != "seconds"} for row in csv.DictReader(handle)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--iterations", type=int, default=16)
    parser.add_argument("--memory-settings", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=2, help="runs per worker count; the shortest counts")
    parser.add_argument("--only", choices=("speed", "memory"), help="run one part only")
    args = parser.parse_args()
    print(f"cores: {os.cpu_count()}, load average before: {', '.join(f'{v:.2f}' for v in os.getloadavg())}")
    print(f"parallel capacity now (2 CPU-bound processes against 1; 2.0 = two idle cores): {parallel_capacity():.2f}")
    grid = ["beta=0.5,0.75", "R=2,3", "contact_threshold=0,3"]
    walls: dict[int, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        if args.only != "memory":
            for repeat in range(args.repeats):  # interleaved; the least disturbed (shortest) run counts
                for workers in (1, 2):
                    out = Path(tmp) / f"speed_{workers}_{repeat}"
                    wall, meta, _ = sweep(out, grid, args.iterations, workers)
                    walls[workers] = min(walls.get(workers, math.inf), wall)
                    print(
                        f"speed, 8 settings x {args.iterations} iterations, --workers {workers}: {wall:.1f} s wall "
                        f"(settings {meta['seconds']:.1f} s, on {meta['worker_cpu_seconds'] / meta['seconds']:.2f} "
                        f"cores on average); peak RSS per worker {meta['worker_peak_rss_MiB']} MiB"
                    )
            same = rows(Path(tmp) / "speed_1_0") == rows(Path(tmp) / "speed_2_0")
            print(f"rows with 1 and 2 workers identical (all columns but seconds): {same}")
        if args.only != "speed":
            side = max(1, round(math.sqrt(args.memory_settings)))
            out = Path(tmp) / "memory"
            wall, meta, largest = sweep(out, [f"beta=0.2:1.5:{side}", f"R=1:4:{side}"], 2, 2)
            print(
                f"memory, {side * side} settings x 2 iterations, --workers 2: {wall:.1f} s wall; peak RSS per worker "
                f"{meta['worker_peak_rss_MiB']} MiB (limit 1024); largest VmHWM below the sweep's process "
                f"(/proc, sampled every 0.25 s) {largest:.0f} MiB"
            )
    print(f"load average after: {', '.join(f'{v:.2f}' for v in os.getloadavg())}")
    print(f"parallel capacity after: {parallel_capacity():.2f}")
    if walls:
        print(f"shortest wall times: --workers 1 {walls[1]:.1f} s, --workers 2 {walls[2]:.1f} s")
        print(f"speed-up 1 -> 2 workers: {walls[1] / walls[2]:.2f}x (target >= 1.8)")


if __name__ == "__main__":
    main()
