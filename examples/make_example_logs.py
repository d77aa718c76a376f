"""Regenerate the example logs in examples/logs/: trials of a simulated robot, recorded as a real setup records them.

- ``panda_trial_000.csv``: a Panda in Cartesian impedance following the demonstration (a 3 s
  point-to-point move) as is: iteration 0, no ``cmd_*`` columns. 500 Hz, the measured pose,
  the desired pose, 7 joints (joint 7 held at pi/2), joint velocities and torques, and the
  external wrench. ``panda_trial_000.mcap``: the same trial as a ROS 2 bag (Franka state with
  O_T_EE, equilibrium_pose and the desired pose).
- ``panda_trial_001.csv``: the next trial, run with the reference that
  ``ilckit update --method irlc --log panda_trial_000.csv --config gains.toml --robot panda``
  writes (the ``init-config`` gains), interpolated to the 1 kHz control period by the "robot".
- ``ra605_trial_000.csv``: an RA605 under computed torque + DOB following a 2 s joint
  sinusoid mixture, 1 kHz (``t, qd1..qd6, q1..q6``): iteration 0 of the joint-space laws.

    python examples/make_example_logs.py [--out examples/logs]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import tempfile
from pathlib import Path

import numpy as np

from ilckit import cli
from ilckit.control import CartesianImpedance, ComputedTorque, DisturbanceObserver
from ilckit.io.bag import BagTopics, write_cartesian_bag
from ilckit.io.csv_log import write_joint_log
from ilckit.io.resample import resample_poses
from ilckit.io.trial_log import POSE_COLUMNS, WRENCH_COLUMNS
from ilckit.model import NominalModel
from ilckit.references import POINT_TO_POINT_DISPLACEMENT, CartesianReference, point_to_point, sinusoid_mixture
from ilckit.robots import get_robot
from ilckit.runner import run_trial
from ilckit.sim.plant import Plant
from ilckit.sim.typical import typical_mismatch
from ilckit.trial import Trial

EVERY = 2  # log every 2nd control period: 500 Hz


def as_logged(trial: Trial) -> Trial:
    """Every EVERY-th sample, with the Panda's 7th joint (locked in the model at pi/2) added back."""
    arrays = {k: v[::EVERY] for k, v in trial.arrays.items() if len(v) == len(trial.t)}
    for name, value in (("q", np.pi / 2), ("qd", 0.0), ("tau", 0.0)):
        arrays[name] = np.column_stack([arrays[name], np.full(len(arrays["t"]), value)])
    return Trial(arrays=arrays, metadata=dict(trial.metadata))


def write_log(trial: Trial, path: Path, *, commanded: bool) -> None:
    """The columns a real setup records: no twist (the Panda reports joint velocities)."""
    columns = {"t": trial.t}
    prefixes = (("", "pose"), ("ref_", "ref_pose")) + ((("cmd_", "cmd_pose"),) if commanded else ())
    for prefix, name in prefixes:
        columns.update({f"{prefix}{c}": trial[name][:, i] for i, c in enumerate(POSE_COLUMNS)})
    for prefix, name in (("q", "q"), ("dq", "qd"), ("tau", "tau")):
        columns.update({f"{prefix}{j + 1}": trial[name][:, j] for j in range(trial[name].shape[1])})
    columns.update({c: trial["wrench_ext"][:, i] for i, c in enumerate(WRENCH_COLUMNS)})
    table = np.column_stack(list(columns.values()))
    lines = [",".join(columns)] + [",".join(f"{v:.12g}" for v in row) for row in table]
    path.write_text("\n".join(lines) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default=str(Path(__file__).parent / "logs"))
    out = Path(parser.parse_args().out)
    out.mkdir(parents=True, exist_ok=True)

    panda = get_robot("panda")
    model = NominalModel(panda)
    position, rotation = model.pose(panda.q_home)
    desired = point_to_point(position, rotation, np.array(POINT_TO_POINT_DISPLACEMENT), 3.0, 1e-3)
    controller = CartesianImpedance(model)
    trial0 = as_logged(run_trial(Plant(panda, mismatch=typical_mismatch(panda, 0)), controller, desired))
    write_log(trial0, out / "panda_trial_000.csv", commanded=False)
    (out / "panda_trial_000.mcap").unlink(missing_ok=True)
    write_cartesian_bag(trial0, out / "panda_trial_000.mcap", twist=False)  # a Franka state has dq, no twist
    # the same trial as franka_ros2 records it: the nested FrankaRobotState on its broadcaster's topic
    (out / "panda_trial_000_franka_ros2.mcap").unlink(missing_ok=True)
    ros2 = BagTopics(pose=None)
    write_cartesian_bag(trial0, out / "panda_trial_000_franka_ros2.mcap", ros2, layout="franka_ros2", twist=False)

    with tempfile.TemporaryDirectory() as tmp, contextlib.redirect_stdout(io.StringIO()) as text:
        assert cli.main(["init-config", "--method", "irlc"]) == 0
        config = Path(tmp) / "gains.toml"
        config.write_text(text.getvalue())
        next_ref = Path(tmp) / "next_001.csv"
        argv = ["--log", str(out / "panda_trial_000.csv"), "--config", str(config), "--out", str(next_ref)]
        assert cli.main(["update", "--method", "irlc", *argv, "--robot", "panda"]) == 0
        table = np.loadtxt(next_ref, delimiter=",", skiprows=1)
    # the robot's controller interpolates the 500 Hz reference to its 1 kHz control period
    streamed = resample_poses(table[:, 0], table[:, 1:], desired.t)
    reference = CartesianReference.from_poses(desired.t, streamed)
    trial1 = as_logged(run_trial(Plant(panda, mismatch=typical_mismatch(panda, 0)), controller, reference))
    trial1.arrays["ref_pose"] = trial0["ref_pose"]
    trial1.arrays["cmd_pose"] = table[:, 1:]
    write_log(trial1, out / "panda_trial_001.csv", commanded=True)

    ra605 = get_robot("ra605")
    joint = run_trial(
        Plant(ra605, mismatch=typical_mismatch(ra605, 0)),
        ComputedTorque(NominalModel(ra605), dob=DisturbanceObserver()),
        sinusoid_mixture(ra605.q_home, 2.0, 1e-3),
    )
    path = write_joint_log(joint, out / "ra605_trial_000.csv")
    header, *rows = path.read_text().splitlines()
    keep = [i for i, name in enumerate(header.split(",")) if name == "t" or name[:1] == "q"]  # t, qd*, q*
    lines = [",".join(header.split(",")[i] for i in keep)]
    lines += [",".join(f"{float(row.split(',')[i]):.12g}" for i in keep) for row in rows]
    path.write_text("\n".join(lines) + "\n")
    for file in sorted(out.iterdir()):
        print(f"{file}  {file.stat().st_size / 1e3:.0f} kB")


if __name__ == "__main__":
    main()
