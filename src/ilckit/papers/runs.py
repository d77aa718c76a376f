"""One learning law's run on a scenario for a reproduction: the session, its divergence guard, its summary."""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

from ilckit.assembly import Run
from ilckit.errors import ConfigError
from ilckit.learning.base import LearningLaw
from ilckit.progress import Progress
from ilckit.report.clips import stop
from ilckit.report.observers import report_observers
from ilckit.session import Observer, Session
from ilckit.spec import RunSpec
from ilckit.trial import Trial

#: The divergence guard of every reproduction run: it stops when the RMS position error grows this
#: factor over its best iteration, or when a trial's peak contact force exceeds DIVERGENCE_FORCE [N]
#: (ten times the 50 N a careful insertion stays under).
DIVERGENCE_FACTOR = 5.0
DIVERGENCE_FORCE = 500.0


@dataclasses.dataclass(frozen=True)
class ReportPrep:
    """What each learning run of a reproduction prepares for the report as it goes.

    Attributes:
        drawn: The report draws these runs (seed 0's; other seeds are only summarised), so each
            iteration's report data is written.
        videos: They film their clips too.
    """

    drawn: bool = True
    videos: bool = False

    def observers(self) -> list[Observer]:
        """A fresh run's observers (:func:`ilckit.report.observers.report_observers`)."""
        return report_observers(videos=self.drawn and self.videos, digests=self.drawn)


#: The default of every reproduction: each run's report data written, no videos.
DRAWN = ReportPrep()


@dataclasses.dataclass
class LearningRun:
    """One law's run on one scenario: the summary rows and where its trials are."""

    name: str
    rows: list[dict[str, object]]
    run_dir: Path
    settings: dict[str, object]
    stop_reason: str = ""

    def trial(self, i: int) -> Trial:
        """The recorded trial of iteration ``i``."""
        return Trial.load(self.run_dir / f"trial_{i:03d}.npz")

    @property
    def success(self) -> list[bool]:
        """Success of each iteration, iteration 0 first."""
        return [bool(r["success"]) for r in self.rows]

    @property
    def iterations_to_success(self) -> int | None:
        """The first successful iteration, or None."""
        return next((i for i, s in enumerate(self.success) if s), None)

    def summary(self) -> dict[str, object]:
        """The JSON contract of one law in ``ilckit reproduce ... --json``."""
        return {
            "iterations_to_success": self.iterations_to_success,
            "success": self.success,
            "V": [r.get("V") for r in self.rows],
            "dV": [r.get("dV") for r in self.rows],
            "final_position_error_mm": [r["final_position_error_mm"] for r in self.rows],
            "peak_contact_force_N": [r["peak_contact_force_N"] for r in self.rows],
            "mean_force_change_per_iteration_N": [r.get("mean_force_change_from_0_N", 0.0) for r in self.rows],
            "max_step": [r["max_step"] for r in self.rows],
            # where a real robot's collision reflex would have stopped each trial (None: it would not), if it has one
            "reflex": [r.get("reflex") for r in self.rows],
            "stop_reason": self.stop_reason,
            "settings": self.settings,
        }


def learning_spec(
    scenario: str, *, plant: str, seed: int, iterations: int, method: str = "irlc",
    law: dict[str, object] | None = None, gains: dict[str, object] | None = None,
    scenario_options: dict[str, object] | None = None,
) -> RunSpec:  # fmt: skip
    """The spec of one reproduction run: a scenario and a law, with the reproductions' divergence guard."""
    return RunSpec(
        scenario=scenario, plant=plant, seed=seed, method=method, law=dict(law or {}), iterations=iterations,
        divergence_factor=DIVERGENCE_FACTOR, max_contact_force=DIVERGENCE_FORCE, gains=dict(gains or {}),
        scenario_options=dict(scenario_options or {}),
    )  # fmt: skip


def run_learning(
    run: Run, run_dir: Path, *, label: str, progress: bool = True, start: object = None,
    report: ReportPrep = DRAWN, law: LearningLaw | None = None, note: str = "",
) -> LearningRun:  # fmt: skip
    """Run ``run`` (its law, or ``law`` built with what no spec holds) into ``run_dir`` (fresh), all iterations kept.

    ``run_dir`` gets the run's ``run.toml``; where ``law`` or ``start`` (a reference learned before) stand in
    for the spec's, ``note`` says what they are, in a comment line: that run is not rerun by its spec alone.
    """
    if run_dir.exists():
        stop(run_dir)  # a renderer an earlier, killed run left writing there (waited for until it ends)
        shutil.rmtree(run_dir)
    used = law or run.law
    if used is None:
        raise ConfigError(f"{label}: the run names no law (its spec's method)")
    bar = Progress(run.rules.max_iterations, label, enabled=progress)
    session = Session(
        run.plant, run.controller, used, run.desired, rules=run.rules, out_dir=run_dir, q0=run.q0,
        on_iteration=lambda row: bar.update(int(row["iteration"]) + 1), first_reference=start,  # type: ignore[call-overload]
        observers=report.observers(),
    )  # fmt: skip
    run_dir.mkdir(parents=True)
    run.spec.write(run_dir, note)
    result = session.run()
    bar.close()
    return LearningRun(label, result.rows, run_dir, used.settings(), result.stop_reason)
