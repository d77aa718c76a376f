"""Compile a robot, its mismatch and its scene into MuJoCo's MJCF.

The body tree is the URDF tree with every link fixed to a moving joint's link merged
into that one body, as Pinocchio merges them (masses add, inertias move to the common
centre of mass), so MuJoCo and Pinocchio describe the same mechanism with the same
bodies. Every link keeps a site at its origin, named like the link, for Jacobians and
poses; tools attach at the end-effector link's frame. Joints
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
from ilckit.robots.urdf_parts import Joint, Link
from ilckit.sim.mismatch import Mismatch
from ilckit.sim.scene import ROBOT, TOOL, WORLD, Scene, Shape

#: The inertia [kg m^2] added about each axis of a link whose inertia is not positive definite (a point mass).
INERTIA_FLOOR = 1e-12


def _fmt(values: object) -> str:
    return " ".join(f"{float(v):.17g}" for v in np.ravel(values))


def _quat_wxyz(rotation: np.ndarray) -> np.ndarray:
    x, y, z, w = matrix_to_quat(rotation)
    return np.array([w, x, y, z])


def build_mjcf(
    robot: Robot, mismatch: Mismatch, scene: Scene, timestep: float, *, geometry: bool = True, visuals: bool = False
) -> str:
    """MJCF text of the plant.

    Args:
        robot: The robot description (locked joints already fixed).
        mismatch: How the plant differs from the nominal model.
        scene: Objects around the robot.
        timestep: Physics time step [s].
        geometry: Include the robot's collision shapes (meshes and primitives).
        visuals: Include its loadable visual shapes (group 2, no contact, no mass), for rendering.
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
    meshes: dict[str, str] = {}

    fixed_children: dict[str, list[Joint]] = {}
    moving_children: dict[str, list[Joint]] = {}
    for joint in robot.tree.joints:
        (fixed_children if joint.type == "fixed" else moving_children).setdefault(joint.parent, []).append(joint)

    def merged(link: str, frame: np.ndarray) -> list[tuple[str, np.ndarray]]:
        """``link`` and every link fixed to it, with each one's frame in ``link``'s (as Pinocchio merges them)."""
        out = [(link, frame)]
        for joint in fixed_children.get(link, []):
            out += merged(joint.child, frame @ joint.origin)
        return out

    def add_body(parent_el: ET.Element, link: Link, joint: Joint | None) -> None:
        attrs = {"name": link.name if link.name != "world" else "world_link"}  # MuJoCo reserves the body name
        if joint is not None:
            attrs["pos"] = _fmt(joint.origin[:3, 3])
            attrs["quat"] = _fmt(_quat_wxyz(joint.origin[:3, :3]))
        # a URDF root link named "world" (the usual way to fix an arm to the ground) is MuJoCo's own world
        # body, whose name is reserved: its children attach to the worldbody directly
        world_root = joint is None and link.name == "world"
        body = parent_el if world_root else ET.SubElement(parent_el, "body", attrs)
        if joint is not None:
            i = joint_index[joint.name]
            ET.SubElement(
                body, "joint", name=joint.name, type="slide" if joint.type == "prismatic" else "hinge",
                axis=_fmt(joint.axis), armature=repr(float(armature[i])), damping=repr(float(viscous[i])),
                frictionloss=repr(float(coulomb[i])), limited="false",
            )  # fmt: skip
        parts = merged(link.name, np.eye(4))
        inertial = _combined(robot, mismatch, parts) if joint is not None or not world_root else None
        if inertial is not None:
            ET.SubElement(body, "inertial", inertial)
        for name, frame in parts:
            part = robot.tree.links[name]
            ET.SubElement(body, "site", name=name, size="0.005", rgba="1 0 0 0.5", **_pose(frame))
            if geometry:
                _add_shapes(body, part, frame, meshes)
            if visuals:
                _add_shapes(body, part, frame, meshes, visual=True)
            if name == robot.ee_frame:
                _add_tool(body, scene, mismatch, frame)
            for child_joint in moving_children.get(name, []):
                moved = dataclasses.replace(child_joint, origin=frame @ child_joint.origin)
                add_body(body, robot.tree.links[child_joint.child], moved)

    add_body(world, robot.tree.links[robot.tree.root], None)
    for key, mesh_name in meshes.items():
        filename, _, scale = key.partition("|")
        ET.SubElement(asset, "mesh", name=mesh_name, file=filename, **({"scale": scale} if scale else {}))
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


def _pose(frame: np.ndarray) -> dict[str, str]:
    return {"pos": _fmt(frame[:3, 3]), "quat": _fmt(_quat_wxyz(frame[:3, :3]))}


