"""Plots a person would rather look at than read: tracking, errors and torques of a trial."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure  # the object-oriented API: no pyplot state, no backend switch

from ilckit.trial import CMD_POSE, POSE, Q_DES, REF_POSE, TAU, TERM_FORCE, U_ILC, Q, R, Trial


def plot_trial(trial: Trial, path: str | Path) -> Path:
    """Save a figure of ``trial``: reference vs. measured, tracking error, torques.

    Cartesian trials show TCP position (x, y, z) against the commanded and desired
    poses; joint trials show each joint's tracking error in degrees.
    """
    path = Path(path)
    t = trial.t
    if CMD_POSE in trial:
        fig = Figure(figsize=(9, 8))
        axes = fig.subplots(3, 1, sharex=True)
        for i, (axis, color) in enumerate(zip("xyz", ("C0", "C1", "C2"), strict=True)):
            axes[0].plot(t, trial[REF_POSE][:, i], "--", color=color, lw=1, label=f"{axis} desired")
            axes[0].plot(t, trial[POSE][:, i], color=color, lw=1.5, label=f"{axis} measured")
        axes[0].set_ylabel("TCP position [m]")
        axes[0].legend(ncol=3, fontsize=8)
        error_mm = 1000 * (trial[REF_POSE][:, :3] - trial[POSE][:, :3])
        for i, axis in enumerate("xyz"):
            axes[1].plot(t, error_mm[:, i], label=f"e_{axis}")
        axes[1].plot(t, np.linalg.norm(error_mm, axis=1), "k", lw=1, label="|e|")
        axes[1].set_ylabel("position error [mm]")
        axes[1].legend(ncol=4, fontsize=8)
    else:
        fig = Figure(figsize=(9, 8))
        axes = fig.subplots(3, 1, sharex=True)
        for j in range(trial[Q].shape[1]):
            axes[0].plot(t, trial[Q_DES][:, j], "--", lw=1, color=f"C{j}")
            axes[0].plot(t, trial[Q][:, j], lw=1.2, color=f"C{j}", label=f"joint {j + 1}")
        axes[0].set_ylabel("joint position [rad]")
        axes[0].legend(ncol=6, fontsize=8)
        error_deg = np.degrees(trial[Q_DES] - trial[Q])
        rms = np.sqrt(np.mean(error_deg**2, axis=0))
        for j in range(error_deg.shape[1]):
            axes[1].plot(t, error_deg[:, j], lw=1, color=f"C{j}", label=f"{j + 1}: RMS {rms[j]:.3f} deg")
        axes[1].set_ylabel("tracking error [deg]")
        axes[1].legend(ncol=3, fontsize=8)
    for j in range(trial[TAU].shape[1]):
        axes[2].plot(t, trial[TAU][:, j], lw=1, label=f"tau {j + 1}")
    axes[2].set_ylabel("torque [N m]")
    axes[2].set_xlabel("time [s]")
    axes[2].legend(ncol=6, fontsize=8)
    robot = trial.metadata.get("robot", {})
    controller = trial.metadata.get("controller", {})
    fig.suptitle(f"{robot.get('name', '?')} | {controller.get('kind', '?')}")  # type: ignore[union-attr]
    for axis in axes:
        axis.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def plot_learning(run_dir: str | Path) -> Path:
    """Save ``learning.png`` of a run directory: error norm, V and Delta V, the learned input, ||Delta F||."""
    import json

    run_dir = Path(run_dir)
    rows = [json.loads(line) for line in (run_dir / "summary.jsonl").read_text().splitlines() if line.strip()]
    learned = [r for r in rows if not r.get("stopped")]  # a trial the robot's reflex stopped is no iteration
    rows = learned or rows
    iterations = [r["iteration"] for r in rows]
    first = Trial.load(run_dir / f"trial_{iterations[0]:03d}.npz")
    last = Trial.load(run_dir / f"trial_{iterations[-1]:03d}.npz")
    fig = Figure(figsize=(11, 7.5))
    axes = fig.subplots(2, 2)
    ax = axes[0, 0]
    scale, unit = (1000.0, "mm") if CMD_POSE in first else (np.degrees(1.0), "deg")
    ax.semilogy(iterations, [scale * r["error_norm"] for r in rows], "o-")
    if rows[0].get("success") is not None:
        for r in rows:
            ax.plot(r["iteration"], scale * r["error_norm"], "g*" if r["success"] else "rx", ms=10)
    ax.set(xlabel="iteration", ylabel=f"RMS error norm [{unit}]", title="tracking error per iteration")
    ax = axes[0, 1]
    if rows[0].get("V") is not None:
        ax.plot(iterations, [r["V"] for r in rows], "o-", label="V (eq. 21)")
        ax.plot(iterations[1:], [r["dV"] for r in rows[1:]], "s--", label="Delta V (eq. 26)")
        ax.axhline(0.0, color="k", lw=0.8)
        ax.legend()
        ax.set(xlabel="iteration", title="performance index")
    else:
        rms = np.array([r["rms"] for r in rows])
        for j in range(rms.shape[1]):
            ax.semilogy(iterations, scale * rms[:, j], "o-", label=f"joint {j + 1}")
        ax.legend(ncol=3, fontsize=8)
        ax.set(xlabel="iteration", ylabel=f"RMS [{unit}]", title="RMS error per joint")
    ax = axes[1, 0]
    t = last.t
    if CMD_POSE in last:
        offset = 1000 * (last[CMD_POSE][:, :3] - last[REF_POSE][:, :3])
        for i, axis in enumerate("xyz"):
            ax.plot(t, offset[:, i], label=f"{axis}_d - {axis}_R")
        ax.set(ylabel="learned reference offset [mm]")
    else:
        learned = last[U_ILC] if np.any(last[U_ILC]) else last[R]
        for j in range(learned.shape[1]):
            ax.plot(t, learned[:, j], lw=1, label=f"joint {j + 1}")
        ax.set(ylabel="learned input (u_ILC [rad/s^2] or r [rad])")
    ax.set(xlabel="time [s]", title=f"input commanded at iteration {iterations[-1]}")
    ax.legend(fontsize=8)
    ax = axes[1, 1]
    if TERM_FORCE in last and len(rows) > 1:
        ax.plot(t, np.linalg.norm(last[TERM_FORCE] - first[TERM_FORCE], axis=1))
        ax.set(
            xlabel="time [s]", ylabel="||Delta F|| [N]", title=f"input force change, iteration {iterations[-1]} vs 0"
        )
    else:
        ax.plot(t, np.degrees(np.abs(last[Q_DES] - last[Q])) if Q_DES in last else 0 * t, lw=0.8)
        ax.set(xlabel="time [s]", ylabel=f"|error| [{unit}]", title=f"error at iteration {iterations[-1]}")
    for a in axes.ravel():
        a.grid(alpha=0.3)
    fig.tight_layout()
    path = run_dir / "learning.png"
    fig.savefig(path, dpi=110)
    return path
