"""``ilckit sweep``: grid parsing, rows equal to sessions run directly, resume after a kill, bad inputs, Ray."""

from __future__ import annotations

import csv
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from ilckit import cli
from ilckit.errors import ConfigError
from ilckit.sweep import Axis, ResultsFile, format_value, heatmap_table, parse_grid, parse_row, settings_of

#: 2 cut-offs x 2 plant seeds on the RA605, 1.5 s trials, 2 iterations: about 1 s of simulation in all.
JOINT = ["sweep", "--scenario", "joint-tracking", "--grid", "q_cutoff=10,20", "seed=0:1:2", "--duration", "1.5",
         "--iterations", "2", "--quiet"]  # fmt: skip


def run(capsys, *argv: str) -> tuple[int, str, str]:
    try:
        code = cli.main(list(argv))
    except SystemExit as exc:  # argparse's own errors
        code = int(exc.code)  # type: ignore[arg-type]
    out, err = capsys.readouterr()
    return code, out, err


def read_rows(path) -> list[dict[str, str]]:
    with open(path / "results.csv", newline="") as handle:
        return list(csv.DictReader(handle))


def without_seconds(rows: list[dict[str, str]]) -> list[dict[str, str]]:
    """Rows without the one column that is timing, not result."""
    return [{k: v for k, v in row.items() if k != "seconds"} for row in rows]


@pytest.fixture(scope="module")
def joint_sweep(tmp_path_factory):
    """An uninterrupted joint-tracking sweep with 2 worker processes."""
    out = tmp_path_factory.mktemp("joint") / "sweep"
    assert cli.main([*JOINT, "--workers", "2", "--out", str(out)]) == 0
    return out


# --- grid parsing ---------------------------------------------------------------------------------------------------


def test_range_is_an_inclusive_linspace_and_lists_are_kept() -> None:
    axes = parse_grid(["beta=0.2:1.5:8", "R=1:4:4", "contact_threshold=0,3"], "peg-in-hole")
    assert axes[0].name == "beta" and len(axes[0].values) == 8
    np.testing.assert_allclose(axes[0].values, np.linspace(0.2, 1.5, 8), rtol=5e-12)  # 12 digits: half a unit
    assert axes[0].values[0] == 0.2 and axes[0].values[-1] == 1.5
    assert axes[0].values[1] == 0.385714285714  # 0.2 + 1.3 / 7, 12 significant digits: prints and reads back exactly
    assert axes[1] == Axis("R", (1.0, 2.0, 3.0, 4.0))
    assert axes[2] == Axis("contact_threshold", (0.0, 3.0))


def test_integer_parameters_and_settings_order() -> None:
    lead, seed = parse_grid(["lead=0:1:2", "seed=3,5"], "joint-tracking")
    assert lead.values == (0, 1) and all(isinstance(v, int) for v in lead.values + seed.values)
    settings = settings_of([Axis("beta", (0.5, 1.0)), seed], seed=0)
    assert [(dict(s.parameters)["beta"], s.seed) for s in settings] == [(0.5, 3), (0.5, 5), (1.0, 3), (1.0, 5)]
    assert {s.seed for s in settings_of([Axis("beta", (0.5, 1.0))], seed=7)} == {7}  # no seed axis: --seed


@pytest.mark.parametrize(
    ("item", "message"),
    [
        ("beta", "write NAME=START:STOP:COUNT or NAME=v1,v2,..."),
        ("beta=", "write NAME=START:STOP:COUNT"),
        (
            "gamma=1,2",
            "no parameter 'gamma'; sweepable: beta, R, R_rot, contact_threshold, leak, stiffness, damping, "
            "seed, clearance",
        ),  # fmt: skip
        ("beta=a:1:3", "'a' is not a number"),
        ("beta=nan", "'nan' is not a finite number"),
        ("beta=0.2:1.5", "a range is START:STOP:COUNT"),
        ("beta=0.2:1.5:0", "COUNT '0' must be an integer >= 1"),
        ("beta=0.2:1.5:2.5", "COUNT '2.5' must be an integer >= 1"),
        ("beta=0.2:1.5:1", "COUNT 1 needs START == STOP"),
        ("beta=0:1:3", "beta = 0 is out of range; beta must be > 0"),
        ("leak=0.5,1.5", "leak = 1.5 is out of range; leak must be in [0, 1]"),
        ("clearance=0.5,20", "clearance must be in (0, 10)"),
        ("contact_threshold=-1", "contact_threshold must be >= 0"),
        ("seed=0.5", "seed = 0.5 must be an integer >= 0"),
        ("beta=1,1", "repeats a value"),
    ],
)
def test_bad_grid_items(item: str, message: str) -> None:
    with pytest.raises(ConfigError, match=re.escape(message)):
        parse_grid([item], "peg-in-hole")


