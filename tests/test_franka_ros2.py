"""Franka logs as the robot's stacks record them: franka_ros (ROS 1) and franka_ros2's flat and nested layouts.

Bags are written through rosbags with each layout's message definitions; every field ilckit reads
must come back as written, and every setting that needs a signal the log lacks is refused.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ilckit import cli
from ilckit.control import CartesianImpedance
from ilckit.io.bag import BagTopics, read_cartesian_bag, write_bag, write_cartesian_bag
from ilckit.io.bag.schema import FRANKA_ROBOT_STATE, FRANKA_STATE_TOPICS, franka_types, new_typestore
from ilckit.io.bag.writer import message
from ilckit.io.csv_log import write_cartesian_log
from ilckit.learning import IRLC
from ilckit.references import POINT_TO_POINT_DISPLACEMENT, point_to_point
from ilckit.runner import run_trial
from ilckit.sim.plant import Plant

LAYOUTS = ("franka_ros", "franka_ros2", "franka_ros2_flat")
ILCKIT = str(Path(sys.executable).parent / "ilckit")
PUSH = np.array([0.0, 0.0, -8.0, 0.0, 0.0, 0.0])  # [N]: pressed down for a while, as in a contact


@pytest.fixture(scope="module")
def pressed():
    """A Panda trial pushed down with 8 N from 0.3 s to 0.8 s (the wrench estimate sees it)."""
    from ilckit.model import NominalModel
    from ilckit.robots import get_robot

    panda = get_robot("panda")
    model = NominalModel(panda)
    position, rotation = model.pose(panda.q_home)
    desired = point_to_point(position, rotation, np.array(POINT_TO_POINT_DISPLACEMENT), 1.0, 1e-3, hold=0.2)
    return run_trial(
        Plant(panda), CartesianImpedance(model), desired, wrench=lambda t: PUSH if 0.3 <= t < 0.8 else None
    )


def irlc_config(tmp_path: Path, capsys, extra: str = "") -> Path:
    capsys.readouterr()
    assert cli.main(["init-config", "--method", "irlc"]) == 0
    path = tmp_path / "gains.toml"
    text = capsys.readouterr()[0]
    path.write_text(text.replace('# contact_mode = "leak"', extra) if extra else text)
    return path


def run_ilckit(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([ILCKIT, *args], capture_output=True, text=True, timeout=300, check=False)


@pytest.mark.parametrize("layout", LAYOUTS)
def test_every_field_read_is_what_was_written(pressed, tmp_path, layout: str) -> None:
    """Pose, q, dq, tau_J and the base-frame external wrench of each layout, to 1e-12; the topic found by itself."""
    bag = write_cartesian_bag(
        pressed, tmp_path / "trial.mcap", BagTopics(pose=None), layout=layout, arm="fr3", frame_id="fr3_link0"
    )
    log = read_cartesian_bag(bag)  # no pose topic given: franka_ros's, else franka_ros2's
    trial = log.trial
    np.testing.assert_allclose(trial.t, pressed.t, atol=1e-9, rtol=0)  # nanosecond stamps
    np.testing.assert_allclose(trial["pose"][:, :3], pressed["pose"][:, :3], atol=1e-12, rtol=0)
    dots = np.abs(np.einsum("ij,ij->i", trial["pose"][:, 3:], pressed["pose"][:, 3:]))
    np.testing.assert_allclose(dots, 1.0, atol=1e-12)
    n = pressed["q"].shape[1]  # the paper's Panda: 6 joints, the 7th locked (written as 0)
    for name in ("q", "qd", "tau"):
        assert trial[name].shape == (len(pressed.t), 7)
        np.testing.assert_allclose(trial[name][:, :n], pressed[name], atol=1e-12, rtol=0, err_msg=name)
        locked = np.pi / 2 if name == "q" else 0.0  # joint 7 at its locked position, at rest
        assert np.all(trial[name][:, n:] == locked)
    np.testing.assert_allclose(trial["wrench_ext"], pressed["wrench_ext"], atol=1e-12, rtol=0)
    assert np.abs(trial["wrench_ext"][:, 2]).max() > 7.0 and trial.metadata["has_wrench"]
    topic = list(FRANKA_STATE_TOPICS)[1 if layout.startswith("franka_ros2") else 0]
    assert any(f"measured state: topic '{topic}'" in w for w in log.warnings)
    assert trial.metadata["frame_id"] == "fr3_link0"


def nested_bag(path: Path, names: list[str], q: np.ndarray, *, wrench: bool = True) -> Path:
    """A hand-made franka_ros2 bag: nested states whose JointState lists ``names`` with positions ``q``."""
    typestore = new_typestore()
    typestore.register(franka_types("franka_ros2"))
    types = typestore.types
    vector = types["geometry_msgs/msg/Vector3"]
    states, commands = [], []
    for k, row in enumerate(q):
        ns = 1_000_000_000 + k * 1_000_000
        header = types["std_msgs/msg/Header"](
            stamp=types["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9), frame_id="fr3_link0"
        )
        pose = types["geometry_msgs/msg/PoseStamped"](
            header=header,
            pose=types["geometry_msgs/msg/Pose"](
                position=types["geometry_msgs/msg/Point"](x=0.3 + 1e-4 * k, y=0.0, z=0.5),
                orientation=types["geometry_msgs/msg/Quaternion"](x=1.0, y=0.0, z=0.0, w=0.0),
            ),
        )
        joints = message(typestore, "sensor_msgs/msg/JointState", header=header, name=names, position=row.copy())
        force = types["geometry_msgs/msg/Wrench"](
            force=vector(x=0.0, y=0.0, z=-8.0 * wrench), torque=vector(x=0.0, y=0.0, z=0.0)
        )
        state = message(
            typestore, FRANKA_ROBOT_STATE, header=header, measured_joint_state=joints, o_t_ee=pose,
            o_f_ext_hat_k=types["geometry_msgs/msg/WrenchStamped"](header=header, wrench=force),
        )  # fmt: skip
        states.append((ns, state))
        commands.append((ns, pose))
    topics = BagTopics()
    messages = {
        list(FRANKA_STATE_TOPICS)[1]: (FRANKA_ROBOT_STATE, states),
        topics.cmd: ("geometry_msgs/msg/PoseStamped", commands),
        "/camera/image_raw/compressed_not_recorded": ("geometry_msgs/msg/PoseStamped", commands[:2]),
    }
    return write_bag(path, messages, typestore)


def test_joints_are_taken_by_name_and_a_foreign_set_is_refused(tmp_path) -> None:
    rng = np.random.default_rng(3)
    q = rng.normal(size=(6, 7))
    order = [3, 0, 6, 1, 5, 2, 4]  # as a JointState may list them
    bag = nested_bag(tmp_path / "shuffled.mcap", [f"fr3_joint{j + 1}" for j in order], q[:, order])
    log = read_cartesian_bag(bag)
    np.testing.assert_array_equal(log.trial["q"], q)
    assert any("bag topics not used: /camera/image_raw/compressed_not_recorded" in w for w in log.warnings)
    # another arm's names: refused in a real process, naming both sets, nothing written
    bag = nested_bag(tmp_path / "ur.mcap", [f"ur_joint{j}" for j in range(1, 8)], q)
    out = tmp_path / "next.csv"
    config = tmp_path / "gains.toml"
    assert cli.main(["init-config", "--method", "irlc"]) == 0
    done = run_ilckit("init-config", "--method", "irlc")
    config.write_text(done.stdout)
    done = run_ilckit("update", "--method", "irlc", "--log", str(bag), "--config", str(config), "--out", str(out))
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert "ur_joint1" in done.stderr and "panda_joint1, " in done.stderr and "fr3_joint1, " in done.stderr
    assert not out.exists() and not out.with_suffix(".json").exists()


def test_a_bag_with_neither_state_topic_names_both(pressed, tmp_path) -> None:
    bag = write_cartesian_bag(pressed, tmp_path / "poses.mcap", BagTopics(pose="/robot/pose"), layout="pose")
    with pytest.raises(Exception, match="none of the Franka robot-state topics") as info:
        read_cartesian_bag(bag)
    assert all(topic in str(info.value) for topic in FRANKA_STATE_TOPICS) and "--pose-topic" in str(info.value)


def test_a_contact_aware_update_from_a_franka_ros2_bag_is_the_in_process_law(pressed, tmp_path, capsys) -> None:
    """The wrench reaches the law: where the robot pressed with 8 N the correction freezes, as in-process."""
    bag = write_cartesian_bag(pressed, tmp_path / "trial.mcap", BagTopics(pose=None), layout="franka_ros2")
    config = irlc_config(tmp_path, capsys, "contact_threshold = 3.0")
    out = tmp_path / "next.csv"
    argv = ["update", "--method", "irlc", "--log", str(bag), "--config", str(config), "--out", str(out), "--json"]
    capsys.readouterr()
    assert cli.main(argv) == 0
    summary = json.loads(capsys.readouterr()[0])
    assert any("franka_ros2's franka_robot_state_broadcaster" in w for w in summary["warnings"])
    law = IRLC(beta=0.5, r_gain=[2.5] * 3 + [0.92] * 3, contact_threshold=3.0)
    expected = law.update(pressed).reference.poses
    written = np.loadtxt(out, delimiter=",", skiprows=1)
    np.testing.assert_allclose(written[:, 1:4], expected[:, :3], atol=1e-9, rtol=0)
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", written[:, 4:], expected[:, 3:])), 1.0, atol=1e-9)
    # and it matters: the same law blind to the wrench moves the pressed rows
    blind = IRLC(beta=0.5, r_gain=[2.5] * 3 + [0.92] * 3).update(pressed).reference.poses
    pressed_rows = np.abs(pressed["wrench_ext"][:, 2]) > 3.0
    assert pressed_rows.sum() > 400
    assert np.abs(blind[pressed_rows, :3] - expected[pressed_rows, :3]).max() > 1e-3


def test_settings_that_need_a_missing_signal_are_refused(pressed, tmp_path, capsys) -> None:
    """contact_threshold without a wrench (CSV and bag), in a real process: exit 2, one line, nothing written."""
    config = irlc_config(tmp_path, capsys, "contact_threshold = 3.0")
    header, *rows = write_cartesian_log(pressed, tmp_path / "full.csv").read_text().splitlines()
    keep = [i for i, name in enumerate(header.split(",")) if name not in ("fx", "fy", "fz", "mx", "my", "mz")]
    csv = tmp_path / "no_wrench.csv"
    csv.write_text("\n".join(",".join(r.split(",")[i] for i in keep) for r in [header, *rows]) + "\n")
    poses = write_cartesian_bag(pressed, tmp_path / "poses.mcap", BagTopics(pose="/robot/pose"), layout="pose")
    for log, extra, named in (
        (csv, [], "no fx, fy, fz, mx, my, mz columns"),
        (poses, ["--pose-topic", "/robot/pose"], "topic '/robot/pose' carries no external wrench"),
    ):
        out = tmp_path / "next.csv"
        done = run_ilckit(
            "update", "--method", "irlc", "--log", str(log), "--config", str(config), "--out", str(out), *extra
        )
        assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
        assert (
            "[irlc].contact_threshold = 3 N needs the measured external wrench" in done.stderr and named in done.stderr
        )
        assert not out.exists() and not out.with_suffix(".json").exists()


def test_unused_csv_columns_are_named(pressed, tmp_path) -> None:
    from ilckit.io.csv_log import read_cartesian_log

    header, *rows = write_cartesian_log(pressed, tmp_path / "full.csv").read_text().splitlines()
    log = tmp_path / "extra.csv"
    log.write_text("\n".join([header + ",gripper_width,temperature", *(r + ",0.04,31.5" for r in rows)]) + "\n")
    assert "columns not used: gripper_width, temperature" in read_cartesian_log(log).warnings


def test_the_output_frame_follows_the_input(pressed, tmp_path, capsys) -> None:
    """An MCAP output names the input bag's base frame (fr3_link0) unless --frame-id says otherwise."""
    from rosbags.highlevel import AnyReader

    bag = write_cartesian_bag(pressed, tmp_path / "trial.mcap", BagTopics(pose=None), layout="franka_ros2",
                              frame_id="fr3_link0")  # fmt: skip
    config = irlc_config(tmp_path, capsys)
    for extra, frame in (([], "fr3_link0"), (["--frame-id", "world"], "world")):
        out = tmp_path / f"next_{frame}.mcap"
        argv = ["update", "--method", "irlc", "--log", str(bag), "--config", str(config), "--out", str(out)]
        assert cli.main([*argv, *extra]) == 0
        with AnyReader([out]) as reader:
            (connection, _, raw), *_ = reader.messages(
                connections=[c for c in reader.connections if c.topic == BagTopics().cmd]
            )
            assert reader.deserialize(raw, connection.msgtype).header.frame_id == frame


