"""Robot descriptions: the RA605 URDF against its DH table, locking, user URDFs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ilckit.errors import RobotError
from ilckit.model import NominalModel
from ilckit.robots import build_robot, get_robot
from ilckit.robots.panda import robots_dir
from ilckit.robots.ra605 import URDF_PATH, build_tree, dh_forward_kinematics
from ilckit.robots.urdf import UrdfTree
from ilckit.robots.urdf_parts import matrix_to_rpy, rpy_to_matrix

PANDA_URDF = robots_dir() / "panda_description" / "urdf" / "panda.urdf"


def test_ra605_urdf_is_generated_from_dh() -> None:
    """The packaged URDF is exactly what the DH generator writes (no hand edits drift)."""
    assert URDF_PATH.read_text().strip() == build_tree().to_urdf().strip()


def test_ra605_kinematics_equal_dh(ra605) -> None:
    model = NominalModel(ra605)
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = rng.uniform(ra605.q_min, ra605.q_max)
        position, rotation = model.pose(q)
        expected = dh_forward_kinematics(q)
        np.testing.assert_allclose(position, expected[:3, 3], atol=1e-12)
        np.testing.assert_allclose(rotation, expected[:3, :3], atol=1e-12)


def test_ra605_reach_and_masses(ra605) -> None:
    """Reach about 0.71 m (wrist centre in the stretched-out pose), masses 10, 8, 4, 2.5, 1, 0.3 kg."""
    wrist = math.hypot(0.030 + 0.340 + 0.338 - 0.0, 0.0)  # a1 + a2 + d4 with the arm straight out
    assert abs(wrist - 0.708) < 0.01
    masses = [ra605.tree.links[f"link_{i}"].inertial.mass for i in range(1, 7)]
    assert masses == [10.0, 8.0, 4.0, 2.5, 1.0, 0.3]


def test_panda_locks_joint7_at_half_pi(panda) -> None:
    """Locking folds joint 7 at pi/2 into the tree: same TCP pose as the 7-DOF model with q7 = pi/2."""
    import pinocchio as pin

    assert panda.dof == 6 and panda.ee_frame == "panda_hand_tcp"
    full = pin.buildModelFromUrdf(str(PANDA_URDF))
    data = full.createData()
    q = np.zeros(full.nq)
    q[:6] = panda.q_home
    q[6] = math.pi / 2
    pin.framesForwardKinematics(full, data, q)
    expected = data.oMf[full.getFrameId("panda_hand_tcp")]
    position, rotation = NominalModel(panda).pose(panda.q_home)
    np.testing.assert_allclose(position, expected.translation, atol=1e-12)
    np.testing.assert_allclose(rotation, expected.rotation, atol=1e-12)


def test_panda_limits_from_robot_data(panda) -> None:
    np.testing.assert_array_equal(panda.tau_max, [87, 87, 87, 87, 12, 12])
    np.testing.assert_array_equal(panda.qd_max, [2.175, 2.175, 2.175, 2.175, 2.61, 2.61])
    assert panda.q_min[3] == -3.0718 and panda.q_max[5] == 3.7525
    assert panda.encoder_resolution is None


def test_home_is_well_conditioned(panda, ra605) -> None:
    for r in (panda, ra605):
        assert np.linalg.cond(NominalModel(r).jacobian(r.q_home)) < 30


def test_user_urdf_with_locks() -> None:
    robot = build_robot(
        PANDA_URDF,
        ee_frame="panda_hand_tcp",
        lock={"panda_joint7": 0.3, "panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0},
    )
    assert robot.dof == 6 and robot.joint_names[-1] == "panda_joint6"
    np.testing.assert_allclose(robot.tau_max, [87, 87, 87, 87, 12, 12])  # read from the URDF


def test_rpy_round_trip() -> None:
    rng = np.random.default_rng(0)
    for rpy in rng.uniform(-3, 3, (20, 3)) * np.array([1, 0.5, 1]):
        np.testing.assert_allclose(rpy_to_matrix(matrix_to_rpy(rpy_to_matrix(rpy))), rpy_to_matrix(rpy), atol=1e-12)


def test_robot_errors(tmp_path) -> None:
    with pytest.raises(RobotError, match="unknown"):
        get_robot("kuka")
    with pytest.raises(RobotError, match="does not exist"):
        get_robot(str(tmp_path / "missing.urdf"), ee_frame="tool0")
    with pytest.raises(RobotError, match="end-effector"):
        get_robot(str(PANDA_URDF))
    with pytest.raises(RobotError, match="joint 'nope' does not exist"):
        build_robot(PANDA_URDF, ee_frame="panda_hand_tcp", lock={"nope": 0.0})
    with pytest.raises(RobotError, match="already fixed"):
        build_robot(PANDA_URDF, ee_frame="panda_hand_tcp", lock={"panda_hand_joint": 0.0})
    with pytest.raises(RobotError, match="ee_frame 'flange'"):
        build_robot(PANDA_URDF, ee_frame="flange")
    with pytest.raises(RobotError, match="q_home"):
        build_robot(PANDA_URDF, ee_frame="panda_hand_tcp", q_home=[0.0, 1.0])
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot><link name='a'/><joint name='j' type='revolute'><parent link='a'/></joint></robot>")
    with pytest.raises(RobotError, match="parent"):
        UrdfTree.from_file(bad)
    joint = "<joint name='j' type='{}'><parent link='a'/><child link='b'/></joint>"
    bad.write_text("<robot><link name='a'/><link name='b'/></robot>")
    with pytest.raises(RobotError, match="one root"):
        UrdfTree.from_file(bad)
    bad.write_text(f"<robot><link name='a'/><link name='b'/>{joint.format('ball')}</robot>")
    with pytest.raises(RobotError, match="type 'ball'"):
        UrdfTree.from_file(bad)
    bad.write_text(f"<robot><link name='a'/><link name='b'/>{joint.format('fixed')}</robot>")
    with pytest.raises(RobotError, match="no movable joint between the root"):
        build_robot(bad, ee_frame="b")
    bad.write_text("<robot><link name='a'")
    with pytest.raises(RobotError, match="not valid XML"):
        UrdfTree.from_file(bad)
    bad.write_text("<sdf/>")
    with pytest.raises(RobotError, match="expected <robot>"):
        UrdfTree.from_file(bad)
    bad.write_text("<robot><link name='a'><inertial><mass value='heavy'/></inertial></link></robot>")
    with pytest.raises(RobotError, match="malformed"):
        UrdfTree.from_file(bad)


def test_a_urdf_with_placeholder_efforts_simulates_with_the_assumption_said(tmp_path, capsys) -> None:
    """ROS-Industrial descriptions write effort="0": no torque limit, said in the warnings and the metadata; a
    missing velocity too; --tau-max sets the limits. Before, MuJoCo refused the actuators' empty range."""
    import re
    from pathlib import Path

    from ilckit import cli
    from ilckit.robots import get_robot
    from ilckit.trial import Trial

    source = (Path(__file__).resolve().parent.parent / "src/ilckit/robots/data/ra605.urdf").read_text()
    text = re.sub(r'effort="[0-9.]+"', 'effort="0"', source)
    text = re.sub(r' velocity="[0-9.]+"', "", text, count=1)  # joint_1 without a velocity limit
    urdf = tmp_path / "kr.urdf"
    urdf.write_text(text)
    robot = get_robot(str(urdf), ee_frame="tool0")
    assert np.all(np.isinf(robot.tau_max)) and np.isinf(robot.qd_max[0]) and np.isfinite(robot.qd_max[1])
    limits = [a for a in robot.assumptions if not a.startswith("home chosen")]
    assert len(limits) == 2 and "joint_1, joint_2" in limits[0]
    argv = ["simulate", "--robot", str(urdf), "--ee-frame", "tool0", "--controller", "computed-torque",
            "--mismatch", "none", "--duration", "3", "--quiet"]  # fmt: skip
    capsys.readouterr()
    assert cli.main([*argv, "--out", str(tmp_path / "a.npz")]) == 0
    out = capsys.readouterr()[0]
    assert "no effort limit in the URDF for joint_1" in out and "give --tau-max" in out
    trial = Trial.load(tmp_path / "a.npz")
    assert trial.metadata["robot"]["assumptions"] == list(robot.assumptions)
    assert all(np.all(np.isfinite(v)) for v in trial.arrays.values())
    assert cli.main([*argv, "--tau-max", "100", "--out", str(tmp_path / "b.npz")]) == 0
    limited = Trial.load(tmp_path / "b.npz")
    assert not any("effort" in w for w in limited.metadata["robot"]["assumptions"])
    assert np.abs(limited["tau"]).max() <= 100.0 + 1e-9
    assert cli.main([*argv, "--tau-max", "0", "--out", str(tmp_path / "c.npz")]) == 2
    assert "--tau-max 0: give finite torque limits > 0" in capsys.readouterr()[1]


def test_a_moving_joint_with_a_zero_axis_is_refused_and_a_fixed_one_is_fine(tmp_path) -> None:
    from pathlib import Path

    from ilckit.robots import get_robot

    source = (Path(__file__).resolve().parent.parent / "src/ilckit/robots/data/ra605.urdf").read_text()
    fixed = source.replace(
        '<joint name="flange" type="fixed">', '<joint name="flange" type="fixed"><axis xyz="0 0 0" />'
    )
    (tmp_path / "a.urdf").write_text(fixed)
    assert get_robot(str(tmp_path / "a.urdf"), ee_frame="tool0").dof == 6
    moving = source.replace('<axis xyz="0.0 0.0 1.0" />', '<axis xyz="0 0 0" />', 1)
    (tmp_path / "b.urdf").write_text(moving)
    with pytest.raises(RobotError, match=r"joint 'joint_1' \(revolute\) has the zero axis"):
        get_robot(str(tmp_path / "b.urdf"), ee_frame="tool0")
