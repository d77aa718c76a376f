"""One way to build a run: the registries, the run specification, ``run.toml`` and its rerun.

A toy law and a toy scenario are registered from this module alone (no other file touched)
and run through ``ilckit learn``; a run's ``run.toml`` reruns it to the same V; the README's
Python quick start and its command line give the same trial; the command line imports
neither the simulator package nor the controllers.
"""

from __future__ import annotations

import ast
import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest

from ilckit import cli
from ilckit.errors import ConfigError
from ilckit.learning.base import Correction, LearningLaw, reference_through
from ilckit.learning.laws import LAWS, Gains, LawEntry, build_law, names
from ilckit.registry import Option, resolve
from ilckit.scenarios.registry import SCENARIOS, ScenarioEntry
from ilckit.spec import RunSpec
from ilckit.trial import Trial

ROOT = Path(__file__).resolve().parents[1]


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def rows(folder: Path) -> list[dict[str, object]]:
    return [json.loads(line) for line in (folder / "summary.jsonl").read_text().splitlines()]


class HalfStep(LearningLaw):
    """A toy law: the reference moves ``fraction`` of the way to cancel the position error (a test's own)."""

    name = "half-step"

    def __init__(self, fraction: float = 0.5) -> None:
        self.fraction = fraction

    def settings(self) -> dict[str, object]:
        return {"method": self.name, "fraction": self.fraction}

    def update(self, trial: Trial) -> Correction:
        poses = np.array(trial["cmd_pose"])
        step = self.fraction * (trial["ref_pose"][:, :3] - trial["pose"][:, :3])
        poses[:, :3] += step
        new = reference_through(trial.t, poses, np.zeros((len(trial.t), 6)))
        return Correction(new, np.hstack([step, np.zeros_like(step)]), "reference", {})


@pytest.fixture
def toy_law():
    entry = LawEntry(
        "half-step", "a test's toy law", ("cartesian",), (Option("fraction", "float", 0.5, "", "share of the error"),),
        lambda options, gains: HalfStep(**options), HalfStep,
    )  # fmt: skip
    LAWS.add(entry)
    yield entry
    LAWS.remove("half-step")


@pytest.fixture
def toy_scenario():
    """A toy scenario: the Panda's point-to-point reference on the nominal model, success below 5 mm final error."""

    def build(*, seed, plant, controller, gains, dt, duration, tolerance_mm):  # type: ignore[no-untyped-def]
        from ilckit.assembly import build as build_run
        from ilckit.scenarios.base import Scenario

        made = build_run(RunSpec(robot="panda", plant="nominal", seed=seed, dt=dt, duration=duration or 1.5))

        def success(trial: Trial) -> bool:
            e = trial["ref_pose"][-1, :3] - trial["pose"][-1, :3]
            return bool(1000 * np.linalg.norm(e) < tolerance_mm)

        return Scenario("toy", made.plant, made.controller, made.desired, success, None, {"tolerance_mm": tolerance_mm})

    entry = ScenarioEntry(
        "toy", "a test's toy scenario", "cartesian", "panda",
        (Option("tolerance_mm", "float", 5.0, "mm", "success below this final error"),), build, "half-step", 2,
    )  # fmt: skip
    SCENARIOS.add(entry)
    yield entry
    SCENARIOS.remove("toy")


def test_toy_law_and_scenario_run_through_learn(toy_law, toy_scenario, tmp_path, capsys) -> None:
    """Registered from this module alone: learn takes the law's flag, the scenario's option and its defaults."""
    code, out, err = run(
        capsys, "learn", "--scenario", "toy", "--fraction", "0.4", "--scenario-option", "tolerance_mm=3",
        "--out", str(tmp_path / "toy"), "--quiet", "--no-report",
    )  # fmt: skip
    assert code == 0, err
    done = rows(tmp_path / "toy")
    assert len(done) == 2  # the scenario's own iterations
    spec = RunSpec.load(tmp_path / "toy")
    assert (spec.method, spec.law, spec.scenario_options) == ("half-step", {"fraction": 0.4}, {"tolerance_mm": 3.0})
    # the law did what it says: trial 1's commanded position moved 0.4 of trial 0's error
    t0, t1 = Trial.load(tmp_path / "toy" / "trial_000.npz"), Trial.load(tmp_path / "toy" / "trial_001.npz")
    expected = t0["cmd_pose"][:, :3] + 0.4 * (t0["ref_pose"][:, :3] - t0["pose"][:, :3])
    np.testing.assert_allclose(t1["cmd_pose"][:, :3], expected, atol=1e-12)
    code, _, err = run(capsys, "learn", "--scenario", "toy", "--beta", "1", "--out", str(tmp_path / "x"), "--quiet")
    assert code == 2 and "--beta applies to --method irlc, not to --method half-step" in err


