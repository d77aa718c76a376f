"""``ilckit update`` and ``ilckit init-config``: learning between real trials.

Reads one trial's log (CSV, rosbag2 directory or MCAP file), computes the next reference with
the named law, checks it against the ``[safety]`` bounds, and writes it (CSV or MCAP, plus a
JSON sidecar) for the robot's controller to stream.

State between calls: the sidecar keeps the law's state under ``"state"`` (the Q/L ILC's
identified model; for every law the file it wrote, i.e. the correction the next trial runs).
The next call reads it from ``--state PREVIOUS.json`` only (never implicitly: rerunning an
update must not wind it up). The correction a trial ran is taken from the
log's ``cmd_*`` / ``r*`` / ``u*`` columns when present, else from the state's file.
"""

from __future__ import annotations

import argparse
import json
import sys
import tomllib
from pathlib import Path

import numpy as np

from ilckit.errors import ConfigError

IMPEDANCE = """[impedance]                                  # the robot's Cartesian impedance (eq. 8)
stiffness = [150, 150, 150, 15, 15, 15]      # K [N/m, N m/rad]
damping = [50, 50, 50, 10, 10, 10]           # D [N s/m, N m s/rad]
"""
CARTESIAN_SAFETY = """[safety]                                     # refuse (or --clip) corrections beyond these
max_step = [0.03, 0.03, 0.03, 0.1, 0.1, 0.1]      # per iteration [m, rad]
workspace_min = [-1.0, -1.0, 0.0]            # [m], base frame
workspace_max = [1.0, 1.0, 1.3]
"""
IRLC_TEMPLATE = f"""# ilckit gains for `ilckit update --method irlc` (values: the IRLC paper, Panda peg-in-hole)
# Vector values are per DOF in base-frame order x, y, z, rx, ry, rz; one number applies to all.

{IMPEDANCE}
[irlc]                                       # the update law (eq. 16)
beta = {{beta}}                                   # learning gain
R = {{R}}        # [1/s]; or give upsilon = [...] (R = D^-1 (K - Upsilon))
error_rate = "paper"                         # "paper": e_dot = -xi_dot; "full": xi_dot_R - xi_dot
# contact_threshold = 3.0                    # [N] freeze/leak the update where the measured force exceeds it
# contact_mode = "leak"

{CARTESIAN_SAFETY}"""

ILC_TEMPLATE = f"""# ilckit gains for `ilckit update --method ilc` (the IRLC paper's Q/L-filter ILC, eqs. 37-40)
# The per-DOF model G_c(s) (eq. 38) is identified from the first trial and kept in the output's
# sidecar: pass it to the next call with --state NEXT.json.

{IMPEDANCE}
[irlc]                                       # only for the performance index V (eq. 21) in the summary
beta = {{beta}}
R = {{R}}

[ilc]
h_cutoff_hz = 2.0                            # high-pass H(z) cut-off: the convergence rate
q_cutoff_hz = 50.0                           # low-pass Q(z), zero phase (the paper's 50 Hz)
zero_radius = 0.9                            # zeros of G(z) beyond this radius are replaced by their gain
model = "identified"                         # G_c fitted to this log; flagged fits are refused. Or "paper"
                                             # (the paper's G_c) or "identified+paper" (paper's for flagged DOFs)

{CARTESIAN_SAFETY}"""

JOINT_TEMPLATE = """# ilckit gains for `ilckit update --method {method}` (values: the DOB paper, RA605)
# Vector values are per joint; one number applies to all.

[controller]                                 # the robot's computed-torque PD gains (eq. 4)
kp = [3600, 1600, 1225, 2500, 5625, 11025]   # [1/s^2]
kd = [120, 80, 70, 100, 150, 210]            # [1/s]

[ilc]
q_cutoff = [20, 13, 20, 10, 13, 13]          # robust filter cut-offs [Hz], zero phase
lead = 1                                     # samples of lead on the error

[safety]
max_step = {max_step}                        # per iteration, per joint [{unit}]
"""

#: The templates with ``{beta}`` and ``{R}`` placeholders; :func:`template` fills them from the presets.
_TEMPLATES = {
    "irlc": IRLC_TEMPLATE,
    "ilc": ILC_TEMPLATE,
    "ctrl-ilc": JOINT_TEMPLATE.format(method="ctrl-ilc", max_step=50.0, unit="rad/s^2"),
    "cmd-ilc": JOINT_TEMPLATE.format(method="cmd-ilc", max_step=0.01, unit="rad"),
}
SAFETY_DEFAULTS = {
    "max_step": [0.03, 0.03, 0.03, 0.1, 0.1, 0.1],
    "workspace_min": [-1.0, -1.0, 0.0],
    "workspace_max": [1.0, 1.0, 1.3],
}
JOINT_STEP_DEFAULTS = {"ctrl-ilc": 50.0, "cmd-ilc": 0.01}
SECTIONS = {
    "irlc": {"impedance", "irlc", "safety"},
    "ilc": {"impedance", "irlc", "ilc", "safety"},
    "ctrl-ilc": {"controller", "ilc", "safety"},
    "cmd-ilc": {"controller", "ilc", "safety"},
}
DOF = ("x", "y", "z", "rx", "ry", "rz")
POSE_COLUMNS = ("x", "y", "z", "qx", "qy", "qz", "qw")
MIN_ILC_SAMPLES = 50