def test_bad_grid_names_and_joint_ranges() -> None:
    with pytest.raises(ConfigError, match="names 'beta' twice"):
        parse_grid(["beta=1", "beta=2"], "peg-in-hole")
    with pytest.raises(ConfigError, match="no parameter 'R'; sweepable: q_cutoff, lead, seed"):
        parse_grid(["R=1"], "joint-tracking")
    with pytest.raises(ConfigError, match=re.escape("lead must be an integer in 0..1")):
        parse_grid(["lead=0,2"], "joint-tracking")
    with pytest.raises(ConfigError, match=re.escape("q_cutoff must be in (0, 500)")):  # below Nyquist at 1 kHz
        parse_grid(["q_cutoff=500"], "joint-tracking")
    with pytest.raises(ConfigError, match="no parameter 'clearance'"):  # the snap-fit has no hole
        parse_grid(["clearance=1"], "snap-fit")
    with pytest.raises(ConfigError, match="--grid is empty"):
        parse_grid([], "snap-fit")


# --- results file and heat map ---------------------------------------------------------------------------------------


def test_values_round_trip_exactly_through_the_csv() -> None:
    row = {"beta": 0.1 + 0.2, "seed": 3, "iterations_to_success": None, "diverged": True, "stop_reason": "success"}
    parsed = parse_row({k: format_value(v) for k, v in row.items()})
    assert parsed == row and parsed["beta"] == 0.30000000000000004


def test_results_file_drops_a_cut_line_and_refuses_an_edited_one(tmp_path) -> None:
    path = tmp_path / "results.csv"
    store = ResultsFile(path, ["a", "b"])
    assert store.load() == [] and not path.exists()
    store.append({"a": 1.5, "b": 2})  # the first row writes the header
    assert path.read_text() == "a,b\n1.5,2\n"
    with path.open("a") as handle:
        handle.write("2.5,")  # a kill in the middle of the next row
    assert store.load() == [{"a": "1.5", "b": "2"}]
    assert path.read_text() == "a,b\n1.5,2\n"
    path.write_text("a,b\n1.5,2\n7\n")
    with pytest.raises(ConfigError, match="line 3 has 1 fields, not 2"):
        store.load()
    with pytest.raises(ConfigError, match="has the columns a, b, this sweep writes a, c"):
        ResultsFile(path, ["a", "c"]).load()


def test_heatmap_cells_reduce_over_the_other_axes() -> None:
    """beta x R cells over 2 seeds: lowest or mean of the settings with a value; failures and divergence noted."""
    axes = [Axis("beta", (0.5, 1.0)), Axis("R", (2.0,)), Axis("seed", (0, 1))]

    def row(beta: float, seed: int, first: int | None, error: float, diverged: bool = False) -> dict[str, object]:
        return {"beta": beta, "R": 2.0, "seed": seed, "iterations_to_success": first, "final_error_mm": error,
                "diverged": diverged}  # fmt: skip

    rows = [row(0.5, 0, 3, 10.0), row(0.5, 1, None, 40.0, True), row(1.0, 0, 5, 8.0), row(1.0, 1, 8, 6.0)]
    values, texts = heatmap_table(rows, axes, "iterations_to_success", "best")
    assert values == [[3.0, 5.0]] and texts == [["3 (1/2)\n1/2 diverged", "5"]]
    values, texts = heatmap_table(rows, axes, "iterations_to_success", "mean")
    assert values == [[3.0, 6.5]] and texts[0][1] == "6.5"
    values, _ = heatmap_table(rows, axes, "final_error_mm", "mean")
    assert values == [[25.0, 7.0]]
    values, texts = heatmap_table(rows[:1], axes[:1], "iterations_to_success")  # one axis: one row; beta 1 not run
    assert values[0][0] == 3.0 and np.isnan(values[0][1]) and texts == [["3", "not run"]]


# --- sweeps through the command line ---------------------------------------------------------------------------------


