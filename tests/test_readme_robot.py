"""The README's "Learning on your robot" commands run as written against the shipped example logs."""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

import numpy as np
import pytest

from ilckit import cli
from ilckit.io.csv_log import read_cartesian_log

ROOT = Path(__file__).resolve().parent.parent
SECTION = ROOT.joinpath("README.md").read_text().split("## Learning on your robot")[1].split("\n## ")[0]


def blocks(fence: str) -> list[str]:
    return re.findall(rf"```{fence}\n(.*?)```", SECTION, flags=re.S)


def test_the_walkthrough_runs_as_written(tmp_path, monkeypatch, capsys) -> None:
    (tmp_path / "examples").symlink_to(ROOT / "examples")
    monkeypatch.chdir(tmp_path)
    commands = [line for line in blocks("bash")[0].splitlines() if line.startswith("ilckit ")]
    assert len(commands) == 7
    outputs = {}
    for command in commands:
        argv = shlex.split(command)[1:]
        redirect = argv.index(">") if ">" in argv else None
        capsys.readouterr()
        code = cli.main(argv[:redirect] if redirect else argv)
        out, err = capsys.readouterr()
        assert code == 0, f"{command}\n{err}"
        if redirect:
            Path(argv[redirect + 1]).write_text(out)
        outputs[command] = out
    for name in (
        "next_001.csv",
        "next_001.json",
        "ros/next_001.mcap",
        "ros/next_001.json",
        "ros2/next_001.mcap",
        "next_002.csv",
        "r_001.csv",
    ):
        assert (tmp_path / name).is_file(), name
    # the franka_ros2 bag of trial 0: its state topic found by itself, the same next reference as its CSV
    ros2 = json.loads(next(v for k, v in outputs.items() if "--out ros2/next_001.mcap" in k))
    assert any("franka_ros2's franka_robot_state_broadcaster" in w for w in ros2["warnings"])
    csv = json.loads((tmp_path / "next_001.json").read_text())["summary"]
    assert ros2["V"] == pytest.approx(csv["V"], rel=1e-9) and ros2["conditions"]["from"] == "logged joints"
    # the numbers the README quotes
    step2 = next(v for k, v in outputs.items() if "--out next_001.csv" in k)
    assert "V = 0.2686" in step2 and "hold (beta_max 0.797" in step2
    step4 = json.loads(next(v for k, v in outputs.items() if "--out next_002.csv" in k))
    assert step4["dV"] == pytest.approx(-0.105, abs=5e-4) and step4["conditions"]["satisfied"]
    first = json.loads((tmp_path / "next_001.json").read_text())["summary"]["rms_error"][0]
    assert 1 - step4["rms_error"][0] / first == pytest.approx(0.21, abs=0.005)


def test_trial_1_ran_the_reference_step_2_writes(tmp_path, monkeypatch, capsys) -> None:
    """The shipped logs are consistent: trial 1's cmd_* columns are ilckit update's output on trial 0."""
    monkeypatch.chdir(tmp_path)
    logs = ROOT / "examples" / "logs"
    capsys.readouterr()
    assert cli.main(["init-config", "--method", "irlc"]) == 0
    Path("gains.toml").write_text(capsys.readouterr()[0])
    argv = ["update", "--method", "irlc", "--log", str(logs / "panda_trial_000.csv"), "--config", "gains.toml"]
    assert cli.main([*argv, "--robot", "panda", "--out", "next.csv"]) == 0
    written = np.loadtxt("next.csv", delimiter=",", skiprows=1)
    ran = read_cartesian_log(logs / "panda_trial_001.csv").trial
    np.testing.assert_allclose(ran.t, written[:, 0], atol=1e-12)
    np.testing.assert_allclose(ran["cmd_pose"][:, :3], written[:, 1:4], atol=1e-9)  # the log keeps 12 digits
    # the bag of trial 0 gives the same next reference as its CSV
    assert (
        cli.main([*argv[:4], str(logs / "panda_trial_000.mcap"), *argv[5:], "--robot", "panda", "--out", "b.csv"]) == 0
    )
    np.testing.assert_allclose(np.loadtxt("b.csv", delimiter=",", skiprows=1)[:, 1:4], written[:, 1:4], atol=1e-9)


def test_the_example_log_in_the_readme_parses(tmp_path) -> None:
    (example,) = blocks("csv")
    (tmp_path / "log.csv").write_text(example)
    trial = read_cartesian_log(tmp_path / "log.csv").trial
    assert len(trial.t) == 2 and trial.metadata["has_cmd"]


def test_the_ql_walkthrough_runs_as_written(tmp_path, monkeypatch, capsys) -> None:
    """identify trial 0 into the gains file, name the paper's G_c for the flagged DOFs, update: as the README says."""
    (tmp_path / "examples").symlink_to(ROOT / "examples")
    monkeypatch.chdir(tmp_path)
    block = next(b for b in blocks("bash") if "ilckit identify" in b)
    lines = [line for line in block.splitlines() if line and not line.startswith("#")]
    assert [line.split()[0] for line in lines] == ["ilckit", "ilckit", "ilckit", "sed", "ilckit"]
    outputs = []
    for line in lines:
        argv = shlex.split(line.split("  #")[0])
        if argv[0] == "sed":  # sed -i 's/OLD/NEW/' FILE, done here
            _, old, new, _ = argv[2].split("/")
            Path(argv[3]).write_text(re.sub(old, new, Path(argv[3]).read_text(), flags=re.M))
            continue
        redirect = argv.index(">") if ">" in argv else None
        capsys.readouterr()
        code = cli.main(argv[1:redirect] if redirect else argv[1:])
        out, err = capsys.readouterr()
        assert code == 0, f"{line}\n{err}"
        if redirect:
            Path(argv[redirect + 1]).write_text(out)
        outputs.append(out)
    identified = json.loads(outputs[2])
    flagged = [row["dof"] for row in identified["fits"] if row["flagged"]]
    assert flagged == ["x", "rx", "ry", "rz"]  # what the README's comment says
    assert "paper's G_c stands in for the flagged or unexcited fits of x, rx, ry, rz" in outputs[3]
    assert (tmp_path / "next_ql.csv").is_file() and "[ilc.identified]" in (tmp_path / "ql.toml").read_text()
