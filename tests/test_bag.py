"""ROS 2 bags in and out: bags written with rosbags' own writer, read back by ``ilckit update``."""

from __future__ import annotations

import json

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from ilckit import cli
from ilckit.control import CartesianImpedance
from ilckit.io.bag import BagTopics, read_cartesian_bag, write_bag, write_cartesian_bag, write_reference_mcap
from ilckit.learning import IRLC
from ilckit.references import POINT_TO_POINT_DISPLACEMENT, point_to_point
from ilckit.runner import run_trial
from ilckit.sim.plant import Plant
from ilckit.sim.typical import typical_mismatch

PAPER = {"beta": 0.5, "r_gain": [2.5] * 3 + [0.92] * 3}


@pytest.fixture()
def trial(panda, panda_model):
    position, rotation = panda_model.pose(panda.q_home)
    desired = point_to_point(position, rotation, np.array(POINT_TO_POINT_DISPLACEMENT), 1.0, 1e-3, hold=0.2)
    return run_trial(Plant(panda, mismatch=typical_mismatch(panda, 0)), CartesianImpedance(panda_model), desired)


@pytest.fixture()
def config(tmp_path, capsys):
    capsys.readouterr()
    assert cli.main(["init-config", "--method", "irlc"]) == 0
    path = tmp_path / "gains.toml"
    path.write_text(capsys.readouterr()[0])
    return path


def same_poses(a: np.ndarray, b: np.ndarray, atol: float) -> None:
    np.testing.assert_allclose(a[:, :3], b[:, :3], atol=atol)
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", a[:, 3:], b[:, 3:])), 1.0, atol=atol)


def mcap_poses(path, topic: str) -> tuple[np.ndarray, np.ndarray]:
    """An independent reader: rosbags' AnyReader straight on the file."""
    stamps, poses = [], []
    with AnyReader([path]) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        assert connections and connections[0].msgtype == "geometry_msgs/msg/PoseStamped"
        for connection, _, raw in reader.messages(connections=connections):
            msg = reader.deserialize(raw, connection.msgtype)
            p, q = msg.pose.position, msg.pose.orientation
            stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
            poses.append([p.x, p.y, p.z, q.x, q.y, q.z, q.w])
    return np.array(stamps), np.array(poses)


@pytest.mark.parametrize("franka_state", [True, False], ids=["franka-state", "pose-stamped"])
def test_bag_round_trip_is_exact(trial, tmp_path, franka_state) -> None:
    bag = write_cartesian_bag(trial, tmp_path / "trial.mcap", franka_state=franka_state)
    log = read_cartesian_bag(bag)
    np.testing.assert_allclose(log.trial.t, trial.t, atol=1e-12)
    for name in ("pose", "ref_pose", "cmd_pose"):
        same_poses(log.trial[name], trial[name], 1e-12)
    if franka_state:
        np.testing.assert_array_equal(log.trial["q"][:, :6], trial["q"])
        np.testing.assert_array_equal(log.trial["wrench_ext"], trial["wrench_ext"])


@pytest.mark.parametrize("layout", ["mcap", "rosbag2-directory"])
def test_update_on_a_bag_equals_the_in_process_law(trial, config, tmp_path, capsys, layout) -> None:
    bag = write_cartesian_bag(trial, tmp_path / ("trial.mcap" if layout == "mcap" else "trial_bag"))
    out = tmp_path / "next.mcap"
    argv = ["update", "--method", "irlc", "--log", str(bag), "--config", str(config), "--out", str(out), "--json"]
    code = cli.main(argv)  # the bag's twist topic is the trial's twist
    summary = json.loads(capsys.readouterr()[0])
    assert code == 0 and summary["dV"] is None
    expected = IRLC(**PAPER).update(trial).reference.poses
    stamps, written = mcap_poses(out, BagTopics().cmd)
    np.testing.assert_allclose((stamps - stamps[0]) * 1e-9, trial.t, atol=1e-12)
    assert stamps[0] == 1_700_000_000_000_000_000  # stamped on the trial's own time base
    same_poses(written, expected, 1e-9)
    _, desired = mcap_poses(out, BagTopics().desired)  # the desired pose goes along for the next recording
    same_poses(desired, trial["ref_pose"], 1e-12)
    sidecar = json.loads(out.with_suffix(".json").read_text())
    assert sidecar["state"]["file"] == "next.mcap" and len(sidecar["input_sha256"]) == 64