def test_panda7_conditions_along_seven_logged_joints(tmp_path, capsys) -> None:
    """--robot panda7 on the shipped franka_ros2 bag: Theorem III.1 along its 7 joints (operational-space
    dynamics); on a log without joints the redundant arm's conditions are refused, in a real process."""
    root = Path(__file__).resolve().parent.parent / "examples" / "logs"
    config = irlc_config(tmp_path, capsys)
    base = ["update", "--method", "irlc", "--config", str(config), "--json"]
    capsys.readouterr()
    bag = root / "panda_trial_000_franka_ros2.mcap"
    assert cli.main([*base, "--log", str(bag), "--robot", "panda7", "--out", str(tmp_path / "a.csv")]) == 0
    seven = json.loads(capsys.readouterr()[0])["conditions"]
    assert cli.main([*base, "--log", str(bag), "--robot", "panda", "--out", str(tmp_path / "b.csv")]) == 0
    six = json.loads(capsys.readouterr()[0])["conditions"]
    assert seven["from"] == six["from"] == "logged joints" and seven["robot"] == "panda7"
    # a seventh joint lowers the TCP's apparent inertia: the admissible beta is not the 6-joint arm's
    assert 0 < seven["beta_max"] < 10 and seven["beta_max"] != pytest.approx(six["beta_max"], rel=1e-3)
    header, *rows = (root / "panda_trial_000.csv").read_text().splitlines()
    keep = [i for i, name in enumerate(header.split(",")) if not (name[:1] == "q" and name[1:].isdigit())]
    no_joints = tmp_path / "no_joints.csv"
    no_joints.write_text("\n".join(",".join(r.split(",")[i] for i in keep) for r in [header, *rows]) + "\n")
    out = tmp_path / "c.csv"
    done = run_ilckit(*base, "--log", str(no_joints), "--robot", "panda7", "--out", str(out))
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert "--robot panda7 has 7 joints: its conditions need the logged joints" in done.stderr and not out.exists()


def test_a_franka_states_unused_fields_are_named(pressed, tmp_path) -> None:
    """Nothing a bag carries is dropped silently: the state's fields ilckit does not read are listed."""
    bag = write_cartesian_bag(pressed, tmp_path / "trial.mcap", BagTopics(pose=None), layout="franka_ros2")
    (note,) = [w for w in read_cartesian_bag(bag).warnings if "fields not used" in w]
    assert "tau_ext_hat_filtered" in note and "desired_joint_state" in note and "o_t_ee_d" in note
    listed = note.split("not used:")[1]
    assert "measured_joint_state" not in listed and "o_f_ext_hat_k" not in listed
    assert "ROBOT_MODE" not in listed and "robot_mode" in listed  # constants are not data; the mode field is
    bag = write_cartesian_bag(pressed, tmp_path / "ros1.mcap")  # the subset of FrankaState ilckit writes: all read
    assert not [w for w in read_cartesian_bag(bag).warnings if "fields not used" in w]
