"""``ilckit robots`` and ``ilckit simulate``."""

from __future__ import annotations

import argparse

import numpy as np

from ilckit.cli.common import add_setup_arguments, check_output_path, image_suffixes, spec_from_args
from ilckit.errors import ConfigError
from ilckit.trial import CMD_POSE, POSE, Q_DES, REF_POSE, Q


def cmd_robots(args: argparse.Namespace) -> int:
    """List the built-in robots, or report what ilckit will do with a URDF (``--inspect``)."""
    from ilckit.robots import BUILTIN

    if args.inspect is None:
        urdf_only = ("ee_frame", "json", "lock", "keep", "package_dir", "inertials", "tau_max")
        given = [flag for flag in urdf_only if getattr(args, flag)]
        if given:
            raise ConfigError(f"--{given[0].replace('_', '-')} applies with --inspect URDF")
        for entry in BUILTIN.entries():
            robot = entry.build()
            print(f"{entry.name:8s} {robot.dof} DOF  {entry.description}")
        return 0
    import json

    from ilckit.cli.common import locks, package_dirs, tau_max
    from ilckit.robots.inspect import format_report, inspect_urdf

    report = inspect_urdf(
        args.inspect, ee_frame=args.ee_frame, lock=locks(args.lock), keep=args.keep,
        package_dirs=package_dirs(args.package_dir), inertials=args.inertials,
        tau_max=tau_max(args.tau_max),
    )  # fmt: skip
    print(json.dumps(report, indent=1) if args.json else format_report(report))
    if "refused" in report:
        raise ConfigError(f"ilckit cannot simulate '{args.inspect}': {report['refused']}")
    return 0


def cmd_simulate(args: argparse.Namespace) -> int:
    """Simulate one trial, save it and optionally plot it."""
    from ilckit.assembly import build
    from ilckit.runner import run_trial

    check_output_path(args.out, "out", (".npz",))
    if args.plot:
        check_output_path(args.plot, "plot", image_suffixes())
    run = build(spec_from_args(args))
    plant = {"plant": run.plant_spec.metadata()} if run.plant_spec is not None else {}
    trial = run_trial(
        run.plant, run.controller, run.desired, q0=run.q0, progress=None if not args.quiet else False,
        extra_metadata={**plant, "trajectory": run.trajectory, "spec": run.spec.to_dict()},
        stop_at_reflex=run.spec.stop_at_reflex,
    )  # fmt: skip
    try:
        out = trial.save(args.out)
        print(f"wrote {out} ({len(trial.t)} samples, {trial.t[-1]:.3f} s)")
        print(f"trajectory: {run.trajectory}")
        if args.plot:
            from ilckit.plotting import plot_trial

            print(f"wrote {plot_trial(trial, args.plot)}")
    except OSError as exc:
        raise ConfigError(f"cannot write '{exc.filename or args.out}' ({exc.strerror}); choose another path") from exc
    print_summary(trial)
    return 0


def print_summary(trial) -> None:  # type: ignore[no-untyped-def]
    """Tracking errors of a trial, one or two lines, and its warnings."""
    if CMD_POSE in trial:
        err = 1000 * np.linalg.norm(trial[REF_POSE][:, :3] - trial[POSE][:, :3], axis=1)
        print(
            f"TCP position error: RMS {np.sqrt(np.mean(err**2)):.2f} mm, max {err.max():.2f} mm, final {err[-1]:.2f} mm"
        )
    else:
        err = np.degrees(trial[Q_DES] - trial[Q])
        rms = np.sqrt(np.mean(err**2, axis=0))
        print("joint RMS error [deg]: " + ", ".join(f"{v:.4f}" for v in rms))
        print("joint max error [deg]: " + ", ".join(f"{v:.4f}" for v in np.abs(err).max(axis=0)))
    reflex = trial.metadata.get("reflex")
    if isinstance(reflex, dict):
        crossed, source = reflex["crossed"], reflex["thresholds"]["source"]
        if isinstance(crossed, dict):
            stop = "stopped the trial" if reflex.get("stopped") else "would have stopped the robot"
            print(f"reflex: the collision reflex ({source} thresholds) {stop} at {crossed['text']}")
    for warning in trial.metadata.get("warnings", []):
        print(f"warning: {warning}")


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``robots`` and ``simulate``."""
    robots = sub.add_parser("robots", help="list the built-in robots, or inspect a URDF (--inspect)")
    robots.add_argument("--inspect", metavar="URDF", help="report what ilckit will do with this URDF")
    robots.add_argument("--ee-frame", help="end-effector link (default: the chain tip with the most moving joints)")
    robots.add_argument("--json", action="store_true", help="the report as JSON")
    robots.add_argument("--lock", action="append", default=[], metavar="JOINT=POS", help="lock a joint (repeatable)")
    robots.add_argument("--keep", action="append", default=[], metavar="JOINT", help="keep an off-chain joint")
    robots.add_argument("--package-dir", action="append", default=[], metavar="NAME=DIR", help="a ROS package's folder")
    robots.add_argument("--inertials", metavar="FILE", help="TOML of link masses and inertias")
    robots.add_argument("--tau-max", help="torque limits [N m], 1 or n comma-separated")
    robots.set_defaults(func=cmd_robots)
    sim = sub.add_parser("simulate", help="simulate one trial and save it as .npz")
    add_setup_arguments(sim)
    sim.add_argument("--out", default="trial.npz", help="trial file to write (.npz)")
    sim.add_argument("--plot", help="PNG file to draw the trial into")
    sim.set_defaults(func=cmd_simulate)
