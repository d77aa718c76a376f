"""What ``--robot`` adds to a Cartesian update: the robot's kinematics and dynamics on the logged trajectory.

The log's joints are checked against the model's forward kinematics, a missing twist can be
taken as J(q) dq of the logged joints (``--twist-from-joints``, as the robot's controller
computes it), and Theorem III.1's conditions (18)-(20) are checked along the trajectory.
This module loads Pinocchio (through :mod:`ilckit.model`) and never MuJoCo.
"""

from __future__ import annotations

import numpy as np

from ilckit.errors import ConfigError
from ilckit.trial import POSE, QD, TWIST, Q


def robot_model(robot: str, ee_frame: str | None):  # type: ignore[no-untyped-def]
    """The nominal model of ``--robot`` (built-in name or URDF)."""
    from ilckit.model import NominalModel
    from ilckit.robots import BUILTIN, get_robot

    if ee_frame and robot in BUILTIN:
        raise ConfigError(f"--ee-frame applies to a URDF --robot; the built-in {robot} has its own TCP")
    if robot in BUILTIN:
        return NominalModel(get_robot(robot))
    # kinematics suffice for the joint check and --twist-from-joints: a URDF without mass properties
    # (ROS-Industrial's) still serves them; the conditions, which need M_xi, refuse it (``conditions``)
    from ilckit.errors import RobotError

    try:  # the dynamics, where the URDF's mass properties pass every check
        return NominalModel(get_robot(robot, ee_frame=ee_frame))
    except RobotError as exc:  # a URDF bad in other ways is refused all the same
        return NominalModel(get_robot(robot, ee_frame=ee_frame, dynamics=False), kinematics_only=str(exc))


def logged_joints(robot: str, model, trial, warnings: list[str]):  # type: ignore[no-untyped-def]
    """The log's (q, qd) for the model (a model with locked joints takes the first nq), or None without joints.

    Raises:
        ConfigError: The joint count does not fit, or the model's forward kinematics of the
            logged joints is more than 10 mm from the logged pose (another robot or frame).
    """
    q = trial[Q]
    if q.shape[1] == 0:
        return None
    locked = len(model.robot.locked)
    if not model.nq <= q.shape[1] <= model.nq + locked:
        raise ConfigError(
            f"--robot {robot} has {model.nq} joints ({locked} more locked), the log {q.shape[1]}; give the log's robot"
        )
    q, qd = q[:, : model.nq], trial[QD][:, : model.nq]
    from ilckit.geometry import quat_to_matrix, so3_log

    worst, turn = 0.0, 0.0
    for k in np.linspace(0, len(q) - 1, 5).astype(int):
        position, rotation = model.pose(q[k])
        worst = max(worst, float(np.linalg.norm(position - trial[POSE][k, :3])))
        turn = max(turn, float(np.linalg.norm(so3_log(rotation @ quat_to_matrix(trial[POSE][k, 3:]).T))))
    if worst > 0.01:
        raise ConfigError(
            f"--robot {robot}: its forward kinematics of the logged joints is {worst * 1000:.0f} mm from the "
            "logged pose; give the log's robot (and --ee-frame), with the pose in its base frame"
        )
    note = None
    if q.shape[1] < trial[Q].shape[1] or turn > 0.02:
        note = (
            f"--robot {robot}: the log's joints beyond {model.nq} are locked in the model (ignored); the model's "
            f"orientation differs from the logged one by up to {turn:.3g} rad, so the conditions are approximate"
        )
    if note and note not in warnings:
        warnings.append(note)
    return q, qd


def twist_from_joints(robot: str, model, trial, warnings: list[str]) -> None:  # type: ignore[no-untyped-def]
    """Without a logged twist: ``trial["twist"]`` = J(q) dq of the logged joints (a logged twist is kept)."""
    from ilckit.model import cartesian_signals  # Pinocchio only: no simulator on a log

    joints = logged_joints(robot, model, trial, warnings)
    if trial.metadata.get("has_twist"):
        return
    if joints is None or not np.any(joints[1]):
        raise ConfigError("--twist-from-joints: the log has no joint velocities dq1..dqn (or a Franka state's dq)")
    q, qd = joints
    trial.arrays[TWIST] = cartesian_signals(model, q, qd, np.zeros_like(q))[TWIST]
    warnings[:] = [w for w in warnings if not w.startswith("no twist columns")]
    warnings.append("no twist in the log: velocities J(q) dq from the logged joints and --robot")


def conditions(robot: str, model, trial, law, warnings: list[str]) -> dict[str, object]:  # type: ignore[no-untyped-def]
    """Theorem III.1's conditions (18)-(20) for ``law`` along the logged trajectory (at most ~400 samples)."""
    from ilckit.analysis.irlc import cartesian_dynamics_along, check_conditions, joint_trajectory
    from ilckit.references import CartesianReference

    if model.kinematics_only:
        warnings.append(
            f"--robot {robot}: conditions (18)-(20) not checked: they need M_xi, and the URDF's mass properties do not "
            f"serve ({model.kinematics_only}); the joint check used its kinematics"
        )
        return {"checked": False, "reason": "the URDF's mass properties do not serve a dynamics model"}
    every = max(1, len(trial.t) // 400)
    joints = logged_joints(robot, model, trial, warnings)
    if joints is None and model.nq > 6:
        raise ConfigError(
            f"--robot {robot} has {model.nq} joints: its conditions need the logged joints (inverse kinematics of "
            "the pose leaves a redundant arm's joints free), and the log has none (q1..qn, or a Franka state's q)"
        )
    if joints is None:
        source = "inverse kinematics of the measured pose"
        warnings.append("the log has no joint columns q1..qn: the conditions use inverse kinematics of the pose")
        measured = CartesianReference.from_poses(trial.t, trial[POSE])
        q, qd = joint_trajectory(model, measured, every)
    else:
        source = "logged joints"
        q, qd = joints[0][::every], joints[1][::every]
        if not np.any(qd):
            qd = np.gradient(q, trial.t[::every], axis=0)
    m_xi, c_xi = cartesian_dynamics_along(model, q, qd)
    report = check_conditions(m_xi, c_xi, law.damping, law.stiffness, law.beta, law.r_gain)
    if not report.satisfied:
        warnings.append(
            f"IRLC conditions (18)-(20) fail along the logged trajectory (beta_max {report.as_dict()['beta_max']:.3g} "
            f"for beta {law.beta}): convergence is not guaranteed"
        )
    return {**report.as_dict(), "samples": len(q), "from": source, "robot": robot}
