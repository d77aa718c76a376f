"""The :class:`Robot` description shared by the nominal model and the plant."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from ilckit.errors import RobotError
from ilckit.franka import CollisionThresholds
from ilckit.robots.meshes import summary as mesh_summary
from ilckit.robots.urdf import UrdfTree
from ilckit.robots.urdf_parts import MOVING_TYPES, Inertial


def _vector(name: str, field: str, values: object, n: int) -> np.ndarray:
    array = np.array(values, dtype=float).reshape(-1)
    if array.size == 1:
        array = np.full(n, float(array[0]))
    if array.shape != (n,):
        raise RobotError(f"robot '{name}': {field} has {array.size} values, expected one per joint ({n})")
    array.setflags(write=False)
    return array


@dataclasses.dataclass(frozen=True)
class Robot:
    """A manipulator as both the controller and the simulator see it.

    The kinematic tree has the locked joints already fixed, so ``tree`` has exactly
    ``dof`` moving joints. All per-joint arrays follow the order of ``joint_names``.

    Attributes:
        name: Short name (``panda``, ``ra605`` or the URDF's robot name).
        urdf_path: The URDF the description was read from.
        tree: Kinematic tree with locked joints fixed.
        ee_frame: Name of the end-effector (TCP) link.
        locked: Locked joints and their positions [rad] or [m].
        lock_reasons: Why each locked joint is locked (given, off the chain to the end-effector, a mimic).
        home_choice: How :func:`ilckit.robots.defaults.with_home` chose ``q_home`` (empty if given).
        collision: The thresholds above which the robot's own reflex stops a trial (the Panda's: franka_ros's
            franka_control defaults; a Franka profile sets its stack's); None for an arm without one.
        q_min: Lower joint limits [rad], (n,).
        q_max: Upper joint limits [rad], (n,).
        qd_max: Joint speed limits [rad/s], (n,).
        tau_max: Joint torque limits [N m], (n,).
        q_home: A well-conditioned default configuration [rad], (n,).
        gear_ratios: Motor-to-joint gear ratios N, (n,), or None if not known.
        encoder_counts: Motor encoder counts per motor revolution, or None if not known.
        armature: Reflected rotor inertia N^2 Jm known to the controller [kg m^2], (n,).
        viscous: Viscous joint friction known to the controller [N m s/rad], (n,).
        coulomb: Coulomb joint friction known to the controller [N m], (n,).
        notes: Where the numbers come from and which are estimates.
        builtin: One of ilckit's robots (``ilckit robots``), with its papers' numbers; False for a URDF a user gave.
    """

    name: str
    urdf_path: Path
    tree: UrdfTree
    ee_frame: str
    locked: dict[str, float]
    q_min: np.ndarray
    q_max: np.ndarray
    qd_max: np.ndarray
    tau_max: np.ndarray
    q_home: np.ndarray
    gear_ratios: np.ndarray | None = None
    encoder_counts: int | None = None
    armature: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    viscous: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    coulomb: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    notes: str = ""
    assumptions: tuple[str, ...] = ()  # what the description left open and ilckit assumed (metadata, warnings)
    lock_reasons: dict[str, str] = dataclasses.field(default_factory=dict)
    home_choice: dict[str, object] = dataclasses.field(default_factory=dict)  # how an automatic home was chosen
    collision: CollisionThresholds | None = None  # the thresholds of the robot's collision reflex, where it has one
    builtin: bool = False  # one of ilckit's own robots (its papers' numbers), not a URDF a user gave

    @property
    def dof(self) -> int:
        """Number of controlled joints n."""
        return len(self.tree.moving_joints)

    @property
    def joint_names(self) -> list[str]:
        """Names of the controlled joints, in order."""
        return [j.name for j in self.tree.moving_joints]

    @property
    def encoder_resolution(self) -> np.ndarray | None:
        """Joint-side resolution of the motor encoders, 2 pi / (counts N) [rad], or None."""
        if self.encoder_counts is None or self.gear_ratios is None:
            return None
        return 2.0 * math.pi / (self.encoder_counts * self.gear_ratios)

    def metadata(self) -> dict[str, object]:
        """A JSON-ready summary for trial records."""
        return {
            "name": self.name,
            "urdf": str(self.urdf_path),
            "ee_frame": self.ee_frame,
            "locked": self.locked,
            "locked_reasons": self.lock_reasons,
            "joints": self.joint_names,
            "q_home": [float(v) for v in self.q_home],
            "assumptions": list(self.assumptions),
            **({"home_choice": self.home_choice} if self.home_choice else {}),
        }


def candidate_frames(tree: UrdfTree) -> list[str]:
    """The links an end-effector frame is usually chosen from: the tips of chains with a moving joint."""
    parents = {j.parent for j in tree.joints}
    tips = [name for name in tree.links if name not in parents]
    return [name for name in tips if any(j.type in MOVING_TYPES for j in tree.chain(name))]


def build_robot(
    urdf_path: str | Path,
    *,
    ee_frame: str,
    lock: dict[str, float] | None = None,
    keep: tuple[str, ...] | list[str] = (),
    name: str | None = None,
    package_dirs: dict[str, Path] | None = None,
    inertials: dict[str, Inertial] | None = None,
    q_home: object = None,
    q_limits: tuple[object, object] | None = None,
    qd_max: object = None,
    tau_max: object = None,
    gear_ratios: object = None,
    encoder_counts: int | None = None,
    armature: object = 0.0,
    viscous: object = 0.0,
    coulomb: object = 0.0,
    notes: str = "",
    builtin: bool = False,
    dynamics: bool = True,
) -> Robot:
    """Describe a robot from a URDF file.

    Limits not given are read from the URDF's ``<limit>`` tags. The moving joints that are
    not on the chain from the root to ``ee_frame`` (fingers, grippers) are locked at 0
    clipped into their range, unless ``keep`` names them; ``lock`` locks any joint.

    Args:
        urdf_path: The URDF file.
        ee_frame: The end-effector link.
        lock: Joints to lock, with their positions [rad] or [m].
        keep: Joints off the chain to ``ee_frame`` to keep moving.
        name: Short name; defaults to the URDF's robot name.
        package_dirs: ``package://`` names resolved to local folders (meshes).
        inertials: Mass properties by link name, replacing the URDF's (``--inertials``).
        q_home: Default configuration [rad]; defaults to the middle of the limits.
        q_limits: (lower, upper) joint limits [rad].
        qd_max: Joint speed limits [rad/s].
        tau_max: Joint torque limits [N m].
        gear_ratios: Gear ratios N.
        encoder_counts: Motor encoder counts per revolution.
        armature: Reflected rotor inertia known to the controller [kg m^2].
        viscous: Viscous friction known to the controller [N m s/rad].
        coulomb: Coulomb friction known to the controller [N m].
        notes: Provenance of the numbers.
        builtin: A built-in robot, whose notes say what is locked and which meshes are used:
            those two are not repeated in :attr:`Robot.assumptions` (the trials' warnings).
        dynamics: False for kinematics only (``ilckit update``'s checks): mass properties are
            not required or checked.

    Raises:
        RobotError: Missing file, unknown or missing end-effector frame, no moving joint on
            its chain, a coupled (mimic) joint on the chain, links without mass properties or
            with impossible ones, or arrays of the wrong length.
    """
    tree = UrdfTree.from_file(urdf_path, package_dirs=package_dirs)
    label = name or tree.name
    if ee_frame not in tree.links:
        raise RobotError(
            f"robot '{label}': ee_frame '{ee_frame}' is not a link of the URDF; candidates (chain tips): "
            f"{', '.join(candidate_frames(tree)) or 'none'} (all links: {', '.join(tree.links)})"
        )
    if inertials:
        unknown = sorted(set(inertials) - set(tree.links))
        if unknown:
            raise RobotError(f"robot '{label}': inertials for {', '.join(unknown)}, which are not links of the URDF")
        for link, inertial in inertials.items():
            tree.links[link] = dataclasses.replace(tree.links[link], inertial=inertial)
    lock, reasons = _locks(tree, label, ee_frame, dict(lock or {}), tuple(keep))
    tree = tree.locked(lock)
    joints = tree.moving_joints
    n = len(joints)
    if n == 0:
        raise RobotError(f"robot '{label}': no moving joints left after locking {', '.join(lock)}; lock fewer")
    inertia_warnings = _check_inertias(tree, label, ee_frame) if dynamics else []
    lower = np.array([j.lower for j in joints]) if q_limits is None else q_limits[0]
    upper = np.array([j.upper for j in joints]) if q_limits is None else q_limits[1]
    q_min, q_max = _vector(label, "q_min", lower, n), _vector(label, "q_max", upper, n)
    assumptions = []
    auto = [k for k, why in reasons.items() if why != "given"]
    if auto and not builtin:
        assumptions.append(
            f"locked {', '.join(f'{k}={lock[k]:g}' for k in auto)}: not on the chain from {tree.root} to {ee_frame} "
            "(--keep JOINT keeps one)"
        )
    limits = {}
    for key, given, unit in (("effort", tau_max, "N m"), ("velocity", qd_max, "rad/s")):
        values = [getattr(j, key) for j in joints]
        if given is None:  # effort="0" (ROS-Industrial's placeholder) or no limit: none, and said so
            open_ = [j.name for j, v in zip(joints, values, strict=True) if not (math.isfinite(v) and v > 0)]
            if open_:
                fix = "give --tau-max to set one" if key == "effort" else "no speed warnings for them"
                assumptions.append(
                    f"no {key} limit in the URDF for {', '.join(open_)} (missing or <= 0): taken as unlimited [{unit}]"
                    f"; {fix}"
                )
            values = [v if math.isfinite(v) and v > 0 else math.inf for v in values]
        limits[key] = values if given is None else given
    assumptions += [] if builtin else mesh_summary(tree.meshes)
    assumptions += inertia_warnings
    unlimited = [j.name for j in joints if j.type != "continuous" and not math.isfinite(j.upper - j.lower)]
    if unlimited and q_limits is None:
        assumptions.append(
            f"no position limits in the URDF for {', '.join(unlimited)}: taken as unlimited (the home search uses "
            "+-pi rad, +-0.5 m)"
        )
    if tau_max is not None and not builtin:
        assumptions.append(f"torque limits from --tau-max: {', '.join(f'{v:g}' for v in np.ravel(tau_max))} N m")
    if inertials:
        assumptions.append(f"mass properties of {', '.join(inertials)} from --inertials (not the URDF)")
    if q_home is None:
        finite = np.isfinite(q_min) & np.isfinite(q_max)
        q_home = np.where(finite, 0.5 * (np.where(finite, q_min, 0) + np.where(finite, q_max, 0)), 0.0)
    return Robot(
        name=label,
        urdf_path=Path(urdf_path),
        tree=tree,
        ee_frame=ee_frame,
        locked=lock,
        q_min=q_min,
        q_max=q_max,
        qd_max=_vector(label, "qd_max", limits["velocity"], n),
        tau_max=_vector(label, "tau_max", limits["effort"], n),
        q_home=_vector(label, "q_home", q_home, n),
        gear_ratios=None if gear_ratios is None else _vector(label, "gear_ratios", gear_ratios, n),
        encoder_counts=encoder_counts,
        builtin=builtin,
        armature=_vector(label, "armature", armature, n),
        viscous=_vector(label, "viscous", viscous, n),
        coulomb=_vector(label, "coulomb", coulomb, n),
        notes=notes,
        assumptions=tuple(assumptions),
        lock_reasons=reasons,
    )


def _locks(
    tree: UrdfTree, label: str, ee_frame: str, lock: dict[str, float], keep: tuple[str, ...]
) -> tuple[dict[str, float], dict[str, str]]:
    """The joints to lock and why: the given ones, then every moving joint off the chain to ``ee_frame``.

    A ``<mimic>`` follower off the chain is locked where its leader is (multiplier x leader + offset),
    once its leader is locked, so chains of followers resolve in any order. A follower that would
    move (on the chain, kept, or with a moving leader) is refused.
    """
    chain = {j.name for j in tree.chain(ee_frame)}
    if not any(tree.joint(name).type in MOVING_TYPES for name in chain):
        raise RobotError(
            f"robot '{label}': no movable joint between the root '{tree.root}' and ee_frame '{ee_frame}'; "
            f"choose a frame at the end of the arm (candidates: {', '.join(candidate_frames(tree)) or 'none'})"
        )
    for name in (*lock, *keep):
        tree.joint(name)  # refuses an unknown name, listing the joints
    for name in keep:
        joint = tree.joint(name)
        if joint.type not in MOVING_TYPES or name in chain:
            where = "is fixed" if joint.type not in MOVING_TYPES else f"is on the chain to {ee_frame} (it moves)"
            raise RobotError(f"--keep {name}: the joint {where}; --keep applies to moving joints off that chain")
    for name, value in lock.items():
        joint = tree.joint(name)
        if not (math.isfinite(value) and joint.lower <= value <= joint.upper):
            raise RobotError(
                f"--lock {name}={value:g}: give a finite position inside its limits [{joint.lower:g}, {joint.upper:g}]"
            )
    both = sorted(set(lock) & set(keep))
    if both:
        raise RobotError(f"robot '{label}': {', '.join(both)} is both locked (--lock) and kept (--keep); choose one")
    reasons = {name: "given" for name in lock}
    out = dict(lock)
    off_chain = [j for j in tree.moving_joints if j.name not in out and j.name not in keep and j.name not in chain]
    for joint in off_chain:
        if joint.mimic is None:
            out[joint.name] = float(np.clip(0.0, joint.lower, joint.upper))
            reasons[joint.name] = f"not on the chain from {tree.root} to {ee_frame}"
    followers = [j for j in off_chain if j.mimic is not None]
    while followers:  # each pass locks the followers whose leader is locked
        ready = [j for j in followers if j.mimic[0] in out]  # type: ignore[index]
        if not ready:
            break
        for joint in ready:
            leader, multiplier, offset = joint.mimic  # type: ignore[misc]
            value = multiplier * out[leader] + offset
            out[joint.name] = float(np.clip(value, joint.lower, joint.upper))
            clipped = "" if out[joint.name] == value else f", clipped from {value:g} to its limit"
            reasons[joint.name] = f"mimics {leader} (off the chain to {ee_frame}{clipped})"
        followers = [j for j in followers if j.name not in out]
    for joint in tree.moving_joints:
        if joint.mimic is not None and joint.name not in out:
            raise RobotError(
                f"robot '{label}': joint '{joint.name}' mimics '{joint.mimic[0]}' (a coupled joint), and ilckit drives "
                f"each joint by its own motor; lock it (--lock {joint.name}=POS) or choose an ee_frame before it"
            )
    return out, reasons


def _check_inertias(tree: UrdfTree, label: str, ee_frame: str) -> list[str]:
    """Refuse impossible mass properties on the arm, and moving bodies with no mass at all.

    A moving body is a moving joint's child link with every link fixed to it (what
    Pinocchio merges into one body). Frame links without ``<inertial>`` are normal; a body
    whose links all lack one leaves the mass matrix singular. An impossible inertia (a
    negative mass or principal moment, or one moment larger than the other two together)
    on a link that moves (the arm's, or a locked finger's, merged into an arm link) is
    refused; on a link fixed to the base (a sensor mount there) it moves nothing and is
    used as given, named in the returned warnings.
    """
    bodies = tree.bodies()
    static = set(bodies[tree.root])  # links merged into the fixed base: they move nothing
    warnings = []
    for link in tree.links.values():
        if link.inertial is None:
            continue
        eig = np.linalg.eigvalsh(link.inertial.inertia)
        scale = max(float(np.abs(eig).max()), 1e-9)
        triangle = eig[0] + eig[1] >= eig[2] - max(1e-12 * scale, 1e-15)  # MuJoCo refuses 1e-10 over
        if link.inertial.mass >= 0 and eig.min() >= -1e-9 * scale and triangle:
            continue
        what = (
            f"link '{link.name}' has an impossible inertia (mass {link.inertial.mass:g} kg, principal moments "
            f"{', '.join(f'{v:.3g}' for v in eig)} kg m^2)"
        )
        if link.name in static:
            warnings.append(f"{what}, fixed to the base: used as given (it moves nothing)")
            continue
        raise RobotError(
            f"robot '{label}': {what}: the mass must be >= 0 and the moments >= 0 with each at most the sum of the "
            "other two; fix its <inertial>"
        )
    massless = []
    for joint in tree.moving_joints:
        links = bodies[joint.child]
        if sum(tree.links[k].inertial.mass for k in links if tree.links[k].inertial is not None) <= 0:
            massless.append(joint.child)  # the links fixed to it (flange, tool0) are frames and may stay massless
    if massless:
        raise RobotError(
            f"robot '{label}': links {', '.join(massless)} have no mass (no <inertial>, or mass 0), and a "
            "dynamics model needs them; add <inertial> to those links in the URDF, or give their mass properties "
            "with --inertials FILE (README, Robots)"
        )
    return warnings
