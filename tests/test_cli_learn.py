"""``ilckit learn`` and ``ilckit check``: contracts of the command line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ilckit import cli


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_check_irlc_json_contract(capsys) -> None:
    code, out, _ = run(capsys, "check", "irlc", "--robot", "panda", "--json", "--every", "50")
    assert code == 0
    summary = json.loads(out, parse_constant=lambda word: pytest.fail(f"not standard JSON: {word}"))
    assert summary["margin_20_min"]["whole"] is None  # undefined for the mixed-unit 6x6 check: null, not NaN
    assert summary["plant"]["name"] == "calibrated"  # the default plant's Cartesian inertia beside the nominal's
    _, out, _ = run(capsys, "check", "irlc", "--json", "--every", "50", "--mismatch", "none")
    assert "plant" not in json.loads(out)
    assert summary["satisfied"] is True and 0.5 < summary["beta_max"] < 2.0
    for key in ("g_edot_min", "g_e_min", "margin_20_min"):
        assert set(summary[key]) == {"translation", "rotation", "whole"}
    code, out, _ = run(capsys, "check", "irlc", "--robot", "panda", "--json", "--beta", "2.5", "--every", "50")
    assert json.loads(out)["satisfied"] is False


def test_check_irlc_with_upsilon_equals_r(capsys) -> None:
    """Upsilon = K - R D with the paper's R gives the same report as R."""
    _, by_r, _ = run(capsys, "check", "irlc", "--json", "--every", "100")
    _, by_u, _ = run(capsys, "check", "irlc", "--json", "--every", "100", "--upsilon", "25,25,25,5.8,5.8,5.8")
    a, b = json.loads(by_r), json.loads(by_u)
    assert a["beta_max"] == pytest.approx(b["beta_max"], rel=1e-9)


def test_check_ilc_json_contract(capsys) -> None:
    code, out, _ = run(capsys, "check", "ilc", "--json")
    summary = json.loads(out)
    assert code == 0 and summary["satisfied"] is True and len(summary["margins"]) == 6
    assert summary["worst_margin"] == pytest.approx(min(summary["margins"]))


@pytest.mark.parametrize("law", ["ctrl-ilc", "cmd-ilc"])
def test_check_joint_ilc_json(capsys, law: str) -> None:
    code, out, _ = run(capsys, "check", "ilc", "--law", law, "--json")
    summary = json.loads(out)
    assert code == 0 and summary["satisfied"] is True and len(summary["zoh"]) == 6
    assert max(summary["zoh"]) < 0.2


@pytest.mark.parametrize(
    ("argv", "field"),
    [
        (["check", "irlc", "--beta", "0"], "beta"),
        (["check", "irlc", "--beta", "-1"], "beta"),
        (["check", "irlc", "--R", "1,1,-1,1,1,1"], "R"),
        (["check", "irlc", "--R", "1,1"], "--R has 2 values"),
        (["check", "irlc", "--R", "1", "--upsilon", "1"], "not both"),
        (["check", "irlc", "--upsilon", "200"], "Upsilon"),
        (["check", "ilc", "--wn", "-1"], "--wn"),
        (["learn", "--method", "irlc", "--out", "{tmp}/r", "--beta", "0"], "beta"),
        (["learn", "--method", "ctrl-ilc", "--out", "{tmp}/r"], "does not apply"),
        (["learn", "--robot", "ra605", "--method", "irlc", "--out", "{tmp}/r"], "does not apply"),
        (["learn", "--method", "irlc", "--out", "{tmp}/r", "--iterations", "0"], "iterations"),
        (["learn", "--method", "irlc", "--out", "{tmp}/r", "--stiffness", "1,2"], "stiffness"),
    ],
)
def test_bad_learning_input_fails_before_simulating(capsys, tmp_path, argv: list[str], field: str) -> None:
    code, out, err = run(capsys, *[a.format(tmp=tmp_path) for a in argv])
    assert code == 2 and "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ilckit: error:") and field in lines[0]
    assert not (tmp_path / "r" / "trial_000.npz").exists()


def test_learn_irlc_writes_run_directory_and_resumes(capsys, tmp_path) -> None:
    out_dir = tmp_path / "run"
    code, out, _ = run(
        capsys, "learn", "--method", "irlc", "--iterations", "2", "--duration", "2.5", "--out", str(out_dir), "--quiet"
    )
    assert code == 0 and "stopped: max_iterations" in out
    rows = [json.loads(line) for line in (out_dir / "summary.jsonl").read_text().splitlines()]
    assert [r["iteration"] for r in rows] == [0, 1] and rows[1]["dV"] < 0
    assert (out_dir / "learning.png").stat().st_size > 10_000
    code, _, err = run(
        capsys, "learn", "--method", "irlc", "--iterations", "2", "--duration", "2.5", "--out", str(out_dir)
    )
    assert code == 2 and "--resume" in err
    code, _, _ = run(
        capsys,
        "learn",
        "--method",
        "irlc",
        "--iterations",
        "3",
        "--duration",
        "2.5",
        "--out",
        str(out_dir),
        "--resume",
        "--quiet",
    )
    assert code == 0 and len((out_dir / "summary.jsonl").read_text().splitlines()) == 3


@pytest.mark.parametrize("method", ["ctrl-ilc", "cmd-ilc", "p-ilc", "norm-optimal"])
def test_learn_joint_methods_reduce_the_error(capsys, tmp_path, method: str) -> None:
    """On the estimate plant, whose error is mostly repetitive (the calibrated plant's is mostly noise)."""
    out_dir = tmp_path / method
    argv = ["learn", "--robot", "ra605", "--dob", "--method", method, "--iterations", "3", "--duration", "2"]
    argv += ["--plant", "estimate"]
    code, _, err = run(
        capsys, *argv, "--out", str(out_dir), "--quiet", *(["--gain", "0.3"] if method == "p-ilc" else [])
    )
    assert code == 0, err
    rows = [json.loads(line) for line in (out_dir / "summary.jsonl").read_text().splitlines()]
    norms = np.array([r["error_norm"] for r in rows])
    assert norms[-1] < norms[0]


@pytest.mark.parametrize("argv", [["check", "irlc", "--help"], ["learn", "--help"]])
def test_the_help_states_the_papers_r_from_the_preset(argv, capsys) -> None:
    """The help restates the default R (kept out of the CLI's start-up imports): it must be the preset's."""
    from ilckit.learning.irlc import PAPER_SETTINGS

    with pytest.raises(SystemExit):
        cli.main(argv)
    text = " ".join(capsys.readouterr().out.split())
    r_gain = PAPER_SETTINGS["r_gain"]
    assert f"(default the paper's {r_gain[0]:g} / {r_gain[3]:g})" in text  # type: ignore[index]
