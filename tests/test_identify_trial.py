"""The paper's identification from one trial: per DOF and pooled per group, before the first contact.

The known plants are second-order ODEs integrated by an adaptive Runge-Kutta (independent of the
fit's ZOH model), per DOF with its own wn, delta and static gain, plus measurement noise; after a
contact the logged pose stops following the model, so a fit over the whole trial is wrong and the
fit before the contact is right.
"""

from __future__ import annotations

import functools
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import integrate
from scipy.spatial.transform import Rotation

from ilckit import cli
from ilckit.analysis.identify import CONTACT_FORCE, MIN_EXCURSION, PAPER_GC, identify_trial
from ilckit.geometry import DOFS
from ilckit.trial import Trial

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "logs"
DT = 1e-3
SAMPLES = 6001  # 6 s
CONTACT_AT = 4.5  # [s] the synthetic trial's contact
#: Per DOF (wn [rad/s], delta, gain) of the known plant: distinct, within the range robots show.
PER_DOF = [(3.2, 0.6, 0.95), (4.1, 0.75, 1.0), (2.7, 0.5, 1.05), (2.2, 1.3, 1.0), (3.0, 1.1, 0.9), (2.5, 1.6, 1.0)]
#: Per group: every DOF of the group shares the paper's model, so the pooled fit has one answer.
PER_GROUP = [(3.78, 0.64, 1.0)] * 3 + [(2.58, 1.44, 1.0)] * 3


def ramps(i: int, rotations: bool = True) -> list[tuple[float, float]]:
    """DOF i's input: two ramps of 0.2 s (start [s], size): 5 cm or 0.1 rad, then back by half, at its own times."""
    amplitude = 0.05 if i < 3 else (0.1 if rotations else 0.0)
    return [(0.3 + 0.1 * i, amplitude), (2.0 + 0.15 * i, -0.5 * amplitude)]


def ramp_input(steps: list[tuple[float, float]], t: np.ndarray | float) -> np.ndarray:
    return sum(size * np.clip((np.asarray(t) - start) / 0.2, 0.0, 1.0) for start, size in steps)  # type: ignore[return-value]


def second_order(wn: float, delta: float, gain: float, steps: list[tuple[float, float]], t: np.ndarray) -> np.ndarray:
    """y'' + 2 delta wn y' + wn^2 y = gain wn^2 u(t) from rest, u the continuous ramps, sampled at t.

    Integrated piece by piece between the ramps' corners (DOP853, rtol 1e-10): independent of the fit's ZOH.
    """
    corners = sorted({0.0, float(t[-1]), *(c for start, _ in steps for c in (start, start + 0.2))})
    state, out = np.zeros(2), np.empty(len(t))

    def rhs(time: float, x: np.ndarray) -> np.ndarray:
        return np.array([x[1], gain * wn**2 * float(ramp_input(steps, time)) - 2 * delta * wn * x[1] - wn**2 * x[0]])

    for a, b in zip(corners[:-1], corners[1:], strict=True):
        inside = (t >= a) & ((t < b) | (b == corners[-1]))
        solution = integrate.solve_ivp(rhs, (a, b), state, method="DOP853", t_eval=t[inside], rtol=1e-10, atol=1e-13)
        out[inside] = solution.y[0]
        state = integrate.solve_ivp(rhs, (a, b), state, method="DOP853", rtol=1e-10, atol=1e-13).y[:, -1]
    return out


