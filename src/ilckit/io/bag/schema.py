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
FRANKA_ROBOT_STATE = "franka_msgs/msg/FrankaRobotState"
#: The robot-state topics of franka_ros (ROS 1, FrankaState) and franka_ros2 (FrankaRobotState), in the
#: order a bag without ``--pose-topic`` is searched.
FRANKA_STATE_TOPICS = {
    "/franka_state_controller/franka_states": "franka_ros's franka_state_controller",
    "/franka_robot_state_broadcaster/robot_state": "franka_ros2's franka_robot_state_broadcaster",
}
#: Joint names a Franka state may carry, per robot: the Panda's and the FR3's (franka_ros2 names them so).
JOINT_NAME_SETS = {prefix: tuple(f"{prefix}_joint{i}" for i in range(1, 8)) for prefix in ("panda", "fr3")}
# The fields of franka_ros's FrankaState that ilckit reads (the real message has many more; a bag carries
# its own definition, so a full message reads the same).
FRANKA_STATE_MSG = """std_msgs/Header header
float64[7] q
float64[7] dq
float64[7] tau_J
float64[6] O_F_ext_hat_K
float64[16] O_T_EE
"""
# franka_ros2's FrankaRobotState: the flat layout of its first releases (2023: libfranka's arrays) and the
# nested one since (JointState, WrenchStamped, PoseStamped members); field names and types as published,
# for writing test and example bags in each layout.
FRANKA_ERRORS_MSG = "\n".join(
    f"bool {name}"
    for name in (
        "joint_position_limits_violation cartesian_position_limits_violation self_collision_avoidance_violation "
        "joint_velocity_violation cartesian_velocity_violation force_control_safety_violation joint_reflex "
        "cartesian_reflex max_goal_pose_deviation_violation max_path_pose_deviation_violation "
        "cartesian_velocity_profile_safety_violation joint_position_motion_generator_start_pose_invalid "
        "joint_motion_generator_position_limits_violation joint_motion_generator_velocity_limits_violation "
        "joint_motion_generator_velocity_discontinuity joint_motion_generator_acceleration_discontinuity "
        "cartesian_position_motion_generator_start_pose_invalid cartesian_motion_generator_elbow_limit_violation "
        "cartesian_motion_generator_velocity_limits_violation cartesian_motion_generator_velocity_discontinuity "
        "cartesian_motion_generator_acceleration_discontinuity cartesian_motion_generator_elbow_sign_inconsistent "
        "cartesian_motion_generator_start_elbow_invalid cartesian_motion_generator_joint_position_limits_violation "
        "cartesian_motion_generator_joint_velocity_limits_violation "
        "cartesian_motion_generator_joint_velocity_discontinuity "
        "cartesian_motion_generator_joint_acceleration_discontinuity cartesian_position_motion_generator_invalid_frame "
        "force_controller_desired_force_tolerance_violation controller_torque_discontinuity "
        "start_elbow_sign_inconsistent communication_constraints_violation power_limit_violation "
        "joint_p2p_insufficient_torque_for_planning tau_j_range_violation instability_detected"
    ).split()
)
_MODE = "\n".join(
    f"uint8 ROBOT_MODE_{mode}={i}"
    for i, mode in enumerate(("OTHER", "IDLE", "MOVE", "GUIDING", "REFLEX", "USER_STOPPED", "AUTOMATIC_ERROR_RECOVERY"))
)
FRANKA_ROBOT_STATE_FLAT_MSG = "\n".join(
    [
        "std_msgs/Header header",
        *(f"float64[{n}] {name}" for n, name in (
            (6, "cartesian_collision"), (6, "cartesian_contact"), (7, "q"), (7, "q_d"), (7, "dq"), (7, "dq_d"),
            (7, "ddq_d"), (7, "theta"), (7, "dtheta"), (7, "tau_j"), (7, "dtau_j"), (7, "tau_j_d"),
            (6, "k_f_ext_hat_k"), (2, "elbow"), (2, "elbow_d"), (2, "elbow_c"), (2, "delbow_c"), (2, "ddelbow_c"),
            (7, "joint_collision"), (7, "joint_contact"), (6, "o_f_ext_hat_k"), (6, "o_dp_ee_d"), (6, "o_dp_ee_c"),
            (6, "o_ddp_ee_c"), (7, "tau_ext_hat_filtered"),
        )),
        "float64 m_ee", "float64[3] f_x_cee", "float64[9] i_ee", "float64 m_load", "float64[3] f_x_cload",
        "float64[9] i_load", "float64 m_total", "float64[3] f_x_ctotal", "float64[9] i_total",
        *(f"float64[16] {name}" for name in ("o_t_ee", "o_t_ee_d", "o_t_ee_c", "f_t_ee", "ee_t_k")),
        "float64 time", "float64 control_command_success_rate", _MODE, "uint8 robot_mode",
        "Errors current_errors", "Errors last_motion_errors",
    ]
)  # fmt: skip
FRANKA_COLLISION_INDICATORS_MSG = "\n".join(
    [
        *(f"geometry_msgs/Vector3 is_cartesian_{kind}" for kind in (
            "linear_collision", "angular_collision", "linear_contact", "angular_contact"
        )),
        "float64[7] is_joint_collision",
        "float64[7] is_joint_contact",
    ]
)  # fmt: skip
FRANKA_ELBOW_MSG = "\n".join(
    f"float64[2] {name}"
    for name in ("position", "desired_position", "commanded_position", "commanded_velocity", "commanded_acceleration")
)
FRANKA_ROBOT_STATE_NESTED_MSG = "\n".join(
    [
        "std_msgs/Header header",
        "CollisionIndicators collision_indicators",
        *(f"sensor_msgs/JointState {name}" for name in (
            "measured_joint_state", "desired_joint_state", "measured_joint_motor_state"
        )),
        "float64[7] ddq_d", "float64[7] dtau_j", "sensor_msgs/JointState tau_ext_hat_filtered", "Elbow elbow",
        "geometry_msgs/WrenchStamped k_f_ext_hat_k", "geometry_msgs/WrenchStamped o_f_ext_hat_k",
        *(f"geometry_msgs/InertiaStamped inertia_{name}" for name in ("ee", "load", "total")),
        *(f"geometry_msgs/PoseStamped {name}" for name in ("o_t_ee", "o_t_ee_d", "o_t_ee_c", "f_t_ee", "ee_t_k")),
        "geometry_msgs/TwistStamped o_dp_ee_d", "geometry_msgs/TwistStamped o_dp_ee_c",
        "geometry_msgs/AccelStamped o_ddp_ee_c",
        "float64 time", "float64 control_command_success_rate", _MODE, "uint8 robot_mode",
        "Errors current_errors", "Errors last_motion_errors",
    ]
)  # fmt: skip
#: The layouts of a measured-state topic :func:`ilckit.io.bag.write_cartesian_bag` writes.
LAYOUTS = ("franka_ros", "franka_ros2", "franka_ros2_flat", "pose")


