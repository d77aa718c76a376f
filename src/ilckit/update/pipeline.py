"""One update between real trials: read the log, run the law, bound the step, write the next reference.

Two pipelines share their steps (output check, gains file, state, ``--reference``, Delta V):

- Cartesian (``irlc``, ``ilc``): a CSV or bag log of poses (and twist, wrench, joints), the
  next impedance reference xi_d^{i+1} as poses (IRLC eq. 16; the Q/L ILC eq. 37).
- Joint (``ctrl-ilc``, ``cmd-ilc``): a CSV log of joints, the next u_ILC or r (the DOB paper).

The correction a trial ran is taken from the log's commanded columns (``cmd_*`` / ``r*`` /
``u*``) when present, else from the file the previous update wrote (``--state``).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

import ilckit.update.config as gains
import ilckit.update.safety as safety
from ilckit.errors import ConfigError
from ilckit.io.formats import format_of, read_log
from ilckit.io.outputs import continuous_quaternions, sha256, sidecar_path
from ilckit.io.trial_log import POSE_COLUMNS
from ilckit.trial import CMD_POSE, POSE, Q_DES, REF_POSE, Q, R
from ilckit.update.options import UpdateOptions
from ilckit.update.state import check_out, load_state, state_reference, write

DOF = safety.DOF
MIN_ILC_SAMPLES = 50


@dataclasses.dataclass(frozen=True)
class UpdateResult:
    """What an update wrote and found.

    Attributes:
        out: The next reference's file.
        sidecar: Its ``.json`` sidecar (law settings, input hash, summary, state).
        summary: ``V``, ``dV``, ``rms_error``, ``final_error``, ``max_step`` (per DOF or joint),
            ``warnings``, and per law ``criterion_margin`` (Q/L), ``convergence`` (joint laws),
            ``conditions`` (with a robot).
        labels: The DOF or joint names the per-DOF lists follow.
    """

    out: Path
    sidecar: Path
    summary: dict[str, object]
    labels: tuple[str, ...]


def run(options: UpdateOptions) -> UpdateResult:
    """The update ``options`` describe.

    Raises:
        ConfigError, TrajectoryError: Bad options, gains, state or log; nothing has been written.
    """
    if options.method not in gains.methods():
        raise ConfigError(f"--method {options.method!r}: choose one of {', '.join(gains.methods())}")
    if options.method in ("ctrl-ilc", "cmd-ilc"):
        return joint(options)
    return cartesian(options)


def desired_reference(options: UpdateOptions, cartesian: bool):  # type: ignore[no-untyped-def]
    """The ``--reference`` file (the task's desired reference and time base), or None."""
    if not options.reference:
        return None
    from ilckit.io.csv_log import read_table
    from ilckit.io.trial_log import unit_quaternions
    from ilckit.references import CartesianReference, load_reference_csv

    reference = load_reference_csv(options.reference)  # its time base checked as a reference's (1e-6)
    if isinstance(reference, CartesianReference):  # and its quaternions like a log's: unit, in metres
        header, data = read_table(Path(options.reference))
        raw = data[:, [header.index(c) for c in POSE_COLUMNS]]
        poses = unit_quaternions(f"--reference '{options.reference}'", raw, "reference", [])
        reference = CartesianReference.from_poses(reference.t, poses)
    if cartesian != isinstance(reference, CartesianReference):
        kind = "Cartesian (t,x,y,z,qx,qy,qz,qw)" if cartesian else "joint (t,q1..qn)"
        raise ConfigError(f"--reference '{options.reference}': --method {options.method} needs a {kind} reference")
    return reference


def read_cartesian(options: UpdateOptions, path: str, desired):  # type: ignore[no-untyped-def]
    """The Cartesian trial log at ``path``: a rosbag2 directory, an MCAP file or a CSV file."""
    from ilckit.io.bag import BagTopics

    topics = BagTopics(options.pose_topic, options.cmd_topic, options.desired_topic, options.twist_topic)
    return read_log(path, "cartesian", topics=topics, desired=desired, resample=options.resample)


def previous_v(options: UpdateOptions, read, index, v: float, n: int, warnings: list[str]) -> float | None:  # type: ignore[no-untyped-def]
    """Delta V against ``--previous-log`` (None without it), with a warning when V grew."""
    if not options.previous_log:
        return None
    previous = read(options.previous_log).trial
    if len(previous.t) != n:
        raise ConfigError(
            f"--previous-log has {len(previous.t)} samples, --log {n}; give logs of the same task (or --resample both "
            "onto one --reference)"
        )
    dv = v - index(previous)
    if dv > 0:
        warnings.append(f"V grew against the previous log (Delta V = {dv:.4g}): the learning may be diverging")
    return dv


def _errors(error: np.ndarray, step: np.ndarray, v: float, dv: float | None, warnings: list[str]) -> dict[str, object]:
    return {
        "V": v,
        "dV": dv,
        "rms_error": np.sqrt(np.mean(error**2, axis=0)).tolist(),
        "final_error": np.abs(error[-1]).tolist(),
        "max_step": np.abs(step).max(axis=0).tolist(),
        "warnings": warnings,
    }


def _check_filter(options: UpdateOptions, trial=None) -> None:  # type: ignore[no-untyped-def]
    cut = options.filter
    if cut is None:
        return
    if not (np.isfinite(cut) and cut > 0):
        raise ConfigError(f"--filter {cut}: the low-pass cut-off must be a number > 0 [Hz], e.g. 20")
    if trial is not None:
        duration = trial.t[-1] - trial.t[0]
        if not 1.0 / duration <= cut < 0.5 / trial.dt:
            raise ConfigError(
                f"--filter {cut} Hz: give a cut-off between 1/duration = {1 / duration:.3g} Hz and the Nyquist "
                f"frequency {0.5 / trial.dt:.4g} Hz of this log"
            )


def _check_wrench(options: UpdateOptions, law, trial) -> None:  # type: ignore[no-untyped-def]
    """A contact-aware IRLC needs the measured wrench: refuse a log without one, naming what is missing."""
    if options.method != "irlc" or law.contact_threshold is None or trial.metadata.get("has_wrench"):
        return
    topics = trial.metadata.get("topics")
    if isinstance(topics, dict):  # a bag
        missing = (
            f"its measured-state topic '{topics[POSE]}' carries no external wrench (a Franka state's "
            "O_F_ext_hat_K / o_f_ext_hat_k)"
        )
    else:
        missing = "it has no fx, fy, fz, mx, my, mz columns"
    raise ConfigError(
        f"[irlc].contact_threshold = {law.contact_threshold:g} N needs the measured external wrench, and log "
        f"'{options.log}' has none: {missing}; record it, or remove contact_threshold"
    )


def cartesian(options: UpdateOptions) -> UpdateResult:
    """IRLC (eq. 16) or the Q/L ILC (eq. 37) from a Cartesian log: the next impedance reference."""
    from ilckit.analysis.irlc import performance_index
    from ilckit.geometry import pose_error_series

    out = check_out(options, cartesian=True)
    config = gains.load_config(options.config, options.method)
    state, state_path = load_state(options)
    desired = desired_reference(options, cartesian=True)
    warnings: list[str] = []
    _check_filter(options)
    irlc = gains.irlc_law(config, options.filter if options.method == "irlc" else None)
    if options.method == "ilc" and options.filter is not None:
        raise ConfigError("--filter applies to --method irlc; the Q/L ILC filters with [ilc].q_cutoff_hz")
    if options.method != "irlc" and options.filter is not None:
        raise ConfigError(f"--filter applies to --method irlc, not to {options.method} (its own settings are [law])")
    if options.method == "irlc":
        law = irlc
    elif options.method == "ilc":
        law = gains.ql_law(config, state, warnings)
    else:  # a registered Cartesian law
        law = gains.other_law(config, options.method, irlc)
    log = read_cartesian(options, options.log, desired)
    trial = log.trial
    warnings[:0] = log.warnings
    if options.controller is not None:  # the controller the next reference streams into
        from ilckit.controllers import CONTROLLERS, canonical, stream_warning
        from ilckit.franka import BAGS, PROFILES, STACKS

        name = canonical(options.controller)
        if CONTROLLERS[name].space != "cartesian":
            raise ConfigError(f"--controller {name} follows a joint reference; a Cartesian law streams a pose")
        warning = stream_warning(name)
        if warning:
            warnings.insert(0, warning)
        profile = CONTROLLERS[name].profile
        if profile is not None and out.suffix in BAGS and out.suffix != STACKS[PROFILES[profile].stack][1]:
            ros, suffix, play = STACKS[PROFILES[profile].stack]
            warnings.insert(0, f"--controller {name} runs on {ros}, --out writes {BAGS[out.suffix]}: write {suffix} "
                               f"({play}), or bridge the topic")  # fmt: skip
    _check_filter(options, trial)
    if options.method == "ilc" and len(trial.t) < MIN_ILC_SAMPLES:
        raise ConfigError(
            f"--method ilc: the log has {len(trial.t)} samples; identifying its model needs a whole trial "
            f"(at least {MIN_ILC_SAMPLES})"
        )
    if state is not None and trial.metadata.get("desired_is_commanded"):
        raise ConfigError(
            f"log '{options.log}' has no desired-pose topic '{options.desired_topic}', and with --state this is not "
            "iteration 0: record the desired pose (the MCAP ilckit writes carries it) or give --reference"
        )
    _check_wrench(options, irlc, trial)
    if options.twist_from_joints and not options.robot:
        raise ConfigError("--twist-from-joints needs --robot (the kinematics for J(q) dq)")
    model = None
    if options.robot:
        import ilckit.update.robot as robot  # loads Pinocchio: only with --robot

        model = robot.robot_model(options.robot, options.ee_frame)
        if options.twist_from_joints:
            robot.twist_from_joints(options.robot, model, trial, warnings)
    if not trial.metadata.get("has_cmd") and state is not None and state_path is not None:
        t_state, poses = state_reference(state, state_path, POSE_COLUMNS, warnings)
        if len(t_state) != len(trial.t):
            raise ConfigError(
                f"--state reference has {len(t_state)} samples, the log {len(trial.t)}; log the commanded reference"
            )
        trial.arrays[CMD_POSE] = continuous_quaternions(poses)
        warnings.append("the log has no commanded reference: taken from the previous update's output")
    correction = law.update(trial)
    if correction.info.get("paper_model_for"):
        dofs = ", ".join(correction.info["paper_model_for"])  # type: ignore[arg-type]
        warnings.append(f"Q/L ILC: the paper's G_c stands in for the flagged or unexcited fits of {dofs}")
    reference, step = safety.cartesian(config.get("safety", {}), correction, trial, options.clip, warnings)

    def index(tr) -> float:  # type: ignore[no-untyped-def]
        return performance_index(tr, irlc.damping, irlc.beta, irlc.r_gain, error_rate=irlc.error_rate)

    v = index(trial)
    dv = previous_v(options, lambda p: read_cartesian(options, p, desired), index, v, len(trial.t), warnings)
    summary = _errors(pose_error_series(trial[REF_POSE], trial[POSE]), step, v, dv, warnings)
    if options.method == "ilc":
        summary["criterion_margin"] = correction.info["criterion_margin"]
    if model is not None:
        import ilckit.update.robot as robot  # loads Pinocchio: only with --robot

        summary["conditions"] = robot.conditions(options.robot, model, trial, irlc, warnings)
    poses = continuous_quaternions(reference.poses)
    settings = law.settings()
    sidecar = {
        "law": settings,
        "input": str(options.log),
        "input_sha256": sha256(options.log),
        "summary": summary,
        "state": {
            "method": options.method,
            "file": out.name,
            "topic": options.cmd_topic if format_of(out).topics else None,
            "identified": settings.get("identified"),
        },
    }
    write(options, out, trial, {name: poses[:, i] for i, name in enumerate(POSE_COLUMNS)}, sidecar, poses=poses)
    return UpdateResult(out, sidecar_path(out), summary, DOF)


def joint(options: UpdateOptions) -> UpdateResult:
    """Control- or command-based ILC (the DOB paper) from a joint log: the next u_ILC or r."""
    for flag, value in (
        ("--filter", options.filter),
        ("--robot", options.robot),
        ("--twist-from-joints", options.twist_from_joints),
    ):
        if value:
            raise ConfigError(f"{flag} applies to the Cartesian laws (irlc, ilc), not --method {options.method}")
    if options.controller is not None:
        raise ConfigError(f"--controller applies to the Cartesian laws (irlc, ilc), not --method {options.method}")
    out = check_out(options, cartesian=False)
    config = gains.load_config(options.config, options.method)
    state, state_path = load_state(options)
    desired = desired_reference(options, cartesian=False)

    def read(path: str):  # type: ignore[no-untyped-def]
        return read_log(path, "joint", desired=None if desired is None else desired.t, resample=options.resample)

    log = read(options.log)
    trial, warnings = log.trial, list(log.warnings)
    if desired is not None:
        if desired.q.shape[1] != trial[Q].shape[1]:
            raise ConfigError(f"--reference has {desired.q.shape[1]} joints, the log {trial[Q].shape[1]}")
        trial.arrays[Q_DES] = desired.q
    n = trial[Q].shape[1]
    control = options.method == "ctrl-ilc"
    previous_name, prefix = ("u_ilc", "u") if control else (R, R)
    columns = tuple(f"{prefix}{j + 1}" for j in range(n))
    if not trial.metadata.get(f"has_{prefix}") and state is not None and state_path is not None:
        t_state, values = state_reference(state, state_path, columns, warnings)
        if len(t_state) != len(trial.t):
            raise ConfigError(
                f"--state file has {len(t_state)} samples, the log {len(trial.t)}; log {prefix}1..{prefix}{n}"
            )
        trial.arrays[previous_name] = values
        warnings.append(
            f"the log has no {prefix}1..{prefix}{n}: the trial's correction is the previous update's output"
        )
    law = gains.joint_law(config, options.method, n, trial.dt)
    correction = law.update(trial)
    learned = correction.reference.feedforward if control else correction.reference.offset
    previous = trial[previous_name]
    learned = safety.joint(
        config.get("safety", {}), options.method, learned, previous, correction.step, trial.t, options.clip, warnings
    )

    def index(tr) -> float:  # type: ignore[no-untyped-def]
        return float(np.trapezoid(np.sum((tr[Q_DES] - tr[Q]) ** 2, axis=1), tr.t))

    v = index(trial)
    dv = previous_v(options, read, index, v, len(trial.t), warnings)
    summary = _errors(trial[Q_DES] - trial[Q], learned - previous, v, dv, warnings)
    summary.pop("warnings")  # convergence comes before the warnings, as it always did
    summary.update(convergence=correction.info.get("convergence_zoh"), warnings=warnings)
    sidecar = {
        "law": law.settings(),
        "input": str(options.log),
        "input_sha256": sha256(options.log),
        "summary": summary,
        "state": {"method": options.method, "file": out.name},
    }
    write(options, out, trial, {name: learned[:, j] for j, name in enumerate(columns)}, sidecar)
    return UpdateResult(out, sidecar_path(out), summary, tuple(f"joint {j + 1}" for j in range(n)))
