"""One way to build a run: the registries, the run specification, ``run.toml`` and its rerun.

A toy law and a toy scenario are registered from this module alone (no other file touched)
and run through ``ilckit learn``; a run's ``run.toml`` reruns it to the same V; the README's
Python quick start and its command line give the same trial; the command line imports
neither the simulator package nor the controllers.
"""

from __future__ import annotations

import ast
import csv
import dataclasses
import functools
import json
import re
from pathlib import Path

import numpy as np
import pytest

import ilckit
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


def _half_step(options: dict[str, object], gains: Gains) -> HalfStep:
    return HalfStep(**options)  # type: ignore[arg-type]


def _toy_success(tolerance_mm: float):  # type: ignore[no-untyped-def]
    return functools.partial(_final_error_below, tolerance_mm)


def _final_error_below(tolerance_mm: float, trial: Trial) -> bool:
    e = trial["ref_pose"][-1, :3] - trial["pose"][-1, :3]
    return bool(1000 * np.linalg.norm(e) < tolerance_mm)


def _toy_build(*, seed, plant, controller, gains, dt, duration, tolerance_mm):  # type: ignore[no-untyped-def]
    """A toy scenario: the Panda's point-to-point reference on the nominal model, success below a final error."""
    from ilckit.assembly import build as build_run
    from ilckit.scenarios.base import Scenario

    made = build_run(RunSpec(robot="panda", plant="nominal", seed=seed, dt=dt, duration=duration or 1.5))
    success = _toy_success(tolerance_mm)
    return Scenario("toy", made.plant, made.controller, made.desired, success, None, {"tolerance_mm": tolerance_mm})


#: Module-level, so a sweep's worker processes take them too (they are registered there from the sweep's process).
TOY_LAW = LawEntry(
    "half-step", "a test's toy law", ("cartesian",), (Option("fraction", "float", 0.5, "", "share of the error"),),
    _half_step, HalfStep,
)  # fmt: skip
TOY_SCENARIO = ScenarioEntry(
    "toy", "a test's toy scenario", "cartesian", "panda",
    (Option("tolerance_mm", "float", 5.0, "mm", "success below this final error", low=0.0),),
    _toy_build, "half-step", 2,
)  # fmt: skip


@pytest.fixture
def toy_law():
    LAWS.add(TOY_LAW)
    yield TOY_LAW
    LAWS.remove("half-step")


@pytest.fixture
def toy_scenario():
    SCENARIOS.add(TOY_SCENARIO)
    yield TOY_SCENARIO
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
    spec = RunSpec.load(tmp_path / "toy")  # every setting recorded, given or default
    assert (spec.method, spec.law, spec.scenario_options) == ("half-step", {"fraction": 0.4}, {"tolerance_mm": 3.0})
    assert (spec.robot, spec.plant, spec.controller, spec.iterations) == ("panda", None, "impedance", 2)  # its plant
    # the law did what it says: trial 1's commanded position moved 0.4 of trial 0's error
    t0, t1 = Trial.load(tmp_path / "toy" / "trial_000.npz"), Trial.load(tmp_path / "toy" / "trial_001.npz")
    expected = t0["cmd_pose"][:, :3] + 0.4 * (t0["ref_pose"][:, :3] - t0["pose"][:, :3])
    np.testing.assert_allclose(t1["cmd_pose"][:, :3], expected, atol=1e-12)
    code, _, err = run(capsys, "learn", "--scenario", "toy", "--beta", "1", "--out", str(tmp_path / "x"), "--quiet")
    assert code == 2 and "--beta applies to --method irlc, not to --method half-step" in err


