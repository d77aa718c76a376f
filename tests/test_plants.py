"""Named plants: the estimate reproduces the earlier plants exactly, files round-trip, bad input is refused."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ilckit import cli
from ilckit.control import ComputedTorque
from ilckit.errors import ConfigError
from ilckit.references import sinusoid_mixture
from ilckit.robots import get_robot
from ilckit.robots.panda import GAZ_FRICTION
from ilckit.sim.mismatch import Mismatch
from ilckit.sim.plant import Plant, coloured
from ilckit.sim.plants import PlantSpec, builtin, get_plant
from ilckit.sim.typical import typical_mismatch


def test_the_estimates_are_the_earlier_plants_draw_for_draw() -> None:
    for seed in (0, 3):
        rng = np.random.default_rng(seed)  # the insertion tasks' plant as it was written before named plants
        links = [f"panda_link{i}" for i in range(1, 8)] + ["panda_hand"]
        scale = {name: float(1 + rng.uniform(-0.1, 0.1)) for name in links}
        panda = get_plant("panda", "estimate").mismatch(seed)
        assert panda.mass_scale == scale and panda.armature == (0.3, 0.3, 0.3, 0.3, 0.1, 0.1)
        assert panda.sigmoid_friction == {k: tuple(v[:6]) for k, v in GAZ_FRICTION.items()}
        ra = get_plant("ra605", "estimate").mismatch(seed)
        before = typical_mismatch(get_robot("ra605"), seed)
        assert ra.mass_scale == before.mass_scale and ra.armature == before.armature
        assert ra.viscous == before.viscous and ra.coulomb == before.coulomb
        assert ra.torque_noise == (1.0, 1.0, 0.5, 0.1, 0.1, 0.05) and ra.noise_bandwidth is None


def test_every_builtin_plant_is_valid_and_says_what_it_was_calibrated_on() -> None:
    table = builtin()
    assert {("panda", "calibrated"), ("panda", "estimate"), ("ra605", "calibrated"), ("ra605", "estimate")} <= set(
        table
    )
    for (robot, name), spec in table.items():
        assert spec.robot == robot and spec.name == name
        assert bool(spec.calibrated_on) == (name == "calibrated")
        spec.mismatch(1)  # draws without error


def test_a_plant_file_round_trips_and_bad_files_are_refused(tmp_path) -> None:
    spec = get_plant("ra605", "calibrated")
    path = spec.save(tmp_path / "plant.json")
    assert PlantSpec.load(path) == spec and get_plant("ra605", str(path)) == spec
    with pytest.raises(ConfigError, match="is a plant of ra605, not of panda"):
        get_plant("panda", str(path))
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(ConfigError, match="is not a plant JSON file"):
        PlantSpec.load(tmp_path / "bad.json")
    (tmp_path / "extra.json").write_text(json.dumps({**spec.metadata(), "colour": "red"}))
    with pytest.raises(ConfigError, match="unknown: \\['colour'\\]"):
        PlantSpec.load(tmp_path / "extra.json")
    (tmp_path / "neg.json").write_text(json.dumps({**spec.metadata(), "armature": [-1, 0, 0, 0, 0, 0]}))
    with pytest.raises(ConfigError, match="armature needs 6 finite values >= 0"):
        PlantSpec.load(tmp_path / "neg.json")
    with pytest.raises(ConfigError, match="cannot read it"):
        PlantSpec.load(tmp_path / "missing.json")
    with pytest.raises(ConfigError, match="is not a plant of panda \\(calibrated, estimate\\)"):
        get_plant("panda", "guessed")


def test_coloured_noise_is_stationary_with_the_first_order_autocorrelation() -> None:
    white = np.random.default_rng(0).standard_normal((200_000, 2))
    dt, cutoff = 1e-3, (5.0, 40.0)
    noise = coloured(white, cutoff, dt)
    np.testing.assert_array_equal(noise[0], white[0])  # stationary from the first sample
    for j, f in enumerate(cutoff):
        a = math.exp(-2 * math.pi * f * dt)
        # the std of a sample variance of an AR(1) series: about sqrt(2 (1 + a^2) / ((1 - a^2) N)), below 2 %
        assert noise[:, j].std() == pytest.approx(1.0, abs=0.03)
        for lag in (1, 10):
            rho = np.corrcoef(noise[lag:, j], noise[:-lag, j])[0, 1]
            assert rho == pytest.approx(a**lag, abs=0.02)


def test_a_plants_noise_has_its_level_and_bandwidth(ra605) -> None:
    plant = Plant(ra605, mismatch=Mismatch(torque_noise=(2.0, 0, 0, 0, 0, 0.5), noise_bandwidth=10.0, seed=4))
    plant.reset(ra605.q_home, periods=50_000)
    assert plant._noise[:, 0].std() == pytest.approx(2.0, rel=0.05)
    assert plant._noise[:, 5].std() == pytest.approx(0.5, rel=0.05) and not np.any(plant._noise[:, 1:5])
    with pytest.raises(ConfigError, match="noise_bandwidth"):
        Mismatch(noise_bandwidth=0.0)


def test_computed_torque_adds_the_given_friction_estimate(ra605, ra605_model) -> None:
    reference = sinusoid_mixture(ra605.q_home, 2.0, 1e-3)
    viscous, coulomb = np.arange(1.0, 7.0), np.full(6, 2.0)
    with_f0 = ComputedTorque(ra605_model, friction=(viscous, coulomb))
    without = ComputedTorque(ra605_model)
    for controller in (with_f0, without):
        controller.start(reference, len(reference.t))
    k = 700
    difference = with_f0.torque(reference.q[k], reference.qd[k], k) - without.torque(reference.q[k], reference.qd[k], k)
    np.testing.assert_allclose(difference, viscous * reference.qd[k] + coulomb * np.sign(reference.qd[k]), atol=1e-12)
    assert with_f0.metadata()["friction_coulomb"] == coulomb.tolist()
    with pytest.raises(ConfigError, match="friction coulomb"):
        ComputedTorque(ra605_model, friction=(viscous, -coulomb))


def test_calibrate_refuses_bad_input_with_one_line(capsys, tmp_path) -> None:
    assert cli.main(["calibrate", "panda", "--fit"]) == 2
    assert "give --out DIR" in capsys.readouterr().err
    assert cli.main(["calibrate", "ra605", "--plant", str(tmp_path / "none.json")]) == 2
    err = capsys.readouterr().err
    assert "cannot read it" in err and err.count("\n") == 1
    assert cli.main(["calibrate", "ra605", "--seed", "-1"]) == 2
    assert "--seed -1" in capsys.readouterr().err


def test_a_panda_plants_own_joint_friction_reaches_its_mismatch() -> None:
    """viscous and coulomb of a Panda plant are not dropped; an explicit ``friction`` override replaces them all."""
    from ilckit.sim.plants import PlantSpec

    viscous, coulomb = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6), (0.2,) * 6
    spec = PlantSpec(robot="panda", name="rubbing", armature=(0.0,) * 6, viscous=viscous, coulomb=coulomb)
    m = spec.mismatch(0)
    assert m.viscous == viscous and m.coulomb == coulomb
    off = spec.mismatch(0, friction="none")
    assert off.viscous is None and off.coulomb is None and off.sigmoid_friction is None
