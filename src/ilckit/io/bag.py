"""ROS 2 bags (rosbag2 directories or MCAP files) in and out, with the pure-Python ``rosbags`` library.

Reading a Cartesian trial takes three topics (names are options; the defaults are franka_ros's):

- the measured pose: a ``geometry_msgs/msg/PoseStamped`` topic, or a Franka state topic
  (``franka_msgs/msg/FrankaState``) whose ``O_T_EE`` (16 values, column-major 4x4, base frame)
  is the TCP pose; its ``q``, ``dq``, ``tau_J`` and ``O_F_ext_hat_K`` are read too when present.
  Default ``/franka_state_controller/franka_states``.
- the reference commanded during the trial (xi_d^i), PoseStamped. Default
  ``/cartesian_impedance_example_controller/equilibrium_pose``; its stamps are the trial's
  time base.
- optionally the measured twist, ``geometry_msgs/msg/TwistStamped`` [m/s, rad/s, base frame].
  Default ``/ilckit/measured_twist``; without it, the twist is the central difference of the pose.
- the desired pose (xi_R), PoseStamped. Default ``/ilckit/desired_pose``. A bag without it is
  taken as iteration 0 (desired = commanded), with a warning; the MCAP files ilckit writes carry
  the desired pose on this topic, so recording a played-back reference records it too.

Times are the messages' header stamps (the bag's receive times where a stamp is zero),
relative to the first commanded sample. Message definitions come from the bag itself, so
custom types such as Franka's need no ROS installation.

Writing (:func:`write_reference_mcap`) produces one MCAP file of PoseStamped messages,
stamped on the trial's time base, ready for ``ros2 bag play`` into the controller's
``equilibrium_pose`` topic.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from ilckit.errors import TrajectoryError
from ilckit.geometry import matrix_to_quat, quat_to_matrix
from ilckit.io.trial_log import Stream, TrialLog, cartesian_trial, unit_quaternions
from ilckit.references import CartesianReference
from ilckit.trial import Trial

POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
FRANKA_STATE = "franka_msgs/msg/FrankaState"
# The fields of franka_ros's FrankaState that ilckit reads (the real message has many more).
FRANKA_STATE_MSG = """std_msgs/Header header
float64[7] q
float64[7] dq
float64[7] tau_J
float64[6] O_F_ext_hat_K
float64[16] O_T_EE
"""


@dataclasses.dataclass(frozen=True)
class BagTopics:
    """Topic names of a Cartesian trial in a bag (defaults: franka_ros's example controller)."""

    pose: str = "/franka_state_controller/franka_states"
    cmd: str = "/cartesian_impedance_example_controller/equilibrium_pose"
    desired: str = "/ilckit/desired_pose"
    twist: str = "/ilckit/measured_twist"


def is_bag(path: str | Path) -> bool:
    """True for an ``.mcap`` file or a rosbag2 directory (one with ``metadata.yaml``)."""
    path = Path(path)
    return path.suffix == ".mcap" or (path.is_dir() and (path / "metadata.yaml").is_file())


def _typestore():  # type: ignore[no-untyped-def]
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def _stamp_ns(msg: object, fallback: int) -> int:
    header = getattr(msg, "header", None)
    if header is None:
        return fallback
    stamp = header.stamp
    ns = int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
    return ns if ns > 0 else fallback


def _pose_of(msg: object) -> np.ndarray | None:
    """(x, y, z, qx, qy, qz, qw) of a PoseStamped, a Pose, or a Franka state's O_T_EE; None if none."""
    pose = getattr(msg, "pose", None)
    if pose is not None and hasattr(pose, "position"):
        p, q = pose.position, pose.orientation
        return np.array([p.x, p.y, p.z, q.x, q.y, q.z, q.w], dtype=float)
    for name in ("O_T_EE", "o_t_ee"):
        value = getattr(msg, name, None)
        if value is None:
            continue
        if hasattr(value, "pose"):  # franka_ros2's FrankaRobotState: o_t_ee is a PoseStamped
            return _pose_of(value)
        matrix = np.asarray(value, dtype=float).reshape(4, 4, order="F")  # libfranka: column-major
        return np.concatenate([matrix[:3, 3], matrix_to_quat(matrix[:3, :3])])
    return None


def _twist_of(msg: object) -> np.ndarray | None:
    """(vx, vy, vz, wx, wy, wz) of a TwistStamped (or Twist); None for other messages."""
    twist = getattr(msg, "twist", msg)
    linear, angular = getattr(twist, "linear", None), getattr(twist, "angular", None)
    if linear is None or angular is None:
        return None
    return np.array([linear.x, linear.y, linear.z, angular.x, angular.y, angular.z], dtype=float)


def _extras_of(msg: object) -> dict[str, np.ndarray]:
    """Joint positions, velocities, torques and the external wrench of a Franka state message."""
    out = {}
    fields = {"q": ("q",), "qd": ("dq",), "tau": ("tau_J", "tau_j"), "wrench_ext": ("O_F_ext_hat_K", "o_f_ext_hat_k")}
    for key, names in fields.items():
        for name in names:
            value = getattr(msg, name, None)
            if value is not None and not hasattr(value, "__msgtype__"):
                out[key] = np.asarray(value, dtype=float)
    return out


def read_topics(path: str | Path, topics: list[str], *, required: set[str]) -> dict[str, dict[str, np.ndarray]]:
    """Per topic: ``t_ns`` stamps, ``pose`` (N, 7) and any Franka state extras, for the topics present.

    Raises:
        TrajectoryError: The bag cannot be read, or a ``required`` topic is missing or has no pose.
    """
    from rosbags.highlevel import AnyReader, AnyReaderError

    path = Path(path)
    if not path.exists():
        raise TrajectoryError(f"bag '{path}' does not exist; give a rosbag2 directory or an .mcap file")
    try:
        reader = AnyReader([path], default_typestore=_typestore())
        reader.open()
    except (AnyReaderError, OSError, ValueError, KeyError, AssertionError) as exc:
        raise TrajectoryError(
            f"bag '{path}' cannot be read ({exc}); give a rosbag2 directory or an .mcap file"
        ) from None
    try:
        present = {c.topic: c for c in reader.connections}
        for name in sorted(required):
            if name not in present:
                raise TrajectoryError(
                    f"bag '{path}' has no topic '{name}'; its topics are {sorted(present)}: name the right one "
                    "with --pose-topic / --cmd-topic / --desired-topic"
                )
        out: dict[str, dict[str, np.ndarray]] = {}
        for name in topics:
            if name not in present:
                continue
            stamps, values, extras, kind = [], [], {}, "pose"
            for connection, timestamp, raw in reader.messages(connections=[present[name]]):
                try:
                    msg = reader.deserialize(raw, connection.msgtype)
                except (AnyReaderError, KeyError, ValueError, TypeError, IndexError) as exc:
                    raise TrajectoryError(
                        f"bag '{path}' topic '{name}': cannot decode {connection.msgtype} ({exc!r}); the bag lacks its "
                        "message definition: record with ROS 2 Iron or later (MCAP stores definitions), or convert it"
                    ) from None
                twist = _twist_of(msg)
                value = _pose_of(msg) if twist is None else twist
                if value is None:
                    raise TrajectoryError(
                        f"bag '{path}' topic '{name}' ({connection.msgtype}) carries no pose; give a "
                        f"{POSE_STAMPED} topic, a Franka state topic with O_T_EE, or a {TWIST_STAMPED} topic"
                    )
                kind = "pose" if twist is None else "twist"
                stamps.append(_stamp_ns(msg, timestamp))
                values.append(value)
                for key, extra in _extras_of(msg).items():
                    extras.setdefault(key, []).append(extra)
            if len(stamps) < 2:
                raise TrajectoryError(
                    f"bag '{path}' topic '{name}': {len(stamps)} message(s); a trial needs at least 2"
                )
            order = np.argsort(np.asarray(stamps), kind="stable")  # bags store in receive order
            array = np.asarray(values)[order]
            if kind == "pose" and not hasattr(getattr(msg, "pose", None), "position"):
                # from rotation matrices: no quaternion sign to keep, so make it continuous
                flips = np.sign(np.einsum("ij,ij->i", array[1:, 3:], array[:-1, 3:]) + 0.5)
                array[1:, 3:] *= np.cumprod(flips)[:, None]
            out[name] = {
                "t_ns": np.asarray(stamps, dtype=np.int64)[order],
                kind: array,
                **{k: np.asarray(v)[order] for k, v in extras.items()},
            }
        return out
    finally:
        reader.close()


def read_cartesian_bag(
    path: str | Path,
    topics: BagTopics = BagTopics(),  # noqa: B008 - a frozen dataclass
    *,
    desired: CartesianReference | None = None,
    resample: bool = False,
) -> TrialLog:
    """Read a Cartesian trial from a rosbag2 directory or an MCAP file (see the module docstring).

    Args:
        path: The bag.
        topics: Topic names of the measured, commanded and desired poses.
        desired: The task's reference (time base and desired poses); overrides the desired topic.
        resample: Resample topics that are not sampled at the reference's times (linear positions,
            slerp orientations); otherwise they are refused with the numbers.

    Raises:
        TrajectoryError: One message naming the bag, the topic and the fix.
    """
    path = Path(path)
    names = [topics.pose, topics.cmd, topics.desired, topics.twist]
    data = read_topics(path, names, required={topics.pose, topics.cmd})
    for topic in names[:3]:
        if topic in data and "pose" not in data[topic]:
            raise TrajectoryError(f"bag '{path}' topic '{topic}' carries a twist, not a pose; name a pose topic")
    warnings: list[str] = []
    start = int(data[topics.cmd]["t_ns"][0])
    source = f"bag '{path}'"
    streams: dict[str, Stream] = {}
    iteration_zero = False
    for topic, name, label in (
        (topics.pose, "pose", "measured"),
        (topics.cmd, "cmd_pose", "commanded"),
        (topics.desired, "ref_pose", "desired"),
    ):
        if topic not in data or (name == "ref_pose" and desired is not None):
            continue
        t = (data[topic]["t_ns"] - start) * 1e-9
        where = f"{source} topic '{topic}'"
        streams[name] = Stream(
            t, unit_quaternions(where, data[topic]["pose"], label, warnings, "message {}", 1), "pose"
        )
        if name == "pose":
            streams.update({k: Stream(t, v) for k, v in data[topic].items() if k not in ("t_ns", "pose")})
    if topics.twist in data:
        if "twist" not in data[topics.twist]:
            raise TrajectoryError(f"bag '{path}' topic '{topics.twist}' carries no twist; give a {TWIST_STAMPED} topic")
        streams["twist"] = Stream((data[topics.twist]["t_ns"] - start) * 1e-9, data[topics.twist]["twist"])
    if "ref_pose" not in streams and desired is None:
        streams["ref_pose"] = streams["cmd_pose"]
        iteration_zero = True
        warnings.append(
            f"no desired-pose topic '{topics.desired}': the commanded reference is taken as desired (iteration 0 only)"
        )
    metadata = {
        "source": str(path),
        "stamp0_ns": start,
        "topics": dataclasses.asdict(topics),
        "desired_is_commanded": iteration_zero,
    }
    return cartesian_trial(source, streams, warnings, desired=desired, resample=resample, metadata=metadata)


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
    frame_id: str = "panda_link0",
    desired: np.ndarray | None = None,
    desired_topic: str = BagTopics.desired,
) -> Path:
    """The next reference as PoseStamped messages on ``topic``, stamped ``stamp0_ns + t``.

    With ``desired`` (N, 7), the desired pose goes along on ``desired_topic``, so that a
    recording of the played-back reference has everything the next update needs.
    """
    typestore = _typestore()
    t_ns = stamp0_ns + np.round(np.asarray(t) * 1e9).astype(np.int64)
    messages = {topic: (POSE_STAMPED, _pose_messages(typestore, t_ns, poses, frame_id))}
    if desired is not None:
        messages[desired_topic] = (POSE_STAMPED, _pose_messages(typestore, t_ns, desired, frame_id))
    return write_bag(out, messages, typestore)


