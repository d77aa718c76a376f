"""Shared pieces of the command line.

Option parsing, output checks, and the set-up of a robot, controller, reference and
plant from the options that ``simulate``, ``learn`` and ``check`` share.
"""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ilckit.controllers import CONTROLLERS, canonical, cartesian_names, choices, stream_warning
from ilckit.errors import ConfigError

BUILTIN_REFERENCES = {
    "point-to-point": "minimum-jerk TCP motion by (0.05, 0.15, 0.05) m from the robot's home pose, fixed orientation",
    "sinusoids": "per joint, 4 sinusoids at 0.5, 1, 2, 3 Hz around home, ramped in and out (computed-torque paper)",
}
DEFAULT_CONTROLLER = {"panda": "impedance", "panda7": "impedance", "ra605": "computed-torque"}
#: The controllers that follow a Cartesian reference: the IRLC paper's eq. (8) and the Franka profiles.
CARTESIAN = cartesian_names()
#: The options of a Franka profile on the command line: flag -> (profile field, help).
FRANKA_OPTIONS = {
    "--nullspace-stiffness": ("nullspace_stiffness", "nullspace stiffness [N m/rad] (franka_ros 0.5, franka_ros2 20)"),
    "--filter-params": ("filter_params", "filter of pose and gains per period, (0, 1] (0.005)"),
    "--delta-tau-max": ("delta_tau_max", "the controller's torque change per period [N m] (franka_ros 1; ros2 none)"),
    "--stream-hz": ("stream_hz", "rate at which the streamed reference reaches the controller [Hz] (jazzy 500)"),
}
#: The collision reflex's thresholds on the command line, for any robot that has one (a Franka).
COLLISION_OPTIONS = {
    "--collision-force": ("collision_force", "upper Cartesian collision thresholds, 6 values [N, N m]"),
    "--collision-torque": ("collision_torque", "upper joint collision thresholds, 7 values [N m]"),
}


def floats(text: str, field: str) -> list[float]:
    """Comma-separated numbers of option ``--field``."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise ConfigError(f"--{field} '{text}': give comma-separated numbers, e.g. 150,150,150,15,15,15") from None
    return values


def vector(text: str | None, field: str, n: int, default: Sequence[float] | None = None) -> list[float] | None:
    """A per-DOF option: one number for every DOF, or exactly ``n`` numbers."""
    if text is None:
        return None if default is None else list(default)
    from ilckit.validate import broadcast

    values = broadcast(floats(text, field), n).tolist()
    if len(values) != n:
        raise ConfigError(f"--{field} has {len(values)} values; give 1 or {n} (x, y, z, rx, ry, rz or joint order)")
    return values


def package_dirs(items: Sequence[str]) -> dict[str, Path]:
    """``--package-dir NAME=DIR`` options as a dict; each folder must exist."""
    out = {}
    for item in items:
        name, sep, folder = item.partition("=")
        if not sep or not name or not folder:
            raise ConfigError(f"--package-dir '{item}': write NAME=DIR, e.g. kuka_kr16_support=~/ws/src/kuka_kr16")
        path = Path(folder).expanduser()
        if not path.is_dir():
            raise ConfigError(f"--package-dir '{item}': folder '{path}' does not exist; give the package's folder")
        out[name] = path
    return out


def tau_max(text: str | None) -> list[float] | None:
    """``--tau-max``: torque limits > 0 [N m], or None if not given."""
    if text is None:
        return None
    values = floats(text, "tau-max")
    if not all(np.isfinite(v) and v > 0 for v in values):
        raise ConfigError(f"--tau-max {text}: give finite torque limits > 0 [N m], 1 or one per joint")
    return values


def locks(items: Sequence[str]) -> dict[str, float]:
    """``--lock JOINT=POS`` options as a dict."""
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        values = floats(value, "lock") if sep else []
        if len(values) != 1:
            raise ConfigError(f"--lock '{item}': write JOINT=POSITION with one number, e.g. panda_joint7=1.5708")
        out[name] = values[0]
    return out


def check_output_path(path: str, flag: str, suffixes: Sequence[str]) -> None:
    """Refuse, before any work, an output path that cannot be written.

    Raises:
        ConfigError: The path is a folder, its parent is a file, or its suffix is wrong.
    """
    target = Path(path)
    if target.is_dir():
        raise ConfigError(f"--{flag} '{path}' is a folder; give a file name like run/trial{suffixes[0]}")
    check_output_dir(str(target.parent), flag)
    if target.suffix.lower() not in suffixes:
        raise ConfigError(f"--{flag} '{path}': the file must end in {', '.join(suffixes)}")


def check_output_dir(path: str, flag: str) -> None:
    """Refuse a directory path under (or at) an existing file."""
    parent = Path(path)
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise ConfigError(f"--{flag} '{path}': '{parent}' is a file, not a folder; choose another path")


def image_suffixes() -> tuple[str, ...]:
    """File suffixes matplotlib can write."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    return tuple(f".{ext}" for ext in Figure().canvas.get_supported_filetypes())


