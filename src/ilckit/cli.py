"""The ``ilckit`` command line.

Every error a user can cause prints one line, ``ilckit: error: ...``, naming the
field and the fix, and exits with code 2; no traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

import numpy as np

from ilckit.errors import ConfigError, IlckitError

BUILTIN_REFERENCES = {
    "point-to-point": "minimum-jerk TCP motion by (0, 0.15, 0.10) m from the robot's home pose, fixed orientation",
    "sinusoids": "per joint, 4 sinusoids at 0.5, 1, 2, 3 Hz around home, ramped in and out (computed-torque paper)",
}
DEFAULT_CONTROLLER = {"panda": "impedance", "ra605": "computed-torque"}


def _floats(text: str, field: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise ConfigError(f"--{field} '{text}': give comma-separated numbers, e.g. 150,150,150,15,15,15") from None


def _locks(items: Sequence[str]) -> dict[str, float]:
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        values = _floats(value, "lock") if sep else []
        if len(values) != 1:
            raise ConfigError(f"--lock '{item}': write JOINT=POSITION with one number, e.g. panda_joint7=1.5708")
        out[name] = values[0]
    return out


def cmd_robots(_args: argparse.Namespace) -> int:
    """List the built-in robots."""
    from ilckit.robots import BUILTIN

    for name, (factory, summary) in BUILTIN.items():
        robot = factory()
        print(f"{name:8s} {robot.dof} DOF  {summary}")
    return 0


def cmd_simulate(args: argparse.Namespace) -> int:
    """Simulate one trial, save it and optionally plot it."""
    from ilckit.control import CartesianImpedance, ComputedTorque, DisturbanceObserver
    from ilckit.control.dob import PAPER_CUTOFFS
    from ilckit.model import NominalModel
    from ilckit.references import load_reference_csv, point_to_point, sinusoid_mixture
    from ilckit.robots import BUILTIN, get_robot, typical_mismatch
    from ilckit.runner import run_trial
    from ilckit.sim.mismatch import Mismatch
    from ilckit.sim.plant import Plant

    if not (np.isfinite(args.dt) and args.dt > 0):
        raise ConfigError(f"--dt {args.dt}: the sample period must be > 0 [s], e.g. 0.001")
    if args.duration is not None and not (np.isfinite(args.duration) and args.duration > 0):
        raise ConfigError(f"--duration {args.duration}: must be > 0 [s]")
    if args.seed < 0:
        raise ConfigError(f"--seed {args.seed}: must be an integer >= 0")
    if args.robot in BUILTIN and (args.lock or args.ee_frame):
        raise ConfigError(f"--lock and --ee-frame apply to a URDF robot, not to built-in '{args.robot}'")
    check_output_path(args.out, "out", (".npz",))
    if args.plot:
        check_output_path(args.plot, "plot", _image_suffixes())
    robot = get_robot(args.robot, ee_frame=args.ee_frame, lock=_locks(args.lock))
    model = NominalModel(robot)
    controller_kind = args.controller or DEFAULT_CONTROLLER.get(robot.name, "impedance")
    wrong = ["--stiffness", "--damping"] if controller_kind != "impedance" else ["--bandwidth", "--dob", "--dob-cutoff"]
    given = {"--stiffness": args.stiffness, "--damping": args.damping, "--bandwidth": args.bandwidth}
    given.update({"--dob": args.dob, "--dob-cutoff": args.dob_cutoff})
    for flag in wrong:
        if given[flag]:
            raise ConfigError(f"{flag} does not apply to --controller {controller_kind}")
    if controller_kind == "impedance":
        kw = {}
        if args.stiffness:
            kw["stiffness"] = _floats(args.stiffness, "stiffness")
        if args.damping:
            kw["damping"] = _floats(args.damping, "damping")
        controller = CartesianImpedance(model, dt=args.dt, **kw)
    else:
        dob = None
        if args.dob:
            cutoffs = _floats(args.dob_cutoff, "dob-cutoff") if args.dob_cutoff else list(PAPER_CUTOFFS)
            if len(cutoffs) == 1:
                cutoffs = cutoffs * robot.dof
            if len(cutoffs) != robot.dof:
                raise ConfigError(f"--dob-cutoff has {len(cutoffs)} values; give 1 or {robot.dof} [Hz]")
            dob = DisturbanceObserver(cutoffs, args.dt)
        bandwidth = _floats(args.bandwidth, "bandwidth") if args.bandwidth else None
        if bandwidth is None and robot.name != "ra605":
            bandwidth = [30.0]
        controller = ComputedTorque(model, bandwidth=bandwidth, dob=dob, dt=args.dt)

    reference_name = args.reference or ("point-to-point" if controller_kind == "impedance" else "sinusoids")
    if reference_name == "point-to-point":
        p0, r0 = model.pose(robot.q_home)
        reference = point_to_point(p0, r0, np.array([0.0, 0.15, 0.10]), args.duration or 5.0, args.dt)
    elif reference_name == "sinusoids":
        reference = sinusoid_mixture(robot.q_home, args.duration or 10.0, args.dt)
    else:
        if not Path(reference_name).exists():
            names = ", ".join(BUILTIN_REFERENCES)
            raise ConfigError(f"--reference '{reference_name}' is neither a file nor a built-in reference ({names})")
        reference = load_reference_csv(reference_name)
        reference = _trim(reference, args.duration, args.dt)
    if controller_kind == "impedance" and not hasattr(reference, "position"):
        raise ConfigError("--controller impedance needs a Cartesian reference (t,x,y,z,qx,qy,qz,qw)")
    if controller_kind == "computed-torque" and hasattr(reference, "position"):
        raise ConfigError("--controller computed-torque needs a joint reference (t,q1..qn)")
    if hasattr(reference, "q") and reference.q.shape[1] != robot.dof:
        raise ConfigError(f"--reference has {reference.q.shape[1]} joint columns, robot '{robot.name}' has {robot.dof}")

    if args.mismatch == "typical":
        plant_mismatch = typical_mismatch(robot, args.seed)
    else:
        plant_mismatch = Mismatch(seed=args.seed)
    plant = Plant(robot, mismatch=plant_mismatch, dt=args.dt, substeps=args.substeps)
    trial = run_trial(plant, controller, reference, progress=None if not args.quiet else False)
    try:
        out = trial.save(args.out)
        print(f"wrote {out} ({len(trial.t)} samples, {trial.t[-1]:.3f} s)")
        if args.plot:
            from ilckit.plotting import plot_trial

            print(f"wrote {plot_trial(trial, args.plot)}")
    except OSError as exc:
        raise ConfigError(f"cannot write '{exc.filename or args.out}' ({exc.strerror}); choose another path") from exc
    _summary(trial)
    return 0


def check_output_path(path: str, flag: str, suffixes: Sequence[str]) -> None:
    """Refuse, before any work, an output path that cannot be written.

    Raises:
        ConfigError: The path is a folder, its parent is a file, or its suffix is wrong.
    """
    target = Path(path)
    if target.is_dir():
        raise ConfigError(f"--{flag} '{path}' is a folder; give a file name like run/trial{suffixes[0]}")
    parent = target.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise ConfigError(f"--{flag} '{path}': '{parent}' is a file, not a folder; choose another path")
    if target.suffix.lower() not in suffixes:
        raise ConfigError(f"--{flag} '{path}': the file must end in {', '.join(suffixes)}")


def _image_suffixes() -> tuple[str, ...]:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    return tuple(f".{ext}" for ext in Figure().canvas.get_supported_filetypes())


def _trim(reference, duration, dt):  # type: ignore[no-untyped-def]
    """Check the file's sample period against --dt and cut it to --duration."""
    import dataclasses

    if abs(reference.dt - dt) > 1e-9:
        raise ConfigError(f"--reference has sample period {reference.dt:.6g} s but --dt is {dt} s; resample the file")
    if duration is None:
        return reference
    samples = int(round(duration / dt)) + 1
    if samples > len(reference.t):
        raise ConfigError(f"--duration {duration} s is longer than the reference ({reference.t[-1]:.3f} s)")
    fields = {f.name: getattr(reference, f.name) for f in dataclasses.fields(reference)}
    return type(reference)(**{k: None if v is None else v[:samples] for k, v in fields.items()})