def _combined(robot: Robot, mismatch: Mismatch, parts: list[tuple[str, np.ndarray]]) -> dict[str, str] | None:
    """One body's inertial from the links merged into it (the mismatch scaled per link), or None if massless.

    Masses add; the centre of mass is their weighted mean; each link's inertia is rotated
    into the body frame and moved to the common centre of mass (parallel axes).
    """
    items = []
    for name, frame in parts:
        inertial = robot.tree.links[name].inertial
        if inertial is None or inertial.mass <= 0:
            continue
        mass = inertial.mass * mismatch.scale_for("mass_scale", name)
        rot = frame[:3, :3]
        inertia = rot @ (inertial.inertia * mismatch.scale_for("inertia_scale", name)) @ rot.T
        items.append((mass, frame[:3, :3] @ inertial.com + frame[:3, 3], inertia))
    if not items:
        return None
    mass = sum(m for m, _, _ in items)
    com = sum(m * c for m, c, _ in items) / mass
    inertia = sum(i + m * (np.dot(c - com, c - com) * np.eye(3) - np.outer(c - com, c - com)) for m, c, i in items)
    if np.linalg.eigvalsh(inertia).min() <= 0:
        # a frame link (tool0, *_frame_link) often carries a point mass with zero inertia, which MuJoCo
        # refuses: the smallest inertia it takes, 1e-12 kg m^2 about each axis (the model keeps 0)
        inertia = inertia + INERTIA_FLOOR * np.eye(3)
    full = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]]
    return {"pos": _fmt(com), "mass": repr(float(mass)), "fullinertia": _fmt(full)}


def _add_shapes(body: ET.Element, link: Link, frame: np.ndarray, meshes: dict[str, str], visual: bool = False) -> None:
    """A link's collision shapes (robot contact group), or its visual ones (group 2, no contact), in ``body``."""
    for k, geo in enumerate(link.visuals if visual else link.collisions):
        if visual:
            g = {"name": f"{link.name}_vis{k}", "contype": "0", "conaffinity": "0", "group": "2", "mass": "0"}
        else:
            g = {"name": f"{link.name}_col{k}", "contype": str(ROBOT), "conaffinity": str(WORLD), "group": "1"}
        g.update(_pose(frame @ geo.origin))
        if geo.kind == "mesh":
            mesh_name = meshes.setdefault(geo.filename, f"mesh{len(meshes)}")
            g.update(type="mesh", mesh=mesh_name)
            if not np.allclose(geo.size, 1.0):
                g["mesh"] = meshes.setdefault(f"{geo.filename}|{_fmt(geo.size)}", f"mesh{len(meshes)}")
        elif geo.kind == "box":
            g.update(type="box", size=_fmt(np.asarray(geo.size) / 2))
        elif geo.kind == "cylinder":
            g.update(type="cylinder", size=_fmt([geo.size[0], geo.size[1] / 2]))
        else:
            g.update(type="sphere", size=_fmt(geo.size))
        ET.SubElement(body, "geom", g)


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


def _add_tool(body: ET.Element, scene: Scene, mismatch: Mismatch, frame: np.ndarray) -> None:
    """Tool shapes and the mismatch payload, as child bodies of the end-effector (at ``frame`` in ``body``)."""
    for shape in scene.shapes:
        if not shape.on_tool:
            continue
        mount = ET.SubElement(body, "frame", **_pose(frame))
        tool = ET.SubElement(mount, "body", name=f"tool_{shape.name}", pos=_fmt(shape.pos), euler=_fmt(shape.euler))
        if shape.mass > 0:
            r = max(shape.size)
            ET.SubElement(
                tool, "inertial", pos="0 0 0", mass=repr(shape.mass), diaginertia=_fmt([0.4 * shape.mass * r * r] * 3)
            )
        # the tool body carries the pose, so the geom sits at its origin
        attrs = _shape_attrs(dataclasses.replace(shape, pos=(0.0, 0.0, 0.0), euler=(0.0, 0.0, 0.0)), TOOL, WORLD, scene)
        ET.SubElement(tool, "geom", attrs)
    if mismatch.payload_mass > 0:
        payload_pos = frame[:3, :3] @ np.asarray(mismatch.payload_com, dtype=float) + frame[:3, 3]
        quat = _fmt(_quat_wxyz(frame[:3, :3]))
        payload = ET.SubElement(body, "body", name="payload", pos=_fmt(payload_pos), quat=quat)
        inertia = 0.4 * mismatch.payload_mass * 0.02**2  # a 2 cm solid sphere
        ET.SubElement(
            payload, "inertial", pos="0 0 0", mass=repr(mismatch.payload_mass), diaginertia=_fmt([inertia] * 3)
        )
