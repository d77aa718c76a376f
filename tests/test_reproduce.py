"""Reproductions: the DOB paper's Table 1 on the simulated RA605 (shortened here; full run marked slow)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ilckit import cli
from ilckit.reproduce import reproduce_dob_table1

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
    from ilckit.reproduce_irlc import reproduce_peg_in_hole, reproduce_snap_fit

    peg = reproduce_peg_in_hole(tmp_path / "peg", progress=False, plant="estimate")
    recommended = peg["recommended"]
    first = recommended["iterations_to_success"]
    # the settings derived on the calibrated plant need 10 on the estimate's 0.3 kg m^2 rotor inertia, then keep it
    assert first == 10 and all(recommended["success"][first:])
    assert max(recommended["peak_contact_force_N"]) < 50.0
    assert peg["paper_law"]["iterations_to_success"] == 13
    assert all(d < 0 for d in peg["paper_law"]["dV"][1:])
    snap = reproduce_snap_fit(tmp_path / "snap", progress=False, plant="estimate")
    assert snap["paper_law"]["iterations_to_success"] is not None


def test_seeds_aggregate_the_first_success_and_what_is_kept() -> None:
    from ilckit.reproduce_seeds import aggregate, kept_fraction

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
    from ilckit.reproduce_isolation import VARIANTS

    code = cli.main(["reproduce", "isolation", "--out", str(tmp_path), "--json", "--iterations", "1", "--seeds", "1"])
    summary = json.loads(capsys.readouterr()[0])
    assert code == 0 and set(summary) == set(VARIANTS)
    for name, (explains, change) in VARIANTS.items():
        assert summary[name]["explains"] == explains and summary[name]["change"] == change
    for name in ("ql-paper-gc", "peg-beta-0.25", "peg-beta-1", "snap-fit-long", "snap-fit-soft-latch"):
        assert len(summary[name]["success"]) == 1 and summary[name]["iterations_to_success"] in (None, 0)
    quiet = summary["table1-noise-off"]["rows"]
    assert set(ROWS) == set(quiet)
    # with the noise off, one iteration of either ILC already errs less than CT+DOB on every joint
    for row in ("CT+DOB+Ctrl-ILC", "CT+DOB+Cmd-ILC"):
        assert np.all(np.array(quiet[row]["rms_deg"]) < np.array(quiet["CT+DOB"]["rms_deg"]))
    ident = summary["panda-nominal-identification"]["identified"]
    assert [r["dof"] for r in ident] == ["x", "y", "z", "rx", "ry", "rz"]
    assert ident[1]["delta"] > 0.64 * 1.1  # y's coupling: outside the 10 % even on the arm without mismatch
    report = (tmp_path / "REPORT.md").read_text()
    assert "## Isolating experiments" in report and "| ql-paper-gc | irlc-vs-ilc |" in report


def test_isolation_text_quotes_the_variants_numbers() -> None:
    from ilckit.reproduce_isolation import isolation_text

    def law(first: int | None, n: int = 6) -> dict:
        success = [first is not None and i >= first for i in range(n)]
        return {"iterations_to_success": first, "success": success, "stop_reason": "max_iterations"}

    summary = {
        "ql-paper-gc": law(4),
        "peg-beta-0.25": law(3),
        "peg-beta-1": {**law(1), "success": [False, True, False, False, True, False]},
        "snap-fit-long": law(5),
        "snap-fit-soft-latch": law(2),
    }
    results = {"irlc-vs-ilc": {"ilc": law(1)}}
    text = isolation_text(summary, results)
    assert "median of 4 iterations (the paper: 14), against 1 with the model identified" in text
    assert "median 3) and 100% of the later iterations" in text and "(median 1) and only 25%" in text
    assert "(median 5); on a latch of half the force, at a median of 2" in text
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
