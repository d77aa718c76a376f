"""The log formats by name: what ``ilckit update`` reads a trial from and writes the next reference to.

One entry per format (:class:`LogFormat`): its name, one line, how a path is recognised (a suffix,
or a folder with ``metadata.yaml``), the trials it reads (Cartesian, joint) and whether it takes
the next reference. Its reader and writer are named as ``module:function`` and load when used,
so the table loads no bag library. Another package adds a format through the entry-point group
``ilckit.log_formats``.

Readers share one signature: ``read(path, *, topics, desired, resample) -> TrialLog`` (``topics``:
the bag topics, :class:`ilckit.io.bag.BagTopics`, which a CSV log has none of).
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
        writes_reference: ``update --out`` writes the next Cartesian reference in it.
    """

    name: str
    description: str
    suffix: str
    cartesian: str = ""
    joint: str = ""
    writes_reference: bool = False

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
    "ilckit.io.formats:read_cartesian_csv", "ilckit.io.formats:read_joint_csv", writes_reference=True,
))  # fmt: skip
FORMATS.add(LogFormat(
    "rosbag2", "a rosbag2 folder (metadata.yaml; sqlite3 or MCAP storage), as ros2 bag record writes it", "",
    "ilckit.io.bag:read_cartesian_bag",
))  # fmt: skip
FORMATS.add(LogFormat(
    "mcap", "a ROS 2 bag in one MCAP file", ".mcap", "ilckit.io.bag:read_cartesian_bag", writes_reference=True,
))  # fmt: skip
FORMATS.add(LogFormat("ros1-bag", "a ROS 1 bag (franka_ros's stack), written as the next reference", ".bag",
                      writes_reference=True))  # fmt: skip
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


def read_cartesian_csv(path: str | Path, *, topics: object = None, desired=None, resample: bool = False):  # type: ignore[no-untyped-def]
    """A Cartesian CSV log (``topics``: a bag's, unused by a CSV)."""
    return read_cartesian_log(path, desired=desired, resample=resample)


def read_joint_csv(path: str | Path, *, topics: object = None, desired=None, resample: bool = False):  # type: ignore[no-untyped-def]
    """A joint CSV log."""
    return read_joint_log(path, desired=desired, resample=resample)
