"""The log formats by name: what ``ilckit update`` reads a trial from and writes the next reference to.

One entry per format (:class:`LogFormat`): its name, one line, how a path is recognised (a suffix,
or a folder with ``metadata.yaml``), the trials it reads (Cartesian, joint) and whether it takes
the next reference. Its readers and writer are named as ``module:function`` and load when used,
so the table loads no bag library. Another package adds a format through the entry-point group
``ilckit.log_formats``.

Readers share one signature: ``read(path, *, topics, desired, resample) -> TrialLog`` (``topics``:
the bag topics, :class:`ilckit.io.bag.BagTopics`, which a CSV log has none of). A format that
takes the next reference has a writer, ``write(path, t, *, columns, poses, stamp0_ns, topic,
frame_id, desired, desired_topic)`` (one file, no sidecar: ``ilckit.update.state`` commits both),
and a reader of what it wrote, ``read_next(path, *, topic, columns, context) -> (t, values)``,
for the update that continues from it.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable
from pathlib import Path

from ilckit.errors import LogError
from ilckit.io.csv_log import read_cartesian_log, read_joint_log
from ilckit.registry import Registry


@dataclasses.dataclass(frozen=True)
class LogFormat:
    """One log format.

    Attributes:
        name: Its name.
        description: One line (what records it).
        suffix: A file's suffix (``.csv``), or '' for a folder (a rosbag2 directory).
        cartesian: ``module:function`` reading a Cartesian trial log, or '' if it holds none ilckit reads.
        joint: ``module:function`` reading a joint trial log, or ''.
        writer: ``module:function`` writing the next reference in it (``update --out``), or ''.
        next_description: what that file is, in a few words (``update --out``'s refusal lists them).
        next_reader: ``module:function`` reading back what ``writer`` wrote (``update --state``).
        topics: its messages are on named topics (a bag): the sidecar records the command's.
        joint_reference: ``writer`` takes a joint law's columns too (not only a Cartesian pose).
    """

    name: str
    description: str
    suffix: str
    cartesian: str = ""
    joint: str = ""
    writer: str = ""
    next_description: str = ""
    next_reader: str = ""
    topics: bool = False
    joint_reference: bool = False

    @property
    def writes_reference(self) -> bool:
        """``update --out`` writes the next reference in it."""
        return bool(self.writer)

    def function(self, role: str) -> Callable[..., object]:
        """The ``writer`` or ``next_reader``, loaded."""
        module, _, function = getattr(self, role).partition(":")
        if not function:
            raise LogError(f"the {self.name} format has no {role.replace('_', ' ')}")
        return getattr(importlib.import_module(module), function)  # type: ignore[no-any-return]

    def reader(self, kind: str) -> Callable[..., object]:
        """The reader of ``kind`` (``cartesian`` or ``joint``).

        Raises:
            LogError: The format holds no such trial ilckit reads.
        """
        target = self.cartesian if kind == "cartesian" else self.joint
        if not target:
            readable = [f.name for f in FORMATS.entries() if (f.cartesian if kind == "cartesian" else f.joint)]
            raise LogError(f"a {self.name} log holds no {kind} trial ilckit reads; give one of {', '.join(readable)}")
        module, _, function = target.partition(":")
        return getattr(importlib.import_module(module), function)  # type: ignore[no-any-return]


#: Every log format by name (entry points: group ``ilckit.log_formats``).
FORMATS: Registry[LogFormat] = Registry("log format", "ilckit.log_formats")
FORMATS.add(LogFormat(
    "csv", "a CSV log: t and the pose (or joint) columns, as the README's Log formats lists them", ".csv",
    "ilckit.io.formats:read_cartesian_csv", "ilckit.io.formats:read_joint_csv",
    writer="ilckit.io.formats:write_csv_next", next_description="reference CSV",
    next_reader="ilckit.io.formats:read_csv_next", joint_reference=True,
))  # fmt: skip
FORMATS.add(LogFormat(
    "rosbag2", "a rosbag2 folder (metadata.yaml; sqlite3 or MCAP storage), as ros2 bag record writes it", "",
    "ilckit.io.bag:read_cartesian_bag", topics=True,
))  # fmt: skip
FORMATS.add(LogFormat(
    "mcap", "a ROS 2 bag in one MCAP file", ".mcap", "ilckit.io.bag:read_cartesian_bag",
    writer="ilckit.io.formats:write_mcap_next", next_description="ROS 2 bag of PoseStamped",
    next_reader="ilckit.io.formats:read_mcap_next", topics=True,
))  # fmt: skip
FORMATS.add(LogFormat(
    "npz", "an ilckit trial (.npz), as simulate and learn write it", ".npz", "ilckit.io.formats:read_cartesian_npz",
))  # fmt: skip
FORMATS.add(LogFormat(
    "ros1-bag", "a ROS 1 bag (franka_ros's stack), written as the next reference", ".bag",
    writer="ilckit.io.formats:write_bag1_next", next_description="ROS 1 bag of PoseStamped",
    next_reader="ilckit.io.formats:read_bag1_next", topics=True,
))  # fmt: skip
FORMATS.seal()


def format_of(path: str | Path) -> LogFormat:
    """The format of ``path``: a folder with ``metadata.yaml`` is a rosbag2, a file its suffix's.

    Raises:
        LogError: A folder that is no rosbag2, or a suffix no format has.
    """
    path = Path(path)
    if path.is_dir():
        if (path / "metadata.yaml").is_file():
            return FORMATS["rosbag2"]
        raise LogError(
            f"log '{path}' is a directory without metadata.yaml; give a CSV log, a rosbag2 directory or an .mcap file"
        )
    for entry in FORMATS.entries():
        if entry.suffix and path.suffix.lower() == entry.suffix:
            return entry
    return FORMATS["csv"]  # a log named otherwise is read as the CSV it most likely is (its reader says if not)


def read_log(path: str | Path, kind: str, *, topics: object = None, desired=None, resample: bool = False):  # type: ignore[no-untyped-def]
    """The ``kind`` (``cartesian`` or ``joint``) trial log at ``path``, read by its format's reader (:func:`format_of`).

    Raises:
        LogError: The format holds no such trial, or the log's content is wrong.
    """
    return format_of(path).reader(kind)(path, topics=topics, desired=desired, resample=resample)


def read_cartesian_csv(path: str | Path, *, topics: object = None, desired=None, resample: bool = False):  # type: ignore[no-untyped-def]
    """A Cartesian CSV log (``topics``: a bag's, unused by a CSV)."""
    return read_cartesian_log(path, desired=desired, resample=resample)


def read_joint_csv(path: str | Path, *, topics: object = None, desired=None, resample: bool = False):  # type: ignore[no-untyped-def]
    """A joint CSV log."""
    return read_joint_log(path, desired=desired, resample=resample)


def read_cartesian_npz(path: str | Path, *, topics: object = None, desired=None, resample: bool = False):  # type: ignore[no-untyped-def]
    """A Cartesian trial ilckit wrote (``.npz``), as a log: its measured and commanded poses checked finite.

    ``desired`` (a ``--reference``) replaces its ``ref_pose`` where given on the same time base.
    """
    import numpy as np

    from ilckit.io.trial_log import TrialLog
    from ilckit.trial import CMD_POSE, POSE, REF_POSE, TWIST, WRENCH_EXT, Trial

    trial = Trial.load(path)
    missing = [name for name in (POSE, CMD_POSE, REF_POSE) if name not in trial]
    if missing:
        raise LogError(f"trial '{path}' has no {', '.join(missing)}: it is not a Cartesian trial (a joint trial?)")
    for name in (POSE, CMD_POSE, REF_POSE, TWIST, WRENCH_EXT):
        if name in trial and not np.all(np.isfinite(trial[name])):
            raise LogError(f"trial '{path}': {name} has NaN or infinite values; values must be finite")
    if desired is not None:
        if len(desired.t) != len(trial.t) or not np.allclose(desired.t, trial.t - trial.t[0]):
            raise LogError(f"trial '{path}' and --reference have different time bases; give the trial's reference")
        trial.arrays[REF_POSE] = desired.poses
    trial.metadata.update(
        source=str(path), has_cmd=True, has_wrench=WRENCH_EXT in trial, has_twist=TWIST in trial, dt=trial.dt
    )
    return TrialLog(trial, [])


# ---------------------------------------------------------------- the next reference, per format


def write_csv_next(path: Path, t, *, columns, **_: object) -> None:  # type: ignore[no-untyped-def]
    """``t`` and the columns as CSV (full double precision)."""
    from ilckit.io.outputs import csv_text

    Path(path).write_text(csv_text(t, columns))


def read_csv_next(path: Path, *, topic: object, columns: tuple[str, ...], context: str):  # type: ignore[no-untyped-def]
    """(t, values) of a next-reference CSV with the columns ``t, *columns``."""
    from ilckit.io.csv_log import read_table

    header, table = read_table(path)
    if header != ["t", *columns]:
        raise LogError(f"{context}: '{path}' has columns {header}, expected t,{','.join(columns)}")
    return table[:, 0], table[:, 1:]


def write_mcap_next(path: Path, t, *, poses, columns: object = None, **bag: object) -> None:  # type: ignore[no-untyped-def]
    """The poses as a ROS 2 MCAP of PoseStamped (and the desired pose on its topic)."""
    from ilckit.io.bag import write_reference_mcap

    write_reference_mcap(path, t, poses, **bag)  # type: ignore[arg-type]


def read_mcap_next(path: Path, *, topic: str, columns: tuple[str, ...], context: str):  # type: ignore[no-untyped-def]
    """(t [s] from the first message, poses (N, 7)) on ``topic`` of an MCAP the writer wrote."""
    from ilckit.io.bag import read_topics
    from ilckit.trial import POSE

    data = read_topics(path, [topic], required={topic})[topic]
    if POSE not in data:
        raise LogError(f"{context}: '{path}' topic '{topic}' has no poses")
    return (data["t_ns"] - data["t_ns"][0]) * 1e-9, data[POSE]


def write_bag1_next(path: Path, t, *, poses, columns: object = None, **bag: object) -> None:  # type: ignore[no-untyped-def]
    """The poses as a ROS 1 bag of PoseStamped (and the desired pose on its topic)."""
    from ilckit.io.bag.ros1 import write_reference_bag1

    write_reference_bag1(path, t, poses, **bag)  # type: ignore[arg-type]


def read_bag1_next(path: Path, *, topic: str, columns: tuple[str, ...], context: str):  # type: ignore[no-untyped-def]
    """(t [s] from the first message, poses (N, 7)) on ``topic`` of a ROS 1 bag the writer wrote."""
    from ilckit.io.bag.ros1 import read_poses_bag1

    return read_poses_bag1(path, topic)
