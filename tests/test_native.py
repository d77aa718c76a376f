"""The compiled loop (ilckit._loop) against the Python reference loop: the same trials to 1e-9."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ilckit import native
from ilckit.control import CartesianImpedance, ComputedTorque
from ilckit.control.dob import PAPER_CUTOFFS, DisturbanceObserver
from ilckit.errors import ConfigError
from ilckit.model import NominalModel
from ilckit.references import CartesianReference, JointReference, point_to_point, sinusoid_mixture
from ilckit.runner import cartesian_signals, run_trial
from ilckit.sim.plant import Plant
from ilckit.sim.scene import Scene, Shape
from ilckit.sim.sensors import Sensors
from ilckit.sim.typical import typical_mismatch

ATOL = 1e-9


def assert_same(a: np.ndarray, b: np.ndarray, name: str) -> None:
    np.testing.assert_allclose(a, b, atol=ATOL, rtol=0, err_msg=name)


def run_both(make_plant, make_controller, reference, **kwargs):  # type: ignore[no-untyped-def]
    """The same trial on two identically built fresh plants, Python loop then compiled loop."""
    out = {}
    for backend in ("python", "native"):
        plant, controller = make_plant(), make_controller()
        trial = run_trial(plant, controller, reference, progress=False, backend=backend, **kwargs)
        assert trial.metadata["backend"] == backend
        out[backend] = (trial, plant, controller)
    (py, py_plant, py_ctrl), (nat, nat_plant, nat_ctrl) = out["python"], out["native"]
    assert py.arrays.keys() == nat.arrays.keys()
    for name, values in py.arrays.items():
        assert_same(values, nat.arrays[name], name)
    assert {k: v for k, v in py.metadata.items() if k not in ("backend", "reflex")} == {
        k: v for k, v in nat.metadata.items() if k not in ("backend", "reflex")
    }
    assert ("reflex" in py.metadata) == ("reflex" in nat.metadata)
    if "reflex" in py.metadata:  # estimated from the recorded signals: equal to their tolerance
        a, b = py.metadata["reflex"], nat.metadata["reflex"]
        assert a["thresholds"] == b["thresholds"] and (a["crossed"] is None) == (b["crossed"] is None)
        if a["crossed"] is not None:
            assert a["crossed"]["sample"] == b["crossed"]["sample"]
            assert a["crossed"]["value"] == pytest.approx(b["crossed"]["value"], abs=ATOL)
    # the state a following trial (in either loop) starts from
    for attr in ("q", "qd", "_prev"):
        assert_same(getattr(py_plant.sensors, attr), getattr(nat_plant.sensors, attr), f"sensors.{attr}")
    assert_same(py_plant.data.qpos, nat_plant.data.qpos, "data.qpos")
    assert_same(py_plant.data.qvel, nat_plant.data.qvel, "data.qvel")
    assert py_plant.data.time == pytest.approx(nat_plant.data.time, abs=1e-12)
    if getattr(py_ctrl, "dob", None) is not None:
        for attr in ("_s1", "_s2", "_out"):
            assert_same(getattr(py_ctrl.dob, attr), getattr(nat_ctrl.dob, attr), f"dob.{attr}")
    return py, nat


def test_extension_is_built() -> None:
    assert native.available(), native.why_not(None, None)


# ------------------------------------------------------------------ impedance (Panda)


def test_panda_impedance_free_space_typical_mismatch(panda, panda_model) -> None:
    """Sigmoid friction and mass mismatch, raw backward-difference velocity."""
    position, rotation = panda_model.pose(panda.q_home)
    reference = point_to_point(position, rotation, np.array([0.05, 0.15, 0.10]), 2.0, 1e-3)
    py, _ = run_both(
        lambda: Plant(panda, mismatch=typical_mismatch(panda, 0)), lambda: CartesianImpedance(panda_model), reference
    )
    assert np.ptp(py["q"], axis=0).max() > 0.1  # the arm moved
    assert np.abs(py["term_force"]).max() > 1.0


def test_panda_impedance_contact_feedforward_coriolis(panda, panda_model) -> None:
    """A ball tool pressed into a table while sliding, with a feedforward wrench, Coriolis cancellation,
    torque saturation, quantized encoders and two physics substeps."""
    position, rotation = panda_model.pose(panda.q_home)
    radius = 0.01
    scene = Scene().add_table(top_height=position[2] - radius, center=(position[0], position[1]))
    scene.add_tool(Shape("ball", "sphere", (radius,)))
    samples = 1501
    t = np.arange(samples) * 1e-3
    target = np.repeat(position[None], samples, 0)
    target[:, 2] -= 0.03
    target[:, 1] += 0.05 * np.sin(2 * np.pi * t)
    feedforward = np.zeros((samples, 6))
    feedforward[:, 2] = -2.0
    feedforward[:, 0] = 40.0 * (t > 1.2)  # large enough to saturate some joints
    reference = CartesianReference(t, target, np.repeat(rotation[None], samples, 0), feedforward)

    def plant() -> Plant:
        return Plant(
            panda, mismatch=typical_mismatch(panda, 0), scene=scene, sensors=Sensors(resolution=1e-5), substeps=2
        )

    py, _ = run_both(plant, lambda: CartesianImpedance(panda_model, coriolis=True), reference, q0=panda.q_home)
    assert np.abs(py["tau_ext"]).max() > 0.5  # the table pushes back
    assert np.any(np.abs(py["tau"]) >= panda.tau_max - 1e-12)  # saturated


def test_panda_snap_fit_scene_with_its_own_joints() -> None:
    """The snap-fit's latch pawls are slide joints after the robot's (nq = nv = 8, nu = 6): both loops agree."""
    from ilckit.scenarios.snap_fit import snap_fit

    def scenario():  # type: ignore[no-untyped-def]
        return snap_fit(seed=1)

    first = scenario()
    assert first.plant.model.nq == first.plant.n + 2 and native.supports(first.plant, first.controller)
    py, _ = run_both(lambda: scenario().plant, lambda: scenario().controller, first.desired, q0=first.q0)
    assert np.abs(py["tau_ext"]).max() > 0.5  # the switch met the fixture


def test_a_scene_joint_before_the_robots_is_refused(panda, panda_model) -> None:
    """The loop reads qpos[:n]: a model whose first joint is not the robot's runs on the Python loop, for a reason."""
    import mujoco

    plant = Plant(panda)
    xml = "<mujoco><worldbody><body><freejoint/><geom size='0.1'/></body>"
    xml += "".join(f"<body><joint name='j{i}' type='hinge'/><geom size='0.1'/></body>" for i in range(plant.n))
    xml += "</worldbody><actuator>" + "".join(f"<motor joint='j{i}'/>" for i in range(plant.n)) + "</actuator></mujoco>"
    plant.model = mujoco.MjModel.from_xml_string(xml)  # nq 13, nv 12, nu 6: the sizes alone would pass
    assert "first joints, one coordinate each" in native.why_not(plant, CartesianImpedance(panda_model))