def test_run_toml_reruns_the_run_exactly(tmp_path, capsys) -> None:
    """learn writes run.toml; learn --spec run.toml gives the same V at every iteration (1e-12)."""
    first = tmp_path / "first"
    argv = ["--method", "irlc", "--iterations", "3", "--duration", "2.5", "--R", "2,2,2,0.9,0.9,0.9", "--seed", "3"]
    code, _, err = run(capsys, "learn", *argv, "--out", str(first), "--quiet", "--no-report")
    assert code == 0, err
    spec = RunSpec.load(first / "run.toml")
    assert spec.law == {"R": [2.0, 2.0, 2.0, 0.9, 0.9, 0.9]} and spec.seed == 3 and spec.plant == "calibrated"
    code, _, err = run(capsys, "learn", "--spec", str(first / "run.toml"), "--out", str(tmp_path / "again"), "--quiet",
                       "--no-report")  # fmt: skip
    assert code == 0, err
    v0, v1 = [r["V"] for r in rows(first)], [r["V"] for r in rows(tmp_path / "again")]
    assert len(v0) == 3 and np.allclose(v0, v1, rtol=0, atol=1e-12)
    assert (tmp_path / "again" / "run.toml").read_text() == (first / "run.toml").read_text()
    code, _, err = run(capsys, "learn", "--spec", str(first), "--seed", "4", "--out", str(tmp_path / "no"), "--quiet")
    assert code == 2 and "--seed would change it" in err


def test_spec_round_trips_and_refuses_unknown_keys(tmp_path) -> None:
    spec = RunSpec(robot="ra605", plant="typical", seed=2, method="ctrl-ilc", law={"lead": 0}, gains={"dob": True})
    file = tmp_path / "run.toml"
    file.write_text(spec.to_toml())
    assert RunSpec.load(file) == spec
    file.write_text("bogus = 1\n" + spec.to_toml())
    with pytest.raises(ConfigError, match="unknown key.*bogus"):
        RunSpec.load(file)
    with pytest.raises(ConfigError, match="--spec .*does not exist"):
        RunSpec.load(tmp_path / "missing.toml")


def test_build_law_is_the_laws_own_constructor() -> None:
    """build_law with no options equals the law built by hand with its defaults (and the paper's R for IRLC)."""
    from ilckit.learning import IRLC, JointILC

    k, d = (150.0,) * 3 + (15.0,) * 3, (50.0,) * 3 + (5.0,) * 3
    by_name = build_law("irlc", {"beta": 0.3}, Gains("cartesian", 6, stiffness=k, damping=d))
    by_hand = IRLC(k, d, 0.3, (2.5, 2.5, 2.5, 0.92, 0.92, 0.92))
    assert by_name.settings() == by_hand.settings()
    kp, kd = (3600.0,) * 6, (120.0,) * 6
    by_name = build_law("cmd-ilc", {"q_cutoff": [10.0]}, Gains("joint", 6, 1e-3, kp=kp, kd=kd))
    assert by_name.settings() == JointILC(kp, kd, 1e-3, kind="command", q_cutoff_hz=[10.0] * 6).settings()
    assert set(names("joint")) == {"ctrl-ilc", "cmd-ilc", "p-ilc", "pd-ilc", "norm-optimal"}
    with pytest.raises(ConfigError, match="--method irlc does not apply to a joint-space controller"):
        build_law("irlc", {}, Gains("joint", 6, kp=kp, kd=kd))
    with pytest.raises(ConfigError, match="unknown option.*gamma"):
        build_law("irlc", {"gamma": 1.0}, Gains("cartesian", 6, stiffness=k, damping=d))
    with pytest.raises(ConfigError, match="beta = 'x': give one finite number"):
        resolve(LAWS["irlc"].options, {"beta": "x"}, 6, "t")


