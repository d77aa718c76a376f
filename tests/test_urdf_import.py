"""URDFs as they are in the wild: broken ones refused in one line, packages resolved locally, joints off the
chain locked, mimic and continuous joints, merged bodies, and the defaults chosen for any arm."""

from __future__ import annotations

import importlib.util
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ilckit import cli
from ilckit.errors import RobotError

BROKEN = Path(__file__).parent / "data" / "urdf" / "broken"
EXAMPLES = Path(__file__).parents[1] / "examples" / "robots"
ROS_INDUSTRIAL = Path(__file__).parent / "data" / "urdf" / "ros_industrial"

#: Each broken file, the --ee-frame given, and what the one-line refusal must say.
CORPUS = {
    "no_inertial.urdf": ("tool", "links l1, l2 have no mass (no <inertial>, or mass 0)"),
    "inertia_huge.urdf": ("tool", "link 'l2' has mass 1 kg and inertia up to 1e+300 kg m^2: beyond 1e6"),
    "no_movable_joint.urdf": ("tool", "no movable joint between the root 'base' and ee_frame 'tool'"),
    "kinematic_loop.urdf": ("tool", "a kinematic loop (closed chain)"),
    "cycle.urdf": ("b", "every link is some joint's child: a kinematic loop"),
    "negative_inertia.urdf": ("tool", "link 'l2' has an impossible inertia"),
    "triangle_inequality.urdf": ("tool", "link 'l2' has an impossible inertia"),
    "negative_mass.urdf": ("tool", "link 'l2' has an impossible inertia (mass -1 kg"),
    "nan_mass.urdf": ("tool", "link 'l2' has a non-finite mass"),
    "unknown_link.urdf": ("tool", "joint 'j2' connects unknown links 'l1', 'l9'"),
    "two_roots.urdf": ("tool", "2 links have no parent joint (base, stray)"),
    "mimic_on_chain.urdf": ("tool", "joint 'j2' mimics 'j1' (a coupled joint)"),
    "zero_axis.urdf": ("tool", "joint 'j2' (revolute) has the zero axis"),
    "floating_joint.urdf": ("tool", "joint 'j1' has type 'floating'"),
    "malformed_number.urdf": ("tool", "has a malformed element"),
    "no_links.urdf": ("tool", "the file has no <link>"),
    "not_a_robot.urdf": ("tool", "root element is <sdf>, expected <robot>"),
    "not_xml.urdf": ("tool", "is not valid XML"),
    "empty.urdf": ("tool", "is not valid XML"),
    "singular_mass_matrix.urdf": ("tool", "the mass matrix is singular at home: joint j1 moves no inertia"),
    "axis_two_numbers.urdf": ("tool", "joint 'j2' axis is '0 1'; give three finite numbers"),
    "origin_not_finite.urdf": ("tool", "joint 'j1' origin xyz is '0 inf 0.2'; give three finite numbers"),
    "limits_reversed.urdf": ("tool", "joint 'j2' has the limits lower=2, upper=-2; give lower <= upper"),
    "limit_not_a_number.urdf": ("tool", "joint 'j2' has the limits lower=nan"),
    "duplicate_joint_name.urdf": ("tool", "joint name(s) j1 appear more than once"),
    "joint_without_type.urdf": ("tool", "joint 'j2' has no type"),
    "box_zero_size.urdf": ("tool", "link 'l2' <collision> box size is '0 0.1 0.1'; give 3 positive number(s)"),
    "link_without_name.urdf": ("tool", "a <link> has no name"),
    "inertia_just_impossible.urdf": ("tool", "link 'l2' has an impossible inertia"),
}


def _simulate(args: list[str], tmp_path: Path, capsys, duration: str = "1") -> tuple[int, str, Path]:  # type: ignore[no-untyped-def]
    out = tmp_path / "trial.npz"
    rc = cli.main(["simulate", *args, "--duration", duration, "--out", str(out), "--quiet"])
    return rc, capsys.readouterr().err, out


def test_the_corpus_is_every_file() -> None:
    assert sorted(CORPUS) == sorted(p.name for p in BROKEN.glob("*.urdf"))


