"""Compile a robot, its mismatch and its scene into MuJoCo's MJCF.

The body tree mirrors the URDF tree link by link (fixed joints become bodies
without joints), so MuJoCo and Pinocchio describe the same mechanism. Every link
gets a site at its origin, named like the link, for Jacobians and poses. Joints
are unlimited (the runner reports limit violations instead of the physics
stopping them) and torque-driven by one motor each.
"""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET

import numpy as np

from ilckit.geometry import matrix_to_quat
from ilckit.robots.base import Robot
from ilckit.robots.urdf import Joint, Link
from ilckit.sim.mismatch import Mismatch
from ilckit.sim.scene import ROBOT, TOOL, WORLD, Scene, Shape

#: The inertia [kg m^2] added about each axis of a link whose inertia is not positive definite (a point mass).
INERTIA_FLOOR = 1e-12


def _fmt(values: object) -> str:
    return " ".join(f"{float(v):.17g}" for v in np.ravel(values))


def _quat_wxyz(rotation: np.ndarray) -> np.ndarray:
    x, y, z, w = matrix_to_quat(rotation)
    return np.array([w, x, y, z])


def build_mjcf(robot: Robot, mismatch: Mismatch, scene: Scene, timestep: float, *, geometry: bool = True) -> str:
    """MJCF text of the plant.

    Args:
        robot: The robot description (locked joints already fixed).
        mismatch: How the plant differs from the nominal model.
        scene: Objects around the robot.
        timestep: Physics time step [s].
        geometry: Include the robot's collision shapes (meshes and primitives).
    """
    root = ET.Element("mujoco", model=robot.name)
    ET.SubElement(root, "compiler", angle="radian", inertiafromgeom="false", eulerseq="xyz", balanceinertia="false")
    option = ET.SubElement(root, "option", timestep=repr(timestep), integrator="implicitfast", gravity="0 0 -9.81")
    if not scene.native_ccd:
        ET.SubElement(option, "flag", nativeccd="disable")
    asset = ET.SubElement(root, "asset")
    world = ET.SubElement(root, "worldbody")
    if scene.floor:
        ET.SubElement(
            world, "geom", name="floor", type="plane", size="2 2 0.1", contype=str(WORLD), conaffinity=str(ROBOT | TOOL)
        )

    armature = mismatch.per_joint("armature", robot.armature)
    viscous = mismatch.per_joint("viscous", robot.viscous)
    coulomb = mismatch.per_joint("coulomb", robot.coulomb)
    joint_index = {name: i for i, name in enumerate(robot.joint_names)}
    by_parent: dict[str, list[Joint]] = {}
    for joint in robot.tree.joints:
        by_parent.setdefault(joint.parent, []).append(joint)
    meshes: dict[str, str] = {}

    def add_link(parent_el: ET.Element, link: Link, joint: Joint | None) -> None:
        attrs = {"name": link.name}
        if joint is not None:
            attrs["pos"] = _fmt(joint.origin[:3, 3])
            attrs["quat"] = _fmt(_quat_wxyz(joint.origin[:3, :3]))
        # a URDF root link named "world" (the usual way to fix an arm to the ground) is MuJoCo's own world
        # body, whose name is reserved: its children attach to the worldbody directly
        world_root = joint is None and link.name == "world"
        body = parent_el if world_root else ET.SubElement(parent_el, "body", attrs)
        if joint is not None and joint.type != "fixed":
            i = joint_index[joint.name]
            ET.SubElement(
                body, "joint", name=joint.name, type="slide" if joint.type == "prismatic" else "hinge",
                axis=_fmt(joint.axis), armature=repr(float(armature[i])), damping=repr(float(viscous[i])),
                frictionloss=repr(float(coulomb[i])), limited="false",
            )  # fmt: skip
        if link.inertial is not None and link.inertial.mass > 0:
            mass = link.inertial.mass * mismatch.scale_for("mass_scale", link.name)
            inertia = link.inertial.inertia * mismatch.scale_for("inertia_scale", link.name)
            if np.linalg.eigvalsh(inertia).min() <= 0:
                # a frame link (tool0, *_frame_link) often carries a point mass with zero inertia, which MuJoCo
                # refuses: the smallest inertia it takes, 1e-12 kg m^2 about each axis (the model keeps 0)
                inertia = inertia + INERTIA_FLOOR * np.eye(3)
            full = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]]
            ET.SubElement(body, "inertial", pos=_fmt(link.inertial.com), mass=repr(mass), fullinertia=_fmt(full))
        ET.SubElement(body, "site", name=link.name, size="0.005", rgba="1 0 0 0.5")
        if geometry:
            for k, geo in enumerate(link.collisions):
                g = {"name": f"{link.name}_col{k}", "contype": str(ROBOT), "conaffinity": str(WORLD), "group": "1"}
                g["pos"], g["quat"] = _fmt(geo.origin[:3, 3]), _fmt(_quat_wxyz(geo.origin[:3, :3]))
                if geo.kind == "mesh":
                    mesh_name = meshes.setdefault(geo.filename, f"mesh{len(meshes)}")
                    g.update(type="mesh", mesh=mesh_name)
                elif geo.kind == "box":
                    g.update(type="box", size=_fmt(np.asarray(geo.size) / 2))
                elif geo.kind == "cylinder":
                    g.update(type="cylinder", size=_fmt([geo.size[0], geo.size[1] / 2]))
                else:
                    g.update(type="sphere", size=_fmt(geo.size))
                ET.SubElement(body, "geom", g)
        if link.name == robot.ee_frame:
            _add_tool(body, scene, mismatch)
        for child_joint in by_parent.get(link.name, []):
            add_link(body, robot.tree.links[child_joint.child], child_joint)

    add_link(world, robot.tree.links[robot.tree.root], None)
    for filename, mesh_name in meshes.items():
        ET.SubElement(asset, "mesh", name=mesh_name, file=filename)
    for shape in scene.shapes:
        if not shape.on_tool:
            ET.SubElement(world, "geom", _shape_attrs(shape, WORLD, ROBOT | TOOL, scene))
    for xml in scene.extra_xml:
        world.append(ET.fromstring(xml))

    actuators = ET.SubElement(root, "actuator")
    for name, limit in zip(robot.joint_names, robot.tau_max, strict=True):
        attrs = {"name": name, "joint": name, "gear": "1"}
        if math.isfinite(limit):
            attrs.update(ctrllimited="true", ctrlrange=_fmt([-limit, limit]))
        ET.SubElement(actuators, "motor", attrs)
    return ET.tostring(root, encoding="unicode")


