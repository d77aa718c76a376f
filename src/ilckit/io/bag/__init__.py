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

from ilckit.io.bag.reader import is_bag, read_cartesian_bag, read_topics
from ilckit.io.bag.schema import FRANKA_STATE, FRANKA_STATE_MSG, POSE_STAMPED, TWIST_STAMPED, BagTopics
from ilckit.io.bag.writer import write_bag, write_cartesian_bag, write_reference_mcap

__all__ = [
    "FRANKA_STATE", "FRANKA_STATE_MSG", "POSE_STAMPED", "TWIST_STAMPED", "BagTopics", "is_bag", "read_cartesian_bag",
    "read_topics", "write_bag", "write_cartesian_bag", "write_reference_mcap",
]  # fmt: skip
