"""Memory of a learning session: peak RSS and the most trials alive at once, 10 iterations of a 10 s trial.

IRLC on the free-space Panda point-to-point move (1 kHz, so 10 001 samples a trial), in memory
(no run directory). Trials alive are counted at every ``Trial`` created (the only moment the
count grows); peak RSS is ``resource.getrusage(RUSAGE_SELF).ru_maxrss``, read once the plant,
the controller and one warm-up trial exist and again after the session.

    python benchmarks/session_memory.py [--iterations 10] [--seconds 10]
"""

from __future__ import annotations

import argparse
import resource
import time
import weakref

import numpy as np

from ilckit.control import CartesianImpedance
from ilckit.learning.irlc import IRLC
from ilckit.model import NominalModel
from ilckit.references import POINT_TO_POINT_DISPLACEMENT, point_to_point
from ilckit.robots import get_robot
from ilckit.runner import run_trial
from ilckit.session import Session, StopRules
from ilckit.sim.plant import Plant
from ilckit.sim.typical import typical_mismatch
from ilckit.trial import Trial

R_PAPER = (2.5, 2.5, 2.5, 0.92, 0.92, 0.92)


def peak_rss_mb() -> float:
    """Peak resident set size of this process so far [MB] (Linux reports kB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--iterations", type=int, default=10)
    parser.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args()

    robot = get_robot("panda")
    model = NominalModel(robot)
    position, rotation = model.pose(robot.q_home)
    desired = point_to_point(position, rotation, np.array(POINT_TO_POINT_DISPLACEMENT), args.seconds, 1e-3)
    plant = Plant(robot, mismatch=typical_mismatch(robot, 0))
    controller = CartesianImpedance(model)
    warm_up = run_trial(plant, controller, desired, progress=False)
    trial_mb = sum(a.nbytes for a in warm_up.arrays.values()) / 2**20
    del warm_up
    baseline = peak_rss_mb()

    live, peak = [0], [0]
    init = Trial.__init__

    def counting_init(self: Trial, *a: object, **kw: object) -> None:
        init(self, *a, **kw)
        live[0] += 1
        weakref.finalize(self, lambda: live.__setitem__(0, live[0] - 1))
        peak[0] = max(peak[0], live[0])

    Trial.__init__ = counting_init  # type: ignore[method-assign]
    law = IRLC(beta=0.5, r_gain=R_PAPER)
    session = Session(plant, controller, law, desired, rules=StopRules(max_iterations=args.iterations))
    start = time.perf_counter()
    result = session.run()
    elapsed = time.perf_counter() - start
    Trial.__init__ = init  # type: ignore[method-assign]
    after = peak_rss_mb()

    samples = len(desired.t)
    print(f"session                     : {len(result.rows)} iterations of {samples} samples, {elapsed:.2f} s")
    print(f"arrays of one trial         : {trial_mb:7.1f} MB")
    print(f"peak RSS before the session : {baseline:7.1f} MB (imports, models, plant, one warm-up trial)")
    print(f"peak RSS after the session  : {after:7.1f} MB (+{after - baseline:.1f} MB)")
    print(f"growth in trial sizes       : {(after - baseline) / trial_mb:7.2f}")
    print(f"trials created / alive now  : {len(result.rows)} / {live[0]}")
    print(f"most trials alive at once   : {peak[0]} (target <= 2: {'met' if peak[0] <= 2 else 'MISSED'})")


if __name__ == "__main__":
    main()