def test_redundant_panda_non_square_jacobian() -> None:
    """All 7 Panda joints: a 6 x 7 Jacobian in the controller and least squares in cartesian_signals."""
    from ilckit.robots import build_robot
    from ilckit.robots.panda import JOINT7_LOCK, Q_HOME, robots_dir

    root = robots_dir()
    robot = build_robot(
        root / "panda_description" / "urdf" / "panda.urdf",
        name="panda7",
        ee_frame="panda_hand_tcp",
        lock={"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0},
        package_dirs={"example-robot-data/robots": root},
        q_home=np.r_[Q_HOME, JOINT7_LOCK],
    )
    model = NominalModel(robot)
    position, rotation = model.pose(robot.q_home)
    reference = point_to_point(position, rotation, np.array([0.0, 0.1, 0.05]), 1.2, 1e-3)
    py, _ = run_both(lambda: Plant(robot), lambda: CartesianImpedance(model), reference)
    tau_ext = np.random.default_rng(1).standard_normal(py["q"].shape)
    expected = cartesian_signals(model, py["q"], py["qd"], tau_ext)
    got = native.cartesian_signals(model, py["q"], py["qd"], tau_ext)
    for name in ("pose", "twist", "wrench_ext"):
        assert_same(expected[name], got[name], name)


# ------------------------------------------------------------------ computed torque (RA605)


def ra605_reference(ra605, duration: float = 1.5) -> JointReference:  # type: ignore[no-untyped-def]
    base = sinusoid_mixture(ra605.q_home, duration, 1e-3)
    t = base.t
    offset = 1e-3 * np.sin(2 * np.pi * 1.5 * t)[:, None] * np.ones(ra605.dof)
    feedforward = 0.5 * np.cos(2 * np.pi * t)[:, None] * np.linspace(1.0, 2.0, ra605.dof)
    return JointReference(t=t, q=base.q, qd=base.qd, qdd=base.qdd, offset=offset, feedforward=feedforward)


@pytest.mark.parametrize("with_dob", [False, True], ids=["ct", "ct+dob"])
def test_ra605_computed_torque_noise_typical_mismatch(ra605, ra605_model, with_dob: bool) -> None:
    """Viscous, Coulomb, mass and armature mismatch plus torque noise; robot encoders; r and u_ILC."""
    mismatch = dataclasses.replace(typical_mismatch(ra605, 0), torque_noise=0.5, torque_offset=0.2, seed=3)

    def controller() -> ComputedTorque:
        dob = DisturbanceObserver(PAPER_CUTOFFS, 1e-3) if with_dob else None
        return ComputedTorque(ra605_model, dob=dob)

    py, _ = run_both(lambda: Plant(ra605, mismatch=mismatch), controller, ra605_reference(ra605))
    assert np.abs(py["term_u_dob"]).max() > 0 if with_dob else not np.any(py["term_u_dob"])


@pytest.mark.parametrize(
    "sensors",
    [Sensors(resolution=2e-4, velocity_cutoff=40.0), Sensors(resolution=None, velocity_cutoff="exact")],
    ids=["quantized+lowpass", "exact"],
)
def test_ra605_sensor_modes(ra605, ra605_model, sensors: Sensors) -> None:
    mismatch = dataclasses.replace(typical_mismatch(ra605, 1), torque_noise=0.3)
    run_both(
        lambda: Plant(ra605, mismatch=mismatch, sensors=sensors),
        lambda: ComputedTorque(ra605_model, dob=DisturbanceObserver(PAPER_CUTOFFS, 1e-3)),
        ra605_reference(ra605, 1.2),
    )


def test_successive_trials_mix_backends(ra605, ra605_model) -> None:
    """Noise continues the plant's stream across trials, whichever loop ran the previous one."""
    mismatch = dataclasses.replace(typical_mismatch(ra605, 0), torque_noise=0.5)
    reference = ra605_reference(ra605, 1.2)
    trials = {}
    for order in (("python", "python"), ("native", "python"), ("python", "native")):
        plant, controller = Plant(ra605, mismatch=mismatch), ComputedTorque(ra605_model, dob=DisturbanceObserver())
        trials[order] = [run_trial(plant, controller, reference, progress=False, backend=b) for b in order]
    for order in (("native", "python"), ("python", "native")):
        for a, b in zip(trials[("python", "python")], trials[order], strict=True):
            for name in ("q", "tau", "tau_ext", "term_u_dob"):
                assert_same(a[name], b[name], name)


# ------------------------------------------------------------------ what is refused, and the glue


def simple_setup(panda, panda_model):  # type: ignore[no-untyped-def]
    position, rotation = panda_model.pose(panda.q_home)
    reference = point_to_point(position, rotation, np.array([0.0, 0.05, 0.0]), 1.2, 1e-3)
    return Plant(panda), CartesianImpedance(panda_model), reference


def test_unknown_controllers_are_refused_and_wrenches_run_compiled(panda, panda_model) -> None:
    plant, controller, reference = simple_setup(panda, panda_model)
    assert native.supports(plant, controller)
    for wrench in (lambda t: np.zeros(6), np.zeros(6)):  # a wrench, constant or of time, runs compiled
        assert run_trial(plant, controller, reference, wrench=wrench, progress=False).metadata["backend"] == "native"

    class Tweaked(CartesianImpedance):
        pass

    assert "Tweaked" in native.why_not(plant, Tweaked(panda_model))
    with pytest.raises(ConfigError, match="Tweaked"):
        run_trial(plant, Tweaked(panda_model), reference, backend="native", progress=False)
    trial = run_trial(plant, Tweaked(panda_model), reference, progress=False)
    assert trial.metadata["backend"] == "python"  # auto falls back
    assert run_trial(plant, controller, reference, wrench=np.zeros(6), progress=False).metadata["backend"] == "native"
    for bad, where in (
        (np.zeros(5), "wrench is"),
        ("abc", "wrench is 'abc'"),
        (lambda t: [0.0] * 5 + [np.nan if t > 0.1 else 0.0], "wrench at t = 0.101 s"),
    ):
        with pytest.raises(ConfigError, match=f"{where}.*give 6 finite numbers"):
            run_trial(plant, controller, reference, wrench=bad, progress=False)


@pytest.mark.parametrize("kind", ["constant", "time-varying"])
def test_an_external_wrench_runs_the_same_in_both_loops(panda, panda_model, kind: str) -> None:
    """J^T F at each sample's state, added to the plant's torque and to tau_ext, as the Python loop applies it."""
    position, rotation = panda_model.pose(panda.q_home)
    reference = point_to_point(position, rotation, np.array([0.05, 0.1, -0.05]), 1.5, 1e-3)
    constant = np.array([3.0, -2.0, 4.0, 0.1, -0.2, 0.3])
    wrench = (
        constant if kind == "constant" else (lambda t: constant * np.sin(3.0 * t) + [0, 0, 5.0 * (t > 0.7), 0, 0, 0])
    )
    py, _ = run_both(
        lambda: Plant(panda, mismatch=typical_mismatch(panda, 0)), lambda: CartesianImpedance(panda_model), reference,
        wrench=wrench,
    )  # fmt: skip
    last = constant if kind == "constant" else wrench(py.t[-1])
    # the estimate J^-T tau_ext recovers the applied wrench (no contact: tau_ext is J^T F alone) to 2 mN, 2 mN m:
    # it uses the nominal kinematics at the encoder reading, the plant J^T F at its own state
    np.testing.assert_allclose(py["wrench_ext"][-1], last, atol=2e-3, rtol=0)


def test_a_changed_nominal_model_is_refused(panda) -> None:
    model = NominalModel(panda)
    plant, controller = Plant(panda), CartesianImpedance(model)
    assert native.supports(plant, controller)
    model.model.armature = model.model.armature + 0.1
    assert "changed" in native.why_not(plant, controller)


def test_progress_is_reported_and_its_errors_propagate(panda, panda_model) -> None:
    plant, controller, reference = simple_setup(panda, panda_model)
    samples = len(reference.t)
    controller.start(reference, samples)
    plant.reset(panda.q_home, periods=samples)
    arrays = [np.empty((samples, plant.n)) for _ in range(5)]
    seen: list[int] = []
    native.run_loop(plant, controller, samples, *arrays, progress=seen.append)
    assert seen == list(range(0, samples, samples // 50))

    def fail(k: int) -> None:
        if k > 100:
            raise KeyError("stop")

    plant.reset(panda.q_home, periods=samples)
    with pytest.raises(KeyError, match="stop"):
        native.run_loop(plant, controller, samples, *arrays, progress=fail)


def test_mujoco_errors_raise_as_in_python(panda, panda_model) -> None:
    import mujoco

    plant, controller, reference = simple_setup(panda, panda_model)
    plant.model.opt.integrator = 17  # mj_step calls mju_error
    for backend in ("python", "native"):
        with pytest.raises(mujoco.FatalError, match="invalid integrator"):
            run_trial(plant, controller, reference, backend=backend, progress=False)
    plant, controller, reference = simple_setup(panda, panda_model)
    assert run_trial(plant, controller, reference, progress=False).metadata["backend"] == "native"


def test_cartesian_signals(panda, panda_model) -> None:
    rng = np.random.default_rng(0)
    q = panda.q_home + 0.3 * rng.standard_normal((300, panda.dof))
    qd, tau_ext = rng.standard_normal((2, 300, panda.dof))
    expected = cartesian_signals(panda_model, q, qd, tau_ext)
    got = native.cartesian_signals(panda_model, q, qd, tau_ext)
    for name in ("pose", "twist", "wrench_ext"):
        assert_same(expected[name], got[name], name)
    q[5] = 0.0  # a singular configuration (wrist): least squares for every sample
    expected = cartesian_signals(panda_model, q, qd, tau_ext)
    got = native.cartesian_signals(panda_model, q, qd, tau_ext)
    for name in ("pose", "twist", "wrench_ext"):
        np.testing.assert_allclose(expected[name], got[name], atol=1e-7, rtol=0, err_msg=name)


def test_the_glue_reads_no_private_field() -> None:
    """native.py takes each object's state from its loop_state(); the only underscore name it reads is MuJoCo's
    own handle of mjModel and mjData (``_address``)."""
    import ast
    from pathlib import Path

    tree = ast.parse(Path(native.__file__).read_text())
    private = {
        node.attr
        for node in ast.walk(tree)
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__")
    }
    assert private == {"_address"}


def test_the_python_loop_calls_a_wrench_function_as_the_trial_runs(panda, panda_model) -> None:
    """backend="python" evaluates the function at each sample while it runs (it may read the plant); the
    compiled loop evaluates it at every sample time before it starts, so it must depend on t alone."""
    plant, controller, reference = simple_setup(panda, panda_model)
    push = np.array([0.0, 0.0, -20.0, 0.0, 0.0, 0.0])
    trial = run_trial(
        plant, controller, reference, wrench=lambda t: push if plant.data.time > 0.2 else None, backend="python"
    )
    np.testing.assert_allclose(trial["wrench_ext"][-1], push, atol=0.01)  # switched on by the plant's own clock
    assert np.abs(trial["wrench_ext"][:150]).max() == 0.0


@pytest.mark.parametrize(
    ("robot_name", "profile", "form"),
    [
        ("panda7", "franka_ros", "quaternion"),
        ("panda", "franka_ros", "quaternion"),
        ("panda7", "franka_ros", "axis-angle"),
        ("panda7", "franka_ros2-jazzy", "quaternion"),
        ("panda7", "franka_ros2-stream", "quaternion"),
    ],
)
def test_the_franka_example_runs_the_same_in_both_loops(robot_name: str, profile: str, form: str) -> None:
    """Each stack's profile, compiled as in Python: activation at the measured state, gain ramp, nullspace term,
    Coriolis, equilibrium filter, the demo target, and the torque path (the controller's rate limit, the
    hardware low-pass and rate limit), on a moving reference with contact (the 6-joint arm pressed onto a
    table) and on the free 7-joint arm; the controller's state after the trial too."""
    from ilckit.control import FrankaExampleImpedance
    from ilckit.model import NominalModel
    from ilckit.robots import get_robot

    robot = get_robot(robot_name)
    model = NominalModel(robot)
    position, rotation = model.pose(robot.q_home)
    reference = point_to_point(position, rotation, np.array([0.05, 0.1, -0.04]), 1.5, 1e-3)
    scene = None
    if robot_name == "panda":
        scene = Scene().add_table(top_height=position[2] - 0.03, center=(position[0], position[1]))
        scene.add_tool(Shape("ball", "sphere", (0.01,)))

    def plant() -> Plant:
        return Plant(robot, mismatch=typical_mismatch(robot, 0), scene=scene, substeps=2 if scene else 1)

    jumped = reference.position.copy()
    jumped[700:] += [0.0, 0.03, 0.0]  # a jump the unfiltered controller meets at the torque-rate limit
    reference = CartesianReference(reference.t, jumped, reference.rotation)
    controllers = {}
    for filter_params in (0.005, 1.0):
        changes = {"filter_params": filter_params, "orientation_error": form}
        if filter_params == 1.0:
            changes.update(command_cutoff_hz=None, gains_from_zero=False)  # the rate limits alone shape a jump

        def make(changes=changes):  # type: ignore[no-untyped-def]
            controllers.setdefault("made", []).append(FrankaExampleImpedance(model, profile=profile, **changes))
            return controllers["made"][-1]

        py, nat = run_both(plant, make, reference)
        py_state, nat_state = controllers["made"][-2].loop_state(), controllers["made"][-1].loop_state()
        for name in ("p_d", "q_d", "p_0", "q_ns", "tau_sent", "k_now", "d_now", "kns_now", "active"):
            assert_same(py_state[name], nat_state[name], f"controller.{name}")
        assert np.abs(py["term_tau_nullspace"]).max() > 1e-3  # the nullspace term acts
    steps = np.abs(np.diff(py["tau"], axis=0)).max()  # the command with the robot's gravity, which moves slowly
    assert 0.9 < steps < 1.0 + 0.01  # the rate limit binds at 1 N m per sample (gravity's change below 0.01)
    if scene is not None:
        assert np.abs(py["wrench_ext"]).max() > 1.0  # the table pushes back


@pytest.mark.parametrize("case", ["no Coriolis", "a finger on a branch"])
def test_the_franka_example_bias_torques_run_the_same_in_both_loops(case: str) -> None:
    """The compiled loop's one-pass bias torques against Pinocchio's nonLinearEffects and computeGeneralizedGravity
    (the Python loop): gravity alone, and on a tree with a prismatic joint off the chain (the Panda's finger kept
    moving: its joint is no parent of the TCP's)."""
    from pathlib import Path

    from ilckit.control import FrankaExampleImpedance
    from ilckit.model import NominalModel
    from ilckit.robots import get_robot
    from ilckit.robots.panda import robots_dir

    if case == "no Coriolis":
        robot, changes = get_robot("panda7"), {"coriolis": False}
    else:
        root = robots_dir()
        robot = get_robot(
            str(Path(root) / "panda_description" / "urdf" / "panda.urdf"), ee_frame="panda_hand_tcp",
            keep=("panda_finger_joint1",), lock={"panda_finger_joint2": 0.02},
            package_dirs={"example-robot-data/robots": root},
        )  # fmt: skip
        changes = {}
    model = NominalModel(robot)
    position, rotation = model.pose(robot.q_home)
    reference = point_to_point(position, rotation, np.array([0.05, 0.1, -0.04]), 1.5, 1e-3)

    def make() -> FrankaExampleImpedance:
        return FrankaExampleImpedance(model, profile="franka_ros2-stream", **changes)

    def plant() -> Plant:
        return Plant(robot, mismatch=typical_mismatch(robot, 0)) if case == "no Coriolis" else Plant(robot)

    py, nat = run_both(plant, make, reference)
    assert np.abs(py["qd"]).max() > 0.05  # the arm moves: velocity-dependent terms act


# ------------------------------------------------------------------ one declaration per loop field


def _loop_objects(name: str, panda, panda_model, ra605, ra605_model):  # type: ignore[no-untyped-def]
    """A plant and a started controller whose class (or observer) is ``name``, and the object of that class.

    The plants carry every optional part the loop reads (the Panda's sigmoid friction, torque noise).
    """
    from ilckit.control import FrankaExampleImpedance

    if name in ("ComputedTorque", "DisturbanceObserver"):
        plant = Plant(ra605, mismatch=dataclasses.replace(typical_mismatch(ra605, 0), torque_noise=0.01))
        controller = ComputedTorque(ra605_model, dob=DisturbanceObserver())
        q = np.tile(ra605.q_home, (50, 1))
        controller.start(JointReference(np.arange(50) * 1e-3, q, np.zeros_like(q), np.zeros_like(q)), 50)
        plant.reset(ra605.q_home, periods=50)
    else:
        plant = Plant(panda, mismatch=dataclasses.replace(typical_mismatch(panda, 0), torque_noise=0.01))
        _, controller, reference = simple_setup(panda, panda_model)
        if name == "FrankaExampleImpedance":
            controller = FrankaExampleImpedance(panda_model)
        controller.start(reference, len(reference.t))
        plant.reset(panda.q_home, periods=50)
    assert plant.loop_state()["noise"] is not None
    assert plant.loop_state()["phi1"] is not None or plant.robot.name == "ra605"  # the Panda's sigmoid friction
    owner = {"Plant": plant, "SensorState": plant.sensors, "DisturbanceObserver": getattr(controller, "dob", None)}
    return plant, controller, owner.get(name, controller)


def _run_short(plant, controller) -> None:  # type: ignore[no-untyped-def]
    arrays = [np.empty((50, plant.n)) for _ in range(5)]
    native.run_loop(plant, controller, 50, *arrays, wrenches=np.array([[1.0, -2.0, 3.0, 0.1, 0.2, -0.1]]))


def _loop_classes() -> set[str]:
    """Every class the compiled loop reads: the plant, its sensors, the observer and each class declaring a LOOP."""
    import inspect

    from ilckit import control

    declared = {c.__name__ for _, c in inspect.getmembers(control, inspect.isclass) if vars(c).get("LOOP") is not None}
    assert declared  # the controllers are found
    return {"Plant", "SensorState", "DisturbanceObserver", *declared}


LOOP_CLASSES = (
    "Plant", "SensorState", "CartesianImpedance", "FrankaExampleImpedance", "ComputedTorque", "DisturbanceObserver",
)  # fmt: skip


def test_the_declaration_test_covers_every_class_the_loop_reads() -> None:
    assert set(LOOP_CLASSES) == _loop_classes()
    assert set(native._loop.CONTROLLERS) == {"impedance", "franka_example", "computed_torque"}


@pytest.mark.parametrize("name", LOOP_CLASSES)
def test_every_declared_loop_field_reaches_the_compiled_loop(name, panda, panda_model, ra605, ra605_model) -> None:
    """Each class's LOOP_FIELDS is exactly what loop.cpp reads of it: the trial runs as declared (with friction,
    noise and a wrench, so every optional field is present); with any one field left out of the declaration
    (and of loop_state()) the loop refuses it as read but undeclared, and a declared field it never reads is
    refused too, so no field of the declaration is dead and none is missing."""
    from ilckit import loop_fields as lf

    plant, controller, obj = _loop_objects(name, panda, panda_model, ra605, ra605_model)
    cls, declared, state = type(obj), type(obj).LOOP_FIELDS, obj.loop_state
    assert type(obj).__name__ == name and set(state()) == set(lf.names(declared))
    _run_short(plant, controller)  # every declared field read, none asked for that is not declared
    owner = "ComputedTorque.dob" if name == "DisturbanceObserver" else name
    try:
        for field in declared:
            cls.LOOP_FIELDS = tuple(f for f in declared if f is not field)
            obj.loop_state = lambda field=field: {k: v for k, v in state().items() if k != field.name}
            with pytest.raises(ValueError, match=rf"loop.cpp reads {owner}\.{field.name}, which {name}.LOOP_FIELDS"):
                _run_short(plant, controller)
        cls.LOOP_FIELDS = (*declared, lf.number("unused"))
        obj.loop_state = lambda: {**state(), "unused": 1.0}
        with pytest.raises(ValueError, match=rf"{name}.LOOP_FIELDS declares loop fields that loop.cpp never reads: un"):
            _run_short(plant, controller)
    finally:
        cls.LOOP_FIELDS = declared
        del obj.loop_state
    _run_short(plant, controller)


def test_every_trial_field_reaches_the_compiled_loop(panda, panda_model, ra605, ra605_model, monkeypatch) -> None:
    """The trial's own fields (native.TRIAL_FIELDS) the same way, for a Cartesian and a joint controller; a
    controller that declares records it does not write is refused (they would come back unwritten)."""
    from ilckit import loop_fields as lf
    from ilckit.trial import POSE

    for name in ("CartesianImpedance", "ComputedTorque"):
        plant, controller, _ = _loop_objects(name, panda, panda_model, ra605, ra605_model)
        declared = native.trial_fields(type(controller).LOOP_RECORDS)
        for field in declared:
            monkeypatch.setattr(native, "trial_fields", lambda records, field=field, d=declared: tuple(
                f for f in d if f is not field
            ))  # fmt: skip
            pack = native.pack
            monkeypatch.setattr(native, "pack", lambda owner, decl, values, field=field, pack=pack: pack(
                owner, decl, {k: v for k, v in values.items() if owner != "trial" or k != field.name}
            ))  # fmt: skip
            with pytest.raises(ValueError, match=rf"loop.cpp reads trial\.{field.name}, which ilckit.native.TRIAL"):
                _run_short(plant, controller)
            monkeypatch.undo()
        _run_short(plant, controller)
    monkeypatch.setattr(ComputedTorque, "LOOP_RECORDS", (POSE,))
    with pytest.raises(
        ValueError, match="ilckit.native.TRIAL_FIELDS declares loop fields that loop.cpp never reads: po"
    ):
        _run_short(plant, controller)
    assert lf.names(native.trial_fields(())) == ("q", "qd", "tau", "q_true", "tau_ext", "wrench")


def test_loop_state_must_match_its_declaration(panda, panda_model) -> None:
    """The glue refuses a loop_state() that gives a name the class does not declare, leaves one out, or gives None
    for a field that is not optional; the extension refuses an array of another shape than the declared one."""
    plant, controller, reference = simple_setup(panda, panda_model)
    controller.start(reference, len(reference.t))
    plant.reset(panda.q_home, periods=50)
    state = controller.loop_state
    try:
        controller.loop_state = lambda: {**state(), "extra": 1.0}
        with pytest.raises(RuntimeError, match=r"missing \[\], undeclared \['extra'\]"):
            _run_short(plant, controller)
        controller.loop_state = lambda: {k: v for k, v in state().items() if k != "damping"}
        with pytest.raises(RuntimeError, match=r"missing \['damping'\]"):
            _run_short(plant, controller)
        controller.loop_state = lambda: {**state(), "damping": None}
        with pytest.raises(RuntimeError, match="damping is None but LOOP_FIELDS does not declare it optional"):
            _run_short(plant, controller)
        controller.loop_state = lambda: {**state(), "damping": np.zeros(5)}
        with pytest.raises(ValueError, match=r"CartesianImpedance.damping must be a C-contiguous float64 .* \(6,\)"):
            _run_short(plant, controller)
        controller.loop_state = lambda: {**state(), "position": np.zeros((10, 3))}  # fewer rows than samples
        with pytest.raises(ValueError, match=r"position must be .* of shape \(>=50, 3\)"):
            _run_short(plant, controller)
    finally:
        del controller.loop_state
    arrays = [np.empty((50, plant.n)) for _ in range(5)]
    for rows in (2, 49):  # a wrench has one row or one per sample
        with pytest.raises(ValueError, match=r"trial.wrench must be .* of shape \(1 or >=50, 6\)"):
            native.run_loop(plant, controller, 50, *arrays, wrenches=np.zeros((rows, 6)))
    short = [np.empty((49, plant.n)) for _ in range(5)]  # the records hold fewer samples than the trial runs
    with pytest.raises(ValueError, match=r"trial.q must be .* of shape \(>=50, 6\)"):
        native.run_loop(plant, controller, 50, *short)
    _run_short(plant, controller)


def test_loop_cpp_refuses_a_declaration_that_promises_less_than_it_reads(ra605, ra605_model, monkeypatch) -> None:
    """The shapes loop.cpp's arithmetic needs are checked against each array, whatever the declaration says:
    a smaller declared shape, an optional field loop.cpp cannot do without, a field declared twice."""
    from ilckit import loop_fields as lf

    plant, controller, obs = _loop_objects("DisturbanceObserver", None, None, ra605, ra605_model)
    declared, state = DisturbanceObserver.LOOP_FIELDS, obs.loop_state
    smaller = tuple(lf.read("bq", 1, "n") if f.name == "bq" else f for f in declared)
    monkeypatch.setattr(DisturbanceObserver, "LOOP_FIELDS", smaller)
    monkeypatch.setattr(obs, "loop_state", lambda: {**state(), "bq": np.ascontiguousarray(state()["bq"][:1])})
    with pytest.raises(
        ValueError, match=r"loop.cpp reads ComputedTorque.dob.bq as shape \(3, 6\); the array is \(1, 6\)"
    ):
        _run_short(plant, controller)
    monkeypatch.undo()
    kp_optional = tuple(lf.read("kp", "n", optional=True) if f.name == "kp" else f for f in ComputedTorque.LOOP_FIELDS)
    monkeypatch.setattr(ComputedTorque, "LOOP_FIELDS", kp_optional)
    kp_state = controller.loop_state
    monkeypatch.setattr(controller, "loop_state", lambda: {**kp_state(), "kp": None})
    with pytest.raises(ValueError, match=r"ComputedTorque.kp is None; loop.cpp needs it"):
        _run_short(plant, controller)
    monkeypatch.undo()
    monkeypatch.setattr(ComputedTorque, "LOOP_FIELDS", (*ComputedTorque.LOOP_FIELDS, ComputedTorque.LOOP_FIELDS[0]))
    with pytest.raises(RuntimeError, match=r"LOOP_FIELDS declares \['kp'\] twice"):
        _run_short(plant, controller)
    monkeypatch.undo()
    _run_short(plant, controller)


def test_a_class_whose_loop_the_extension_does_not_know_runs_on_the_python_loop(panda, panda_model) -> None:
    plant, controller, reference = simple_setup(panda, panda_model)

    class Other(CartesianImpedance):
        LOOP = "some_other_loop"

    assert "declare a LOOP it knows (impedance, franka_example, computed_torque)" in native.why_not(
        plant, Other(panda_model)
    )
    assert run_trial(plant, Other(panda_model), reference, progress=False).metadata["backend"] == "python"


def test_a_loop_field_declaration_is_checked_when_it_is_written() -> None:
    from ilckit import loop_fields as lf

    for bad, match in (
        (lambda: lf.read("x"), "an array has a shape"),
        (lambda: lf.read("x", 3, "N"), "size 'N' at axis 1"),
        (lambda: lf.read("x", 0), "size 0 at axis 0"),
        (lambda: lf.Field("x", "vector"), "kind 'vector'"),  # type: ignore[arg-type]
        (lambda: lf.Field("x", "group"), "a group, and only a group, has a class"),
    ):
        with pytest.raises(ValueError, match=match):
            bad()


def test_the_extension_checks_the_packed_structure(panda, panda_model) -> None:
    """A malformed owner or group tuple is a ValueError from the binding, never a crash (the private API)."""
    plant, controller, reference = simple_setup(panda, panda_model)
    controller.start(reference, len(reference.t))
    plant.reset(panda.q_home, periods=50)
    native_model = native._native_model(controller.model)[0]
    objects = (plant, plant.sensors, controller)
    packed = [native.pack(type(o).__name__, type(o).LOOP_FIELDS, o.loop_state()) for o in objects]
    arrays = {name: np.empty((50, plant.n)) for name in ("q", "qd", "tau", "q_true", "tau_ext")}
    records = {name: np.empty((50, cols)) for name, cols in (("pose", 7), ("twist", 6), ("wrench_ext", 6))}
    trial = native.pack(
        "trial", native.trial_fields(CartesianImpedance.LOOP_RECORDS), {**arrays, **records, "wrench": None}
    )
    owners = (("Plant", "p"), ("SensorState", "s"), ("CartesianImpedance", "c"), ("trial", "t"))
    args = (native_model, "impedance", plant.model._address, plant.data._address, 50, plant.n)
    native._loop.run_loop(*args, owners, *packed, trial, None)  # well formed: runs
    plant.reset(panda.q_home, periods=50)
    with pytest.raises(ValueError, match=r"owners: \(name, declaration\)"):
        native._loop.run_loop(*args, (("Plant",), *owners[1:]), *packed, trial, None)
    with pytest.raises(ValueError, match="runs no controller named"):
        native._loop.run_loop(native_model, "other", *args[2:], owners, *packed, trial, None)
