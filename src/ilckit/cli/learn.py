"""``ilckit learn``: a learning session from the command line, with a run directory and plots."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ilckit.cli.common import (
    CARTESIAN,
    add_setup_arguments,
    build_setup,
    check_output_dir,
    floats,
    validate_common,
    vector,
)
from ilckit.cli.report import add_report_options
from ilckit.errors import ConfigError

CARTESIAN_METHODS = ("irlc", "ilc", "p-ilc", "pd-ilc", "norm-optimal")
JOINT_METHODS = ("ctrl-ilc", "cmd-ilc", "p-ilc", "pd-ilc", "norm-optimal")
METHODS = ("irlc", "ilc", "ctrl-ilc", "cmd-ilc", "p-ilc", "pd-ilc", "norm-optimal")


def build_law(args: argparse.Namespace, setup: object) -> object:
    """The learning law named by ``--method`` with its options."""
    from ilckit.learning import make_law

    kind = setup.controller_kind  # type: ignore[attr-defined]
    allowed = CARTESIAN_METHODS if kind in CARTESIAN else JOINT_METHODS
    if args.method not in allowed:
        raise ConfigError(
            f"--method {args.method} does not apply to --controller {kind}; choose one of {', '.join(allowed)}"
        )
    controller = setup.controller  # type: ignore[attr-defined]
    n = 6 if kind in CARTESIAN else setup.robot.dof  # type: ignore[attr-defined]
    options: dict[str, object] = {}
    if args.method == "irlc":
        from ilckit.learning.irlc import PAPER_SETTINGS

        if args.R is not None and args.upsilon is not None:
            raise ConfigError("give --R or --upsilon, not both")
        options.update(
            stiffness=controller.stiffness,
            damping=controller.damping,
            beta=args.beta,
            r_gain=vector(args.R, "R", 6, None if args.upsilon else PAPER_SETTINGS["r_gain"]),
            upsilon=vector(args.upsilon, "upsilon", 6),
            error_rate=args.error_rate,
            form=args.form,
            contact_threshold=args.contact_threshold,
            contact_mode=args.contact_mode,
            leak=args.leak,
            max_step=vector(args.max_step, "max-step", 6),
            max_offset=vector(args.max_offset, "max-offset", 6),
            lowpass_hz=args.lowpass,
        )
    elif args.method == "ilc":
        options.update(
            h_cutoff_hz=args.h_cutoff,
            q_cutoff_hz=floats(args.q_cutoff, "q-cutoff")[0] if args.q_cutoff else 50.0,
            model=args.ilc_model,
        )
    elif args.method in ("ctrl-ilc", "cmd-ilc"):
        options.update(kp=controller.kp, kd=controller.kd, dt=controller.dt, lead=args.lead)
        if args.q_cutoff:
            options["q_cutoff_hz"] = vector(args.q_cutoff, "q-cutoff", n)
    elif args.method in ("p-ilc", "pd-ilc"):
        options.update(gain=vector(args.gain, "gain", n, [0.5] * n), target=_target(args, kind), lead=args.lead)
        if args.method == "pd-ilc":
            options["derivative_gain"] = vector(args.derivative_gain, "derivative-gain", n, [0.05] * n)
    else:
        options.update(
            weight_error=args.weight_error,
            weight_input=args.weight_input,
            weight_change=args.weight_change,
            target=_target(args, kind),
        )
        if kind not in CARTESIAN:
            options["joint_gains"] = (controller.kp, controller.kd, controller.dt)
    return make_law(args.method, **options)


def _target(args: argparse.Namespace, kind: str) -> str:
    if kind in CARTESIAN:
        if args.target not in (None, "reference"):
            raise ConfigError(
                f"--target {args.target} does not apply to --controller impedance (it learns the reference)"
            )
        return "reference"
    if args.target == "reference":
        raise ConfigError("--target reference applies to --controller impedance; use offset or feedforward")
    return args.target or "feedforward"


def cmd_learn(args: argparse.Namespace) -> int:
    """Run a learning session and write the run directory."""
    from ilckit.plotting import plot_learning
    from ilckit.progress import Progress
    from ilckit.session import Session, StopRules

    validate_common(args)
    check_output_dir(args.out, "out")
    if args.iterations < 1:
        raise ConfigError(f"--iterations {args.iterations}: run at least 1 trial")
    out = Path(args.out)
    if (out / "summary.jsonl").exists() and not args.resume:
        raise ConfigError(f"--out '{out}' already holds a run; add --resume to continue it or choose a new folder")
    setup = build_setup(args, default_reference={"point-to-point": (4.0, {"hold": 0.2, "settle": 1.8})})
    law = build_law(args, setup)
    for warning in setup.robot.assumptions:  # type: ignore[attr-defined]  # what the set-up assumed, as simulate says
        print(f"warning: {warning}", file=sys.stderr)
    rules = StopRules(
        max_iterations=args.iterations,
        tolerance=args.tolerance,
        divergence_factor=args.divergence_factor,
        max_step=None
        if args.stop_step is None
        else tuple(vector(args.stop_step, "stop-step", 6 if setup.controller_kind in CARTESIAN else setup.robot.dof)),  # type: ignore[arg-type,attr-defined]
    )
    bar = Progress(args.iterations, f"learn {args.method}", enabled=not args.quiet)

    unit = "mm" if setup.controller_kind in CARTESIAN else "mrad"

    def report(row: dict[str, object]) -> None:
        error = 1000 * float(row["error_norm"])  # type: ignore[arg-type]
        bar.label = f"learn {args.method}: iteration {row['iteration']}, RMS error {error:.2f} {unit}"
        bar.update(int(row["iteration"]) + 1)  # type: ignore[call-overload]

    session = Session(
        setup.plant, setup.controller, law, setup.reference, rules=rules, out_dir=out, on_iteration=report,
        videos=not (args.no_report or args.no_video), digests=not args.no_report, stop_at_reflex=args.stop_at_reflex,
    )  # type: ignore[arg-type]  # fmt: skip
    result = session.run(resume=args.resume)
    bar.close()
    figure = plot_learning(out)
    print(f"stopped: {result.stop_reason}; best iteration {result.best_iteration}")
    line = reflex_line(result.rows, setup.controller, setup.robot)
    if line:
        print(line)
    print(f"wrote {out / 'summary.jsonl'} and {len(result.rows)} trials; plots: {figure}")
    if not args.no_report:
        from ilckit.report import write_report

        print(f"report: {write_report(out, video=not args.no_video, progress=not args.quiet)}")
    return 0


def reflex_line(rows: list[dict[str, object]], controller: object, robot: object) -> str:
    """Where a real robot's collision reflex would have stopped the run's trials, in one line ('' without one)."""
    from ilckit.analysis.reflex import collision_thresholds

    thresholds = collision_thresholds(controller, robot)
    hit = [r for r in rows if r.get("reflex")]
    if thresholds is None or not hit:
        return ""
    where = f"the collision reflex ({thresholds.source} thresholds)"
    iterations = ", ".join(str(r["iteration"]) for r in hit)
    if hit[-1].get("stopped"):
        return f"reflex: {where} stopped trial {hit[-1]['iteration']} at {hit[-1]['reflex']} (--stop-at-reflex)"
    return f"reflex: {where} would have stopped iterations {iterations} of {len(rows)}; first: {hit[0]['reflex']}"


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``learn``."""
    p = sub.add_parser("learn", help="run a learning session (trial, update, trial, ...) into a run directory")
    add_setup_arguments(p)
    p.add_argument("--method", required=True, choices=METHODS, help="learning law")
    p.add_argument("--iterations", type=int, default=6, help="trials to run at most (default 6)")
    p.add_argument("--out", required=True, help="run directory (trial_NNN.npz, summary.jsonl, learning.png)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out")
    add_report_options(p)
    p.add_argument("--tolerance", type=float, help="stop when the RMS error norm falls below this [m or rad]")
    p.add_argument("--divergence-factor", type=float, default=3.0, help="stop if the error norm grows this much")
    p.add_argument("--stop-step", help="stop if a reference step exceeds this per DOF")
    g = p.add_argument_group("irlc")
    g.add_argument("--beta", type=float, default=0.5, help="learning gain beta (default 0.5)")
    g.add_argument("--R", help="R diagonal, 1 or 6 values [1/s] (default the paper's 2.5 / 0.92)")
    g.add_argument("--upsilon", help="Upsilon diagonal instead of R: R = D^-1 (K - Upsilon)")
    g.add_argument(
        "--error-rate", choices=("paper", "full"), default="paper", help="e_dot = -xi_dot (paper) or the full rate"
    )
    g.add_argument("--form", choices=("reference", "feedforward"), default="reference", help="eq. (16) or eq. (13)")
    g.add_argument("--contact-threshold", type=float, help="freeze/leak the update above this contact force [N]")
    g.add_argument("--contact-mode", choices=("freeze", "leak"), default="freeze")
    g.add_argument("--leak", type=float, default=0.5, help="fraction of the offset removed where in contact")
    g.add_argument("--max-step", help="bound on the reference change per iteration, per DOF [m, rad]")
    g.add_argument("--max-offset", help="bound on |xi_d - xi_R| per DOF [m, rad]")
    g.add_argument("--lowpass", type=float, help="zero-phase low-pass on the correction [Hz]")
    g = p.add_argument_group("ilc, ctrl-ilc, cmd-ilc, p-ilc, pd-ilc, norm-optimal")
    g.add_argument("--h-cutoff", type=float, default=2.0, help="Q/L ILC: high-pass H(z) cut-off [Hz]")
    g.add_argument(
        "--ilc-model", choices=("identified", "paper", "identified+paper"), default="identified",
        help="Q/L ILC: G_c fitted to the first trial (flagged fits refused), the paper's, or theirs for flagged DOFs",
    )  # fmt: skip
    g.add_argument("--q-cutoff", help="robust filter cut-off(s) [Hz] (Q/L: 50; ctrl/cmd: the paper's per joint)")
    g.add_argument("--lead", type=int, default=1, help="samples of lead on the error (default 1)")
    g.add_argument("--gain", help="P/PD-type learning gain(s)")
    g.add_argument("--derivative-gain", help="PD-type derivative gain(s) [s]")
    g.add_argument("--target", choices=("reference", "offset", "feedforward"), help="input to learn (joint laws)")
    g.add_argument("--weight-error", type=float, default=1.0)
    g.add_argument("--weight-input", type=float, default=0.0)
    g.add_argument("--weight-change", type=float, default=1e-3)
    p.set_defaults(func=cmd_learn)
