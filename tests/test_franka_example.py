"""The franka-example controller piece by piece against closed forms, and panda7."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ilckit.control import FrankaExampleImpedance
from ilckit.control.franka_example import PUBLISHED, damped_pinv, nullspace_projector, slerp
from ilckit.errors import ConfigError
from ilckit.geometry import matrix_to_quat, quat_to_matrix, so3_exp
from ilckit.model import LWA, NominalModel
from ilckit.references import CartesianReference
from ilckit.robots import get_robot
from ilckit.runner import run_trial
from ilckit.sim.plant import Plant


@pytest.fixture(scope="module")
def panda7_model() -> NominalModel:
    return NominalModel(get_robot("panda7"))


def jacobian(model: NominalModel, q: np.ndarray) -> np.ndarray:
    pin.computeJointJacobians(model.model, model.data, q)
    pin.updateFramePlacement(model.model, model.data, model.ee_id)
    return pin.getFrameJacobian(model.model, model.data, model.ee_id, LWA).copy()


def test_panda7_is_the_panda_with_its_seventh_joint(panda_model, panda7_model) -> None:
    robot = panda7_model.robot
    assert panda7_model.nq == 7 and robot.q_home[6] == pytest.approx(np.pi / 2)
    # at joint 7 = pi/2 it is the paper's 6-joint arm with joint 7 locked there
    for a, b in zip(panda_model.pose(panda_model.robot.q_home), panda7_model.pose(robot.q_home), strict=True):
        np.testing.assert_allclose(a, b, atol=1e-12)
    assert robot.tau_max[6] == 12.0 and robot.qd_max[6] == 2.61


def test_the_nullspace_projector_spans_the_jacobians_null_space(panda7_model) -> None:
    """With an exact pseudo-inverse: J N = 0, N^2 = N = N^T, rank 1 on a 7-joint arm; the damped one is the
    damped least-squares inverse (J J^T + lambda^2 I)^-1 J in closed form."""
    rng = np.random.default_rng(4)
    for q in (panda7_model.robot.q_home, panda7_model.robot.q_home + rng.uniform(-0.3, 0.3, 7)):
        jac = jacobian(panda7_model, q)
        n = nullspace_projector(jac, 0.0)
        np.testing.assert_allclose(jac @ n, 0.0, atol=1e-12)
        np.testing.assert_allclose(n @ n, n, atol=1e-12)
        np.testing.assert_allclose(n, n.T, atol=1e-12)
        np.testing.assert_allclose(np.sort(np.linalg.eigvalsh(n)), [0.0] * 6 + [1.0], atol=1e-10)
        lam = PUBLISHED["pinv_damping"]
        closed = np.linalg.solve(jac @ jac.T + lam**2 * np.eye(6), jac)
        np.testing.assert_allclose(damped_pinv(jac.T, lam), closed, atol=1e-12)
        np.testing.assert_allclose(nullspace_projector(jac, lam), np.eye(7) - jac.T @ closed, atol=1e-12)


def step_reference(position: np.ndarray, rotation: np.ndarray, samples: int, dp: np.ndarray, angle: float):
    """The pose, then from sample 1 on the pose moved by ``dp`` and turned by ``angle`` about base z."""
    t = np.arange(samples) * 1e-3
    positions = np.repeat(position[None], samples, 0)
    positions[1:] += dp
    rotations = np.repeat(rotation[None], samples, 0)
    rotations[1:] = so3_exp(np.array([0.0, 0.0, angle])) @ rotation
    return CartesianReference(t, positions, rotations)


def test_the_equilibrium_filter_is_a_first_order_lag(panda7_model) -> None:
    """Step response p_d[k] = p_t + (p_0 - p_t)(1 - a)^(k-1) and the angle likewise (slerp about one axis)."""
    q = panda7_model.robot.q_home
    position, rotation = panda7_model.pose(q)
    samples, dp, angle = 1500, np.array([0.02, -0.01, 0.03]), 0.3
    controller = FrankaExampleImpedance(panda7_model, delta_tau_max=1e6)
    controller.start(step_reference(position, rotation, samples, dp, angle), samples)
    for k in range(samples):
        controller.torque(q, np.zeros(7), k)
    a = PUBLISHED["filter_params"]
    k = np.arange(1, samples)
    remaining = (1 - a) ** (k - 1)
    equilibrium = controller.terms["equilibrium"]
    np.testing.assert_allclose(equilibrium[0, :3], position, atol=1e-15)
    np.testing.assert_allclose(equilibrium[1:, :3], position + dp * (1 - remaining)[:, None], atol=1e-12)
    turned = np.array([quat_to_matrix(qd) @ rotation.T for qd in equilibrium[1:, 3:]])
    angles = np.arctan2(turned[:, 1, 0], turned[:, 0, 0])
    np.testing.assert_allclose(angles, angle * (1 - remaining), atol=1e-9)
    # the time constant: h / a = 0.2 s to 1 - 1/e of the step
    assert (
        np.argmax(np.linalg.norm(equilibrium[:, :3] - position, axis=1) >= (1 - np.exp(-1)) * np.linalg.norm(dp)) == 201
    )


def test_the_torque_rate_limit_ramps_by_delta_per_sample(panda7_model) -> None:
    """A far target: the command (gravity excluded) moves by exactly delta_tau_max per sample until it arrives."""
    q = panda7_model.robot.q_home
    position, rotation = panda7_model.pose(q)
    samples = 60
    reference = step_reference(position, rotation, samples, np.array([0.0, 0.0, -0.3]), 0.0)
    controller = FrankaExampleImpedance(panda7_model, filter_params=1.0, nullspace_stiffness=0.0)
    unlimited = FrankaExampleImpedance(panda7_model, filter_params=1.0, nullspace_stiffness=0.0, delta_tau_max=1e9)
    controller.start(reference, samples)
    unlimited.start(reference, samples)
    gravity = pin.computeGeneralizedGravity(panda7_model.model, panda7_model.data, q).copy()
    commands = np.array([controller.torque(q, np.zeros(7), k) - gravity for k in range(samples)])
    for k in range(3):  # the step reaches the error at sample 2: the equilibrium filter runs after the command
        target = unlimited.torque(q, np.zeros(7), k) - gravity
    steps = np.abs(np.diff(np.vstack([np.zeros(7), commands]), axis=0))
    assert steps.max() <= 1.0 + 1e-12
    j = int(np.argmax(np.abs(target)))
    assert abs(target[j]) > 20  # the demand is many samples of the limit away
    ramp = commands[2 : 2 + int(abs(target[j])) - 2, j]
    np.testing.assert_allclose(np.abs(np.diff(ramp)), 1.0, atol=1e-12)
    np.testing.assert_allclose(commands[-1], target, atol=1e-9)  # arrived


@pytest.mark.parametrize("form", ["quaternion", "axis-angle"])
def test_its_pose_error_is_the_published_one(panda7_model, form: str) -> None:
    """xi_d - xi; a target turned by delta (base frame) reads sin(|delta|/2) delta/|delta| in the quaternion form
    (R vec(Q^-1 Q_d)), and delta itself in the axis-angle one (log(R_d R^T), as the paper's controller)."""
    q = panda7_model.robot.q_home
    position, rotation = panda7_model.pose(q)
    delta = np.array([0.05, -0.02, 0.04])
    reference = CartesianReference(
        np.arange(2) * 1e-3, np.repeat(position[None], 2, 0), np.repeat((so3_exp(delta) @ rotation)[None], 2, 0)
    )
    controller = FrankaExampleImpedance(panda7_model, orientation_error=form)
    controller.start(reference, 2)
    controller.torque(q, np.zeros(7), 0)
    angle = np.linalg.norm(delta)
    expected = delta if form == "axis-angle" else np.sin(angle / 2) * delta / angle
    np.testing.assert_allclose(controller.terms["pose_error"][0], [0, 0, 0, *expected], atol=1e-12)


def test_slerp_is_eigens() -> None:
    q0 = matrix_to_quat(so3_exp(np.array([0.1, 0.2, -0.3])))
    q1 = matrix_to_quat(so3_exp(np.array([-0.4, 0.1, 0.5])))
    for a in (0.0, 0.005, 0.5, 1.0):
        r = slerp(q0, -q1, a)  # the other hemisphere: the shorter arc all the same
        assert np.linalg.norm(r) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(slerp(q0, q1, 1.0), q1, atol=1e-12)
    np.testing.assert_allclose(np.abs(slerp(q0, -q1, 1.0) @ q1), 1.0, atol=1e-12)


def test_it_holds_a_pose_on_the_seven_joint_arm() -> None:
    """Closed loop on panda7 with the typical mismatch: the TCP holds a constant reference within the static
    deflection of the mass errors over K, and the nullspace term keeps the joints near the start (measured:
    0.014 rad against 0.040 rad without it, after 3 s)."""
    from ilckit.robots import typical_mismatch

    robot = get_robot("panda7")
    model = NominalModel(robot)
    position, rotation = model.pose(robot.q_home)
    samples = 3001
    reference = CartesianReference(
        np.arange(samples) * 1e-3, np.repeat(position[None], samples, 0), np.repeat(rotation[None], samples, 0)
    )
    drift = {}
    for stiffness in (PUBLISHED["nullspace_stiffness"], 0.0):
        controller = FrankaExampleImpedance(model, nullspace_stiffness=stiffness)
        trial = run_trial(Plant(robot, mismatch=typical_mismatch(robot, 0)), controller, reference, progress=False)
        assert trial.metadata["backend"] == "native"
        assert np.abs(trial["pose"][-1, :3] - position).max() < 0.01
        drift[stiffness] = np.abs(trial["q"][-1] - robot.q_home).max()
    assert drift[PUBLISHED["nullspace_stiffness"]] < 0.5 * drift[0.0]


def test_bad_parameters_are_refused(panda7_model) -> None:
    for kwargs, name in (({"filter_params": 0.0}, "filter_params"), ({"delta_tau_max": -1}, "delta_tau_max"),
                         ({"nullspace_stiffness": np.nan}, "nullspace_stiffness"),
        ({"orientation_error": "log"}, "orientation_error")):  # fmt: skip
        with pytest.raises(ConfigError, match=name):
            FrankaExampleImpedance(panda7_model, **kwargs)


def test_the_peg_in_hole_runs_through_either_controller() -> None:
    from ilckit.gains import PAPER_DAMPING, PAPER_STIFFNESS
    from ilckit.scenarios import peg_in_hole

    scenario = peg_in_hole(controller="franka-example")
    assert isinstance(scenario.controller, FrankaExampleImpedance)
    np.testing.assert_array_equal(scenario.controller.stiffness, PAPER_STIFFNESS)  # the same K and D as the paper's
    np.testing.assert_array_equal(scenario.controller.damping, PAPER_DAMPING)
    assert scenario.parameters["controller"] == "franka-example"
    with pytest.raises(ConfigError, match="choose impedance or franka-example"):
        peg_in_hole(controller="franka")


def test_a_redundant_arms_cartesian_dynamics_are_the_operational_space_ones(panda_model, panda7_model) -> None:
    """panda7: M_xi = (J M^-1 J^T)^-1 and J J# = I; with joint 7's inertia made huge it is the 6-joint arm's."""
    q7 = panda7_model.robot.q_home
    qd7 = np.array([0.1, -0.2, 0.15, 0.05, -0.1, 0.2, 0.3])
    m_xi, c_xi, g_xi = panda7_model.cartesian_dynamics(q7, qd7)
    jac, mass = panda7_model.jacobian(q7), panda7_model.mass_matrix(q7)
    np.testing.assert_allclose(m_xi @ jac @ np.linalg.solve(mass, jac.T), np.eye(6), atol=1e-9)
    np.testing.assert_allclose(m_xi, m_xi.T, atol=1e-9)
    # a joint 7 too heavy to move: the TCP sees the 6-joint arm with joint 7 locked
    heavy = NominalModel(get_robot("panda7"))
    heavy.model.armature[6] = 1e9
    m6, c6, g6 = panda_model.cartesian_dynamics(panda_model.robot.q_home, qd7[:6])
    m7, c7, g7 = heavy.cartesian_dynamics(q7, np.append(qd7[:6], 0.0))
    np.testing.assert_allclose(m7, m6, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(c7, c6, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(g7, g6, atol=1e-6)
    # the IRLC conditions along the 7 joints: a finite admissible beta
    from ilckit.analysis.irlc import check_conditions
    from ilckit.gains import PAPER_DAMPING, PAPER_STIFFNESS

    report = check_conditions(
        m_xi[None],
        c_xi[None],
        np.array(PAPER_DAMPING),
        np.array(PAPER_STIFFNESS),
        0.5,
        np.array([2.5] * 3 + [0.92] * 3),
    )
    assert 0 < report.as_dict()["beta_max"] < 10


def test_simulate_and_learn_through_the_example_on_panda7(tmp_path, monkeypatch, capsys) -> None:
    from ilckit import cli
    from ilckit.trial import Trial

    monkeypatch.chdir(tmp_path)
    argv = ["simulate", "--robot", "panda7", "--controller", "franka-example", "--nullspace-stiffness", "10"]
    assert cli.main([*argv, "--duration", "2", "--out", "a.npz", "--quiet"]) == 0
    trial = Trial.load("a.npz")
    controller = trial.metadata["controller"]
    assert controller["kind"] == "franka-example" and controller["nullspace_stiffness"] == 10.0
    assert trial["q"].shape[1] == 7 and trial["term_equilibrium"].shape == (len(trial.t), 7)
    assert cli.main(["learn", "--robot", "panda7", "--controller", "franka-example", "--method", "irlc",
                     "--iterations", "2", "--out", "run", "--quiet"]) == 0  # fmt: skip
    capsys.readouterr()
    assert cli.main(["simulate", "--robot", "panda", "--filter-params", "0.01", "--out", "b.npz", "--quiet"]) == 2
    assert "--filter-params does not apply to --controller impedance" in capsys.readouterr()[1]
    assert cli.main(["simulate", "--robot", "panda7", "--plant", "estimate", "--out", "c.npz", "--quiet"]) == 2
    assert "panda7 has no named plants yet" in capsys.readouterr()[1]


def test_sweeps_and_the_snap_fit_take_the_example(tmp_path) -> None:
    from ilckit.scenarios.snap_fit import snap_fit
    from ilckit.sweep import SweepConfig
    from ilckit.sweep.settings import Setting, _build

    assert isinstance(snap_fit(controller="franka-example").controller, FrankaExampleImpedance)
    config = SweepConfig.for_scenario("peg-in-hole", iterations=1, controller="franka-example")
    _, controller, law, *_ = _build(config, Setting(parameters=(("stiffness", 300.0),), seed=0))
    assert isinstance(controller, FrankaExampleImpedance) and controller.stiffness[0] == 300.0
    np.testing.assert_array_equal(law.stiffness, controller.stiffness)
    assert "controller" not in SweepConfig.for_scenario("peg-in-hole", iterations=1).identity()  # old folders resume
    with pytest.raises(ConfigError, match="--controller applies to --scenario"):
        SweepConfig.for_scenario("joint-tracking", iterations=1, controller="franka-example")


def test_the_peg_in_hole_on_panda7_keeps_the_calibrated_plant() -> None:
    """The 7-joint peg-in-hole: the calibrated plant's links and joints 1-6 as drawn for the 6-joint arm, joint 7
    the nominal one."""
    from ilckit.scenarios import peg_in_hole

    six, seven = peg_in_hole(seed=3), peg_in_hole(seed=3, arm="panda7", controller="franka-example")
    a, b = six.plant.mismatch, seven.plant.mismatch
    assert b.mass_scale == a.mass_scale and b.armature == (*a.armature, 0.0)
    assert seven.plant.n == 7 and seven.parameters["arm"] == "panda7"
    np.testing.assert_allclose(
        seven.controller.model.pose(seven.q0)[0], six.controller.model.pose(six.q0)[0], atol=1e-9
    )
    with pytest.raises(ConfigError, match="choose panda or panda7"):
        peg_in_hole(arm="fr3")


def test_a_franka_sweep_folder_resumes_only_with_the_same_controller(tmp_path) -> None:
    import json

    from ilckit.sweep import SweepConfig, _check_resumable
    from ilckit.sweep.grid import parse_grid

    axes = parse_grid(["beta=0.5"], "peg-in-hole")
    franka = SweepConfig.for_scenario("peg-in-hole", iterations=1, controller="franka-example")
    meta = {"scenario": "peg-in-hole", "config": franka.identity(), "grid": [{"name": a.name} for a in axes]}
    (tmp_path / "sweep.json").write_text(json.dumps(meta))
    _check_resumable(tmp_path, franka, axes)  # the same options: resumes
    with pytest.raises(ConfigError, match=r"--controller \(not given\): the sweep in .* used franka-example"):
        _check_resumable(tmp_path, SweepConfig.for_scenario("peg-in-hole", iterations=1), axes)
