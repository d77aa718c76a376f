"""Reading a Cartesian trial from a ROS 2 bag (rosbag2 directory or MCAP file); see :mod:`ilckit.io.bag`."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ilckit.errors import LogError
from ilckit.io.bag.schema import (
    FRANKA_STATE_TOPICS,
    POSE_STAMPED,
    TWIST_STAMPED,
    BagTopics,
    extras_of,
    frame_of,
    new_typestore,
    pose_of,
    stamp_ns,
    twist_of,
    unused_fields,
)
from ilckit.io.trial_log import Stream, TrialLog, cartesian_trial, unit_quaternions
from ilckit.references import CartesianReference
from ilckit.trial import CMD_POSE, POSE, REF_POSE, TWIST


def is_bag(path: str | Path) -> bool:
    """True for an ``.mcap`` file or a rosbag2 directory (one with ``metadata.yaml``)."""
    path = Path(path)
    return path.suffix == ".mcap" or (path.is_dir() and (path / "metadata.yaml").is_file())


def _open(path: Path):  # type: ignore[no-untyped-def]
    from rosbags.highlevel import AnyReader, AnyReaderError

    if not path.exists():
        raise LogError(f"bag '{path}' does not exist; give a rosbag2 directory or an .mcap file")
    try:
        reader = AnyReader([path], default_typestore=new_typestore())
        reader.open()
    except (AnyReaderError, OSError, ValueError, KeyError, AssertionError) as exc:
        raise LogError(f"bag '{path}' cannot be read ({exc}); give a rosbag2 directory or an .mcap file") from None
    return reader


def bag_topics(path: str | Path) -> dict[str, str]:
    """The bag's topics and their message types."""
    reader = _open(Path(path))
    try:
        return {c.topic: c.msgtype for c in reader.connections}
    finally:
        reader.close()


def read_topics(path: str | Path, topics: list[str], *, required: set[str]) -> dict[str, dict[str, object]]:
    """Per topic: ``t_ns`` stamps, ``pose`` (N, 7) and any Franka state extras, and its ``frame_id``.

    Raises:
        TrajectoryError: The bag cannot be read, or a ``required`` topic is missing or has no pose.
    """
    from rosbags.highlevel import AnyReaderError

    path = Path(path)
    reader = _open(path)
    try:
        present = {c.topic: c for c in reader.connections}
        for name in sorted(required):
            if name not in present:
                raise LogError(
                    f"bag '{path}' has no topic '{name}'; its topics are {sorted(present)}: name the right one "
                    "with --pose-topic / --cmd-topic / --desired-topic"
                )
        out: dict[str, dict[str, np.ndarray]] = {}
        for name in topics:
            if name not in present:
                continue
            stamps, values, extras, kind, frame, unused = [], [], {}, "pose", "", []
            for connection, timestamp, raw in reader.messages(connections=[present[name]]):
                try:
                    msg = reader.deserialize(raw, connection.msgtype)
                except (AnyReaderError, KeyError, ValueError, TypeError, IndexError) as exc:
                    raise LogError(
                        f"bag '{path}' topic '{name}': cannot decode {connection.msgtype} ({exc!r}); the bag lacks its "
                        "message definition: record with the message's package sourced (MCAP storage stores the "
                        "definitions of the types it records, Humble's too), or convert the bag"
                    ) from None
                twist = twist_of(msg)
                value = pose_of(msg) if twist is None else twist
                if value is None:
                    raise LogError(
                        f"bag '{path}' topic '{name}' ({connection.msgtype}) carries no pose; give a "
                        f"{POSE_STAMPED} topic, a Franka state topic with O_T_EE, or a {TWIST_STAMPED} topic"
                    )
                kind = "pose" if twist is None else "twist"
                stamps.append(stamp_ns(msg, timestamp))
                values.append(value)
                try:
                    found = extras_of(msg)
                except ValueError as exc:
                    raise LogError(
                        f"bag '{path}' topic '{name}' ({connection.msgtype}) message {len(stamps)}: {exc}; record the "
                        "arm's own joint states"
                    ) from None
                for key, extra in found.items():
                    extras.setdefault(key, []).append(extra)
                if len(stamps) == 1:
                    frame, unused = frame_of(msg), unused_fields(msg)
            if len(stamps) < 2:
                raise LogError(f"bag '{path}' topic '{name}': {len(stamps)} message(s); a trial needs at least 2")
            for key, found in extras.items():
                if len(found) != len(stamps):
                    field = {"q": "joint position", "qd": "joint velocity", "tau": "joint effort"}.get(key, "wrench")
                    raise LogError(
                        f"bag '{path}' topic '{name}': {field} in {len(found)} of {len(stamps)} messages; "
                        "record every message with it (or none)"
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
                "frame_id": frame,
                "unused": unused,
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
    warnings: list[str] = []
    present = bag_topics(path)
    if topics.pose is None:
        found = [topic for topic in FRANKA_STATE_TOPICS if topic in present]
        if not found:
            raise LogError(
                f"bag '{path}' has none of the Franka robot-state topics {list(FRANKA_STATE_TOPICS)}; its topics are "
                f"{sorted(present)}: name the measured pose with --pose-topic"
            )
        topics = dataclasses.replace(topics, pose=found[0])
        warnings.append(f"measured state: topic '{found[0]}' ({FRANKA_STATE_TOPICS[found[0]]}; --pose-topic to change)")
    names = [topics.pose, topics.cmd, topics.desired, topics.twist]
    data = read_topics(path, names, required={topics.pose, topics.cmd})
    unused = sorted(set(present) - set(names))
    if unused:
        warnings.append(f"bag topics not used: {', '.join(unused)}")
    for topic in names[:3]:
        if topic in data and POSE not in data[topic]:
            raise LogError(f"bag '{path}' topic '{topic}' carries a twist, not a pose; name a pose topic")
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
        streams[name] = Stream(t, unit_quaternions(where, data[topic][POSE], label, warnings, "message {}", 1), "pose")
        if name == "pose":
            streams.update(
                {k: Stream(t, v) for k, v in data[topic].items() if k not in ("t_ns", "pose", "frame_id", "unused")}  # type: ignore[arg-type]
            )
            if data[topic]["unused"]:
                warnings.append(f"topic '{topic}': fields not used: {', '.join(data[topic]['unused'])}")  # type: ignore[arg-type]
    if topics.twist in data:
        if TWIST not in data[topics.twist]:
            raise LogError(f"bag '{path}' topic '{topics.twist}' carries no twist; give a {TWIST_STAMPED} topic")
        streams[TWIST] = Stream((data[topics.twist]["t_ns"] - start) * 1e-9, data[topics.twist][TWIST])
    if REF_POSE not in streams and desired is None:
        streams[REF_POSE] = streams[CMD_POSE]
        iteration_zero = True
        warnings.append(
            f"no desired-pose topic '{topics.desired}': the commanded reference is taken as desired (iteration 0 only)"
        )
    metadata = {
        "source": str(path),
        "stamp0_ns": start,
        "topics": dataclasses.asdict(topics),
        "desired_is_commanded": iteration_zero,
        # the base frame the poses are in: the commanded reference's, else the measured state's
        "frame_id": data[topics.cmd]["frame_id"] or data[topics.pose]["frame_id"],
    }
    return cartesian_trial(source, streams, warnings, desired=desired, resample=resample, metadata=metadata)
