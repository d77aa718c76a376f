"""``ilckit check irlc`` and ``ilckit check ilc``: convergence conditions without running trials."""

from __future__ import annotations

import argparse

import numpy as np

from ilckit.cli.common import add_setup_arguments, floats, spec_from_args, vector
from ilckit.errors import ConfigError
from ilckit.geometry import DOFS
from ilckit.io.outputs import strict_json
from ilckit.trial import CMD_POSE, Q_TRUE, QD


def cmd_check_irlc(args: argparse.Namespace) -> int:
    """Theorem III.1's conditions along a named trajectory (the reference or a scenario's first trial); beta_max."""
    from ilckit.analysis.irlc import (
        TRIAL_EVERY,
        cartesian_dynamics_along,
        check_conditions,
        joint_trajectory,
    )
    from ilckit.assembly import build
    from ilckit.learning.base import positive_scalar
    from ilckit.runner import run_trial
    from ilckit.validate import positive_diagonal

    if args.controller not in (None, "impedance"):
        raise ConfigError("check irlc applies to --controller impedance")
    trial_only = {"--stop-at-reflex": args.stop_at_reflex, "--collision-force": args.collision_force,
                  "--collision-torque": args.collision_torque}  # fmt: skip
    for flag, value in trial_only.items():
        if value not in (None, False):
            raise ConfigError(f"{flag} applies to a trial (simulate, learn), not to check irlc")
    beta = positive_scalar("beta", args.beta)
    if args.R is not None and args.upsilon is not None:
        raise ConfigError("give --R or --upsilon, not both")
    if args.every is not None and args.every < 1:
        raise ConfigError(f"--every {args.every}: must be >= 1 sample")
    run = build(spec_from_args(args, controller="impedance"))
    if run.robot.dof < 6:
        raise ConfigError(
            f"check irlc: conditions (18)-(20) need the Cartesian inertia M_xi of a robot with at least 6 joints; "
            f"'{run.robot.name}' has {run.robot.dof}"
        )
    k, d = run.controller.stiffness, run.controller.damping  # type: ignore[attr-defined]
    if args.upsilon is not None:
        upsilon = np.array(vector(args.upsilon, "upsilon", 6))
        r_gain = positive_diagonal("R = D^-1 (K - Upsilon)", (k - upsilon) / d, 6, "1/s")
    else:
        from ilckit.learning.irlc import PAPER_SETTINGS

        r_gain = positive_diagonal("R", vector(args.R, "R", 6, PAPER_SETTINGS["r_gain"]), 6, "1/s")
    if run.scenario is not None:  # the report's trajectory: the measured joint path of the scenario's first trial
        every = args.every or TRIAL_EVERY
        trial = run_trial(run.plant, run.controller, run.desired, q0=run.q0, progress=False)
        q, qd = trial[Q_TRUE][::every], trial[QD][::every]
        along = f"the first trial of {run.trajectory} (measured joint path, every {every}th sample, as the report)"
    else:
        every = args.every or 20
        q, qd = joint_trajectory(run.model, run.desired, every)
        along = f"the reference {run.trajectory} (inverse kinematics, every {every}th sample)"
    m_xi, c_xi = cartesian_dynamics_along(run.model, q, qd)
    report = check_conditions(m_xi, c_xi, d, k, beta, r_gain)
    summary = {**report.as_dict(), "beta": beta, "R": r_gain.tolist(), "samples": len(q), "along": along}
    plant_report = None
    spec = run.plant_spec  # a named plant: the Cartesian inertia the real robot presents
    if spec is not None:
        plant_model = _plant_model(run.robot, spec)
        m_plant, c_plant = cartesian_dynamics_along(plant_model, q, qd)
        plant_report = check_conditions(m_plant, c_plant, d, k, beta, r_gain)
        summary["plant"] = {"name": spec.name, "armature": list(spec.armature), **plant_report.as_dict()}
    if args.json:
        print(strict_json(summary))
        return 0
    _print_report(report, f"IRLC conditions (18)-(20) at {len(q)} samples along {along}, beta = {beta}")
    if plant_report is not None:
        _print_report(
            plant_report, f"with plant '{spec.name}''s Cartesian inertia (rotor inertia {list(spec.armature)} kg m^2)"
        )
    return 0