def franka_types(layout: str) -> dict[str, object]:
    """The rosbags type definitions of one Franka layout (``franka_ros``, ``franka_ros2``, ``franka_ros2_flat``)."""
    from rosbags.typesys import get_types_from_msg

    if layout == "franka_ros":
        return get_types_from_msg(FRANKA_STATE_MSG, FRANKA_STATE)
    types = dict(get_types_from_msg(FRANKA_ERRORS_MSG, "franka_msgs/msg/Errors"))
    if layout == "franka_ros2_flat":
        return {**types, **get_types_from_msg(FRANKA_ROBOT_STATE_FLAT_MSG, FRANKA_ROBOT_STATE)}
    types.update(get_types_from_msg(FRANKA_COLLISION_INDICATORS_MSG, "franka_msgs/msg/CollisionIndicators"))
    types.update(get_types_from_msg(FRANKA_ELBOW_MSG, "franka_msgs/msg/Elbow"))
    return {**types, **get_types_from_msg(FRANKA_ROBOT_STATE_NESTED_MSG, FRANKA_ROBOT_STATE)}


@dataclasses.dataclass(frozen=True)
class BagTopics:
    """Topic names of a Cartesian trial in a bag (defaults: franka_ros's example controller).

    ``pose`` None: the first of :data:`FRANKA_STATE_TOPICS` the bag has (franka_ros's, then franka_ros2's).
    """

    pose: str | None = None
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
        if hasattr(value, "transform"):  # a TransformStamped (franka_ros2's FrankaState draft)
            p, q = value.transform.translation, value.transform.rotation
            return np.array([p.x, p.y, p.z, q.x, q.y, q.z, q.w], dtype=float)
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