def add_setup_arguments(parser: argparse.ArgumentParser) -> None:
    """Options that describe one trial's set-up (robot, controller, reference, plant)."""
    parser.add_argument("--robot", default="panda", help="panda, ra605, or the path of a URDF file")
    parser.add_argument("--ee-frame", help="end-effector link of a URDF robot")
    parser.add_argument(
        "--tau-max", help="torque limits of a URDF robot [N m], 1 or n comma-separated (default: its <limit effort>)"
    )
    parser.add_argument(
        "--lock", action="append", default=[], metavar="JOINT=POS", help="lock a URDF joint (repeatable)"
    )
    parser.add_argument(
        "--keep", action="append", default=[], metavar="JOINT",
        help="keep a URDF joint off the chain to --ee-frame moving (those are locked at 0 by default; repeatable)",
    )  # fmt: skip
    parser.add_argument(
        "--package-dir", action="append", default=[], metavar="NAME=DIR",
        help="folder of ROS package NAME for package:// meshes (repeatable; else ROS_PACKAGE_PATH, the URDF's folders)",
    )  # fmt: skip
    parser.add_argument("--inertials", metavar="FILE", help="TOML of link masses and inertias for a URDF without them")
    parser.add_argument("--q-home", help="home configuration of a URDF robot [rad], n comma-separated (default chosen)")
    described = "; ".join(f"{name}: {entry.description}" for name, entry in CONTROLLERS.items())
    parser.add_argument(
        "--controller", choices=choices(), metavar="NAME",
        help=f"default: by robot ({described}; franka-example: franka_ros)",
    )  # fmt: skip
    for flag, (_, text) in FRANKA_OPTIONS.items():
        parser.add_argument(flag, help=f"Franka profiles: {text}")
    for flag, (_, text) in COLLISION_OPTIONS.items():
        parser.add_argument(flag, help=f"a Franka (panda, panda7): {text} (default: the stack's)")
    parser.add_argument(
        "--stop-at-reflex", action="store_true",
        help="a Franka (panda, panda7, the Franka profiles): end a trial where its collision reflex would stop it",
    )  # fmt: skip
    parser.add_argument("--dob", action="store_true", help="add the disturbance observer (computed torque)")
    parser.add_argument("--dob-cutoff", help="DOB cut-offs [Hz], comma-separated (default: the paper's)")
    parser.add_argument("--bandwidth", help="computed-torque natural frequencies [rad/s], comma-separated")
    parser.add_argument("--stiffness", help="impedance K diagonal, 1 or 6 comma-separated values [N/m, N m/rad]")
    parser.add_argument("--damping", help="impedance D diagonal, 1 or 6 comma-separated values [N s/m, N m s/rad]")
    refs = "; ".join(f"{k}: {v}" for k, v in BUILTIN_REFERENCES.items())
    parser.add_argument("--reference", help=f"a built-in reference or a CSV file ({refs})")
    parser.add_argument("--duration", type=float, help="trial length [s]")
    parser.add_argument("--dt", type=float, default=1e-3, help="control period [s] (default 0.001)")
    parser.add_argument("--substeps", type=int, default=1, help="physics steps per control period")
    parser.add_argument(
        "--mismatch", choices=("none", "typical"), default="typical",
        help="plant-versus-model difference: typical is the built-in robot's --plant (a URDF robot's: masses and "
        "inertias +-10 %%, friction 1 %% of the limits), none the nominal model itself",
    )  # fmt: skip
    parser.add_argument(
        "--plant", metavar="NAME|PATH",
        help="the built-in robot's plant with --mismatch typical: calibrated (default), estimate, or a plant JSON file",
    )  # fmt: skip
    parser.add_argument("--seed", type=int, default=0, help="seed of the mismatch and the noise")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def franka_options(args: argparse.Namespace, table: dict[str, tuple[str, str]] = FRANKA_OPTIONS) -> dict[str, object]:
    """The Franka profile fields given as flags (:data:`FRANKA_OPTIONS`, :data:`COLLISION_OPTIONS`)."""
    out: dict[str, object] = {}
    for flag, (field, _) in table.items():
        text = getattr(args, flag[2:].replace("-", "_"), None)
        if text is None:
            continue
        values = floats(str(text), flag[2:])
        if field in ("collision_force", "collision_torque"):
            out[field] = tuple(values)
        elif len(values) != 1:
            raise ConfigError(f"{flag} {text}: give one number")
        else:
            out[field] = values[0]
    return out