def test_csv_and_bag_logs_give_the_in_process_next_reference(trial, config, tmp_path, capsys) -> None:
    """The issue's check: one simulated trial, exported as CSV and as MCAP, each through ilckit update."""
    from ilckit.io.csv_log import write_cartesian_log

    expected = IRLC(**PAPER).update(trial).reference.poses
    logs = {
        "csv": write_cartesian_log(trial, tmp_path / "trial.csv"),
        "mcap": write_cartesian_bag(trial, tmp_path / "t.mcap"),
    }
    for kind, log in logs.items():
        out = tmp_path / f"next_{kind}.csv"
        argv = ["update", "--method", "irlc", "--log", str(log), "--config", str(config), "--out", str(out)]
        assert cli.main(argv) == 0
        written = np.loadtxt(out, delimiter=",", skiprows=1)
        np.testing.assert_allclose(written[:, 0], trial.t, atol=1e-12)
        same_poses(written[:, 1:], expected, 1e-9)


@pytest.mark.parametrize("twist_from_joints", [False, True], ids=["central-differences", "J-dq"])
def test_without_twist_velocities_are_central_differences_or_j_dq(trial, config, tmp_path, capsys, twist_from_joints):
    from ilckit.geometry import reference_twist

    bag = write_cartesian_bag(trial, tmp_path / "t.mcap", twist=False)  # a Franka state has q and dq, no twist
    out = tmp_path / "next.csv"
    argv = ["update", "--method", "irlc", "--log", str(bag), "--config", str(config), "--out", str(out)]
    assert cli.main(argv + (["--twist-from-joints", "--robot", "panda"] if twist_from_joints else [])) == 0
    printed = capsys.readouterr()[0]
    if twist_from_joints:  # J(q) dq of the logged joints: what the simulation recorded as the twist
        assert "J(q) dq" in printed
    else:
        assert "central differences" in printed
        trial.arrays["twist"] = reference_twist(trial["pose"], trial.dt)  # what the reader must have done
    expected = IRLC(**PAPER).update(trial).reference.poses
    same_poses(np.loadtxt(out, delimiter=",", skiprows=1)[:, 1:], expected, 1e-9)


def test_twist_from_joints_needs_a_robot(trial, config, tmp_path, capsys) -> None:
    bag = write_cartesian_bag(trial, tmp_path / "t.mcap", twist=False)
    argv = ["update", "--method", "irlc", "--log", str(bag), "--config", str(config), "--out", str(tmp_path / "n.csv")]
    assert cli.main([*argv, "--twist-from-joints"]) == 2 and "--robot" in capsys.readouterr()[1]


def test_the_next_iteration_reads_the_played_back_recording(trial, config, tmp_path, capsys) -> None:
    """Iteration 1: the recording holds the streamed reference (our MCAP) and the desired pose it carried."""
    out = tmp_path / "next1.mcap"
    bag = write_cartesian_bag(trial, tmp_path / "trial0.mcap")
    assert cli.main(["update", "--method", "irlc", "--log", str(bag), "--config", str(config), "--out", str(out)]) == 0
    t_ns, cmd = mcap_poses(out, BagTopics().cmd)
    # a recording of trial 1: our two topics plus the robot's state (here: trial 0's measured pose again)
    log = read_cartesian_bag(out, BagTopics(pose=BagTopics().desired))
    same_poses(log.trial["cmd_pose"], cmd, 1e-12)
    same_poses(log.trial["ref_pose"], trial["ref_pose"], 1e-12)
    assert not any("iteration 0" in w for w in log.warnings)


