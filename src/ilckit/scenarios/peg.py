"""Peg-in-hole with the Panda (IRLC paper, Sec. IV-B), rebuilt in simulation.

Geometry (all lengths in metres; reasons in brackets):

- Table top at z = 0 with the robot's base on it.
- A block with a cylindrical hole centred at ``HOLE_XY`` = (0.55, 0.0): the TCP Jacobian's
  condition number there is 18 with the hand pointing down [well conditioned, in front of
  the robot]. Top face at ``TOP_Z`` = 0.083 [puts the inserted TCP at z = 0.10].
- The hole: radius ``PEG_RADIUS + CLEARANCE`` = 10.75 mm, ``HOLE_DEPTH`` = 30 mm, built from
  ``SEGMENTS`` = 24 boxes whose inner faces are tangent to that circle [MuJoCo has no
  boolean geometry; 24 sides keep the polygon within 0.9 % of the circle, so the radial
  clearance is 0.75 mm at the faces and 0.84 mm at the polygon's corners], ``WALL`` = 30 mm
  thick, on a solid bottom 2 mm below the insertion depth. No entry chamfer [a sharp edge,
  as in the prototype calibration; a chamfer would widen the catch region].
- The peg: a cylinder of radius ``PEG_RADIUS`` = 10 mm and length ``PEG_LENGTH`` = 60 mm,
  ``PEG_MASS`` = 0.05 kg [aluminium: 2700 kg/m^3 x 18.8 cm^3 = 0.051 kg], its tip
  ``PEG_TIP`` = 45 mm below the TCP [15 mm held between the fingers; the fingers' lowest
  point stays 35 mm above the tip, so they cannot reach the block]. Radial clearance
  ``CLEARANCE`` = 0.75 mm [the issue's 0.5-1 mm range, the prototype's value].
- Friction peg/block ``FRICTION`` = 0.3 [machined aluminium on aluminium, lightly oiled;
  dry it would be about 1].

Contact model (reasons in brackets):

- ``CONTACT_SOLREF`` = (0.02 s, 1.0) on the block and table [MuJoCo's default time constant.
  The contact then acts on the peg tip like a spring of about m_eff / tc^2 = 2.5e4 N/m
  vertically (m_eff = 10 kg, the arm's apparent mass at the tip in z with the rotor
  inertia), the order of the structural stiffness of a lightweight arm with joint torque
  sensors holding a peg in a parallel gripper, which is what limits a real impact. The
  impact is resolved by the 0.5 ms physics step (peak 46 N at substeps 2, 45 N at 4, for
  the 42 mm/s strike of trial 0) and penetrates 0.26 mm. The former 2 ms time constant was
  at MuJoCo's resolution limit (peak 468 N at substeps 2, 369 N at 4: not converged) and
  made the whole arm, rotor inertia included, stop within 2 ms. The impact peak scales
  as 1/tc: 92 N at tc = 10 ms].
- libccd for convex collisions (``Scene(native_ccd=False)``) [MuJoCo's native CCD returned, for the
  tilted peg's rim on a wall box's top face, a contact with an upward normal next to the
  correct downward one; the pair squeezed the peg with about 45 N each, cancelling in the
  net force but loading the friction cones. libccd gives downward normals].
- Contact with the boxes' buried edges (where the 24 boxes overlap) gives horizontal normals
  on the top face at most 0.2 % of the contact force in the learning runs [checked; left].

Plant: a named plant of :mod:`ilckit.sim.plants`, ``calibrated`` by default [its rotor
inertia as the joint-torque interface presents it and its joint friction were fitted to the
IRLC paper's identified G_c; see ``ilckit calibrate panda``], with link masses and
inertias within +-10 % (seeded) and the peg's mass. ``estimate`` is the earlier guess:
rotor inertia ``ARMATURE`` = 0.3 kg m^2 on joints 1-4 and 0.1 on 5-6, which raised the
Cartesian inertia at the hole from 10.8 to 24 kg (translation, largest eigenvalue) and
from 2.3 to 13 kg m^2 (rotation) and made K 150 / D 50 underdamped. ``friction``
overrides the plant's joint friction for isolating experiments: ``sigmoid`` (Gaz et al.'s,
which the impedance controller does not compensate), ``coulomb`` (the same paper's
linear-model Coulomb levels as MuJoCo friction loss) or ``none``.

Demonstration (imitating a hand-guided motion): 0.3 s at rest at (0.50, -0.10, 0.17);
a 2.2 s minimum-jerk approach to 15 mm above the hole's top face (tip at z = TOP_Z + 0.015);
a 1.0 s pause; a 1.5 s minimum-jerk descent to ``INSERT_DEPTH`` = 28 mm below the top face
(peak 54 mm/s; the reference tip crosses the top face at 4.13 s at 51 mm/s);
1.0 s holding. 6 s in all; the orientation stays pointing down.

Success: at the end the peg tip is at least ``SUCCESS_DEPTH`` = 25 mm below the top face,
and before the tip entered the hole the peg never pressed the top face: the vertical
external force, averaged over 20 ms to drop the impact spike, stayed below
``TOP_FORCE`` = 5 N while the tip was above TOP_Z - 2 mm [a peg resting on the face under
the impedance presses with about 4 N and more as the reference descends; a strike peaks at
tens of newtons]. With ``friction="coulomb"`` the joint friction loss is not counted as an external force
(the plant removes its constraint rows from ``tau_ext``).
"""

