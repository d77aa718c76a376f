"""Franka Emika Panda: ``panda`` (joint 7 locked at pi/2, the IRLC paper's arm) and ``panda7`` (all 7 joints).

``panda7`` is the arm as franka_ros's example controllers run it.

The URDF is example-robot-data's ``panda.urdf``, whose inertial parameters are the
identified ones of Gaz et al., "Dynamic Identification of the Franka Emika Panda
Robot With Retrieval of Feasible Parameters Using Penalty-Based Optimization"
(RA-L 2019). Limits are franka_description's joint_limits.yaml and libfranka's
rate_limiting.h. Gear ratios, encoder resolution and rotor inertia are not public,
so the description leaves them unknown (no quantization, no armature); the plant's
friction model of the same paper is :data:`GAZ_FRICTION`.
"""

from __future__ import annotations

import dataclasses
import math
import sysconfig
from pathlib import Path

import numpy as np

from ilckit.errors import RobotError
from ilckit.franka import FRANKA_ROS_COLLISION
from ilckit.robots.base import Robot, build_robot

#: Sigmoid joint friction of Gaz et al. (supplement, Table I), joints 1-7:
#: tau_f = phi1 / (1 + exp(-phi2 (qd + phi3))) - phi1 / (1 + exp(-phi2 phi3)).
#: The links whose masses and inertias a plant's mismatch scales, in the order of the draws.
LINKS = tuple(f"panda_link{i}" for i in range(1, 8)) + ("panda_hand",)
GAZ_FRICTION = {
    "phi1": np.array([0.54615, 0.87224, 0.64068, 1.2794, 0.83904, 0.30301, 0.56489]),  # [N m]
    "phi2": np.array([5.1181, 9.0657, 10.136, 5.5903, 8.3469, 17.133, 10.336]),  # [s/rad]
    "phi3": np.array([0.039533, 0.025882, -0.04607, 0.036194, 0.026226, -0.021047, 0.0035526]),  # [rad/s]
}

#: Linear friction alternative of Gaz et al. (Table III), joints 1-7.
GAZ_LINEAR_FRICTION = {
    "viscous": np.array([0.0665, 0.1987, 0.0399, 0.2257, 0.1023, -0.0132, 0.0638]),  # [N m s/rad]
    "coulomb": np.array([0.245, 0.152, 0.183, 0.359, 0.267, 0.166, 0.211]),  # [N m]
}

TAU_MAX = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0])  # [N m]
QD_MAX = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61])  # [rad/s]
Q_MIN = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175])  # [rad]
Q_MAX = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525])  # [rad]

#: Home configuration [rad]: TCP about 0.5 m in front of the base, 0.3 m above the
#: table, pointing down. Joint 2 away from 0, where joints 1 and 3 line up with
#: joint 7 locked; the TCP Jacobian's condition number here is about 7.
Q_HOME = np.array([0.0, 0.3, 0.0, -2.2, 0.0, 2.5])

JOINT7_LOCK = math.pi / 2
#: Joint 7's limits (franka_description, libfranka): +-2.8973 rad, 12 N m, 2.61 rad/s.
JOINT7 = {"q_min": -2.8973, "q_max": 2.8973, "tau_max": 12.0, "qd_max": 2.61}


def robots_dir() -> Path:
    """The ``robots`` folder of the installed example-robot-data package.

    Raises:
        RobotError: example-robot-data is not installed.
    """
    for key in ("purelib", "platlib", "data"):
        candidate = Path(sysconfig.get_paths()[key]) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
        if candidate.is_dir():
            return candidate
    raise RobotError("robot 'panda' needs the example-robot-data package: pip install example-robot-data")


def _panda(name: str, lock: dict[str, float], **limits: object) -> Robot:
    """example-robot-data's Panda URDF with ``lock`` (the fingers always closed) and the given limits."""
    root = robots_dir()
    return build_robot(
        root / "panda_description" / "urdf" / "panda.urdf",
        name=name,
        ee_frame="panda_hand_tcp",
        lock=lock,  # the fingers are off the chain to the TCP: locked at 0 (closed) by default
        package_dirs={"example-robot-data/robots": root},
        notes=__doc__ or "",
        builtin=True,
        **limits,  # type: ignore[arg-type]
    )


def panda() -> Robot:
    """The Panda with joint 7 locked at pi/2 and both fingers locked closed."""
    robot = _panda(
        "panda", {"panda_joint7": JOINT7_LOCK}, q_home=Q_HOME, q_limits=(Q_MIN, Q_MAX), qd_max=QD_MAX, tau_max=TAU_MAX
    )
    return dataclasses.replace(robot, collision=FRANKA_ROS_COLLISION)  # franka_control's defaults


def panda7() -> Robot:
    """The Panda with all seven joints (fingers locked closed); home: :data:`Q_HOME` with joint 7 at pi/2."""
    robot = _panda(
        "panda7", {}, q_home=np.append(Q_HOME, JOINT7_LOCK),
        q_limits=(np.append(Q_MIN, JOINT7["q_min"]), np.append(Q_MAX, JOINT7["q_max"])),
        qd_max=np.append(QD_MAX, JOINT7["qd_max"]), tau_max=np.append(TAU_MAX, JOINT7["tau_max"]),
    )  # fmt: skip
    return dataclasses.replace(robot, collision=FRANKA_ROS_COLLISION)
