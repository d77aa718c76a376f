"""IRLC on the Panda's free-space point-to-point move: the paper's law against the full error rate.

Runs 4 iterations of each on the typical plant (Gaz et al. friction, +-10 % masses) and
draws the TCP position error norm over time per iteration, side by side.

    python examples/panda_irlc_point_to_point.py [--out docs/irlc_paper_vs_full.png]
"""

import argparse
import tempfile

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ilckit.control import CartesianImpedance
from ilckit.learning import IRLC
from ilckit.model import NominalModel
from ilckit.references import POINT_TO_POINT_DISPLACEMENT, point_to_point
from ilckit.robots import get_robot
from ilckit.session import Session, StopRules
from ilckit.sim.plant import Plant
from ilckit.sim.typical import typical_mismatch
from ilckit.trial import Trial


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", default="irlc_paper_vs_full.png")
    parser.add_argument("--iterations", type=int, default=4)
    args = parser.parse_args()
    robot = get_robot("panda")
    model = NominalModel(robot)
    position, rotation = model.pose(robot.q_home)
    desired = point_to_point(position, rotation, np.array(POINT_TO_POINT_DISPLACEMENT), 4.0, 1e-3, hold=0.2, settle=1.8)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for ax, rate in zip(axes, ("paper", "full"), strict=True):
        law = IRLC(beta=0.5, r_gain=[2.5] * 3 + [0.92] * 3, error_rate=rate)
        with tempfile.TemporaryDirectory() as run_dir:
            plant = Plant(robot, mismatch=typical_mismatch(robot, 0))
            rules = StopRules(max_iterations=args.iterations)
            rows = Session(plant, CartesianImpedance(model), law, desired, rules=rules, out_dir=run_dir).run().rows
            trials = [Trial.load(f"{run_dir}/trial_{i:03d}.npz") for i in range(len(rows))]
        for i, trial in enumerate(trials):
            error = 1000 * np.linalg.norm(trial["ref_pose"][:, :3] - trial["pose"][:, :3], axis=1)
            ax.plot(
                trial.t,
                error,
                color=plt.cm.viridis(i / max(len(trials) - 1, 1)),
                label=f"iteration {i}: RMS {rows[i]['position_rms_mm']:.1f} mm, "
                f"final {rows[i]['final_position_error_mm']:.1f} mm",
            )
        ax.set(
            title="paper's law (e_dot = -xi_dot)" if rate == "paper" else "full error rate (e_dot = xi_dot_R - xi_dot)",
            xlabel="time [s]",
        )
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_ylabel("TCP position error norm [mm]")
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