@dataclasses.dataclass
class Setup:
    """What one trial needs, built from the command line."""

    robot: object
    model: object
    controller: object
    controller_kind: str
    reference: object
    plant: object
    plant_spec: object = None  # the named plant of --mismatch typical, None for --mismatch none


def validate_common(args: argparse.Namespace) -> None:
    """Checks that need no robot: sample period, duration, seed, locks on built-ins."""
    from ilckit.robots import BUILTIN

    if not (np.isfinite(args.dt) and args.dt > 0):
        raise ConfigError(f"--dt {args.dt}: the sample period must be > 0 [s], e.g. 0.001")
    if args.duration is not None and not (np.isfinite(args.duration) and args.duration > 0):
        raise ConfigError(f"--duration {args.duration}: must be > 0 [s]")
    if args.seed < 0:
        raise ConfigError(f"--seed {args.seed}: must be an integer >= 0")
    urdf_only = ("lock", "ee_frame", "keep", "package_dir", "inertials", "q_home", "tau_max")
    given = ["--" + flag.replace("_", "-") for flag in urdf_only if getattr(args, flag, None) not in (None, [], False)]
    if args.robot in BUILTIN and given:
        raise ConfigError(f"{', '.join(given)} apply to a URDF robot, not to built-in '{args.robot}'")


