"""``ilckit update`` and ``ilckit init-config``: learning between real trials.

Reads one trial's log, computes the next reference with the named law, checks it against the
``[safety]`` bounds, and writes it (CSV + JSON sidecar) for the robot's controller to stream.
"""

from __future__ import annotations

import argparse
import json
import sys
import tomllib
from pathlib import Path

import numpy as np

from ilckit.errors import ConfigError

IRLC_TEMPLATE = """# ilckit gains for `ilckit update --method irlc` (values: the IRLC paper, Panda peg-in-hole)
# Vector values are per DOF in base-frame order x, y, z, rx, ry, rz; one number applies to all.

[impedance]                                  # the robot's Cartesian impedance (eq. 8)
stiffness = [150, 150, 150, 15, 15, 15]      # K [N/m, N m/rad]
damping = [50, 50, 50, 10, 10, 10]           # D [N s/m, N m s/rad]

[irlc]                                       # the update law (eq. 16)
beta = 0.5                                   # learning gain
R = [2.5, 2.5, 2.5, 0.92, 0.92, 0.92]        # [1/s]; or give upsilon = [...] (R = D^-1 (K - Upsilon))
error_rate = "paper"                         # "paper": e_dot = -xi_dot; "full": xi_dot_R - xi_dot
# contact_threshold = 3.0                    # [N] freeze/leak the update where the measured force exceeds it
# contact_mode = "leak"

[safety]                                     # refuse (or --clip) corrections beyond these
max_step = [0.03, 0.03, 0.03, 0.1, 0.1, 0.1]      # per iteration [m, rad]
workspace_min = [-1.0, -1.0, 0.0]            # [m], base frame
workspace_max = [1.0, 1.0, 1.3]
"""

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

TEMPLATES = {
    "irlc": IRLC_TEMPLATE,
    "ctrl-ilc": JOINT_TEMPLATE.format(method="ctrl-ilc", max_step=50.0, unit="rad/s^2"),
    "cmd-ilc": JOINT_TEMPLATE.format(method="cmd-ilc", max_step=0.01, unit="rad"),
}
SAFETY_DEFAULTS = {
    "max_step": [0.01, 0.01, 0.01, 0.05, 0.05, 0.05],
    "workspace_min": [-1.0, -1.0, 0.0],
    "workspace_max": [1.0, 1.0, 1.3],
}
DOF = ("x", "y", "z", "rx", "ry", "rz")


def cmd_init_config(args: argparse.Namespace) -> int:
    """Print a commented gains template with the paper's values."""
    if args.method not in TEMPLATES:
        raise ConfigError(
            f"init-config --method {args.method}: templates exist for {', '.join(TEMPLATES)} in this version"
        )
    sys.stdout.write(TEMPLATES[args.method])
    return 0


def _load_config(path: str) -> dict[str, object]:
    file = Path(path)
    if not file.is_file():
        raise ConfigError(
            f"--config '{path}' does not exist; write one with: ilckit init-config --method irlc > gains.toml"
        )
    try:
        return tomllib.loads(file.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"--config '{path}': not valid TOML ({exc})") from exc


def _vector(section: dict[str, object], key: str, n: int, where: str) -> np.ndarray | None:
    if key not in section:
        return None
    value = np.atleast_1d(np.asarray(section[key], dtype=float))
    if value.size == 1:
        value = np.full(n, float(value[0]))
    if value.shape != (n,) or not np.all(np.isfinite(value)):
        raise ConfigError(f"{where}.{key}: give 1 or {n} finite numbers, got {section[key]!r}")
    return value


def _irlc_law(config: dict[str, object], lowpass: float | None):  # type: ignore[no-untyped-def]
    from ilckit.learning import IRLC

    impedance = config.get("impedance", {})
    irlc = config.get("irlc", {})
    if not isinstance(impedance, dict) or not isinstance(irlc, dict):
        raise ConfigError("--config: [impedance] and [irlc] must be tables")
    stiffness = _vector(impedance, "stiffness", 6, "[impedance]")
    damping = _vector(impedance, "damping", 6, "[impedance]")
    if stiffness is None or damping is None:
        raise ConfigError("--config [impedance] needs stiffness and damping (the robot's K and D)")
    allowed = {"beta", "R", "upsilon", "error_rate", "contact_threshold", "contact_mode", "leak", "max_offset"}
    unknown = sorted(set(irlc) - allowed)
    if unknown:
        raise ConfigError(f"--config [irlc]: unknown key(s) {unknown}; allowed: {sorted(allowed)}")
    return IRLC(
        stiffness,
        damping,
        beta=float(irlc.get("beta", 0.5)),  # type: ignore[arg-type]
        r_gain=_vector(irlc, "R", 6, "[irlc]"),
        upsilon=_vector(irlc, "upsilon", 6, "[irlc]"),
        error_rate=str(irlc.get("error_rate", "paper")),
        contact_threshold=irlc.get("contact_threshold"),  # type: ignore[arg-type]
        contact_mode=str(irlc.get("contact_mode", "freeze")),
        leak=float(irlc.get("leak", 0.5)),  # type: ignore[arg-type]
        max_offset=_vector(irlc, "max_offset", 6, "[irlc]"),
        lowpass_hz=lowpass,
    )


