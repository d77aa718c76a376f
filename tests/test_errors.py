"""Errors by kind: what a user configured is a ConfigError; what failed while running has its own class."""

from __future__ import annotations

import numpy as np
import pytest

import ilckit
from ilckit.control.computed_torque import ComputedTorque
from ilckit.errors import (
    ConfigError,
    DivergenceError,
    IlckitError,
    KinematicsError,
    LogError,
    SolverError,
    TrajectoryError,
)


def test_the_runtime_kinds_are_no_configuration_errors() -> None:
    for kind in (LogError, DivergenceError, KinematicsError, SolverError):
        assert issubclass(kind, IlckitError) and not issubclass(kind, ConfigError)
    assert issubclass(LogError, TrajectoryError)  # a log is a recorded time series: callers of either still catch it


class NaNAt50(ComputedTorque):
    """Computed torque whose command is NaN at sample 50: MuJoCo zeroes it, the trial is worthless."""

    def torque(self, q: np.ndarray, qd: np.ndarray, k: int) -> np.ndarray:
        tau = super().torque(q, qd, k)
        return tau * (np.nan if k == 50 else 1.0)


def test_a_diverged_plant_is_a_divergence_error_not_a_trial(capfd) -> None:
    robot = ilckit.get_robot("ra605")
    plant = ilckit.Plant(robot)
    reference = ilckit.sinusoid_mixture(robot.q_home, 1.5, 1e-3)
    with pytest.raises(DivergenceError, match="non-finite or huge torque command 1 time"):
        ilckit.run_trial(plant, NaNAt50(ilckit.NominalModel(robot)), reference, progress=False)
    capfd.readouterr()  # MuJoCo's own warning line
    trial = ilckit.run_trial(plant, ComputedTorque(ilckit.NominalModel(robot)), reference, progress=False)
    assert np.all(np.isfinite(trial["q"]))  # the next trial resets the plant's warnings


def test_a_damaged_log_is_a_log_error(tmp_path) -> None:
    from ilckit.io.csv_log import read_joint_log

    log = tmp_path / "log.csv"
    rows = ["t,q1,q2,q_des1,q_des2"] + [f"{k * 0.001:.3f},0,0,0,0" for k in range(5)]
    rows[3] = "0.002,nan,0,0,0"
    log.write_text("\n".join(rows) + "\n")
    with pytest.raises(LogError, match="line 4, column .q1.: nan; values must be finite"):
        read_joint_log(log)


class NaNFromTrial(ComputedTorque):
    """Computed torque whose command turns NaN at sample 50 of the ``bad``-th trial (counted by ``start``)."""

    def __init__(self, *args: object, bad: int, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self.trials, self.bad = 0, bad

    def start(self, *args: object, **kwargs: object) -> None:
        self.trials += 1
        super().start(*args, **kwargs)  # type: ignore[arg-type]

    def torque(self, q: np.ndarray, qd: np.ndarray, k: int) -> np.ndarray:
        tau = super().torque(q, qd, k)
        return tau * (np.nan if self.trials == self.bad and k == 50 else 1.0)


def test_a_session_whose_plant_diverges_ends_diverged_with_what_it_learned(tmp_path, capfd) -> None:
    from ilckit.learning import build_law, gains_of

    robot = ilckit.get_robot("ra605")
    controller = NaNFromTrial(ilckit.NominalModel(robot), bad=2)
    law = build_law("ctrl-ilc", {}, gains_of(controller))
    reference = ilckit.sinusoid_mixture(robot.q_home, 1.5, 1e-3)
    session = ilckit.Session(ilckit.Plant(robot), controller, law, reference, out_dir=tmp_path / "run",
                             rules=ilckit.StopRules(max_iterations=4))  # fmt: skip
    result = session.run()
    capfd.readouterr()
    assert len(result.rows) == 1 and result.stop_reason.startswith("diverged: trial 1: the simulated plant diverged")
    lines = (tmp_path / "run" / "summary.jsonl").read_text().splitlines()
    assert len(lines) == 1 and "diverged: trial 1" in lines[0]
    first = NaNFromTrial(ilckit.NominalModel(robot), bad=1)  # trial 0 itself: nothing learned, the error stands
    with pytest.raises(DivergenceError):
        ilckit.Session(ilckit.Plant(robot), first, law, reference).run()
