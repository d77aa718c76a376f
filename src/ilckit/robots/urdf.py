"""A small URDF kinematic tree: parse, lock joints, write back.

ilckit builds both the controller's model (Pinocchio) and the simulated plant
(MuJoCo) from one :class:`UrdfTree`, so the two agree exactly when the plant has
no mismatch. Locking a joint turns it into a fixed joint whose origin absorbs
the rotation (or translation) at the locked value; the result is a plain URDF
that any tool loads the same way. Each element is read, and its numbers checked, by
:mod:`ilckit.robots.urdf_elements`.
"""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ilckit.errors import RobotError
from ilckit.robots.meshes import MeshRef, PackageResolver
from ilckit.robots.urdf_elements import parse_joint, parse_link
from ilckit.robots.urdf_parts import (
    MOVING_TYPES,
    Joint,
    Link,
    axis_angle_matrix,
    matrix_to_rpy,
)

#: The deepest chain ilckit builds (MuJoCo's MJCF nests one body per link; arms have tens).
MAX_DEPTH = 256


@dataclasses.dataclass
class UrdfTree:
    """A robot's links and joints, ordered from the root outwards.

    Attributes:
        name: Robot name.
        links: Links by name.
        joints: Joints in depth-first order from the root.
        root: Name of the root link.
        meshes: Every mesh the URDF names, loaded or skipped with the reason.
    """

    name: str
    links: dict[str, Link]
    joints: list[Joint]
    root: str
    meshes: list[MeshRef] = dataclasses.field(default_factory=list)

    @classmethod
    def from_file(cls, path: str | Path, package_dirs: dict[str, Path] | None = None) -> UrdfTree:
        """Parse a URDF file.

        Args:
            path: The URDF file.
            package_dirs: Map from a ``package://NAME`` prefix to a local folder, searched
                before ``ROS_PACKAGE_PATH`` and the URDF's folder tree
                (:mod:`ilckit.robots.meshes`). Meshes that cannot be found or loaded are
                left out and listed in :attr:`meshes`.

        Raises:
            RobotError: The file is missing or is not a URDF.
        """
        path = Path(path)
        if path.is_dir():
            raise RobotError(f"urdf: '{path}' is a folder; give the path of a .urdf file in it")
        if not path.is_file():
            raise RobotError(f"urdf: file '{path}' does not exist; give the path of a .urdf file")
        try:
            root = ET.parse(path).getroot()
        except ET.ParseError as exc:
            raise RobotError(f"urdf: '{path}' is not valid XML ({exc}); check the file") from exc
        try:
            return cls.from_element(root, PackageResolver(path.parent, package_dirs))
        except (ValueError, AttributeError, ZeroDivisionError) as exc:
            if isinstance(exc, RobotError):
                raise
            raise RobotError(f"urdf: '{path}' has a malformed element ({exc}); check the file") from exc

    @classmethod
    def from_element(cls, robot: ET.Element, resolver: PackageResolver) -> UrdfTree:
        """Build the tree from a parsed ``<robot>`` element.

        Raises:
            RobotError: Not a ``<robot>``, no links, a joint to an unknown link, a link that two
                joints move (a kinematic loop), or more than one root.
        """
        if robot.tag != "robot":
            raise RobotError(f"urdf: root element is <{robot.tag}>, expected <robot>; is this a URDF file?")
        meshes: list[MeshRef] = []
        link_elements, joint_elements = robot.findall("link"), robot.findall("joint")
        for tag, elements in (("link", link_elements), ("joint", joint_elements)):
            names = [el.get("name", "") for el in elements]
            if "" in names:
                raise RobotError(f"urdf: a <{tag}> has no name; give every {tag} a unique name")
            repeated = sorted({n for n in names if names.count(n) > 1})
            if repeated:
                raise RobotError(f"urdf: {tag} name(s) {', '.join(repeated)} appear more than once; make them unique")
        links = {el.get("name", ""): parse_link(el, resolver, meshes) for el in link_elements}
        if not links:
            raise RobotError("urdf: the file has no <link>; a robot needs links and joints")
        joints = [parse_joint(el) for el in joint_elements]
        parent_of: dict[str, str] = {}
        by_parent: dict[str, list[Joint]] = {}
        for joint in joints:
            if joint.parent not in links or joint.child not in links:
                raise RobotError(f"urdf: joint '{joint.name}' connects unknown links '{joint.parent}', '{joint.child}'")
            if joint.child in parent_of:
                raise RobotError(
                    f"urdf: link '{joint.child}' is the child of both '{parent_of[joint.child]}' and '{joint.name}': "
                    "a kinematic loop (closed chain); ilckit simulates open chains, each link with one parent joint"
                )
            parent_of[joint.child] = joint.name
            by_parent.setdefault(joint.parent, []).append(joint)
        roots = [name for name in links if name not in parent_of]
        if not roots:
            raise RobotError("urdf: every link is some joint's child: a kinematic loop; ilckit simulates open chains")
        if len(roots) != 1:
            raise RobotError(
                f"urdf: {len(roots)} links have no parent joint ({', '.join(roots)}); the joints must connect "
                "every link to one root"
            )
        ordered = _depth_first(roots[0], by_parent)
        if len(ordered) != len(joints):  # a cycle detached from the root
            raise RobotError("urdf: some joints form a loop not connected to the root; ilckit simulates open chains")
        return cls(name=robot.get("name", "robot"), links=links, joints=ordered, root=roots[0], meshes=meshes)

    def bodies(self) -> dict[str, list[str]]:
        """Each rigid body's links, by its head link.

        The head is the root or a moving joint's child; the links fixed to it follow, depth
        first, as Pinocchio and ilckit's MuJoCo plant merge them into one body.
        """
        fixed: dict[str, list[str]] = {}
        for joint in self.joints:
            if joint.type == "fixed":
                fixed.setdefault(joint.parent, []).append(joint.child)
        out = {}
        for head in [self.root] + [j.child for j in self.joints if j.type != "fixed"]:
            links, stack = [], [head]
            while stack:
                link = stack.pop()
                links.append(link)
                stack.extend(reversed(fixed.get(link, [])))
            out[head] = links
        return out

    def chain(self, link: str) -> list[Joint]:
        """The joints from the root to ``link``, in order (fixed ones included)."""
        by_child = {j.child: j for j in self.joints}
        out = []
        while link in by_child:
            out.append(by_child[link])
            link = by_child[link].parent
        return out[::-1]

    @property
    def moving_joints(self) -> list[Joint]:
        """The joints that have a degree of freedom, in tree order."""
        return [j for j in self.joints if j.type in MOVING_TYPES]

    def joint(self, name: str) -> Joint:
        """The joint called ``name``.

        Raises:
            RobotError: No joint has that name; the message lists the joints.
        """
        for joint in self.joints:
            if joint.name == name:
                return joint
        names = ", ".join(j.name for j in self.moving_joints)
        raise RobotError(f"joint '{name}' does not exist in the model. Available joints: {names}")

    def locked(self, positions: dict[str, float]) -> UrdfTree:
        """A copy with the named joints fixed at the given positions.

        The locked joint's motion at ``positions[name]`` is folded into its origin, so
        the child link sits where it would with the joint at that value.

        Args:
            positions: Joint name to locked position [rad] or [m].

        Raises:
            RobotError: A name is not a moving joint of this tree.
        """
        joints = []
        for name in positions:
            if self.joint(name).type not in MOVING_TYPES:
                raise RobotError(f"lock: joint '{name}' is already fixed; lock only moving joints")
        for joint in self.joints:
            if joint.name in positions:
                value = float(positions[joint.name])
                motion = np.eye(4)
                if joint.type == "prismatic":
                    motion[:3, 3] = joint.axis * value
                else:
                    motion[:3, :3] = axis_angle_matrix(joint.axis, value)
                joint = dataclasses.replace(joint, type="fixed", origin=joint.origin @ motion)
            joints.append(joint)
        return dataclasses.replace(self, joints=joints)

    def to_urdf(self) -> str:
        """The tree as URDF text (geometry omitted; Pinocchio needs none)."""
        robot = ET.Element("robot", name=self.name)
        for link in self.links.values():
            el = ET.SubElement(robot, "link", name=link.name)
            if link.inertial is not None:
                ine = ET.SubElement(el, "inertial")
                ET.SubElement(ine, "origin", xyz=_fmt(link.inertial.com), rpy="0 0 0")
                ET.SubElement(ine, "mass", value=_num(link.inertial.mass))
                i = link.inertial.inertia
                ET.SubElement(
                    ine, "inertia",
                    ixx=_num(i[0, 0]), ixy=_num(i[0, 1]), ixz=_num(i[0, 2]),
                    iyy=_num(i[1, 1]), iyz=_num(i[1, 2]), izz=_num(i[2, 2]),
                )  # fmt: skip
        for joint in self.joints:
            # a continuous joint is written as an unbounded revolute one: Pinocchio then gives it one
            # angle (nq = 1, not cos and sin), so q has one entry per DOF like MuJoCo's hinge
            kind = "revolute" if joint.type == "continuous" else joint.type
            el = ET.SubElement(robot, "joint", name=joint.name, type=kind)
            ET.SubElement(el, "origin", xyz=_fmt(joint.origin[:3, 3]), rpy=_fmt(matrix_to_rpy(joint.origin[:3, :3])))
            ET.SubElement(el, "parent", link=joint.parent)
            ET.SubElement(el, "child", link=joint.child)
            if joint.type in MOVING_TYPES:
                ET.SubElement(el, "axis", xyz=_fmt(joint.axis))
                # urdfdom requires effort and velocity on a limit; none (inf, or <= 0) is written as 1e300:
                # Pinocchio keeps them as its limit fields only, the dynamics never read them (ilckit's are the Robot's)
                attrs = {
                    key: _num(value) if math.isfinite(value) and value > 0 else "1e300"
                    for key, value in (("effort", joint.effort), ("velocity", joint.velocity))
                }
                attrs.update(
                    {k: _num(v) if math.isfinite(v) else f"{sign}1e300"
                     for k, v, sign in (("lower", joint.lower, "-"), ("upper", joint.upper, ""))}
                )  # fmt: skip
                ET.SubElement(el, "limit", attrs)
        return ET.tostring(robot, encoding="unicode")


def _depth_first(root: str, by_parent: dict[str, list[Joint]]) -> list[Joint]:
    """The joints in depth-first order from ``root`` (iterative: no recursion limit).

    Raises:
        RobotError: A chain is deeper than :data:`MAX_DEPTH` links.
    """
    ordered: list[Joint] = []
    stack = [(joint, 1) for joint in reversed(by_parent.get(root, []))]
    while stack:
        joint, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise RobotError(f"urdf: a chain is more than {MAX_DEPTH} links deep (at '{joint.child}'); is this an arm?")
        ordered.append(joint)
        stack.extend((child, depth + 1) for child in reversed(by_parent.get(joint.child, [])))
    return ordered


def _num(value: float) -> str:
    return repr(float(value))


def _fmt(values: np.ndarray) -> str:
    return " ".join(_num(v) for v in values)
