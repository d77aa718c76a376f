"""The DOB paper's feedback-only measurement on the simulated RA605: Table 1's CT and CT+DOB rows.

:func:`table_rows` runs the paper's test trajectory (:mod:`ilckit.scenarios.joint_tracking`)
under computed torque + PD with the paper's gains, without and with the paper's DOB, and
returns the RMS and maximum joint error of each, in degrees. These two rows measure the
robot and its uncertainty under feedback alone: the residual of what the nominal model
and its friction estimate F0 miss, and the non-repetitive disturbance. The ILC rows and
Fig. 7 are learning results and are never used here: they are the calibrated plant's
predictions.
"""

from __future__ import annotations

import numpy as np

from ilckit.sim.plants import PlantSpec

ROWS = ("CT", "CT+DOB")
#: A calibrated RA605 reproduces every CT and CT+DOB number of Table 1 within this factor.
FACTOR = 1.5


def paper_rows() -> dict[str, dict[str, list[float]]]:
    """The CT and CT+DOB rows of the DOB paper's Table 1 [deg]."""
    from ilckit.papers.dob import PAPER_TABLE1

    return {row: {"rms_deg": PAPER_TABLE1[row]["rms_deg"], "max_deg": PAPER_TABLE1[row]["max_deg"]} for row in ROWS}


def table_rows(
    spec: PlantSpec | str = "calibrated", *, seed: int = 0, duration: float | None = None
) -> dict[str, dict[str, list[float]]]:
    """RMS and maximum joint error [deg] of CT and CT+DOB on a plant: ``{"CT": {"rms_deg", "max_deg"}, ...}``."""
    from ilckit.papers.dob import table_row
    from ilckit.runner import run_trial
    from ilckit.scenarios.joint_tracking import JointTracking

    setup = JointTracking(seed=seed, plant=spec) if duration is None else JointTracking(seed, duration, plant=spec)
    rows = {}
    for name, dob in zip(ROWS, (False, True), strict=True):
        rows[name] = table_row(run_trial(setup.plant(), setup.controller(dob), setup.reference, progress=False))
    return rows


def ratios(rows: dict[str, dict[str, list[float]]]) -> np.ndarray:
    """Ilckit / paper for the 24 numbers, (2 rows, 2 metrics, 6 joints)."""
    paper = paper_rows()
    return np.array([[np.divide(rows[r][m], paper[r][m]) for m in ("rms_deg", "max_deg")] for r in ROWS])


def within_factor(rows: dict[str, dict[str, list[float]]], factor: float = FACTOR) -> bool:
    """Every one of the 24 numbers within ``factor`` of the paper's."""
    r = ratios(rows)
    return bool(np.all((r <= factor) & (r >= 1 / factor)))


#: The searched RA605 parameters, bounds with their reasons:
#: - ``f0_J``: the controller's friction estimate F0 as a fraction of the plant's friction, 0 to 1.5
#:   [0: no estimate, as before; 1: exact; ROBOT_DATA's spread: friction off by +-50 %];
#: - ``noise_J``: non-repetitive joint-torque noise [N m], 0 to 6 on joints 1-3 and 0 to 1.2 on 4-6
#:   [up to half the class's Coulomb friction, 2 % of the rated torque: drive current ripple, cable forces];
#: - ``noise_hz_J``: its bandwidth per joint, 1 to 100 Hz [slow drifts to drive and structure noise];
#: - ``mass_spread``: link mass and inertia errors, drawn within +-0 to 30 % [ROBOT_DATA: +-10-30 %].
NOISE_BOUNDS = (6.0, 6.0, 6.0, 1.2, 1.2, 1.2)


def fit_parameters() -> list:  # type: ignore[type-arg]
    """The parameters ``ilckit calibrate ra605 --fit`` searches."""
    from ilckit.calibration.search import Parameter

    f0 = [Parameter(f"f0_{j}", "-", 0.0, 1.5, 0.8) for j in range(1, 7)]
    noise = [Parameter(f"noise_{j}", "N m", 0.0, NOISE_BOUNDS[j - 1], NOISE_BOUNDS[j - 1] / 6) for j in range(1, 7)]
    bands = [Parameter(f"noise_hz_{j}", "Hz", 1.0, 100.0, 20.0) for j in range(1, 7)]
    return [*f0, *noise, *bands, Parameter("mass_spread", "-", 0.0, 0.3, 0.1)]


def spec_from(point: dict[str, float], name: str = "fitted") -> PlantSpec:
    """The RA605 plant of a search point: the class-typical friction, of which the controller knows ``f0_J``."""
    from ilckit.robots.ra605 import ARMATURE, FRICTION_ESTIMATE

    viscous, coulomb = FRICTION_ESTIMATE["viscous"], FRICTION_ESTIMATE["coulomb"]
    f0 = np.array([point[f"f0_{j}"] for j in range(1, 7)])
    return PlantSpec(
        robot="ra605", name=name, armature=tuple(ARMATURE), mass_spread=point["mass_spread"],
        armature_spread=0.2, viscous=tuple(viscous), coulomb=tuple(coulomb), friction_spread=0.0,
        nominal_friction=(tuple(f0 * viscous), tuple(f0 * coulomb)),
        torque_noise=tuple(point[f"noise_{j}"] for j in range(1, 7)),
        noise_bandwidth=tuple(point[f"noise_hz_{j}"] for j in range(1, 7)),
        calibrated_on="DOB paper, Table 1, CT and CT+DOB rows (RMS and MAX per joint)",
        notes="fitted by ilckit calibrate ra605 --fit",
    )  # fmt: skip


def objective(point: dict[str, float]) -> tuple[float, dict[str, object]]:
    """Sum over the 24 numbers of (log ratio / log 1.5)^2; the ratios for the log."""
    r = ratios(table_rows(spec_from(point)))
    scaled = np.log(r) / np.log(FACTOR)
    details = {
        f"{row}_{metric}_{j + 1}": round(float(r[a, b, j]), 3)
        for a, row in enumerate(ROWS)
        for b, metric in enumerate(("rms", "max"))
        for j in range(6)
    }
    return float(np.sum(scaled**2) + 10.0 * np.sum(np.maximum(np.abs(scaled) - 1.0, 0.0) ** 2)), details
