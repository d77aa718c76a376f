"""Closed-loop cost per control period against bare mujoco.mj_step on the same plant, four scenarios.

- ``peg``: the Panda impedance trial of the peg-in-hole scenario, contact included (6 s, 2 physics
  substeps per period, sigmoid joint friction); target ratio <= 1.3.
- ``snap``: the snap-fit scenario's trial, contact with the latch pawls, whose slide joints
  follow the robot's in the MuJoCo model (6 s, 2 substeps); target <= 1.3.
- ``free``: a free-space Panda impedance point-to-point trial (1 substep); target <= 1.3.
- ``franka``, ``franka-jazzy``, ``franka-stream``: franka_example_controllers' Cartesian impedance
  example on the 7-joint Panda (``panda7``, its typical mismatch) as franka_ros, franka_ros2 jazzy
  (its demo target) and the franka_ros2 fork ship it, the same point-to-point move (1 substep);
  target <= 1.3.
- ``ra605``: the RA605 computed-torque + DOB trial of the joint-tracking scenario, with its
  torque noise (1 substep); target <= 1.3.

The closed loop is the whole ``run_trial`` call (controller, sensors, recording and the
post-processing of pose, twist and wrench), backend ``auto``. The bare run replays that
trial's physics: the MuJoCo data is reset to the trial's initial state and, before every
``mj_step``, the ``ctrl`` and ``qfrc_applied`` the trial used at that physics step (torque,
noise, friction) are copied in, so the bare physics goes through the same contacts. The
replay is checked against the trial's recorded joints, and the cost of the copies (the same
loop without ``mj_step``) is subtracted. Times are the fastest of ``--repeats``, closed loop
and bare run alternating. The compiled loop calls ``mj_step`` from C++, without the Python
binding's cost per call (about 1 us); the last column compares against bare physics without it
too: the call cost is measured as ``mj_step`` called once per step minus one
``mj_step(m, d, nstep)`` over the same 1000 steps (same start, the first inputs held, so the
same physics).

    python benchmarks/closed_loop.py [--scenario all|peg|snap|free|franka|franka-jazzy|franka-stream|ra605] [--repeats 5] [--seconds 5]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from collections.abc import Callable

import mujoco
import numpy as np

from ilckit.control import CartesianImpedance, FrankaExampleImpedance
from ilckit.control.base import Controller
from ilckit.model import NominalModel
from ilckit.references import POINT_TO_POINT_DISPLACEMENT, CartesianReference, JointReference, point_to_point
from ilckit.robots import get_robot
from ilckit.runner import initial_configuration, run_trial
from ilckit.scenarios import peg_in_hole
from ilckit.scenarios.joint_tracking import JointTracking
from ilckit.scenarios.snap_fit import snap_fit
from ilckit.sim.plant import Plant
from ilckit.sim.typical import typical_mismatch
from ilckit.trial import Trial

TARGETS = {"peg": 1.3, "snap": 1.3, "free": 1.3, "franka": 1.3, "franka-jazzy": 1.3, "franka-stream": 1.3, "ra605": 1.3}
PROFILE = {"franka": "franka_ros", "franka-jazzy": "franka_ros2-jazzy", "franka-stream": "franka_ros2-stream"}


@dataclasses.dataclass
class Case:
    """One benchmarked trial set-up."""

    name: str
    plant: Plant
    controller: Controller
    reference: CartesianReference | JointReference
    q0: np.ndarray


@dataclasses.dataclass
class Replay:
    """The physics inputs of one trial, per MuJoCo step."""

    ctrl: np.ndarray  # (steps, nu)
    applied: np.ndarray  # (steps, nv) qfrc_applied
    contacts: np.ndarray  # (steps,) d.ncon after the step
    deviation: float  # max |qpos - q_true| over the periods [rad]


def build(name: str, seconds: float) -> Case:
    """The plant, controller, reference and start of one scenario."""
    if name in ("peg", "snap"):
        s = peg_in_hole() if name == "peg" else snap_fit()
        return Case(name, s.plant, s.controller, s.desired, np.asarray(s.q0))
    if name == "free" or name in PROFILE:
        robot = get_robot("panda" if name == "free" else "panda7")
        model = NominalModel(robot)
        position, rotation = model.pose(robot.q_home)
        reference = point_to_point(position, rotation, np.array(POINT_TO_POINT_DISPLACEMENT), seconds, 1e-3)
        plant = Plant(robot, mismatch=typical_mismatch(robot, 0))
        controller = CartesianImpedance(model) if name == "free" else FrankaExampleImpedance(model, profile=PROFILE[name])
        return Case(name, plant, controller, reference, initial_configuration(model, reference))
    task = JointTracking(duration=seconds)
    reference = task.reference
    return Case(name, task.plant(), task.controller(dob=True), reference, np.array(reference.q[0]))


def record(case: Case, trial: Trial, rng_state: dict) -> Replay:
    """Step the plant open loop with the trial's torques and record what every mj_step saw."""
    plant = case.plant
    plant._rng.bit_generator.state = rng_state  # the trial's noise
    plant.reset(case.q0, periods=len(trial.t))
    ctrl, applied, contacts = [], [], []
    real_step = mujoco.mj_step

    def recording_step(m: mujoco.MjModel, d: mujoco.MjData) -> None:
        ctrl.append(d.ctrl.copy())
        applied.append(d.qfrc_applied.copy())
        real_step(m, d)
        contacts.append(d.ncon)

    deviation = 0.0
    mujoco.mj_step = recording_step  # Plant.step looks it up at every call
    try:
        for k, tau in enumerate(trial["tau"]):
            deviation = max(deviation, float(np.abs(plant.q_true - trial["q_true"][k]).max()))
            plant.step(tau, k)
    finally:
        mujoco.mj_step = real_step
    return Replay(np.array(ctrl), np.array(applied), np.array(contacts), deviation)


