"""The ROS 2 messages ilckit reads and writes: their type names, Franka's state fields, and the typestore.

Message definitions come from the bag itself when reading, so custom types such as Franka's need
no ROS installation; :data:`FRANKA_STATE_MSG` is the subset of franka_ros's FrankaState that
ilckit reads, registered for writing test bags in that layout.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ilckit.geometry import matrix_to_quat

#: The frame of the poses ilckit writes by default: the Panda's base link, as franka_ros names it.
FRAME_ID = "panda_link0"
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


def new_typestore():  # type: ignore[no-untyped-def]
    """A fresh rosbags typestore of ROS 2 Humble's messages."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def stamp_ns(msg: object, fallback: int) -> int:
    """A message's header stamp [ns], or ``fallback`` (the bag's receive time) where it is zero or missing."""
    header = getattr(msg, "header", None)
    if header is None:
        return fallback
    stamp = header.stamp
    ns = int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
    return ns if ns > 0 else fallback


def pose_of(msg: object) -> np.ndarray | None:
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
            return pose_of(value)
        matrix = np.asarray(value, dtype=float).reshape(4, 4, order="F")  # libfranka: column-major
        return np.concatenate([matrix[:3, 3], matrix_to_quat(matrix[:3, :3])])
    return None


def twist_of(msg: object) -> np.ndarray | None:
    """(vx, vy, vz, wx, wy, wz) of a TwistStamped (or Twist); None for other messages."""
    twist = getattr(msg, "twist", msg)
    linear, angular = getattr(twist, "linear", None), getattr(twist, "angular", None)
    if linear is None or angular is None:
        return None
    return np.array([linear.x, linear.y, linear.z, angular.x, angular.y, angular.z], dtype=float)


def extras_of(msg: object) -> dict[str, np.ndarray]:
    """Joint positions, velocities, torques and the external wrench of a Franka state message."""
    out = {}
    fields = {"q": ("q",), "qd": ("dq",), "tau": ("tau_J", "tau_j"), "wrench_ext": ("O_F_ext_hat_K", "o_f_ext_hat_k")}
    for key, names in fields.items():
        for name in names:
            value = getattr(msg, name, None)
            if value is not None and not hasattr(value, "__msgtype__"):
                out[key] = np.asarray(value, dtype=float)
    return out
