"""Writing ROS 2 bags: the next reference as MCAP PoseStamped messages, a Cartesian trial as a bag."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from ilckit.geometry import quat_to_matrix
from ilckit.io.bag.schema import (
    FRAME_ID,
    FRANKA_ROBOT_STATE,
    FRANKA_STATE,
    FRANKA_STATE_TOPICS,
    JOINT_NAME_SETS,
    LAYOUTS,
    POSE_STAMPED,
    TWIST_STAMPED,
    BagTopics,
    franka_types,
    new_typestore,
)
from ilckit.trial import CMD_POSE, POSE, QD, REF_POSE, TAU, TWIST, WRENCH_EXT, Q, Trial


def _header(types, ns: int, frame_id: str):  # type: ignore[no-untyped-def]
    """A std_msgs/Header stamped ``ns`` nanoseconds."""
    stamp = types["builtin_interfaces/msg/Time"](sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))
    return types["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id)


def _pose_messages(typestore, t_ns: np.ndarray, poses: np.ndarray, frame_id: str) -> list[tuple[int, object]]:  # type: ignore[no-untyped-def]
    types = typestore.types
    point, quaternion = types["geometry_msgs/msg/Point"], types["geometry_msgs/msg/Quaternion"]
    return [
        (
            int(ns),
            types[POSE_STAMPED](
                header=_header(types, ns, frame_id),
                pose=types["geometry_msgs/msg/Pose"](
                    position=point(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                    orientation=quaternion(x=float(p[3]), y=float(p[4]), z=float(p[5]), w=float(p[6])),
                ),
            ),
        )
        for ns, p in zip(t_ns, poses, strict=True)
    ]


def _twist_messages(typestore, t_ns: np.ndarray, twists: np.ndarray, frame_id: str) -> list[tuple[int, object]]:  # type: ignore[no-untyped-def]
    types = typestore.types
    vector = types["geometry_msgs/msg/Vector3"]
    return [
        (
            int(ns),
            types[TWIST_STAMPED](
                header=_header(types, ns, frame_id),
                twist=types["geometry_msgs/msg/Twist"](
                    linear=vector(x=float(v[0]), y=float(v[1]), z=float(v[2])),
                    angular=vector(x=float(v[3]), y=float(v[4]), z=float(v[5])),
                ),
            ),
        )
        for ns, v in zip(t_ns, twists, strict=True)
    ]


def write_bag(out: str | Path, messages: dict[str, tuple[str, list[tuple[int, object]]]], typestore) -> Path:  # type: ignore[no-untyped-def]
    """Write ``{topic: (msgtype, [(t_ns, msg), ...])}`` as one MCAP file (``out`` ends in .mcap) or a rosbag2 directory.

    The bag is written in a temporary directory next to ``out`` and moved into place, so a
    failure leaves nothing half-written.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    scratch = Path(tempfile.mkdtemp(prefix=out.name, suffix=".tmp", dir=out.parent))
    try:
        bag = scratch / "bag"
        with Writer(bag, version=8, storage_plugin=StoragePlugin.MCAP) as writer:
            for topic, (msgtype, items) in messages.items():
                connection = writer.add_connection(topic, msgtype, typestore=typestore)
                for ns, msg in items:
                    writer.write(connection, ns, typestore.serialize_cdr(msg, msgtype))
        if out.suffix == ".mcap":
            (mcap,) = bag.glob("*.mcap")
            os.replace(mcap, out)
        else:
            if out.exists():
                shutil.rmtree(out)
            os.replace(bag, out)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return out