def bare(case: Case, replay: Replay, *, physics: bool = True) -> tuple[float, int]:
    """Seconds of the replay loop (without mj_step if not ``physics``) and the contacts it saw."""
    plant = case.plant
    plant.reset(case.q0)
    m, d = plant.model, plant.data
    ctrl_view, applied_view = d.ctrl, d.qfrc_applied
    ctrl, applied = list(replay.ctrl), list(replay.applied)
    step = mujoco.mj_step if physics else lambda m, d: None
    contacts = 0
    start = time.perf_counter()
    for k in range(len(ctrl)):
        ctrl_view[:] = ctrl[k]
        applied_view[:] = applied[k]
        step(m, d)
        contacts += d.ncon
    return time.perf_counter() - start, contacts


def call_overhead(case: Case, replay: Replay, repeats: int) -> float:
    """Seconds per ``mujoco.mj_step`` call spent in the Python binding rather than in the physics."""
    plant = case.plant
    m, d = plant.model, plant.data
    steps = min(len(replay.ctrl), 1000)  # short: held inputs would drive the robot away over a whole trial
    single, batched = [], []
    for _ in range(repeats):
        for times, batch in ((single, False), (batched, True)):
            plant.reset(case.q0)
            d.ctrl[:], d.qfrc_applied[:] = replay.ctrl[0], replay.applied[0]
            start = time.perf_counter()
            if batch:
                mujoco.mj_step(m, d, nstep=steps)
            else:
                for _ in range(steps):
                    mujoco.mj_step(m, d)
            times.append(time.perf_counter() - start)
    return max(min(single) - min(batched), 0.0) / steps