def build_setup(args: argparse.Namespace, *, default_reference: dict[str, tuple[float, dict]] | None = None) -> Setup:
    """Robot, nominal model, controller, reference and plant from the set-up options."""
    from ilckit.analysis.reflex import collision_thresholds
    from ilckit.control import ComputedTorque, DisturbanceObserver
    from ilckit.control.dob import PAPER_CUTOFFS
    from ilckit.controllers import cartesian_controller
    from ilckit.model import NominalModel
    from ilckit.references import POINT_TO_POINT_DISPLACEMENT, load_reference_csv, point_to_point, sinusoid_mixture
    from ilckit.robots import BUILTIN, defaults, get_robot, typical_mismatch
    from ilckit.sim.mismatch import Mismatch
    from ilckit.sim.plant import Plant
    from ilckit.sim.plants import get_plant

    robot = get_robot(
        args.robot, ee_frame=args.ee_frame, lock=locks(args.lock), tau_max=tau_max(getattr(args, "tau_max", None)),
        keep=getattr(args, "keep", ()),
        package_dirs=package_dirs(getattr(args, "package_dir", None) or []), inertials=getattr(args, "inertials", None),
        q_home=floats(args.q_home, "q-home") if getattr(args, "q_home", None) is not None else None,
    )  # fmt: skip
    builtin = args.robot in BUILTIN
    spec = None
    if args.mismatch == "typical":
        if not builtin:  # the generic mismatch of ilckit.robots.defaults
            if getattr(args, "plant", None) is not None:
                raise ConfigError(f"--plant {args.plant} names a built-in robot's plant; a URDF robot has none yet")
        elif robot.name == "panda7":  # no calibrated plant yet: the robot's typical mismatch
            if getattr(args, "plant", None) is not None:
                raise ConfigError(
                    f"--plant {args.plant}: panda7 has no named plants yet; --mismatch typical is its typical mismatch"
                )
        else:
            spec = get_plant(robot.name, getattr(args, "plant", None) or "calibrated")
    elif getattr(args, "plant", None) is not None:
        raise ConfigError(f"--plant {args.plant} applies with --mismatch typical, not with --mismatch none")
    model = NominalModel(robot)
    default = DEFAULT_CONTROLLER[robot.name] if builtin else "impedance"
    kind = canonical(args.controller) if args.controller else default
    franka = CONTROLLERS[kind].profile is not None
    wrong = ["--stiffness", "--damping"] if kind not in CARTESIAN else ["--bandwidth", "--dob", "--dob-cutoff"]
    wrong += [*FRANKA_OPTIONS] if not franka else []
    given = {"--stiffness": args.stiffness, "--damping": args.damping, "--bandwidth": args.bandwidth}
    given.update({"--dob": args.dob, "--dob-cutoff": args.dob_cutoff, "--stop-at-reflex": args.stop_at_reflex})
    given.update({flag: getattr(args, flag[2:].replace("-", "_"), None) is not None for flag in FRANKA_OPTIONS})
    for flag in wrong:
        if given[flag]:
            raise ConfigError(f"{flag} does not apply to --controller {kind}")
    if kind in CARTESIAN:
        kw: dict[str, object] = {}
        if not builtin and not franka and not (args.stiffness and args.damping):  # K, D from the arm's apparent mass
            kw["stiffness"], kw["damping"], achieved = defaults.impedance_gains(robot, model, args.dt)
            targets = (defaults.IMPEDANCE_BANDWIDTH, defaults.ROTATION_BANDWIDTH)
            lowered = [
                f"{name} {w:.3g} rad/s (not {target:g})"
                for name, w, target in zip(("translation", "rotation"), achieved, targets, strict=True)
                if w < target - 1e-9
            ]
            if lowered:
                note = (f"default impedance bandwidth lowered: {', '.join(lowered)}, its sampled damping being "
                        f"unstable above at --dt {args.dt:g}; --stiffness and --damping set others")  # fmt: skip
                robot = dataclasses.replace(robot, assumptions=(*robot.assumptions, note))
        if args.stiffness:
            kw["stiffness"] = floats(args.stiffness, "stiffness")
        if args.damping:
            kw["damping"] = floats(args.damping, "damping")
        options = {**franka_options(args), **franka_options(args, COLLISION_OPTIONS)} if franka else {}
        controller: object = cartesian_controller(
            kind, model, kw.get("stiffness"), kw.get("damping"), dt=args.dt, **options
        )
        warning = stream_warning(kind)
        if warning:
            robot = dataclasses.replace(robot, assumptions=(*robot.assumptions, warning))
    else:
        dob = None
        if args.dob:
            default = PAPER_CUTOFFS if builtin else defaults.dob_cutoffs(robot)
            cutoffs = vector(args.dob_cutoff, "dob-cutoff", robot.dof, default)
            dob = DisturbanceObserver(cutoffs, args.dt)
        bandwidth = floats(args.bandwidth, "bandwidth") if args.bandwidth else None
        if bandwidth is None and robot.name != "ra605":
            bandwidth = [defaults.CT_BANDWIDTH]
        friction = None if spec is None else spec.nominal_friction  # the F0 that the plant's controller knows
        controller = ComputedTorque(model, bandwidth=bandwidth, dob=dob, friction=friction, dt=args.dt)

    reference_name = args.reference or ("point-to-point" if kind in CARTESIAN else "sinusoids")
    if reference_name == "point-to-point":
        duration, options = (default_reference or {}).get("point-to-point", (5.0, {}))
        p0, r0 = model.pose(robot.q_home)
        displacement = np.array(POINT_TO_POINT_DISPLACEMENT)
        if not builtin:  # within the arm's reach (ilckit.robots.defaults)
            displacement = defaults.point_to_point_displacement(robot, model, POINT_TO_POINT_DISPLACEMENT)
        reference: object = point_to_point(p0, r0, displacement, args.duration or duration, args.dt, **options)
    elif reference_name == "sinusoids":
        scale = None if builtin else defaults.sinusoid_scale(robot)
        reference = sinusoid_mixture(robot.q_home, args.duration or 10.0, args.dt, scale=scale)
    else:
        if not Path(reference_name).exists():
            names = ", ".join(BUILTIN_REFERENCES)
            raise ConfigError(f"--reference '{reference_name}' is neither a file nor a built-in reference ({names})")
        reference = trim(load_reference_csv(reference_name), args.duration, args.dt)
    if kind in CARTESIAN and not hasattr(reference, "position"):
        raise ConfigError(f"--controller {kind} needs a Cartesian reference (t,x,y,z,qx,qy,qz,qw)")
    if kind == "computed-torque" and hasattr(reference, "position"):
        raise ConfigError("--controller computed-torque needs a joint reference (t,q1..qn)")
    if hasattr(reference, "q") and reference.q.shape[1] != robot.dof:  # type: ignore[attr-defined]
        raise ConfigError(f"--reference has {reference.q.shape[1]} joint columns, robot '{robot.name}' has {robot.dof}")  # type: ignore[attr-defined]
    mismatch = spec.mismatch(args.seed) if spec is not None else Mismatch(seed=args.seed)
    if spec is None and args.mismatch == "typical":
        mismatch = typical_mismatch(robot, args.seed) if builtin else defaults.typical_mismatch(robot, args.seed)
    collision = franka_options(args, COLLISION_OPTIONS)
    if not franka and collision:  # the robot's own thresholds (the Panda's: franka_ros's), changed
        from ilckit.franka import CollisionThresholds

        if robot.collision is None:
            raise ConfigError(f"{', '.join(COLLISION_OPTIONS)}: robot '{robot.name}' has no collision reflex")
        force = collision.get("collision_force", robot.collision.force)
        torque = collision.get("collision_torque", robot.collision.torque)
        robot = dataclasses.replace(robot, collision=CollisionThresholds(force, torque, "given"))  # type: ignore[arg-type]
    plant = Plant(robot, mismatch=mismatch, dt=args.dt, substeps=args.substeps)
    if getattr(args, "stop_at_reflex", False) and collision_thresholds(controller, robot) is None:
        raise ConfigError(f"--stop-at-reflex: robot '{robot.name}' has no collision reflex (a Franka has one)")
    return Setup(robot, model, controller, kind, reference, plant, spec)  # robot: with the setup's assumptions


def trim(reference, duration, dt):  # type: ignore[no-untyped-def]
    """Check a file reference's sample period against --dt and cut it to --duration."""
    if abs(reference.dt - dt) > 1e-9:
        raise ConfigError(f"--reference has sample period {reference.dt:.6g} s but --dt is {dt} s; resample the file")
    if duration is None:
        return reference
    samples = int(round(duration / dt)) + 1
    if samples > len(reference.t):
        raise ConfigError(f"--duration {duration} s is longer than the reference ({reference.t[-1]:.3f} s)")
    fields = {f.name: getattr(reference, f.name) for f in dataclasses.fields(reference)}
    return type(reference)(**{k: None if v is None else v[:samples] for k, v in fields.items()})
