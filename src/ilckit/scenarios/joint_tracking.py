"""Joint-space tracking on the RA605 (computed-torque + DOB paper, Sec. IV), rebuilt in simulation.

- Trajectory: the paper's test trajectory, per joint a mixture of 4 sinusoids at 0.5, 1, 2
  and 3 Hz (amplitudes 0.06, 0.03, 0.012, 0.006 rad) around the home configuration,
  ramped in and out over 0.5 s, ``DURATION`` = 10 s [the paper gives only "4 frequencies up
  to 3 Hz" and "a small range"; 0.11 rad peak per joint is small for a 0.71 m arm].
- Plant: :func:`ilckit.robots.ra605.typical_mismatch` [masses and inertias within +-20 %,
  rotor inertia within +-20 %, viscous and Coulomb friction the nominal model does not
  have, within +-50 % of class-typical values], 17-bit motor encoders through the gears,
  velocity by backward differences, and white joint-torque noise of ``NOISE`` N m
  (non-repetitive, seeded) [the paper's "non-repetitive components"].
- Controller: the paper's gains (critically damped, wn = 60, 40, 35, 50, 75, 105 rad/s),
  Q_DOB at 15, 15, 8, 15, 30, 30 Hz, robust filters at 20, 13, 20, 10, 13, 13 Hz.
"""

from __future__ import annotations

import dataclasses

from ilckit.control import ComputedTorque, DisturbanceObserver
from ilckit.model import NominalModel
from ilckit.references import JointReference, sinusoid_mixture
from ilckit.robots import get_robot
from ilckit.robots.ra605 import typical_mismatch
from ilckit.sim.plant import Plant

DURATION = 10.0
NOISE = (1.0, 1.0, 0.5, 0.1, 0.1, 0.05)  # [N m], standard deviation per joint


@dataclasses.dataclass
class JointTracking:
    """The pieces of the RA605 experiment; :meth:`plant` and :meth:`controller` build fresh ones."""

    seed: int = 0
    duration: float = DURATION
    dt: float = 1e-3

    def __post_init__(self) -> None:
        self.robot = get_robot("ra605")
        self.model = NominalModel(self.robot)

    @property
    def reference(self) -> JointReference:
        """The test trajectory q_d."""
        return sinusoid_mixture(self.robot.q_home, self.duration, self.dt)

    def plant(self) -> Plant:
        """A fresh plant: the seeded mismatch and a noise stream starting at the seed."""
        mismatch = dataclasses.replace(typical_mismatch(self.seed), torque_noise=NOISE, seed=self.seed)
        return Plant(self.robot, mismatch=mismatch, dt=self.dt)

    def controller(self, dob: bool) -> ComputedTorque:
        """CT + PD with the paper's gains, with or without the paper's DOB."""
        return ComputedTorque(self.model, dob=DisturbanceObserver(dt=self.dt) if dob else None, dt=self.dt)

    def parameters(self) -> dict[str, object]:
        """Every parameter, JSON-ready."""
        return {
            "duration_s": self.duration,
            "torque_noise_Nm": NOISE,
            "seed": self.seed,
            "mismatch": self.plant().mismatch.metadata(),
        }