def measure(case: Case, repeats: int) -> dict[str, object]:
    """Closed loop and bare replay per control period [us], the ratio and what the bare run saw."""
    plant = case.plant
    loop, replay_times, harness = [], [], []
    replay: Replay | None = None
    trial: Trial | None = None
    for _ in range(repeats):
        rng_state = plant._rng.bit_generator.state
        start = time.perf_counter()
        trial = run_trial(plant, case.controller, case.reference, q0=case.q0, progress=False)
        loop.append(time.perf_counter() - start)
        if replay is None:
            replay = record(case, trial, rng_state)
        elapsed, contacts = bare(case, replay)
        replay_times.append(elapsed)
        harness.append(bare(case, replay, physics=False)[0])
    assert replay is not None and trial is not None
    periods = len(trial.t)
    loop_us = 1e6 * min(loop) / periods
    replay_us = 1e6 * min(replay_times) / periods
    harness_us = 1e6 * min(harness) / periods
    bare_us = replay_us - harness_us
    call_us = 1e6 * call_overhead(case, replay, 3 * repeats) * plant.substeps
    force = float(np.linalg.norm(trial["wrench_ext"][:, :3], axis=1).max())
    return {
        "name": case.name,
        "backend": trial.metadata["backend"],
        "periods": periods,
        "substeps": plant.substeps,
        "loop_us": loop_us,
        "replay_us": replay_us,
        "harness_us": harness_us,
        "bare_us": bare_us,
        "ratio": loop_us / bare_us,
        "call_us": call_us,
        "ratio_no_call": loop_us / (bare_us - call_us),
        "contacts": contacts,
        "contact_steps": int(np.count_nonzero(replay.contacts)),
        "steps": len(replay.contacts),
        "deviation": replay.deviation,
        "peak_force": force,
    }


def table(rows: list[dict[str, object]], columns: list[tuple[str, str, Callable[[object], str]]]) -> str:
    """A plain-text table of ``rows`` with (header, key, format) columns."""
    cells = [[head for head, _, _ in columns]] + [[fmt(row[key]) for _, key, fmt in columns] for row in rows]
    widths = [max(len(c[i]) for c in cells) for i in range(len(columns))]
    return "\n".join("  ".join(c.rjust(w) for c, w in zip(line, widths, strict=True)) for line in cells)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", choices=("all", *TARGETS), default="all")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument(
        "--seconds", type=float, default=5.0, help="trial length of free and ra605 [s] (peg, snap: 6 s)"
    )
    args = parser.parse_args()
    names = list(TARGETS) if args.scenario == "all" else [args.scenario]
    rows = [measure(build(name, args.seconds), args.repeats) for name in names]
    us = "{:.2f}".format
    print(
        table(
            rows,
            [
                ("scenario", "name", str),
                ("backend", "backend", str),
                ("periods", "periods", str),
                ("substeps", "substeps", str),
                ("closed loop [us]", "loop_us", us),
                ("bare replay [us]", "replay_us", us),
                ("copies [us]", "harness_us", us),
                ("bare mj_step [us]", "bare_us", us),
                ("ratio", "ratio", "{:.2f}".format),
                ("Python calls [us]", "call_us", us),
                ("ratio without them", "ratio_no_call", "{:.2f}".format),
            ],
        )
    )
    print("(per control period; bare mj_step = bare replay - copies of ctrl and qfrc_applied; Python calls: the")
    print(" binding's cost of the mj_step calls in it, which the compiled loop does not pay)")
    print()
    print(
        table(
            rows,
            [
                ("scenario", "name", str),
                ("physics steps", "steps", str),
                ("steps in contact", "contact_steps", str),
                ("contacts seen (bare)", "contacts", str),
                ("peak |F_ext| [N]", "peak_force", "{:.1f}".format),
                ("replay vs trial max |dq| [rad]", "deviation", "{:.1e}".format),
            ],
        )
    )
    print()
    summary = ", ".join(
        f"{row['name']} {row['ratio']:.2f} ({'<=' if row['ratio'] <= TARGETS[row['name']] else '>'}"  # type: ignore[operator]
        f" {TARGETS[row['name']]} {'met' if row['ratio'] <= TARGETS[row['name']] else 'MISSED'})"  # type: ignore[operator]
        for row in rows
    )
    strict = ", ".join(f"{row['name']} {row['ratio_no_call']:.2f}" for row in rows)
    print(f"ratio closed loop / bare mj_step: {summary}; without the binding's call cost: {strict}")


if __name__ == "__main__":
    main()