@functools.lru_cache(maxsize=8)
def _known(models: tuple, rotations: bool, seed: int) -> Trial:
    rng = np.random.default_rng(seed)
    t = np.arange(SAMPLES) * DT
    u = np.column_stack([ramp_input(ramps(i, rotations), t) for i in range(6)])
    y = np.column_stack([second_order(*models[i], ramps(i, rotations), t) for i in range(6)])
    y[:, :3] += rng.normal(0.0, 5e-5, (SAMPLES, 3))  # 0.05 mm
    y[:, 3:] += rng.normal(0.0, 1e-4, (SAMPLES, 3))  # 0.1 mrad (a pose from joint encoders: 0.1 mm over 1 m)
    contact = t >= CONTACT_AT
    y[contact] = y[np.argmax(contact)] + [0.0, 0.0, 0.01, 0.0, 0.0, 0.0]  # stopped by a surface, pushed back 1 cm
    start = Rotation.from_quat([1.0, 0.0, 0.0, 0.0])  # the hand pointing down
    position0 = np.array([0.5, 0.1, 0.3])

    def poses(values: np.ndarray) -> np.ndarray:
        quats = (Rotation.from_rotvec(values[:, 3:]) * start).as_quat()  # base-frame rotation vectors, (x y z w)
        return np.column_stack([position0 + values[:, :3], quats])

    wrench = np.zeros((SAMPLES, 6))
    wrench[contact, 2] = 25.0  # the surface pushes back [N]
    cmd = poses(u)
    arrays = {"t": t, "pose": poses(y), "cmd_pose": cmd, "ref_pose": cmd, "wrench_ext": wrench}
    arrays.update(cmd_wrench=np.zeros((SAMPLES, 6)), twist=np.zeros((SAMPLES, 6)))
    arrays.update(q=np.zeros((SAMPLES, 7)), qd=np.zeros((SAMPLES, 7)), tau=np.zeros((SAMPLES, 7)))
    return Trial(arrays, {"dt": DT, "reference_kind": "cartesian"})


def known_trial(models, *, rotations: bool = True, seed: int = 0) -> Trial:
    """A Cartesian trial of the known plant ``models``: ramps on every DOF, noise, a contact at CONTACT_AT (a copy)."""
    trial = _known(tuple(models), rotations, seed)
    return Trial({k: v.copy() for k, v in trial.arrays.items()}, dict(trial.metadata))


@pytest.fixture(scope="module")
def per_dof() -> Trial:
    return known_trial(PER_DOF)


def test_each_dof_of_a_known_plant_is_recovered_within_2_percent_before_the_contact(per_dof) -> None:
    ident = identify_trial(per_dof)
    first = int(round(CONTACT_AT / DT))
    assert ident.contact_at == pytest.approx(CONTACT_AT, abs=DT / 2)  # the first sample over 5 N
    assert ident.window == pytest.approx((0.0, (first - 1) * DT), abs=1e-9)
    for dof, fit, (wn, delta, gain) in zip(DOFS, ident.fits, PER_DOF, strict=True):
        assert fit.wn == pytest.approx(wn, rel=0.02), dof
        assert fit.delta == pytest.approx(delta, rel=0.02), dof
        assert fit.gain == pytest.approx(gain, rel=0.02), dof
        assert not fit.flagged, (dof, fit.problem())
    # the same trial fitted whole (a threshold no force reaches): the contact spoils the fits
    whole = identify_trial(per_dof, force_threshold=1e6)
    assert whole.contact_at is None and whole.window[1] == pytest.approx((SAMPLES - 1) * DT)
    worst = max(abs(f.wn / m[0] - 1) + abs(f.delta / m[1] - 1) for f, m in zip(whole.fits, PER_DOF, strict=True))
    assert worst > 0.1


def test_the_pooled_fit_of_each_group_recovers_its_shared_model_within_2_percent() -> None:
    ident = identify_trial(known_trial(PER_GROUP, seed=1))
    for group, (wn, delta) in zip(("translation", "rotation"), PAPER_GC, strict=True):
        pooled = ident.pooled[group]
        assert pooled.wn == pytest.approx(wn, rel=0.02) and pooled.delta == pytest.approx(delta, rel=0.02), group
        assert pooled.gain == pytest.approx(1.0, rel=0.02) and not pooled.flagged
    rows = ident.pooled_rows()
    assert set(rows) == {"translation", "rotation"} and rows["rotation"]["dofs"] == ["rx", "ry", "rz"]
    assert {"wn", "delta", "gain", "fit_error", "flagged"} <= set(rows["translation"])


