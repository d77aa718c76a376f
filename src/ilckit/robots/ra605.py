"""HIWIN RA605-710, built from its standard DH table.

Kinematics are HIWIN's published DH parameters (they match HIWIN's
``hiwin_description`` URDF for the ra605_710). Gear ratios 80, 100, 80, 81, 80, 50
are the ones the computed-torque + DOB paper gives (HIWIN's drive files give 108
for joint 4); encoders are 17-bit absolute on each motor.

ESTIMATES, not data: no masses, inertias, rotor inertias or friction are public for
the RA605. The link masses (10, 8, 4, 2.5, 1, 0.3 kg) are typical of a 5-7 kg
payload arm; each link's inertia is that of a solid cylinder along the link
(:data:`LINK_SHAPES`); the reflected rotor inertias N^2 Jm (:data:`ARMATURE`) and
the friction of :data:`FRICTION_ESTIMATE` are mid-range values for arms of this
class. The nominal model has no friction: friction is what a plant adds.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ilckit.robots.base import Robot, build_robot
from ilckit.robots.urdf import UrdfTree
from ilckit.robots.urdf_parts import Inertial, Joint, Link, axis_angle_matrix

URDF_PATH = Path(__file__).parent / "data" / "ra605.urdf"

#: Standard DH rows (a [m], alpha [rad], d [m], theta offset [rad]), joints 1-6.
DH = (
    (0.030, -math.pi / 2, 0.375, 0.0),
    (0.340, 0.0, 0.0, -math.pi / 2),
    (0.040, -math.pi / 2, 0.0, 0.0),
    (0.0, math.pi / 2, 0.338, 0.0),
    (0.0, -math.pi / 2, 0.0, 0.0),
    (0.0, 0.0, 0.0865, 0.0),
)
RANGE_DEG = ((-165, 165), (-125, 85), (-55, 185), (-190, 190), (-115, 115), (-360, 360))
SPEED_DEG = (360, 288, 420, 444, 450, 720)
GEAR_RATIOS = np.array([80.0, 100.0, 80.0, 81.0, 80.0, 50.0])
ENCODER_COUNTS = 2**17
#: Torque limits [N m] (estimate: rated motor torque times gear ratio, class typical).
TAU_MAX = np.array([300.0, 300.0, 150.0, 40.0, 40.0, 20.0])

#: Estimated link masses [kg] and cylinder radii [m], links 1-6.
LINK_MASSES = (10.0, 8.0, 4.0, 2.5, 1.0, 0.3)
LINK_RADII = (0.09, 0.07, 0.06, 0.05, 0.04, 0.03)
#: Minimum cylinder length [m] for links whose DH offset is short (joint housings).
MIN_LENGTH = 0.12

#: Estimated reflected rotor inertia N^2 Jm [kg m^2].
#: The links whose masses and inertias a plant's mismatch scales, in the order of the draws.
LINKS = tuple(f"link_{i}" for i in range(1, 7))
ARMATURE = np.array([0.35, 0.35, 0.15, 0.03, 0.025, 0.012])
#: Estimated joint-side friction of a real arm (viscous [N m s/rad], Coulomb [N m]).
FRICTION_ESTIMATE = {
    "viscous": np.array([5.0, 5.0, 3.0, 0.8, 0.6, 0.4]),
    "coulomb": np.array([12.0, 12.0, 8.0, 1.5, 1.2, 0.8]),
}
#: A well-conditioned configuration [rad]: elbow up, wrist bent.
Q_HOME = np.array([0.0, 0.3, 0.2, 0.0, -0.9, 0.0])


def dh_transform(a: float, alpha: float, d: float, theta: float) -> np.ndarray:
    """Standard DH link transform Rz(theta) Tz(d) Tx(a) Rx(alpha), (4, 4)."""
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def dh_forward_kinematics(q: np.ndarray) -> np.ndarray:
    """Flange pose in the base frame from the DH table, (4, 4)."""
    pose = np.eye(4)
    for (a, alpha, d, offset), qi in zip(DH, q, strict=True):
        pose = pose @ dh_transform(a, alpha, d, qi + offset)
    return pose


def _cylinder_inertial(mass: float, radius: float, segment: np.ndarray) -> Inertial:
    """Solid cylinder along ``segment`` from the link origin (or a housing on z if short)."""
    length = float(np.linalg.norm(segment))
    if length < MIN_LENGTH:
        axis, center, length = np.array([0.0, 0.0, 1.0]), segment / 2.0, MIN_LENGTH
    else:
        axis, center = segment / length, segment / 2.0
    axial = 0.5 * mass * radius**2
    transverse = mass * (3.0 * radius**2 + length**2) / 12.0
    inertia = transverse * np.eye(3) + (axial - transverse) * np.outer(axis, axis)
    return Inertial(mass=mass, com=center, inertia=inertia)


def build_tree() -> UrdfTree:
    """The RA605 kinematic tree from :data:`DH` and the estimated mass properties.

    Link ``link_i`` moves with joint ``joint_i``; its frame is DH frame i-1 rotated
    by theta_i, so its joint axis is z. Joint i+1 sits at (a_i, 0, d_i) in it.
    """
    links = {"base_link": Link("base_link", None, [])}
    joints = []
    parent, origin = "base_link", np.eye(4)
    for i, (a, alpha, d, offset) in enumerate(DH, start=1):
        child = f"link_{i}"
        joint_origin = origin.copy()
        joint_origin[:3, :3] = joint_origin[:3, :3] @ axis_angle_matrix(np.array([0.0, 0.0, 1.0]), offset)
        lo, hi = (math.radians(v) for v in RANGE_DEG[i - 1])
        joints.append(
            Joint(
                name=f"joint_{i}", type="revolute", parent=parent, child=child, origin=joint_origin,
                axis=np.array([0.0, 0.0, 1.0]), lower=lo, upper=hi,
                velocity=math.radians(SPEED_DEG[i - 1]), effort=float(TAU_MAX[i - 1]),
            )
        )  # fmt: skip
        segment = np.array([a, 0.0, d])
        links[child] = Link(child, _cylinder_inertial(LINK_MASSES[i - 1], LINK_RADII[i - 1], segment), [])
        # the next joint's origin: Tz(d) Tx(a) Rx(alpha) in this link's frame
        origin = dh_transform(a, alpha, d, 0.0)
        parent = child
    links["tool0"] = Link("tool0", None, [])
    joints.append(Joint("flange", "fixed", parent, "tool0", origin, np.array([1.0, 0.0, 0.0])))
    return UrdfTree(name="ra605_710", links=links, joints=joints, root="base_link")


def write_urdf(path: Path = URDF_PATH) -> None:
    """Regenerate the packaged URDF from :func:`build_tree`."""
    path.write_text(build_tree().to_urdf() + "\n")


def ra605() -> Robot:
    """The RA605-710 with estimated mass properties (see the module docstring)."""
    return build_robot(
        URDF_PATH,
        name="ra605",
        ee_frame="tool0",
        q_home=Q_HOME,
        gear_ratios=GEAR_RATIOS,
        encoder_counts=ENCODER_COUNTS,
        armature=ARMATURE,
        notes=__doc__ or "",
        builtin=True,
    )


if __name__ == "__main__":
    write_urdf()
