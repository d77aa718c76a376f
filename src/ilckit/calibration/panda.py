"""The IRLC paper's measurement on the simulated Panda: G_c per DOF under the paper's impedance.

The paper identified G_c(s) = wn^2 / (s^2 + 2 delta wn s + wn^2) (eq. 38) from the
reference to the pose of its Panda under K 150 N/m, D 50 N s/m (translation) and
15 N m/rad, 10 N m s/rad (rotation): wn 3.78 rad/s, delta 0.64 (position) and 2.58 rad/s,
1.44 (orientation), "from the Cartesian impedance behavior of the robot ... during the initial
execution of the peg-insertion task". :func:`identify` runs that measurement on a plant, by one
of two protocols:

- ``initial-trial`` (the paper's, the default): the first trial of the peg-in-hole task on the
  plant and seed, identified by :func:`ilckit.analysis.identify.identify_trial` (per DOF and
  pooled per group, before the first contact). The paper reports one model per group, so its
  targets are the pooled models (:data:`TOLERANCE`); per-DOF fits are reported, not targets.
- ``step`` (a diagnostic), described below:

- Pose: the insertion pose in free space, the peg's tip 15 mm above the hole's top face
  with the hand pointing down (configuration by inverse kinematics from the robot's home),
  because that is where the learning acts on the peg-in-hole and the snap-fit.
- Excitation: one DOF at a time, a step of the impedance reference of ``STEP_POSITION`` =
  5 cm or ``STEP_ROTATION`` = 0.15 rad at 0.5 s, held for ``RESPONSE`` = 4.5 s (about four
  of the slowest time constants the paper's models have). The other five DOFs' references
  are held, so their stiffness holds them; their motion through the arm's coupled inertia
  is recorded as ``coupling``. A step excites every frequency the model has; its size is
  the task's own scale (the approach moves the tool by 5-12 cm), large enough that joint
  friction (below 1.3 N m per joint) does not dominate the 7.5 N / 2.25 N m spring force.
- Fit: :func:`ilckit.analysis.identify.fit_second_order` with a free static gain, from the
  commanded to the measured pose of that DOF; its fit error and bounds flag a model the
  data did not determine.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ilckit.analysis.identify import (
    GROUPS,
    PAPER_GC,
    SecondOrderFit,
    fit_pooled,
    fit_row,
    fit_second_order,
    identify_trial,
)
from ilckit.geometry import DOFS, pose_error_series
from ilckit.sim.plants import PlantSpec
from ilckit.trial import CMD_POSE, POSE

STEP_POSITION = 0.05  # [m]
STEP_ROTATION = 0.15  # [rad]
HOLD = 0.5  # [s] before the step
RESPONSE = 4.5  # [s] after it
#: Tolerances of a calibrated Panda, relative to the paper's wn and delta: position DOFs, orientation DOFs
#: [the paper gives one orientation model for three axes that differ on the robot].
TOLERANCE = (0.10, 0.25)
#: The identification protocols: the paper's (the task's first trial) and the step experiment (a diagnostic).
PROTOCOLS = ("initial-trial", "step")


@dataclasses.dataclass(frozen=True)
class Identification:
    """The identified G_c of each DOF of one plant.

    Attributes:
        fits: Per DOF x, y, z, rx, ry, rz.
        coupling: Largest motion of each other DOF per unit step, (6, 6) (row: stepped DOF); the step protocol's.
        pose: The TCP position of the experiment [m] (its start for the initial trial).
        q: Its joint configuration [rad].
        pooled: One model per group (``translation``, ``rotation``) over the group's excited DOFs.
        protocol: ``initial-trial`` or ``step``.
        window: The fitted span of the initial trial [s] (before its first contact); None for the steps.
    """

    fits: list[SecondOrderFit]
    coupling: np.ndarray | None
    pose: np.ndarray
    q: np.ndarray
    pooled: dict[str, SecondOrderFit] = dataclasses.field(default_factory=dict)
    protocol: str = "step"
    window: tuple[float, float] | None = None

    def rows(self) -> list[dict[str, object]]:
        """The JSON contract of ``ilckit calibrate panda``: ``{dof, wn, delta, gain, fit_error, flagged}`` per DOF."""
        return [{"dof": d, **fit_row(f)} for d, f in zip(DOFS, self.fits, strict=True)]

    def pooled_rows(self) -> dict[str, dict[str, object]]:
        """``ilckit calibrate panda --json``'s ``pooled``: per group its fit, the paper's model and the tolerance."""
        return {
            group: {
                **fit_row(f), "paper": {"wn": PAPER_GC[i][0], "delta": PAPER_GC[i][1]}, "tolerance": TOLERANCE[i],
                "within_tolerance": bool(np.all(self.pooled_errors()[i] <= 1.0) and not f.flagged),
            }
            for i, (group, f) in enumerate(self.pooled.items())
        }  # fmt: skip

    def errors(self) -> np.ndarray:
        """|value / paper - 1| of (wn, delta) per DOF over its tolerance, (6, 2); <= 1 is within it."""
        return relative_errors([(f.wn, f.delta) for f in self.fits])

    def pooled_errors(self) -> np.ndarray:
        """|value / paper - 1| of (wn, delta) per group over its tolerance, (2, 2); <= 1 is within it."""
        fits = [self.pooled["translation"], self.pooled["rotation"]]
        return np.array([
            [abs(f.wn / PAPER_GC[i][0] - 1) / TOLERANCE[i], abs(f.delta / PAPER_GC[i][1] - 1) / TOLERANCE[i]]
            for i, f in enumerate(fits)
        ])  # fmt: skip

    def within_tolerance(self) -> bool:
        """The targets met: within :data:`TOLERANCE` of the paper's values, unflagged.

        The initial trial's targets are its pooled models; the step protocol's, every DOF.
        """
        if self.protocol == "initial-trial":
            return bool(np.all(self.pooled_errors() <= 1.0) and not any(f.flagged for f in self.pooled.values()))
        return bool(np.all(self.errors() <= 1.0) and not any(f.flagged for f in self.fits))


def paper_rows() -> list[dict[str, object]]:
    """The paper's identified models in the shape of :meth:`Identification.rows`."""
    return [
        {"dof": d, "wn": PAPER_GC[i >= 3][0], "delta": PAPER_GC[i >= 3][1], "gain": 1.0} for i, d in enumerate(DOFS)
    ]