def _plant_model(robot: object, spec: object):  # type: ignore[no-untyped-def]
    """The nominal model with a plant's rotor inertia: the Cartesian inertia the real robot presents."""
    from ilckit.model import NominalModel

    model = NominalModel(robot)  # type: ignore[arg-type]
    model.model.armature = np.asarray(spec.armature, dtype=float).copy()  # type: ignore[attr-defined]
    model.data = model.model.createData()
    return model


def _print_report(report: object, title: str) -> None:
    print(title)
    for group in ("translation", "rotation", "whole"):
        holds = "holds" if report.holds[group] else "FAILS"
        print(
            f"  {group:11s} {holds:5s}  min g_edot {report.g_edot[group]:9.3f}  min g_e {report.g_e[group]:9.3f}  "
            f"min margin (20) {report.margin_20[group]:9.3f}  beta_max {report.beta_max[group]:.4f}"
        )
    summary = report.as_dict()  # type: ignore[attr-defined]
    print(f"satisfied per DOF group: {summary['satisfied']}; largest admissible beta: {summary['beta_max']:.4f}")
    print("(the whole 6x6 check mixes [m] and [rad] and is reported for reference only)")


def check_joint_ilc(args: argparse.Namespace) -> int:
    """||Q (1 - z L G)||_inf per joint for the DOB paper's control- or command-based ILC."""
    from ilckit.gains import PAPER_KD, PAPER_KP
    from ilckit.learning.joint_ilc import PAPER_Q_CUTOFFS
    from ilckit.learning.laws import Gains, build_law

    kp = vector(args.kp, "kp", len(PAPER_KP), PAPER_KP)
    n = len(kp)  # type: ignore[arg-type]
    kd = vector(args.kd, "kd", n, PAPER_KD if n == len(PAPER_KD) else None)
    if kd is None:
        raise ConfigError("--kd: give one value per joint of --kp")
    cutoffs = vector(args.q_cutoff, "q-cutoff", n, PAPER_Q_CUTOFFS if n == len(PAPER_Q_CUTOFFS) else None)
    gains = Gains("joint", n, args.dt, kp=tuple(kp), kd=tuple(kd))  # type: ignore[arg-type]
    options = {"q_cutoff": "none" if cutoffs is None else cutoffs, "lead": args.lead}  # no default filter: none
    law = build_law(args.law, options, gains)
    report = law.convergence()
    summary = {"satisfied": all(report.holds), "model": report.model, "zoh": report.zoh, "holds": report.holds}
    if args.json:
        print(strict_json(summary))
        return 0
    for j, (m, z) in enumerate(zip(report.model, report.zoh, strict=True), start=1):
        verdict = "holds" if z < 1 else "FAILS"
        print(f"  joint {j}  ||Q(1 - zLG)|| on its model {m:.4f}, on the ZOH loop {z:.4f}  {verdict}")
    print(f"{args.law} criterion {'holds' if summary['satisfied'] else 'FAILS'} on every joint")
    return 0


