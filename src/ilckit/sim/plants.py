"""Named plants of the built-in robots: what the simulated robot is, calibrated or estimated.

A :class:`PlantSpec` says how the "real" robot differs from the controller's nominal
model: rotor inertia as the joint-torque interface presents it, joint friction, link
mass and inertia errors (drawn from a seed), non-repetitive torque noise, and the
friction estimate F0 that a computed-torque controller knows. Every scenario, sweep,
reproduction and ``ilckit calibrate`` takes one by name:

- ``calibrated`` (the default): the parameters ``ilckit calibrate ROBOT --fit`` chose on
  a paper's measurement of the uncontrolled or feedback-only robot (the IRLC paper's
  identified G_c; the CT and CT+DOB rows of the DOB paper's Table 1). What each value
  is and why it is plausible is in :data:`BUILTIN`.
- ``estimate``: the earlier guesses (rotor inertia 0.3 / 0.1 kg m^2 on the Panda; on
  the RA605 class-typical friction that the controller does not know at all), kept so
  both can be compared.
- the path of a JSON file that ``ilckit calibrate --fit`` wrote.

The learning results (iterations to success, the ILC rows of Table 1) are never part of
a calibration: they are what the calibrated plants predict.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ilckit.errors import ConfigError
from ilckit.robots.ra605 import ARMATURE, FRICTION_ESTIMATE
from ilckit.sim.calibrated import CALIBRATED
from ilckit.sim.mismatch import Mismatch
from ilckit.sim.plant_spec import PlantSpec


def _estimates() -> dict[tuple[str, str], PlantSpec]:
    panda = PlantSpec(
        robot="panda", name="estimate", armature=(0.3, 0.3, 0.3, 0.3, 0.1, 0.1), mass_spread=0.1, sigmoid_scale=1.0,
        notes="earlier guess: rotor inertia 0.3 kg m^2 on joints 1-4 and 0.1 on 5-6 (N^2 Jm, not public), Gaz et al.'s "
        "sigmoid friction, link masses and inertias within +-10 %",
    )  # fmt: skip
    noise = (1.0, 1.0, 0.5, 0.1, 0.1, 0.05)
    ra = PlantSpec(
        robot="ra605", name="estimate", armature=tuple(ARMATURE), mass_spread=0.2, armature_spread=0.2,
        viscous=tuple(FRICTION_ESTIMATE["viscous"]), coulomb=tuple(FRICTION_ESTIMATE["coulomb"]),
        friction_spread=0.5, torque_noise=noise,
        notes="earlier guess: class-typical friction within +-50 % that the controller does not know (no F0), masses "
        "and rotor inertia within +-20 %, white torque noise",
    )  # fmt: skip
    return {("panda", "estimate"): panda, ("ra605", "estimate"): ra}


def builtin() -> dict[tuple[str, str], PlantSpec]:
    """Every built-in plant by (robot, name)."""
    return {**_estimates(), **{(spec.robot, spec.name): spec for spec in CALIBRATED}}


def get_plant(robot: str, plant: str | PlantSpec = "calibrated") -> PlantSpec:
    """A named plant of ``robot``, a :class:`PlantSpec`, or one read from a JSON file's path.

    Raises:
        ConfigError: No such plant, or a file's plant is of another robot.
    """
    if isinstance(plant, PlantSpec):
        spec = plant
    else:
        table = builtin()
        if (robot, plant) in table:
            return table[(robot, plant)]
        if not (plant.endswith(".json") or Path(plant).is_file()):
            names = sorted(n for r, n in table if r == robot)
            if not names:
                raise ConfigError(f"named plants exist for panda and ra605, not for '{robot}'")
            raise ConfigError(f"--plant '{plant}' is not a plant of {robot} ({', '.join(names)}) nor a plant file")
        spec = PlantSpec.load(plant)
    if spec.robot != robot:
        raise ConfigError(f"--plant '{spec.name}' is a plant of {spec.robot}, not of {robot}")
    return spec


def seven_joint(mismatch: Mismatch) -> Mismatch:
    """A Panda plant's mismatch for ``panda7``: the same links and joints 1-6, joint 7 added as the nominal one.

    Joint 7 has no rotor inertia, friction, noise or offset beyond the model's (the calibrations
    are on the 6-joint arm, which holds joint 7 locked; nothing measured says more about it).
    """

    def pad(value, joint7: float = 0.0):  # type: ignore[no-untyped-def]
        if value is None:
            return value
        values = (float(value),) * 6 if np.ndim(value) == 0 else tuple(value)[:6]
        return (*values, joint7)

    sigmoid = mismatch.sigmoid_friction
    if sigmoid is not None:
        sigmoid = {k: (*tuple(v)[:6], 0.0 if k == "phi1" else 1.0) for k, v in sigmoid.items()}
    return dataclasses.replace(
        mismatch, armature=pad(mismatch.armature), viscous=pad(mismatch.viscous), coulomb=pad(mismatch.coulomb),
        sigmoid_friction=sigmoid, torque_noise=pad(mismatch.torque_noise), torque_offset=pad(mismatch.torque_offset),
        # joint 7's cut-off is arbitrary (its noise is zero) but must be > 0
        noise_bandwidth=None if mismatch.noise_bandwidth is None else pad(mismatch.noise_bandwidth, 1.0),
    )  # fmt: skip