def relative_errors(values: list[tuple[float, float]]) -> np.ndarray:
    """Relative distance of (wn, delta) per DOF to the paper's, over the DOF's tolerance, (6, 2)."""
    out = np.empty((6, 2))
    for i, (wn, delta) in enumerate(values):
        (wn_p, delta_p), tol = PAPER_GC[i >= 3], TOLERANCE[i >= 3]
        out[i] = abs(wn / wn_p - 1) / tol, abs(delta / delta_p - 1) / tol
    return out


def experiment_pose() -> tuple[np.ndarray, np.ndarray]:
    """TCP position [m] and rotation of the experiment: 15 mm above the hole, the hand pointing down."""
    from ilckit.scenarios.peg import DOWN, HOLE_XY, PEG_TIP, TOP_Z

    return np.array([HOLE_XY[0], HOLE_XY[1], TOP_Z + 0.015 + PEG_TIP]), DOWN.copy()


def step_reference(dof: int, dt: float = 1e-3):  # type: ignore[no-untyped-def]
    """The experiment's reference for one DOF: hold, step, hold (see the module docstring)."""
    from ilckit.geometry import so3_exp
    from ilckit.references import CartesianReference

    position, rotation = experiment_pose()
    t = np.arange(int(round((HOLD + RESPONSE) / dt)) + 1) * dt
    on = t >= HOLD - 1e-12
    positions = np.tile(position, (len(t), 1))
    rotations = np.repeat(rotation[None], len(t), 0)
    if dof < 3:
        positions[on, dof] += STEP_POSITION
    else:
        axis = np.zeros(3)
        axis[dof - 3] = STEP_ROTATION
        rotations[on] = so3_exp(axis) @ rotation
    return CartesianReference(t, positions, rotations)


def identify(spec: PlantSpec | str = "calibrated", *, seed: int = 0, progress=None, protocol: str = "initial-trial"):  # type: ignore[no-untyped-def]
    """Run the paper's identification on a Panda plant (see the module docstring).

    Args:
        spec: The plant, by name, file or :class:`PlantSpec`.
        seed: The plant's seed (mass draws, noise).
        progress: Called with the number of steps done (6 for the step protocol, 1 for the initial trial).
        protocol: ``initial-trial`` (the paper's) or ``step`` (:data:`PROTOCOLS`).

    Returns:
        An :class:`Identification`.
    """
    if protocol not in PROTOCOLS:
        raise ValueError(f"protocol {protocol!r}: choose one of {', '.join(PROTOCOLS)}")
    if protocol == "initial-trial":
        return identify_initial_trial(spec, seed=seed, progress=progress)
    from ilckit.control import CartesianImpedance
    from ilckit.model import NominalModel
    from ilckit.robots import get_robot
    from ilckit.runner import run_trial
    from ilckit.sim.plant import Plant
    from ilckit.sim.plants import get_plant

    spec = get_plant("panda", spec)
    robot = get_robot("panda")
    model = NominalModel(robot)
    plant = Plant(robot, mismatch=spec.mismatch(seed))
    controller = CartesianImpedance(model)  # the paper's K and D
    position, rotation = experiment_pose()
    q0 = model.inverse_kinematics(position, rotation, robot.q_home)
    fits, coupling, pairs = [], np.zeros((6, 6)), []
    for dof in range(6):
        trial = run_trial(plant, controller, step_reference(dof), q0=q0, progress=False)
        start = np.tile(trial[CMD_POSE][:1], (len(trial.t), 1))
        u = pose_error_series(trial[CMD_POSE], start)[:, dof]
        y = pose_error_series(trial[POSE], start)
        amplitude = STEP_POSITION if dof < 3 else STEP_ROTATION
        coupling[dof] = np.abs(y - y[0]).max(axis=0) / amplitude
        fits.append(fit_second_order(u, y[:, dof], trial.dt, fit_gain=True, fallback=PAPER_GC[dof >= 3]))
        pairs.append((u, y[:, dof]))
        if progress is not None:
            progress(dof + 1)
    pooled = {
        group: fit_pooled([pairs[i] for i in dofs], plant.dt, fit_gain=True, fallback=PAPER_GC[dofs[0] >= 3])
        for group, dofs in GROUPS.items()
    }
    return Identification(fits, coupling, position, q0, pooled, "step")