def cmd_init_config(args: argparse.Namespace) -> int:
    """Print a commented gains template with the paper's values."""
    sys.stdout.write(template(args.method))
    return 0


def template(method: str) -> str:
    """The commented gains template of ``method``, the IRLC law's beta and R from its preset (``PAPER_SETTINGS``)."""
    text = _TEMPLATES[method]
    if method in ("irlc", "ilc"):
        from ilckit.learning.irlc import PAPER_SETTINGS

        r_gain = ", ".join(f"{r:g}" for r in PAPER_SETTINGS["r_gain"])  # type: ignore[attr-defined]
        text = text.replace("{beta}", f"{PAPER_SETTINGS['beta']:g}").replace("{R}", f"[{r_gain}]")
    return text


def _load_config(path: str, method: str) -> dict[str, object]:
    file = Path(path)
    if not file.is_file():
        raise ConfigError(
            f"--config '{path}' does not exist; write one with: ilckit init-config --method {method} > gains.toml"
        )
    try:
        config = tomllib.loads(file.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"--config '{path}': not valid TOML ({exc})") from exc
    for name, section in config.items():
        if not isinstance(section, dict):
            raise ConfigError(f"--config '{path}': '{name}' must be a [table]; see ilckit init-config")
    unknown = sorted(set(config) - SECTIONS[method])
    if unknown:
        raise ConfigError(
            f"--config '{path}': unknown section(s) {unknown} for --method {method}; allowed: "
            f"{sorted(SECTIONS[method])}"
        )
    keys = set(config.get("safety", {})) - ({"max_step"} if method in JOINT_STEP_DEFAULTS else set(SAFETY_DEFAULTS))
    if keys:
        raise ConfigError(f"--config '{path}': unknown key(s) {sorted(keys)} in [safety]; see ilckit init-config")
    return config


def _vector(section: dict[str, object], key: str, n: int, where: str) -> np.ndarray | None:
    if key not in section:
        return None
    raw = section[key]
    items = raw if isinstance(raw, list) else [raw]
    if any(isinstance(v, bool) or not isinstance(v, int | float) for v in items):
        raise ConfigError(f"{where}.{key}: give 1 or {n} finite numbers, got {raw!r}")
    value = np.asarray(items, dtype=float)
    if value.size == 1:
        value = np.full(n, float(value[0]))
    if value.shape != (n,) or not np.all(np.isfinite(value)):
        raise ConfigError(f"{where}.{key}: give 1 or {n} finite numbers, got {section[key]!r}")
    return value


def _number(section: dict[str, object], key: str, default: float, where: str) -> float:
    value = section.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
        raise ConfigError(f"{where}.{key}: give a finite number, got {value!r}")
    return float(value)


def _impedance(config: dict[str, object]) -> tuple[np.ndarray, np.ndarray]:
    impedance = config.get("impedance", {})
    stiffness = _vector(impedance, "stiffness", 6, "[impedance]")  # type: ignore[arg-type]
    damping = _vector(impedance, "damping", 6, "[impedance]")  # type: ignore[arg-type]
    if stiffness is None or damping is None:
        raise ConfigError("--config [impedance] needs stiffness and damping (the robot's K and D)")
    return stiffness, damping


def _irlc_law(config: dict[str, object], lowpass: float | None):  # type: ignore[no-untyped-def]
    from ilckit.learning import IRLC

    stiffness, damping = _impedance(config)
    irlc = config.get("irlc", {})
    allowed = {"beta", "R", "upsilon", "error_rate", "contact_threshold", "contact_mode", "leak", "max_offset"}
    unknown = sorted(set(irlc) - allowed)  # type: ignore[arg-type]
    if unknown:
        raise ConfigError(f"--config [irlc]: unknown key(s) {unknown}; allowed: {sorted(allowed)}")
    threshold = irlc.get("contact_threshold")  # type: ignore[union-attr]
    return IRLC(
        stiffness,
        damping,
        beta=_number(irlc, "beta", 0.5, "[irlc]"),  # type: ignore[arg-type]
        r_gain=_vector(irlc, "R", 6, "[irlc]"),  # type: ignore[arg-type]
        upsilon=_vector(irlc, "upsilon", 6, "[irlc]"),  # type: ignore[arg-type]
        error_rate=str(irlc.get("error_rate", "paper")),  # type: ignore[union-attr]
        contact_threshold=None if threshold is None else _number(irlc, "contact_threshold", 0, "[irlc]"),  # type: ignore[arg-type]
        contact_mode=str(irlc.get("contact_mode", "freeze")),  # type: ignore[union-attr]
        leak=_number(irlc, "leak", 0.5, "[irlc]"),  # type: ignore[arg-type]
        max_offset=_vector(irlc, "max_offset", 6, "[irlc]"),  # type: ignore[arg-type]
        lowpass_hz=lowpass,
    )