def test_peg_sweep_rows_equal_sessions_run_directly(capsys, tmp_path) -> None:
    """2 x 2 grid (beta x R) on the peg-in-hole, 2 iterations, 2 worker processes: each row equals the same
    setting run in this process through run_learning, exactly (same code, same seeds; tolerance 0)."""
    from ilckit.assembly import build
    from ilckit.learning import IRLC
    from ilckit.papers.runs import learning_spec, run_learning
    from ilckit.scenarios import peg_in_hole

    out = tmp_path / "sweep"
    argv = ["sweep", "--scenario", "peg-in-hole", "--grid", "beta=0.5,1", "R=2:3:2", "--iterations", "2"]
    code, text, _ = run(capsys, *argv, "--workers", "2", "--out", str(out), "--quiet")
    assert code == 0 and "ran 4 of 4 settings (0 already in results.csv) with 2 process worker(s)" in text
    rows = read_rows(out)
    assert [(r["beta"], r["R"], r["seed"]) for r in rows] == [
        ("0.5", "2.0", "0"), ("0.5", "3.0", "0"), ("1.0", "2.0", "0"), ("1.0", "3.0", "0")
    ]  # fmt: skip
    for row in rows:
        scenario = peg_in_hole(seed=0)
        beta, r = float(row["beta"]), float(row["R"])
        # the recommended settings with this beta and translational R: R_rot 0.34, leak above 3 N
        law = IRLC(scenario.controller.stiffness, scenario.controller.damping, beta=beta,
                   r_gain=[r, r, r, 0.34, 0.34, 0.34], contact_threshold=3.0, contact_mode="leak")  # fmt: skip
        run_ = build(learning_spec("peg-in-hole", plant="calibrated", seed=0, iterations=2))  # the same plant and seed
        direct = run_learning(run_, tmp_path / "direct", label="direct", progress=False, law=law).rows
        first = next((i for i, d in enumerate(direct) if d["success"]), None)
        final = direct[first if first is not None else -1]
        assert row["iterations_to_success"] == ("" if first is None else str(first))
        assert row["successes"] == "".join("x" if d["success"] else "." for d in direct)
        assert float(row["final_error_mm"]) == 1000 * direct[-1]["error_norm"]
        assert float(row["mean_delta_force_N"]) == final["mean_force_change_from_0_N"]
        assert float(row["peak_force_N"]) == max(d["peak_contact_force_N"] for d in direct)
        assert row["diverged"] == "False" and row["iterations"] == "2" and row["stop_reason"] == "max_iterations"
    meta = json.loads((out / "sweep.json").read_text())
    assert meta["scenario"] == "peg-in-hole" and meta["status"] == "complete"
    assert [g["name"] for g in meta["grid"]] == ["beta", "R"] and len(meta["settings"]) == 4
    assert meta["config"]["base"] == "recommended" and meta["config"]["iterations"] == 2
    assert (out / "heatmap.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_resume_after_a_kill_runs_only_the_missing_settings(capsys, joint_sweep, tmp_path) -> None:
    """A lost row and a row cut mid-write: the rerun runs those 2 settings only, and the file equals the
    uninterrupted sweep's."""
    out = tmp_path / "sweep"
    shutil.copytree(joint_sweep, out)
    lines = (out / "results.csv").read_text().splitlines(keepends=True)
    assert len(lines) == 5
    (out / "results.csv").write_text("".join(lines[:2] + lines[3:4] + [lines[4][: len(lines[4]) // 2]]))
    code, text, _ = run(capsys, *JOINT, "--workers", "2", "--out", str(out))
    assert code == 0 and "ran 2 of 4 settings (2 already in results.csv)" in text
    rows, reference = read_rows(out), read_rows(joint_sweep)
    assert without_seconds(rows) == without_seconds(reference)
    assert rows[0]["seconds"] == reference[0]["seconds"] and rows[2]["seconds"] == reference[2]["seconds"]  # kept
    code, text, _ = run(capsys, *JOINT, "--workers", "2", "--out", str(out))
    assert code == 0 and "ran 0 of 4 settings (4 already in results.csv)" in text


def test_resume_after_sigkill_of_the_sweep(joint_sweep, tmp_path) -> None:
    """SIGKILL of a running ``ilckit sweep`` once it wrote its first row; the rerun completes the uninterrupted rows."""
    out = tmp_path / "sweep"
    argv = [sys.executable, "-m", "ilckit.cli", *JOINT, "--workers", "1", "--out", str(out)]
    process = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and process.poll() is None:
            if (out / "results.csv").exists() and (out / "results.csv").read_text().count("\n") >= 2:
                break
            time.sleep(0.02)
        os.kill(process.pid, signal.SIGKILL)
    finally:
        process.wait()
    finished = (out / "results.csv").read_text().count("\n") - 1
    assert finished >= 1
    assert cli.main([*JOINT, "--workers", "1", "--out", str(out)]) == 0
    assert without_seconds(read_rows(out)) == without_seconds(read_rows(joint_sweep))


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--scenario", "peg-in-hole", "--grid", "gamma=1"], "no parameter 'gamma'"),
        (["--scenario", "screwing", "--grid", "beta=1"], "argument --scenario: invalid choice: 'screwing'"),
        (["--scenario", "peg-in-hole", "--grid", "beta=1", "--workers", "0"], "--workers 0: use at least 1"),
        (["--scenario", "peg-in-hole", "--grid", "beta=1", "--iterations", "0"], "--iterations 0"),
        (["--scenario", "peg-in-hole", "--grid", "beta=1", "--seed", "-1"], "--seed -1"),
        (["--scenario", "peg-in-hole", "--grid", "beta=1", "--divergence-factor", "1"], "--divergence-factor 1.0"),
        (["--scenario", "peg-in-hole", "--grid", "beta=1", "--duration", "2"],
         "--duration applies to --scenario joint-tracking, not to peg-in-hole"),
        (["--scenario", "joint-tracking", "--grid", "lead=0", "--base", "paper"], "--base applies to --scenario the"),
        (["--scenario", "joint-tracking", "--grid", "lead=0", "--duration", "1"], "--duration 1.0: must exceed 1 s"),
        (["--scenario", "joint-tracking", "--grid", "lead=0", "--success-rms", "0"], "--success-rms 0.0"),
        (["--scenario", "peg-in-hole", "--grid", "beta=1", "--ray-address", "auto"], "--ray-address applies"),
        (["--scenario", "joint-tracking", "--grid", "lead=0", "--heatmap", "peak_force_N"],
         "--heatmap peak_force_N: choose one of iterations_to_success, final_error_mrad for joint-tracking"),
    ],
)  # fmt: skip
def test_bad_inputs_exit_2_with_one_line(capsys, tmp_path, argv: list[str], message: str) -> None:
    code, _, err = run(capsys, "sweep", *argv, "--out", str(tmp_path / "sweep"))
    assert code == 2 and err.startswith("ilckit: error: ") and err.count("\n") == 1 and message in err
    assert not (tmp_path / "sweep").exists()  # refused before anything was written


def test_a_folder_holding_another_sweep_is_refused(capsys, joint_sweep, tmp_path) -> None:
    out = tmp_path / "sweep"
    shutil.copytree(joint_sweep, out)
    before = (out / "results.csv").read_bytes()
    peg = ["sweep", "--scenario", "peg-in-hole", "--grid", "beta=1"]
    cases = [
        (peg, "holds a sweep of scenario joint-tracking, not peg-in-hole"),
        ([*JOINT[:-2], "3", "--quiet"], "--iterations 3: the sweep in"),  # 3 iterations instead of 2
        ([*JOINT, "--method", "cmd-ilc"], "--method cmd-ilc: the sweep in"),
        (["sweep", "--scenario", "joint-tracking", "--grid", "lead=0,1", "--duration", "1.5", "--iterations", "2"],
         "--grid sweeps lead; the sweep in"),
    ]  # fmt: skip
    for argv, message in cases:
        code, _, err = run(capsys, *argv, "--out", str(out))
        assert code == 2 and err.count("\n") == 1 and message in err, err
    (out / "results.csv").write_text(before.decode() + "10.0,0\n")  # an edited, complete line
    code, _, err = run(capsys, *JOINT, "--out", str(out))
    assert code == 2 and "line 6 has 2 fields, not 11" in err
    (out / "sweep.json").unlink()
    code, _, err = run(capsys, *JOINT, "--out", str(out))
    assert code == 2 and "holds a results.csv without sweep.json" in err


def test_ray_missing_is_one_line(capsys, monkeypatch, tmp_path) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)
    code, _, err = run(capsys, *JOINT, "--backend", "ray", "--out", str(tmp_path / "sweep"))
    assert (
        code == 2 and err == "ilckit: error: --backend ray needs Ray, which is not installed: pip install ilckit[ray]\n"
    )


def test_unreachable_ray_address_is_one_line_at_once(capsys, tmp_path) -> None:
    pytest.importorskip("ray")
    import socket

    with socket.socket() as probe:  # a port nothing listens on once closed
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    start = time.monotonic()
    code, _, err = run(capsys, *JOINT, "--backend", "ray", "--ray-address", f"127.0.0.1:{port}", "--out", str(tmp_path))
    assert code == 2 and err.count("\n") == 1 and f"--ray-address 127.0.0.1:{port}: nothing answers" in err
    assert time.monotonic() - start < 10 and not (tmp_path / "sweep.json").exists()


def test_ray_backend_rows_equal_the_process_backend(capsys, joint_sweep, tmp_path) -> None:
    """The sweep on a local Ray instance the command starts (2 CPUs) and shuts down: the same rows, same seeds."""
    ray = pytest.importorskip("ray")
    out = tmp_path / "sweep"
    code, text, _ = run(capsys, *JOINT, "--backend", "ray", "--workers", "2", "--out", str(out))
    assert code == 0 and "ran 4 of 4 settings (0 already in results.csv) with 2 ray worker(s)" in text
    assert without_seconds(read_rows(out)) == without_seconds(read_rows(joint_sweep))
    assert not ray.is_initialized()


# --- limits and damaged folders (nothing already written is changed by a refused run) -------------------------------


def test_huge_grids_are_refused_at_once_and_seeds_stay_exact(capsys, tmp_path) -> None:
    start = time.monotonic()
    with pytest.raises(ConfigError, match=r"4000000 settings \(2000 x 2000\); at most 10000"):
        parse_grid(["beta=0.2:1.5:2000", "R=1:4:2000"], "peg-in-hole")
    code, _, err = run(capsys, "sweep", "--scenario", "peg-in-hole", "--grid", "beta=0.2:1.5:100000000",
                       "--out", str(tmp_path / "o"))  # fmt: skip
    assert code == 2 and "at most 10000" in err and time.monotonic() - start < 5
    assert not (tmp_path / "o").exists()
    assert parse_grid(["seed=123456789012345"], "peg-in-hole")[0].values == (123456789012345,)


def damaged_copy(joint_sweep, tmp_path, edit) -> tuple[object, bytes]:
    out = tmp_path / "copy"
    shutil.copytree(joint_sweep, out)
    path = out / "results.csv"
    path.write_bytes(edit(path.read_bytes()))
    return out, path.read_bytes()


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda b: b.replace(b"\n10", b"\nabc", 1), "line 2: column q_cutoff: 'abc.0' is not a number"),
        (lambda b: b.replace(b"\n10", b"\n\xff0", 1), "line 2 is not text"),
        (lambda b: b + b.splitlines(keepends=True)[1], "are the same setting"),
        # an unterminated last line (a kill) and an edited header: refused, and the last row is kept
        (lambda b: b.replace(b"q_cutoff", b"cutoff", 1).rstrip(b"\n"), "has the columns cutoff"),
    ],
    ids=["not-a-number", "not-text", "duplicate-row", "header-and-cut-line"],
)
def test_a_damaged_results_file_is_refused_and_left_as_it_was(capsys, joint_sweep, tmp_path, edit, message) -> None:
    out, before = damaged_copy(joint_sweep, tmp_path, edit)
    code, _, err = run(capsys, *JOINT, "--out", str(out))
    assert code == 2 and len(err.strip().splitlines()) == 1 and message in err, err
    assert (out / "results.csv").read_bytes() == before


