"""``ilckit identify LOG``: the IRLC paper's identification of G_c (eq. 38) from one trial's log.

As the paper did it: from the initial execution of the task, input the commanded pose per DOF
(the log's ``cmd_*``, else its reference), output the measured pose of that DOF, one
second-order model per DOF and one per DOF group, fitted before the trial's first contact
(:func:`ilckit.analysis.identify.identify_trial`). ``--config`` writes the model into a gains
file's ``[ilc.identified]``, which ``ilckit update --method ilc`` then uses: record trial 0,
identify, update.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ilckit.cli.common import add_topic_arguments, bag_topics
from ilckit.errors import ConfigError
from ilckit.geometry import DOFS


def identify_log(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    """(identification, the log's warnings) of ``args.log``, read as ``ilckit update`` reads it."""
    from ilckit.analysis.identify import identify_trial
    from ilckit.io.formats import read_log

    if not Path(args.log).exists():
        raise ConfigError(f"log '{args.log}' does not exist; give a CSV log, a rosbag2 directory, an .mcap or a .npz")
    if not (math.isfinite(args.contact_force) and args.contact_force > 0):
        raise ConfigError(f"--contact-force {args.contact_force}: give a force > 0 [N], e.g. 5")
    log = read_log(args.log, "cartesian", topics=bag_topics(args), resample=args.resample)
    return identify_trial(log.trial, force_threshold=args.contact_force), log.warnings


def summary(args: argparse.Namespace, ident, warnings: list[str]) -> dict[str, object]:  # type: ignore[no-untyped-def]
    """The JSON of ``ilckit identify``: ``fits`` (per DOF) and ``pooled`` (per group), with the window and units."""
    from ilckit.analysis.identify import GROUPS, PAPER_GC

    return {
        "log": str(args.log),
        "model": "G_c(s) = gain wn^2 / (s^2 + 2 delta wn s + wn^2) (IRLC eq. 38); wn [rad/s]",
        "input": ident.source["input"],
        "output": ident.source["output"],
        "window_s": list(ident.window),
        "contact_at_s": ident.contact_at,
        "force_threshold_N": ident.force_threshold,
        "fits": ident.rows(),
        "pooled": ident.pooled_rows(),
        "paper": {group: {"wn": wn, "delta": delta} for group, (wn, delta) in zip(GROUPS, PAPER_GC, strict=True)},
        "notes": list(ident.notes),
        "warnings": list(warnings),
    }


def cmd_identify(args: argparse.Namespace) -> int:
    """Identify G_c per DOF and per group from one log; print it, write it as JSON or into a gains file."""
    from ilckit.io.outputs import commit_files, strict_json

    out = Path(args.out) if args.out else None
    if out is not None:
        if out.is_dir():
            raise ConfigError(f"--out '{out}' is a directory; give a .json file name")
        if out.exists() and not args.force:
            raise ConfigError(f"--out '{out}' exists; pass --force to replace it, or choose another name")
        if args.config and out.resolve() == Path(args.config).resolve():
            raise ConfigError("--out and --config name the same file; give the JSON another name")
    if out is not None and out.resolve() == Path(args.log).resolve():
        raise ConfigError(f"--out '{out}' would overwrite the log; write the JSON elsewhere")
    ident, warnings = identify_log(args)
    result = summary(args, ident, warnings)
    files = []  # written together, whole or not at all: a refused --out leaves --config as it was
    if args.config:
        from ilckit.update.config import identified_text

        config_text, created = identified_text(args.config, ident, str(args.log))
        result["config"] = {"path": str(args.config), "created": created}
        files.append((Path(args.config), lambda p: p.write_bytes(config_text.encode("utf-8"))))
    if out is not None:
        json_text = strict_json(result, indent=1) + "\n"
        files.append((out, lambda p: p.write_text(json_text, encoding="utf-8")))
    if files:
        commit_files(files)
    if args.json:
        print(strict_json(result))
        return 0
    _print(result)
    return 0


def _number(value: object, spec: str) -> str:
    return "-".rjust(int(spec.split(".")[0])) if value is None else format(value, spec)


def _print(result: dict[str, object]) -> None:
    window = result["window_s"]
    contact = result["contact_at_s"]
    print(f"identify {result['log']}: {result['model']}")
    print(f"  input {result['input']}, output {result['output']}")
    print(
        f"  window {window[0]:.3f}-{window[1]:.3f} s "  # type: ignore[index]
        + (
            f"(before the first contact at {contact:.3f} s: |F_ext| > {result['force_threshold_N']:g} N)"
            if contact is not None else "(no contact: the whole trial)"
        )
    )  # fmt: skip
    print(f"  {'DOF':11s} {'wn [rad/s]':>10s} {'delta':>7s} {'gain':>6s} {'fit error':>9s} {'excursion':>11s}  flagged")
    for row in result["fits"]:  # type: ignore[attr-defined]
        unit, scale = ("mm", 1e3) if row["dof"] in DOFS[:3] else ("mrad", 1e3)
        excited = row["excited"]
        print(
            f"  {row['dof']:11s} {_number(row['wn'] if excited else None, '10.3f')} "
            f"{_number(row['delta'] if excited else None, '7.3f')} {_number(row['gain'] if excited else None, '6.3f')} "
            f"{_number(row['fit_error'], '9.3f')} {row['excursion'] * scale:7.1f} {unit:4s}  "
            + (f"yes: {row['problem']}" if row["flagged"] else "no")
        )
    print("  one model per group, as the paper reports them:")
    for group, row in result["pooled"].items():  # type: ignore[attr-defined]
        wn_p, delta_p = result["paper"][group]["wn"], result["paper"][group]["delta"]  # type: ignore[index]
        if not row["excited"]:
            print(f"  {group:11s} not excited in the window (paper: wn {wn_p} rad/s, delta {delta_p})")
            continue
        print(
            f"  {group:11s} {row['wn']:10.3f} {row['delta']:7.3f} {row['gain']:6.3f} {row['fit_error']:9.3f}"
            f" {'':12s}  {('yes: ' + row['problem']) if row['flagged'] else 'no'}"
            f"   (paper: wn {wn_p} rad/s, delta {delta_p})"
        )
    for note in result["notes"]:  # type: ignore[attr-defined]
        print(f"note: {note}")
    for warning in result["warnings"]:  # type: ignore[attr-defined]
        print(f"warning: {warning}")
    config = result.get("config")
    if isinstance(config, dict):
        verb = "created" if config["created"] else "updated"
        print(f"{verb} {config['path']} [ilc.identified]: ilckit update --method ilc --config {config['path']} ...")


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``identify``."""
    from ilckit.analysis.identify import CONTACT_FORCE

    p = sub.add_parser(
        "identify", help="the IRLC paper's G_c (eq. 38) per DOF from a trial's log, before its first contact"
    )
    p.add_argument("log", help="the trial's log: CSV, rosbag2 directory, .mcap file or an ilckit trial (.npz)")
    p.add_argument("--json", action="store_true", help="print one JSON object (fits, pooled)")
    p.add_argument("--config", help="write the model into this gains file's [ilc.identified] (created if absent)")
    p.add_argument("--out", help="write the JSON to this file")
    p.add_argument("--force", action="store_true", help="replace an existing --out")
    p.add_argument(
        "--contact-force", type=float, default=CONTACT_FORCE,
        help=f"the fit ends where the measured force first exceeds this [N] (default {CONTACT_FORCE:g})",
    )  # fmt: skip
    p.add_argument("--resample", action="store_true", help="resample an irregular log onto a uniform time base")
    add_topic_arguments(p)
    p.set_defaults(func=cmd_identify)
