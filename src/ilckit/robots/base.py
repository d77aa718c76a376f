"""The :class:`Robot` description shared by the nominal model and the plant."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from ilckit.errors import RobotError
from ilckit.robots.urdf import UrdfTree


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
            "joints": self.joint_names,
            "assumptions": list(self.assumptions),
        }


def build_robot(
    urdf_path: str | Path,
    *,
    ee_frame: str,
    lock: dict[str, float] | None = None,
    name: str | None = None,
    package_dirs: dict[str, Path] | None = None,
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
) -> Robot:
    """Describe a robot from a URDF file.

    Limits not given are read from the URDF's ``<limit>`` tags.

    Args:
        urdf_path: The URDF file.
        ee_frame: The end-effector link; must exist after locking.
        lock: Joints to lock, with their positions [rad] or [m].
        name: Short name; defaults to the URDF's robot name.
        package_dirs: ``package://`` prefixes resolved to local folders (meshes).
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

    Raises:
        RobotError: Missing file, unknown locked joint or end-effector frame, or arrays
            of the wrong length.
    """
    tree = UrdfTree.from_file(urdf_path, package_dirs=package_dirs)
    lock = dict(lock or {})
    tree = tree.locked(lock)
    label = name or tree.name
    if ee_frame not in tree.links:
        frames = ", ".join(tree.links)
        raise RobotError(f"ee_frame '{ee_frame}' does not exist in the model. Available frames: {frames}")
    joints = tree.moving_joints
    n = len(joints)
    if n == 0:
        raise RobotError(f"robot '{label}': no moving joints left after locking {sorted(lock)}")
    lower = np.array([j.lower for j in joints]) if q_limits is None else q_limits[0]
    upper = np.array([j.upper for j in joints]) if q_limits is None else q_limits[1]
    q_min, q_max = _vector(label, "q_min", lower, n), _vector(label, "q_max", upper, n)
    assumptions = []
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
        armature=_vector(label, "armature", armature, n),
        viscous=_vector(label, "viscous", viscous, n),
        coulomb=_vector(label, "coulomb", coulomb, n),
        notes=notes,
        assumptions=tuple(assumptions),
    )
