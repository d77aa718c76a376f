"""``ilckit update --out NEXT.bag``: a ROS 1 bag for franka_ros, read back by rosbags and by a reader of the format."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pytest

from ilckit import cli
from ilckit.control import CartesianImpedance
from ilckit.io.bag import BagTopics, write_cartesian_bag
from ilckit.learning import IRLC
from ilckit.references import POINT_TO_POINT_DISPLACEMENT, point_to_point
from ilckit.runner import run_trial
from ilckit.sim.plant import Plant
from ilckit.sim.typical import typical_mismatch

PAPER = {"beta": 0.5, "r_gain": [2.5] * 3 + [0.92] * 3}


def read_bag_v2(path: Path) -> dict[str, list[tuple[int, dict[str, bytes], bytes]]]:
    """An independent ROS 1 bag reader, from the format's specification (ROS wiki, Bags/Format/2.0).

    A bag is ``#ROSBAG V2.0\\n`` then records: header length (uint32), header fields (each a uint32
    length and ``name=value``), data length (uint32), data. ``op`` 0x02 is a message (``conn``,
    ``time``), 0x05 a chunk (``compression`` none: its data holds records), 0x07 a connection
    (``conn``, ``topic``; its data is a header with ``type``, ``md5sum``, ``message_definition``).
    Returns, per topic, (time [ns], the connection's fields, the message's bytes) in file order.
    """
    blob = path.read_bytes()
    assert blob.startswith(b"#ROSBAG V2.0\n")

    def records(data: bytes, offset: int):  # type: ignore[no-untyped-def]
        while offset < len(data):
            (header_len,) = struct.unpack_from("<I", data, offset)
            fields, at = {}, offset + 4
            while at < offset + 4 + header_len:
                (field_len,) = struct.unpack_from("<I", data, at)
                name, _, value = data[at + 4 : at + 4 + field_len].partition(b"=")
                fields[name.decode()] = value
                at += 4 + field_len
            (data_len,) = struct.unpack_from("<I", data, at)
            yield fields, data[at + 4 : at + 4 + data_len]
            offset = at + 4 + data_len

    def fields_of(data: bytes) -> dict[str, bytes]:
        out, at = {}, 0
        while at < len(data):
            (n,) = struct.unpack_from("<I", data, at)
            name, _, value = data[at + 4 : at + 4 + n].partition(b"=")
            out[name.decode()] = value
            at += 4 + n
        return out

    connections: dict[int, tuple[str, dict[str, bytes]]] = {}
    messages: dict[str, list[tuple[int, dict[str, bytes], bytes]]] = {}

    def visit(fields: dict[str, bytes], data: bytes) -> None:
        op = fields["op"][0]
        if op == 0x05:
            assert fields["compression"] == b"none"
            for inner in records(data, 0):
                visit(*inner)
        elif op == 0x07:
            conn = struct.unpack("<I", fields["conn"])[0]
            connections[conn] = (fields["topic"].decode(), fields_of(data))
        elif op == 0x02:
            conn = struct.unpack("<I", fields["conn"])[0]
            sec, nsec = struct.unpack("<II", fields["time"])
            topic, info = connections[conn]
            messages.setdefault(topic, []).append((sec * 1_000_000_000 + nsec, info, data))

    for fields, data in records(blob, len(b"#ROSBAG V2.0\n")):
        visit(fields, data)
    return messages


def pose_stamped_v1(data: bytes) -> tuple[int, int, str, np.ndarray]:
    """ROS 1 serialization of geometry_msgs/PoseStamped: Header (uint32 seq, time, string frame_id), 7 float64."""
    seq, sec, nsec, n = struct.unpack_from("<IIII", data, 0)
    frame = data[16 : 16 + n].decode()
    values = np.array(struct.unpack_from("<7d", data, 16 + n))
    assert len(data) == 16 + n + 56
    return seq, sec * 1_000_000_000 + nsec, frame, values


@pytest.fixture()
def trial(panda, panda_model):
    position, rotation = panda_model.pose(panda.q_home)
    desired = point_to_point(position, rotation, np.array(POINT_TO_POINT_DISPLACEMENT), 1.0, 1e-3, hold=0.2)
    return run_trial(Plant(panda, mismatch=typical_mismatch(panda, 0)), CartesianImpedance(panda_model), desired)


def test_update_writes_a_ros1_bag_for_franka_ros(trial, tmp_path, capsys) -> None:
    from rosbags.rosbag1 import Reader
    from rosbags.typesys import Stores, get_typestore

    capsys.readouterr()
    assert cli.main(["init-config", "--method", "irlc"]) == 0
    config = tmp_path / "gains.toml"
    config.write_text(capsys.readouterr()[0])
    log = write_cartesian_bag(trial, tmp_path / "trial.mcap")
    out = tmp_path / "ros1" / "next_001.bag"
    argv = ["update", "--method", "irlc", "--log", str(log), "--config", str(config), "--out", str(out), "--json",
            "--controller", "franka_ros"]  # fmt: skip
    assert cli.main(argv) == 0
    summary = json.loads(capsys.readouterr()[0])
    assert not any("franka_ros2-jazzy" in w for w in summary["warnings"])
    expected = IRLC(**PAPER).update(trial).reference.poses
    stamp0 = 1_700_000_000_000_000_000  # the trial's own time base, as write_cartesian_bag stamps it
    # rosbags' ROS 1 reader
    typestore = get_typestore(Stores.ROS1_NOETIC)
    with Reader(out) as reader:
        topics = {c.topic: c for c in reader.connections}
        assert set(topics) == {BagTopics().cmd, BagTopics().desired}
        assert topics[BagTopics().cmd].msgtype == "geometry_msgs/msg/PoseStamped"
        written = [
            typestore.deserialize_ros1(raw, c.msgtype) for c, _, raw in reader.messages([topics[BagTopics().cmd]])
        ]
    poses = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z, m.pose.orientation.x,
                       m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w] for m in written])  # fmt: skip
    np.testing.assert_allclose(poses[:, :3], expected[:, :3], atol=1e-9)
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", poses[:, 3:], expected[:, 3:])), 1.0, atol=1e-9)
    # the independent reader: the same messages, ROS 1's serialization decoded by hand
    messages = read_bag_v2(out)
    cmd = messages[BagTopics().cmd]
    assert len(cmd) == len(trial.t) and len(messages[BagTopics().desired]) == len(trial.t)
    assert cmd[0][1]["type"] == b"geometry_msgs/PoseStamped" and len(cmd[0][1]["md5sum"]) == 32
    decoded = [pose_stamped_v1(data) for _, _, data in cmd]
    np.testing.assert_array_equal([d[3] for d in decoded], poses)
    assert [d[0] for d in decoded] == list(range(len(trial.t)))  # header seq
    stamps = np.array([d[1] for d in decoded])
    np.testing.assert_array_equal(stamps, [t for t, _, _ in cmd])  # record time = header stamp
    np.testing.assert_allclose((stamps - stamp0) * 1e-9, trial.t, atol=1e-9)
    assert {d[2] for d in decoded} == {"panda_link0"}
    desired = np.array([pose_stamped_v1(data)[3] for _, _, data in messages[BagTopics().desired]])
    np.testing.assert_allclose(desired[:, :3], trial["ref_pose"][:, :3], atol=1e-12)
    sidecar = json.loads(out.with_suffix(".json").read_text())
    assert sidecar["state"]["file"] == "next_001.bag" and sidecar["state"]["topic"] == BagTopics().cmd
    # the state continues from the ROS 1 bag: the next call reads the correction back from it
    log_csv = tmp_path / "trial.csv"
    from ilckit.io.csv_log import write_cartesian_log

    write_cartesian_log(trial, log_csv)
    argv = ["update", "--method", "irlc", "--log", str(log_csv), "--config", str(config), "--out",
            str(tmp_path / "next_002.bag"), "--state", str(out.with_suffix(".json")), "--json"]  # fmt: skip
    assert cli.main(argv) == 0


def test_streaming_into_jazzys_example_is_warned_and_a_joint_law_refuses_the_flag(trial, tmp_path, capsys) -> None:
    from ilckit.io.csv_log import write_cartesian_log

    capsys.readouterr()
    assert cli.main(["init-config", "--method", "irlc"]) == 0
    config = tmp_path / "gains.toml"
    config.write_text(capsys.readouterr()[0])
    log = write_cartesian_log(trial, tmp_path / "trial.csv")
    argv = ["update", "--method", "irlc", "--log", str(log), "--config", str(config), "--out", str(tmp_path / "n.mcap"),
            "--controller", "franka_ros2-jazzy", "--json"]  # fmt: skip
    assert cli.main(argv) == 0
    warnings = json.loads(capsys.readouterr()[0])["warnings"]
    assert warnings[0].startswith("franka_ros2-jazzy: the published cartesian_impedance_example_controller writes")
    assert "franka_ros2-stream" in warnings[0]
    argv = ["update", "--method", "irlc", "--log", str(log), "--config", str(config), "--out", str(tmp_path / "m.mcap"),
            "--controller", "franka_ros", "--json"]  # a ROS 1 controller, a ROS 2 bag: said  # fmt: skip
    assert cli.main(argv) == 0
    warnings = json.loads(capsys.readouterr()[0])["warnings"]
    assert warnings[0] == (
        "--controller franka_ros runs on ROS 1, --out writes a ROS 2 MCAP: write .bag (rosbag play), "
        "or bridge the topic"
    )
    assert cli.main(["init-config", "--method", "cmd-ilc"]) == 0
    (tmp_path / "j.toml").write_text(capsys.readouterr()[0])
    argv = ["update", "--method", "cmd-ilc", "--log", str(log), "--config", str(tmp_path / "j.toml"), "--out",
            str(tmp_path / "r.csv"), "--controller", "franka_ros"]  # fmt: skip
    assert cli.main(argv) == 2
    assert "--controller applies to the Cartesian laws" in capsys.readouterr()[1]
