"""Robot descriptions: the Panda, the RA605, or any URDF."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ilckit.errors import RobotError
from ilckit.registry import Registry
from ilckit.robots.base import Robot, build_robot
from ilckit.robots.panda import panda, panda7
from ilckit.robots.ra605 import ra605


@dataclasses.dataclass(frozen=True)
class RobotEntry:
    """One robot a run can name.

    Attributes:
        name: What ``--robot`` takes.
        description: One line (``ilckit robots``).
        build: ``() -> Robot``.
        named_plants: It has named plants (``calibrated``, ``estimate``: ``ilckit.sim.plants``), which
            ``ilckit calibrate`` measures and fits.
    """

    name: str
    description: str
    build: Callable[[], Robot]
    named_plants: bool = False


#: The built-in robots by name (entry points: group ``ilckit.robots``); any URDF also works by its path.
BUILTIN: Registry[RobotEntry] = Registry("robot", "ilckit.robots")
BUILTIN.add(RobotEntry(
    "panda", "Franka Emika Panda, joints 1-6 (joint 7 locked at pi/2), TCP panda_hand_tcp", panda, named_plants=True
))  # fmt: skip
BUILTIN.add(RobotEntry(
    "ra605", "HIWIN RA605-710 from its DH table, 6 joints, flange frame tool0 (masses estimated)", ra605,
    named_plants=True,
))  # fmt: skip
BUILTIN.add(RobotEntry(
    "panda7", "Franka Emika Panda, all 7 joints (as franka_ros's example controllers run it), TCP panda_hand_tcp",
    panda7,
))  # fmt: skip
BUILTIN.seal()


def with_named_plants() -> tuple[str, ...]:
    """The built-in robots that have named plants (``RobotEntry.named_plants``)."""
    return tuple(entry.name for entry in BUILTIN.entries() if entry.named_plants)


def get_robot(
    name_or_path: str,
    *,
    ee_frame: str | None = None,
    lock: dict[str, float] | None = None,
    tau_max: object = None,
    keep: tuple[str, ...] | list[str] = (),
    package_dirs: dict[str, Path] | None = None,
    inertials: str | Path | None = None,
    q_home: object = None,
    dynamics: bool = True,
) -> Robot:
    """A built-in robot by name, or a robot from a URDF path.

    A URDF robot gets the defaults of :mod:`ilckit.robots.defaults`: its off-chain joints
    locked, and a home configuration chosen from its kinematics unless ``q_home`` is given.

    Args:
        name_or_path: ``panda``, ``ra605`` or the path of a ``.urdf`` file.
        ee_frame: End-effector link of a URDF robot (required for a path).
        lock: Joints of a URDF robot to lock, with their positions.
        tau_max: Torque limits of a URDF robot [N m], one or one per joint (default: the URDF's efforts).
        keep: Joints off the chain to the end-effector to keep moving.
        package_dirs: ``package://`` names resolved to local folders.
        inertials: A TOML file of link mass properties (:mod:`ilckit.robots.inertials`).
        q_home: Home configuration [rad], one per joint, inside the joint limits.
        dynamics: False for kinematics only: no mass properties needed, no home search
            (``ilckit update``'s checks).

    Raises:
        RobotError: Unknown name, missing file, missing end-effector frame (the message lists
            the candidates), or a URDF ilckit cannot simulate.
    """
    if name_or_path in BUILTIN:
        given = {"tau_max": tau_max, "keep": keep, "package_dirs": package_dirs, "inertials": inertials}
        given.update(q_home=q_home, lock=lock, ee_frame=ee_frame)
        extra = [k for k, v in given.items() if v is not None and not (isinstance(v, (list, tuple, dict)) and not v)]
        if extra:
            raise RobotError(f"{', '.join(extra)} apply to a URDF robot; the built-in {name_or_path} has its own")
        return BUILTIN[name_or_path].build()
    path = Path(name_or_path)
    if path.suffix.lower() != ".urdf" and not path.exists():
        names = ", ".join(BUILTIN)
        raise RobotError(f"robot '{name_or_path}' is unknown. Built-in robots: {names}; or give a .urdf path")
    if not path.is_file():
        raise RobotError(f"robot '{name_or_path}': URDF file does not exist; check the path")
    if ee_frame is None:
        from ilckit.robots.base import candidate_frames
        from ilckit.robots.urdf import UrdfTree

        tips = candidate_frames(UrdfTree.from_file(path, package_dirs=package_dirs))
        raise RobotError(
            f"robot '{name_or_path}': a URDF robot needs its end-effector frame (--ee-frame LINK); "
            f"candidates (chain tips): {', '.join(tips) or 'none'}"
        )
    from ilckit.robots.defaults import check_mass_matrix, with_home
    from ilckit.robots.inertials import load_inertials

    robot = build_robot(
        path, ee_frame=ee_frame, lock=lock, tau_max=tau_max, keep=keep, package_dirs=package_dirs,
        inertials=None if inertials is None else load_inertials(inertials), dynamics=dynamics,
    )  # fmt: skip
    named = {
        m.source[len("package://") :].split("/")[0] for m in robot.tree.meshes if m.source.startswith("package://")
    }
    unused = sorted(set(package_dirs or {}) - named)
    if unused:
        note = f"--package-dir {', '.join(unused)}: no mesh of the URDF names that package"
        robot = dataclasses.replace(robot, assumptions=(*robot.assumptions, note))
    if q_home is not None:
        try:
            home = np.array(q_home, dtype=float)
        except (TypeError, ValueError):
            raise RobotError(f"--q-home {q_home!r}: give {robot.dof} numbers [rad]") from None
        if home.ndim != 1 or home.shape != (robot.dof,) or not np.all(np.isfinite(home)):
            raise RobotError(
                f"--q-home has {home.size} value(s){'' if np.all(np.isfinite(home)) else ' not all finite'}; give "
                f"{robot.dof} finite numbers [rad] in the order {', '.join(robot.joint_names)}"
            )
        outside = [n for n, v, lo, hi in zip(robot.joint_names, home, robot.q_min, robot.q_max, strict=True)
                   if not lo <= v <= hi]  # fmt: skip
        if outside:
            raise RobotError(f"--q-home: {', '.join(outside)} outside the joint limits; give a home inside them")
        home.setflags(write=False)
        robot = dataclasses.replace(robot, q_home=home)
    if dynamics:  # one model for the home search and the mass-matrix check (the home does not change it)
        from ilckit.model import NominalModel

        model = NominalModel(robot)
        robot = robot if q_home is not None else with_home(robot, model)
        check_mass_matrix(robot, model)
    return robot


__all__ = ["BUILTIN", "Robot", "RobotEntry", "build_robot", "get_robot", "panda", "panda7", "ra605"]
