"""IRLC through each Franka stack's published example controller: the README's findings table.

The calibrated peg-in-hole on the 7-joint Panda (``peg_in_hole(arm="panda7")``), ilckit's
recommended IRLC settings with the controller's own K and D, 9 iterations, plant seeds 0-4.
Each row changes one thing against the row it names. Per seed: the first successful iteration,
the successes kept (of 9), the peak contact force, and the first iteration whose trial a real
Franka's collision reflex would have stopped (the profile's stack's thresholds; the paper's
controller on a Panda: franka_ros's), with the time in that trial.

    python examples/panda7_franka_profiles.py [--seeds 5] [--iterations 9] [--workers 2]
"""

from __future__ import annotations

import argparse
from multiprocessing import Pool

from ilckit.gains import PAPER_DAMPING, PAPER_STIFFNESS
from ilckit.learning import IRLC
from ilckit.learning.irlc import RECOMMENDED_SETTINGS
from ilckit.scenarios import peg_in_hole
from ilckit.session import Session, StopRules

PAPER = {"stiffness": PAPER_STIFFNESS, "damping": PAPER_DAMPING}
NO_PATH = {"delta_tau_max": None, "command_cutoff_hz": None, "torque_rate_limit": None}
#: (label, controller, scenario options, profile changes)
ROWS = [
    ("the paper's impedance (eq. 8)", "impedance", {}, {}),
    ("franka_ros as published (200 / 10, k_ns 0.5, gain ramp, 100 Hz low-pass, rate limits)", "franka_ros", {}, {}),
    ("franka_ros with the paper's K and D", "franka_ros", PAPER, {}),
    ("franka_ros with nullspace stiffness 20 (its header's value)", "franka_ros", {},
     {"nullspace_stiffness": 20.0}),
    ("franka_ros with an exact projector (lambda 0)", "franka_ros", {}, {"pinv_damping": 0.0}),
    ("franka_ros without its torque path (no rate limits, no low-pass)", "franka_ros", {}, NO_PATH),
    ("franka_ros without its filter (a = 1: pose and gains at their targets from the second period)", "franka_ros",
     {}, {"filter_params": 1.0}),
    ("franka_ros2-jazzy as published (its demo arc; the stream at 500 Hz)", "franka_ros2-jazzy", {}, {}),
    ("franka_ros2-stream (jazzy without updateMotionTarget: 150 / 10, k_ns 20)", "franka_ros2-stream", {}, {}),
    ("franka_ros2-stream with an exact projector (lambda 0)", "franka_ros2-stream", {}, {"pinv_damping": 0.0}),
]  # fmt: skip


def run(job: tuple[int, int, int]) -> tuple[int, int, dict[str, object]]:
    """One row's session on one seed."""
    row, seed, iterations = job
    _, controller, options, changes = ROWS[row]
    scenario = peg_in_hole(seed=seed, arm="panda7", controller=controller, controller_options=changes, **options)
    c = scenario.controller
    law = IRLC(c.stiffness, c.damping, **RECOMMENDED_SETTINGS)  # type: ignore[attr-defined]
    rules = StopRules(max_iterations=iterations, success=scenario.success)
    result = Session(scenario.plant, c, law, scenario.desired, rules=rules, q0=scenario.q0).run()
    rows = result.rows
    first = next((r["iteration"] for r in rows if r["success"]), None)
    reflex = next(((r["iteration"], r["reflex_t_s"]) for r in rows if r.get("reflex")), None)
    return row, seed, {
        "first": first,
        "kept": sum(bool(r["success"]) for r in rows),
        "peak": max(float(r["peak_contact_force_N"]) for r in rows),
        "reflex": reflex,
    }


def main() -> None:
    """Run every row on every seed and print the Markdown table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--iterations", type=int, default=9)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    jobs = [(row, seed, args.iterations) for row in range(len(ROWS)) for seed in range(args.seeds)]
    with Pool(args.workers) as pool:
        results = {(row, seed): out for row, seed, out in pool.imap_unordered(run, jobs)}
    print("| controller on `panda7` | first success (seeds) | successes kept (of 9) | peak force per seed [N] |"
          " reflex: first iteration (t [s]) per seed |")  # fmt: skip
    print("| --- | --- | --- | --- | --- |")
    for row, (label, *_) in enumerate(ROWS):
        cells = [results[(row, seed)] for seed in range(args.seeds)]
        first = ", ".join("none" if c["first"] is None else str(c["first"]) for c in cells)
        kept = ", ".join(str(c["kept"]) for c in cells)
        peak = ", ".join(f"{c['peak']:.0f}" for c in cells)
        reflex = ", ".join("-" if c["reflex"] is None else f"{c['reflex'][0]} ({c['reflex'][1]:.2f})" for c in cells)
        print(f"| {label} | {first} | {kept} | {peak} | {reflex} |")


if __name__ == "__main__":
    main()
