"""Cost of one learning update of every law on a 10 s, 1 kHz trial, against the time to simulate that trial.

The updates run on ilckit's compiled learning kernels (``ilckit.kernels``); the "numpy" column
times the same update on the reference code (numpy and scipy, ``kernels.reference()``).

Cartesian laws run on a free-space Panda impedance point-to-point trial, joint laws on the
RA605 computed-torque + DOB trial of the joint-tracking scenario (both 10 001 samples, one
physics step per period, the cheapest plants, so the strictest comparison). Simulation is the
whole ``run_trial`` call (backend ``auto``). A law's first update after ``reset`` includes what
it does once per session (Q/L ILC and norm-optimal ILC identify their models from the first
trial); the per-iteration update is every later one. Times are the fastest of ``--repeats``.
For scale, the Cartesian rows also give the update against a peg-in-hole trial of the same
length (contact, 2 physics substeps: the scenario the IRLC paper's laws learn on), timed per
period on the scenario's 6 s demonstration. The identification runs ``least_squares``, whose
small dense products go through BLAS: like the ``ilckit`` command, this benchmark runs OpenBLAS
on one thread unless ``OPENBLAS_NUM_THREADS`` is set (its threads only wait on each other here;
see the line printed first).

    python benchmarks/update_cost.py [--repeats 20] [--seconds 10] [--laws irlc,ilc,...]
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the ilckit command; before numpy loads

import numpy as np  # noqa: E402

from ilckit import kernels
from ilckit.control import CartesianImpedance
from ilckit.learning import LearningLaw, make_law
from ilckit.model import NominalModel
from ilckit.references import POINT_TO_POINT_DISPLACEMENT, point_to_point
from ilckit.robots import get_robot
from ilckit.runner import run_trial
from ilckit.scenarios import peg_in_hole
from ilckit.scenarios.joint_tracking import JointTracking
from ilckit.sim.plant import Plant
from ilckit.sim.typical import typical_mismatch
from ilckit.trial import Trial

TARGET_PERCENT = 1.0
R_PAPER = (2.5, 2.5, 2.5, 0.92, 0.92, 0.92)


def best(function: Callable[[], object], repeats: int) -> float:
    """Fastest of ``repeats`` calls [s]."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)


def trials(seconds: float, repeats: int) -> dict[str, tuple[Trial, float, object]]:
    """{"cartesian" | "joint": (trial, seconds to simulate it, controller)}."""
    robot = get_robot("panda")
    model = NominalModel(robot)
    position, rotation = model.pose(robot.q_home)
    reference = point_to_point(position, rotation, np.array(POINT_TO_POINT_DISPLACEMENT), seconds, 1e-3)
    plant = Plant(robot, mismatch=typical_mismatch(robot, 0))
    impedance = CartesianImpedance(model)
    task = JointTracking(duration=seconds)
    joint_plant, computed_torque = task.plant(), task.controller(dob=True)
    out: dict[str, tuple[Trial, float, object]] = {}
    for kind, (p, c, r) in {
        "cartesian": (plant, impedance, reference),
        "joint": (joint_plant, computed_torque, task.reference),
    }.items():
        trial = run_trial(p, c, r, progress=False)
        out[kind] = (trial, best(lambda p=p, c=c, r=r: run_trial(p, c, r, progress=False), repeats), c)
    return out


def laws(joint_controller: object) -> list[tuple[str, str, Callable[[], LearningLaw]]]:
    """(label, trial kind, factory) of every law, configured as ``ilckit learn`` configures it."""
    c = joint_controller
    gains = {"kp": c.kp, "kd": c.kd, "dt": c.dt}  # type: ignore[attr-defined]
    return [
        ("irlc", "cartesian", lambda: make_law("irlc", r_gain=R_PAPER)),
        ("ilc (Q/L)", "cartesian", lambda: make_law("ilc", model="identified+paper")),
        ("ctrl-ilc", "joint", lambda: make_law("ctrl-ilc", **gains)),
        ("cmd-ilc", "joint", lambda: make_law("cmd-ilc", **gains)),
        ("p-ilc reference", "cartesian", lambda: make_law("p-ilc")),
        ("pd-ilc reference", "cartesian", lambda: make_law("pd-ilc")),
        ("p-ilc offset", "joint", lambda: make_law("p-ilc", target="offset")),
        ("pd-ilc offset", "joint", lambda: make_law("pd-ilc", target="offset")),
        ("norm-optimal reference", "cartesian", lambda: make_law("norm-optimal")),
        (
            "norm-optimal feedforward",
            "joint",
            lambda: make_law("norm-optimal", target="feedforward", joint_gains=(c.kp, c.kd, c.dt)),  # type: ignore[attr-defined]
        ),
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--laws", default="", help="comma-separated labels' first words, e.g. irlc,ilc (default all)")
    args = parser.parse_args()
    recorded = trials(args.seconds, 3)
    chosen = [w.strip() for w in args.laws.split(",") if w.strip()]
    print(f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', '(unset: one thread per core)')}")
    for kind, (trial, sim, _) in recorded.items():
        backend = trial.metadata["backend"]
        print(f"simulate {kind:9s} trial: {1e3 * sim:7.1f} ms ({len(trial.t)} samples, {backend} loop)")
    peg = peg_in_hole()
    peg_period = best(lambda: run_trial(peg.plant, peg.controller, peg.desired, q0=peg.q0, progress=False), 2)
    peg_sim = peg_period / len(peg.desired.t) * len(recorded["cartesian"][0].t)
    print(f"simulate peg-in-hole trial of the same length: {1e3 * peg_sim:7.1f} ms (from its 6 s demonstration)")
    print()
    header = (
        f"{'law':26s} {'trial':9s} {'first update':>13s} {'numpy':>9s} {'update':>9s} {'update/sim':>10s}  target"
        f"  {'vs peg-in-hole':>14s}"
    )
    print(header)
    print("-" * len(header))
    summary = []
    for label, kind, factory in laws(recorded["joint"][2]):
        if chosen and label.split()[0] not in chosen:
            continue
        trial, sim, _ = recorded[kind]
        law = factory()
        first = best(lambda law=law, trial=trial: (law.reset(), law.update(trial)), 1)
        update = best(lambda law=law, trial=trial: law.update(trial), args.repeats)
        reference_law = factory()
        with kernels.reference():
            reference_law.update(trial)
            numpy = best(lambda law=reference_law, trial=trial: law.update(trial), max(3, args.repeats // 4))
        percent = 100 * update / sim
        verdict = "met" if percent < TARGET_PERCENT else "MISSED"
        peg_percent = f"{100 * update / peg_sim:12.2f} %" if kind == "cartesian" else ""
        print(
            f"{label:26s} {kind:9s} {1e3 * first:10.2f} ms {1e3 * numpy:6.2f} ms {1e3 * update:6.2f} ms"
            f" {percent:9.2f} %  {verdict:6s}  {peg_percent}"
        )
        summary.append(f"{label} {percent:.2f} %")
    print("(first update: the first after reset, with what a law does once per session, e.g. identification;")
    print(" numpy: the same update on the reference code, without the compiled kernels)")
    print()
    print(f"per-iteration update / simulation (target < {TARGET_PERCENT:g} %): " + ", ".join(summary))


if __name__ == "__main__":
    main()