from __future__ import annotations

import math

import numpy as np

from ilckit.controllers import canonical, cartesian_controller
from ilckit.errors import ConfigError
from ilckit.geometry import quat_to_matrix
from ilckit.model import NominalModel
from ilckit.references import CartesianReference, minimum_jerk
from ilckit.robots import get_robot
from ilckit.scenarios.base import Scenario
from ilckit.sim.plant import Plant
from ilckit.sim.plants import PlantSpec, get_plant, seven_joint
from ilckit.sim.scene import Scene, Shape
from ilckit.trial import Q_TRUE, WRENCH_EXT, Trial

HOLE_XY = (0.55, 0.0)
TOP_Z = 0.083
PEG_RADIUS = 0.010
PEG_LENGTH = 0.060
PEG_TIP = 0.045
PEG_MASS = 0.05
CLEARANCE = 0.00075
HOLE_DEPTH = 0.030
SEGMENTS = 24
WALL = 0.030
FRICTION = 0.3
#: MuJoCo contact (timeconst [s], damping ratio) of the block's and table's geoms (see the module docstring).
CONTACT_SOLREF = (0.02, 1.0)
INSERT_DEPTH = 0.028
SUCCESS_DEPTH = 0.025
TOP_FORCE = 5.0
ARMATURE = (0.3, 0.3, 0.3, 0.3, 0.1, 0.1)  # [kg m^2], the estimate plant's rotor inertia
START = (0.50, -0.10, 0.17)
#: TCP orientation (base <- TCP) with the hand pointing down, as at the Panda's home.
DOWN = np.array([[math.sqrt(0.5), -math.sqrt(0.5), 0.0], [-math.sqrt(0.5), -math.sqrt(0.5), 0.0], [0.0, 0.0, -1.0]])


def hole_scene(clearance: float = CLEARANCE) -> Scene:
    """The table, the block with its hole, and the peg on the tool."""
    scene = Scene(floor=False, contact_solref=CONTACT_SOLREF, native_ccd=False)
    scene.add_table(top_height=0.0, half_size=(0.4, 0.4), center=(0.5, 0.0))
    radius = PEG_RADIUS + clearance
    half_height = HOLE_DEPTH / 2
    tangential = radius * math.tan(math.pi / SEGMENTS) + 1e-4  # neighbours overlap slightly: no gaps
    friction = (FRICTION, 0.005, 0.0001)
    for i in range(SEGMENTS):
        angle = 2 * math.pi * i / SEGMENTS
        center = radius + WALL / 2
        pos = (HOLE_XY[0] + center * math.cos(angle), HOLE_XY[1] + center * math.sin(angle), TOP_Z - half_height)
        size = (WALL / 2, tangential + WALL * math.tan(math.pi / SEGMENTS), half_height)
        scene.add(
            Shape(f"hole_wall_{i}", "box", size, pos, (0.0, 0.0, angle), friction=friction, rgba=(0.7, 0.7, 0.75, 1))
        )
    base_height = TOP_Z - HOLE_DEPTH
    outer = radius + WALL
    scene.add_box(
        "block_base", (outer, outer, base_height / 2), (HOLE_XY[0], HOLE_XY[1], base_height / 2), friction=friction
    )
    scene.add_tool(Shape("peg", "cylinder", (PEG_RADIUS, PEG_LENGTH / 2), (0.0, 0.0, PEG_TIP - PEG_LENGTH / 2),
                         friction=friction, rgba=(0.8, 0.5, 0.2, 1), mass=PEG_MASS))  # fmt: skip
    return scene


def insertion_demonstration(
    target_xy: tuple[float, float], top_z: float, tool_tip: float, insert_depth: float, dt: float = 1e-3
) -> CartesianReference:
    """Rest at START, approach to 15 mm above ``top_z``, pause, descend ``insert_depth`` below it, hold.

    Timing 0.3 + 2.2 + 1.0 + 1.5 + 1.0 = 6 s (see the module docstring); the tool's tip is
    ``tool_tip`` below the TCP and the hand points down throughout.
    """
    rest, approach, pause, descent, hold = 0.3, 2.2, 1.0, 1.5, 1.0
    t = np.arange(int(round((rest + approach + pause + descent + hold) / dt)) + 1) * dt
    above = np.array([target_xy[0], target_xy[1], top_z + 0.015 + tool_tip])
    inside = np.array([target_xy[0], target_xy[1], top_z - insert_depth + tool_tip])
    s1 = minimum_jerk((t - rest) / approach)[:, None]
    s2 = minimum_jerk((t - rest - approach - pause) / descent)[:, None]
    position = np.asarray(START) + s1 * (above - np.asarray(START)) + s2 * (inside - above)
    return CartesianReference(t, position, np.repeat(DOWN[None], len(t), 0))