def _ilc_law(config: dict[str, object], state: dict[str, object] | None, warnings: list[str], lowpass: float | None):  # type: ignore[no-untyped-def]
    from ilckit.analysis.identify import SecondOrderFit
    from ilckit.learning import QLILC

    if lowpass is not None:
        raise ConfigError("--filter applies to --method irlc; the Q/L ILC filters with [ilc].q_cutoff_hz")

    ilc = config.get("ilc", {})
    allowed = {"h_cutoff_hz", "q_cutoff_hz", "zero_radius", "model"}
    unknown = sorted(set(ilc) - allowed)  # type: ignore[arg-type]
    if unknown:
        raise ConfigError(f"--config [ilc]: unknown key(s) {unknown}; allowed: {sorted(allowed)}")
    fits = None
    if state and state.get("identified"):
        try:
            fits = [  # strict JSON stores an unexcited DOF's NaN fit error as null
                SecondOrderFit(**{**f, "fit_error": float("nan") if f["fit_error"] is None else f["fit_error"]})
                for f in state["identified"]  # type: ignore[union-attr]
            ]
        except (TypeError, KeyError) as exc:
            raise ConfigError(
                f"--state: the identified model is damaged ({exc}); start again without --state"
            ) from None
    else:
        warnings.append(
            "Q/L ILC: model identified from this log (a first iteration); later calls keep it via --state NEXT.json"
        )
    model = ilc.get("model", "identified")  # type: ignore[union-attr]
    if model not in QLILC.MODELS:
        raise ConfigError(f"--config [ilc].model = {model!r}: choose one of {', '.join(QLILC.MODELS)}")
    law = QLILC(
        h_cutoff_hz=_number(ilc, "h_cutoff_hz", 2.0, "[ilc]"),  # type: ignore[arg-type]
        q_cutoff_hz=_number(ilc, "q_cutoff_hz", 50.0, "[ilc]"),  # type: ignore[arg-type]
        zero_radius=_number(ilc, "zero_radius", 0.9, "[ilc]"),  # type: ignore[arg-type]
        fits=fits,
        model="identified" if fits is not None and model == "paper" else model,  # the state keeps its model
    )
    return law


def _check_out(args: argparse.Namespace, cartesian: bool) -> Path:
    from ilckit.io.outputs import sidecar_path

    out = Path(args.out)
    allowed = (".csv", ".mcap") if cartesian else (".csv",)
    if out.suffix not in allowed:
        kinds = "a .csv (reference CSV) or a .mcap (ROS 2 bag of PoseStamped)" if cartesian else "a .csv"
        raise ConfigError(f"--out '{out}': give {kinds} file name")
    inputs = {
        flag: Path(value).resolve()
        for flag, value in (
            ("--log", args.log), ("--previous-log", args.previous_log), ("--reference", args.reference),
            ("--state", args.state), ("--config", args.config),
        )
        if value
    }  # fmt: skip
    for target in (out, sidecar_path(out)):
        for flag, path in inputs.items():
            if target.resolve() == path or path in target.resolve().parents:
                raise ConfigError(f"--out '{out}' would overwrite {flag} '{path}'; write the next reference elsewhere")
        if target.is_dir():
            raise ConfigError(f"--out '{out}': '{target}' is a directory; give a file name")
        if target.exists() and not args.force:
            what = "exists" if target == out else f"has a sidecar '{target}' already"
            raise ConfigError(f"--out '{out}' {what}; pass --force to replace it, or choose another name")
    side = sidecar_path(out)
    if side.exists():
        try:
            owner = json.loads(side.read_text())["state"]["file"]
        except (ValueError, KeyError, TypeError, UnicodeDecodeError):
            owner = out.name
        if owner != out.name:
            raise ConfigError(f"--out '{out}': the sidecar '{side}' belongs to '{owner}'; choose another name")
    return out


def _load_state(args: argparse.Namespace) -> tuple[dict[str, object] | None, Path | None]:
    """The previous update's state, from --state (never implicitly: rerunning an update must not wind it up)."""
    if not args.state:
        return None, None
    path = Path(args.state)
    if not path.is_file():
        raise ConfigError(f"--state '{path}' does not exist; give the .json sidecar the previous update wrote")
    try:
        sidecar = json.loads(path.read_text())
        state = sidecar["state"]
        method = state["method"]
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError) as exc:
        raise ConfigError(f"--state '{path}': not an ilckit update sidecar ({exc!r} missing or invalid)") from None
    if not isinstance(state, dict) or not isinstance(state.get("file"), str):
        raise ConfigError(f"--state '{path}': its state has no 'file'; give the .json the previous update wrote")
    if method != args.method:
        raise ConfigError(f"--state '{path}' is the state of --method {method}, not {args.method}")
    return state, path


def _state_reference(state: dict[str, object], path: Path, columns: tuple[str, ...], warnings: list[str]):  # type: ignore[no-untyped-def]
    """(t, values) of the file a previous update wrote (the correction this trial ran)."""
    from ilckit.io.outputs import sha256

    file = path.parent / str(state["file"])
    if not file.is_file():
        raise ConfigError(f"--state '{path}': its reference file '{file}' is gone; give the log's commanded columns")
    if sha256(file) != state.get("sha256"):
        warnings.append(f"'{file}' changed since ilckit wrote it: using it as it is now")
    if file.suffix == ".mcap":
        from ilckit.io.bag import read_topics

        topic = str(state.get("topic"))
        data = read_topics(file, [topic], required={topic})[topic]
        if "pose" not in data:
            raise ConfigError(f"--state '{path}': '{file}' topic '{topic}' has no poses")
        return (data["t_ns"] - data["t_ns"][0]) * 1e-9, data["pose"]
    from ilckit.io.csv_log import read_table

    header, table = read_table(file)
    if header != ["t", *columns]:
        raise ConfigError(f"--state '{path}': '{file}' has columns {header}, expected t,{','.join(columns)}")
    return table[:, 0], table[:, 1:]