def joint_order(names: list[str] | tuple[str, ...]) -> np.ndarray:
    """Indices putting a JointState's ``names`` in joint order 1..7 of the Panda or the FR3.

    Raises:
        ValueError: ``names`` is not one of :data:`JOINT_NAME_SETS` (the message lists them).
    """
    for expected in JOINT_NAME_SETS.values():
        if sorted(names) == sorted(expected):
            return np.array([list(names).index(name) for name in expected])
    sets = "; ".join(", ".join(v) for v in JOINT_NAME_SETS.values())
    raise ValueError(f"its joint names {list(names)} are neither set a Franka arm reports ({sets})")


def _joint_state(state: object) -> dict[str, np.ndarray]:
    """q, qd, tau of a sensor_msgs/JointState, by name (an empty name list: in order, as 7 values)."""
    names = list(getattr(state, "name", []))
    arrays = {key: np.asarray(getattr(state, field), dtype=float) for key, field in (
        ("q", "position"), ("qd", "velocity"), ("tau", "effort")
    )}  # fmt: skip
    order = joint_order(names) if names else None
    out = {}
    for key, values in arrays.items():
        if values.size == 0:
            continue  # a JointState may leave velocity or effort empty
        if order is None and values.size != 7:
            raise ValueError(f"its JointState has no names and {values.size} {key} values; a Franka arm reports 7")
        if order is not None and values.size != len(names):
            raise ValueError(f"its JointState has {len(names)} names and {values.size} {key} values")
        out[key] = values if order is None else values[order]
    return out


def _wrench(value: object) -> np.ndarray:
    wrench = getattr(value, "wrench", value)
    f, m = wrench.force, wrench.torque
    return np.array([f.x, f.y, f.z, m.x, m.y, m.z], dtype=float)


def extras_of(msg: object) -> dict[str, np.ndarray]:
    """Joint positions, velocities, torques and the external wrench (base frame) of a Franka state message.

    franka_ros's FrankaState (``q``, ``dq``, ``tau_J``, ``O_F_ext_hat_K``), franka_ros2's flat
    FrankaRobotState (``q``, ``dq``, ``tau_j``, ``o_f_ext_hat_k`` arrays) and its nested one
    (``measured_joint_state`` a JointState by joint name, ``o_f_ext_hat_k`` a WrenchStamped).

    Raises:
        ValueError: A JointState whose names or sizes do not fit a Franka arm.
    """
    nested = getattr(msg, "measured_joint_state", None)
    out = _joint_state(nested) if nested is not None else {}
    fields = {"q": ("q",), "qd": ("dq",), "tau": ("tau_J", "tau_j"), "wrench_ext": ("O_F_ext_hat_K", "o_f_ext_hat_k")}
    for key, names in fields.items():
        for name in names:
            value = getattr(msg, name, None)
            if value is None:
                continue
            if hasattr(value, "wrench"):  # franka_ros2's nested layout: a WrenchStamped
                out[key] = _wrench(value)
            elif not hasattr(value, "__msgtype__"):
                out[key] = np.asarray(value, dtype=float)
    return out


#: The fields of a Franka state message ilckit reads (every layout); the others are named in the warnings.
READ_FIELDS = frozenset(
    {
        "header",
        "q",
        "dq",
        "tau_J",
        "tau_j",
        "O_F_ext_hat_K",
        "o_f_ext_hat_k",
        "O_T_EE",
        "o_t_ee",
        "measured_joint_state",
    }
)


def unused_fields(msg: object) -> list[str]:
    """The fields of a Franka state message that ilckit does not read (empty for other messages)."""
    if getattr(msg, "__msgtype__", "") not in (FRANKA_STATE, FRANKA_ROBOT_STATE):
        return []
    names = getattr(msg, "__dataclass_fields__", {})
    # constants (ROBOT_MODE_*) are ClassVar entries of the rosbags dataclass, not carried data
    return [n for n, f in names.items() if n not in READ_FIELDS and not str(f.type).startswith("ClassVar")]


def frame_of(msg: object) -> str:
    """The base frame a pose message names: its pose's own header (franka_ros2's o_t_ee) or its header; '' if none."""
    for owner in (getattr(msg, "o_t_ee", None), msg):
        header = getattr(owner, "header", None)
        if header is not None and getattr(header, "frame_id", ""):
            return str(header.frame_id)
    return ""
