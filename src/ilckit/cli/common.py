"""Shared pieces of the command line.

Option parsing, output checks, and the set-up of a robot, controller, reference and
plant from the options that ``simulate``, ``learn`` and ``check`` share.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ilckit.controllers import CONTROLLERS, choices, option_flags
from ilckit.errors import ConfigError
from ilckit.references import BUILTIN_REFERENCES, REFERENCE_DURATIONS
from ilckit.registry import flag_help
from ilckit.robots import BUILTIN
from ilckit.scenarios.registry import SCENARIOS
from ilckit.spec import RunSpec

#: The set-up flags that apply to a URDF robot only.
URDF_FLAGS = ("--lock", "--ee-frame", "--keep", "--package-dir", "--inertials", "--q-home", "--tau-max")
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


def add_topic_arguments(parser: argparse.ArgumentParser, cmd_help: str = "commanded reference") -> None:
    """A bag log's topic flags (``--pose-topic``, ``--cmd-topic``, ``--desired-topic``, ``--twist-topic``)."""
    from ilckit.io.bag import BagTopics
    from ilckit.io.bag.schema import FRANKA_STATE_TOPICS

    topics = BagTopics()
    states = " if present, else ".join(FRANKA_STATE_TOPICS)
    parser.add_argument(
        "--pose-topic", default=topics.pose, help=f"bag: measured pose or Franka state (default {states})"
    )
    parser.add_argument("--cmd-topic", default=topics.cmd, help=f"bag: {cmd_help} (default {topics.cmd})")
    parser.add_argument("--desired-topic", default=topics.desired, help=f"bag: desired pose (default {topics.desired})")
    parser.add_argument(
        "--twist-topic", default=topics.twist, help=f"bag: measured twist, optional (default {topics.twist})"
    )