def test_toy_law_and_scenario_run_through_sweep(toy_law, toy_scenario, tmp_path, capsys) -> None:
    """The toy scenario's option and the toy law's are the sweep's axes; its workers run them."""
    out = tmp_path / "sweep"
    code, text, err = run(
        capsys, "sweep", "--scenario", "toy", "--grid", "fraction=0.2,0.8", "tolerance_mm=1000", "--workers", "2",
        "--out", str(out), "--quiet",
    )  # fmt: skip
    assert code == 0, err
    rows_ = list(csv.DictReader((out / "results.csv").open()))
    assert [float(r["fraction"]) for r in rows_] == [0.2, 0.8] and all(r["successes"] == "xx" for r in rows_)
    finals = [float(r["final_error_mm"]) for r in rows_]
    assert finals[1] < finals[0]  # a larger share of the error corrected: a smaller final error after one update
    code, _, err = run(capsys, "sweep", "--scenario", "toy", "--grid", "beta=0.1,0.2", "--out", str(tmp_path / "x"))
    assert code == 2 and "sweepable: tolerance_mm, fraction, seed" in err
    # another law of the scenario's space: its options are the axes
    code, _, err = run(capsys, "sweep", "--scenario", "toy", "--method", "p-ilc", "--grid", "fraction=0.5",
                       "--out", str(tmp_path / "y"))  # fmt: skip
    assert code == 2 and "sweepable: tolerance_mm, lead, seed" in err
    code, _, err = run(capsys, "sweep", "--scenario", "toy", "--method", "p-ilc", "--grid", "lead=0,1",
                       "--iterations", "1", "--workers", "1", "--out", str(tmp_path / "z"), "--quiet")  # fmt: skip
    assert code == 0, err
    # sweep --help lists the toy scenario's axes from its declaration, units and help included
    from ilckit.cli import build_parser

    sweep_help = build_parser()._subparsers._group_actions[0].choices["sweep"].format_help()  # type: ignore[union-attr]
    assert "toy (its own law):" in sweep_help and "share of the error" in sweep_help
    assert "tolerance_mm [mm]" in sweep_help


def test_run_toml_reruns_the_run_exactly(tmp_path, capsys) -> None:
    """learn writes run.toml; learn --spec run.toml gives the same V at every iteration (1e-12)."""
    first = tmp_path / "first"
    argv = ["--method", "irlc", "--iterations", "3", "--duration", "2.5", "--R", "2,2,2,0.9,0.9,0.9", "--seed", "3"]
    code, _, err = run(capsys, "learn", *argv, "--out", str(first), "--quiet", "--no-report")
    assert code == 0, err
    spec = RunSpec.load(first / "run.toml")  # the law's every setting recorded, given or default
    assert spec.law["R"] == [2.0, 2.0, 2.0, 0.9, 0.9, 0.9] and spec.law["beta"] == 0.5 and spec.law["leak"] == 0.5
    assert (spec.seed, spec.plant, spec.duration) == (3, "calibrated", 2.5)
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
    with pytest.raises(ConfigError, match=re.escape("beta (--beta) = 'x': give one finite number")):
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


def test_the_command_line_imports_neither_the_simulator_nor_the_controllers() -> None:
    """ilckit.cli turns flags into a spec: no module of it imports ilckit.sim or ilckit.control."""
    for path in sorted((ROOT / "src" / "ilckit" / "cli").glob("*.py")):
        found = {m for m in _imports(path) if m.split(".")[:2] in (["ilckit", "sim"], ["ilckit", "control"])}
        assert found == set(), f"{path.name} imports {sorted(found)}"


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


def test_resume_and_spec_take_the_stop_rules_and_refuse_the_rest(tmp_path, capsys) -> None:
    """--resume continues a run given again with its settings (spelled out or not, tuples or lists) and new stop
    rules; --spec takes the stop rules only, a typed flag equal to its default included."""
    out = tmp_path / "r"
    argv = ["learn", "--method", "irlc", "--duration", "2", "--collision-force", "20,20,20,25,25,25", "--out", str(out),
            "--quiet", "--no-report"]  # fmt: skip
    assert run(capsys, *argv, "--iterations", "1")[0] == 0
    code, _, err = run(capsys, *argv, "--iterations", "2", "--beta", "0.5", "--tolerance", "1e-9", "--resume")
    assert code == 0, err
    assert len(rows(out)) == 2
    code, _, err = run(capsys, *argv, "--iterations", "3", "--beta", "0.4", "--resume")
    assert code == 2 and "another run's" in err
    code, _, err = run(capsys, "learn", "--spec", str(out), "--seed", "0", "--out", str(tmp_path / "s"), "--quiet")
    assert code == 2 and "--seed would change it" in err  # 0 is the default, typed all the same
    code, _, err = run(capsys, "learn", "--spec", str(out), "--iterations", "1", "--out", str(tmp_path / "s"),
                       "--quiet", "--no-report")  # fmt: skip
    assert code == 0, err
    again = rows(tmp_path / "s")
    assert len(again) == 1 and again[0]["V"] == pytest.approx(rows(out)[0]["V"], abs=1e-12)