def test_a_dof_the_window_does_not_excite_is_flagged_and_left_out_of_its_pool() -> None:
    ident = identify_trial(known_trial(PER_GROUP, rotations=False))
    for fit in ident.fits[3:]:
        assert not fit.excited and fit.flagged and "did not move" in fit.problem()
        assert (fit.wn, fit.delta) == PAPER_GC[1]  # the fallback, never used unflagged
    assert not ident.pooled["rotation"].excited and ident.pooled["rotation"].flagged
    assert ident.excursions[3:] == (0.0, 0.0, 0.0) and min(ident.excursions[:3]) >= MIN_EXCURSION[0]
    assert ident.pooled_dofs == {"translation": ("x", "y", "z"), "rotation": ()}
    rows = ident.rows()  # a DOF not identified has no numbers in the JSON (the fallback is not a measurement)
    assert all(r["wn"] is None and r["delta"] is None and r["fit_error"] is None for r in rows[3:])
    assert rows[0]["unit"] == "m" and rows[3]["unit"] == "rad"


def test_a_trial_in_contact_too_early_flags_every_fit_and_says_why() -> None:
    for first in (300, 0):  # contact at 0.3 s (less than MIN_WINDOW of free motion), and at the first sample
        trial = known_trial(PER_DOF)
        trial.arrays["wrench_ext"][first : first + 1 if first == 0 else None, 0] += 8 * CONTACT_FORCE
        ident = identify_trial(trial)
        assert all(f.flagged and "window is shorter than" in f.problem() for f in ident.fits), first
        assert any("shorter than" in note for note in ident.notes) and ident.pooled_dofs["translation"] == ()
        assert ident.rows()[0]["wn"] is None and ident.pooled_rows()["translation"]["wn"] is None


def test_the_force_estimates_free_space_level_is_removed_before_the_threshold() -> None:
    """A Franka's wrench estimate reads a few N at rest (payload, model errors): an 8 N offset over the whole
    trial is its free-space level, not a contact; the window still ends at the real contact."""
    trial = known_trial(PER_DOF)
    trial.arrays["wrench_ext"][:, :3] += [6.0, 0.0, -5.3]  # |bias| 8 N, above the 5 N threshold
    ident = identify_trial(trial)
    assert ident.contact_at == pytest.approx(CONTACT_AT, abs=DT / 2)
    assert ident.force_bias == pytest.approx((6.0, 0.0, -5.3)) and "8.0 N was removed" in ident.notes[0]
    for fit, (wn, delta, _) in zip(ident.fits, PER_DOF, strict=True):
        assert fit.wn == pytest.approx(wn, rel=0.02) and fit.delta == pytest.approx(delta, rel=0.02)


def test_a_fit_on_an_input_that_does_not_start_at_zero_is_the_same_fit() -> None:
    """The fit works on increments from the first sample: an offset on input and output changes nothing."""
    from ilckit.analysis.identify import fit_second_order

    t = np.arange(SAMPLES) * DT
    steps = ramps(0)
    u, y = ramp_input(steps, t), second_order(3.0, 0.7, 0.9, steps, t)
    base, shifted = fit_second_order(u, y, DT, fit_gain=True), fit_second_order(u + 0.5, y + 0.45, DT, fit_gain=True)
    assert base.wn == pytest.approx(3.0, rel=5e-3) and base.gain == pytest.approx(0.9, rel=5e-3)
    assert (shifted.wn, shifted.delta, shifted.gain) == pytest.approx((base.wn, base.delta, base.gain), rel=1e-6)


def test_the_first_simulated_peg_in_hole_trial(tmp_path) -> None:
    """Seed 0 on the calibrated plant, as the paper identified its G_c: the window ends at the first contact (the
    first sample whose force exceeds 5 N, found here independently), x and y are identified, the rotations
    are not excited by the task's first trial (flagged), and the translation's pooled model lies within the
    calibration target (10 % of the paper's 3.78 rad/s, 0.64)."""
    from ilckit.assembly import build
    from ilckit.runner import run_trial
    from ilckit.spec import RunSpec

    run = build(RunSpec(scenario="peg-in-hole", seed=0))
    trial = run_trial(run.plant, run.controller, run.desired, q0=run.q0, progress=False)
    ident = identify_trial(trial)
    force = np.linalg.norm(trial["wrench_ext"][:, :3], axis=1)
    first = int(np.flatnonzero(force > CONTACT_FORCE)[0])
    assert ident.contact_at == pytest.approx(trial.t[first] - trial.t[0]) and ident.window[1] < ident.contact_at
    assert not ident.fits[0].flagged and not ident.fits[1].flagged
    assert all(not f.excited and f.flagged for f in ident.fits[3:])
    pooled = ident.pooled["translation"]
    assert abs(pooled.wn / 3.78 - 1) <= 0.10 and abs(pooled.delta / 0.64 - 1) <= 0.10
    trial.save(tmp_path / "peg0.npz")
    assert cli.main(["identify", str(tmp_path / "peg0.npz"), "--json"]) == 0