def _shape_attrs(shape: Shape, contype: int, conaffinity: int, scene: Scene) -> dict[str, str]:
    return {
        "name": shape.name,
        "type": shape.kind,
        "size": _fmt(shape.size),
        "pos": _fmt(shape.pos),
        "euler": _fmt(shape.euler),
        "friction": _fmt(shape.friction),
        "rgba": _fmt(shape.rgba),
        "contype": str(contype),
        "conaffinity": str(conaffinity),
        "solref": _fmt(scene.contact_solref),
        "condim": "3",
    }


def _add_tool(body: ET.Element, scene: Scene, mismatch: Mismatch) -> None:
    """Tool shapes and the mismatch payload, as child bodies of the end-effector."""
    for shape in scene.shapes:
        if not shape.on_tool:
            continue
        tool = ET.SubElement(body, "body", name=f"tool_{shape.name}", pos=_fmt(shape.pos), euler=_fmt(shape.euler))
        if shape.mass > 0:
            r = max(shape.size)
            ET.SubElement(
                tool, "inertial", pos="0 0 0", mass=repr(shape.mass), diaginertia=_fmt([0.4 * shape.mass * r * r] * 3)
            )
        # the tool body carries the pose, so the geom sits at its origin
        attrs = _shape_attrs(dataclasses.replace(shape, pos=(0.0, 0.0, 0.0), euler=(0.0, 0.0, 0.0)), TOOL, WORLD, scene)
        ET.SubElement(tool, "geom", attrs)
    if mismatch.payload_mass > 0:
        payload = ET.SubElement(body, "body", name="payload", pos=_fmt(mismatch.payload_com))
        inertia = 0.4 * mismatch.payload_mass * 0.02**2  # a 2 cm solid sphere
        ET.SubElement(
            payload, "inertial", pos="0 0 0", mass=repr(mismatch.payload_mass), diaginertia=_fmt([inertia] * 3)
        )
