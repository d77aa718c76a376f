"""Reproductions: the DOB paper's Table 1 on the simulated RA605 (shortened here; full run marked slow)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ilckit import cli
from ilckit.papers.dob import reproduce_dob_table1

ROWS = ("CT", "CT+DOB", "CT+DOB+Ctrl-ILC", "CT+DOB+Cmd-ILC")


def check_contract(summary: dict, iterations: int) -> None:
    assert set(ROWS) <= set(summary["rows"])
    for row in ROWS:
        assert len(summary["rows"][row]["rms_deg"]) == 6 and len(summary["rows"][row]["max_deg"]) == 6
    for key in ("ctrl-ilc", "cmd-ilc"):
        history = summary["rms_per_iteration_deg"][key]
        assert len(history) == iterations + 1 and all(len(r) == 6 for r in history)
    # iteration 0 of both ILC runs is CT+DOB itself (same seed, same plant)
    np.testing.assert_allclose(
        summary["rms_per_iteration_deg"]["ctrl-ilc"][0], summary["rows"]["CT+DOB"]["rms_deg"], rtol=1e-12
    )


def test_table1_shortened(tmp_path) -> None:
    """3 s trials, 2 iterations: on the estimate plant the RMS ordering CT > CT+DOB > CT+DOB+ILC holds on every joint.

    (On the calibrated plant the ILC rows are a prediction, reported, not asserted.)
    """
    summary = reproduce_dob_table1(tmp_path, iterations=2, duration=3.0, progress=False, plant="estimate")
    check_contract(summary, 2)
    assert all(summary["checks"]["rms_ordering_per_joint"])
    assert all(
        (tmp_path / name).stat().st_size > 10_000 for name in ("dob_fig8_errors.png", "dob_fig7_rms_per_iteration.png")
    )


def test_reproduce_cli_json_and_report(capsys, tmp_path) -> None:
    code = cli.main(
        ["reproduce", "dob-ilc-table1", "--out", str(tmp_path), "--json", "--iterations", "1", "--seeds", "2"]
    )
    out, _ = capsys.readouterr()
    assert code == 0
    summary = json.loads(out)
    check_contract(summary, 1)
    seeds = summary["seeds"]  # seed 0's summary, with the median of each number over the seeds
    assert seeds["seeds"] == [0, 1] and len(seeds["rows_median"]["CT"]["rms_deg"]) == 6
    assert (tmp_path / "dob-ilc-table1" / "seeds" / "seed_1" / "dob-ilc-table1.json").exists()
    report = (tmp_path / "REPORT.md").read_text()
    assert "Table 1" in report and "(0.174)" in report  # the paper's CT RMS of joint 3 beside ours


@pytest.mark.slow
def test_table1_full(tmp_path) -> None:
    """10 s trials, 5 iterations, as the paper compares."""
    summary = reproduce_dob_table1(tmp_path, progress=False, plant="estimate")
    check_contract(summary, 5)
    assert all(summary["checks"]["rms_ordering_per_joint"])


IRLC_KEYS = {
    "iterations_to_success",
    "success",
    "V",
    "dV",
    "final_position_error_mm",
    "peak_contact_force_N",
    "settings",
}


def test_irlc_experiments_json_contract(capsys, tmp_path) -> None:
    """One iteration of each IRLC experiment: the keys other tools read, one entry per iteration."""
    for name in ("irlc-peg-in-hole", "irlc-impedance-change", "irlc-snap-fit"):
        code = cli.main(
            ["reproduce", name, "--out", str(tmp_path / name), "--json", "--iterations", "1", "--quiet", "--seeds", "1"]
        )
        out, _ = capsys.readouterr()
        assert code == 0
        summary = json.loads(out)
        for key in ("paper_law", "recommended"):
            assert IRLC_KEYS <= set(summary[key])
            assert len(summary[key]["success"]) == 1 and summary[key]["success"][0] in (True, False)
            assert summary[key]["iterations_to_success"] in (None, 0)
    code = cli.main(
        [
            "reproduce",
            "irlc-vs-ilc",
            "--out",
            str(tmp_path / "vs"),
            "--json",
            "--iterations",
            "1",
            "--quiet",
            "--seeds",
            "1",
        ]
    )
    summary = json.loads(capsys.readouterr()[0])
    assert code == 0 and {"irlc", "ilc", "identified"} <= set(summary)
    for key in ("irlc", "ilc"):
        assert {"iterations_to_success", "success", "mean_force_change_N"} <= set(summary[key])
    assert [f["dof"] for f in summary["identified"]] == ["x", "y", "z", "rx", "ry", "rz"]


@pytest.mark.slow
def test_irlc_reproduction_full(tmp_path) -> None:
    """The estimate plant's figures the README's legacy results rows quote (full runs, about 90 s)."""
    from ilckit.papers.irlc import reproduce_peg_in_hole, reproduce_snap_fit

    peg = reproduce_peg_in_hole(tmp_path / "peg", progress=False, plant="estimate")
    recommended = peg["recommended"]
    first = recommended["iterations_to_success"]
    # the settings derived on the calibrated plant: on the estimate's 0.3 kg m^2 they still succeed within the
    # 16 iterations, keep it once reached, and stay below 50 N; the paper's law needs longer
    assert first is not None and all(recommended["success"][first:])
    assert max(recommended["peak_contact_force_N"]) < 50.0
    assert peg["paper_law"]["iterations_to_success"] is not None and peg["paper_law"]["iterations_to_success"] > first
    assert all(d < 0 for d in peg["paper_law"]["dV"][1:])
    snap = reproduce_snap_fit(tmp_path / "snap", progress=False, plant="estimate")
    assert snap["paper_law"]["iterations_to_success"] is not None


def test_seeds_aggregate_the_first_success_and_what_is_kept() -> None:
    from ilckit.papers.aggregate import aggregate, kept_fraction

    assert kept_fraction([False, True, True, False, True]) == pytest.approx(2 / 3)
    assert kept_fraction([False, False]) is None and kept_fraction([False, True]) is None
    runs = [
        {"paper_law": {"iterations_to_success": first, "success": success, "stop_reason": reason}}
        for first, success, reason in (
            (1, [False, True, True], "max_iterations"),
            (None, [False, False, False], "diverged: peak contact force 600 N exceeds the bound 500 N"),
            (2, [False, False, True], "max_iterations"),
        )
    ]
    law = aggregate(runs)["paper_law"]
    assert law["iterations_to_success"] == [1, None, 2] and law["median"] == 1.5 and law["range"] == [1, 2]
    assert law["succeeded"] == 2 and law["kept_fraction"] == [1.0, None, None]
    # any other learning run in a summary (an isolation variant) is aggregated as the laws are
    variant = aggregate([{"peg-beta-1": r["paper_law"]} for r in runs])["peg-beta-1"]
    assert variant["iterations_to_success"] == [1, None, 2] and variant["median"] == 1.5


def test_isolation_json_contract_and_report(capsys, tmp_path) -> None:
    """One iteration of every isolating variant: named, with what it explains; the report quotes it."""
    from ilckit.papers.isolation import VARIANTS

    code = cli.main(["reproduce", "isolation", "--out", str(tmp_path), "--json", "--iterations", "1", "--seeds", "1"])
    summary = json.loads(capsys.readouterr()[0])
    assert code == 0 and set(summary) == {*VARIANTS, "parameters"}
    for name, (explains, change) in VARIANTS.items():
        assert summary[name]["explains"] == explains and summary[name]["change"] == change.format(n=1)
    for name in ("ql-paper-gc", "peg-beta-0.25", "peg-beta-1", "snap-fit-long", "snap-fit-soft-latch"):
        assert len(summary[name]["success"]) == 1 == summary[name]["iterations"]  # --iterations replaces each count
    assert summary["snap-fit-long"]["change"] == "the paper's law, 1 iterations"
    assert summary["parameters"]["plant"] == "calibrated" and summary["parameters"]["ra605_plant"] == "calibrated"
    quiet = summary["table1-noise-off"]["rows"]
    assert set(ROWS) == set(quiet)
    # with the noise off, one iteration of either ILC already errs less than CT+DOB on every joint
    for row in ("CT+DOB+Ctrl-ILC", "CT+DOB+Cmd-ILC"):
        assert np.all(np.array(quiet[row]["rms_deg"]) < np.array(quiet["CT+DOB"]["rms_deg"]))
    entry = summary["panda-nominal-identification"]
    assert [r["dof"] for r in entry["identified"]] == ["x", "y", "z", "rx", "ry", "rz"]
    # y's step response is damped more than its own Cartesian inertia explains (the coupling to the rotations)
    assert entry["identified"][1]["delta"] > 1.2 * entry["decoupled_y"]["delta"]
    lone = entry["decoupled_y"]  # a lone mass-spring-damper: delta = D / (2 sqrt(K m))
    assert lone["delta"] == pytest.approx(50.0 / (2 * np.sqrt(150.0 * lone["mass_kg"])), rel=1e-12)
    report = (tmp_path / "REPORT.md").read_text()
    assert "## Isolating experiments" in report and "| ql-paper-gc | irlc-vs-ilc |" in report


def test_isolation_text_quotes_the_variants_numbers() -> None:
    from ilckit.papers.isolation import isolation_text

    def law(first: int | None, n: int = 6) -> dict:
        success = [first is not None and i >= first for i in range(n)]
        return {"iterations_to_success": first, "success": success, "stop_reason": "max_iterations", "iterations": n}

    summary = {
        "parameters": {"panda_torque_noise_Nm": 0.0},
        "ql-paper-gc": law(4),
        "peg-beta-0.25": law(3),
        "peg-beta-1": {**law(1), "success": [False, True, False, False, True, False]},
        "snap-fit-long": law(5, 20),
        "snap-fit-soft-latch": law(None),
    }
    results = {"irlc-vs-ilc": {"ilc": law(1)}, "irlc-peg-in-hole": {"paper_law": law(2)}}
    text = isolation_text(summary, results)
    assert "on 1 of 1 seeds, at a median of 4 iterations (the paper: 14), against 1 with the model identified" in text
    assert "beta 0.25: first success median 3, 100% kept; beta 0.5: first success median 2, 100% kept" in text
    assert "beta 1: first success median 1, 25% kept): the larger beta, the less a success is kept" in text
    assert "the plant has no torque noise" in text
    # a variant that never succeeded says so, with the iterations it had
    assert "Given 20 iterations the paper's law snaps the switch on 1 of 1 seeds (median 5)" in text
    assert "latch of half the force, on 0 of 1 seeds (median none" in text
    noisy = isolation_text({**summary, "parameters": {"panda_torque_noise_Nm": 0.5}}, results)
    assert "no torque noise" not in noisy
    assert isolation_text({}, {}) == ""


def test_reproduce_on_a_named_plant(capsys, tmp_path) -> None:
    """--plant picks the plants of every experiment; a bad one is refused before anything runs."""
    argv = ["reproduce", "dob-ilc-table1", "--out", str(tmp_path / "t"), "--iterations", "1", "--seeds", "1"]
    assert cli.main([*argv, "--plant", "estimate", "--json"]) == 0
    summary = json.loads(capsys.readouterr()[0])
    assert summary["parameters"]["plant"] == "estimate"
    assert "| dob-ilc-table1 | estimate |" in (tmp_path / "t" / "REPORT.md").read_text()
    assert cli.main(["reproduce", "all", "--out", str(tmp_path / "bad"), "--plant", "nope"]) == 2
    err = capsys.readouterr()[1]
    assert "--plant 'nope'" in err and err.count("\n") == 1
    assert not (tmp_path / "bad" / "irlc-peg-in-hole").exists()
    for bad in ("0", "-1"):
        assert cli.main(["reproduce", "dob-ilc-table1", "--out", str(tmp_path / "bad"), "--iterations", bad]) == 2
        assert "--iterations" in capsys.readouterr()[1]


def test_the_recommended_settings_are_what_the_documented_rule_picks_from_the_committed_sweeps() -> None:
    """docs/recommended/*_results.csv: the most seeds with a first success within 3 iterations kept for 5 more and
    every peak below 50 N, then the lowest median first success; RECOMMENDED must be that setting."""
    import csv
    from collections import defaultdict
    from pathlib import Path

    from ilckit.learning.irlc import RECOMMENDED_SETTINGS as RECOMMENDED

    folder = Path(__file__).resolve().parent.parent / "docs" / "recommended"
    by_seed: dict[tuple[float, float, float], dict[str, dict[str, str]]] = defaultdict(dict)
    for name in ("coarse_results.csv", "fine_results.csv"):
        for row in csv.DictReader((folder / name).open()):
            key = (float(row["beta"]), float(row["R"]), float(row["R_rot"]))
            if row["seed"] in by_seed[key]:  # a setting on both grids ran twice: the same deterministic result
                assert by_seed[key][row["seed"]]["successes"] == row["successes"]
            by_seed[key][row["seed"]] = row
    runs = {key: list(rows.values()) for key, rows in by_seed.items()}

    def meets(row: dict[str, str]) -> bool:
        first = row["successes"].find("x")
        return 0 <= first <= 3 and row["successes"][first : first + 6] == "x" * 6 and float(row["peak_force_N"]) < 50

    def score(key: tuple[float, float, float]) -> tuple[int, float]:
        rows = runs[key]
        firsts = [int(r["iterations_to_success"]) for r in rows if r["iterations_to_success"]]
        return -sum(meets(r) for r in rows), float(np.median(firsts)) if firsts else 99.0

    assert all(len(rows) == 5 for rows in runs.values())  # seeds 0-4 each
    best = min(runs, key=score)
    r_gain = RECOMMENDED["r_gain"]
    assert best == (RECOMMENDED["beta"], r_gain[0], r_gain[3])  # type: ignore[index]
    assert sorted(score(k) for k in runs)[1] > score(best)  # a unique choice, not a tie


def test_reproduce_on_a_plant_file_uses_that_plant(capsys, tmp_path) -> None:
    """A file's plant, even one that shares a built-in's name, is the plant Q/L's model is identified on."""
    import dataclasses

    from ilckit.calibration.panda import identify
    from ilckit.sim.plants import get_plant

    spec = dataclasses.replace(get_plant("panda", "estimate"), name="calibrated")  # a name that hides a built-in
    path = spec.save(tmp_path / "plant_fitted.json")
    argv = ["reproduce", "irlc-vs-ilc", "--out", str(tmp_path / "vs"), "--iterations", "1", "--seeds", "1", "--json"]
    assert cli.main([*argv, "--plant", str(path)]) == 0
    summary = json.loads(capsys.readouterr()[0])
    # the estimate's rx and rz fits are flagged: the paper's G_c stands in there
    expected = identify(spec, protocol="step").fits
    assert [f["paper_model"] for f in summary["identified"]] == [f.flagged for f in expected]
    got = [f["wn"] for f in summary["identified"] if not f["paper_model"]]
    assert got == pytest.approx([f.wn for f in expected if not f.flagged], rel=1e-9)
    assert summary["parameters"]["plant"] == "calibrated" and summary["parameters"]["calibrated_on"] == "(an estimate)"


def test_plant_items_per_robot() -> None:
    from ilckit.cli.reproduce import robot_plants
    from ilckit.errors import ConfigError
    from ilckit.sim.plants import get_plant

    assert robot_plants(None) == {"panda": "calibrated", "ra605": "calibrated"}
    assert robot_plants(["estimate"]) == {"panda": "estimate", "ra605": "estimate"}
    assert robot_plants(["ra605=estimate"]) == {"panda": "calibrated", "ra605": "estimate"}
    with pytest.raises(ConfigError, match="given twice"):
        robot_plants(["estimate", "panda=calibrated"])
    with pytest.raises(ConfigError, match="robot 'ur5'"):
        robot_plants(["ur5=estimate"])
    with pytest.raises(ConfigError, match="not a plant of panda"):
        robot_plants(["nope"])
    assert get_plant("panda", "estimate").robot == "panda"
