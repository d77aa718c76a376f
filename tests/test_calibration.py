"""ilckit calibrate: the papers' feedback-only measurements on the built-in plants, and the search behind them."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ilckit import cli
from ilckit.calibration import panda, ra605
from ilckit.calibration.search import Parameter, compass_search


def test_compass_search_finds_a_bounded_quadratics_minimum_and_logs_every_point(tmp_path) -> None:
    def objective(point):  # minimum at (0.3, 0.8); the box cuts y at 0.7
        return (point["x"] - 0.3) ** 2 + 4 * (point["y"] - 0.8) ** 2, {"note": 1}

    params = [Parameter("x", "-", 0.0, 1.0, 0.9), Parameter("y", "-", 0.0, 0.7, 0.1)]
    result = compass_search(objective, params, tolerance=1e-3, max_evaluations=500)
    # steps halve down to 1e-3 of the range: the minimum is found to within one final step
    assert result.best["x"] == pytest.approx(0.3, abs=2e-3) and result.best["y"] == pytest.approx(0.7, abs=2e-3)
    path = result.write_log(tmp_path / "log.csv")
    lines = path.read_text().splitlines()
    assert lines[0] == "evaluation,x,y,objective,note" and len(lines) == len(result.log) + 1
    with pytest.raises(Exception, match="low <= start <= high"):
        Parameter("z", "-", 0.0, 1.0, 2.0)


def test_calibrate_panda_json_contract(capsys, tmp_path) -> None:
    assert cli.main(["calibrate", "panda", "--json", "--quiet", "--out", str(tmp_path)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert [r["dof"] for r in summary["identified"]] == ["x", "y", "z", "rx", "ry", "rz"]
    for row in summary["identified"]:
        assert {"dof", "wn", "delta", "gain", "fit_error", "flagged"} <= set(row)
    assert summary["paper"][0] == {"dof": "x", "wn": 3.78, "delta": 0.64, "gain": 1.0}
    assert summary["paper"][3]["wn"] == 2.58 and summary["paper"][3]["delta"] == 1.44
    assert (tmp_path / "calibrate_panda.png").stat().st_size > 10_000
    assert json.loads((tmp_path / "calibrate_panda.json").read_text())["identified"] == summary["identified"]
    # the paper's protocol by default: the peg-in-hole's first trial; the targets are the pooled models
    assert summary["protocol"] == "initial-trial" and summary["targets"] == "pooled"
    assert set(summary["pooled"]) == {"translation", "rotation"}
    for row in summary["pooled"].values():
        assert {"wn", "delta", "gain", "fit_error", "flagged", "paper", "tolerance"} <= set(row)
    assert summary["pooled"]["translation"]["paper"] == {"wn": 3.78, "delta": 0.64}
    assert summary["window_s"][0] == 0.0 and "coupling" not in summary
    # the task's first trial moves no rotation: not excited, flagged, said so (and strict JSON: no NaN)
    assert [r["excited"] for r in summary["identified"][3:]] == [False] * 3
    assert all(r["flagged"] and r["fit_error"] is None for r in summary["identified"][3:])
    assert cli.main(["calibrate", "panda", "--json", "--quiet", "--protocol", "step"]) == 0
    step = json.loads(capsys.readouterr().out)
    assert step["protocol"] == "step" and len(step["coupling"]) == 6 and step["targets"] == "every DOF"
    assert all(r["excited"] for r in step["identified"]) and set(step["pooled"]) == {"translation", "rotation"}


def test_calibrate_ra605_json_contract(capsys) -> None:
    assert cli.main(["calibrate", "ra605", "--json", "--quiet"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert set(summary["rows"]) == set(summary["paper"]) == {"CT", "CT+DOB"}
    for row in ("CT", "CT+DOB"):
        assert len(summary["rows"][row]["rms_deg"]) == len(summary["rows"][row]["max_deg"]) == 6
    assert summary["paper"]["CT"]["rms_deg"][2] == 0.174


def test_the_calibrated_panda_as_far_as_it_reaches_the_papers_identification() -> None:
    """What the calibrated Panda achieves (seed 0); the rotations' misses are documented in the README."""
    ident = panda.identify("calibrated", protocol="step")
    assert not any(f.flagged for f in ident.fits)
    errors = ident.errors()
    assert np.all(errors[:3, 0] <= 1.0)  # wn of x, y, z within 10 %
    assert np.all(errors[[0, 2], 1] <= 1.0)  # delta of x and z within 10 %
    assert errors[3, 0] <= 1.0  # wn of rx within 25 %
    assert np.all(errors[4:, 1] <= 1.0)  # delta of ry and rz within 25 %
    # the estimate plant was far off: rotations flagged, x and y wn outside 10 %
    estimate = panda.identify("estimate", protocol="step")
    assert any(f.flagged for f in estimate.fits)