@pytest.mark.parametrize(
    ("line", "words"),
    [
        ('stop_step = "x"', "stop_step (--stop-step) = 'x': give a list of finite numbers"),
        ('tolerance = "x"', "tolerance (--tolerance) = 'x': give a number"),
        ("robot = 5", "robot (--robot) = 5: give a string"),
        ("iterations = 2.5", "iterations (--iterations) = 2.5: give an integer"),
        ('stop_at_reflex = "no"', "stop_at_reflex (--stop-at-reflex) = 'no': give true or false"),
        ('law = "beta"', "law (--law) = 'beta': give a [table]"),
    ],
)
def test_a_hand_edited_spec_is_refused_naming_the_key(tmp_path, line: str, words: str) -> None:
    file = tmp_path / "run.toml"
    file.write_text(line + "\n")
    with pytest.raises(ConfigError, match=re.escape(words)):
        RunSpec.load(file)


def test_a_spec_without_a_method_is_refused_before_anything_is_written(tmp_path, capsys) -> None:
    (tmp_path / "run.toml").write_text('robot = "panda"\n')
    code, _, err = run(capsys, "learn", "--spec", str(tmp_path / "run.toml"), "--out", str(tmp_path / "o"), "--quiet")
    assert code == 2 and "names no method" in err and not (tmp_path / "o").exists()


def test_run_toml_keeps_files_as_absolute_paths(tmp_path, capsys, monkeypatch) -> None:
    """A CSV reference given relative to the working folder reruns from another folder."""
    from ilckit.references import sinusoid_mixture
    from ilckit.robots import get_robot

    (tmp_path / "a").mkdir()
    monkeypatch.chdir(tmp_path / "a")
    ref = sinusoid_mixture(get_robot("ra605").q_home, 1.5, 1e-3)
    header = "t," + ",".join(f"q{j}" for j in range(1, 7))
    np.savetxt("ref.csv", np.column_stack([ref.t, ref.q]), delimiter=",", header=header, comments="")
    code, _, err = run(capsys, "learn", "--robot", "ra605", "--method", "ctrl-ilc", "--reference", "ref.csv",
                       "--iterations", "1", "--out", "run", "--quiet", "--no-report")  # fmt: skip
    assert code == 0, err
    spec = RunSpec.load("run")
    assert spec.reference == str(tmp_path / "a" / "ref.csv")
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, "learn", "--spec", "a/run", "--out", "b", "--quiet", "--no-report")
    assert code == 0, err


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--scenario", "joint-tracking", "--stop-at-reflex"], "--stop-at-reflex: scenario joint-tracking's robot"),
        (["--scenario", "peg-in-hole", "--collision-force", "30,30,30,30,30,30"], "its Panda keeps franka_ros's"),
        (["--scenario", "peg-in-hole", "--bandwidth", "30"], "--bandwidth does not apply to --controller impedance"),
        (["--scenario", "joint-tracking", "--dob"], "--scenario-option dob=false"),
        (["--scenario", "peg-in-hole", "--scenario-option", "clearance=0.75"], "in (0, 0.01] [m]"),
        (["--scenario", "peg-in-hole", "--duration", "3"], "--duration: scenario peg-in-hole"),
        (["--scenario", "peg-in-hole", "--reference", "sinusoids"], "--scenario peg-in-hole and --reference"),
        (["--method", "irlc", "--R", "1,2"], "R (--R) = [1.0, 2.0]: give 1 or 6 finite numbers"),
        (["--method", "irlc", "--stop-step", "1,2"], "--stop-step has 2 values"),
        (["--lock", "a=1", "--method", "irlc"], "--lock apply to a URDF robot, not to built-in 'panda'"),
        (["--method", "p-ilc", "--target", "offset"], "--target offset"),
    ],
)
def test_a_scenario_or_law_setting_that_does_not_apply_is_refused_naming_its_flag(
    argv: list[str], words: str, tmp_path, capsys
) -> None:
    code, _, err = run(capsys, "learn", *argv, "--out", str(tmp_path / "o"), "--quiet", "--no-report")
    assert code == 2 and words in err, err
    assert len(err.strip().splitlines()) == 1