# ------------------------------------------------------------------ ilckit identify


def _json(capsys, argv: list[str]) -> dict:
    capsys.readouterr()
    assert cli.main(argv) == 0
    return json.loads(capsys.readouterr()[0])


def test_identify_reads_every_log_format_update_reads(per_dof, tmp_path, capsys) -> None:
    """The same trial as a .npz, a CSV log, an MCAP and a rosbag2 directory gives the same fits; the JSON keeps
    its contract (fits: dof, wn, delta, gain, fit_error, flagged; pooled: translation, rotation)."""
    from ilckit.io.bag import write_cartesian_bag
    from ilckit.io.csv_log import write_cartesian_log

    per_dof.save(tmp_path / "trial.npz")
    logs = {
        "npz": tmp_path / "trial.npz",
        "csv": write_cartesian_log(per_dof, tmp_path / "trial.csv"),
        "mcap": write_cartesian_bag(per_dof, tmp_path / "trial.mcap"),  # a Franka state: the wrench too
        "rosbag2": write_cartesian_bag(per_dof, tmp_path / "trial_bag"),
    }
    results = {name: _json(capsys, ["identify", str(path), "--json"]) for name, path in logs.items()}
    for name, result in results.items():
        assert [row["dof"] for row in result["fits"]] == list(DOFS)
        for row, (wn, delta, _) in zip(result["fits"], PER_DOF, strict=True):
            assert {"dof", "wn", "delta", "gain", "fit_error", "flagged"} <= set(row)
            assert row["wn"] == pytest.approx(wn, rel=0.02) and row["delta"] == pytest.approx(delta, rel=0.02), name
        assert set(result["pooled"]) == {"translation", "rotation"}
        assert result["window_s"][1] == pytest.approx(CONTACT_AT - DT, abs=1e-6), name
        assert result["input"] == "cmd_pose"
    for name in ("csv", "mcap", "rosbag2"):  # the logs hold the trial to their precision: the fits agree closely
        for a, b in zip(results[name]["fits"], results["npz"]["fits"], strict=True):
            assert a["wn"] == pytest.approx(b["wn"], rel=1e-4) and a["delta"] == pytest.approx(b["delta"], rel=1e-4)


def test_the_config_written_by_identify_is_the_model_update_uses(tmp_path, capsys) -> None:
    """identify on trial A writes [ilc.identified]; update --method ilc on another trial B uses A's model (the
    sidecar's identified models are A's fits, not B's), and keeps the file's other lines, comments included."""
    trial_a, trial_b = known_trial(PER_DOF), known_trial(PER_GROUP, seed=2)
    trial_a.save(tmp_path / "a.npz")
    trial_b.save(tmp_path / "b.npz")
    gains = tmp_path / "gains.toml"
    identified = _json(capsys, ["identify", str(tmp_path / "a.npz"), "--config", str(gains), "--json"])
    assert identified["config"] == {"path": str(gains), "created": True}
    text = gains.read_text()
    assert "# ilckit gains for `ilckit update --method ilc`" in text and text.count("[ilc.identified]") == 2
    out = tmp_path / "next.csv"
    summary = _json(capsys, [
        "update", "--method", "ilc", "--log", str(tmp_path / "b.npz"), "--config", str(gains), "--out", str(out),
        "--clip", "--json",
    ])  # fmt: skip
    assert not any("identified from this log" in w for w in summary["warnings"])
    sidecar = json.loads(out.with_suffix(".json").read_text())
    used = sidecar["law"]["identified"]
    for fit, row in zip(used, identified["fits"], strict=True):
        assert (fit["wn"], fit["delta"], fit["gain"]) == (row["wn"], row["delta"], row["gain"])
    # identify again: the section is replaced, not added; the rest of the file is as it was
    gains.write_text(text.replace("[safety]", "# my own note\n[safety]"))
    _json(capsys, ["identify", str(tmp_path / "b.npz"), "--config", str(gains), "--json"])
    again = gains.read_text()
    assert again.count("\n[ilc.identified]") == 1 and "# my own note\n[safety]" in again
    assert (
        again.split("[ilc.identified]")[0]
        == text.replace("[safety]", "# my own note\n[safety]").split("[ilc.identified]")[0]
    )


