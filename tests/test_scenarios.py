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


@pytest.mark.parametrize("scale", [1.0, 0.5])
def test_snap_fit_latch_in_the_built_model_equals_the_documented_values(scale: float) -> None:
    """Pawl springs: 3000 N/m with a 3 N preload at their stops (both times latch_scale); the pawls overlap
    the tabs' path by 1.5 mm."""
    from ilckit.scenarios import snap_fit as snap

    scenario = snap.snap_fit(latch_scale=scale)
    m, d = scenario.plant.model, scenario.plant.data
    mujoco.mj_forward(m, d)
    assert scenario.parameters["latch_preload_N"] == pytest.approx(snap.LATCH_PRELOAD * scale, rel=1e-12)
    for label in ("p", "n"):
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"pawl_{label}")
        assert m.jnt_stiffness[j] == pytest.approx(snap.LATCH_STIFFNESS * scale)
        preload = m.jnt_stiffness[j] * (m.jnt_range[j][0] - m.qpos_spring[m.jnt_qposadr[j]])
        assert preload == pytest.approx(snap.LATCH_PRELOAD * scale, rel=1e-9)
        body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"pawl_{label}_body")
        axis = np.array([np.cos(-np.pi / 4), np.sin(-np.pi / 4)])  # the fixture's x axis
        center = d.geom_xpos[body][:2] - np.array(snap.FIXTURE_XY)
        inner_face = abs(center @ axis) - m.geom_size[body][0]
        tab_reach = snap.SWITCH_HALF[0] + snap.TAB_OUT
        assert tab_reach - inner_face == pytest.approx(snap.LATCH_OVERLAP, abs=1e-12)


def test_snap_fit_latch_scale_must_be_positive() -> None:
    from ilckit.errors import ConfigError
    from ilckit.scenarios.snap_fit import snap_fit

    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ConfigError, match="latch_scale"):
            snap_fit(latch_scale=bad)


def test_snap_fit_predicate_and_no_learning_fails() -> None:
    from ilckit.scenarios import snap_fit as snap

    scenario = snap.snap_fit()
    model = scenario.controller.model

    def still(depth_of_tabs: float) -> Trial:
        bottom_z = snap.TOP_Z - depth_of_tabs - snap.TAB_ABOVE_BOTTOM - snap.TAB_HALF_HEIGHT
        tcp = np.array([*snap.FIXTURE_XY, bottom_z]) - peg_module.DOWN[:, 2] * snap.SWITCH_TIP
        q = model.inverse_kinematics(tcp, peg_module.DOWN, scenario.q0)
        qs = np.repeat(q[None], 50, 0)
        return Trial(
            arrays={"t": np.arange(50) * 1e-3, "q": qs, "qd": 0 * qs, "tau": 0 * qs, "q_true": qs}, metadata={}
        )

    assert scenario.success(still(snap.LATCH_DEPTH + 0.003))  # tabs below the pawls: latched
    assert not scenario.success(still(snap.LATCH_DEPTH - 0.003))  # tabs still on the ramps
    trial = run_trial(scenario.plant, scenario.controller, scenario.desired, q0=scenario.q0, progress=False)
    assert not scenario.success(trial)