def _desired(args: argparse.Namespace, cartesian: bool):  # type: ignore[no-untyped-def]
    """The --reference file (the task's desired reference and time base), or None."""
    if not args.reference:
        return None
    from ilckit.io.csv_log import read_table
    from ilckit.io.trial_log import check_time, unit_quaternions
    from ilckit.references import CartesianReference, load_reference_csv

    reference = load_reference_csv(args.reference)
    if isinstance(reference, CartesianReference):  # checked like a log: unit quaternions, metres, uniform time
        header, data = read_table(Path(args.reference))
        raw = data[:, [header.index(c) for c in POSE_COLUMNS]]
        poses = unit_quaternions(f"--reference '{args.reference}'", raw, "reference", [])
        t, _ = check_time(f"--reference '{args.reference}'", data[:, header.index("t")])
        reference = CartesianReference.from_poses(t, poses)
    if cartesian != isinstance(reference, CartesianReference):
        kind = "Cartesian (t,x,y,z,qx,qy,qz,qw)" if cartesian else "joint (t,q1..qn)"
        raise ConfigError(f"--reference '{args.reference}': --method {args.method} needs a {kind} reference")
    return reference


def _read_cartesian(args: argparse.Namespace, path: str, desired):  # type: ignore[no-untyped-def]
    from ilckit.errors import TrajectoryError
    from ilckit.io.bag import BagTopics, is_bag, read_cartesian_bag
    from ilckit.io.csv_log import read_cartesian_log

    if is_bag(path):
        topics = BagTopics(args.pose_topic, args.cmd_topic, args.desired_topic, args.twist_topic)
        return read_cartesian_bag(path, topics, desired=desired, resample=args.resample)
    if Path(path).is_dir():
        raise TrajectoryError(
            f"log '{path}' is a directory without metadata.yaml; give a CSV log, a rosbag2 directory or an .mcap file"
        )
    return read_cartesian_log(path, desired=desired, resample=args.resample)


def _limits(config: dict[str, object]) -> dict[str, np.ndarray]:
    section = config.get("safety", {})
    limits = {k: _vector(section, k, 6 if k == "max_step" else 3, "[safety]") for k in SAFETY_DEFAULTS}  # type: ignore[arg-type]
    limits = {k: (np.asarray(SAFETY_DEFAULTS[k], dtype=float) if v is None else v) for k, v in limits.items()}
    if np.any(limits["max_step"] <= 0):
        raise ConfigError(f"[safety].max_step = {limits['max_step'].tolist()}: every bound must be > 0 [m, rad]")
    if np.any(limits["workspace_min"] >= limits["workspace_max"]):
        raise ConfigError("[safety]: workspace_min must be below workspace_max on every axis [m]")
    return limits


def _safety(config: dict[str, object], correction, trial, clip: bool, warnings: list[str]):  # type: ignore[no-untyped-def]
    """Check the step per iteration and the workspace box; refuse (ConfigError) or clip with a warning.

    Clipping clips the step, then the positions to the box; the final reference is checked
    against both bounds again (a commanded reference outside the box cannot satisfy both).
    """
    from ilckit.geometry import pose_error_series, quat_to_matrix, so3_exp
    from ilckit.references import CartesianReference

    limits = _limits(config)
    bound, low, high = limits["max_step"], limits["workspace_min"], limits["workspace_max"]
    reference, step, t, cmd = correction.reference, correction.step, trial.t, trial["cmd_pose"]
    if not (np.all(np.isfinite(step)) and np.all(np.isfinite(reference.position))):
        raise ConfigError(f"log '{args_log(trial)}': the update is not finite; check the log's values (twist, poses)")
    over = np.abs(step) > bound
    if np.any(over):
        k, j = np.argwhere(over)[0]
        message = f"step on {DOF[j]} of {step[k, j]:.4g} at t = {t[k]:.3f} s exceeds [safety].max_step {bound[j]:.4g}"
        if not clip:
            raise ConfigError(message + "; pass --clip to clip it, or raise the bound")
        warnings.append("clipped: " + message)
        step = np.clip(step, -bound, bound)
        reference = CartesianReference(t, cmd[:, :3] + step[:, :3], so3_exp(step[:, 3:]) @ quat_to_matrix(cmd[:, 3:]))
    position = reference.position
    outside = (position < low) | (position > high)
    if np.any(outside):
        k, j = np.argwhere(outside)[0]
        box = f"[{low[j]}, {high[j]}]"
        message = f"reference {DOF[j]} = {position[k, j]:.4g} m at t = {t[k]:.3f} s leaves the [safety] workspace {box}"
        if not clip:
            raise ConfigError(message + "; pass --clip to clip it, or widen the workspace")
        warnings.append("clipped: " + message)
        reference = CartesianReference(t, np.clip(position, low, high), reference.rotation)
        step = pose_error_series(reference.poses, cmd)
        over = np.abs(step) > bound * (1 + 1e-9)
        if np.any(over):
            k, j = np.argwhere(over)[0]
            raise ConfigError(
                f"clipping to the workspace makes the step on {DOF[j]} {step[k, j]:.4g} at t = {t[k]:.3f} s, beyond "
                f"[safety].max_step {bound[j]:.4g}: the commanded reference itself leaves the workspace; fix the log "
                "or the box"
            )
    return reference, step