def test_a_flagged_model_is_refused_unless_the_papers_is_named(tmp_path, capsys) -> None:
    known_trial(PER_GROUP, rotations=False).save(tmp_path / "t.npz")
    gains = tmp_path / "gains.toml"
    _json(capsys, ["identify", str(tmp_path / "t.npz"), "--config", str(gains), "--json"])
    argv = ["update", "--method", "ilc", "--log", str(tmp_path / "t.npz"), "--config", str(gains), "--clip"]
    assert cli.main([*argv, "--out", str(tmp_path / "n1.csv")]) == 2
    error = capsys.readouterr()[1]
    assert "rx: the input did not move it" in error and "'identified+paper'" in error
    assert not (tmp_path / "n1.csv").exists()
    gains.write_text(gains.read_text().replace('model = "identified"', 'model = "identified+paper"'))
    summary = _json(capsys, [*argv, "--out", str(tmp_path / "n2.csv"), "--json"])
    assert any("stands in for the flagged or unexcited fits of rx, ry, rz" in w for w in summary["warnings"])


def test_identify_refuses_bad_input_in_one_line(per_dof, tmp_path, capsys) -> None:
    per_dof.save(tmp_path / "t.npz")
    (tmp_path / "bad.toml").write_text("[ilc\n")
    (tmp_path / "taken.json").write_text("{}")
    for argv, words in (
        (["identify", str(tmp_path / "none.csv")], "does not exist"),
        (["identify", str(tmp_path / "t.npz"), "--contact-force", "0"], "--contact-force 0.0: give a force > 0"),
        (["identify", str(tmp_path / "t.npz"), "--out", str(tmp_path / "taken.json")], "exists; pass --force"),
        (["identify", str(tmp_path / "t.npz"), "--config", str(tmp_path / "bad.toml")], "is not valid TOML"),
        (["identify", str(EXAMPLES / "ra605_trial_000.csv")], "missing column"),
    ):
        capsys.readouterr()
        assert cli.main(argv) == 2, argv
        err = capsys.readouterr()[1].strip().splitlines()
        assert len(err) == 1 and words in err[0], (argv, err)
    assert (tmp_path / "bad.toml").read_text() == "[ilc\n" and (tmp_path / "taken.json").read_text() == "{}"
    text = cli.main(["identify", str(tmp_path / "t.npz"), "--out", str(tmp_path / "taken.json"), "--force"])
    assert text == 0 and json.loads((tmp_path / "taken.json").read_text())["fits"][0]["dof"] == "x"
    out = capsys.readouterr()[0]
    assert "wn [rad/s]" in out and "paper: wn 3.78 rad/s, delta 0.64" in out and "mm" in out
    assert not math.isnan(json.loads((tmp_path / "taken.json").read_text())["fits"][0]["fit_error"])


