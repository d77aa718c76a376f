"""The learning loop: IRLC on the simulated Panda, stop rules, run directory and resume."""

from __future__ import annotations

import dataclasses
import json
import weakref

import numpy as np
import pytest

from ilckit.control import CartesianImpedance
from ilckit.errors import ConfigError
from ilckit.learning.irlc import IRLC
from ilckit.references import POINT_TO_POINT_DISPLACEMENT, point_to_point
from ilckit.session import Session, StopRules
from ilckit.sim.plant import Plant
from ilckit.sim.typical import typical_mismatch
from ilckit.trial import Trial

R_PAPER = [2.5, 2.5, 2.5, 0.92, 0.92, 0.92]


def reference(panda_model):
    """A 0.18 m minimum-jerk move over 2 s, then 1.8 s at rest (4 s trials)."""
    position, rotation = panda_model.pose(panda_model.robot.q_home)
    return point_to_point(position, rotation, np.array(POINT_TO_POINT_DISPLACEMENT), 4.0, 1e-3, hold=0.2, settle=1.8)


def session(panda, panda_model, out_dir, iterations: int, law=None, **rules) -> Session:
    mismatch = dataclasses.replace(typical_mismatch(panda, 0), torque_noise=0.05, seed=3)
    return Session(
        Plant(panda, mismatch=mismatch),
        CartesianImpedance(panda_model),
        law or IRLC(beta=0.5, r_gain=R_PAPER),
        reference(panda_model),
        rules=StopRules(max_iterations=iterations, **rules),
        out_dir=out_dir,
    )


def test_irlc_decreases_v_and_final_error(panda, panda_model, tmp_path) -> None:
    """Paper's law on the free-space point-to-point move: V falls and Delta V < 0 at each of 6 iterations,
    and the final-pose error after 3 iterations is below a quarter of the first."""
    result = session(panda, panda_model, tmp_path / "run", 7).run()
    rows = result.rows
    assert len(rows) == 7 and result.stop_reason == "max_iterations"
    assert all(row["dV"] < 0 for row in rows[1:])
    assert rows[3]["final_position_error_mm"] < 0.25 * rows[0]["final_position_error_mm"]
    lines = (tmp_path / "run" / "summary.jsonl").read_text().splitlines()
    assert len(lines) == 7 and all((tmp_path / "run" / f"trial_{i:03d}.npz").exists() for i in range(7))


def test_full_error_rate_cuts_the_rms_error(panda, panda_model) -> None:
    """The paper's law barely moves the RMS error of a moving reference; the full-error-rate variant does."""
    paper = session(panda, panda_model, None, 4).run().rows
    full = session(panda, panda_model, None, 4, law=IRLC(beta=0.5, r_gain=R_PAPER, error_rate="full")).run().rows
    assert paper[3]["position_rms_mm"] > 0.7 * paper[0]["position_rms_mm"]
    assert full[3]["position_rms_mm"] < 0.4 * full[0]["position_rms_mm"]


def test_killed_and_resumed_run_equals_uninterrupted(panda, panda_model, tmp_path) -> None:
    whole = session(panda, panda_model, tmp_path / "a", 4).run()
    session(panda, panda_model, tmp_path / "b", 2).run()
    # a kill mid-line: the torn line is dropped and that iteration reruns
    with (tmp_path / "b" / "summary.jsonl").open("a") as handle:
        handle.write('{"iteration": 2, "error_no')
    resumed = session(panda, panda_model, tmp_path / "b", 4).run(resume=True)
    a = [json.loads(line) for line in (tmp_path / "a" / "summary.jsonl").read_text().splitlines()]
    b = [json.loads(line) for line in (tmp_path / "b" / "summary.jsonl").read_text().splitlines()]
    for row in a + b:
        row.pop("stop_reason")
    assert a == b
    assert [r["error_norm"] for r in whole.rows] == [r["error_norm"] for r in resumed.rows]


def test_existing_run_needs_resume(panda, panda_model, tmp_path) -> None:
    session(panda, panda_model, tmp_path / "a", 1).run()
    with pytest.raises(ConfigError, match="resume"):
        session(panda, panda_model, tmp_path / "a", 1).run()


def test_stop_rules(panda, panda_model) -> None:
    assert session(panda, panda_model, None, 5, tolerance=1.0).run().stop_reason == "tolerance"
    done = session(panda, panda_model, None, 5, success=lambda trial: True, stop_on_success=True).run()
    assert done.stop_reason == "success" and len(done.rows) == 1
    diverging = IRLC(beta=20.0, r_gain=R_PAPER)  # far beyond beta_max: the law overshoots
    result = session(panda, panda_model, None, 6, law=diverging, max_step=[0.01] * 6).run()
    assert result.stop_reason.startswith("diverged")
    with pytest.raises(ConfigError, match="max_iterations"):
        StopRules(max_iterations=0)
    with pytest.raises(ConfigError, match="divergence_factor"):
        StopRules(divergence_factor=1.0)


def test_resume_keeps_only_a_consecutive_prefix(panda, panda_model, tmp_path) -> None:
    """A missing trial file in the middle: later rows are dropped and rerun, as if killed there."""
    whole = session(panda, panda_model, tmp_path / "a", 3).run()
    session(panda, panda_model, tmp_path / "b", 3).run()
    (tmp_path / "b" / "trial_001.npz").unlink()
    resumed = session(panda, panda_model, tmp_path / "b", 3).run(resume=True)
    assert [r["iteration"] for r in resumed.rows] == [0, 1, 2]
    assert [r["error_norm"] for r in resumed.rows] == [r["error_norm"] for r in whole.rows]


def test_session_keeps_at_most_two_trials(panda, panda_model, monkeypatch, tmp_path) -> None:
    """Trials alive at once, counted at every Trial created (the only moment the count grows): the one
    just run and the one before, never more, also when a resumed run replays saved trials."""
    live, peak = [0], [0]  # Trial is an unhashable dataclass: count with finalizers, not a WeakSet
    init = Trial.__init__

    def counting_init(self: Trial, *args: object, **kwargs: object) -> None:
        init(self, *args, **kwargs)
        live[0] += 1
        weakref.finalize(self, lambda: live.__setitem__(0, live[0] - 1))
        peak[0] = max(peak[0], live[0])

    monkeypatch.setattr(Trial, "__init__", counting_init)
    position, rotation = panda_model.pose(panda.q_home)
    short = point_to_point(position, rotation, np.array(POINT_TO_POINT_DISPLACEMENT), 0.3, 1e-3, hold=0.05)

    def run(iterations: int, resume: bool = False) -> list[dict[str, object]]:
        law = IRLC(beta=0.5, r_gain=R_PAPER)
        rules = StopRules(max_iterations=iterations)
        plant, controller = Plant(panda), CartesianImpedance(panda_model)
        return Session(plant, controller, law, short, rules=rules, out_dir=tmp_path / "run").run(resume=resume).rows

    rows = run(2) + run(4, resume=True)[2:]
    assert [row["iteration"] for row in rows] == [0, 1, 2, 3]
    assert all("mean_force_change_from_0_N" in row for row in rows[1:])
    assert peak[0] == 2
