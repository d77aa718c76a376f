"""The parts of a URDF tree: links, joints, inertials and geometry, and the rotations they use.

:mod:`ilckit.robots.urdf` assembles them into a tree, :mod:`ilckit.robots.urdf_elements` reads each
from its XML element.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

MOVING_TYPES = ("revolute", "continuous", "prismatic")


def rpy_to_matrix(rpy: np.ndarray) -> np.ndarray:
    """Rotation matrix of URDF roll-pitch-yaw angles, R = Rz(y) Ry(p) Rx(r)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_to_rpy(rotation: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw angles of a rotation matrix (inverse of :func:`rpy_to_matrix`)."""
    pitch = math.atan2(-rotation[2, 0], math.hypot(rotation[0, 0], rotation[1, 0]))
    if abs(math.cos(pitch)) < 1e-12:  # gimbal lock: put all of the yaw into roll
        roll = math.atan2(-rotation[1, 2], rotation[1, 1])
        return np.array([roll, pitch, 0.0])
    roll = math.atan2(rotation[2, 1], rotation[2, 2])
    yaw = math.atan2(rotation[1, 0], rotation[0, 0])
    return np.array([roll, pitch, yaw])


def axis_angle_matrix(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by ``angle`` [rad] about the unit vector ``axis`` (Rodrigues)."""
    a = axis / np.linalg.norm(axis)
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


@dataclasses.dataclass
class Inertial:
    """Mass properties of a link, in the link frame.

    Attributes:
        mass: Mass in [kg].
        com: Centre of mass in the link frame [m], shape (3,).
        inertia: Inertia tensor about the centre of mass in the link frame [kg m^2], (3, 3).
    """

    mass: float
    com: np.ndarray
    inertia: np.ndarray


@dataclasses.dataclass
class Geometry:
    """A collision or visual shape of a link.

    Attributes:
        kind: ``"box"``, ``"cylinder"``, ``"sphere"`` or ``"mesh"``.
        size: Box full extents (3,), cylinder (radius, length), sphere (radius,); mesh scale (3,).
        origin: Homogeneous transform of the shape in the link frame, (4, 4).
        filename: Mesh file with ``package://`` resolved, or ``""``.
    """

    kind: str
    size: np.ndarray
    origin: np.ndarray
    filename: str = ""


@dataclasses.dataclass
class Link:
    """A URDF link: an optional inertial, its collision shapes and its loadable visual shapes."""

    name: str
    inertial: Inertial | None
    collisions: list[Geometry]
    visuals: list[Geometry] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class Joint:
    """A URDF joint.

    Attributes:
        name: Joint name.
        type: ``revolute``, ``continuous``, ``prismatic`` or ``fixed``.
        parent: Parent link name.
        child: Child link name.
        origin: Transform from the parent link frame to the joint frame, (4, 4).
        axis: Unit axis in the joint frame, (3,).
        lower: Lower position limit [rad] or [m] (``-inf`` if none).
        upper: Upper position limit.
        velocity: Velocity limit [rad/s] or [m/s] (``inf`` if none).
        effort: Effort limit [N m] or [N] (``inf`` if none).
        mimic: ``(joint, multiplier, offset)`` of a ``<mimic>`` joint: q = multiplier q_joint + offset.
    """

    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray
    lower: float = -math.inf
    upper: float = math.inf
    velocity: float = math.inf
    effort: float = math.inf
    mimic: tuple[str, float, float] | None = None