def test_learn_help_lists_every_registered_law_and_its_options(capsys) -> None:
    with pytest.raises(SystemExit):
        cli.main(["learn", "--help"])
    text = re.sub(r"\s+", " ", capsys.readouterr()[0])
    for entry in LAWS.entries():
        assert entry.name in text
        for option in entry.options:
            assert option.cli_flag in text, option.cli_flag


def test_readme_quick_start_equals_the_command_line(tmp_path, capsys, monkeypatch) -> None:
    """The README's Python quick start and ``ilckit simulate --robot ra605 --dob --mismatch typical``: one trial."""
    text = (ROOT / "README.md").read_text()
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)  # type: ignore[union-attr]
    assert "typical_mismatch" in code and "run_trial" in code
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})  # noqa: S102 - the README's own snippet
    capsys.readouterr()
    python = Trial.load(tmp_path / "ra605.npz")
    code_, _, err = run(capsys, "simulate", "--robot", "ra605", "--dob", "--mismatch", "typical", "--out",
                        str(tmp_path / "cli.npz"), "--quiet")  # fmt: skip
    assert code_ == 0, err
    command = Trial.load(tmp_path / "cli.npz")
    for name in ("q", "q_des", "tau"):
        np.testing.assert_allclose(command[name], python[name], rtol=0, atol=1e-12)


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return out


#: Issue 23 is open here: ``calibrate`` and ``reproduce`` still read the named plants from ``ilckit.sim.plants``
#: (to move with the plant registry out of ``ilckit.sim``); every other command is held to the rule.
NOT_YET = {"calibrate.py": {"ilckit.sim.plants"}, "reproduce.py": {"ilckit.sim.plants"}}


def test_the_command_line_imports_neither_the_simulator_nor_the_controllers() -> None:
    """ilckit.cli turns flags into a spec: no module of it imports ilckit.sim or ilckit.control."""
    for path in sorted((ROOT / "src" / "ilckit" / "cli").glob("*.py")):
        found = {m for m in _imports(path) if m.split(".")[:2] in (["ilckit", "sim"], ["ilckit", "control"])}
        assert found == NOT_YET.get(path.name, set()), f"{path.name} imports {sorted(found)}"


def test_registry_option_kinds() -> None:
    beta = Option("beta", "float", 0.5, "", "gain")
    assert beta.parse("0.25") == 0.25 and beta.cli_flag == "--beta"
    with pytest.raises(ConfigError, match="--beta '1,2': give one finite number"):
        beta.parse("1,2")
    cut = Option("q_cutoff", "per_dof", None, "Hz", "cut-offs", optional=True)
    assert cut.parse("none") == "none" and cut.coerce([3.0], 4) == (3.0,) * 4
    with pytest.raises(ConfigError, match="give 1 or 4 finite numbers"):
        cut.coerce([1.0, 2.0], 4)
    lead = Option("lead", "int", 1, "samples", "lead")
    with pytest.raises(ConfigError, match="give one integer"):
        lead.parse("1.5")
    assert dataclasses.replace(lead, flag="--ahead").cli_flag == "--ahead"


def test_the_readme_names_every_registered_law_and_scenario() -> None:
    """The README's method table and its list of learn's scenarios are the registries' names, no more, no fewer."""
    text = (ROOT / "README.md").read_text()
    table = text[text.index("| method | paper | what it learns |") :].split("\n\n")[0]
    first_column = [line.split("|")[1] for line in table.splitlines()[2:]]
    assert sorted(n for cell in first_column for n in re.findall(r"`([^`]+)`", cell)) == sorted(LAWS.names())
    listed = re.search(r"`learn --scenario NAME` runs\s+a paper's task \(([^)]*)\)", text)
    assert listed is not None
    assert re.findall(r"`([^`]+)`", listed.group(1)) == list(SCENARIOS.names())
