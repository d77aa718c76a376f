"""From a run specification to a run: the one place a robot, plant, controller, reference and law are put together.

:func:`build` takes a :class:`~ilckit.spec.RunSpec` and returns a :class:`Run`: the robot,
the nominal model, the plant, the controller, the desired reference (or the scenario's
demonstration), the start, the law and the stop rules. ``ilckit simulate``, ``learn``,
``check irlc``, the sweeps and the reproductions' learning runs build through it, so one spec
gives one run whichever of these doors it comes in by.

Defaults, each in one place:

- plant: the robot's calibrated plant where it has one (the Panda, the RA605), else its typical
  mismatch (``typical``); ``nominal`` is the model itself.
- controller: the robot's (``impedance`` for a Franka or a URDF arm, ``computed-torque`` for the
  RA605) or the scenario's.
- reference: ``point-to-point`` for a Cartesian controller, ``sinusoids`` for a joint one;
  their durations in :data:`ilckit.references.REFERENCE_DURATIONS`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ilckit.analysis.reflex import collision_thresholds
from ilckit.control import ComputedTorque, DisturbanceObserver
from ilckit.control.base import Controller
from ilckit.controllers import CONTROLLERS, canonical, cartesian_controller, stream_warning
from ilckit.errors import ConfigError
from ilckit.franka import CollisionThresholds
from ilckit.gains import PAPER_DOB_CUTOFFS
from ilckit.learning.base import LearningLaw
from ilckit.learning.laws import LAWS, build_law, gains_of, law_options
from ilckit.model import NominalModel
from ilckit.references import (
    BUILTIN_REFERENCES,
    POINT_TO_POINT_DISPLACEMENT,
    POINT_TO_POINT_TIMING,
    REFERENCE_DURATIONS,
    CartesianReference,
    JointReference,
    load_reference_csv,
    point_to_point,
    sinusoid_mixture,
)
from ilckit.registry import resolve
from ilckit.robots import BUILTIN, defaults, get_robot, with_named_plants
from ilckit.robots.base import Robot
from ilckit.scenarios.base import Scenario
from ilckit.scenarios.registry import SCENARIOS
from ilckit.session import StopRules
from ilckit.sim.mismatch import Mismatch
from ilckit.sim.plant import Plant
from ilckit.sim.plants import PlantSpec, get_plant
from ilckit.sim.typical import typical_mismatch
from ilckit.spec import DEFAULT_ITERATIONS, RunSpec
from ilckit.trial import Trial
from ilckit.validate import broadcast

#: A built-in robot's controller unless a spec names one.
DEFAULT_CONTROLLER = {"panda": "impedance", "panda7": "impedance", "ra605": "computed-torque"}
#: The collision reflex's thresholds, for any Franka.
COLLISION = ("collision_force", "collision_torque")
#: The robots with named plants (``calibrated``, ``estimate``; :mod:`ilckit.sim.plants`).
NAMED_PLANTS = with_named_plants()


@dataclasses.dataclass
class Run:
    """Everything one run needs, built from a spec.

    Attributes:
        spec: The spec it was built from.
        robot: The robot, with the set-up's assumptions (``robot.assumptions``).
        model: The nominal model the controller knows.
        plant: The simulated robot.
        plant_spec: The named plant (None for ``typical`` and ``nominal``).
        controller: The controller closing the loop.
        controller_name: Its registered name.
        desired: The desired reference (xi_R or q_d), commanded in trial 0.
        trajectory: What ``desired`` is, in words (``point-to-point, 4 s``, ``scenario peg-in-hole``).
        q0: Initial joint positions of every trial (None: the robot's home).
        law: The learning law (None without a method).
        rules: The stop rules.
        scenario: The scenario, if the spec names one.
    """

    spec: RunSpec
    robot: Robot
    model: NominalModel
    plant: Plant
    plant_spec: PlantSpec | None
    controller: Controller
    controller_name: str
    desired: CartesianReference | JointReference
    trajectory: str
    q0: np.ndarray | None = None
    law: LearningLaw | None = None
    rules: StopRules = dataclasses.field(default_factory=StopRules)
    scenario: Scenario | None = None

    @property
    def space(self) -> str:
        """``cartesian`` or ``joint``: what the controller follows."""
        return CONTROLLERS[self.controller_name].space

    @property
    def warnings(self) -> tuple[str, ...]:
        """What the set-up assumed (a URDF robot's defaults, a stream the controller does not follow)."""
        return tuple(self.robot.assumptions)


def build(spec: RunSpec) -> Run:
    """The run ``spec`` describes.

    Raises:
        ConfigError: A setting that does not apply to the robot, controller or scenario, naming it.
        RobotError: A robot that cannot be built.
    """
    if spec.scenario is not None:
        return _build_scenario(spec)
    spec = spec.replace(robot=spec.robot or "panda")
    robot = _robot(spec)
    builtin = spec.robot in BUILTIN
    plant_spec, mismatch = _plant(spec, robot)
    model = NominalModel(robot)
    name = (
        canonical(spec.controller) if spec.controller else (DEFAULT_CONTROLLER[robot.name] if builtin else "impedance")
    )
    spec = spec.replace(plant=plant_name(spec, robot), controller=name)
    controller, robot = _controller(spec, name, robot, model, plant_spec)
    desired, trajectory = _reference(spec, name, robot, model)
    if spec.duration is None and spec.reference in (None, *REFERENCE_DURATIONS):  # the built-in's duration, recorded
        spec = spec.replace(duration=float(desired.t[-1]))
    robot = _collision(spec, name, robot)
    plant = Plant(robot, mismatch=mismatch, dt=spec.dt, substeps=1 if spec.substeps is None else spec.substeps)
    if spec.stop_at_reflex and collision_thresholds(controller, robot) is None:
        raise ConfigError(f"--stop-at-reflex: robot '{robot.name}' has no collision reflex (a Franka has one)")
    run = Run(spec, robot, model, plant, plant_spec, controller, name, desired, trajectory)
    return _learning(run)


def _build_scenario(spec: RunSpec) -> Run:
    entry = SCENARIOS[spec.scenario]  # type: ignore[index]
    if spec.robot not in (None, entry.robot) or spec.urdf:
        raise ConfigError(f"scenario {entry.name} is set up on robot {entry.robot}, not {spec.robot}")
    options = resolve(entry.options, spec.scenario_options, 6, f"--scenario {entry.name}")
    name = canonical(spec.controller or ("computed-torque" if entry.space == "joint" else "impedance"))
    if entry.space == "cartesian":
        check_gains(name, spec.gains)
        if CONTROLLERS[name].profile is None and set(spec.gains) & set(COLLISION):
            raise ConfigError(
                f"--collision-force, --collision-torque with --scenario {entry.name}: its Panda keeps franka_ros's "
                "thresholds; a Franka profile takes its own (--controller franka_ros, franka_ros2-jazzy, ...)"
            )
    scenario = entry.build(
        seed=spec.seed, plant=spec.plant, controller=spec.controller, gains=dict(spec.gains), dt=spec.dt,
        duration=spec.duration, **options,
    )  # fmt: skip
    if spec.substeps is not None:
        raise ConfigError(f"--substeps: scenario {entry.name} sets its own physics steps; give no --substeps")
    controller = scenario.controller
    recorded = {o.name: options[o.keyword] for o in entry.options if options[o.keyword] is not None}
    spec = spec.replace(robot=entry.robot, controller=name, scenario_options=recorded)  # its plant as given
    robot = scenario.plant.robot
    warning = stream_warning(name)
    if warning:
        robot = dataclasses.replace(robot, assumptions=(*robot.assumptions, warning))
    if spec.stop_at_reflex and collision_thresholds(controller, robot) is None:
        raise ConfigError(f"--stop-at-reflex: scenario {entry.name}'s robot '{robot.name}' has no collision reflex")
    named = scenario.parameters.get("plant")  # the named plant a scenario says it runs (the papers' do)
    if spec.plant is not None and not named:
        raise ConfigError(f"--plant {spec.plant}: scenario {entry.name} builds its own plant; give no --plant")
    plant_spec = named_plant(entry.robot, spec.plant or str(named)) if named and entry.robot in NAMED_PLANTS else None
    run = Run(
        spec, robot, controller.model, scenario.plant, plant_spec, controller, name, scenario.desired,  # type: ignore[attr-defined]
        f"scenario {entry.name} (its demonstration, {scenario.desired.t[-1]:.2f} s)", scenario.q0,  # type: ignore[arg-type]
        scenario=scenario,
    )  # fmt: skip
    run.spec = spec.replace(iterations=spec.iterations or entry.iterations, method=spec.method or entry.method)
    return _learning(run, scenario.success)


def _learning(run: Run, success: Callable[[Trial], bool] | None = None) -> Run:
    spec = run.spec = run.spec.replace(iterations=run.spec.iterations or DEFAULT_ITERATIONS)
    n = 6 if run.space == "cartesian" else run.robot.dof
    if spec.method is not None:
        run.law = build_law(spec.method, spec.law, gains_of(run.controller))
        spec = run.spec = spec.replace(method=LAWS.canonical(spec.method), law=law_options(spec.method, spec.law, n))
    elif spec.law:
        raise ConfigError(f"law options {', '.join(spec.law)} given without a method")
    if spec.stop_step is not None and len(spec.stop_step) not in (1, n):
        raise ConfigError(f"--stop-step has {len(spec.stop_step)} values; give 1 or {n} [m, rad]")
    run.rules = StopRules(
        max_iterations=spec.iterations, success=success, stop_on_success=spec.stop_on_success,
        tolerance=spec.tolerance, divergence_factor=spec.divergence_factor, max_contact_force=spec.max_contact_force,
        max_step=None if spec.stop_step is None else tuple(np.broadcast_to(spec.stop_step, (n,)).tolist()),
    )  # fmt: skip
    return run


def _robot(spec: RunSpec) -> Robot:
    urdf = dict(spec.urdf)
    known = {"ee_frame", "lock", "keep", "package_dirs", "inertials", "q_home", "tau_max"}
    unknown = sorted(set(urdf) - known)
    if unknown:
        raise ConfigError(f"urdf: unknown option(s) {', '.join(unknown)}; allowed: {', '.join(sorted(known))}")
    if spec.robot in BUILTIN and any(v not in (None, [], (), {}) for v in urdf.values()):
        given = ", ".join(sorted(k for k, v in urdf.items() if v not in (None, [], (), {})))
        raise ConfigError(f"{given} apply to a URDF robot, not to built-in '{spec.robot}'")
    if "package_dirs" in urdf:
        urdf["package_dirs"] = {k: Path(v) for k, v in urdf["package_dirs"].items()}
    urdf["keep"] = tuple(urdf.get("keep", ()))
    return get_robot(spec.robot, **urdf)


def plant_name(spec: RunSpec, robot: Robot) -> str:
    """The plant a spec runs on: its ``plant``, or the robot's default (``calibrated`` where it has named plants)."""
    if spec.plant is not None:
        return spec.plant
    return "calibrated" if robot.name in NAMED_PLANTS and spec.robot in BUILTIN else "typical"


def named_plant(robot: str, name: str) -> PlantSpec:
    """The named plant of a built-in robot (``calibrated``, ``estimate``, or a plant JSON file), as every door reads it.

    Raises:
        ConfigError: the robot has no named plants, or no plant of that name or file.
    """
    return get_plant(robot, name)


def plant_file_robot(path: str) -> str:
    """The robot a plant JSON file is for."""
    return PlantSpec.load(path).robot


def _plant(spec: RunSpec, robot: Robot) -> tuple[PlantSpec | None, Mismatch]:
    name = plant_name(spec, robot)
    if name == "nominal":
        return None, Mismatch(seed=spec.seed)
    if name == "typical":
        return None, typical_mismatch(robot, spec.seed)
    if spec.robot not in BUILTIN or robot.name not in NAMED_PLANTS:
        which = "a URDF robot has none yet" if spec.robot not in BUILTIN else f"{robot.name} has no named plants yet"
        raise ConfigError(f"--plant {name}: {which}; choose --plant typical (its typical mismatch) or nominal")
    plant_spec = named_plant(robot.name, name)
    return plant_spec, plant_spec.mismatch(spec.seed)


def _controller(
    spec: RunSpec, name: str, robot: Robot, model: NominalModel, plant_spec: PlantSpec | None
) -> tuple[Controller, Robot]:
    entry = CONTROLLERS[name]
    check_gains(name, spec.gains)
    gains = dict(spec.gains)
    collision = {k: gains.pop(k) for k in COLLISION if k in gains}
    builtin = spec.robot in BUILTIN
    if entry.space == "joint":
        dob = None
        if gains.get("dob"):
            default = PAPER_DOB_CUTOFFS if builtin else defaults.dob_cutoffs(robot)
            cutoffs = broadcast(gains.get("dob_cutoff", default), robot.dof)
            if cutoffs.shape != (robot.dof,):
                raise ConfigError(f"--dob-cutoff has {cutoffs.size} values; give 1 or {robot.dof} [Hz]")
            dob = DisturbanceObserver(cutoffs, spec.dt)
        elif "dob_cutoff" in gains:
            raise ConfigError("--dob-cutoff applies with --dob")
        bandwidth = gains.get("bandwidth")
        if bandwidth is None and robot.name != "ra605":
            bandwidth = [defaults.CT_BANDWIDTH]
        friction = None if plant_spec is None else plant_spec.nominal_friction  # the F0 the plant's controller knows
        controller = ComputedTorque(model, bandwidth=bandwidth, dob=dob, friction=friction, dt=spec.dt)
        return controller, robot
    stiffness, damping = gains.pop("stiffness", None), gains.pop("damping", None)
    if not builtin and entry.profile is None and (stiffness is None or damping is None):
        k, d, achieved = defaults.impedance_gains(robot, model, spec.dt)  # K, D from the arm's apparent mass
        stiffness, damping = (k if stiffness is None else stiffness), (d if damping is None else damping)
        targets = (defaults.IMPEDANCE_BANDWIDTH, defaults.ROTATION_BANDWIDTH)
        lowered = [
            f"{part} {w:.3g} rad/s (not {target:g})"
            for part, w, target in zip(("translation", "rotation"), achieved, targets, strict=True)
            if w < target - 1e-9
        ]
        if lowered:
            note = (f"default impedance bandwidth lowered: {', '.join(lowered)}, its sampled damping being "
                    f"unstable above at --dt {spec.dt:g}; --stiffness and --damping set others")  # fmt: skip
            robot = dataclasses.replace(robot, assumptions=(*robot.assumptions, note))
    if entry.profile is not None:
        gains.update(collision)
    controller = cartesian_controller(name, model, stiffness, damping, dt=spec.dt, **gains)
    warning = stream_warning(name)
    if warning:
        robot = dataclasses.replace(robot, assumptions=(*robot.assumptions, warning))
    return controller, robot


def check_gains(name: str, gains: dict[str, object]) -> None:
    """Refuse a setting the controller ``name`` does not take, naming its flag.

    Raises:
        ConfigError: A setting the controller's entry does not declare (``ilckit.controllers``).
    """
    declared = {o.name: o for o in CONTROLLERS[name].options}
    wrong = sorted(set(gains) - set(COLLISION) - set(declared))
    if wrong:
        flags = ", ".join("--" + w.replace("_", "-") for w in wrong)
        raise ConfigError(f"{flags} does not apply to --controller {name}")
    for key, value in gains.items():  # its kind as declared (a hand-edited run.toml); its sizes the controller checks
        if key in declared:
            declared[key].check_kind(value)


def _collision(spec: RunSpec, name: str, robot: Robot) -> Robot:
    """The robot with the spec's collision thresholds (a profile takes them as its own fields)."""
    given = {k: v for k, v in spec.gains.items() if k in ("collision_force", "collision_torque")}
    if not given or CONTROLLERS[name].profile is not None:
        return robot
    if robot.collision is None:
        raise ConfigError(f"--collision-force, --collision-torque: robot '{robot.name}' has no collision reflex")
    force = tuple(given.get("collision_force", robot.collision.force))
    torque = tuple(given.get("collision_torque", robot.collision.torque))
    return dataclasses.replace(robot, collision=CollisionThresholds(force, torque, "given"))  # type: ignore[arg-type]


def _reference(
    spec: RunSpec, name: str, robot: Robot, model: NominalModel
) -> tuple[CartesianReference | JointReference, str]:
    cartesian = CONTROLLERS[name].space == "cartesian"
    builtin = spec.robot in BUILTIN
    reference_name = spec.reference or ("point-to-point" if cartesian else "sinusoids")
    if reference_name in REFERENCE_DURATIONS:
        duration = spec.duration or REFERENCE_DURATIONS[reference_name]
        trajectory = f"{reference_name}, {duration:g} s"
        if reference_name == "point-to-point":
            p0, r0 = model.pose(robot.q_home)
            displacement = np.array(POINT_TO_POINT_DISPLACEMENT)
            if not builtin:  # within the arm's reach (ilckit.robots.defaults)
                displacement = defaults.point_to_point_displacement(robot, model, POINT_TO_POINT_DISPLACEMENT)
            timing = {k: fraction * duration for k, fraction in POINT_TO_POINT_TIMING.items()}
            reference: CartesianReference | JointReference = point_to_point(
                p0, r0, displacement, duration, spec.dt, **timing
            )
        else:
            scale = None if builtin else defaults.sinusoid_scale(robot)
            reference = sinusoid_mixture(robot.q_home, duration, spec.dt, scale=scale)
    else:
        if not Path(reference_name).exists():
            names = ", ".join(BUILTIN_REFERENCES)
            raise ConfigError(f"--reference '{reference_name}' is neither a file nor a built-in reference ({names})")
        reference = trim(load_reference_csv(reference_name), spec.duration, spec.dt)
        trajectory = f"file {reference_name}, {reference.t[-1]:g} s"
    if cartesian and not isinstance(reference, CartesianReference):
        raise ConfigError(f"--controller {name} needs a Cartesian reference (t,x,y,z,qx,qy,qz,qw)")
    if not cartesian and isinstance(reference, CartesianReference):
        raise ConfigError(f"--controller {name} needs a joint reference (t,q1..qn)")
    if isinstance(reference, JointReference) and reference.q.shape[1] != robot.dof:
        raise ConfigError(f"--reference has {reference.q.shape[1]} joint columns, robot '{robot.name}' has {robot.dof}")
    return reference, trajectory


def trim(reference, duration, dt):  # type: ignore[no-untyped-def]
    """Check a file reference's sample period against ``dt`` and cut it to ``duration``."""
    if abs(reference.dt - dt) > 1e-9:
        raise ConfigError(f"--reference has sample period {reference.dt:.6g} s but --dt is {dt} s; resample the file")
    if duration is None:
        return reference
    samples = int(round(duration / dt)) + 1
    if samples > len(reference.t):
        raise ConfigError(f"--duration {duration} s is longer than the reference ({reference.t[-1]:.3f} s)")
    fields = {f.name: getattr(reference, f.name) for f in dataclasses.fields(reference)}
    return type(reference)(**{k: None if v is None else v[:samples] for k, v in fields.items()})
