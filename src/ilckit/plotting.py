"""Plots a person would rather look at than read: tracking, errors and torques of a trial."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ilckit.trial import Trial  # noqa: E402


def plot_trial(trial: Trial, path: str | Path) -> Path:
    """Save a figure of ``trial``: reference vs. measured, tracking error, torques.

    Cartesian trials show TCP position (x, y, z) against the commanded and desired
    poses; joint trials show each joint's tracking error in degrees.
    """
    path = Path(path)
    t = trial.t
    if "cmd_pose" in trial:
        fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
        for i, (axis, color) in enumerate(zip("xyz", ("C0", "C1", "C2"), strict=True)):
            axes[0].plot(t, trial["ref_pose"][:, i], "--", color=color, lw=1, label=f"{axis} desired")
            axes[0].plot(t, trial["pose"][:, i], color=color, lw=1.5, label=f"{axis} measured")
        axes[0].set_ylabel("TCP position [m]")
        axes[0].legend(ncol=3, fontsize=8)
        error_mm = 1000 * (trial["ref_pose"][:, :3] - trial["pose"][:, :3])
        for i, axis in enumerate("xyz"):
            axes[1].plot(t, error_mm[:, i], label=f"e_{axis}")
        axes[1].plot(t, np.linalg.norm(error_mm, axis=1), "k", lw=1, label="|e|")
        axes[1].set_ylabel("position error [mm]")
        axes[1].legend(ncol=4, fontsize=8)
    else:
        fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
        for j in range(trial["q"].shape[1]):
            axes[0].plot(t, trial["q_des"][:, j], "--", lw=1, color=f"C{j}")
            axes[0].plot(t, trial["q"][:, j], lw=1.2, color=f"C{j}", label=f"joint {j + 1}")
        axes[0].set_ylabel("joint position [rad]")
        axes[0].legend(ncol=6, fontsize=8)
        error_deg = np.degrees(trial["q_des"] - trial["q"])
        rms = np.sqrt(np.mean(error_deg**2, axis=0))
        for j in range(error_deg.shape[1]):
            axes[1].plot(t, error_deg[:, j], lw=1, color=f"C{j}", label=f"{j + 1}: RMS {rms[j]:.3f} deg")
        axes[1].set_ylabel("tracking error [deg]")
        axes[1].legend(ncol=3, fontsize=8)
    for j in range(trial["tau"].shape[1]):
        axes[2].plot(t, trial["tau"][:, j], lw=1, label=f"tau {j + 1}")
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
    plt.close(fig)
    return path