def test_the_gains_file_keeps_what_the_user_wrote(tmp_path, capsys) -> None:
    """Comments before the next table stay with it, CRLF line endings stay CRLF, a refused --out leaves --config
    as it was, and model = "paper" wins over [ilc.identified] with a warning."""
    known_trial(PER_DOF).save(tmp_path / "a.npz")
    gains = tmp_path / "gains.toml"
    _json(capsys, ["identify", str(tmp_path / "a.npz"), "--config", str(gains), "--json"])
    text = gains.read_text()  # the template, then [ilc.identified] at the end: move [safety] after the section
    head, rest = text.split("[safety]", 1)
    safety, section = rest.split("[ilc.identified]", 1)
    rearranged = head + "[ilc.identified]" + section + "\n# my notes about the limits below\n[safety]" + safety
    gains.write_bytes(rearranged.replace("\n", "\r\n").encode())
    _json(capsys, ["identify", str(tmp_path / "a.npz"), "--config", str(gains), "--json"])
    again = gains.read_bytes().decode()
    assert "# my notes about the limits below\r\n[safety]" in again and "\n" not in again.replace("\r\n", "")
    before = gains.read_bytes()
    (tmp_path / "blocker").write_text("a file where --out wants a folder")
    assert (
        cli.main(
            ["identify", str(tmp_path / "a.npz"), "--config", str(gains), "--out", str(tmp_path / "blocker" / "x.json")]
        )
        == 2
    )
    assert gains.read_bytes() == before
    gains.write_bytes(before.replace(b'model = "identified"', b'model = "paper"'))
    argv = ["update", "--method", "ilc", "--log", str(tmp_path / "a.npz"), "--config", str(gains), "--clip"]
    summary = _json(capsys, [*argv, "--out", str(tmp_path / "n.csv"), "--json"])
    assert any("[ilc.identified] is not used" in w for w in summary["warnings"])


def test_identified_plus_paper_keeps_the_paper_model_for_across_updates(tmp_path, capsys) -> None:
    """The state keeps the models as identified: the second update names the same DOFs as the paper's, and does
    not mistake the file's model for another one."""
    known_trial(PER_GROUP, rotations=False).save(tmp_path / "t.npz")
    gains = tmp_path / "gains.toml"
    _json(capsys, ["identify", str(tmp_path / "t.npz"), "--config", str(gains), "--json"])
    gains.write_text(gains.read_text().replace('model = "identified"', 'model = "identified+paper"'))
    argv = ["update", "--method", "ilc", "--log", str(tmp_path / "t.npz"), "--config", str(gains), "--clip", "--json"]
    first = _json(capsys, [*argv, "--out", str(tmp_path / "n1.csv")])
    second = _json(capsys, [*argv, "--out", str(tmp_path / "n2.csv"), "--state", str(tmp_path / "n1.json")])
    for summary in (first, second):
        assert any("stands in for the flagged or unexcited fits of rx, ry, rz" in w for w in summary["warnings"])
    assert not any("differs from the file" in w for w in second["warnings"])
    law = json.loads((tmp_path / "n2.json").read_text())["law"]
    assert law["paper_model_for"] == ["rx", "ry", "rz"] and law["identified"][3]["excited"] is False


def test_the_shipped_example_logs_identify_alike_in_every_layout(capsys) -> None:
    """The example trial as a CSV, a PoseStamped MCAP and franka_ros2's FrankaRobotState MCAP: the same trial, the
    same fits (within 1e-4: the optimizer stops on the logs' rounding); its x response is lag-like (delta at its
    bound, flagged) and it turns no
    rotation (not excited), as the README's walkthrough says."""
    results = [
        _json(capsys, ["identify", str(EXAMPLES / name), "--json"])
        for name in ("panda_trial_000.csv", "panda_trial_000.mcap", "panda_trial_000_franka_ros2.mcap")
    ]
    for result in results[1:]:
        for a, b in zip(result["fits"], results[0]["fits"], strict=True):
            assert a["flagged"] == b["flagged"] and (a["wn"] is None) == (b["wn"] is None)
            if a["wn"] is not None:
                assert a["wn"] == pytest.approx(b["wn"], rel=1e-4) and a["delta"] == pytest.approx(b["delta"], rel=1e-4)
    flagged = {row["dof"]: row["problem"] for row in results[0]["fits"] if row["flagged"]}
    assert "delta at its bound" in flagged["x"] and set(flagged) == {"x", "rx", "ry", "rz"}
    assert results[0]["input"].startswith("ref_pose") and results[1]["input"] == "cmd_pose"
