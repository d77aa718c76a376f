"""The next reference as a ROS 1 bag, for ``rosbag play`` into franka_ros's example controller.

franka_ros (ROS 1) cannot receive ROS 2 topics without a bridge, so its users get a ROS 1 bag
(format 2.0, written by rosbags' ROS 1 writer): ``geometry_msgs/PoseStamped`` on the
example's ``/cartesian_impedance_example_controller/equilibrium_pose`` and the desired pose on
``/ilckit/desired_pose``, stamped (header and record time) on the trial's time base.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from ilckit.errors import ConfigError
from ilckit.io.bag.schema import FRAME_ID, POSE_STAMPED, BagTopics


def ros1_typestore():  # type: ignore[no-untyped-def]
    """A fresh rosbags typestore of ROS 1 Noetic's messages."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS1_NOETIC)


def _pose_stamped(types, seq: int, ns: int, pose: np.ndarray, frame_id: str):  # type: ignore[no-untyped-def]
    stamp = types["builtin_interfaces/msg/Time"](sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))
    header = types["std_msgs/msg/Header"](seq=seq, stamp=stamp, frame_id=frame_id)
    return types[POSE_STAMPED](
        header=header,
        pose=types["geometry_msgs/msg/Pose"](
            position=types["geometry_msgs/msg/Point"](x=float(pose[0]), y=float(pose[1]), z=float(pose[2])),
            orientation=types["geometry_msgs/msg/Quaternion"](
                x=float(pose[3]), y=float(pose[4]), z=float(pose[5]), w=float(pose[6])
            ),
        ),
    )


def write_reference_bag1(
    out: str | Path,
    t: np.ndarray,
    poses: np.ndarray,
    *,
    stamp0_ns: int = 0,
    topic: str = BagTopics.cmd,
    frame_id: str = FRAME_ID,
    desired: np.ndarray | None = None,
    desired_topic: str = BagTopics.desired,
) -> Path:
    """The poses (N, 7) as a ROS 1 bag on ``topic`` (``desired`` on ``desired_topic``), stamped ``stamp0_ns + t``.

    Written to a temporary file beside ``out`` and renamed, so a failure leaves nothing half-written.
    """
    from rosbags.rosbag1 import Writer

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    typestore = ros1_typestore()
    types = typestore.types
    t_ns = stamp0_ns + np.round(np.asarray(t) * 1e9).astype(np.int64)
    handle, scratch = tempfile.mkstemp(prefix=out.name, suffix=".tmp", dir=out.parent)
    os.close(handle)
    os.unlink(scratch)  # the writer creates the file itself
    try:
        with Writer(Path(scratch)) as writer:
            streams = [(topic, poses)] + ([] if desired is None else [(desired_topic, desired)])
            connections = [(writer.add_connection(name, POSE_STAMPED, typestore=typestore), values)
                           for name, values in streams]  # fmt: skip
            for k, ns in enumerate(t_ns):  # in time order, as a recorder writes them
                for connection, values in connections:
                    msg = _pose_stamped(types, k, int(ns), values[k], frame_id)
                    writer.write(connection, int(ns), typestore.serialize_ros1(msg, POSE_STAMPED))
        os.replace(scratch, out)
    finally:
        Path(scratch).unlink(missing_ok=True)
    return out


def read_poses_bag1(path: str | Path, topic: str) -> tuple[np.ndarray, np.ndarray]:
    """(t [s] from the first message, poses (N, 7)) of the PoseStamped on ``topic`` of a ROS 1 bag.

    Raises:
        ConfigError: The bag cannot be read or has no such topic.
    """
    from rosbags.rosbag1 import Reader, ReaderError

    typestore = ros1_typestore()
    try:
        with Reader(Path(path)) as reader:
            connections = [c for c in reader.connections if c.topic == topic]
            if not connections:
                raise ConfigError(
                    f"'{path}' has no topic {topic}; its topics: {sorted({c.topic for c in reader.connections})}"
                )
            stamps, poses = [], []
            for connection, _, raw in reader.messages(connections=connections):
                msg = typestore.deserialize_ros1(raw, connection.msgtype)
                stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
                p, q = msg.pose.position, msg.pose.orientation
                poses.append((p.x, p.y, p.z, q.x, q.y, q.z, q.w))
    except ReaderError as exc:
        raise ConfigError(f"'{path}' is not a readable ROS 1 bag ({exc})") from None
    t_ns = np.asarray(stamps, dtype=np.int64)
    return (t_ns - t_ns[0]) * 1e-9, np.asarray(poses, dtype=float)