def test_a_write_failure_is_one_line(capsys, joint_sweep, tmp_path, monkeypatch) -> None:
    import errno

    def full(self, row) -> None:
        raise OSError(errno.ENOSPC, "No space left on device", str(self.path))

    monkeypatch.setattr(ResultsFile, "append", full)
    code, _, err = run(capsys, *JOINT, "--out", str(tmp_path / "o"))
    assert code == 2 and len(err.strip().splitlines()) == 1 and "No space left on device" in err, err


def test_sweep_help_states_the_base_laws_values(capsys) -> None:
    """The epilog restates RECOMMENDED and PAPER_LAW (kept out of the CLI's import path): they must agree."""
    from ilckit.learning import IRLC
    from ilckit.learning.irlc import PAPER_SETTINGS as PAPER_LAW
    from ilckit.learning.irlc import RECOMMENDED_SETTINGS as RECOMMENDED

    with pytest.raises(SystemExit):
        cli.main(["sweep", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    rec, paper = RECOMMENDED["r_gain"], PAPER_LAW["r_gain"]
    leak = IRLC(np.ones(6), np.ones(6), **RECOMMENDED).settings()["leak"]  # type: ignore[arg-type]
    assert (
        f"recommended: beta {RECOMMENDED['beta']:g}, R {rec[0]:g}, R_rot {rec[3]:g}, "
        f"contact_threshold {RECOMMENDED['contact_threshold']:g}, leak {leak:g}; "
        f"paper: beta {PAPER_LAW['beta']:g}, R {paper[0]:g}, R_rot {paper[3]:g}, no contact threshold" in text
    )
