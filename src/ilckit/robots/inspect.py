"""``ilckit robots --inspect``: what ilckit will do with a URDF, before any simulation.

:func:`inspect_urdf` parses the file, finds the chain to the end-effector, and reports
the joints locked and why, the mass properties found, merged into a body or missing, the
meshes loaded and skipped, the home configuration with its Jacobian condition number,
the defaults the commands would choose, and the warnings. A URDF ilckit refuses still
gets the report of what was found, with the refusal.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ilckit.errors import IlckitError, RobotError
from ilckit.robots.base import candidate_frames
from ilckit.robots.urdf import UrdfTree
from ilckit.robots.urdf_parts import MOVING_TYPES


def _number(value: float) -> float | None:
    """A JSON-ready limit: None for an unbounded one."""
    return float(value) if math.isfinite(value) else None


def guess_ee_frame(tree: UrdfTree) -> tuple[str | None, str]:
    """The chain tip with the most moving joints before it, and how it was chosen."""
    tips = candidate_frames(tree)
    if not tips:
        return None, "no chain tip has a moving joint before it"
    depth = {tip: sum(j.type in MOVING_TYPES for j in tree.chain(tip)) for tip in tips}
    best = max(tips, key=lambda tip: (depth[tip], -tips.index(tip)))
    others = [t for t in tips if t != best]
    why = f"no --ee-frame: took '{best}', the tip with the most moving joints ({depth[best]})"
    return best, why + (f"; other tips: {', '.join(others)}" if others else "")


def inspect_urdf(
    path: str | Path,
    *,
    ee_frame: str | None = None,
    lock: dict[str, float] | None = None,
    keep: tuple[str, ...] | list[str] = (),
    package_dirs: dict[str, Path] | None = None,
    inertials: str | Path | None = None,
    tau_max: object = None,
    dt: float = 1e-3,
) -> dict[str, object]:
    """The report of the module docstring, JSON-ready.

    Raises:
        RobotError: The file is missing or is not a URDF tree at all (nothing to report).
    """
    from ilckit.robots import get_robot

    tree = UrdfTree.from_file(path, package_dirs=package_dirs)
    warnings: list[str] = []
    if ee_frame is None:
        ee_frame, why = guess_ee_frame(tree)
        warnings.append(why)
    report: dict[str, object] = {
        "urdf": str(path),
        "robot": tree.name,
        "root": tree.root,
        "ee_frame": ee_frame,
        "ee_frame_candidates": candidate_frames(tree),
        "links": len(tree.links),
        "joints_in_file": {kind: sum(j.type == kind for j in tree.joints) for kind in (*MOVING_TYPES, "fixed")},
        "mimic": {
            j.name: {"joint": j.mimic[0], "multiplier": j.mimic[1], "offset": j.mimic[2]}
            for j in tree.joints
            if j.mimic is not None
        },  # fmt: skip
        "meshes": {
            "loaded": [{"link": m.link, "role": m.role, "path": m.path} for m in tree.meshes if m.path],
            "skipped": [
                {"link": m.link, "role": m.role, "source": m.source, "reason": m.reason}
                for m in tree.meshes
                if not m.path
            ],  # fmt: skip
        },
    }
    chain = tree.chain(ee_frame) if ee_frame in tree.links else []
    report["chain"] = [{"joint": j.name, "type": j.type, "parent": j.parent, "child": j.child} for j in chain]
    bodies = tree.bodies()
    report["inertias"] = {
        "found": [name for name, link in tree.links.items() if link.inertial is not None and link.inertial.mass > 0],
        "missing": [name for name, link in tree.links.items() if link.inertial is None or link.inertial.mass <= 0],
        "merged": {head: links[1:] for head, links in bodies.items() if len(links) > 1},
    }
    try:
        robot = get_robot(
            str(path), ee_frame=ee_frame, lock=lock, keep=keep, package_dirs=package_dirs, inertials=inertials,
            tau_max=tau_max,
        )  # fmt: skip
    except IlckitError as exc:
        report["refused"] = str(exc)
        report["warnings"] = warnings
        return report
    report["inertias"]["merged"] = {  # type: ignore[index]  # after locking: a locked finger joins its hand
        head: links[1:] for head, links in robot.tree.bodies().items() if len(links) > 1
    }
    report["dof"] = robot.dof
    report["joints"] = [
        {"name": j.name, "type": j.type, "lower": _number(lo), "upper": _number(hi), "velocity": _number(v),
         "effort": _number(e)}
        for j, lo, hi, v, e in zip(robot.tree.moving_joints, robot.q_min, robot.q_max, robot.qd_max, robot.tau_max,
                                   strict=True)
    ]  # fmt: skip
    report["locked"] = [
        {"joint": name, "position": value, "reason": robot.lock_reasons.get(name, "given")}
        for name, value in robot.locked.items()
    ]
    report["home"] = dict(robot.home_choice)
    report["defaults"] = _defaults(robot, dt)
    report["warnings"] = warnings + list(robot.assumptions)
    return report


def _defaults(robot, dt: float) -> dict[str, object]:  # type: ignore[no-untyped-def]
    """The gains, references and mismatch ``simulate`` and ``learn`` would use."""
    from ilckit.model import NominalModel
    from ilckit.references import POINT_TO_POINT_DISPLACEMENT
    from ilckit.robots import defaults

    model = NominalModel(robot)
    stiffness, damping, (w_t, w_r) = defaults.impedance_gains(robot, model, dt)
    out: dict[str, object] = {
        "controller": "impedance",
        "impedance": {
            "stiffness": _round(stiffness),
            "damping": _round(damping),
            "bandwidth": {
                "translation": w_t,
                "rotation": w_r,
                "target": [defaults.IMPEDANCE_BANDWIDTH, defaults.ROTATION_BANDWIDTH],
            },  # fmt: skip
        },
        "computed_torque": {
            "bandwidth": defaults.CT_BANDWIDTH,
            "kp": defaults.CT_BANDWIDTH**2,
            "kd": 2 * defaults.CT_BANDWIDTH,
            "dob_cutoff": defaults.dob_cutoffs(robot),
        },
        "sinusoid_scale": _round(defaults.sinusoid_scale(robot)),
    }
    try:
        out["point_to_point"] = _round(defaults.point_to_point_displacement(robot, model, POINT_TO_POINT_DISPLACEMENT))
    except RobotError as exc:
        out["point_to_point"] = None
        out["point_to_point_refused"] = str(exc)
    coulomb, viscous = defaults.friction_levels(robot, model)
    out["typical_mismatch"] = {"coulomb": _round(coulomb), "viscous": _round(viscous),
                               "mass_scale": "+-10 % per link (seeded)"}  # fmt: skip
    return out


def _round(values: object) -> list[float]:
    return [float(f"{v:.4g}") for v in np.ravel(np.asarray(values, dtype=float))]


def format_report(report: dict[str, object]) -> str:
    """The report as text for a terminal."""
    lines = [f"{report['urdf']}: robot '{report['robot']}', root '{report['root']}', ee_frame '{report['ee_frame']}'"]
    lines.append("chain: " + " -> ".join(f"{c['joint']} ({c['type']})" for c in report["chain"]))  # type: ignore[attr-defined]
    if "joints" in report:
        lines.append(f"{report['dof']} DOF:")
        for j in report["joints"]:  # type: ignore[attr-defined]
            lim = lambda v: "none" if v is None else f"{v:.4g}"  # noqa: E731
            lines.append(
                f"  {j['name']:24s} {j['type']:10s} [{lim(j['lower'])}, {lim(j['upper'])}]  "
                f"speed {lim(j['velocity'])}  effort {lim(j['effort'])}"
            )
    for item in report.get("locked", []):  # type: ignore[attr-defined]
        lines.append(f"locked {item['joint']} at {item['position']:g}: {item['reason']}")
    inertias = report["inertias"]
    missing = ", ".join(inertias["missing"]) or "none"  # type: ignore[index]
    lines.append(f"inertias: {len(inertias['found'])} links with mass, missing on {missing}")  # type: ignore[index]
    for head, merged in inertias["merged"].items():  # type: ignore[index]
        lines.append(f"  merged into {head}: {', '.join(merged)}")
    meshes = report["meshes"]
    lines.append(f"meshes: {len(meshes['loaded'])} loaded, {len(meshes['skipped'])} skipped")  # type: ignore[index]
    if "home" in report:
        home = report["home"]
        lines.append(
            f"home: q = {home['q_home']} rad, TCP {home['tcp']} m, condition {home['condition']}, "  # type: ignore[index]
            f"reach {home['reach']} m"  # type: ignore[index]
        )
        d = report["defaults"]
        w = d["impedance"]["bandwidth"]  # type: ignore[index]
        lines.append(
            f"impedance K {d['impedance']['stiffness']}, D {d['impedance']['damping']} "  # type: ignore[index]
            f"(bandwidth {w['translation']:.3g} / {w['rotation']:.3g} rad/s, target {w['target'][0]:g} / "
            f"{w['target'][1]:g})"
        )
        lines.append(f"computed torque: bandwidth {d['computed_torque']['bandwidth']} rad/s (kp = w^2, kd = 2 w)")  # type: ignore[index]
        lines.append(f"point-to-point displacement {d['point_to_point']} m; sinusoid scale {d['sinusoid_scale']}")  # type: ignore[index]
    for warning in report["warnings"]:  # type: ignore[attr-defined]
        lines.append(f"warning: {warning}")
    if "refused" in report:
        lines.append(f"refused: {report['refused']}")
    return "\n".join(lines)
