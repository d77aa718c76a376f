"""Identification you can trust: known plants recovered, doubtful fits flagged, Q/L refusing them."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import integrate

from ilckit.analysis.identify import FIT_ERROR_LIMIT, SecondOrderFit, fit_second_order, paper_models
from ilckit.errors import ConfigError
from ilckit.learning import QLILC
from ilckit.references import CartesianReference
from ilckit.trial import Trial

DT = 1e-3


def mass_spring_damper(mass: float, damping: float, stiffness: float, u: np.ndarray) -> np.ndarray:
    """m x'' + d x' + k x = k u(t) integrated by an adaptive Runge-Kutta (u held over each sample), sampled every DT."""
    t = np.arange(len(u)) * DT

    def rhs(time: float, state: np.ndarray) -> np.ndarray:
        k = min(int(time / DT + 1e-9), len(u) - 1)
        return np.array([state[1], (stiffness * (u[k] - state[0]) - damping * state[1]) / mass])

    solution = integrate.solve_ivp(rhs, (0, t[-1]), [0.0, 0.0], t_eval=t, rtol=1e-10, atol=1e-12, max_step=DT / 2)
    return solution.y[0]


@pytest.mark.parametrize(("mass", "damping", "stiffness"), [(10.5, 50.0, 150.0), (2.25, 16.7, 15.0), (3.0, 2.0, 40.0)])
def test_a_simulated_mass_spring_damper_is_recovered_within_1_percent(mass, damping, stiffness) -> None:
    u = np.where(np.arange(5001) * DT >= 0.5, 0.05, 0.0)  # a 5 cm step at 0.5 s
    y = mass_spring_damper(mass, damping, stiffness, u)
    fit = fit_second_order(u, y, DT, fit_gain=True)
    wn, delta = np.sqrt(stiffness / mass), damping / (2 * np.sqrt(stiffness * mass))
    assert fit.wn == pytest.approx(wn, rel=0.01) and fit.delta == pytest.approx(delta, rel=0.01)
    assert fit.gain == pytest.approx(1.0, rel=0.01)
    assert fit.fit_error < 0.01 and not fit.flagged and fit.problem() == ""


def test_a_first_order_response_is_flagged_with_delta_at_its_bound() -> None:
    t = np.arange(4001) * DT
    u = np.where(t >= 0.5, 1.0, 0.0)
    y = np.where(t >= 0.5, 1 - np.exp(-(t - 0.5) / 0.8), 0.0)  # a lag: no second-order mode to determine
    fit = fit_second_order(u, y, DT, fit_gain=True)
    assert fit.flagged and "delta" in fit.at_bound and "delta at its bound" in fit.problem()


def test_a_response_the_model_cannot_follow_is_flagged_by_its_fit_error() -> None:
    t = np.arange(4001) * DT
    u = np.where(t >= 0.5, 1.0, 0.0)
    # two well separated modes of equal weight: no single second-order model explains them
    fast = np.where(t >= 0.5, 1 - np.exp(-(t - 0.5) * 40) * np.cos(30 * (t - 0.5)), 0.0)
    slow = np.where(t >= 0.5, 1 - np.exp(-(t - 0.5) * 0.3) * np.cos(3 * (t - 0.5)), 0.0)
    fit = fit_second_order(u, 0.5 * fast + 0.5 * slow, DT, fit_gain=True)
    assert fit.fit_error > FIT_ERROR_LIMIT and fit.flagged and "fit error" in fit.problem()


def test_an_unexcited_dof_says_so_and_json_lists_read_back() -> None:
    fit = fit_second_order(np.zeros(100), np.zeros(100), DT)
    assert not fit.excited and "did not move" in fit.problem()
    again = SecondOrderFit(3.0, 0.7, 1.0, 0.02, True, ["delta"])  # a JSON list
    assert again.at_bound == ("delta",) and again.flagged


def _trial_with_flagged_x() -> Trial:
    """A Cartesian trial whose x response is a pure lag (flagged) and whose other DOFs follow exactly."""
    t = np.arange(3001) * DT
    step = np.where(t >= 0.5, 0.05, 0.0)
    cmd = np.zeros((len(t), 7))
    cmd[:, 6] = 1.0
    cmd[:, :3] = [0.5, 0.0, 0.3]
    cmd[:, 0] += step
    cmd[:, 1] += step
    pose = cmd.copy()
    pose[:, 0] = 0.5 + np.where(t >= 0.5, 0.05 * (1 - np.exp(-(t - 0.5) / 0.8)), 0.0)
    pose[:, 1] = cmd[:, 1] - step + mass_spring_damper(10.5, 50.0, 150.0, step)
    ref = CartesianReference(t, cmd[:, :3], np.repeat(np.eye(3)[None], len(t), 0))
    return Trial(
        {"t": t, "pose": pose, "cmd_pose": cmd, "ref_pose": cmd, "cmd_wrench": np.zeros((len(t), 6))},
        {"dt": DT, "reference": ref.__class__.__name__},
    )


def test_ql_ilc_refuses_a_flagged_model_naming_each_dof() -> None:
    trial = _trial_with_flagged_x()
    with pytest.raises(ConfigError) as error:
        QLILC().update(trial)
    message = str(error.value)
    assert "x: delta at its bound" in message and "rx: the input did not move it" in message
    assert "(y:" not in message and "; y:" not in message  # the y fit is good
    assert "model 'paper'" in message and "'identified+paper'" in message


def test_ql_ilc_uses_the_papers_model_only_when_asked_by_name() -> None:
    trial = _trial_with_flagged_x()
    mixed = QLILC(model="identified+paper")
    correction = mixed.update(trial)
    assert correction.info["paper_model_for"] == ["x", "z", "rx", "ry", "rz"]
    assert mixed.fits[1].wn == pytest.approx(np.sqrt(150 / 10.5), rel=0.01)  # y: identified
    assert (mixed.fits[0].wn, mixed.fits[0].delta) == (3.78, 0.64)  # x: the paper's
    assert mixed.settings()["paper_model_for"] == ["x", "z", "rx", "ry", "rz"]
    paper = QLILC(model="paper")
    assert [(f.wn, f.delta) for f in paper.fits] == [(f.wn, f.delta) for f in paper_models()]
    assert "paper_model_for" not in paper.update(trial).info
    with pytest.raises(ConfigError, match="model = 'guess'"):
        QLILC(model="guess")
    with pytest.raises(ConfigError, match="x: delta at its bound"):
        QLILC(fits=[SecondOrderFit(3.0, 20.0, 1.0, 0.01, True, ("delta",))] + paper_models()[1:])