def args_log(trial) -> str:  # type: ignore[no-untyped-def]
    """The trial's source, for messages."""
    return str(trial.metadata.get("source", "?"))


def _robot_model(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    from ilckit.model import NominalModel
    from ilckit.robots import BUILTIN, get_robot

    if args.ee_frame and args.robot in BUILTIN:
        raise ConfigError(f"--ee-frame applies to a URDF --robot; the built-in {args.robot} has its own TCP")
    return NominalModel(get_robot(args.robot, ee_frame=args.ee_frame))


def _logged_joints(args: argparse.Namespace, model, trial, warnings: list[str]):  # type: ignore[no-untyped-def]
    """The log's joints for the model (a model with locked joints takes the first nq), or None."""
    q = trial["q"]
    if q.shape[1] == 0:
        return None
    locked = len(model.robot.locked)
    if not model.nq <= q.shape[1] <= model.nq + locked:
        raise ConfigError(
            f"--robot {args.robot} has {model.nq} joints ({locked} more locked), the log {q.shape[1]}; give the log's "
            "robot"
        )
    q, qd = q[:, : model.nq], trial["qd"][:, : model.nq]
    # the logged pose must be the model's forward kinematics of the logged joints
    from ilckit.geometry import quat_to_matrix, so3_log

    worst, turn = 0.0, 0.0
    for k in np.linspace(0, len(q) - 1, 5).astype(int):
        position, rotation = model.pose(q[k])
        worst = max(worst, float(np.linalg.norm(position - trial["pose"][k, :3])))
        turn = max(turn, float(np.linalg.norm(so3_log(rotation @ quat_to_matrix(trial["pose"][k, 3:]).T))))
    if worst > 0.01:
        raise ConfigError(
            f"--robot {args.robot}: its forward kinematics of the logged joints is {worst * 1000:.0f} mm from the "
            "logged pose; give the log's robot (and --ee-frame), with the pose in its base frame"
        )
    note = None
    if q.shape[1] < trial["q"].shape[1] or turn > 0.02:
        note = (
            f"--robot {args.robot}: the log's joints beyond {model.nq} are locked in the model (ignored); the model's "
            f"orientation differs from the logged one by up to {turn:.3g} rad, so the conditions are approximate"
        )
    if note and note not in warnings:
        warnings.append(note)
    return q, qd


def _twist_from_joints(args: argparse.Namespace, model, trial, warnings: list[str]) -> None:  # type: ignore[no-untyped-def]
    """Without logged twist: J(q) dq of the logged joints (as the robot's controller computes it)."""
    from ilckit.model import cartesian_signals  # Pinocchio only: no simulator on a log

    joints = _logged_joints(args, model, trial, warnings)
    if trial.metadata.get("has_twist"):
        return
    if joints is None or not np.any(joints[1]):
        raise ConfigError("--twist-from-joints: the log has no joint velocities dq1..dqn (or a Franka state's dq)")
    q, qd = joints
    trial.arrays["twist"] = cartesian_signals(model, q, qd, np.zeros_like(q))["twist"]
    warnings[:] = [w for w in warnings if not w.startswith("no twist columns")]
    warnings.append("no twist in the log: velocities J(q) dq from the logged joints and --robot")


def _conditions(args: argparse.Namespace, model, trial, law, warnings: list[str]) -> dict[str, object]:  # type: ignore[no-untyped-def]
    """Theorem III.1's conditions (18)-(20) along the logged trajectory, for --robot."""
    from ilckit.analysis.irlc import cartesian_dynamics_along, check_conditions
    from ilckit.cli.check import joint_trajectory
    from ilckit.references import CartesianReference

    every = max(1, len(trial.t) // 400)
    joints = _logged_joints(args, model, trial, warnings)
    if joints is None:
        source = "inverse kinematics of the measured pose"
        warnings.append("the log has no joint columns q1..qn: the conditions use inverse kinematics of the pose")
        measured = CartesianReference.from_poses(trial.t, trial["pose"])
        q, qd = joint_trajectory(model, measured, every)
    else:
        source = "logged joints"
        q, qd = joints[0][::every], joints[1][::every]
        if not np.any(qd):
            qd = np.gradient(q, trial.t[::every], axis=0)
    m_xi, c_xi = cartesian_dynamics_along(model, q, qd)
    report = check_conditions(m_xi, c_xi, law.damping, law.stiffness, law.beta, law.r_gain)
    if not report.satisfied:
        warnings.append(
            f"IRLC conditions (18)-(20) fail along the logged trajectory (beta_max {report.as_dict()['beta_max']:.3g} "
            f"for beta {law.beta}): convergence is not guaranteed"
        )
    return {**report.as_dict(), "samples": len(q), "from": source, "robot": args.robot}


def _write(args, out: Path, trial, columns, sidecar, *, poses=None, desired=None):  # type: ignore[no-untyped-def]
    """Write NEXT (CSV or MCAP) and its sidecar; a refused update has written nothing."""
    from ilckit.io.outputs import commit_files, sha256, sidecar_path, strict_json, write_reference

    if out.suffix == ".csv":
        write_reference(out, trial.t, columns, sidecar, force=args.force)
        return
    from ilckit.io.bag import write_reference_mcap

    def bag(path: Path) -> None:
        write_reference_mcap(
            path, trial.t, poses, stamp0_ns=int(trial.metadata.get("stamp0_ns", 0)), topic=args.cmd_topic,
            frame_id=args.frame_id, desired=desired, desired_topic=args.desired_topic,
        )  # fmt: skip
        sidecar["state"]["sha256"] = sha256(path)

    commit_files([(out, bag), (sidecar_path(out), lambda p: p.write_text(strict_json(sidecar, indent=1) + "\n"))])


def _previous_v(args: argparse.Namespace, read, index, v: float, n: int, warnings: list[str]):  # type: ignore[no-untyped-def]
    if not args.previous_log:
        return None
    previous = read(args.previous_log).trial
    if len(previous.t) != n:
        raise ConfigError(
            f"--previous-log has {len(previous.t)} samples, --log {n}; give logs of the same task (or --resample both "
            "onto one --reference)"
        )
    dv = v - index(previous)
    if dv > 0:
        warnings.append(f"V grew against the previous log (Delta V = {dv:.4g}): the learning may be diverging")
    return dv


def _print(args: argparse.Namespace, out: Path, summary: dict[str, object], dof: tuple[str, ...]) -> None:
    from ilckit.io.outputs import sidecar_path, strict_json

    if args.json:
        print(strict_json(summary))
        return
    print(f"wrote {out} and {sidecar_path(out)}")
    dv = summary["dV"]
    print(f"V = {summary['V']:.6g}" + ("" if dv is None else f", Delta V = {dv:.4g}"))
    for key, label in (("rms_error", "RMS error"), ("final_error", "final error"), ("max_step", "largest step")):
        values = summary[key]
        print(f"{label:13s} " + ", ".join(f"{d} {s:.3g}" for d, s in zip(dof, values, strict=True)))  # type: ignore[arg-type]
    conditions = summary.get("conditions")
    if isinstance(conditions, dict):
        verdict = "hold" if conditions["satisfied"] else "FAIL"
        print(f"IRLC conditions (18)-(20) along the log: {verdict} (beta_max {conditions['beta_max']:.4g})")
    for warning in summary["warnings"]:  # type: ignore[attr-defined]
        print(f"warning: {warning}")


def cmd_update(args: argparse.Namespace) -> int:
    """Compute the next correction from one real trial's log."""
    if args.method in ("ctrl-ilc", "cmd-ilc"):
        return update_joint(args)
    return update_cartesian(args)


def update_cartesian(args: argparse.Namespace) -> int:
    """IRLC (eq. 16) or the Q/L ILC (eq. 37) from a Cartesian log: the next impedance reference."""
    from ilckit.analysis.irlc import performance_index
    from ilckit.geometry import pose_error_series
    from ilckit.io.outputs import continuous_quaternions, sha256

    out = _check_out(args, cartesian=True)
    config = _load_config(args.config, args.method)
    state, state_path = _load_state(args)
    desired = _desired(args, cartesian=True)
    warnings: list[str] = []
    if args.filter is not None and not (np.isfinite(args.filter) and args.filter > 0):
        raise ConfigError(f"--filter {args.filter}: the low-pass cut-off must be a number > 0 [Hz], e.g. 20")
    irlc = _irlc_law(config, args.filter if args.method == "irlc" else None)
    law = irlc if args.method == "irlc" else _ilc_law(config, state, warnings, args.filter)
    log = _read_cartesian(args, args.log, desired)
    trial = log.trial
    warnings[:0] = log.warnings
    duration = trial.t[-1] - trial.t[0]
    if args.filter is not None and not 1.0 / duration <= args.filter < 0.5 / trial.dt:
        raise ConfigError(
            f"--filter {args.filter} Hz: give a cut-off between 1/duration = {1 / duration:.3g} Hz and the Nyquist "
            f"frequency {0.5 / trial.dt:.4g} Hz of this log"
        )
    if args.method == "ilc" and len(trial.t) < MIN_ILC_SAMPLES:
        raise ConfigError(
            f"--method ilc: the log has {len(trial.t)} samples; identifying its model needs a whole trial "
            f"(at least {MIN_ILC_SAMPLES})"
        )
    if state is not None and trial.metadata.get("desired_is_commanded"):
        raise ConfigError(
            f"log '{args.log}' has no desired-pose topic '{args.desired_topic}', and with --state this is not "
            "iteration 0: record the desired pose (the MCAP ilckit writes carries it) or give --reference"
        )
    if args.twist_from_joints and not args.robot:
        raise ConfigError("--twist-from-joints needs --robot (the kinematics for J(q) dq)")
    model = _robot_model(args) if args.robot else None
    if args.twist_from_joints:
        _twist_from_joints(args, model, trial, warnings)
    if not trial.metadata.get("has_cmd") and state is not None and state_path is not None:
        t_state, poses = _state_reference(state, state_path, POSE_COLUMNS, warnings)
        if len(t_state) != len(trial.t):
            raise ConfigError(
                f"--state reference has {len(t_state)} samples, the log {len(trial.t)}; log the commanded reference"
            )
        trial.arrays["cmd_pose"] = continuous_quaternions(poses)
        warnings.append("the log has no commanded reference: taken from the previous update's output")
    correction = law.update(trial)
    if correction.info.get("paper_model_for"):
        dofs = ", ".join(correction.info["paper_model_for"])  # type: ignore[arg-type]
        warnings.append(f"Q/L ILC: the paper's G_c stands in for the flagged or unexcited fits of {dofs}")
    reference, step = _safety(config, correction, trial, args.clip, warnings)

    def index(tr) -> float:  # type: ignore[no-untyped-def]
        return performance_index(tr, irlc.damping, irlc.beta, irlc.r_gain, error_rate=irlc.error_rate)

    v = index(trial)
    dv = _previous_v(args, lambda p: _read_cartesian(args, p, desired), index, v, len(trial.t), warnings)
    error = pose_error_series(trial["ref_pose"], trial["pose"])
    summary: dict[str, object] = {
        "V": v,
        "dV": dv,
        "rms_error": np.sqrt(np.mean(error**2, axis=0)).tolist(),
        "final_error": np.abs(error[-1]).tolist(),
        "max_step": np.abs(step).max(axis=0).tolist(),
        "warnings": warnings,
    }
    if args.method == "ilc":
        summary["criterion_margin"] = correction.info["criterion_margin"]
    if args.robot:
        summary["conditions"] = _conditions(args, model, trial, irlc, warnings)
    poses = continuous_quaternions(reference.poses)
    columns = {name: poses[:, i] for i, name in enumerate(POSE_COLUMNS)}
    settings = law.settings()
    sidecar = {
        "law": settings,
        "input": str(args.log),
        "input_sha256": sha256(args.log),
        "summary": summary,
        "state": {
            "method": args.method,
            "file": out.name,
            "topic": args.cmd_topic if out.suffix == ".mcap" else None,
            "identified": settings.get("identified"),
        },
    }
    _write(args, out, trial, columns, sidecar, poses=poses, desired=trial["ref_pose"])
    _print(args, out, summary, DOF)
    return 0


def update_joint(args: argparse.Namespace) -> int:
    """Control- or command-based ILC (DOB paper) from a joint log: the next u_ILC or r."""
    from ilckit.io.csv_log import read_joint_log
    from ilckit.io.outputs import sha256
    from ilckit.learning import JointILC
    from ilckit.learning.joint_ilc import PAPER_Q_CUTOFFS

    for flag, value in (
        ("--filter", args.filter),
        ("--robot", args.robot),
        ("--twist-from-joints", args.twist_from_joints),
    ):
        if value:
            raise ConfigError(f"{flag} applies to the Cartesian laws (irlc, ilc), not --method {args.method}")
    out = _check_out(args, cartesian=False)
    config = _load_config(args.config, args.method)
    state, state_path = _load_state(args)
    desired = _desired(args, cartesian=False)
    log = read_joint_log(args.log, desired=None if desired is None else desired.t, resample=args.resample)
    trial, warnings = log.trial, list(log.warnings)
    if desired is not None:
        if desired.q.shape[1] != trial["q"].shape[1]:
            raise ConfigError(f"--reference has {desired.q.shape[1]} joints, the log {trial['q'].shape[1]}")
        trial.arrays["q_des"] = desired.q
    n = trial["q"].shape[1]
    kind = "control" if args.method == "ctrl-ilc" else "command"
    previous_name = "u_ilc" if kind == "control" else "r"
    prefix = "u" if kind == "control" else "r"
    columns_names = tuple(f"{prefix}{j + 1}" for j in range(n))
    if not trial.metadata.get(f"has_{prefix}") and state is not None and state_path is not None:
        t_state, values = _state_reference(state, state_path, columns_names, warnings)
        if len(t_state) != len(trial.t):
            raise ConfigError(
                f"--state file has {len(t_state)} samples, the log {len(trial.t)}; log {prefix}1..{prefix}{n}"
            )
        trial.arrays[previous_name] = values
        warnings.append(
            f"the log has no {prefix}1..{prefix}{n}: the trial's correction is the previous update's output"
        )
    controller, ilc, safety = (config.get(k, {}) for k in ("controller", "ilc", "safety"))
    kp, kd = _vector(controller, "kp", n, "[controller]"), _vector(controller, "kd", n, "[controller]")  # type: ignore[arg-type]
    if kp is None or kd is None:
        raise ConfigError(f"--config [controller] needs kp and kd ({n} values, the robot's PD gains)")
    unknown = sorted(set(ilc) - {"q_cutoff", "lead"})  # type: ignore[arg-type]
    if unknown:
        raise ConfigError(f"--config [ilc]: unknown key(s) {unknown}; allowed: ['lead', 'q_cutoff']")
    no_filter = ilc.get("q_cutoff") == "none"  # type: ignore[union-attr]
    cutoff = None if no_filter else _vector(ilc, "q_cutoff", n, "[ilc]")  # type: ignore[arg-type]
    if cutoff is None and not no_filter:
        if n != len(PAPER_Q_CUTOFFS):
            raise ConfigError(f'--config [ilc] needs q_cutoff ({n} values [Hz], or "none" for no robust filter)')
        cutoff = np.asarray(PAPER_Q_CUTOFFS, dtype=float)
    lead = ilc.get("lead", 1)  # type: ignore[union-attr]
    if lead not in (0, 1) or isinstance(lead, bool):
        raise ConfigError(f"[ilc].lead = {lead!r}: give 0 or 1 samples")
    law = JointILC(kp, kd, trial.dt, kind=kind, q_cutoff_hz=cutoff, lead=int(lead))
    correction = law.update(trial)
    learned = correction.reference.feedforward if kind == "control" else correction.reference.offset
    bound = _vector(safety, "max_step", n, "[safety]")  # type: ignore[arg-type]
    bound = np.full(n, JOINT_STEP_DEFAULTS[args.method]) if bound is None else bound
    over = np.abs(correction.step) > bound
    if np.any(over):
        k, j = np.argwhere(over)[0]
        size, when = correction.step[k, j], trial.t[k]
        message = f"step on joint {j + 1} of {size:.4g} at t = {when:.3f} s exceeds [safety].max_step {bound[j]:.4g}"
        if not args.clip:
            raise ConfigError(message + "; pass --clip to clip it, or raise the bound")
        warnings.append("clipped: " + message)
        learned = trial[previous_name] + np.clip(correction.step, -bound, bound)

    def index(tr) -> float:  # type: ignore[no-untyped-def]
        return float(np.trapezoid(np.sum((tr["q_des"] - tr["q"]) ** 2, axis=1), tr.t))

    v = index(trial)
    read = lambda p: read_joint_log(p, desired=None if desired is None else desired.t, resample=args.resample)  # noqa: E731
    dv = _previous_v(args, read, index, v, len(trial.t), warnings)
    error = trial["q_des"] - trial["q"]
    summary = {
        "V": v,
        "dV": dv,
        "rms_error": np.sqrt(np.mean(error**2, axis=0)).tolist(),
        "final_error": np.abs(error[-1]).tolist(),
        "max_step": np.abs(learned - trial[previous_name]).max(axis=0).tolist(),
        "convergence": correction.info.get("convergence_zoh"),
        "warnings": warnings,
    }
    columns = {name: learned[:, j] for j, name in enumerate(columns_names)}
    sidecar = {
        "law": law.settings(),
        "input": str(args.log),
        "input_sha256": sha256(args.log),
        "summary": summary,
        "state": {"method": args.method, "file": out.name},
    }
    _write(args, out, trial, columns, sidecar)
    _print(args, out, summary, tuple(f"joint {j + 1}" for j in range(n)))
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``update`` and ``init-config``."""
    from ilckit.io.bag import BagTopics

    p = sub.add_parser("update", help="compute the next reference from a real trial's log")
    p.add_argument("--method", required=True, choices=("irlc", "ilc", "ctrl-ilc", "cmd-ilc"))
    p.add_argument("--log", required=True, help="the trial's log: CSV, rosbag2 directory or .mcap file")
    p.add_argument("--config", required=True, help="gains (TOML; see ilckit init-config)")
    p.add_argument("--out", required=True, help="the next reference: .csv, or .mcap for a Cartesian law (+ .json)")
    p.add_argument("--previous-log", help="the trial before, for Delta V and the divergence warning")
    p.add_argument(
        "--state", help="the previous update's .json sidecar: the law's state to continue (Q/L model, last correction)"
    )
    p.add_argument("--robot", help="panda, ra605 or a URDF: IRLC conditions (18)-(20) along the logged trajectory")
    p.add_argument("--ee-frame", help="end-effector link of a --robot URDF")
    p.add_argument("--reference", help="the task's desired reference CSV (t,x..qw or t,q1..qn): its time base")
    p.add_argument(
        "--resample", action="store_true", help="resample a log on another time base (linear, slerp for rotations)"
    )
    p.add_argument("--filter", type=float, help="irlc: zero-phase low-pass on the correction [Hz] (off by default)")
    p.add_argument("--clip", action="store_true", help="clip a correction that breaks [safety] instead of refusing it")
    p.add_argument("--force", action="store_true", help="replace an existing --out")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    topics = BagTopics()
    p.add_argument("--pose-topic", default=topics.pose, help=f"bag: measured pose (default {topics.pose})")
    p.add_argument(
        "--cmd-topic", default=topics.cmd, help=f"bag: commanded reference, also --out's (default {topics.cmd})"
    )
    p.add_argument("--desired-topic", default=topics.desired, help=f"bag: desired pose (default {topics.desired})")
    p.add_argument(
        "--twist-topic", default=topics.twist, help=f"bag: measured twist, optional (default {topics.twist})"
    )
    p.add_argument(
        "--twist-from-joints",
        action="store_true",
        help="no twist in the log: J(q) dq of the logged joints (needs --robot), not central differences of the pose",
    )
    p.add_argument("--frame-id", default="panda_link0", help="frame_id of a .mcap output's poses (default panda_link0)")
    p.set_defaults(func=cmd_update)
    c = sub.add_parser("init-config", help="print a commented gains template with the paper's values")
    c.add_argument("--method", required=True, choices=tuple(_TEMPLATES))
    c.set_defaults(func=cmd_init_config)
