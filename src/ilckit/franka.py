"""The Franka stacks' published controllers: the Cartesian impedance example as each stack ships it.

A profile is what a Franka user's robot runs when a reference is streamed into the example's
``equilibrium_pose`` topic: the example's published defaults and behaviour, and what the stack's
hardware layer does to the torque command before the robot adds gravity. Every constant names
the file it is read from (repository, path, version). :class:`FrankaExampleImpedance
<ilckit.control.franka_example.FrankaExampleImpedance>` runs a profile.

``franka_ros`` (ROS 1, frankaemika/franka_ros, current release, 0.7.0 and later)
    - ``franka_example_controllers/cfg/compliance_param.cfg``: translational stiffness 200 N/m,
      rotational 10 N m/rad, nullspace stiffness 0.5 N m/rad (releases up to 0.2.0: 200 / 20 / 0).
    - ``include/franka_example_controllers/cartesian_impedance_example_controller.h``:
      ``filter_params_{0.005}``, ``nullspace_stiffness_{20.0}`` (the value the filter starts from),
      ``delta_tau_max_{1.0}``; K and D are set to zero in ``init()`` and rise through the filter
      toward dynamic reconfigure's targets (D = 2 sqrt(K) per axis).
    - ``src/cartesian_impedance_example_controller.cpp``: ``starting()`` takes the measured pose as
      equilibrium and target and the measured q as the nullspace target; ``update()`` computes
      the command, limits its rate against the robot state's ``tau_J_d`` (``saturateTorqueRate``),
      sends it, then filters K, D, the nullspace stiffness and the pose toward their targets;
      orientation error: the vector part of Q^-1 Q_d turned by -R (0.7.0, "change orientation
      error to quaternion"; earlier releases: the axis-angle of R R_d^T); orientation filter: slerp.
    - ``include/franka_example_controllers/pseudo_inversion.h``: damped pseudo-inverse, lambda 0.2.
    - ``franka_control/config/franka_control_node.yaml``: ``rate_limiting: true``,
      ``cutoff_frequency: 100``; collision thresholds (lower = upper, nominal = acceleration)
      20, 20, 18, 18, 16, 14, 12 N m on the joints and 20, 20, 20 N, 25, 25, 25 N m on the
      Cartesian wrench. libfranka's control loop (``src/control_loop.cpp``) low-passes the torque
      command against ``tau_J_d`` (``lowpass_filter.cpp``: gain = h / (h + 1 / (2 pi f_c))) and
      limits its rate (``rate_limiting.h``: ``kMaxTorqueRate`` 1000 - 1e-3 N m/s).

``franka_ros2-jazzy`` (frankarobotics/franka_ros2, jazzy, v3.4.0)
    - ``franka_example_controllers/src/fr3/cartesian_impedance_example_controller.cpp``:
      parameters ``translational_stiffness`` 150, ``rotational_stiffness`` 10,
      ``nullspace_stiffness`` 20; ``buildGains``: D = 2 sqrt(K); the gains start at their values
      (``on_configure``) and are filtered with ``filter_params_`` 0.005 toward live changes;
      ``on_activate`` takes the measured pose as equilibrium, target and ``initial_position_``, and
      the measured q as the nullspace target; no torque-rate limit in the controller; the damped
      pseudo-inverse with lambda 0.2; the quaternion orientation error; slerp filter.
    - The same file's ``update()`` reads the target buffer, then calls ``updateMotionTarget()``,
      which writes into that buffer its demo target: ``initial_position_`` plus
      (0.1 sin(phi), 0, 0.1 (cos(phi) - 1)) with phi = pi/4 (1 - cos(pi/5 t)) (an arc of 0.1 m
      in x-z, period 10 s), keeping the orientation it read. A streamed pose is therefore the
      target only of the first cycle after it arrives; every other cycle follows the demo.
    - ``franka_hardware/src/robot.cpp``: ``writeOnceJointEfforts`` limits the rate against
      ``tau_J_d`` (``torque_command_rate_limiter_active_{true}``, libfranka's ``kMaxTorqueRate``);
      no low-pass on torques.
    - Collision thresholds: franka_hardware sets none at start and this example sends none; the
      robot keeps what was set last. The profile takes what franka_ros2's other example
      controllers set through ``set_full_collision_behavior``
      (``franka_example_controllers/include/.../default_robot_behavior_utils.hpp``, the upper
      thresholds): 35, 35, 32, 30, 29, 27, 24 N m and 40, 40, 40 N, 35, 35, 35 N m.
    - The humble branch (2.x) has no Cartesian impedance example.

``franka_ros2-stream``
    ``franka_ros2-jazzy`` without ``updateMotionTarget()``: the user's fork of the example that
    follows the stream (ilckit's name for it; no stack ships it).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ilckit.errors import ConfigError

#: libfranka ``include/franka/rate_limiting.h``: ``kMaxTorqueRate`` per joint [N m/s] (1000 - ``kLimitEps``).
LIBFRANKA_MAX_TORQUE_RATE = 1000.0 - 1e-3
#: libfranka ``lowpass_filter.h``: ``kDefaultCutoffFrequency`` [Hz], franka_control's ``cutoff_frequency``.
LIBFRANKA_CUTOFF_HZ = 100.0
#: libfranka ``rate_limiting.h``: ``kDeltaT``, the control period of every Franka [s].
FRANKA_PERIOD = 1e-3
#: franka_ros2 jazzy v3.4.0, ``updateMotionTarget()``: the demo arc's radius [m] and its period [s] (2 pi / (pi / 5)).
DEMO_RADIUS = 0.1
DEMO_PERIOD = 10.0

#: franka_ros ``franka_control/config/franka_control_node.yaml``: the collision thresholds.
FRANKA_ROS_COLLISION_FORCE = (20.0, 20.0, 20.0, 25.0, 25.0, 25.0)  # [N] x3, [N m] x3
FRANKA_ROS_COLLISION_TORQUE = (20.0, 20.0, 18.0, 18.0, 16.0, 14.0, 12.0)  # [N m], joints 1-7
#: franka_ros2 ``default_robot_behavior_utils.hpp``: the upper collision thresholds its examples set.
FRANKA_ROS2_COLLISION_FORCE = (40.0, 40.0, 40.0, 35.0, 35.0, 35.0)
FRANKA_ROS2_COLLISION_TORQUE = (35.0, 35.0, 32.0, 30.0, 29.0, 27.0, 24.0)


@dataclasses.dataclass(frozen=True)
class CollisionThresholds:
    """A Franka's upper collision thresholds: above them the robot stops the motion with a reflex.

    Attributes:
        force: Cartesian wrench thresholds, (6,) [N] x3, [N m] x3 (the robot's ``O_F_ext_hat_K``).
        torque: Joint torque thresholds, (7,) [N m] (the robot's ``tau_ext_hat_filtered``); a 6-joint
            model of the arm (joint 7 locked) uses the first six.
        source: Whose defaults they are.
    """

    force: tuple[float, ...]
    torque: tuple[float, ...]
    source: str = ""

    def __post_init__(self) -> None:
        for name, values, n, unit in (("force", self.force, 6, "N, N m"), ("torque", self.torque, 7, "N m")):
            if len(values) != n or not all(math.isfinite(float(v)) and float(v) > 0 for v in values):
                raise ConfigError(f"collision {name} thresholds {tuple(values)}: give {n} finite values > 0 [{unit}]")

    def as_dict(self) -> dict[str, object]:
        """JSON-ready."""
        return {"force": [float(v) for v in self.force], "torque": [float(v) for v in self.torque],
                "source": self.source}  # fmt: skip


#: franka_ros's franka_control defaults: what a Panda driven through ROS 1 stops at.
FRANKA_ROS_COLLISION = CollisionThresholds(
    FRANKA_ROS_COLLISION_FORCE, FRANKA_ROS_COLLISION_TORQUE, "franka_ros franka_control_node.yaml"
)
#: Each stack's published thresholds.
STACK_COLLISION = {
    "franka_ros": FRANKA_ROS_COLLISION,
    "franka_ros2": CollisionThresholds(
        FRANKA_ROS2_COLLISION_FORCE,
        FRANKA_ROS2_COLLISION_TORQUE,
        "franka_ros2 default_robot_behavior_utils.hpp (upper)",
    ),
}


@dataclasses.dataclass(frozen=True)
class FrankaProfile:
    """One stack's example controller and torque path (the module docstring cites each value).

    Attributes:
        name: ``franka_ros``, ``franka_ros2-jazzy`` or ``franka_ros2-stream``.
        description: One line.
        stiffness: Target K diagonal, (6,) [N/m] x3, [N m/rad] x3.
        nullspace_stiffness: Target k_ns [N m/rad]; its damping is 2 sqrt(k_ns) of the filtered value.
        nullspace_stiffness_start: k_ns at activation (the filter starts there).
        gains_from_zero: K and D start at zero and rise through the filter (franka_ros); else at their targets.
        filter_params: a of the filters of pose, K, D and k_ns per control period, in (0, 1].
        delta_tau_max: The controller's own torque-rate limit per period against ``tau_J_d`` [N m]; None: none.
        command_cutoff_hz: The hardware layer's first-order low-pass of the command [Hz]; None: none.
        torque_rate_limit: The hardware layer's rate limit against ``tau_J_d`` [N m/s]; None: none.
        pinv_damping: lambda of the damped pseudo-inverse in the nullspace projector.
        orientation_error: ``quaternion`` (-R vec(Q^-1 Q_d)) or ``axis-angle`` (log(R R_d^T)).
        demo_motion: The example overwrites the streamed position with its demo arc every cycle.
        stream_hz: Rate at which streamed poses reach the controller [Hz]; None: every control period.
        collision_force: Upper Cartesian collision thresholds, (6,) [N] x3, [N m] x3.
        collision_torque: Upper joint collision thresholds, (7,) [N m].
        source: Where the values are published.
    """

    name: str
    description: str
    stiffness: tuple[float, ...]
    nullspace_stiffness: float
    nullspace_stiffness_start: float
    gains_from_zero: bool
    filter_params: float = 0.005
    delta_tau_max: float | None = None
    command_cutoff_hz: float | None = None
    torque_rate_limit: float | None = LIBFRANKA_MAX_TORQUE_RATE
    pinv_damping: float = 0.2
    orientation_error: str = "quaternion"
    demo_motion: bool = False
    stream_hz: float | None = None
    collision_force: tuple[float, ...] = FRANKA_ROS2_COLLISION_FORCE
    collision_torque: tuple[float, ...] = FRANKA_ROS2_COLLISION_TORQUE
    source: str = ""

    @property
    def stack(self) -> str:
        """``franka_ros`` (ROS 1) or ``franka_ros2``."""
        return self.name.split("-")[0]

    @property
    def collision(self) -> CollisionThresholds:
        """The collision thresholds the stack leaves on the robot."""
        force, torque = tuple(self.collision_force), tuple(self.collision_torque)
        published = STACK_COLLISION[self.stack]
        source = published.source if (force, torque) == (published.force, published.torque) else "given"
        return CollisionThresholds(force, torque, source)


PROFILES: dict[str, FrankaProfile] = {
    "franka_ros": FrankaProfile(
        name="franka_ros",
        description="franka_ros (ROS 1) cartesian_impedance_example_controller with franka_control's defaults",
        stiffness=(200.0, 200.0, 200.0, 10.0, 10.0, 10.0),
        nullspace_stiffness=0.5,
        nullspace_stiffness_start=20.0,
        gains_from_zero=True,
        delta_tau_max=1.0,
        command_cutoff_hz=LIBFRANKA_CUTOFF_HZ,
        collision_force=FRANKA_ROS_COLLISION_FORCE,
        collision_torque=FRANKA_ROS_COLLISION_TORQUE,
        source="frankaemika/franka_ros: franka_example_controllers (cfg/compliance_param.cfg, "
        "cartesian_impedance_example_controller.h/.cpp, pseudo_inversion.h) and "
        "franka_control/config/franka_control_node.yaml, release 0.7.0 and later; libfranka's lowpass_filter "
        "and rate_limiting",
    ),
    "franka_ros2-jazzy": FrankaProfile(
        name="franka_ros2-jazzy",
        description="franka_ros2 jazzy v3.4.0 fr3 cartesian_impedance_example_controller: follows its own demo arc",
        stiffness=(150.0, 150.0, 150.0, 10.0, 10.0, 10.0),
        nullspace_stiffness=20.0,
        nullspace_stiffness_start=20.0,
        gains_from_zero=False,
        demo_motion=True,
        stream_hz=500.0,
        source="frankarobotics/franka_ros2 jazzy v3.4.0: franka_example_controllers/src/fr3/"
        "cartesian_impedance_example_controller.cpp; franka_hardware/src/robot.cpp (writeOnceJointEfforts); "
        "default_robot_behavior_utils.hpp (collision thresholds)",
    ),
}
#: The user's fork: jazzy's example with the call to updateMotionTarget() removed, so it follows the stream.
PROFILES["franka_ros2-stream"] = dataclasses.replace(
    PROFILES["franka_ros2-jazzy"],
    name="franka_ros2-stream",
    description="franka_ros2-jazzy's example without updateMotionTarget(): the user's fork that follows the stream",
    demo_motion=False,
    stream_hz=None,
    source="franka_ros2-jazzy with the call to updateMotionTarget() removed (a user's fork)",
)
#: Each stack's ROS, the bag its player takes and the player.
STACKS = {"franka_ros": ("ROS 1", ".bag", "rosbag play"), "franka_ros2": ("ROS 2", ".mcap", "ros2 bag play")}
#: What each bag file is.
BAGS = {".bag": "a ROS 1 bag", ".mcap": "a ROS 2 MCAP"}
#: The name ilckit used before the profiles: the ROS 1 example as franka_ros ships it.
ALIASES = {"franka-example": "franka_ros"}

#: What to do about the jazzy example's demo override (the warning every streaming command prints).
STREAM_WARNING = (
    "franka_ros2-jazzy: the published cartesian_impedance_example_controller writes its demo arc "
    "(updateMotionTarget) over the target after every cycle, so every cycle no new streamed pose reached follows "
    "the demo, not this reference; run a copy of the example without the updateMotionTarget() call "
    "(ilckit's franka_ros2-stream)"
)


def get_profile(name: str) -> FrankaProfile:
    """The profile named ``name`` (or its alias ``franka-example``).

    Raises:
        ConfigError: An unknown name.
    """
    profile = PROFILES.get(ALIASES.get(name, name))
    if profile is None:
        raise ConfigError(f"Franka profile {name!r} is unknown; choose one of {', '.join(PROFILES)}")
    return profile


def demo_offset(t: float) -> tuple[float, float, float]:
    """franka_ros2 jazzy's ``updateMotionTarget()``: the demo target's offset [m] from the start position at t [s]."""
    phi = math.pi / 4.0 * (1.0 - math.cos(2.0 * math.pi / DEMO_PERIOD * t))
    return DEMO_RADIUS * math.sin(phi), 0.0, DEMO_RADIUS * (math.cos(phi) - 1.0)


def demo_offsets(t: np.ndarray) -> np.ndarray:
    """:func:`demo_offset` at every time of ``t`` [s], (N, 3) [m]."""
    phi = np.pi / 4.0 * (1.0 - np.cos(2.0 * np.pi / DEMO_PERIOD * np.asarray(t, dtype=float)))
    return np.stack([DEMO_RADIUS * np.sin(phi), np.zeros_like(phi), DEMO_RADIUS * (np.cos(phi) - 1.0)], axis=1)


def lowpass_gain(cutoff_hz: float, dt: float) -> float:
    """Libfranka's ``lowpassFilter`` gain h / (h + 1 / (2 pi f_c)) for period ``dt`` [s]."""
    return dt / (dt + 1.0 / (2.0 * math.pi * cutoff_hz))