def _safety(config: dict[str, object], correction, trial, clip: bool, warnings: list[str]):  # type: ignore[no-untyped-def]
    """Check the step and the workspace box; refuse (ConfigError) or clip with a warning."""
    from ilckit.references import CartesianReference

    section = config.get("safety", {})
    if not isinstance(section, dict):
        raise ConfigError("--config: [safety] must be a table")
    limits = {k: _vector(section, k, 6 if k == "max_step" else 3, "[safety]") for k in SAFETY_DEFAULTS}
    limits = {k: (np.asarray(SAFETY_DEFAULTS[k]) if v is None else v) for k, v in limits.items()}
    reference = correction.reference
    step = correction.step
    t = trial.t
    over = np.abs(step) > limits["max_step"]
    if np.any(over):
        k, j = np.argwhere(over)[0]
        bound = limits["max_step"][j]
        message = f"step on {DOF[j]} of {step[k, j]:.4g} at t = {t[k]:.3f} s exceeds [safety].max_step {bound:.4g}"
        if not clip:
            raise ConfigError(message + "; pass --clip to clip it, or raise the bound")
        warnings.append("clipped: " + message)
        from ilckit.geometry import quat_to_matrix, so3_exp

        clipped = np.clip(step, -limits["max_step"], limits["max_step"])
        cmd = trial["cmd_pose"]
        reference = CartesianReference(
            t, cmd[:, :3] + clipped[:, :3], so3_exp(clipped[:, 3:]) @ quat_to_matrix(cmd[:, 3:])
        )
        step = clipped
    position = reference.position
    low, high = limits["workspace_min"], limits["workspace_max"]
    outside = (position < low) | (position > high)
    if np.any(outside):
        k, j = np.argwhere(outside)[0]
        box = f"[{low[j]}, {high[j]}]"
        message = f"reference {DOF[j]} = {position[k, j]:.4g} m at t = {t[k]:.3f} s leaves the [safety] workspace {box}"
        if not clip:
            raise ConfigError(message + "; pass --clip to clip it, or widen the workspace")
        warnings.append("clipped: " + message)
        reference = CartesianReference(t, np.clip(position, low, high), reference.rotation)
    return reference, step


def cmd_update(args: argparse.Namespace) -> int:
    """Compute the next reference from one real trial's log."""
    from ilckit.analysis.irlc import performance_index, pose_error_series
    from ilckit.io.csv_log import read_cartesian_log
    from ilckit.io.outputs import continuous_quaternions, sha256, sidecar_path, write_reference

    if args.method in ("ctrl-ilc", "cmd-ilc"):
        return update_joint(args)
    if args.method != "irlc":
        raise ConfigError(f"update --method {args.method}: this version updates irlc, ctrl-ilc and cmd-ilc")
    out = Path(args.out)
    if not args.force and (out.exists() or sidecar_path(out).exists()):
        raise ConfigError(f"--out '{out}' exists; pass --force to replace it, or choose another name")
    config = _load_config(args.config)
    law = _irlc_law(config, args.filter)
    log = read_cartesian_log(args.log)
    trial, warnings = log.trial, list(log.warnings)
    correction = law.update(trial)
    reference, step = _safety(config, correction, trial, args.clip, warnings)
    v = performance_index(trial, law.damping, law.beta, law.r_gain, error_rate=law.error_rate)
    dv = None
    if args.previous_log:
        previous = read_cartesian_log(args.previous_log).trial
        if len(previous.t) != len(trial.t):
            raise ConfigError(
                f"--previous-log has {len(previous.t)} samples, --log {len(trial.t)}; give logs of the same task"
            )
        dv = v - performance_index(previous, law.damping, law.beta, law.r_gain, error_rate=law.error_rate)
        if dv > 0:
            warnings.append(f"V grew against the previous log (Delta V = {dv:.4g}): the learning may be diverging")
    error = pose_error_series(trial["ref_pose"], trial["pose"])
    summary = {
        "V": v,
        "dV": dv,
        "rms_error": np.sqrt(np.mean(error**2, axis=0)).tolist(),
        "final_error": np.abs(error[-1]).tolist(),
        "max_step": np.abs(step).max(axis=0).tolist(),
        "warnings": warnings,
    }
    poses = continuous_quaternions(reference.poses)
    columns = {name: poses[:, i] for i, name in enumerate(("x", "y", "z", "qx", "qy", "qz", "qw"))}
    sidecar = {"law": law.settings(), "input": str(args.log), "input_sha256": sha256(args.log), "summary": summary}
    write_reference(out, trial.t, columns, sidecar, force=args.force)
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"wrote {out} and {sidecar_path(out)}")
        print(f"V = {v:.6g}" + ("" if dv is None else f", Delta V = {dv:.4g}"))
        print(
            "largest step per DOF [m, rad]: "
            + ", ".join(f"{d} {s:.3g}" for d, s in zip(DOF, summary["max_step"], strict=True))
        )
        for warning in warnings:
            print(f"warning: {warning}")
    return 0


