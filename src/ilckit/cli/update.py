"""``ilckit update`` and ``ilckit init-config``: parsing and printing over :mod:`ilckit.update`.

``update`` reads one trial's log (CSV, rosbag2 directory or MCAP file), computes the next
reference with the named law, checks it against the ``[safety]`` bounds, and writes it (CSV or
MCAP, plus a JSON sidecar) for the robot's controller to stream; the work is
:func:`ilckit.update.run`. ``init-config`` prints :func:`ilckit.update.template`.
"""

from __future__ import annotations

import argparse
import sys

from ilckit.cli.common import add_topic_arguments
from ilckit.controllers import cartesian_names
from ilckit.update import UpdateOptions, UpdateResult, methods, run, template


def cmd_init_config(args: argparse.Namespace) -> int:
    """Print a commented gains template with the paper's values."""
    sys.stdout.write(template(args.method))
    return 0


def cmd_update(args: argparse.Namespace) -> int:
    """Compute the next correction from one real trial's log."""
    result = run(UpdateOptions(**{name: getattr(args, name) for name in UpdateOptions.fields()}))
    _print(result, as_json=args.json)
    return 0


def _print(result: UpdateResult, *, as_json: bool) -> None:
    from ilckit.io.outputs import strict_json

    summary = result.summary
    if as_json:
        print(strict_json(summary))
        return
    print(f"wrote {result.out} and {result.sidecar}")
    dv = summary["dV"]
    print(f"V = {summary['V']:.6g}" + ("" if dv is None else f", Delta V = {dv:.4g}"))
    for key, label in (("rms_error", "RMS error"), ("final_error", "final error"), ("max_step", "largest step")):
        values = summary[key]
        print(f"{label:13s} " + ", ".join(f"{d} {s:.3g}" for d, s in zip(result.labels, values, strict=True)))  # type: ignore[arg-type]
    conditions = summary.get("conditions")
    if isinstance(conditions, dict):
        verdict = "hold" if conditions["satisfied"] else "FAIL"
        print(f"IRLC conditions (18)-(20) along the log: {verdict} (beta_max {conditions['beta_max']:.4g})")
    for warning in summary["warnings"]:  # type: ignore[attr-defined]
        print(f"warning: {warning}")


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``update`` and ``init-config``."""
    from ilckit.io.bag.schema import FRAME_ID

    p = sub.add_parser("update", help="compute the next reference from a real trial's log")
    p.add_argument("--method", required=True, choices=methods())
    p.add_argument("--log", required=True, help="the trial's log: CSV, rosbag2 directory or .mcap file")
    p.add_argument("--config", required=True, help="gains (TOML; see ilckit init-config)")
    p.add_argument(
        "--out", required=True,
        help="the next reference: .csv, or for a Cartesian law .mcap (ROS 2) or .bag (ROS 1, rosbag play) (+ .json)",
    )  # fmt: skip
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
    add_topic_arguments(p, "commanded reference, also --out's")
    p.add_argument(
        "--twist-from-joints",
        action="store_true",
        help="no twist in the log: J(q) dq of the logged joints (needs --robot), not central differences of the pose",
    )
    p.add_argument(
        "--frame-id",
        default=UpdateOptions.frame_id,
        help=f"frame_id of a .mcap or .bag output's poses (default: the input bag's, else {FRAME_ID})",
    )
    p.add_argument(
        "--controller", choices=cartesian_names(), metavar="NAME",
        help="Cartesian laws: the controller the next reference streams into (franka_ros, franka_ros2-jazzy, "
        "franka_ros2-stream, impedance); warns where its published example does not follow a stream",
    )  # fmt: skip
    p.set_defaults(func=cmd_update)
    c = sub.add_parser("init-config", help="print a commented gains template with the paper's values")
    c.add_argument("--method", required=True, choices=methods())
    c.set_defaults(func=cmd_init_config)