def test_toy_law_through_init_config_and_update(toy_law, tmp_path, capsys) -> None:
    """init-config writes the toy law's template from its declaration; update runs it on a real-layout log."""
    import tomllib

    from ilckit.io.csv_log import write_cartesian_log

    assert cli.main(["init-config", "--method", "half-step"]) == 0
    text = capsys.readouterr()[0]
    config = tomllib.loads(text)
    assert config["law"] == {"fraction": 0.5} and "share of the error" in text
    (tmp_path / "gains.toml").write_text(text.replace("fraction = 0.5", "fraction = 0.25"))
    made = ilckit.build(RunSpec(plant="nominal", duration=1.5))
    trial = ilckit.run_trial(made.plant, made.controller, made.desired, progress=False)
    log = write_cartesian_log(trial, tmp_path / "trial0.csv")
    out = tmp_path / "next.csv"
    code = cli.main(["update", "--method", "half-step", "--log", str(log), "--config", str(tmp_path / "gains.toml"),
                     "--out", str(out), "--json"])  # fmt: skip
    assert code == 0, capsys.readouterr()[1]
    written = np.loadtxt(out, delimiter=",", skiprows=1)
    expected = trial["cmd_pose"][:, :3] + 0.25 * (trial["ref_pose"][:, :3] - trial["pose"][:, :3])
    np.testing.assert_allclose(written[:, 1:4], expected, atol=1e-9)  # the log's precision
    code = cli.main(["update", "--method", "half-step", "--log", str(log), "--config", str(tmp_path / "gains.toml"),
                     "--out", str(tmp_path / "f.csv"), "--filter", "5"])  # fmt: skip
    assert code == 2 and "--filter applies to --method irlc, not to half-step" in capsys.readouterr()[1]


def test_every_controller_option_is_a_flag_and_nothing_else_reaches_a_controller(capsys, tmp_path) -> None:
    """The set-up flags of a controller are its declared options; a setting another controller declares is refused."""
    from ilckit.controllers import CONTROLLERS

    with pytest.raises(SystemExit):
        cli.main(["simulate", "--help"])
    text = re.sub(r"\s+", " ", capsys.readouterr()[0])
    for entry in CONTROLLERS.values():
        for option in entry.options:
            assert option.cli_flag in text
    with pytest.raises(ConfigError, match="--nullspace-stiffness does not apply to --controller impedance"):
        ilckit.build(RunSpec(gains={"nullspace_stiffness": 1.0}))
    with pytest.raises(ConfigError, match="--bandwidth does not apply to --controller franka_ros"):
        ilckit.build(RunSpec(controller="franka_ros", gains={"bandwidth": [30.0]}))
    with pytest.raises(ConfigError, match=re.escape("dob (--dob) = 'false': give true or false")):
        ilckit.build(RunSpec(robot="ra605", gains={"dob": "false"}))  # a hand-edited run.toml
    with pytest.raises(ConfigError, match=re.escape("stiffness (--stiffness) = '150': give 1 or n (one per DOF)")):
        ilckit.build(RunSpec(gains={"stiffness": "150"}))
    run_ = ilckit.build(RunSpec(robot="ra605", gains={"dob": True, "bandwidth": [50.0]}, duration=1.5))
    assert run_.controller.dob is not None and np.allclose(run_.controller.kp, 2500.0)


def test_a_reproduction_run_holds_its_spec_and_learn_reruns_it(tmp_path, capsys) -> None:
    """A reproduction's run directory keeps run.toml (its divergence guard included); learn --spec gives its V."""
    from ilckit.papers.runs import DIVERGENCE_FACTOR, DIVERGENCE_FORCE, learning_spec, run_learning

    spec = learning_spec("peg-in-hole", plant="calibrated", seed=1, iterations=2, law={"beta": 0.4})
    first = run_learning(ilckit.build(spec), tmp_path / "repro", label="repro", progress=False)
    kept = RunSpec.load(tmp_path / "repro")
    assert (kept.divergence_factor, kept.max_contact_force, kept.law["beta"]) == (
        DIVERGENCE_FACTOR,
        DIVERGENCE_FORCE,
        0.4,
    )
    code, _, err = run(capsys, "learn", "--spec", str(tmp_path / "repro"), "--out", str(tmp_path / "again"), "--quiet",
                       "--no-report")  # fmt: skip
    assert code == 0, err
    assert np.allclose([r["V"] for r in first.rows], [r["V"] for r in rows(tmp_path / "again")], rtol=0, atol=1e-12)


