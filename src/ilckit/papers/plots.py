"""The reproductions' figures, drawn with matplotlib's object-oriented API (no pyplot state, no backend switch)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib import colormaps
from matplotlib.figure import Figure

from ilckit.analysis.metrics import joint_errors_deg
from ilckit.trial import POSE, REF_POSE, TERM_FORCE

if TYPE_CHECKING:
    from ilckit.papers.runs import LearningRun


def plot_insertion(runs: list[LearningRun], path: Path, *, zoom: tuple[float, float] | None = None) -> Path:
    """TCP position per axis against the demonstration for each iteration (cf. IRLC Figs. 3, 8, 10)."""
    fig = Figure(figsize=(6 * len(runs), 8))
    axes = fig.subplots(3, len(runs), sharex=True, squeeze=False)
    for col, run in enumerate(runs):
        count = len(run.rows)
        for i in range(count):
            trial = run.trial(i)
            color = colormaps["viridis"](i / max(count - 1, 1))
            for row, axis in enumerate("xyz"):
                ax = axes[row, col]
                if i == 0:
                    ax.plot(trial.t, 1000 * trial[REF_POSE][:, row], "k--", lw=1.2, label="desired xi_R")
                ax.plot(
                    trial.t,
                    1000 * trial[POSE][:, row],
                    color=color,
                    lw=1,
                    label=f"iter {i}" + (" ok" if run.success[i] else ""),
                )
                ax.set_ylabel(f"{axis} [mm]")
        axes[0, col].set_title(run.name)
        axes[0, col].legend(fontsize=7, ncol=2)
        if zoom is not None:
            axes[0, col].set_xlim(*zoom)
            for row in range(3):  # fit the y range to the zoomed window
                lines = axes[row, col].get_lines()
                inside = [ln.get_ydata()[(ln.get_xdata() >= zoom[0]) & (ln.get_xdata() <= zoom[1])] for ln in lines]
                lo, hi = min(v.min() for v in inside), max(v.max() for v in inside)
                pad = 0.08 * max(hi - lo, 1.0)
                axes[row, col].set_ylim(lo - pad, hi + pad)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    return path


def plot_indices(runs: list[LearningRun], path: Path) -> Path:
    """V, Delta V and the peak contact force per iteration (cf. IRLC Figs. 5, 11)."""
    fig = Figure(figsize=(15, 4))
    axes = fig.subplots(1, 3)
    for run in runs:
        it = range(len(run.rows))
        if run.rows[0].get("V") is not None:
            axes[0].plot(it, [r["V"] for r in run.rows], "o-", label=run.name)
            axes[1].plot(list(it)[1:], [r["dV"] for r in run.rows[1:]], "s-", label=run.name)
        axes[2].semilogy(it, [max(float(r["peak_contact_force_N"]), 1e-3) for r in run.rows], "o-", label=run.name)  # type: ignore[arg-type]
        for i, ok in enumerate(run.success):
            if ok:
                axes[2].plot(i, max(float(run.rows[i]["peak_contact_force_N"]), 1e-3), "g*", ms=12)  # type: ignore[arg-type]
    axes[0].set(title="performance index V (eq. 21)", xlabel="iteration")
    axes[1].set(title="Delta V (eq. 26)", xlabel="iteration")
    axes[1].axhline(0, color="k", lw=0.8)
    axes[2].set(title="peak contact force (stars: success)", xlabel="iteration", ylabel="[N]")
    axes[2].axhline(50, color="r", lw=0.8, ls="--")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    return path


def plot_error_and_force(runs: list[LearningRun], path: Path) -> Path:
    """Position error norm over time per iteration (cf. Fig. 6) and ||Delta F|| at the final iteration (cf. Fig. 7)."""
    fig = Figure(figsize=(6 * (len(runs) + 1), 4))
    axes = fig.subplots(1, len(runs) + 1)
    for col, run in enumerate(runs):
        count = len(run.rows)
        for i in range(count):
            trial = run.trial(i)
            error = 1000 * np.linalg.norm(trial[REF_POSE][:, :3] - trial[POSE][:, :3], axis=1)
            axes[col].plot(trial.t, error, color=colormaps["viridis"](i / max(count - 1, 1)), lw=1, label=f"iter {i}")
        axes[col].set(title=f"{run.name}: position error norm", xlabel="time [s]", ylabel="[mm]")
        axes[col].legend(fontsize=7, ncol=2)
        final = run.iterations_to_success if run.iterations_to_success is not None else count - 1
        first, last = run.trial(0), run.trial(final)
        delta = np.linalg.norm(last[TERM_FORCE] - first[TERM_FORCE], axis=1)
        axes[-1].plot(last.t, delta, lw=1, label=f"{run.name}, iteration {final}: mean {delta.mean():.1f} N")
    axes[-1].set(title="||Delta F|| at the final iteration (vs iteration 0)", xlabel="time [s]", ylabel="[N]")
    axes[-1].legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    return path


def plot_table1(out: Path, trials: dict[str, object], per_iteration: dict[str, list[list[float]]]) -> Path:
    """The joint errors of every Table 1 row over time (cf. the DOB paper's Fig. 8); ``dob_fig8_errors.png``."""
    fig = Figure(figsize=(12, 9))
    axes = fig.subplots(3, 2, sharex=True)
    for j, ax in enumerate(axes.ravel()):
        for name, trial in trials.items():
            ax.plot(trial.t, joint_errors_deg(trial)[:, j], lw=0.8, label=name)  # type: ignore[attr-defined]
        ax.set(title=f"joint {j + 1}", ylabel="error [deg]")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle("RA605 tracking errors of the four controllers (cf. DOB paper Fig. 8)")
    fig.tight_layout()
    path = out / "dob_fig8_errors.png"
    fig.savefig(path, dpi=100)
    return path


def plot_rms_per_iteration(out: Path, per_iteration: dict[str, list[list[float]]]) -> Path:
    """RMS joint error per ILC iteration (cf. the DOB paper's Fig. 7); ``dob_fig7_rms_per_iteration.png``."""
    fig = Figure(figsize=(11, 4))
    axes = fig.subplots(1, 2, sharey=True)
    for ax, (key, history) in zip(axes, per_iteration.items(), strict=True):
        h = np.array(history)
        for j in range(h.shape[1]):
            ax.plot(range(len(h)), h[:, j], "o-", label=f"joint {j + 1}")
        ax.set(title=f"{key}: RMS error per iteration (cf. DOB paper Fig. 7)", xlabel="iteration", ylabel="RMS [deg]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, ncol=2)
    fig.tight_layout()
    path = out / "dob_fig7_rms_per_iteration.png"
    fig.savefig(path, dpi=100)
    return path