def write_reference_mcap(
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
    """The next reference as PoseStamped messages on ``topic``, stamped ``stamp0_ns + t``.

    With ``desired`` (N, 7), the desired pose goes along on ``desired_topic``, so that a
    recording of the played-back reference has everything the next update needs.
    """
    typestore = new_typestore()
    t_ns = stamp0_ns + np.round(np.asarray(t) * 1e9).astype(np.int64)
    messages = {topic: (POSE_STAMPED, _pose_messages(typestore, t_ns, poses, frame_id))}
    if desired is not None:
        messages[desired_topic] = (POSE_STAMPED, _pose_messages(typestore, t_ns, desired, frame_id))
    return write_bag(out, messages, typestore)


def message(typestore, msgtype: str, **fields):  # type: ignore[no-untyped-def]
    """A ``msgtype`` message with the given ``fields`` and every other field zero, empty or false."""
    from rosbags.interfaces import Nodetype

    def default(kind, detail):  # type: ignore[no-untyped-def]
        if kind == Nodetype.NAME:
            return message(typestore, detail)
        if kind == Nodetype.BASE:
            return "" if detail[0] == "string" else False if detail[0] == "bool" else 0
        (inner_kind, inner), size = detail
        if inner_kind == Nodetype.BASE and inner[0] not in ("string", "bool"):
            return np.zeros(size if kind == Nodetype.ARRAY else 0, dtype=np.dtype(inner[0]))
        return [default(inner_kind, inner) for _ in range(size if kind == Nodetype.ARRAY else 0)]

    _, definitions = typestore.fielddefs[msgtype]
    values = {name: fields[name] if name in fields else default(*kind) for name, kind in definitions}
    return typestore.types[msgtype](**values)


def _column_major(pose: np.ndarray) -> np.ndarray:
    """Libfranka's O_T_EE: the 4x4 homogeneous transform of a pose, column-major (16,)."""
    matrix = np.eye(4)
    matrix[:3, :3] = quat_to_matrix(pose[3:])
    matrix[:3, 3] = pose[:3]
    return matrix.reshape(16, order="F").copy()


def _franka_states(typestore, layout: str, trial: Trial, t_ns: np.ndarray, frame_id: str, arm: str):  # type: ignore[no-untyped-def]
    """The measured state of every sample as the robot's stack records it (``layout``: see :data:`LAYOUTS`)."""
    typestore.register(franka_types(layout))
    types = typestore.types
    # a Franka state has 7 joints: a model with joint 7 locked is padded with its locked position, at rest
    q, qd, tau = (np.pad(trial[n], ((0, 0), (0, max(0, 7 - trial[n].shape[1])))) for n in (Q, QD, TAU))
    robot = trial.metadata.get("robot")
    locked = robot.get("locked", {}) if isinstance(robot, dict) else {}
    for j in range(trial[Q].shape[1], 7):
        q[:, j] = float(locked.get(f"{arm}_joint{j + 1}", locked.get(f"panda_joint{j + 1}", 0.0)))
    wrench = trial[WRENCH_EXT] if WRENCH_EXT in trial else np.zeros((len(trial.t), 6))
    vector = types["geometry_msgs/msg/Vector3"]
    items = []
    for k, ns in enumerate(t_ns):
        header = _header(types, ns, frame_id)
        if layout == "franka_ros":
            msg = message(
                typestore, FRANKA_STATE, header=header, q=q[k].copy(), dq=qd[k].copy(), tau_J=tau[k].copy(),
                O_F_ext_hat_K=wrench[k].copy(), O_T_EE=_column_major(trial[POSE][k]),
            )  # fmt: skip
        elif layout == "franka_ros2_flat":
            msg = message(
                typestore, FRANKA_ROBOT_STATE, header=header, q=q[k].copy(), dq=qd[k].copy(), tau_j=tau[k].copy(),
                o_f_ext_hat_k=wrench[k].copy(), o_t_ee=_column_major(trial[POSE][k]),
            )  # fmt: skip
        else:  # franka_ros2's nested FrankaRobotState
            joints = message(
                typestore, "sensor_msgs/msg/JointState", header=header, name=list(JOINT_NAME_SETS[arm]),
                position=q[k].copy(), velocity=qd[k].copy(), effort=tau[k].copy(),
            )  # fmt: skip
            f = wrench[k]
            force = types["geometry_msgs/msg/Wrench"](
                force=vector(x=float(f[0]), y=float(f[1]), z=float(f[2])),
                torque=vector(x=float(f[3]), y=float(f[4]), z=float(f[5])),
            )
            ((_, pose),) = _pose_messages(typestore, np.array([ns]), trial[POSE][k : k + 1], frame_id)
            msg = message(
                typestore, FRANKA_ROBOT_STATE, header=header, measured_joint_state=joints,
                o_f_ext_hat_k=types["geometry_msgs/msg/WrenchStamped"](header=header, wrench=force), o_t_ee=pose,
            )  # fmt: skip
        items.append((int(ns), msg))
    return FRANKA_ROBOT_STATE if layout != "franka_ros" else FRANKA_STATE, items


def write_cartesian_bag(
    trial: Trial,
    out: str | Path,
    topics: BagTopics = BagTopics(),  # noqa: B008 - a frozen dataclass
    *,
    franka_state: bool = True,
    layout: str | None = None,
    arm: str = "panda",
    twist: bool = True,
    stamp0_ns: int = 1_700_000_000_000_000_000,
    frame_id: str = FRAME_ID,
) -> Path:
    """Export a Cartesian trial as a bag a real setup would record (for tests and examples).

    The measured state goes on ``topics.pose`` in ``layout`` (default ``franka_ros``, or
    ``pose`` when ``franka_state`` is False; ``topics.pose`` None: the layout's own topic):

    - ``franka_ros``: franka_ros's FrankaState (O_T_EE column-major, q, dq, tau_J, O_F_ext_hat_K);
    - ``franka_ros2``: franka_ros2's nested FrankaRobotState (``measured_joint_state`` named
      ``{arm}_joint1..7``, ``o_f_ext_hat_k`` a WrenchStamped, ``o_t_ee`` a PoseStamped);
    - ``franka_ros2_flat``: its flat 2023 layout (libfranka's arrays);
    - ``pose``: PoseStamped.

    The commanded and the desired poses go as PoseStamped; with ``twist``, the measured twist
    as TwistStamped on ``topics.twist``.
    """
    layout = layout or ("franka_ros" if franka_state else "pose")
    if layout not in LAYOUTS:
        raise ValueError(f"layout {layout!r}: choose one of {', '.join(LAYOUTS)}")
    if topics.pose is None:
        default = list(FRANKA_STATE_TOPICS)[1 if layout.startswith("franka_ros2") else 0]
        topics = BagTopics(default, topics.cmd, topics.desired, topics.twist)
    typestore = new_typestore()
    t_ns = stamp0_ns + np.round(trial.t * 1e9).astype(np.int64)
    messages = {
        topics.cmd: (POSE_STAMPED, _pose_messages(typestore, t_ns, trial[CMD_POSE], frame_id)),
        topics.desired: (POSE_STAMPED, _pose_messages(typestore, t_ns, trial[REF_POSE], frame_id)),
    }
    if twist and TWIST in trial:
        messages[topics.twist] = (TWIST_STAMPED, _twist_messages(typestore, t_ns, trial[TWIST], frame_id))
    if layout == "pose":
        messages[topics.pose] = (POSE_STAMPED, _pose_messages(typestore, t_ns, trial[POSE], frame_id))
    else:
        messages[topics.pose] = _franka_states(typestore, layout, trial, t_ns, frame_id, arm)
    return write_bag(out, messages, typestore)
