"""One URDF element read into :mod:`ilckit.robots.urdf`'s types, every number checked.

A ``<link>`` gives its mass properties (finite, within 1e6 kg and kg m^2) and its
collision and visual shapes (positive sizes; meshes resolved by
:class:`~ilckit.robots.meshes.PackageResolver`); a ``<joint>`` its type, origin, unit
axis, limits (lower <= upper) and ``<mimic>``. Each refusal is one line naming the
element and the fix.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np

from ilckit.errors import RobotError
from ilckit.robots.meshes import MeshRef, PackageResolver
from ilckit.robots.urdf_parts import MOVING_TYPES, Geometry, Inertial, Joint, Link, rpy_to_matrix


def _transform(xyz: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = rotation
    out[:3, 3] = xyz
    return out


def _floats(text: str | None, default: str) -> np.ndarray:
    return np.array([float(v) for v in (text or default).split()])


def _vector3(text: str | None, default: str, what: str) -> np.ndarray:
    """Three finite numbers (an xyz, rpy or axis attribute), or a RobotError naming ``what``."""
    values = _floats(text, default)
    if values.shape != (3,) or not np.all(np.isfinite(values)):
        raise RobotError(f"urdf: {what} is '{text}'; give three finite numbers")
    return values


def _origin(element: ET.Element | None, what: str = "an <origin>") -> np.ndarray:
    if element is None:
        return np.eye(4)
    xyz = _vector3(element.get("xyz"), "0 0 0", f"{what} xyz")
    rpy = _vector3(element.get("rpy"), "0 0 0", f"{what} rpy")
    return _transform(xyz, rpy_to_matrix(rpy))


def parse_link(el: ET.Element, resolver: PackageResolver, meshes: list[MeshRef]) -> Link:
    """A ``<link>``: its mass properties in the link frame and its shapes; every mesh it names goes to ``meshes``.

    Raises:
        RobotError: A non-finite or implausible number, or a shape of zero or negative size.
    """
    name = el.get("name", "")
    inertial = None
    ine = el.find("inertial")
    if ine is not None:
        mass_el = ine.find("mass")
        mass = float(mass_el.get("value", "0")) if mass_el is not None else 0.0
        frame = _origin(ine.find("origin"), f"link '{name}' <inertial> origin")
        ie = ine.find("inertia")
        get = (lambda k: float(ie.get(k, "0"))) if ie is not None else (lambda k: 0.0)
        local = np.array(
            [
                [get("ixx"), get("ixy"), get("ixz")],
                [get("ixy"), get("iyy"), get("iyz")],
                [get("ixz"), get("iyz"), get("izz")],
            ]
        )
        if not (math.isfinite(mass) and np.all(np.isfinite(local)) and np.all(np.isfinite(frame))):
            raise RobotError(f"urdf: link '{name}' has a non-finite mass, inertia or origin; give numbers")
        if abs(mass) > 1e6 or np.abs(local).max() > 1e6:  # a typo or a placeholder, not a robot link
            raise RobotError(
                f"urdf: link '{name}' has mass {mass:g} kg and inertia up to {np.abs(local).max():g} kg m^2: beyond "
                "1e6 of either, fix its <inertial> (units kg and kg m^2)"
            )
        rot = frame[:3, :3]
        inertial = Inertial(mass=mass, com=frame[:3, 3].copy(), inertia=rot @ local @ rot.T)
    return Link(
        name=name,
        inertial=inertial,
        collisions=_shapes(el, "collision", resolver, meshes),
        visuals=_shapes(el, "visual", resolver, meshes),
    )


def _check_size(size: np.ndarray, count: int, what: str, text: object) -> None:
    if size.shape != (count,) or not np.all(np.isfinite(size)) or np.any(size <= 0):
        raise RobotError(f"urdf: {what} is '{text}'; give {count} positive number(s) [m]")


def _shapes(el: ET.Element, role: str, resolver: PackageResolver, meshes: list[MeshRef]) -> list[Geometry]:
    """The ``<collision>`` or ``<visual>`` shapes of a link that MuJoCo can load; every mesh goes to ``meshes``."""
    shapes = []
    for item in el.findall(role):
        geo = item.find("geometry")
        if geo is None or len(geo) == 0:
            continue
        shape = geo[0]
        where = f"link '{el.get('name', '')}' <{role}>"
        origin = _origin(item.find("origin"), f"{where} origin")
        if shape.tag == "box":
            size = _floats(shape.get("size"), "0 0 0")
            _check_size(size, 3, f"{where} box size", shape.get("size"))
            shapes.append(Geometry("box", size, origin))
        elif shape.tag == "cylinder":
            size = np.array([float(shape.get("radius", "0")), float(shape.get("length", "0"))])
            _check_size(size, 2, f"{where} cylinder radius and length", f"{size[0]:g}, {size[1]:g}")
            shapes.append(Geometry("cylinder", size, origin))
        elif shape.tag == "sphere":
            size = np.array([float(shape.get("radius", "0"))])
            _check_size(size, 1, f"{where} sphere radius", shape.get("radius"))
            shapes.append(Geometry("sphere", size, origin))
        elif shape.tag == "mesh":
            ref = resolver.resolve(el.get("name", ""), role, shape.get("filename", ""))
            scale = _floats(shape.get("scale"), "1 1 1")
            if scale.shape != (3,) or not np.all(np.isfinite(scale)) or np.any(scale == 0):
                raise RobotError(f"urdf: {where} mesh scale is '{shape.get('scale')}'; give three non-zero numbers")
            meshes.append(ref)
            if ref.path:
                shapes.append(Geometry("mesh", scale, origin, ref.path))
    return shapes


def parse_joint(el: ET.Element) -> Joint:
    """A ``<joint>`` with its unit axis and limits (continuous joints: unlimited).

    Raises:
        RobotError: No or an unknown type, no parent or child, a bad axis, origin, limit or mimic.
    """
    name = el.get("name", "")
    kind = el.get("type")
    if kind is None:
        raise RobotError(f'urdf: joint \'{name}\' has no type; give type="revolute", "prismatic", ... or "fixed"')
    if kind not in (*MOVING_TYPES, "fixed"):
        raise RobotError(
            f"urdf: joint '{name}' has type '{kind}'; ilckit supports revolute, continuous, prismatic, fixed"
        )
    parent, child = el.find("parent"), el.find("child")
    if parent is None or child is None:
        raise RobotError(f"urdf: joint '{name}' lacks <parent> or <child>")
    axis_el = el.find("axis")
    axis = _vector3(axis_el.get("xyz") if axis_el is not None else None, "1 0 0", f"joint '{name}' axis")
    limit = el.find("limit")
    lim = (lambda k, d: float(limit.get(k, d))) if limit is not None else (lambda k, d: float(d))
    lower, upper = (lim("lower", "-inf"), lim("upper", "inf")) if kind != "continuous" else (-math.inf, math.inf)
    velocity, effort = lim("velocity", "inf"), lim("effort", "inf")
    if kind != "fixed":
        if math.isnan(lower) or math.isnan(upper) or lower > upper:
            raise RobotError(
                f"urdf: joint '{name}' has the limits lower={lower:g}, upper={upper:g}; give lower <= upper (numbers)"
            )
        if math.isnan(velocity) or math.isnan(effort):
            raise RobotError(f"urdf: joint '{name}' has a velocity or effort limit that is not a number")
    norm = float(np.linalg.norm(axis))
    if not norm > 0:
        if kind != "fixed":  # a fixed joint's axis means nothing (URDFs write "0 0 0" there)
            raise RobotError(f"urdf: joint '{name}' ({kind}) has the zero axis {axis.tolist()}; give its axis xyz")
        axis, norm = np.array([1.0, 0.0, 0.0]), 1.0
    mimic_el = el.find("mimic")
    mimic = None
    if mimic_el is not None and kind != "fixed":
        mimic = (mimic_el.get("joint", ""), float(mimic_el.get("multiplier", "1")), float(mimic_el.get("offset", "0")))
        if not (math.isfinite(mimic[1]) and math.isfinite(mimic[2])):
            raise RobotError(f"urdf: joint '{name}' <mimic> multiplier and offset must be finite numbers")
    return Joint(
        name=name,
        type=kind,
        parent=parent.get("link", ""),
        child=child.get("link", ""),
        origin=_origin(el.find("origin"), f"joint '{name}' origin"),
        axis=axis / norm,
        lower=lower,
        upper=upper,
        velocity=velocity,
        effort=effort,
        mimic=mimic,
    )