def bag_topics(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    """The :class:`ilckit.io.bag.BagTopics` of :func:`add_topic_arguments`' flags."""
    from ilckit.io.bag import BagTopics

    return BagTopics(args.pose_topic, args.cmd_topic, args.desired_topic, args.twist_topic)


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
    parser.add_argument("--robot", help="panda (default), panda7, ra605, or the path of a URDF file")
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
    for flag, owners in option_flags().items():  # each controller's options, declared in ilckit.controllers
        option, names = owners[0][1], [n for n, _ in owners]
        where = "the Franka profiles" if all(CONTROLLERS[n].profile for n in names) else None
        kind = {"action": "store_true"} if option.kind == "bool" else {}
        parser.add_argument(flag, help=flag_help(owners, where), **kind)  # type: ignore[arg-type]
    for flag, (_, text) in COLLISION_OPTIONS.items():
        parser.add_argument(flag, help=f"a Franka (panda, panda7): {text} (default: the stack's)")
    parser.add_argument(
        "--stop-at-reflex", action="store_true",
        help="a Franka (panda, panda7, the Franka profiles): end a trial where its collision reflex would stop it",
    )  # fmt: skip
    parser.add_argument(
        "--scenario", metavar="NAME",
        help=("a scenario of the papers in place of --reference: "
              + "; ".join(f"{e.name}: {e.description}" for e in SCENARIOS.entries())).replace("%", "%%"),
    )  # fmt: skip
    parser.add_argument(
        "--scenario-option", action="append", default=[], metavar="NAME=VALUE",
        help=("a scenario's option (repeatable): " + "; ".join(
            f"{e.name}: " + ", ".join(f"{o.name} ({o.describe()})" for o in e.options) for e in SCENARIOS.entries()
        )).replace("%", "%%"),
    )  # fmt: skip
    refs = "; ".join(f"{k} ({REFERENCE_DURATIONS[k]:g} s): {v}" for k, v in BUILTIN_REFERENCES.items())
    parser.add_argument("--reference", help=f"a built-in reference or a CSV file ({refs})")
    parser.add_argument("--duration", type=float, help="trial length [s] (default: the reference's)")
    parser.add_argument("--dt", type=float, default=1e-3, help="control period [s] (default 0.001)")
    parser.add_argument("--substeps", type=int, help="physics steps per control period (default 1; a scenario's own)")
    parser.add_argument(
        "--mismatch", choices=("none", "typical"),
        help="the robot's typical mismatch (typical: the built-in robot's own draw; a URDF robot's: masses and "
        "inertias +-10 %%, friction 1 %% of the limits; same as --plant typical), or none (--plant nominal)",
    )  # fmt: skip
    parser.add_argument(
        "--plant", metavar="NAME|PATH",
        help="the simulated robot: calibrated (the Panda's and RA605's default), estimate, a plant JSON file, typical "
        "(the default of panda7 and URDF robots) or nominal",
    )  # fmt: skip
    parser.add_argument("--seed", type=int, default=0, help="seed of the mismatch and the noise")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def controller_options(args: argparse.Namespace) -> dict[str, object]:
    """The controllers' options given as flags, by name (each parsed by its declaration)."""
    out: dict[str, object] = {}
    for flag, owners in option_flags().items():
        value = getattr(args, flag[2:].replace("-", "_"), None)
        if value in (None, False):
            continue
        option = owners[0][1]
        out[option.name] = True if option.kind == "bool" else option.parse(str(value))
    return out


def collision_options(args: argparse.Namespace) -> dict[str, object]:
    """The collision thresholds given as flags (:data:`COLLISION_OPTIONS`), as tuples."""
    out: dict[str, object] = {}
    for flag, (field, _) in COLLISION_OPTIONS.items():
        text = getattr(args, flag[2:].replace("-", "_"), None)
        if text is not None:
            out[field] = tuple(floats(str(text), flag[2:]))
    return out


def spec_from_args(args: argparse.Namespace, **fields: object) -> RunSpec:
    """The :class:`~ilckit.spec.RunSpec` of the set-up options (``fields``: the command's own, e.g. the law)."""
    given = [flag for flag in URDF_FLAGS if getattr(args, flag[2:].replace("-", "_"), None) not in (None, [], False)]
    if (args.robot or "panda") in BUILTIN and given:
        raise ConfigError(f"{', '.join(given)} apply to a URDF robot, not to built-in '{args.robot or 'panda'}'")
    urdf: dict[str, object] = {
        "ee_frame": args.ee_frame, "lock": locks(args.lock) or None, "keep": list(args.keep) or None,
        "package_dirs": {k: str(v.resolve()) for k, v in package_dirs(args.package_dir).items()} or None,
        "inertials": _absolute(args.inertials), "tau_max": tau_max(args.tau_max),
        "q_home": floats(args.q_home, "q-home") if args.q_home is not None else None,
    }  # fmt: skip
    gains: dict[str, object] = {**controller_options(args), **collision_options(args)}
    if args.dob_cutoff and not args.dob:
        raise ConfigError("--dob-cutoff applies with --dob")
    values = dict(
        robot=_absolute(args.robot, BUILTIN), urdf={k: v for k, v in urdf.items() if v is not None},
        plant=plant_option(args), seed=args.seed, dt=args.dt, substeps=args.substeps, controller=args.controller,
        gains={k: v for k, v in gains.items() if v is not None},
        reference=_absolute(args.reference, BUILTIN_REFERENCES), duration=args.duration,
        scenario=args.scenario, scenario_options=scenario_options(args),
        stop_at_reflex=bool(getattr(args, "stop_at_reflex", False)),
    )  # fmt: skip
    return RunSpec(**{**values, **fields})  # type: ignore[arg-type]


def scenario_options(args: argparse.Namespace) -> dict[str, object]:
    """``--scenario-option NAME=VALUE`` items, each parsed by the scenario's declared option."""
    if args.scenario_option and args.scenario is None:
        raise ConfigError("--scenario-option applies with --scenario NAME")
    if not args.scenario_option:
        return {}
    declared = {o.name: o for o in SCENARIOS[args.scenario].options}
    out: dict[str, object] = {}
    for item in args.scenario_option:
        name, sep, value = item.partition("=")
        if not sep or name not in declared:
            allowed = ", ".join(declared) or "none"
            raise ConfigError(f"--scenario-option '{item}': write NAME=VALUE with NAME one of {allowed}")
        out[name] = declared[name].parse(value)
    return out


def _absolute(path: str | None, names: object = ()) -> str | None:
    """A file the spec names, as an absolute path (a run.toml reruns from any folder); a name stays a name."""
    if path is None or path in names or not Path(path).expanduser().exists():  # type: ignore[operator]
        return path
    return str(Path(path).expanduser().resolve())


def plant_option(args: argparse.Namespace) -> str | None:
    """``--plant`` and ``--mismatch`` as the spec's one ``plant`` (``--mismatch typical``: typical, none: nominal)."""
    mismatch = {"typical": "typical", "none": "nominal", None: None}[args.mismatch]
    if mismatch is not None and args.plant is not None and args.plant != mismatch:
        raise ConfigError(
            f"--mismatch {args.mismatch} and --plant {args.plant} name two plants; give one (--plant {args.plant} "
            "is a named plant, --mismatch typical the robot's typical mismatch)"
        )
    return _absolute(args.plant, ("calibrated", "estimate", "typical", "nominal")) or mismatch