def update_joint(args: argparse.Namespace) -> int:
    """Control- or command-based ILC (DOB paper) from a joint log: the next u_ILC or r."""
    from ilckit.io.csv_log import read_joint_log
    from ilckit.io.outputs import sha256, sidecar_path, write_reference
    from ilckit.learning import JointILC

    out = Path(args.out)
    if not args.force and (out.exists() or sidecar_path(out).exists()):
        raise ConfigError(f"--out '{out}' exists; pass --force to replace it, or choose another name")
    config = _load_config(args.config)
    trial = read_joint_log(args.log).trial
    n = trial["q"].shape[1]
    controller, ilc, safety = (config.get(k, {}) for k in ("controller", "ilc", "safety"))
    if not all(isinstance(x, dict) for x in (controller, ilc, safety)):
        raise ConfigError("--config: [controller], [ilc] and [safety] must be tables")
    kp, kd = _vector(controller, "kp", n, "[controller]"), _vector(controller, "kd", n, "[controller]")  # type: ignore[arg-type]
    if kp is None or kd is None:
        raise ConfigError(f"--config [controller] needs kp and kd ({n} values, the robot's PD gains)")
    kind = "control" if args.method == "ctrl-ilc" else "command"
    cutoff = _vector(ilc, "q_cutoff", n, "[ilc]")  # type: ignore[arg-type]
    law = JointILC(kp, kd, trial.dt, kind=kind, q_cutoff_hz=cutoff, lead=int(ilc.get("lead", 1)))  # type: ignore[union-attr]
    correction = law.update(trial)
    learned = correction.reference.feedforward if kind == "control" else correction.reference.offset
    bound = _vector(safety, "max_step", n, "[safety]")  # type: ignore[arg-type]
    bound = np.full(n, 50.0 if kind == "control" else 0.01) if bound is None else bound
    warnings: list[str] = []
    over = np.abs(correction.step) > bound
    if np.any(over):
        k, j = np.argwhere(over)[0]
        size, when = correction.step[k, j], trial.t[k]
        message = f"step on joint {j + 1} of {size:.4g} at t = {when:.3f} s exceeds [safety].max_step {bound[j]:.4g}"
        if not args.clip:
            raise ConfigError(message + "; pass --clip to clip it, or raise the bound")
        warnings.append("clipped: " + message)
        previous = trial["u_ilc"] if kind == "control" else trial["r"]
        learned = previous + np.clip(correction.step, -bound, bound)
    error = trial["q_des"] - trial["q"]
    summary = {
        "V": None,
        "dV": None,
        "rms_error": np.sqrt(np.mean(error**2, axis=0)).tolist(),
        "final_error": np.abs(error[-1]).tolist(),
        "max_step": np.abs(learned - (trial["u_ilc"] if kind == "control" else trial["r"])).max(axis=0).tolist(),
        "convergence": correction.info.get("convergence_zoh"),
        "warnings": warnings,
    }
    prefix = "u" if kind == "control" else "r"
    columns = {f"{prefix}{j + 1}": learned[:, j] for j in range(n)}
    sidecar = {"law": law.settings(), "input": str(args.log), "input_sha256": sha256(args.log), "summary": summary}
    write_reference(out, trial.t, columns, sidecar, force=args.force)
    print(json.dumps(summary) if args.json else f"wrote {out} and {sidecar_path(out)}")
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``update`` and ``init-config``."""
    p = sub.add_parser("update", help="compute the next reference from a real trial's log")
    p.add_argument("--method", required=True, choices=("irlc", "ilc", "ctrl-ilc", "cmd-ilc"))
    p.add_argument("--log", required=True, help="the trial's log (CSV)")
    p.add_argument("--config", required=True, help="gains (TOML; see ilckit init-config)")
    p.add_argument("--out", required=True, help="the next reference (CSV; a .json sidecar is written beside it)")
    p.add_argument("--previous-log", help="the trial before, for Delta V and the divergence warning")
    p.add_argument("--robot", help="panda, ra605 or a URDF (for the convergence conditions; not used yet)")
    p.add_argument("--filter", type=float, help="zero-phase low-pass on the correction [Hz] (off by default)")
    p.add_argument("--clip", action="store_true", help="clip a correction that breaks [safety] instead of refusing it")
    p.add_argument("--force", action="store_true", help="replace an existing --out")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(func=cmd_update)
    c = sub.add_parser("init-config", help="print a commented gains template with the paper's values")
    c.add_argument("--method", required=True, choices=("irlc", "ilc", "ctrl-ilc", "cmd-ilc"))
    c.set_defaults(func=cmd_init_config)
