"""Snap-fit assembly of a switch with the Panda (IRLC paper, Sec. IV-C), rebuilt in simulation.

The switch is a box held below the hand: 30 mm (x) by 20 mm (y) by 40 mm (z), its bottom
``SWITCH_TIP`` = 45 mm below the TCP, with two lateral tabs (2 mm out, 4 mm high) on its
+-x faces, 10 mm above its bottom [the emergency-stop switch of the paper, Fig. 9].

The fixture, centred at ``FIXTURE_XY`` (the peg-in-hole's well-conditioned spot), is a
rectangular socket 0.8 mm wider than the switch on each side [a sliding fit], with two
latch pawls, one on each +-x side. A pawl is a body on a horizontal slide joint pushed
inwards by a spring (``LATCH_STIFFNESS`` = 3000 N/m, preload ``LATCH_PRELOAD`` = 3 N) and
stopped by a joint limit where it overlaps the tab's path by ``LATCH_OVERLAP`` = 1.5 mm; its
upper edge is a 45 degree ramp. Pushing the tabs down the ramps drives both pawls out; the
needed insertion force is 2 (F_preload + k x)(1 + mu) / (1 - mu) at full deflection with
mu = 0.2, about 2 x 7.5 x 1.5 = 22 N at its peak and 13 N at first touch [the issue's
10-20 N range]. Once the tabs pass below the pawls, the springs snap the pawls back over
them and the switch is held.

Success: both tabs latched, i.e. at the end the tabs are below the pawls' lower edge
(``LATCH_DEPTH`` below the socket's top) by at least 1 mm. The plant and demonstration
timing are those of the peg-in-hole (:mod:`ilckit.scenarios.peg`).
"""

from __future__ import annotations

import numpy as np

from ilckit.controllers import canonical, cartesian_controller
from ilckit.errors import ConfigError
from ilckit.model import NominalModel
from ilckit.references import CartesianReference
from ilckit.robots import get_robot
from ilckit.scenarios.base import Scenario
from ilckit.scenarios.peg import CONTACT_SOLREF, insertion_demonstration, tool_point
from ilckit.sim.plant import Plant
from ilckit.sim.plants import PlantSpec, get_plant
from ilckit.sim.scene import Scene, Shape
from ilckit.trial import Trial

FIXTURE_XY = (0.55, 0.0)
TOP_Z = 0.083
SWITCH_HALF = (0.015, 0.010, 0.020)
SWITCH_TIP = 0.045
SWITCH_MASS = 0.08
TAB_OUT, TAB_HALF_HEIGHT, TAB_ABOVE_BOTTOM = 0.002, 0.002, 0.010
FIT = 0.0008
SOCKET_DEPTH = 0.035
LATCH_STIFFNESS = 3000.0
LATCH_PRELOAD = 3.0
LATCH_OVERLAP = 0.0015
LATCH_DEPTH = 0.018
RAMP = np.pi / 4  # the pawls' ramp angle [rad]
SOLREF = f"{CONTACT_SOLREF[0]} {CONTACT_SOLREF[1]}"  # the peg-in-hole's contact model (see there)
FRICTION = 0.2
INSERT_DEPTH = 0.032


def _geom(
    name: str, size: tuple[float, ...], pos: tuple[float, ...], euler: tuple[float, ...] = (0.0, 0.0, 0.0)
) -> str:
    fmt = " ".join
    return (
        f'<geom name="{name}" type="box" size="{fmt(map(str, size))}" pos="{fmt(map(str, pos))}" '
        f'euler="{fmt(map(str, euler))}" contype="2" conaffinity="5" condim="3" solref="{SOLREF}" '
        f'friction="{FRICTION} 0.005 0.0001" rgba="0.7 0.7 0.75 1"/>'
    )


def fixture_xml(latch_scale: float = 1.0) -> str:
    """The fixture as one MJCF body, aligned with the switch (rotated -45 deg about z like the hand).

    Fixture frame: x along the tabs (the TCP's x axis), y along the TCP's y axis, origin at
    the socket's top centre. ``latch_scale`` scales the pawls' spring and preload (their force).
    """
    stiffness = LATCH_STIFFNESS * latch_scale
    half_depth = SOCKET_DEPTH / 2
    inner_x = SWITCH_HALF[0] + TAB_OUT + 0.0005  # the socket clears the tabs
    inner_y = SWITCH_HALF[1] + FIT
    floor = (TOP_Z - SOCKET_DEPTH) / 2  # half height of the floor block under the socket
    geoms = [
        _geom("socket_py", (inner_x + 0.02, 0.005, half_depth), (0.0, inner_y + 0.005, -half_depth)),
        _geom("socket_ny", (inner_x + 0.02, 0.005, half_depth), (0.0, -inner_y - 0.005, -half_depth)),
        _geom("socket_px", (0.005, inner_y, half_depth), (inner_x + 0.015, 0.0, -half_depth)),
        _geom("socket_nx", (0.005, inner_y, half_depth), (-inner_x - 0.015, 0.0, -half_depth)),
        _geom("socket_floor", (inner_x + 0.02, inner_y + 0.01, floor), (0.0, 0.0, -SOCKET_DEPTH - floor)),
    ]  # fmt: skip
    pawls = []
    for side, label in ((1, "p"), (-1, "n")):
        inner_rest = SWITCH_HALF[0] + TAB_OUT - LATCH_OVERLAP  # inner face of the pawl at rest
        x = side * (inner_rest + 0.005)  # body centre: the pawl is 10 mm wide in x
        z = -LATCH_DEPTH + 0.004  # its lower edge LATCH_DEPTH below the top
        spring = LATCH_PRELOAD / LATCH_STIFFNESS  # the preload's spring offset: scaled with the stiffness
        pawls.append(
            f'<body name="pawl_{label}" pos="{x} 0 {z}">'
            f'<joint name="pawl_{label}" type="slide" axis="{side} 0 0" range="0 0.008" limited="true" '
            f'stiffness="{stiffness}" springref="{-spring}" damping="2" armature="0.001"/>'
            '<inertial pos="0 0 0" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>'
            + _geom(f"pawl_{label}_body", (0.005, 0.008, 0.004), (0.0, 0.0, 0.0))
            # the 45 degree ramp: a box rotated about y, its face sloping down towards the axis
            + _geom(f"pawl_{label}_ramp", (0.0035, 0.008, 0.0035), (-side * 0.0015, 0, 0.0035), (0, side * RAMP, 0))
            + "</body>"
        )  # fmt: skip
    return (
        f'<body name="fixture" pos="{FIXTURE_XY[0]} {FIXTURE_XY[1]} {TOP_Z}" euler="0 0 {-np.pi / 4}">'
        + "".join(geoms) + "".join(pawls) + "</body>"
    )  # fmt: skip


