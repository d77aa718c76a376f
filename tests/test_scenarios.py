"""Scenarios: the peg-in-hole geometry and success predicate, the RA605 tracking set-up."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from ilckit.runner import run_trial
from ilckit.scenarios import peg as peg_module
from ilckit.scenarios import peg_in_hole
from ilckit.trial import Trial


@pytest.fixture(scope="module")
def scenario():
    return peg_in_hole()


def test_built_clearance_and_depth_equal_the_documented_values(scenario) -> None:
    """From the compiled MuJoCo model: inner faces of the wall boxes at r_peg + clearance, peg radius 10 mm."""
    m, d = scenario.plant.model, scenario.plant.data
    mujoco.mj_forward(m, d)
    axis = np.array(peg_module.HOLE_XY)
    inner = []
    for i in range(peg_module.SEGMENTS):
        gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"hole_wall_{i}")
        center = d.geom_xpos[gid][:2]
        inner.append(np.linalg.norm(center - axis) - m.geom_size[gid][0])
        top = d.geom_xpos[gid][2] + m.geom_size[gid][2]
        assert top == pytest.approx(peg_module.TOP_Z, abs=1e-12)
        assert 2 * m.geom_size[gid][2] == pytest.approx(peg_module.HOLE_DEPTH, abs=1e-12)
    peg = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "peg")
    assert m.geom_size[peg][0] == pytest.approx(0.010)
    np.testing.assert_allclose(np.array(inner) - m.geom_size[peg][0], peg_module.CLEARANCE, atol=1e-12)


def hand_made(scenario, tip_xyz: tuple[float, float, float], force_z: float) -> Trial:
    """A still trial with the peg tip at ``tip_xyz`` and a constant vertical external force."""
    model = scenario.controller.model
    tcp = np.asarray(tip_xyz) - peg_module.DOWN[:, 2] * peg_module.PEG_TIP
    q = model.inverse_kinematics(tcp, peg_module.DOWN, scenario.q0)
    samples = 200
    wrench = np.zeros((samples, 6))
    wrench[:, 2] = force_z
    qs = np.repeat(q[None], samples, 0)
    arrays = {"t": np.arange(samples) * 1e-3, "q": qs, "qd": 0 * qs, "tau": 0 * qs, "q_true": qs, "wrench_ext": wrench}
    return Trial(arrays=arrays, metadata={})


def test_success_predicate_on_hand_made_trials(scenario) -> None:
    x, y = peg_module.HOLE_XY
    top = peg_module.TOP_Z
    assert scenario.success(hand_made(scenario, (x, y, top - 0.027), 0.0))  # inserted
    assert not scenario.success(hand_made(scenario, (x + 0.005, y, top), 10.0))  # beside the hole, on the top face
    assert not scenario.success(hand_made(scenario, (x, y, top - 0.010), 0.0))  # not deep enough
    assert scenario.tip_depth(hand_made(scenario, (x, y, top - 0.027), 0.0))[-1] == pytest.approx(0.027, abs=1e-9)


def test_without_learning_the_peg_misses(scenario) -> None:
    trial = run_trial(scenario.plant, scenario.controller, scenario.desired, q0=scenario.q0, progress=False)
    assert not scenario.success(trial)
    # it fails laterally: more than the clearance off the axis when the tip reaches the top face
    tip = peg_module.tip_positions(scenario.controller.model, trial)
    k = int(np.argmax(tip[:, 2] < peg_module.TOP_Z + 1e-3))
    assert np.linalg.norm(tip[k, :2] - np.array(peg_module.HOLE_XY)) > 5 * peg_module.CLEARANCE


def test_demonstration_reaches_the_insertion_depth() -> None:
    reference = peg_module.demonstration()
    tip_z = reference.position[:, 2] - peg_module.PEG_TIP
    assert tip_z[-1] == pytest.approx(peg_module.TOP_Z - peg_module.INSERT_DEPTH, abs=1e-12)
    assert reference.t[-1] == pytest.approx(6.0)