def identify_initial_trial(spec: PlantSpec | str = "calibrated", *, seed: int = 0, progress=None) -> Identification:  # type: ignore[no-untyped-def]
    """The paper's protocol: the first peg-in-hole trial on the plant and seed, identified before its first contact."""
    from ilckit.runner import run_trial
    from ilckit.scenarios.peg import peg_in_hole

    scenario = peg_in_hole(seed=seed, plant=spec)
    trial = run_trial(scenario.plant, scenario.controller, scenario.desired, q0=scenario.q0, progress=False)
    ident = identify_trial(trial)
    if progress is not None:
        progress(1)
    start = np.asarray(trial[POSE][0, :3])
    return Identification(
        list(ident.fits), None, start, np.asarray(scenario.q0), dict(ident.pooled), "initial-trial", ident.window
    )


#: The searched Panda parameters, bounds with their reasons:
#: - rotor inertia per joint as the joint-torque interface presents it, 0 to 0.3 kg m^2 [a torque-controlled
#:   Franka closes a loop on its link-side torque sensors that hides most of N^2 Jm; 0.3 is the largest
#:   estimate for joints 1-4 used before, which made the Cartesian inertia twice the URDF's];
#: - the scale of Gaz et al.'s sigmoid friction on joints 1-4 and on the wrist joints 5-6, 0 to 1.5 each
#:   [their identified levels, up to 50 % more for a robot with more wear, down to none for a robot
#:   whose own friction compensation is perfect; the wrist's smaller drives apart from the arm's].
#: Link masses and inertias are drawn within +-``MASS_SPREAD`` [the accuracy of an identified model]:
#: a gravity error acts as a spring of either sign in the identification and is not fitted.
MASS_SPREAD = 0.05


def fit_parameters() -> list:  # type: ignore[type-arg]
    """The parameters ``ilckit calibrate panda --fit`` searches, starting from the URDF's robot."""
    from ilckit.calibration.search import Parameter

    joints = [Parameter(f"armature_{j}", "kg m^2", 0.0, 0.3, 0.05) for j in range(1, 7)]
    return [*joints, Parameter("sigmoid_arm", "-", 0.0, 1.5, 0.5), Parameter("sigmoid_wrist", "-", 0.0, 1.5, 0.5)]


def spec_from(point: dict[str, float], name: str = "fitted") -> PlantSpec:
    """The Panda plant of a search point."""
    armature = tuple(point[f"armature_{j}"] for j in range(1, 7))
    scale = (point["sigmoid_arm"],) * 4 + (point["sigmoid_wrist"],) * 2
    return PlantSpec(
        robot="panda", name=name, armature=armature, mass_spread=MASS_SPREAD, sigmoid_scale=scale,
        calibrated_on="IRLC paper, identified G_c (eq. 38) under K 150 / D 50 and 15 / 10",
        notes="fitted by ilckit calibrate panda --fit",
    )  # fmt: skip


def objective(point: dict[str, float]) -> tuple[float, dict[str, object]]:
    """Sum of squared relative errors over their tolerances, plus 4 per flagged fit; details for the log."""
    ident = identify(spec_from(point), protocol="step")  # the plant was fitted to the step protocol (README)
    errors = ident.errors()
    flagged = sum(f.flagged for f in ident.fits)
    details: dict[str, object] = {}
    for d, f in zip(DOFS, ident.fits, strict=True):
        details[f"{d}_wn"], details[f"{d}_delta"] = round(f.wn, 4), round(f.delta, 4)
    details["flagged"] = flagged
    return float(np.sum(np.minimum(errors, 10.0) ** 2) + 4.0 * flagged), details
