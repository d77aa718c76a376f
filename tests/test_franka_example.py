"""The Franka example controller piece by piece against closed forms, each stack's profile, and panda7."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ilckit.control import FrankaExampleImpedance
from ilckit.control.franka_example import damped_pinv, nullspace_projector, slerp
from ilckit.errors import ConfigError
from ilckit.franka import LIBFRANKA_MAX_TORQUE_RATE, PROFILES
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
        lam = PROFILES["franka_ros"].pinv_damping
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
    controller = FrankaExampleImpedance(panda7_model, profile="franka_ros2-stream", torque_rate_limit=None)
    controller.start(step_reference(position, rotation, samples, dp, angle), samples)
    for k in range(samples):
        controller.torque(q, np.zeros(7), k)
    a = PROFILES["franka_ros2-stream"].filter_params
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
    """A far target: the command (gravity excluded) moves by exactly delta_tau_max per sample until it arrives
    (the controller's own limit, franka_ros's saturateTorqueRate; the hardware's path off)."""
    q = panda7_model.robot.q_home
    position, rotation = panda7_model.pose(q)
    samples = 60
    reference = step_reference(position, rotation, samples, np.array([0.0, 0.0, -0.3]), 0.0)
    common = {"filter_params": 1.0, "nullspace_stiffness": 0.0, "nullspace_stiffness_start": 0.0,
              "gains_from_zero": False, "command_cutoff_hz": None, "torque_rate_limit": None}  # fmt: skip
    controller = FrankaExampleImpedance(panda7_model, **common)
    unlimited = FrankaExampleImpedance(panda7_model, **common, delta_tau_max=None)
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
    controller = FrankaExampleImpedance(
        panda7_model, profile="franka_ros2-stream", orientation_error=form, filter_params=1.0
    )
    controller.start(reference, 2)
    controller.torque(q, np.zeros(7), 0)  # activation: the equilibrium is the measured pose, no error
    np.testing.assert_allclose(controller.terms["pose_error"][0], 0.0, atol=1e-15)
    controller.torque(q, np.zeros(7), 1)  # a = 1: the equilibrium is the target of period 0
    angle = np.linalg.norm(delta)
    expected = delta if form == "axis-angle" else np.sin(angle / 2) * delta / angle
    np.testing.assert_allclose(controller.terms["pose_error"][1], [0, 0, 0, *expected], atol=1e-12)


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
    from ilckit.sim.typical import typical_mismatch

    robot = get_robot("panda7")
    model = NominalModel(robot)
    position, rotation = model.pose(robot.q_home)
    samples = 3001
    reference = CartesianReference(
        np.arange(samples) * 1e-3, np.repeat(position[None], samples, 0), np.repeat(rotation[None], samples, 0)
    )
    drift = {}
    for stiffness in (20.0, 0.0):  # franka_ros2's nullspace stiffness
        controller = FrankaExampleImpedance(model, profile="franka_ros2-stream", nullspace_stiffness=stiffness,
                                            nullspace_stiffness_start=stiffness)  # fmt: skip
        trial = run_trial(Plant(robot, mismatch=typical_mismatch(robot, 0)), controller, reference, progress=False)
        assert trial.metadata["backend"] == "native"
        assert np.abs(trial["pose"][-1, :3] - position).max() < 0.01
        drift[stiffness] = np.abs(trial["q"][-1] - robot.q_home).max()
    assert drift[20.0] < 0.5 * drift[0.0]


def test_bad_parameters_are_refused(panda7_model) -> None:
    for kwargs, name in (({"filter_params": 0.0}, "filter_params"), ({"delta_tau_max": -1}, "delta_tau_max"),
                         ({"nullspace_stiffness": np.nan}, "nullspace_stiffness"),
                         ({"orientation_error": "log"}, "orientation_error"), ({"stream_hz": 300.0}, "stream_hz"),
                         ({"command_cutoff_hz": 0.0}, "command_cutoff_hz"), ({"profile": "franka"}, "franka"),
                         ({"collision_force": (20.0,) * 5}, "collision force"), ({"pinv": 0.1}, "unknown option"),
        ({"collision_torque": (20.0,) * 6 + (-1.0,)}, "collision torque")):  # fmt: skip
        with pytest.raises(ConfigError, match=name):
            FrankaExampleImpedance(panda7_model, **kwargs)


def test_the_peg_in_hole_runs_through_either_controller() -> None:
    from ilckit.gains import PAPER_DAMPING, PAPER_STIFFNESS
    from ilckit.scenarios import peg_in_hole

    scenario = peg_in_hole(controller="franka-example")  # the earlier name of franka_ros
    assert isinstance(scenario.controller, FrankaExampleImpedance)
    np.testing.assert_array_equal(scenario.controller.stiffness, PROFILES["franka_ros"].stiffness)  # published K
    np.testing.assert_allclose(scenario.controller.damping, 2 * np.sqrt(PROFILES["franka_ros"].stiffness), rtol=1e-15)
    assert scenario.parameters["controller"] == "franka_ros"
    given = peg_in_hole(controller="franka_ros2-stream", stiffness=PAPER_STIFFNESS, damping=PAPER_DAMPING)
    np.testing.assert_array_equal(given.controller.stiffness, PAPER_STIFFNESS)
    np.testing.assert_array_equal(given.controller.damping, PAPER_DAMPING)
    with pytest.raises(ConfigError, match="controller 'franka' is unknown; choose one of impedance, franka_ros"):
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
    assert controller["kind"] == controller["profile"] == "franka_ros" and controller["nullspace_stiffness"] == 10.0
    assert trial["q"].shape[1] == 7 and trial["term_equilibrium"].shape == (len(trial.t), 7)
    assert cli.main(["learn", "--robot", "panda7", "--controller", "franka-example", "--method", "irlc",
                     "--iterations", "2", "--out", "run", "--quiet"]) == 0  # fmt: skip
    capsys.readouterr()
    assert cli.main(["simulate", "--robot", "panda", "--filter-params", "0.01", "--out", "b.npz", "--quiet"]) == 2
    assert "--filter-params does not apply to --controller impedance" in capsys.readouterr()[1]
    assert cli.main(["simulate", "--robot", "panda7", "--plant", "estimate", "--out", "c.npz", "--quiet"]) == 2
    assert "panda7 has no named plants yet" in capsys.readouterr()[1]


def test_sweeps_and_the_snap_fit_take_the_example(tmp_path) -> None:
    from ilckit.assembly import build
    from ilckit.scenarios.snap_fit import snap_fit
    from ilckit.sweep import SweepConfig
    from ilckit.sweep.settings import Setting, setting_spec

    def _build(config, setting):  # the setting's plant, controller and law, as a worker builds them
        run = build(setting_spec(config, setting))
        return run.plant, run.controller, run.law

    assert isinstance(snap_fit(controller="franka-example").controller, FrankaExampleImpedance)
    config = SweepConfig.for_scenario("peg-in-hole", iterations=1, controller="franka-example")
    _, controller, law, *_ = _build(config, Setting(parameters=(("stiffness", 300.0),), seed=0))
    assert isinstance(controller, FrankaExampleImpedance) and controller.stiffness[0] == 300.0
    np.testing.assert_array_equal(controller.stiffness[3:], PROFILES["franka_ros"].stiffness[3:])  # rotation: published
    np.testing.assert_allclose(controller.damping, 2 * np.sqrt(controller.stiffness), rtol=1e-15)  # D = 2 sqrt(K)
    np.testing.assert_array_equal(law.stiffness, controller.stiffness)
    _, swept, *_ = _build(config, Setting(parameters=(("damping", 40.0),), seed=0))
    np.testing.assert_allclose(swept.damping, [40.0] * 3 + [2 * np.sqrt(10.0)] * 3, rtol=1e-15)
    np.testing.assert_array_equal(swept.stiffness, PROFILES["franka_ros"].stiffness)
    snap = snap_fit(controller="franka_ros2-stream").controller
    np.testing.assert_array_equal(snap.stiffness, PROFILES["franka_ros2-stream"].stiffness)  # its published K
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
    with pytest.raises(ConfigError, match=r"--controller \(not given\): the sweep in .* used franka_ros"):
        _check_resumable(tmp_path, SweepConfig.for_scenario("peg-in-hole", iterations=1), axes)


# ---------------------------------------------------------------- each stack's profile, from its published source
#: The published values, written here from the sources the profiles cite (franka_ros: compliance_param.cfg,
#: the controller's header, franka_control_node.yaml; franka_ros2 jazzy v3.4.0: the fr3 example's on_init,
#: franka_hardware's robot.cpp, default_robot_behavior_utils.hpp), independently of ilckit.franka.
PUBLISHED = {
    "franka_ros": {"K": (200, 10), "k_ns": 0.5, "k_ns_start": 20.0, "from_zero": True, "delta": 1.0, "cutoff": 100.0,
                   "demo": False, "force": (20, 20, 20, 25, 25, 25), "torque": (20, 20, 18, 18, 16, 14, 12)},
    "franka_ros2-jazzy": {"K": (150, 10), "k_ns": 20.0, "k_ns_start": 20.0, "from_zero": False, "delta": None,
                          "cutoff": None, "demo": True, "force": (40, 40, 40, 35, 35, 35),
                          "torque": (35, 35, 32, 30, 29, 27, 24)},
    "franka_ros2-stream": {"K": (150, 10), "k_ns": 20.0, "k_ns_start": 20.0, "from_zero": False, "delta": None,
                           "cutoff": None, "demo": False, "force": (40, 40, 40, 35, 35, 35),
                           "torque": (35, 35, 32, 30, 29, 27, 24)},
}  # fmt: skip


@pytest.mark.parametrize("name", list(PUBLISHED))
def test_each_profile_has_its_stacks_published_constants(name: str, panda7_model) -> None:
    value, profile = PUBLISHED[name], PROFILES[name]
    assert profile.stiffness == (value["K"][0],) * 3 + (value["K"][1],) * 3
    assert (profile.nullspace_stiffness, profile.nullspace_stiffness_start) == (value["k_ns"], value["k_ns_start"])
    assert profile.gains_from_zero is value["from_zero"] and profile.demo_motion is value["demo"]
    assert profile.delta_tau_max == value["delta"] and profile.command_cutoff_hz == value["cutoff"]
    assert profile.filter_params == 0.005 and profile.pinv_damping == 0.2 and profile.orientation_error == "quaternion"
    assert profile.torque_rate_limit == pytest.approx(1000.0 - 1e-3, abs=1e-12)  # libfranka's kMaxTorqueRate
    assert profile.collision_force == value["force"] and profile.collision_torque == value["torque"]
    controller = FrankaExampleImpedance(panda7_model, profile=name)
    np.testing.assert_allclose(controller.damping, 2 * np.sqrt(controller.stiffness), rtol=1e-15)  # D = 2 sqrt(K)
    # libfranka's lowpassFilter gain at 100 Hz and 1 ms: 1e-3 / (1e-3 + 1 / (200 pi)) = 0.38586
    assert controller.command_gain == (pytest.approx(0.385869, abs=1e-6) if value["cutoff"] else 1.0)
    assert controller.rate_step == pytest.approx(LIBFRANKA_MAX_TORQUE_RATE * 1e-3, rel=1e-15)


def held(model: NominalModel, samples: int, offset=(0.0, 0.0, 0.0)) -> CartesianReference:
    position, rotation = model.pose(model.robot.q_home)
    return CartesianReference(
        np.arange(samples) * 1e-3,
        np.repeat((position + offset)[None], samples, 0),
        np.repeat(rotation[None], samples, 0),
    )


def test_activation_takes_the_measured_state_so_a_first_sample_is_no_step(panda7_model) -> None:
    """Both stacks: the equilibrium starts at the measured pose and q_ns at the measured q; a reference whose
    first sample is 3 cm away is reached through the filter, not as a step (first command: gravity alone)."""
    q = panda7_model.robot.q_home + 0.02
    position, _ = panda7_model.pose(q)
    target = held(panda7_model, 3, offset=(0.0, 0.03, 0.0)).position[0]
    for name in PROFILES:
        controller = FrankaExampleImpedance(panda7_model, profile=name, gains_from_zero=False, delta_tau_max=None)
        controller.start(held(panda7_model, 3, offset=(0.0, 0.03, 0.0)), 3)
        if name == "franka_ros2-jazzy":
            controller = FrankaExampleImpedance(panda7_model, profile=name, stream_hz=1000.0)  # every period
            controller.start(held(panda7_model, 3, offset=(0.0, 0.03, 0.0)), 3)
        gravity = pin.computeGeneralizedGravity(panda7_model.model, panda7_model.data, q).copy()
        tau = controller.torque(q, np.zeros(7), 0)
        np.testing.assert_allclose(controller.terms["equilibrium"][0, :3], position, atol=1e-15)
        np.testing.assert_allclose(tau, gravity, atol=1e-12)  # no error, no nullspace pull, no velocity
        np.testing.assert_allclose(controller.loop_state()["q_ns"], q, atol=0)
        controller.torque(q, np.zeros(7), 1)  # then a step of a = 0.005 toward the target
        np.testing.assert_allclose(
            controller.terms["equilibrium"][1, :3], position + 0.005 * (target - position), atol=1e-12
        )


def test_franka_ros_ramps_its_gains_from_zero(panda7_model) -> None:
    """franka_ros: K and D start at 0 and follow K_k = K (1 - (1 - a)^k); k_ns runs from the header's 20 to the
    reconfigured 0.5; franka_ros2 starts at its targets. Read off the Cartesian force at a fixed 1 cm error."""
    q = panda7_model.robot.q_home
    samples, a = 400, 0.005
    for name in ("franka_ros", "franka_ros2-stream"):
        controller = FrankaExampleImpedance(panda7_model, profile=name, filter_params=a)
        controller.start(held(panda7_model, samples), samples)
        controller.torque(q, np.zeros(7), 0)  # activation at home
        controller._p_d[:] += [0.0, 0.0, 0.01]  # hold a 1 cm error (the filter would close it)
        kns = []
        for k in range(1, samples):
            controller._p_d[:] = controller.terms["equilibrium"][0, :3] + [0.0, 0.0, 0.01]
            controller.torque(q, np.zeros(7), k)
            kns.append(float(controller.loop_state()["kns_now"][0]))
        k = np.arange(1, samples)
        ramp = 1 - (1 - a) ** k if name == "franka_ros" else np.ones_like(k, dtype=float)
        np.testing.assert_allclose(controller.terms["force"][1:, 2], controller.stiffness[2] * 0.01 * ramp, rtol=1e-9)
        start, target = PROFILES[name].nullspace_stiffness_start, PROFILES[name].nullspace_stiffness
        np.testing.assert_allclose(kns, target + (start - target) * (1 - a) ** (k + 1), rtol=1e-12)


def test_franka_ros_low_passes_the_command_then_limits_its_rate(panda7_model) -> None:
    """franka_control's 100 Hz low-pass and libfranka's rate limit, both against tau_J_d: a command that jumps by
    D_tau goes out as tau_J_d + min(g D_tau, 1 N m - 1e-6) per joint (gains at targets, the controller's own
    limit off)."""
    q = panda7_model.robot.q_home
    changes = {"gains_from_zero": False, "delta_tau_max": None, "filter_params": 1.0, "nullspace_stiffness": 0.0,
               "nullspace_stiffness_start": 0.0}  # fmt: skip
    path = FrankaExampleImpedance(panda7_model, **changes)
    bare = FrankaExampleImpedance(panda7_model, **changes, command_cutoff_hz=None, torque_rate_limit=None)
    reference = held(panda7_model, 3, offset=(0.0, 0.0, 0.002))
    gravity = pin.computeGeneralizedGravity(panda7_model.model, panda7_model.data, q).copy()
    out = []
    for controller in (path, bare):
        controller.start(reference, 3)
        out.append([controller.torque(q, np.zeros(7), k) - gravity for k in range(3)])
    demand = np.array(out[1][1])  # the equilibrium reached the target at period 1
    g, step = path.command_gain, LIBFRANKA_MAX_TORQUE_RATE * 1e-3
    np.testing.assert_allclose(out[0][1], np.clip(g * demand, -step, step), atol=1e-12)
    assert np.abs(g * demand).max() < step  # a 2 mm error: the low-pass alone acts here
    np.testing.assert_allclose(out[0][2], out[0][1] + np.clip(g * (demand - out[0][1]), -step, step), atol=1e-9)


def test_jazzys_example_follows_its_demo_arc_not_the_stream(panda7_model) -> None:
    """franka_ros2 jazzy: a period that no streamed pose reached targets p_0 + (0.1 sin phi, 0, 0.1 (cos phi - 1)),
    phi = pi/4 (1 - cos(pi t / 5)); the equilibrium is the filter's recursion over that target sequence. Closed loop
    on the calibrated arm: a streamed 5 cm offset in y at 100 Hz moves the TCP by a tenth of it, the arc by all."""
    from ilckit.franka import demo_offset
    from ilckit.sim.typical import typical_mismatch

    q = panda7_model.robot.q_home
    samples, every = 1000, 2  # the profile's 500 Hz stream at 1 kHz
    controller = FrankaExampleImpedance(panda7_model, profile="franka_ros2-jazzy")
    reference = held(panda7_model, samples, offset=(0.0, 0.05, 0.0))
    controller.start(reference, samples)
    for k in range(samples):
        controller.torque(q, np.zeros(7), k)
    p0, _ = panda7_model.pose(q)
    a = 0.005
    expected, p_d = [], p0.copy()
    for k in range(samples):
        expected.append(p_d.copy())
        target = reference.position[k] if k % every == 0 else p0 + np.array(demo_offset(k * 1e-3))
        p_d = a * target + (1 - a) * p_d
    np.testing.assert_allclose(controller.terms["equilibrium"][:, :3], expected, atol=1e-12)
    assert demo_offset(5.0) == pytest.approx((0.1, 0.0, -0.1), abs=1e-12)  # the arc's far end at half the period
    # closed loop, 6 s: the TCP does what the fork does on the mixed target, the arc's 90 % and the offset's 10 %
    robot = panda7_model.robot
    samples = 6001
    reference = held(panda7_model, samples, offset=(0.0, 0.05, 0.0))
    arc = np.array([demo_offset(k * 1e-3) for k in range(samples)])
    k = np.arange(samples)  # the period's target: the stream's every 10th, else the arc
    mixed_position = np.where((k % 10 == 0)[:, None], reference.position, p0 + arc)
    mixed = CartesianReference(reference.t, mixed_position, reference.rotation)
    runs = {}
    for name, stream_hz, ref in (("franka_ros2-jazzy", 100.0, reference), ("franka_ros2-stream", None, mixed),
                                 ("fork on the offset", 100.0, reference)):  # fmt: skip
        profile = "franka_ros2-stream" if name.startswith("fork") else name
        controller = FrankaExampleImpedance(panda7_model, profile=profile, stream_hz=stream_hz)
        runs[name] = run_trial(Plant(robot, mismatch=typical_mismatch(robot, 0)), controller, ref, q0=q,
                               progress=False)["pose"][:, :3] - p0  # fmt: skip
    np.testing.assert_allclose(runs["franka_ros2-jazzy"], runs["franka_ros2-stream"], atol=2e-3)
    moved = np.abs(runs["franka_ros2-jazzy"][-1, [0, 2]]).max()
    assert moved > 0.01  # the demo arc moves the TCP by centimetres
    assert runs["fork on the offset"][-1, 1] > 5 * runs["franka_ros2-jazzy"][-1, 1]  # the fork follows the offset
