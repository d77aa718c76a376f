"""Cost per 1 ms control period: a closed-loop Panda impedance trial against bare mujoco.mj_step.

Both run in this process on the same compiled model (free space, same substeps).
The closed loop is the whole ``run_trial`` call (controller, sensors, recording and
the post-processing of pose, twist and wrench) divided by its number of periods.

    python benchmarks/step_cost.py [--seconds 5] [--substeps 1] [--repeats 3]
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

from ilckit.control import CartesianImpedance
from ilckit.model import NominalModel
from ilckit.references import POINT_TO_POINT_DISPLACEMENT, point_to_point
from ilckit.robots import get_robot, typical_mismatch
from ilckit.runner import run_trial
from ilckit.sim.plant import Plant


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--substeps", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    robot = get_robot("panda")
    model = NominalModel(robot)
    position, rotation = model.pose(robot.q_home)
    reference = point_to_point(position, rotation, np.array(POINT_TO_POINT_DISPLACEMENT), args.seconds, 1e-3)
    periods = len(reference.t)
    plant = Plant(robot, mismatch=typical_mismatch(robot, 0), substeps=args.substeps)
    controller = CartesianImpedance(model)

    loop, bare = [], []
    for _ in range(args.repeats):
        start = time.perf_counter()
        run_trial(plant, controller, reference, progress=False)
        loop.append((time.perf_counter() - start) / periods)
        plant.reset(robot.q_home)
        m, d = plant.model, plant.data
        start = time.perf_counter()
        for _ in range(periods * args.substeps):
            mujoco.mj_step(m, d)
        bare.append((time.perf_counter() - start) / periods)
    loop_us, bare_us = 1e6 * min(loop), 1e6 * min(bare)
    print(f"control periods per trial : {periods} ({args.substeps} physics substep(s) each)")
    print(f"closed loop (run_trial)   : {loop_us:7.2f} us per period")
    print(f"bare mujoco.mj_step       : {bare_us:7.2f} us per period")
    print(f"ratio closed loop / bare  : {loop_us / bare_us:.2f}")


if __name__ == "__main__":
    main()