def cmd_check_ilc(args: argparse.Namespace) -> int:
    """Criterion (40) of the Q/L ILC for given per-DOF models and filters (or the DOB paper's laws)."""
    from ilckit.analysis.identify import SecondOrderFit, identify_cartesian
    from ilckit.learning.laws import build_law
    from ilckit.trial import Trial

    if not (np.isfinite(args.dt) and args.dt > 0):
        raise ConfigError(f"--dt {args.dt}: the sample period must be > 0 [s], e.g. 0.001")
    if args.law in ("ctrl-ilc", "cmd-ilc"):
        return check_joint_ilc(args)
    if args.trial:
        trial = Trial.load(args.trial)
        if CMD_POSE not in trial:
            raise ConfigError(
                f"--trial '{args.trial}' is not a Cartesian trial; identification needs cmd_pose and pose"
            )
        fits = identify_cartesian(trial)
        dt = trial.dt
    else:
        wn = vector(args.wn, "wn", 6, [3.78] * 3 + [2.58] * 3)
        delta = vector(args.delta, "delta", 6, [0.64] * 3 + [1.44] * 3)
        assert wn is not None and delta is not None
        if min(wn) <= 0 or min(delta) <= 0:
            raise ConfigError("--wn and --delta must be > 0")
        fits = [SecondOrderFit(w, z, 1.0, 0.0, True) for w, z in zip(wn, delta, strict=True)]
        dt = args.dt
    options = {"h_cutoff_hz": args.h_cutoff}
    if args.q_cutoff:
        options["q_cutoff_hz"] = floats(args.q_cutoff, "q-cutoff")[0]
    law = build_law("ilc", options, fits=fits)
    law.design(dt)
    margins = law.criterion()
    summary = {
        "satisfied": bool(min(margins) > 0),
        "worst_margin": float(min(margins)),
        "margins": margins,
        "identified": [{"wn": f.wn, "delta": f.delta, "gain": f.gain, "fit_error": f.fit_error} for f in fits],
    }
    if args.json:
        print(strict_json(summary))
        return 0
    for name, fit, margin in zip(DOFS, fits, margins, strict=True):
        verdict = "holds" if margin > 0 else "FAILS"
        print(f"  {name:2s}  wn {fit.wn:7.3f} rad/s  delta {fit.delta:6.3f}  margin {margin:+.4f}  {verdict}")
    print(f"criterion (40) {'holds' if summary['satisfied'] else 'FAILS'}; worst margin {summary['worst_margin']:+.4f}")
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``check irlc`` and ``check ilc``."""
    check = sub.add_parser("check", help="check a learning law's convergence conditions")
    kinds = check.add_subparsers(dest="law", required=True, parser_class=type(check))
    irlc = kinds.add_parser(
        "irlc", help="Theorem III.1 (eqs. 18-20) along a reference or a scenario's first trial, and beta_max"
    )
    add_setup_arguments(irlc)
    irlc.add_argument("--beta", type=float, default=0.5, help="learning gain (default 0.5)")
    irlc.add_argument("--R", help="R diagonal, 1 or 6 values [1/s] (default the paper's 2.5 / 0.92)")
    irlc.add_argument("--upsilon", help="Upsilon diagonal instead of R")
    irlc.add_argument(
        "--every", type=int,
        help="evaluate every N-th sample (default: 20th of the reference; with --scenario the 25th of its first trial, "
        "as the report)",
    )  # fmt: skip
    irlc.add_argument("--json", action="store_true", help="print one JSON object")
    irlc.set_defaults(func=cmd_check_irlc)
    ilc = kinds.add_parser("ilc", help="criterion (40) of the Q/L ILC for given models and filters")
    ilc.add_argument(
        "--law", choices=("ilc", "ctrl-ilc", "cmd-ilc"), default="ilc", help="Q/L (default) or a DOB-paper law"
    )
    ilc.add_argument("--kp", help="ctrl/cmd-ilc: controller kp per joint (default the paper's RA605 gains)")
    ilc.add_argument("--kd", help="ctrl/cmd-ilc: controller kd per joint")
    ilc.add_argument("--lead", type=int, default=1, help="ctrl/cmd-ilc: samples of lead (default 1)")
    ilc.add_argument("--wn", help="natural frequency per DOF [rad/s] (default the paper's 3.78 / 2.58)")
    ilc.add_argument("--delta", help="damping ratio per DOF (default the paper's 0.64 / 1.44)")
    ilc.add_argument("--trial", help="identify the models from this Cartesian trial (.npz) instead")
    ilc.add_argument("--h-cutoff", type=float, default=2.0, help="high-pass H(z) cut-off [Hz]")
    ilc.add_argument("--q-cutoff", help="low-pass Q(z) cut-off [Hz] (Q/L default 50; ctrl/cmd: per joint, the paper's)")
    ilc.add_argument("--dt", type=float, default=1e-3, help="sample period [s]")
    ilc.add_argument("--json", action="store_true", help="print one JSON object")
    ilc.set_defaults(func=cmd_check_ilc)
