"""What one ``ilckit update`` call is asked to do: :class:`UpdateOptions`.

Its fields are the command's flags (``--previous-log`` is ``previous_log``), and messages
name them by their flags: the command line is how most people call it.
"""

from __future__ import annotations

import dataclasses

from ilckit.io.bag.schema import BagTopics

_TOPICS = BagTopics()


@dataclasses.dataclass
class UpdateOptions:
    """One update: the law, its input log and gains file, the output, and how to read and check them.

    Attributes:
        method: ``irlc``, ``ilc`` (Cartesian), ``ctrl-ilc`` or ``cmd-ilc`` (joint).
        log: The trial's log: a CSV file, a rosbag2 directory or an ``.mcap`` file.
        config: The TOML gains file (``ilckit init-config``).
        out: The next reference: ``.csv``; for a Cartesian law also ``.mcap`` (ROS 2) or ``.bag`` (ROS 1); a ``.json``
            sidecar beside it.
        previous_log: The trial before, for Delta V and the divergence warning.
        state: The previous update's sidecar: the law's state (Q/L model, last correction).
        robot: ``panda``, ``ra605`` or a URDF: Theorem III.1's conditions along the logged trajectory.
        ee_frame: End-effector link of a URDF ``robot``.
        reference: The task's desired reference CSV: its desired pose and time base.
        resample: Resample a log on another time base (linear; slerp for rotations).
        filter: ``irlc``: zero-phase low-pass on the correction [Hz].
        clip: Clip a correction that breaks ``[safety]`` instead of refusing it.
        force: Replace an existing ``out``.
        pose_topic, cmd_topic, desired_topic, twist_topic: A bag's topics (``cmd_topic`` is also the output's);
            ``pose_topic`` None: franka_ros's robot-state topic if the bag has it, else franka_ros2's.
        twist_from_joints: No twist in the log: J(q) dq of the logged joints (needs ``robot``).
        frame_id: ``frame_id`` of an ``.mcap`` or ``.bag`` output's poses; None: the input bag's (its
            commanded reference's, else its measured state's), else :data:`~ilckit.io.bag.schema.FRAME_ID`.
        controller: The controller the next reference streams into (:mod:`ilckit.controllers`, a
            Cartesian law): a profile whose published example does not follow a stream is warned of.
    """

    method: str
    log: str
    config: str
    out: str
    previous_log: str | None = None
    state: str | None = None
    robot: str | None = None
    ee_frame: str | None = None
    reference: str | None = None
    resample: bool = False
    filter: float | None = None
    clip: bool = False
    force: bool = False
    pose_topic: str | None = _TOPICS.pose
    cmd_topic: str = _TOPICS.cmd
    desired_topic: str = _TOPICS.desired
    twist_topic: str = _TOPICS.twist
    twist_from_joints: bool = False
    frame_id: str | None = None
    controller: str | None = None

    @classmethod
    def fields(cls) -> tuple[str, ...]:
        """The option names, in order."""
        return tuple(f.name for f in dataclasses.fields(cls))