def _summary(trial) -> None:  # type: ignore[no-untyped-def]
    if "cmd_pose" in trial:
        err = 1000 * np.linalg.norm(trial["ref_pose"][:, :3] - trial["pose"][:, :3], axis=1)
        print(
            f"TCP position error: RMS {np.sqrt(np.mean(err**2)):.2f} mm, max {err.max():.2f} mm, final {err[-1]:.2f} mm"
        )
    else:
        err = np.degrees(trial["q_des"] - trial["q"])
        rms = np.sqrt(np.mean(err**2, axis=0))
        print("joint RMS error [deg]: " + ", ".join(f"{v:.4f}" for v in rms))
        print("joint max error [deg]: " + ", ".join(f"{v:.4f}" for v in np.abs(err).max(axis=0)))
    for warning in trial.metadata.get("warnings", []):
        print(f"warning: {warning}")


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one ``ilckit: error:`` line and exit code 2."""

    def error(self, message: str) -> NoReturn:  # noqa: D102
        self.exit(2, f"ilckit: error: {message}; see ilckit {self.prog.split()[-1]} --help\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``ilckit``."""
    parser = _Parser(prog="ilckit", description="Iterative learning control for robot manipulators.")
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("robots", help="list the built-in robots").set_defaults(func=cmd_robots)
    sim = sub.add_parser("simulate", help="simulate one trial and save it as .npz")
    sim.add_argument("--robot", default="panda", help="panda, ra605, or the path of a URDF file")
    sim.add_argument("--ee-frame", help="end-effector link of a URDF robot")
    sim.add_argument("--lock", action="append", default=[], metavar="JOINT=POS", help="lock a URDF joint (repeatable)")
    sim.add_argument("--controller", choices=("impedance", "computed-torque"), help="default: by robot")
    sim.add_argument("--dob", action="store_true", help="add the disturbance observer (computed torque)")
    sim.add_argument("--dob-cutoff", help="DOB cut-offs [Hz], comma-separated (default: the paper's)")
    sim.add_argument("--bandwidth", help="computed-torque natural frequencies [rad/s], comma-separated")
    sim.add_argument("--stiffness", help="impedance K diagonal, 6 comma-separated values [N/m, N m/rad]")
    sim.add_argument("--damping", help="impedance D diagonal, 6 comma-separated values [N s/m, N m s/rad]")
    refs = "; ".join(f"{k}: {v}" for k, v in BUILTIN_REFERENCES.items())
    sim.add_argument("--reference", help=f"a built-in reference or a CSV file ({refs})")
    sim.add_argument("--duration", type=float, help="trial length [s]")
    sim.add_argument("--dt", type=float, default=1e-3, help="control period [s] (default 0.001)")
    sim.add_argument("--substeps", type=int, default=1, help="physics steps per control period")
    sim.add_argument("--mismatch", choices=("none", "typical"), default="typical", help="plant-versus-model difference")
    sim.add_argument("--seed", type=int, default=0, help="seed of the mismatch and the noise")
    sim.add_argument("--out", default="trial.npz", help="trial file to write (.npz)")
    sim.add_argument("--plot", help="PNG file to draw the trial into")
    sim.add_argument("--quiet", action="store_true", help="no progress bar")
    sim.set_defaults(func=cmd_simulate)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``ilckit``; returns the exit code (2 for user errors)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except IlckitError as exc:
        print(f"ilckit: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("ilckit: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