def write_cartesian_bag(
    trial: Trial,
    out: str | Path,
    topics: BagTopics = BagTopics(),  # noqa: B008 - a frozen dataclass
    *,
    franka_state: bool = True,
    twist: bool = True,
    stamp0_ns: int = 1_700_000_000_000_000_000,
    frame_id: str = "panda_link0",
) -> Path:
    """Export a Cartesian trial as a bag a real setup would record (for tests and examples).

    The measured pose goes on ``topics.pose`` as a Franka state (O_T_EE column-major, with q,
    dq, tau_J and the external wrench) or as PoseStamped; the commanded and the desired poses
    as PoseStamped; with ``twist``, the measured twist as TwistStamped on ``topics.twist``.
    """
    from rosbags.typesys import get_types_from_msg

    typestore = _typestore()
    t_ns = stamp0_ns + np.round(trial.t * 1e9).astype(np.int64)
    messages = {
        topics.cmd: (POSE_STAMPED, _pose_messages(typestore, t_ns, trial["cmd_pose"], frame_id)),
        topics.desired: (POSE_STAMPED, _pose_messages(typestore, t_ns, trial["ref_pose"], frame_id)),
    }
    if twist and "twist" in trial:
        messages[topics.twist] = (TWIST_STAMPED, _twist_messages(typestore, t_ns, trial["twist"], frame_id))
    if not franka_state:
        messages[topics.pose] = (POSE_STAMPED, _pose_messages(typestore, t_ns, trial["pose"], frame_id))
        return write_bag(out, messages, typestore)
    typestore.register(get_types_from_msg(FRANKA_STATE_MSG, FRANKA_STATE))
    state = typestore.types[FRANKA_STATE]
    # a Franka state has 7 joints: a model with joint 7 locked is padded with zeros
    q, qd, tau = (np.pad(trial[n], ((0, 0), (0, max(0, 7 - trial[n].shape[1])))) for n in ("q", "qd", "tau"))
    wrench = trial["wrench_ext"] if "wrench_ext" in trial else np.zeros((len(trial.t), 6))

    items = []
    for k, ns in enumerate(t_ns):
        matrix = np.eye(4)
        matrix[:3, :3] = quat_to_matrix(trial["pose"][k, 3:])
        matrix[:3, 3] = trial["pose"][k, :3]
        msg = state(
            header=_header(typestore.types, ns, frame_id),
            q=q[k].copy(), dq=qd[k].copy(), tau_J=tau[k].copy(), O_F_ext_hat_K=wrench[k].copy(),
            O_T_EE=matrix.reshape(16, order="F").copy(),
        )  # fmt: skip
        items.append((int(ns), msg))
    messages[topics.pose] = (FRANKA_STATE, items)
    return write_bag(out, messages, typestore)