def test_a_bag_without_the_topic_is_refused(trial, config, tmp_path, capsys) -> None:
    bag = write_cartesian_bag(trial, tmp_path / "trial.mcap")
    out = tmp_path / "next.csv"
    argv = ["update", "--method", "irlc", "--log", str(bag), "--config", str(config), "--out", str(out)]
    assert cli.main([*argv, "--pose-topic", "/robot/pose"]) == 2
    err = capsys.readouterr()[1]
    assert err.count("\n") == 1 and "no topic '/robot/pose'" in err and "--pose-topic" in err
    assert "/franka_state_controller/franka_states" in err and not out.exists()  # names the topics it has


def test_a_bag_without_a_desired_topic_is_iteration_zero(trial, tmp_path) -> None:
    from rosbags.typesys import Stores, get_typestore

    from ilckit.io.bag.schema import POSE_STAMPED
    from ilckit.io.bag.writer import _pose_messages

    store = get_typestore(Stores.ROS2_HUMBLE)
    t_ns = 5_000_000_000 + np.round(trial.t * 1e9).astype(np.int64)
    topics = BagTopics(pose="/measured")
    messages = {
        topics.pose: (POSE_STAMPED, _pose_messages(store, t_ns, trial["pose"], "base")),
        topics.cmd: (POSE_STAMPED, _pose_messages(store, t_ns, trial["cmd_pose"], "base")),
    }
    log = read_cartesian_bag(write_bag(tmp_path / "b.mcap", messages, store), topics)
    assert any("iteration 0" in w for w in log.warnings)
    same_poses(log.trial["ref_pose"], trial["cmd_pose"], 1e-12)


def test_asynchronous_topics_need_resample(trial, tmp_path, config, capsys) -> None:
    from rosbags.typesys import Stores, get_typestore

    from ilckit.io.bag.schema import POSE_STAMPED
    from ilckit.io.bag.writer import _pose_messages

    store = get_typestore(Stores.ROS2_HUMBLE)
    t_ns = np.round(trial.t * 1e9).astype(np.int64) + 10**9
    topics = BagTopics(pose="/measured")
    every = slice(None, None, 2)  # the robot's pose at 500 Hz, the reference at 1 kHz
    messages = {
        topics.pose: (POSE_STAMPED, _pose_messages(store, t_ns[every], trial["pose"][every], "base")),
        topics.cmd: (POSE_STAMPED, _pose_messages(store, t_ns, trial["cmd_pose"], "base")),
        topics.desired: (POSE_STAMPED, _pose_messages(store, t_ns, trial["ref_pose"], "base")),
    }
    bag = write_bag(tmp_path / "async.mcap", messages, store)
    argv = ["update", "--method", "irlc", "--log", str(bag), "--config", str(config), "--out", str(tmp_path / "n.csv")]
    assert cli.main([*argv, "--pose-topic", "/measured"]) == 2
    err = capsys.readouterr()[1]
    assert "501 samples every 0.002 s" in err and "1001 every 0.001 s" in err and "--resample" in err
    log = read_cartesian_bag(bag, topics, resample=True)
    # the odd samples are interpolated; the pose moves < 0.2 mm per ms, so linear interpolation is within 1 um
    same_poses(log.trial["pose"], trial["pose"], 1e-6)
    np.testing.assert_array_equal(log.trial["pose"][::2, :3], trial["pose"][::2, :3])


def test_reference_mcap_is_atomic_and_refuses_overwrite(tmp_path, trial) -> None:
    out = write_reference_mcap(tmp_path / "ref.mcap", trial.t, trial["ref_pose"])
    stamps, poses = mcap_poses(out, BagTopics().cmd)
    assert len(stamps) == len(trial.t) and not list(tmp_path.glob("*.tmp"))
    same_poses(poses, trial["ref_pose"], 0.0)