def demonstration(dt: float = 1e-3) -> CartesianReference:
    """The kinesthetic-like demonstration xi_R (see the module docstring)."""
    return insertion_demonstration(HOLE_XY, TOP_Z, PEG_TIP, INSERT_DEPTH, dt)


def tool_point(model: NominalModel, trial: Trial, below_tcp: float) -> np.ndarray:
    """True positions of the point ``below_tcp`` [m] along the TCP's z axis, from the true joints, (N, 3)."""
    poses, _ = model.pose_trajectory(trial[Q_TRUE])
    return poses[:, :3] + quat_to_matrix(poses[:, 3:])[:, :, 2] * below_tcp


def tip_positions(model: NominalModel, trial: Trial) -> np.ndarray:
    """True peg-tip positions of a trial from its true joints and the kinematics, (N, 3)."""
    return tool_point(model, trial, PEG_TIP)


def make_success(model: NominalModel):  # type: ignore[no-untyped-def]
    """The success predicate of the module docstring, on a trial."""

    def success(trial: Trial) -> bool:
        tip = tip_positions(model, trial)
        inserted = tip[-1, 2] <= TOP_Z - SUCCESS_DEPTH
        window = max(int(round(0.02 / trial.dt)), 1)
        force_z = np.convolve(trial[WRENCH_EXT][:, 2], np.ones(window) / window, mode="same")
        above = tip[:, 2] > TOP_Z - 0.002
        struck = bool(np.any(force_z[above] > TOP_FORCE))
        return bool(inserted and not struck)

    return success


def peg_in_hole(
    *,
    seed: int = 0,
    stiffness: object = None,
    damping: object = None,
    friction: str | None = None,
    clearance: float = CLEARANCE,
    plant: PlantSpec | str = "calibrated",
    dt: float = 1e-3,
    substeps: int = 2,
    controller: str = "impedance",
    controller_options: dict[str, object] | None = None,
    arm: str = "panda",
) -> Scenario:
    """The peg-in-hole scenario on a named plant; ``friction`` overrides its joint friction (module docstring).

    ``controller``: a Cartesian controller of :mod:`ilckit.controllers`: ``impedance`` (the IRLC
    paper's eq. 8) or a Franka profile (``franka_ros``, ``franka_ros2-jazzy``, ``franka_ros2-stream``;
    franka_example_controllers' Cartesian impedance example as each stack ships it), with
    ``controller_options`` (a profile's fields). ``stiffness``, ``damping`` None: the controller's own
    (the paper's K and D for eq. 8, a profile's published ones). ``arm``: ``panda`` (joint 7 locked, the
    paper's) or ``panda7`` (all 7 joints; the plant's joint 7 is the nominal one,
    :func:`ilckit.sim.plants.seven_joint`).
    """
    if arm not in ("panda", "panda7"):
        raise ConfigError(f"arm {arm!r}: choose panda or panda7")
    robot = get_robot(arm)
    model = NominalModel(robot)
    spec = get_plant("panda", plant)
    mismatch = spec.mismatch(seed, friction=friction)
    if arm == "panda7":
        mismatch = seven_joint(mismatch)
    simulated = Plant(robot, mismatch=mismatch, scene=hole_scene(clearance), dt=dt, substeps=substeps)
    desired = demonstration(dt)
    controller = canonical(controller)
    closing = cartesian_controller(controller, model, stiffness, damping, dt=dt, **(controller_options or {}))
    q0 = model.inverse_kinematics(desired.position[0], desired.rotation[0], robot.q_home)
    parameters = {
        "hole_xy_m": HOLE_XY, "top_face_z_m": TOP_Z, "peg_radius_m": PEG_RADIUS, "radial_clearance_m": clearance,
        "hole_depth_m": HOLE_DEPTH, "peg_length_m": PEG_LENGTH, "peg_tip_below_tcp_m": PEG_TIP, "peg_mass_kg": PEG_MASS,
        "friction_coefficient": FRICTION, "plant": spec.name, "calibrated_on": spec.calibrated_on or "(an estimate)",
        "joint_friction": friction or ("sigmoid" if spec.sigmoid_scale is not None else "none"),
        "sigmoid_friction_scale": spec.sigmoid_scale, "armature_kg_m2": spec.armature, "mass_spread": spec.mass_spread,
        "insert_depth_m": INSERT_DEPTH, "success_depth_m": SUCCESS_DEPTH, "top_face_force_N": TOP_FORCE,
        "demonstration_s": float(desired.t[-1]), "physics_substeps": substeps, "seed": seed,
        "contact_solref": CONTACT_SOLREF, "collision": "libccd (MuJoCo native CCD disabled)",
    }  # fmt: skip

    def tip_depth(trial: Trial) -> np.ndarray:
        return TOP_Z - tip_positions(model, trial)[:, 2]

    parameters.update(controller=controller, arm=arm)
    return Scenario("peg-in-hole", simulated, closing, desired, make_success(model), q0, parameters, tip_depth)
