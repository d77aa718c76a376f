"""The learning loop: trial, update, trial, ... with stop rules and a run directory.

Every finished iteration is written at once: ``trial_NNN.npz`` and one line of
``summary.jsonl``; the session's observers (:class:`Observer`: the report's digests and clips,
:mod:`ilckit.report.observers`) see each iteration as it is written. Of earlier trials a
session keeps only their input forces (for the force-change columns), so at most two trials
are in memory at once: the one just run and, while it runs, the one before. A killed run loses
nothing already finished, and :meth:`Session.run` with ``resume=True`` continues it: the law's
state is rebuilt by replaying its updates on the saved trials, and the plant's random stream
is restored from the state saved with the last line, so a resumed run equals an uninterrupted one.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from ilckit.analysis.metrics import error_summary, force_change, input_force, peak_contact_force
from ilckit.control.base import Controller
from ilckit.errors import ConfigError, DivergenceError
from ilckit.io.outputs import write_whole
from ilckit.learning.base import Correction, LearningLaw
from ilckit.references import CartesianReference, JointReference
from ilckit.runner import run_trial
from ilckit.sim.plant import Plant
from ilckit.trial import TERM_FORCE, WRENCH_EXT, T, Trial


class Observer:
    """What watches a session from outside the learning loop (the report's digests and clips): no-ops here.

    A session calls :meth:`start` once it knows its run directory (``fresh``: not a resume; ``rows``:
    the rows already written), :meth:`trial` with each finished iteration before its files are
    written, :meth:`saved` once its trial file is, and :meth:`close` at the end, however it ends. What
    an observer does serves it alone: the session does not wait for it, and an observer catches
    its own failures.
    """

    def start(self, out_dir: Path, rows: list[dict[str, object]], fresh: bool) -> None:
        """The run directory, before the first trial of this call."""

    def trial(self, i: int, trial: Trial, row: dict[str, object], earlier: list[dict[str, object]]) -> None:
        """Iteration ``i`` ran (its ``row`` complete; ``earlier``: the rows before it), not written yet."""

    def saved(self, i: int, trial: Trial) -> None:
        """Iteration ``i``'s trial file is written (its summary line follows)."""

    def close(self) -> None:
        """The session ends."""


@dataclasses.dataclass(frozen=True)
class StopRules:
    """When a learning session stops.

    Attributes:
        max_iterations: Trials to run at most (iteration 0 is the first trial).
        success: A task-success predicate on a trial; stop at the first success if
            ``stop_on_success``.
        stop_on_success: Stop at the first successful trial.
        tolerance: Stop once the RMS error norm falls below it ([m] for Cartesian position,
            [rad] for joints).
        divergence_factor: Stop if the RMS error norm grows by more than this factor
            against the best iteration.
        max_step: Stop if a reference step exceeds this bound per DOF.
        max_contact_force: Stop (as diverged) once a trial's peak contact force exceeds this [N].
    """

    max_iterations: int = 10
    success: Callable[[Trial], bool] | None = None
    stop_on_success: bool = False
    tolerance: float | None = None
    divergence_factor: float = 3.0
    max_step: tuple[float, ...] | None = None
    max_contact_force: float | None = None

    def __post_init__(self) -> None:
        if self.max_iterations < 1:
            raise ConfigError(f"max_iterations = {self.max_iterations}: run at least 1 trial")
        if not self.divergence_factor > 1:
            raise ConfigError(f"divergence_factor = {self.divergence_factor}: must be > 1")


def error_norm(trial: Trial) -> float:
    """The RMS over time of the position error norm (Cartesian) or the joint error norm."""
    summary = error_summary(trial)
    if "position_rms_mm" in summary:
        return float(summary["position_rms_mm"]) / 1000.0
    return float(np.linalg.norm(summary["rms"]))  # type: ignore[arg-type]


@dataclasses.dataclass
class SessionResult:
    """What a session did: one summary row per iteration, why it stopped, the best iteration."""

    rows: list[dict[str, object]]
    stop_reason: str
    best_iteration: int
    out_dir: Path | None


class Session:
    """Run a learning law against a plant until a stop rule fires.

    Args:
        plant: The simulated robot (its random stream continues across trials).
        controller: The controller closing the loop each trial.
        law: The learning law.
        desired: The task's desired reference (xi_R or q_d); trial 0 commands it.
        rules: Stop rules.
        out_dir: Run directory; None keeps everything in memory only.
        q0: Initial joint positions of every trial.
        on_iteration: Called with each summary row as it is written (progress).
        first_reference: What trial 0 commands, if not ``desired`` (e.g. a reference learned
            in an earlier run, for a warm start).
        stop_at_reflex: End a trial where the robot's collision reflex would stop it
            (:func:`ilckit.runner.run_trial`), and the session with it (stop reason ``reflex``).
        observers: What watches the run from outside (:class:`Observer`; with a run directory only):
            ``learn`` and ``reproduce`` attach the report's (:func:`ilckit.report.observers.report_observers`).
    """

    def __init__(
        self,
        plant: Plant,
        controller: Controller,
        law: LearningLaw,
        desired: CartesianReference | JointReference,
        *,
        rules: StopRules | None = None,
        out_dir: str | Path | None = None,
        q0: np.ndarray | None = None,
        on_iteration: Callable[[dict[str, object]], None] | None = None,
        first_reference: CartesianReference | JointReference | None = None,
        stop_at_reflex: bool = False,
        observers: Sequence[Observer] = (),
    ) -> None:
        self.plant, self.controller, self.law, self.desired = plant, controller, law, desired
        self.rules = rules or StopRules()
        self.out_dir = None if out_dir is None else Path(out_dir)
        self.q0 = q0
        self.on_iteration = on_iteration
        self.first_reference = first_reference
        self.stop_at_reflex = stop_at_reflex
        self.observers = tuple(observers) if self.out_dir is not None else ()

    def _trial_path(self, i: int) -> Path:
        assert self.out_dir is not None
        return self.out_dir / f"trial_{i:03d}.npz"

    def run(self, *, resume: bool = False) -> SessionResult:
        """Run (or continue) the session; see the module docstring."""
        self.law.reset()
        rows: list[dict[str, object]] = []
        reference: CartesianReference | JointReference = self.first_reference or self.desired
        forces: _Forces = _Forces()
        start = 0
        if self.out_dir is not None:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            summary = self.out_dir / "summary.jsonl"
            if summary.exists() and not resume:
                raise ConfigError(f"run directory '{self.out_dir}' already has a run; pass --resume or a new --out")
            if resume and summary.exists():
                rows, reference, forces = self._replay(summary)
                start = len(rows)
                last = str(rows[-1].get("stop_reason") or "") if rows else ""
                if last and (last != "max_iterations" or start >= self.rules.max_iterations):
                    return self._result(rows, last)
        for observer in self.observers:
            observer.start(self.out_dir, list(rows), fresh=start == 0)  # type: ignore[arg-type]
        try:
            for i in range(start, self.rules.max_iterations):
                try:
                    trial = run_trial(
                        self.plant, self.controller, reference, desired=self.desired, q0=self.q0, progress=False,
                        stop_at_reflex=self.stop_at_reflex,
                    )  # fmt: skip
                except DivergenceError as exc:  # the plant blew up: learned iterations stand, the run ends diverged
                    if not rows:
                        raise
                    rows[-1]["stop_reason"] = reason = f"diverged: trial {i}: {exc}"
                    if self.out_dir is not None:  # whole or not at all, as every write of the run's record
                        write_whole(self.out_dir / "summary.jsonl", "".join(json.dumps(r) + "\n" for r in rows))
                    return self._result(rows, reason)
                reflex = trial.metadata.get("reflex") or {}
                if reflex.get("stopped"):  # a trial the robot stopped: nothing to learn from, the run ends
                    row = self._stopped_row(i, trial, reflex)
                    rows.append(row)
                    if self.out_dir is not None and i == 0:
                        self._write_run_info(trial)
                    self._write(i, trial, row)
                    if self.on_iteration is not None:
                        self.on_iteration(row)
                    return self._result(rows, str(row["stop_reason"]))
                correction = self.law.update(trial)
                row = self._row(i, trial, forces, correction, rows)
                reason = self._stop_reason(i, row, rows, correction)
                row["stop_reason"] = reason
                rows.append(row)
                if self.out_dir is not None and i == 0:
                    self._write_run_info(trial)
                for observer in self.observers:  # before the trial's (slower) write
                    observer.trial(i, trial, row, rows[:-1])
                self._write(i, trial, row)
                if self.on_iteration is not None:
                    self.on_iteration(row)
                if reason:
                    return self._result(rows, reason)
                forces, reference = forces.after(trial), correction.reference
        finally:
            for observer in self.observers:
                observer.close()
        return self._result(rows, "max_iterations")  # pragma: no cover - the loop returns

    def _row(
        self,
        i: int,
        trial: Trial,
        forces: _Forces,
        correction: Correction,
        rows: list[dict[str, object]],
    ) -> dict[str, object]:
        row: dict[str, object] = {"iteration": i, "error_norm": error_norm(trial), **error_summary(trial)}
        row["success"] = None if self.rules.success is None else bool(self.rules.success(trial))
        if "V" in correction.info:
            row["V"] = correction.info["V"]
            row["dV"] = None if not rows else float(correction.info["V"]) - float(rows[-1]["V"])  # type: ignore[arg-type]
        if WRENCH_EXT in trial:
            row["peak_contact_force_N"] = peak_contact_force(trial)
        reflex = trial.metadata.get("reflex")
        if isinstance(reflex, dict):  # where a real robot's collision reflex would have stopped this trial
            crossed = reflex.get("crossed")
            row["reflex"] = crossed["text"] if isinstance(crossed, dict) else None
            row["reflex_t_s"] = crossed[T] if isinstance(crossed, dict) else None
        if TERM_FORCE in trial and forces.previous is not None and forces.first is not None:
            row["mean_force_change_N"] = float(force_change(forces.previous, trial).mean())
            row["mean_force_change_from_0_N"] = float(force_change(forces.first, trial).mean())
        for key in ("convergence_zoh", "criterion_margin"):
            if key in correction.info:
                row[key] = correction.info[key]
        row["max_step"] = correction.max_step.tolist()
        row["correction_kind"] = correction.kind
        row["rng_state"] = self.plant.rng_state
        return row

    def _stopped_row(self, i: int, trial: Trial, reflex: dict[str, object]) -> dict[str, object]:
        """The row of a trial the robot's reflex stopped: its errors over the part that ran, no law update.

        ``stopped`` marks it: it is no learning iteration (no V, no step), so the learning curves,
        the best iteration and a resume leave it out.
        """
        crossed: dict[str, object] = reflex["crossed"]  # type: ignore[assignment]
        row: dict[str, object] = {"iteration": i, "error_norm": error_norm(trial), **error_summary(trial)}
        row["success"] = None if self.rules.success is None else False
        if WRENCH_EXT in trial:
            row["peak_contact_force_N"] = peak_contact_force(trial)
        row.update({
            "V": None, "dV": None, "reflex": crossed["text"], "reflex_t_s": crossed[T], "stopped": True,
            "rng_state": self.plant.rng_state,
            "stop_reason": f"reflex: the robot stopped trial {i} at {crossed['text']}",
        })  # fmt: skip
        return row

    def _stop_reason(
        self, i: int, row: dict[str, object], rows: list[dict[str, object]], correction: Correction
    ) -> str:
        if row["success"] and self.rules.stop_on_success:
            return "success"
        if self.rules.tolerance is not None and float(row["error_norm"]) < self.rules.tolerance:  # type: ignore[arg-type]
            return "tolerance"
        norms = [float(r["error_norm"]) for r in rows] + [float(row["error_norm"])]  # type: ignore[arg-type]
        best, best_norm = int(np.argmin(norms)), min(norms)
        force, force_bound = row.get("peak_contact_force_N"), self.rules.max_contact_force
        if force_bound is not None and force is not None and float(force) > force_bound:  # type: ignore[arg-type]
            return f"diverged: peak contact force {float(force):.0f} N exceeds the bound {force_bound:.0f} N"  # type: ignore[arg-type]
        if float(row["error_norm"]) > self.rules.divergence_factor * best_norm:  # type: ignore[arg-type]
            return f"diverged: error norm grew {float(row['error_norm']) / best_norm:.2f}x over iteration {best}"  # type: ignore[arg-type]
        if self.rules.max_step is not None:
            bound = np.broadcast_to(np.asarray(self.rules.max_step, float), correction.max_step.shape)
            over = np.flatnonzero(correction.max_step > bound)
            if over.size:
                j = int(over[0])
                return f"diverged: step {correction.max_step[j]:.3g} on DOF {j} exceeds the bound {bound[j]:.3g}"
        if i + 1 >= self.rules.max_iterations:
            return "max_iterations"
        return ""

    def _write(self, i: int, trial: Trial, row: dict[str, object]) -> None:
        if self.out_dir is None:
            return
        trial.save(self._trial_path(i))
        for observer in self.observers:
            observer.saved(i, trial)
        with (self.out_dir / "summary.jsonl").open("a") as handle:
            handle.write(json.dumps(row) + "\n")
            handle.flush()

    def _write_run_info(self, trial: Trial) -> None:
        """``run.json`` (the law's settings, IRLC's conditions along the first trial) and ``plant.xml`` (for videos).

        The conditions (18)-(20) are evaluated at every 25th sample of the first trial's measured
        joint path (M_xi and C_xi there), for the report; ``ilckit check irlc`` evaluates them
        along the reference instead.
        """
        assert self.out_dir is not None
        info: dict[str, object] = {"law": self.law.name, "settings": self.law.settings()}
        law = self.law
        if all(hasattr(law, k) for k in ("stiffness", "damping", "r_gain", "beta")) and self.plant.n >= 6:
            from ilckit.analysis.irlc import TRIAL_EVERY, check_conditions, dynamics_along_trial
            from ilckit.errors import IlckitError

            try:
                m_xi, c_xi = dynamics_along_trial(self.controller.model, trial)  # type: ignore[attr-defined]
                report = check_conditions(m_xi, c_xi, law.damping, law.stiffness, law.beta, law.r_gain)  # type: ignore[attr-defined]
                along = f"first trial, every {TRIAL_EVERY}th sample"
                info["conditions"] = {"along": along, "beta": law.beta, **report.as_dict()}
            except IlckitError as exc:  # a singular Jacobian on the way: said, not hidden
                info["conditions"] = {"not_computed": str(exc)}
        write_whole(self.out_dir / "run.json", json.dumps(info, indent=1, default=str) + "\n")  # a kill cuts neither
        write_whole(self.out_dir / "plant.xml", self.plant.xml)

    def _replay(self, summary: Path) -> tuple[list[dict[str, object]], CartesianReference | JointReference, _Forces]:
        """Rebuild rows, the law's state, the next reference and the plant's RNG from a run directory."""
        rows = []
        for line in summary.read_text().splitlines():
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError:
                break  # a line cut by a kill: that iteration reruns
        kept = []
        for i, row in enumerate(rows):  # a consecutive prefix only: a gap ends what can be trusted
            if row.get("iteration") != i or not self._trial_path(i).exists():
                break
            kept.append(row)
        rows = kept
        summary.write_text("".join(json.dumps(r) + "\n" for r in rows))
        reference: CartesianReference | JointReference = self.first_reference or self.desired
        forces = _Forces()
        for row in rows:
            if str(row.get("stop_reason") or "").startswith("reflex"):
                break  # the robot stopped that trial: the run ended there, nothing was learned from it
            trial = Trial.load(self._trial_path(int(row["iteration"])))  # type: ignore[arg-type]
            reference = self.law.update(trial).reference
            forces = forces.after(trial)
        if rows:
            self.plant.rng_state = rows[-1]["rng_state"]
        return rows, reference, forces

    def _result(self, rows: list[dict[str, object]], reason: str) -> SessionResult:
        norms = [math.inf if r.get("stopped") else float(r["error_norm"]) for r in rows]  # type: ignore[arg-type]
        best = int(np.argmin(norms)) if norms else 0
        return SessionResult(rows=rows, stop_reason=reason, best_iteration=best, out_dir=self.out_dir)


@dataclasses.dataclass(frozen=True)
class _Forces:
    """What a session keeps of its earlier trials: their input forces F, (N, 6) each, or None.

    Attributes:
        started: At least one trial has run.
        first: Trial 0's input force (None for trials without ``term_force``).
        previous: The last trial's input force.
    """

    started: bool = False
    first: np.ndarray | None = None
    previous: np.ndarray | None = None

    def after(self, trial: Trial) -> _Forces:
        """The record once ``trial`` has run."""
        force = input_force(trial) if TERM_FORCE in trial else None
        return _Forces(True, force if not self.started else self.first, force)