@pytest.mark.parametrize("name", sorted(CORPUS))
def test_broken_urdf_is_refused_in_one_line(name: str, tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    """Exit 2, one ``ilckit: error:`` line with the reason, no output written (no traceback: main returns)."""
    ee, reason = CORPUS[name]
    rc, err, out = _simulate(["--robot", str(BROKEN / name), "--ee-frame", ee], tmp_path, capsys)
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ilckit: error: "), err
    assert reason in lines[0]
    assert not out.exists()


def test_a_refusal_in_a_real_process_has_no_traceback(tmp_path: Path) -> None:
    """A ROS-Industrial URDF (no inertials): the message names the links and both ways to give them."""
    out = tmp_path / "t.npz"
    proc = subprocess.run(
        [sys.executable, "-m", "ilckit.cli", "simulate", "--robot", str(ROS_INDUSTRIAL / "abb_irb140.urdf"),
         "--ee-frame", "tool0", "--out", str(out)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert "link_1, link_2, link_3, link_4, link_5, link_6 have no mass (no <inertial>, or mass 0)" in proc.stderr
    assert "add <inertial>" in proc.stderr and "--inertials FILE" in proc.stderr
    assert not out.exists()


def test_ee_frame_missing_or_unknown_lists_the_candidates(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    urdf = str(EXAMPLES / "kuka_kr16_2.urdf")
    rc, err, _ = _simulate(["--robot", urdf], tmp_path, capsys)
    assert rc == 2 and "needs its end-effector frame (--ee-frame LINK); candidates (chain tips): tool0" in err
    rc, err, _ = _simulate(["--robot", urdf, "--ee-frame", "tool9"], tmp_path, capsys)
    assert rc == 2 and "ee_frame 'tool9' is not a link of the URDF; candidates (chain tips): tool0" in err
    assert "all links: base_link" in err


def _cube_stl(path: Path, half: float = 0.02) -> None:
    """A binary STL cube (MuJoCo reads binary STL)."""
    v = np.array([[x, y, z] for x in (-half, half) for y in (-half, half) for z in (-half, half)])
    faces = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1), (2, 3, 7), (2, 7, 6), (0, 2, 6),
             (0, 6, 4), (1, 5, 7), (1, 7, 3)]  # fmt: skip
    record = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    data = np.zeros(len(faces), dtype=record)
    data["v"] = v[np.array(faces)]
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as f:
        f.write(b"\0" * 80 + np.uint32(len(faces)).tobytes() + data.tobytes())


def _package_urdf(folder: Path) -> Path:
    """A two-joint arm whose links name meshes in package 'my_arm_support': one STL, one COLLADA."""
    link = '<link name="{n}"><inertial><origin xyz="0 0 0.1"/><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.005" ixy="0" ixz="0" iyz="0"/></inertial>{g}</link>'  # noqa: E501
    mesh = '<{role}><geometry><mesh filename="package://my_arm_support/meshes/{f}"/></geometry></{role}>'
    geometry = mesh.format(role="collision", f="box.stl") + mesh.format(role="visual", f="arm.dae")
    joint = '<joint name="{n}" type="revolute"><parent link="{p}"/><child link="{c}"/><origin xyz="0 0 0.2"/><axis xyz="{a}"/><limit lower="-2" upper="2" effort="10" velocity="2"/></joint>'  # noqa: E501
    text = (
        "<robot name='pkg_arm'>" + link.format(n="base", g="") + link.format(n="l1", g=geometry)
        + link.format(n="l2", g=geometry) + "<link name='tool'/>" + joint.format(n="j1", p="base", c="l1", a="0 0 1")
        + joint.format(n="j2", p="l1", c="l2", a="0 1 0")
        + '<joint name="t" type="fixed"><parent link="l2"/><child link="tool"/><origin xyz="0 0 0.2"/></joint></robot>'
    )  # fmt: skip
    path = folder / "my_arm.urdf"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


@pytest.mark.parametrize("how", ["package-dir", "ROS_PACKAGE_PATH", "folder tree", "package.xml", "none"])
def test_package_meshes_are_found_locally(how: str, tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """package:// from --package-dir, from ROS_PACKAGE_PATH (crawled like rospack), from the URDF's folder tree
    (a sibling package in a workspace's src, or an ancestor whose package.xml names it); else left out, said once."""
    from ilckit.robots import get_robot
    from ilckit.sim.mismatch import Mismatch
    from ilckit.sim.plant import Plant

    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    package_dirs = {}
    if how == "package-dir":
        package, urdf = tmp_path / "anywhere" / "pkg", _package_urdf(tmp_path / "elsewhere")
        package_dirs = {"my_arm_support": package}
    elif how == "ROS_PACKAGE_PATH":
        package, urdf = tmp_path / "ws" / "src" / "group" / "my_arm_support", _package_urdf(tmp_path / "elsewhere")
        monkeypatch.setenv("ROS_PACKAGE_PATH", f"{tmp_path / 'nothing'}{os.pathsep}{tmp_path / 'ws'}")
    elif how == "folder tree":
        package, urdf = tmp_path / "src" / "my_arm_support", _package_urdf(tmp_path / "src" / "my_arm" / "urdf")
    elif how == "package.xml":  # the folder's name differs from the package's, its manifest says which it is
        package = tmp_path / "checkout"
        (package / "package.xml").parent.mkdir(parents=True)
        (package / "package.xml").write_text("<package format='3'><name>my_arm_support</name></package>")
        urdf = _package_urdf(package / "urdf")
    else:
        package, urdf = tmp_path / "unrelated" / "my_arm_support", _package_urdf(tmp_path / "elsewhere")
    _cube_stl(package / "meshes" / "box.stl")
    (package / "meshes" / "arm.dae").write_text("<COLLADA/>")
    robot = get_robot(str(urdf), ee_frame="tool", package_dirs=package_dirs)
    loaded = sorted((m.link, m.role) for m in robot.tree.meshes if m.path)
    dae = [m for m in robot.tree.meshes if m.source.endswith(".dae")]
    assert len(dae) == 2 and all(not m.path for m in dae)
    warnings = [a for a in robot.assumptions if "mesh" in a]
    if how == "none":
        assert loaded == []
        missing = "2 collision mesh(es) of l1, l2 not loaded (package 'my_arm_support' not found)"
        assert any(missing in w for w in warnings)
        assert "cannot load .dae" not in " ".join(warnings)  # the package is missing: one reason per mesh
    else:
        assert loaded == [("l1", "collision"), ("l2", "collision")]
        dae = "2 visual mesh(es) of l1, l2 not loaded (MuJoCo cannot load .dae meshes)"
        assert warnings == [f"{dae}: left out (not part of the physics)"]
        plant = Plant(robot, mismatch=Mismatch(), dt=1e-3)
        assert plant.model.nmesh == 1 and plant.model.ngeom >= 2  # one mesh asset, a geom on each link


def test_off_chain_joints_are_locked_and_listed(tmp_path: Path) -> None:
    """Z1's gripper is off the chain to link06: locked at 0 clipped into its range and listed with the reason in the
    trial's metadata and warnings; --keep keeps it; --lock and --keep on one joint is refused."""
    from ilckit.robots import get_robot
    from ilckit.robots.panda import robots_dir

    urdf = str(robots_dir() / "z1_description" / "urdf" / "z1.urdf")
    trial_file = tmp_path / "t.npz"
    assert cli.main(["simulate", "--robot", urdf, "--ee-frame", "link06", "--duration", "2", "--out",
                     str(trial_file), "--quiet", "--mismatch", "none"]) == 0  # fmt: skip
    from ilckit.trial import Trial

    meta = Trial.load(trial_file).metadata
    lower = get_robot(urdf, ee_frame="link06", keep=["jointGripper"]).q_min[-1]
    assert meta["robot"]["locked"] == {"jointGripper": float(np.clip(0.0, lower, math.inf))}
    assert meta["robot"]["locked_reasons"] == {"jointGripper": "not on the chain from world to link06"}
    assert any(w.startswith("locked jointGripper=0: not on the chain") for w in meta["warnings"])
    kept = get_robot(urdf, ee_frame="link06", keep=["jointGripper"])
    assert kept.dof == 7 and kept.locked == {} and kept.joint_names[-1] == "jointGripper"
    with pytest.raises(RobotError, match="both locked .--lock. and kept .--keep."):
        get_robot(urdf, ee_frame="link06", keep=["jointGripper"], lock={"jointGripper": -0.1})
    with pytest.raises(RobotError, match=r"--lock jointGripper=0.5: give a finite position inside its limits"):
        get_robot(urdf, ee_frame="link06", lock={"jointGripper": 0.5})
    with pytest.raises(RobotError, match=r"--lock jointGripper=nan"):
        get_robot(urdf, ee_frame="link06", lock={"jointGripper": math.nan})
    with pytest.raises(RobotError, match=r"--keep joint3: the joint is on the chain to link06"):
        get_robot(urdf, ee_frame="link06", keep=["joint3"])
    with pytest.raises(RobotError, match=r"--keep gripperStator: the joint is fixed"):
        get_robot(urdf, ee_frame="link06", keep=["gripperStator"])
    with pytest.raises(RobotError, match="joint 'nope' does not exist"):
        get_robot(urdf, ee_frame="link06", keep=["nope"])


def test_mimic_joints_follow_their_locked_leader_or_are_refused() -> None:
    """The Panda's finger_joint2 mimics finger_joint1: locking the leader at 0.03 locks the follower at
    multiplier * 0.03 + offset; keeping the leader would leave the follower's coupling unkept: refused."""
    from ilckit.robots import get_robot
    from ilckit.robots.panda import robots_dir

    urdf = str(robots_dir() / "panda_description" / "urdf" / "panda.urdf")
    robot = get_robot(urdf, ee_frame="panda_hand_tcp", lock={"panda_finger_joint1": 0.03})
    assert robot.locked == {"panda_finger_joint1": 0.03, "panda_finger_joint2": 0.03}  # multiplier 1, offset 0
    assert robot.lock_reasons["panda_finger_joint1"] == "given"
    with pytest.raises(RobotError, match="'panda_finger_joint2' mimics 'panda_finger_joint1'"):
        get_robot(urdf, ee_frame="panda_hand_tcp", keep=["panda_finger_joint1"])


def test_a_mimic_multiplier_and_offset_are_applied(tmp_path: Path) -> None:
    text = (BROKEN / "mimic_on_chain.urdf").read_text()
    # j2 off the chain: a second tool on l1, and the mimic's leader j1 locked
    tip = '<link name="tip"/><joint name="t2" type="fixed"><parent link="l1"/><child link="tip"/></joint></robot>'
    text = text.replace("</robot>", tip).replace('multiplier="2"', 'multiplier="2" offset="0.1"')
    urdf = tmp_path / "m.urdf"
    urdf.write_text(text.replace('<joint name="j1" type="revolute">', '<joint name="j0" type="revolute">'
                                 '<parent link="base"/><child link="l0"/><axis xyz="1 0 0"/><limit lower="-1" '
                                 'upper="1" effort="1" velocity="1"/></joint><link name="l0"><inertial><mass value='
                                 '"1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>'
                                 '</link><joint name="j1" type="revolute">'))  # fmt: skip
    from ilckit.robots.base import build_robot

    robot = build_robot(urdf, ee_frame="tip", lock={"j1": 0.3}, keep=["j0"])
    assert robot.locked["j2"] == pytest.approx(2 * 0.3 + 0.1)
    assert robot.joint_names == ["j0"]
    with pytest.raises(RobotError, match="no moving joints left after locking j1, j0, j2; lock fewer"):
        build_robot(urdf, ee_frame="tip", lock={"j1": 0.3})


def test_continuous_joints_have_one_coordinate() -> None:
    """Kinova's joints 1, 4, 6 are continuous: Pinocchio would give them cos and sin (nq 2); ilckit writes them as
    unbounded revolute joints, so q has one angle per joint, the limits are infinite, and the home search uses
    +-pi for them."""
    from ilckit.model import NominalModel
    from ilckit.robots import get_robot
    from ilckit.robots.panda import robots_dir

    robot = get_robot(str(robots_dir() / "kinova_description/robots/kinova.urdf"), ee_frame="j2s6s200_end_effector")
    assert NominalModel(robot).nq == 6
    kinds = [j.type for j in robot.tree.moving_joints]
    assert kinds == ["continuous", "revolute", "revolute", "continuous", "revolute", "continuous"]
    assert np.all(np.isinf(robot.q_min[[0, 3, 5]])) and np.all(np.isfinite(robot.q_min[[1, 2, 4]]))
    assert np.all(np.abs(robot.q_home[[0, 3, 5]]) <= 0.8 * math.pi + 1e-12)


def test_fixed_links_merge_into_one_body_like_pinocchio() -> None:
    """MuJoCo gets one body per Pinocchio body (a root link named world is the world body); a frame link's
    zero inertia merged into its parent needs no floor; every link keeps its site."""
    import mujoco

    from ilckit.model import NominalModel
    from ilckit.robots import get_robot
    from ilckit.robots.panda import robots_dir
    from ilckit.sim.mismatch import Mismatch
    from ilckit.sim.plant import Plant

    for path, ee in (("ur_description/urdf/ur5_robot.urdf", "tool0"), ("so_arm_description/urdf/so101.urdf",
                                                                       "gripper_frame_link")):  # fmt: skip
        robot = get_robot(str(robots_dir() / path), ee_frame=ee)
        plant = Plant(robot, mismatch=Mismatch(), dt=1e-3)
        static_root = robot.tree.root != "world"
        assert plant.model.nbody == NominalModel(robot).model.njoints + static_root
        for link in robot.tree.links:
            assert mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_SITE, link) >= 0
    # SO-101's gripper_frame_link (a point mass, zero inertia) no longer needs MuJoCo's smallest inertia
    assert np.all(plant.model.body_inertia[1:] > 1e-9)


def test_defaults_for_any_arm_are_what_the_readme_says() -> None:
    """Home inside the limits with 10 % margins, the TCP in front of the base, condition below 30; the impedance
    gains critically damped on the apparent masses; the sinusoids inside a quarter of the range and speed."""
    from ilckit.model import NominalModel
    from ilckit.references import sinusoid_mixture
    from ilckit.robots import defaults, get_robot
    from ilckit.robots.panda import robots_dir

    robot = get_robot(str(robots_dir() / "ur_description/urdf/ur5_robot.urdf"), ee_frame="tool0")
    model = NominalModel(robot)
    lo, hi = defaults.sample_space(robot)
    assert np.all(robot.q_home >= lo) and np.all(robot.q_home <= hi)
    p, _ = model.pose(robot.q_home)
    reach = robot.home_choice["reach"]
    assert p[0] >= 0.3 * reach and abs(p[1]) <= 0.5 * p[0] and p[2] >= 0
    scale = np.diag([1 / reach] * 3 + [1] * 3)
    condition = np.linalg.cond(scale @ model.jacobian(robot.q_home))
    assert condition == pytest.approx(robot.home_choice["condition"], abs=0.01)
    assert robot.home_choice["condition"] < defaults.CONDITION_TARGET
    stiffness, damping, bandwidths = defaults.impedance_gains(robot, model)
    stiffness, damping = np.array(stiffness), np.array(damping)
    jac, mass = model.jacobian(robot.q_home), model.mass_matrix(robot.q_home)
    apparent = 1 / np.diag(jac @ np.linalg.solve(mass, jac.T))  # Khatib's effective mass along each axis
    for block, w in zip((slice(0, 3), slice(3, 6)), bandwidths, strict=True):
        np.testing.assert_allclose(stiffness[block], apparent[block] * w**2, rtol=1e-12)
        np.testing.assert_allclose(damping[block], 2 * apparent[block] * w, rtol=1e-12)  # critically damped
        # the sampled damping is stable: the joint-space damping rate times dt is at most 0.5
        d = np.zeros(6)
        d[block] = damping[block]
        rate = np.linalg.eigvals(np.linalg.solve(mass, jac.T @ np.diag(d) @ jac)).real.max() * 1e-3
        assert rate <= 0.5 + 1e-9
    assert bandwidths == (12.0, 36.0)  # the UR5 keeps the stated bandwidths at 1 kHz
    # at 50 Hz both are lowered, each to the edge of stability: the damping rate times dt is 0.5
    _, damping_slow, slow = defaults.impedance_gains(robot, model, 0.02)
    damping_slow = np.array(damping_slow)
    for block, w, target in zip((slice(0, 3), slice(3, 6)), slow, (12.0, 36.0), strict=True):
        d = np.zeros(6)
        d[block] = damping_slow[block]
        assert w < target
        assert np.linalg.eigvals(np.linalg.solve(mass, jac.T @ np.diag(d) @ jac)).real.max() * 0.02 == pytest.approx(
            0.5
        )
    ref = sinusoid_mixture(robot.q_home, 10.0, 1e-3, scale=defaults.sinusoid_scale(robot))
    room = np.minimum(robot.q_home - robot.q_min, robot.q_max - robot.q_home)
    assert np.all(np.abs(ref.q - robot.q_home).max(axis=0) <= 0.25 * room + 1e-12)
    assert np.all(np.abs(ref.qd).max(axis=0) <= 0.25 * robot.qd_max + 1e-12)


def test_typical_mismatch_for_a_urdf_robot(tmp_path: Path) -> None:
    """--mismatch typical works for any robot: masses within +-10 %, Coulomb 1 % of the torque limit, viscous
    1 % of it at the speed limit; seeded, and stated in the trial's metadata."""
    from ilckit.robots import get_robot
    from ilckit.robots.panda import robots_dir
    from ilckit.sim.typical import typical_mismatch

    robot = get_robot(str(robots_dir() / "ur_description/urdf/ur5_robot.urdf"), ee_frame="tool0")
    mismatch = typical_mismatch(robot, seed=3)
    np.testing.assert_allclose(mismatch.coulomb, 0.01 * robot.tau_max, rtol=1e-12)
    np.testing.assert_allclose(np.array(mismatch.viscous) * robot.qd_max, 0.01 * robot.tau_max, rtol=1e-12)
    assert all(0.9 <= v <= 1.1 for v in mismatch.mass_scale.values())  # type: ignore[union-attr]
    assert mismatch == typical_mismatch(robot, seed=3) and mismatch != typical_mismatch(robot, 4)
    out = tmp_path / "t.npz"
    assert cli.main(["simulate", "--robot", str(robot.urdf_path), "--ee-frame", "tool0", "--duration", "2",
                     "--out", str(out), "--quiet", "--seed", "3"]) == 0  # fmt: skip
    from ilckit.trial import Trial

    assert Trial.load(out).metadata["mismatch"]["coulomb"] == pytest.approx(list(mismatch.coulomb))


def test_inertials_file_supplies_a_ros_industrial_arm(tmp_path: Path) -> None:
    """The KR 16-2 (no inertials, effort 0) builds with --inertials; a bad file is refused naming the table."""
    from ilckit.model import NominalModel
    from ilckit.robots import get_robot

    urdf = str(EXAMPLES / "kuka_kr16_2.urdf")
    robot = get_robot(urdf, ee_frame="tool0", inertials=EXAMPLES / "kuka_kr16_2_inertials.toml")
    assert robot.dof == 6 and np.all(np.isinf(robot.tau_max))
    assert np.linalg.eigvalsh(NominalModel(robot).mass_matrix(robot.q_home)).min() > 0
    bad = tmp_path / "bad.toml"
    for text, message in (
        ("[link_1]\nmass = 1.0\ncom = [0, 0, 0]\n", r"\[link_1\] lacks inertia"),
        ("[link_9]\nmass = 1.0\ncom = [0, 0, 0]\ninertia = [1, 1, 1, 0, 0, 0]\n", "link_9, which are not links"),
        ("[link_1]\nmass = 1.0\ncom = [0, 0]\ninertia = [1, 1, 1, 0, 0, 0]\n", "com needs 3 numbers"),
        ("[link_1]\nmass = 1.0\ncom = [0, 0, 0]\ninertia = [1, 1, 3, 0, 0, 0]\n", "'link_1' has an impossible inertia"),
        ("[link_1\n", "is not valid TOML"),
    ):
        bad.write_text(text)
        with pytest.raises(RobotError, match=message):
            get_robot(urdf, ee_frame="tool0", inertials=bad)
    with pytest.raises(RobotError, match="does not exist"):
        get_robot(urdf, ee_frame="tool0", inertials=tmp_path / "none.toml")


def test_ros_industrial_layouts_build_with_their_conventions() -> None:
    """ROS-Industrial descriptions: effort="0" taken as unlimited and said; meshes of uninstalled packages left out
    and said once per role; no world link (base_link is the root)."""
    from ilckit.robots.base import build_robot
    from ilckit.robots.inertials import load_inertials

    inertials = load_inertials(EXAMPLES / "kuka_kr16_2_inertials.toml")
    robot = build_robot(EXAMPLES / "kuka_kr16_2.urdf", ee_frame="tool0", inertials=inertials)
    assert robot.tree.root == "base_link"
    text = " | ".join(robot.assumptions)
    assert "no effort limit in the URDF for joint_a1, joint_a2, joint_a3, joint_a4, joint_a5, joint_a6" in text
    assert text.count("collision mesh(es)") == 1 and text.count("visual mesh(es)") == 1
    assert "package 'kuka_kr16_support' not found" in text
    assert json.dumps(robot.metadata())  # JSON-ready


def test_inspect_reports_what_ilckit_will_do(capsys) -> None:  # type: ignore[no-untyped-def]
    """``robots --inspect``: chain, DOF and limits, locks with reasons, inertias found/merged/missing, meshes,
    home with its condition number, defaults and warnings; a refused URDF gets the report and exit 2."""
    from ilckit.robots.panda import robots_dir

    urdf = str(robots_dir() / "z1_description" / "urdf" / "z1.urdf")
    assert cli.main(["robots", "--inspect", urdf, "--ee-frame", "link06", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert [c["joint"] for c in report["chain"]][:2] == ["base_static_joint", "joint1"] and report["dof"] == 6
    assert report["locked"] == [{"joint": "jointGripper", "position": 0.0,
                                 "reason": "not on the chain from world to link06"}]  # fmt: skip
    assert report["joints"][1] == {"name": "joint2", "type": "revolute", "lower": 0.0, "upper": pytest.approx(2.96706),
                                   "velocity": 3.1415, "effort": 60.0}  # fmt: skip
    # after locking, the gripper's moving jaw is merged into link06 too
    assert report["inertias"]["merged"]["link06"] == ["gripperStator", "gripperMover"]
    assert "world" in report["inertias"]["missing"]
    assert len(report["meshes"]["skipped"]) == 9 and all(".dae" in m["reason"] for m in report["meshes"]["skipped"])
    assert report["home"]["condition"] < 30 and len(report["home"]["q_home"]) == 6
    assert report["defaults"]["computed_torque"]["bandwidth"] == 30.0
    assert any(w.startswith("home chosen automatically") for w in report["warnings"])
    # text, with the end-effector guessed from the chain tips
    assert cli.main(["robots", "--inspect", urdf]) == 0
    text = capsys.readouterr().out
    assert "took 'gripperMover', the tip with the most moving joints (7)" in text and "condition" in text
    # refused: the report of what was found, then one error line
    assert cli.main(["robots", "--inspect", str(EXAMPLES / "kuka_kr16_2.urdf"), "--json"]) == 2
    out, err = capsys.readouterr()
    report = json.loads(out)
    assert report["inertias"]["found"] == [] and report["inertias"]["merged"]["link_6"] == ["flange", "tool0"]
    assert "have no mass" in report["refused"] and err.count("\n") == 1
    assert cli.main(["robots", "--json"]) == 2 and "--json applies with --inspect URDF" in capsys.readouterr().err


PUBLIC = {  # every arm of example-robot-data: URDF, end-effector link, joints locked by default
    "ur3": ("ur_description/urdf/ur3_robot.urdf", "tool0", []),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0", []),
    "ur10": ("ur_description/urdf/ur10_robot.urdf", "tool0", []),
    "ur5-gripper": ("ur_description/urdf/ur5_gripper.urdf", "ee_link", []),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", "link7", []),
    "z1": ("z1_description/urdf/z1.urdf", "link06", ["jointGripper"]),
    "kinova": ("kinova_description/robots/kinova.urdf", "j2s6s200_end_effector", []),
    "so100": ("so_arm_description/urdf/so100.urdf", "gripper", ["gripper"]),
    "so101": ("so_arm_description/urdf/so101.urdf", "gripper_frame_link", ["gripper"]),
    "panda-7-joints": (
        "panda_description/urdf/panda.urdf",
        "panda_hand_tcp",
        ["panda_finger_joint1", "panda_finger_joint2"],
    ),
    "talos-left-arm": ("talos_data/robots/talos_left_arm.urdf", "arm_left_7_link", ["gripper_left_joint"]),
}


@pytest.mark.parametrize("name", sorted(PUBLIC))
def test_every_public_arm_model_is_its_plant(name: str) -> None:
    """With no mismatch, Pinocchio's M, G, J, TCP pose and bias forces at speed equal MuJoCo's to 1e-6 at seeded
    configurations: the merged bodies, locked joints and continuous joints describe one mechanism."""
    import mujoco

    from ilckit.model import NominalModel
    from ilckit.robots import get_robot
    from ilckit.robots.panda import robots_dir

    spec = importlib.util.spec_from_file_location("model_checks", Path(__file__).parent / "test_model.py")
    checks = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    spec.loader.exec_module(checks)  # type: ignore[union-attr]
    assert_model_is_plant, random_configurations = checks.assert_model_is_plant, checks.random_configurations
    path, ee, _ = PUBLIC[name]
    robot = get_robot(str(robots_dir() / path), ee_frame=ee)
    model, plant = assert_model_is_plant(robot, count=5)
    rng = np.random.default_rng(1)
    for q in random_configurations(robot, 3):
        qd = rng.uniform(-1, 1, robot.dof)
        plant.data.qpos[:], plant.data.qvel[:] = q, qd
        mujoco.mj_forward(plant.model, plant.data)
        expected = model.inverse_dynamics(q, qd, np.zeros(robot.dof))
        np.testing.assert_allclose(expected, plant.data.qfrc_bias, atol=1e-6, rtol=0)
    assert isinstance(model, NominalModel)


@pytest.mark.parametrize("name", sorted(PUBLIC))
def test_every_public_arm_runs_with_the_defaults(name: str, tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    """3 s under computed torque and under impedance with the default options (typical mismatch, chosen home,
    gains and scaled references): finite states; the locked joints are the off-chain ones."""
    from ilckit.robots.panda import robots_dir
    from ilckit.trial import Trial

    path, ee, locked = PUBLIC[name]
    for controller in ("computed-torque", "impedance"):
        out = tmp_path / f"{controller}.npz"
        argv = ["simulate", "--robot", str(robots_dir() / path), "--ee-frame", ee, "--controller", controller,
                "--duration", "3", "--out", str(out), "--quiet"]  # fmt: skip
        assert cli.main(argv) == 0, capsys.readouterr().err
        trial = Trial.load(out)
        assert all(np.all(np.isfinite(v)) for v in trial.arrays.values())
        assert len(trial.t) == 3001
        assert sorted(trial.metadata["robot"]["locked"]) == sorted(locked)
        if controller == "impedance":  # a sane default: the TCP follows within a few cm and a few tenths of a radian
            from ilckit.geometry import pose_error_series

            error = np.abs(pose_error_series(trial["ref_pose"], trial["pose"])).max(axis=0)
            assert error[:3].max() < 0.15 and error[3:].max() < 0.5, (name, error)


def _rows(folder: Path) -> list[dict]:  # type: ignore[type-arg]
    return [json.loads(line) for line in (folder / "summary.jsonl").read_text().splitlines()]


def test_irlc_learns_on_a_ur5_under_impedance(tmp_path: Path) -> None:
    """``ilckit learn`` on a URDF arm with every default: IRLC's V (eq. 21) falls at every iteration, and with the
    full error rate the TCP error falls with it (README, Your robot)."""
    from ilckit.robots.panda import robots_dir

    urdf = str(robots_dir() / "ur_description/urdf/ur5_robot.urdf")
    argv = ["learn", "--robot", urdf, "--ee-frame", "tool0", "--method", "irlc", "--iterations", "5", "--quiet"]
    assert cli.main([*argv, "--error-rate", "full", "--out", str(tmp_path / "full")]) == 0
    rows = _rows(tmp_path / "full")
    v = [r["V"] for r in rows]
    assert all(b < a for a, b in zip(v, v[1:], strict=False)) and v[-1] < 0.25 * v[0]
    error = [r["position_rms_mm"] for r in rows]
    assert all(b < a for a, b in zip(error, error[1:], strict=False)) and error[-1] < 0.5 * error[0]


def test_irlc_with_the_papers_error_rate_slows_the_ur5(tmp_path: Path) -> None:
    """The README's finding: with e_dot = -xi_dot, eq. (16) is at rest where R e = xi_dot, so V falls while the TCP
    error rises towards RMS(xi_dot_R) / R and the TCP slows down."""
    from ilckit.robots.panda import robots_dir
    from ilckit.trial import Trial

    urdf = str(robots_dir() / "ur_description/urdf/ur5_robot.urdf")
    out = tmp_path / "paper"
    argv = ["learn", "--robot", urdf, "--ee-frame", "tool0", "--method", "irlc", "--iterations", "4", "--quiet"]
    assert cli.main([*argv, "--out", str(out)]) == 0
    rows = _rows(out)
    v, error = [r["V"] for r in rows], [r["position_rms_mm"] for r in rows]
    assert all(b < a for a, b in zip(v, v[1:], strict=False))
    assert all(b > a for a, b in zip(error, error[1:], strict=False))
    speed = []
    for i in range(4):
        trial = Trial.load(out / f"trial_{i:03d}.npz")
        speed.append(float(np.sqrt(np.mean(np.sum(trial["twist"][:, :3] ** 2, axis=1)))))
    assert all(b < a for a, b in zip(speed, speed[1:], strict=False))
    ref_speed = np.linalg.norm(np.gradient(trial["ref_pose"][:, :3], 1e-3, axis=0), axis=1)
    limit = 1000 * np.sqrt(np.mean(ref_speed**2)) / 2.5  # RMS of |xi_dot_R| / R [mm], R = 2.5 1/s
    assert error[0] < error[-1] < limit


def test_control_based_ilc_learns_on_a_kuka_under_computed_torque_and_dob(tmp_path: Path) -> None:
    """A ROS-Industrial KR 16-2 with --inertials, CT + DOB, control-based ILC: the joint RMS error norm falls
    by more than 5x in two iterations (README, Your robot)."""
    urdf = str(EXAMPLES / "kuka_kr16_2.urdf")
    inertials = str(EXAMPLES / "kuka_kr16_2_inertials.toml")
    argv = ["learn", "--robot", urdf, "--ee-frame", "tool0", "--inertials", inertials, "--controller",
            "computed-torque", "--dob", "--method", "ctrl-ilc", "--iterations", "3", "--quiet",
            "--out", str(tmp_path / "kr16")]  # fmt: skip
    assert cli.main(argv) == 0
    error = [r["error_norm"] for r in _rows(tmp_path / "kr16")]
    assert error[1] < error[0] / 5 and error[2] <= error[1]


def _arm(tmp_path: Path, extra: str = "", name: str = "arm.urdf") -> Path:
    """The broken corpus's two-joint arm (fixed axes), with ``extra`` before </robot>."""
    text = (BROKEN / "zero_axis.urdf").read_text().replace('axis xyz="0 0 0"', 'axis xyz="0 1 0"')
    path = tmp_path / name
    path.write_text(text.replace("</robot>", extra + "</robot>"))
    return path


def test_mimic_followers_lock_in_any_order_and_in_chains(tmp_path: Path) -> None:
    """A follower listed before its leader, and a follower of a follower, lock where their leaders are (the TIAGo
    Pro's gripper has both)."""
    from ilckit.robots import get_robot
    from ilckit.robots.base import build_robot
    from ilckit.robots.panda import robots_dir

    finger = ('<link name="{c}"><inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" '
              'ixz="0" iyz="0"/></inertial></link><joint name="{j}" type="revolute"><parent link="{p}"/><child '
              'link="{c}"/><axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/>{m}'
              '</joint>')  # fmt: skip
    mimic = '<mimic joint="{0}" multiplier="{1}" offset="{2}"/>'
    extra = (
        finger.format(c="f2", j="follower2", p="l1", m=mimic.format("follower1", 2, 0.1))  # a follower of a follower
        + finger.format(c="f1", j="follower1", p="l1", m=mimic.format("leader", -1, 0.0))  # listed before its leader
        + finger.format(c="f0", j="leader", p="l1", m="")
    )
    robot = build_robot(_arm(tmp_path, extra), ee_frame="tool", lock={"leader": 0.2})
    assert robot.locked["follower1"] == pytest.approx(-0.2) and robot.locked["follower2"] == pytest.approx(-0.3)
    assert robot.lock_reasons["follower2"] == "mimics follower1 (off the chain to tool)"
    unlocked = build_robot(_arm(tmp_path, extra), ee_frame="tool")  # the leader locked at 0 by default
    assert unlocked.locked == {"leader": 0.0, "follower1": 0.0, "follower2": pytest.approx(0.1)}
    tiago = get_robot(str(robots_dir() / "tiago_pro_description/robots/tiago_pro.urdf"), ee_frame="arm_left_7_link")
    assert tiago.dof == 8 and any(r.startswith("mimics ") for r in tiago.lock_reasons.values())


def test_one_joint_arm_and_a_long_chain(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    from ilckit.robots.panda import robots_dir

    pendulum = str(robots_dir() / "double_pendulum_description/urdf/double_pendulum.urdf")
    argv = ["simulate", "--robot", pendulum, "--ee-frame", "link2", "--lock", "joint1=0", "--controller",
            "computed-torque", "--duration", "1.5", "--out", str(tmp_path / "p.npz"), "--quiet"]  # fmt: skip
    assert cli.main(argv) == 0, capsys.readouterr().err
    parents = ["l2"] + [f"c{k}" for k in range(299)]
    links = "".join(f'<link name="c{k}"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" '
                    f'iyz="0"/></inertial></link><joint name="k{k}" type="revolute"><parent link="{parents[k]}"/>'
                    f'<child link="c{k}"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/>'
                    "</joint>" for k in range(300))  # fmt: skip
    rc, err, _ = _simulate(["--robot", str(_arm(tmp_path, links, "long.urdf")), "--ee-frame", "c299"], tmp_path, capsys)
    assert rc == 2 and "a chain is more than 256 links deep" in err


def test_q_home_is_checked_and_keeps_the_scaled_motion(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    """--q-home: one finite value per joint inside the limits; the point-to-point motion is scaled by the reach all
    the same, and the home is in the trial's metadata."""
    from ilckit.model import NominalModel
    from ilckit.references import POINT_TO_POINT_DISPLACEMENT
    from ilckit.robots import defaults, get_robot
    from ilckit.robots.panda import robots_dir
    from ilckit.trial import Trial

    urdf = str(robots_dir() / "so_arm_description/urdf/so101.urdf")
    auto = get_robot(urdf, ee_frame="gripper_frame_link")
    given = get_robot(urdf, ee_frame="gripper_frame_link", q_home=auto.q_home)
    moves = [
        defaults.point_to_point_displacement(r, NominalModel(r), POINT_TO_POINT_DISPLACEMENT) for r in (auto, given)
    ]
    np.testing.assert_allclose(moves[0], moves[1], rtol=1e-9)
    assert np.linalg.norm(moves[1]) < 0.6 * np.linalg.norm(POINT_TO_POINT_DISPLACEMENT)  # a small arm's motion
    home = ",".join(f"{v:.6f}" for v in auto.q_home)
    base = ["--robot", urdf, "--ee-frame", "gripper_frame_link"]
    for bad, message in ((home + ",0", "--q-home has 6 value(s); give 5 finite numbers"),
                         ("nan," + home.split(",", 1)[1], "not all finite"), ("0", "--q-home has 1 value(s)"),
                         ("9,0,0,0,0", "shoulder_pan outside the joint limits"),
                         ("", "give comma-separated numbers")):  # fmt: skip
        rc, err, _ = _simulate([*base, "--q-home", bad], tmp_path, capsys)
        assert rc == 2 and message in err, (bad, err)
    rc, err, out = _simulate([*base, "--q-home", home], tmp_path, capsys, "2")
    assert rc == 0, err
    np.testing.assert_allclose(Trial.load(out).metadata["robot"]["q_home"], auto.q_home, atol=1e-6)


def test_user_choices_and_open_limits_are_in_the_warnings(tmp_path: Path) -> None:
    from ilckit.robots import get_robot

    robot = get_robot(str(EXAMPLES / "kuka_kr16_2.urdf"), ee_frame="tool0", tau_max=[500.0],
                      inertials=EXAMPLES / "kuka_kr16_2_inertials.toml")  # fmt: skip
    text = " | ".join(robot.assumptions)
    assert "torque limits from --tau-max: 500 N m" in text
    assert "mass properties of link_1, link_2, link_3, link_4, link_5, link_6 from --inertials" in text
    text = _arm(tmp_path).read_text()
    limit = '<limit lower="-2" upper="2" effort="10" velocity="2"/>'
    first = text.index(limit) + len(limit)
    path = text[:first] + text[first:].replace(limit, '<limit effort="10" velocity="2"/>', 1)  # j2: no position limits
    free = tmp_path / "free.urdf"
    free.write_text(path)
    robot = get_robot(str(free), ee_frame="tool", package_dirs={"nowhere": tmp_path})
    text = " | ".join(robot.assumptions)
    assert "no position limits in the URDF for j2: taken as unlimited" in text
    assert "--package-dir nowhere: no mesh of the URDF names that package" in text


def test_broken_meshes_are_left_out_with_the_reason(tmp_path: Path) -> None:
    """A Git LFS pointer or an ASCII STL in place of a binary STL: skipped and said, the robot still builds."""
    from ilckit.robots import get_robot
    from ilckit.sim.plant import Plant

    (tmp_path / "lfs.stl").write_text("version https://git-lfs.github.com/spec/v1\noid sha256:0\nsize 1\n")
    (tmp_path / "ascii.stl").write_text("solid x\nendsolid x\n")
    meshes = "".join(f'<link name="m{k}"><collision><geometry><mesh filename="{f}"/></geometry></collision></link>'
                     f'<joint name="mj{k}" type="fixed"><parent link="l2"/><child link="m{k}"/></joint>'
                     for k, f in enumerate(("lfs.stl", "ascii.stl")))  # fmt: skip
    robot = get_robot(str(_arm(tmp_path, meshes)), ee_frame="tool")
    reasons = sorted(m.reason for m in robot.tree.meshes)
    assert reasons == ["a Git LFS pointer, not the mesh (run git lfs pull)",
                       "an ASCII or damaged STL (MuJoCo reads binary STL)"]  # fmt: skip
    assert Plant(robot).model.nmesh == 0


def test_a_link_named_world_below_the_root_and_impossible_inertias_that_move_or_not(tmp_path: Path) -> None:
    """MuJoCo reserves the body name 'world': a link of that name below the root gets another body name. An
    impossible inertia on a link fixed to the base moves nothing: used as given and said; on a link merged into a
    moving body (a locked finger, a sensor on the arm) it is refused; iCub-sized round-off in a zero inertia is no
    impossibility."""
    from ilckit.robots import get_robot
    from ilckit.sim.plant import Plant

    bad = ('<inertial><mass value="0.1"/><inertia ixx="1e-3" iyy="1e-3" izz="5e-3" ixy="0" ixz="0" iyz="0"/>'
           "</inertial>")  # fmt: skip
    extra = (f'<link name="world">{bad}</link><joint name="w" type="fixed"><parent link="base"/><child link="world"/>'
             '</joint><link name="dust"><inertial><mass value="0.1"/><inertia ixx="0" iyy="0" izz="0" ixy="0" '
             'ixz="1.36e-20" iyz="0"/></inertial></link><joint name="dj" type="fixed"><parent link="l2"/>'
             '<child link="dust"/></joint>')  # fmt: skip
    robot = get_robot(str(_arm(tmp_path, extra)), ee_frame="tool")
    assert any("link 'world' has an impossible inertia" in a and "fixed to the base" in a for a in robot.assumptions)
    assert not any("'dust'" in a for a in robot.assumptions)
    Plant(robot)  # builds: the body the world link is merged into is the (static) base
    moving = (
        f'<link name="mount">{bad}</link><joint name="m" type="fixed"><parent link="l1"/><child link="mount"/></joint>'
    )
    with pytest.raises(RobotError, match="link 'mount' has an impossible inertia"):
        get_robot(str(_arm(tmp_path, moving, "moving.urdf")), ee_frame="tool")


def test_update_checks_a_urdf_without_inertials_by_its_kinematics() -> None:
    """``ilckit update --robot`` needs the kinematics only for its joint check: a ROS-Industrial URDF serves it."""
    from ilckit.update.robot import robot_model

    model = robot_model(str(ROS_INDUSTRIAL / "abb_irb140.urdf"), "tool0")
    assert model.kinematics_only and model.nq == 6
    warnings: list[str] = []
    from ilckit.update.robot import conditions

    assert conditions("abb_irb140.urdf", model, None, None, warnings) == {
        "checked": False, "reason": "the URDF's mass properties do not serve a dynamics model"}  # fmt: skip
    assert "conditions (18)-(20) not checked" in warnings[0]


def test_inspect_states_what_simulate_does(capsys) -> None:  # type: ignore[no-untyped-def]
    """The DOB cut-offs and impedance bandwidths inspect reports are the ones the commands use; bad flags exit 2."""
    from ilckit.robots.panda import robots_dir

    urdf = str(robots_dir() / "xarm_description/urdf/xarm7.urdf")
    assert cli.main(["robots", "--inspect", urdf, "--ee-frame", "link7", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["defaults"]["computed_torque"]["dob_cutoff"] == [15.0] * 7
    bandwidth = report["defaults"]["impedance"]["bandwidth"]
    assert bandwidth == {"translation": 12.0, "rotation": 36.0, "target": [12.0, 36.0]}
    assert cli.main(["robots", "--inspect", urdf, "--tau-max", "nan"]) == 2
    assert "--tau-max nan: give finite torque limits > 0" in capsys.readouterr().err
    assert cli.main(["robots", "--inspect", str(EXAMPLES)]) == 2
    assert "is a folder; give the path of a .urdf file" in capsys.readouterr().err
    ur5 = str(robots_dir() / "ur_description/urdf/ur5_robot.urdf")
    assert cli.main(["robots", "--inspect", ur5, "--ee-frame", "tool0", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["defaults"]["computed_torque"]["dob_cutoff"] == [15, 15, 8, 15, 30, 30]


def test_lowered_impedance_bandwidth_is_said_and_check_irlc_needs_six_joints(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    from ilckit.robots.panda import robots_dir
    from ilckit.trial import Trial

    urdf = str(robots_dir() / "xarm_description/urdf/xarm7.urdf")
    args = ["--robot", urdf, "--ee-frame", "link7", "--mismatch", "none", "--dt", "0.01"]
    rc, err, out = _simulate(args, tmp_path, capsys, "2")
    assert rc == 0, err
    assert any(w.startswith("default impedance bandwidth lowered: rotation 13.1 rad/s (not 36)")
               for w in Trial.load(out).metadata["warnings"])  # fmt: skip
    so101 = str(robots_dir() / "so_arm_description/urdf/so101.urdf")
    assert cli.main(["check", "irlc", "--robot", so101, "--ee-frame", "gripper_frame_link", "--quiet"]) == 2
    assert "need the Cartesian inertia M_xi of a robot with at least 6 joints; 'so101_new_calib' has 5" in (
        capsys.readouterr().err)  # fmt: skip


def test_gains_stay_finite_on_axes_an_arm_cannot_move_and_clipped_mimics_are_said(tmp_path: Path) -> None:
    from ilckit.model import NominalModel
    from ilckit.robots import defaults, get_robot
    from ilckit.robots.base import build_robot
    from ilckit.robots.panda import robots_dir

    pendulum = get_robot(str(robots_dir() / "double_pendulum_description/urdf/double_pendulum.urdf"),
                         ee_frame="link2", lock={"joint1": 0.0})  # fmt: skip
    stiffness, damping, _ = defaults.impedance_gains(pendulum, NominalModel(pendulum))
    assert max(stiffness) < 1e4 and max(damping) < 1e3 and min(stiffness) > 0
    finger = ('<link name="f"><inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" '
              'ixz="0" iyz="0"/></inertial></link><joint name="g" type="prismatic"><parent link="l1"/><child '
              'link="f"/><axis xyz="1 0 0"/><limit lower="-0.05" upper="0.05" effort="1" velocity="1"/>'
              '<mimic joint="j1" multiplier="1"/></joint>')  # fmt: skip
    text = _arm(tmp_path, finger).read_text().replace('<link name="tool"/>', '<link name="tool"/><link name="tip"/>')
    text = text.replace("</robot>", '<joint name="tj" type="fixed"><parent link="l1"/><child link="tip"/></joint>'
                        "</robot>")  # fmt: skip
    (tmp_path / "m.urdf").write_text(text)
    robot = build_robot(tmp_path / "m.urdf", ee_frame="tip", lock={"j1": 0.5}, keep=["j2"])
    assert robot.locked["g"] == 0.05 and "clipped from 0.5 to its limit" in robot.lock_reasons["g"]
    with pytest.raises(RobotError, match="--q-home"):
        get_robot(str(robots_dir() / "ur_description/urdf/ur5_robot.urdf"), ee_frame="tool0", q_home=[[0.0] * 6])
