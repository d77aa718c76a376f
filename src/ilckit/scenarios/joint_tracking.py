"""Joint-space tracking on the RA605 (computed-torque + DOB paper, Sec. IV), rebuilt in simulation.

- Trajectory: the paper's test trajectory, per joint a mixture of 4 sinusoids at 0.5, 1, 2
  and 3 Hz (amplitudes 0.06, 0.03, 0.012, 0.006 rad) around the home configuration,
  ramped in and out over 0.5 s, ``DURATION`` = 10 s [the paper gives only "4 frequencies up
  to 3 Hz" and "a small range"; 0.11 rad peak per joint is small for a 0.71 m arm].
- Plant: a named plant of :mod:`ilckit.sim.plants`, ``calibrated`` by default [calibrated
  on the CT and CT+DOB rows of Table 1: class-typical friction of which the controller's
  F0 knows a fitted share, link masses and inertias and rotor inertia drawn from the seed,
  non-repetitive joint-torque noise of a fitted level and bandwidth]; ``estimate`` is the
  earlier guess [friction within +-50 % that the nominal model does not have at all,
  masses within +-20 %, white torque noise of 1, 1, 0.5, 0.1, 0.1, 0.05 N m]. 17-bit motor encoders through
  the gears, velocity by backward differences.
- Controller: the paper's gains (critically damped, wn = 60, 40, 35, 50, 75, 105 rad/s),
  Q_DOB at 15, 15, 8, 15, 30, 30 Hz, robust filters at 20, 13, 20, 10, 13, 13 Hz.
"""

from __future__ import annotations

import numpy as np

from ilckit.analysis.metrics import error_summary
from ilckit.control import ComputedTorque, DisturbanceObserver
from ilckit.model import NominalModel
from ilckit.references import JointReference, sinusoid_mixture
from ilckit.robots import get_robot
from ilckit.scenarios.base import Scenario
from ilckit.sim.plant import Plant
from ilckit.sim.plants import PlantSpec, get_plant

DURATION = 10.0


class JointTracking:
    """The pieces of the RA605 experiment; :meth:`plant` and :meth:`controller` build fresh ones.

    Args:
        seed: Plant seed (mass and rotor-inertia draws, noise stream).
        duration: Trial length [s].
        dt: Control period [s].
        plant: A named plant of :mod:`ilckit.sim.plants`, a file, or a :class:`PlantSpec`.
    """

    def __init__(
        self, seed: int = 0, duration: float = DURATION, dt: float = 1e-3, *, plant: PlantSpec | str = "calibrated"
    ) -> None:
        self.seed, self.duration, self.dt = seed, duration, dt
        self.plant_spec: PlantSpec = get_plant("ra605", plant)
        self.robot = get_robot("ra605")
        self.model = NominalModel(self.robot)

    @property
    def reference(self) -> JointReference:
        """The test trajectory q_d."""
        return sinusoid_mixture(self.robot.q_home, self.duration, self.dt)

    def plant(self) -> Plant:
        """A fresh plant: the seeded mismatch and a noise stream starting at the seed."""
        return Plant(self.robot, mismatch=self.plant_spec.mismatch(self.seed), dt=self.dt)

    def controller(self, dob: bool) -> ComputedTorque:
        """CT + PD with the paper's gains and the plant's friction estimate F0, with or without the paper's DOB."""
        dob_ = DisturbanceObserver(dt=self.dt) if dob else None
        friction = self.plant_spec.nominal_friction
        return ComputedTorque(self.model, dob=dob_, friction=friction, dt=self.dt)

    def parameters(self) -> dict[str, object]:
        """Every parameter, JSON-ready."""
        return {
            "duration_s": self.duration,
            "plant": self.plant_spec.name,
            "calibrated_on": self.plant_spec.calibrated_on,
            "torque_noise_Nm": self.plant_spec.torque_noise,
            "noise_bandwidth_Hz": self.plant_spec.noise_bandwidth,
            "nominal_friction_F0": self.plant_spec.nominal_friction,
            "seed": self.seed,
            "mismatch": self.plant().mismatch.metadata(),
        }


def joint_tracking(
    *, seed: int = 0, plant: PlantSpec | str = "calibrated", dt: float = 1e-3, duration: float = DURATION,
    dob: bool = True, success_rms_mrad: float,
) -> Scenario:  # fmt: skip
    """The RA605 experiment as a scenario: CT + PD (+ the paper's DOB), success at an RMS error norm [mrad].

    ``success_rms_mrad``: the paper has no task predicate; its default is the scenario entry's
    (:data:`ilckit.scenarios.registry.JOINT_SUCCESS_RMS_MRAD`).
    """
    task = JointTracking(seed, duration, dt, plant=plant)
    tolerance = success_rms_mrad / 1000

    def success(trial: object) -> bool:
        return bool(np.linalg.norm(error_summary(trial)["rms"]) <= tolerance)  # type: ignore[arg-type]

    parameters = {**task.parameters(), "dob": dob, "success_rms_mrad": success_rms_mrad}
    return Scenario("joint-tracking", task.plant(), task.controller(dob), task.reference, success, None, parameters)