def fixture_scene(latch_scale: float = 1.0) -> Scene:
    """Table, the socket with its two pawls (force times ``latch_scale``), and the switch with its tabs on the tool."""
    scene = Scene(contact_solref=CONTACT_SOLREF, native_ccd=False)
    scene.add_table(top_height=0.0, half_size=(0.4, 0.4), center=(0.5, 0.0))
    scene.extra_xml.append(fixture_xml(latch_scale))
    friction = (FRICTION, 0.005, 0.0001)
    scene.add_tool(
        Shape(
            "switch", "box", SWITCH_HALF, (0.0, 0.0, SWITCH_TIP - SWITCH_HALF[2]), friction=friction, mass=SWITCH_MASS
        )
    )
    for side, label in ((1, "p"), (-1, "n")):
        pos = (side * (SWITCH_HALF[0] + TAB_OUT / 2), 0.0, SWITCH_TIP - TAB_ABOVE_BOTTOM)
        scene.add_tool(
            Shape(f"tab_{label}", "box", (TAB_OUT / 2, SWITCH_HALF[1] * 0.8, TAB_HALF_HEIGHT), pos, friction=friction)
        )
    return scene


def demonstration(dt: float = 1e-3) -> CartesianReference:
    """As the peg-in-hole's: rest, approach to 15 mm above the socket, pause, descent, hold (6 s)."""
    return insertion_demonstration(FIXTURE_XY, TOP_Z, SWITCH_TIP, INSERT_DEPTH, dt)


def tab_depth(model: NominalModel, trial: Trial) -> np.ndarray:
    """Depth of the tabs' upper edge below the socket's top per sample [m] (from the true joints)."""
    bottom = tool_point(model, trial, SWITCH_TIP)[:, 2]
    return TOP_Z - (bottom + TAB_ABOVE_BOTTOM + TAB_HALF_HEIGHT)


def snap_fit(
    *, seed: int = 0, plant: PlantSpec | str = "calibrated", latch_scale: float = 1.0, dt: float = 1e-3,
    substeps: int = 2, controller: str = "impedance", stiffness: object = None, damping: object = None,
    controller_options: dict[str, object] | None = None,
) -> Scenario:  # fmt: skip
    """The snap-fit scenario (see the module docstring) on a named plant of :mod:`ilckit.sim.plants`.

    ``latch_scale`` scales the latch's spring and preload, so its force, for isolating experiments.
    ``controller``: a Cartesian controller of :mod:`ilckit.controllers` (``impedance``, eq. 8, with the
    paper's K and D, or a Franka profile with its published ones); ``stiffness``, ``damping`` and
    ``controller_options`` change them as in :func:`ilckit.scenarios.peg.peg_in_hole`.
    """
    controller = canonical(controller)
    if not (np.isfinite(latch_scale) and latch_scale > 0):
        raise ConfigError(f"latch_scale = {latch_scale}: give a factor > 0 on the latch's spring and preload")
    robot = get_robot("panda")
    model = NominalModel(robot)
    spec = get_plant("panda", plant)
    mismatch = spec.mismatch(seed)
    simulated = Plant(robot, mismatch=mismatch, scene=fixture_scene(latch_scale), dt=dt, substeps=substeps)
    desired = demonstration(dt)
    closing = cartesian_controller(controller, model, stiffness, damping, dt=dt, **(controller_options or {}))
    q0 = model.inverse_kinematics(desired.position[0], desired.rotation[0], robot.q_home)

    def success(trial: Trial) -> bool:
        return bool(tab_depth(model, trial)[-1] >= LATCH_DEPTH + 0.001)

    parameters = {
        "fixture_xy_m": FIXTURE_XY,
        "socket_top_z_m": TOP_Z,
        "switch_half_extents_m": SWITCH_HALF,
        "switch_mass_kg": SWITCH_MASS,
        "tab_out_m": TAB_OUT,
        "fit_m": FIT,
        "latch_stiffness_N_per_m": LATCH_STIFFNESS * latch_scale,
        "latch_preload_N": LATCH_PRELOAD * latch_scale,
        "latch_overlap_m": LATCH_OVERLAP,
        "latch_depth_m": LATCH_DEPTH,
        "friction": FRICTION,
        "insert_depth_m": INSERT_DEPTH,
        "plant": spec.name,
        "calibrated_on": spec.calibrated_on or "(an estimate)",
        "armature_kg_m2": spec.armature,
        "sigmoid_friction_scale": spec.sigmoid_scale,
        "seed": seed,
    }
    depth = lambda tr: tab_depth(model, tr)  # noqa: E731
    parameters["controller"] = controller
    return Scenario("snap-fit", simulated, closing, desired, success, q0, parameters, depth)
