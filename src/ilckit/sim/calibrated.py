"""The calibrated built-in plants, written from ``ilckit calibrate ROBOT --fit`` (see :mod:`ilckit.sim.plants`).

Regenerate after a new search: the values below are its best point, rounded to 6 digits.
"""

from __future__ import annotations

from ilckit.sim.plant_spec import PlantSpec

PANDA = PlantSpec(
    robot="panda",
    name="calibrated",
    armature=(0.0, 0.190625, 0.0, 0.0, 0.3, 0.3),
    mass_spread=0.05,
    sigmoid_scale=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    calibrated_on="IRLC paper, identified G_c (eq. 38) under K 150 / D 50 and 15 / 10",
    notes=(
        "Fitted by `ilckit calibrate panda --fit` (compass search, seed 0) to the paper's identified G_c. "
        "Presented rotor inertia on joints 2, 5 and 6 [kg m^2] within the 0-0.3 bound, none on 1, 3, 4; no joint "
        "friction (the search drove Gaz et al.'s sigmoid friction to zero: with it the steps' fits are first-order "
        "and flagged; the paper's delta 0.64 in translation is a friction-free spring-damper's); masses +-5 %."
    ),
)

RA605 = PlantSpec(
    robot="ra605",
    name="calibrated",
    armature=(0.35, 0.35, 0.15, 0.03, 0.025, 0.012),
    mass_spread=0.0,
    armature_spread=0.2,
    viscous=(5.0, 5.0, 3.0, 0.8, 0.6, 0.4),
    coulomb=(12.0, 12.0, 8.0, 1.5, 1.2, 0.8),
    nominal_friction=(
        (5.640625, 5.640625, 3.24375, 0.94, 0.705, 0.41375),
        (13.5375, 13.5375, 8.65, 1.7625, 1.41, 0.8275),
    ),
    torque_noise=(0.65625, 3.0, 1.15625, 0.0, 0.38125, 0.30625),
    noise_bandwidth=(7.625, 20.0, 1.0, 13.8125, 16.90625, 10.71875),
    calibrated_on="DOB paper, Table 1, CT and CT+DOB rows (RMS and MAX per joint)",
    notes=(
        "Fitted by `ilckit calibrate ra605 --fit` (compass search, seed 0) to Table 1's CT and CT+DOB rows. "
        "Plant friction: the class-typical estimate; the controller's F0 knows 1.0-1.2 of it per joint; "
        "non-repetitive torque noise of 0-6 N m (joints 1-3), 0-1.2 N m (4-6) low-passed at 1-100 Hz per joint; "
        "rotor inertia within +-20 % by seed."
    ),
)

CALIBRATED: tuple[PlantSpec, ...] = (PANDA, RA605)