def test_the_calibrated_ra605_reproduces_table_1s_feedback_rows() -> None:
    """22 of the 24 CT and CT+DOB numbers within a factor 1.5 (joint 2's two RMS values within 1.7), seed 0."""
    ratios = ra605.ratios(ra605.table_rows("calibrated"))
    within = (ratios <= 1.5) & (ratios >= 1 / 1.5)
    assert within.sum() >= 22 and np.all((ratios <= 1.7) & (ratios >= 1 / 1.7))
    estimate = ra605.ratios(ra605.table_rows("estimate"))
    assert (estimate > 1.5).sum() > 10  # the estimate erred 3-8x on the CT row


def test_check_irlc_with_a_plant_reports_its_cartesian_inertias_conditions(capsys) -> None:
    assert cli.main(["check", "irlc", "--plant", "estimate", "--json", "--quiet"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["satisfied"] and summary["beta_max"] > 0.7  # the nominal model: the paper's beta 0.5 is inside
    assert not summary["plant"]["satisfied"] and summary["plant"]["beta_max"] == 0.0  # 0.3 kg m^2 rotor inertia
    assert summary["plant"]["armature"] == [0.3, 0.3, 0.3, 0.3, 0.1, 0.1]
    assert cli.main(["check", "irlc", "--plant", "calibrated", "--json", "--quiet"]) == 0
    calibrated = json.loads(capsys.readouterr().out)["plant"]
    assert calibrated["satisfied"] and 0.5 < calibrated["beta_max"] < summary["beta_max"]
    assert cli.main(["check", "irlc", "--plant", "guessed"]) == 2
    assert "is not a plant of panda" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("armature", "viscous"),
    [
        ((0.0,) * 6, None),
        ((0.3,) * 6, None),
        ((0.0, 0.16, 0.0, 0.06, 0.6, 0.65), (0.0, 0.0, 0.02, 0.01, 0.0, 0.86)),  # the wider search's best point
    ],
    ids=["no-mismatch", "rotor-0.3-everywhere", "beyond-the-bounds"],
)
def test_no_joint_space_parameter_brings_ys_delta_within_10_percent(armature, viscous) -> None:
    """The documented miss: y's step turns the hand through the coupled inertia (README, Calibrated plants)."""
    from ilckit.sim.plants import PlantSpec

    spec = PlantSpec(robot="panda", name="probe", armature=armature, mass_spread=0.0, viscous=viscous)
    y = panda.identify(spec, protocol="step").fits[1]
    assert y.delta > 0.64 * 1.1 and not y.flagged  # a clean fit, and still 10 % off


def test_the_dob_divides_joint_2s_error_where_the_papers_barely_changed() -> None:
    """The documented miss: over joint 2's noise level, bandwidth and F0, CT / CT+DOB RMS stays above 2 (paper 1.09)."""
    import dataclasses

    from ilckit.sim.plants import get_plant

    base = get_plant("ra605", "calibrated")
    viscous, coulomb = (np.array(f) for f in base.nominal_friction)
    for level, band, f0 in ((1.5, 20.0, 1.0), (6.0, 100.0, 1.0), (6.0, 20.0, 1.128)):
        noise, bandwidth = list(base.torque_noise), list(base.noise_bandwidth)
        noise[1], bandwidth[1] = level, band
        v, c = viscous.copy(), coulomb.copy()
        v[1], c[1] = base.viscous[1] * f0, base.coulomb[1] * f0  # F0 as a share of the plant's joint-2 friction
        spec = dataclasses.replace(
            base, torque_noise=tuple(noise), noise_bandwidth=tuple(bandwidth), nominal_friction=(tuple(v), tuple(c))
        )
        rows = ra605.table_rows(spec, duration=5.0)
        assert rows["CT"]["rms_deg"][1] / rows["CT+DOB"]["rms_deg"][1] > 2.0