def test_the_readme_names_every_registered_robot_and_controller() -> None:
    """The README's robot table and its --controller list are the registries' names."""
    from ilckit.controllers import CONTROLLERS
    from ilckit.robots import BUILTIN

    text = (ROOT / "README.md").read_text()
    table = text[text.index("| robot | source | notes |") :].split("\n\n")[0]
    assert sorted(re.findall(r"^\| `([^`]+)` \|", table, re.M)) == sorted(BUILTIN.names())
    listed = re.search(r"--controller (impedance\|[\w|-]+) ", text)
    assert listed is not None and listed.group(1).split("|") == list(CONTROLLERS)


def test_the_report_reads_the_spec_and_names_the_trajectory(tmp_path, capsys) -> None:
    """The report of a scenario run shows its run.toml and says its conditions are along that scenario's first
    trial, the numbers check irlc --scenario prints."""
    from ilckit.report.data import load_run
    from ilckit.report.page import render_page  # noqa: F401 - the page renders the data below

    out = tmp_path / "peg"
    code, _, err = run(capsys, "learn", "--scenario", "peg-in-hole", "--iterations", "1", "--out", str(out),
                       "--quiet", "--no-video")  # fmt: skip
    assert code == 0, err
    data = load_run(out, "peg")
    assert data["trajectory"] == "scenario peg-in-hole" and data["spec"]["method"] == "irlc"
    assert data["spec"]["law.beta"] == 0.5
    page = (out / "report.html").read_text()
    assert "evaluated along the first trial, every 25th sample of scenario peg-in-hole" in page
    code, text, _ = run(capsys, "check", "irlc", "--scenario", "peg-in-hole", "--json")
    assert json.loads(text)["beta_max"] == pytest.approx(data["conditions"]["beta_max"], abs=1e-12)


def test_log_formats_are_one_table(tmp_path) -> None:
    """Each log format once: recognised by its suffix or folder, its readers named, what it writes."""
    from ilckit.errors import LogError
    from ilckit.io.formats import FORMATS, format_of

    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    (tmp_path / "plain").mkdir()
    assert [format_of(tmp_path / p).name for p in ("a.csv", "a.mcap", "a.bag", "bag")] == [
        "csv", "mcap", "ros1-bag", "rosbag2"
    ]  # fmt: skip
    with pytest.raises(LogError, match="is a directory without metadata.yaml"):
        format_of(tmp_path / "plain")
    with pytest.raises(LogError, match="a mcap log holds no joint trial ilckit reads; give one of csv"):
        FORMATS["mcap"].reader("joint")
    assert {f.suffix for f in FORMATS.entries() if f.writes_reference} == {".csv", ".mcap", ".bag"}
    from ilckit.io.csv_log import read_cartesian_log  # the CSV entry reads what the CSV reader reads

    log = ROOT / "examples" / "logs" / "panda_trial_000.csv"
    by_format, direct = FORMATS["csv"].reader("cartesian")(log, topics=None, desired=None), read_cartesian_log(log)
    for name in ("pose", "cmd_pose", "ref_pose"):
        np.testing.assert_array_equal(by_format.trial[name], direct.trial[name])


def test_a_scenario_without_a_named_plant_refuses_one_and_gains_may_be_arrays(toy_law, toy_scenario) -> None:
    with pytest.raises(ConfigError, match="--plant estimate: scenario toy builds its own plant"):
        ilckit.build(RunSpec(scenario="toy", plant="estimate"))
    run_ = ilckit.build(RunSpec(scenario="peg-in-hole", gains={"stiffness": np.array([300.0] * 3 + [15.0] * 3)}))
    assert run_.controller.stiffness[0] == 300.0  # type: ignore[attr-defined]
