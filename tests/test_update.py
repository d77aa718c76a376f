"""``ilckit update`` on CSV logs: the same next reference as the in-process law, safety, bad logs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ilckit import cli
from ilckit.control import CartesianImpedance
from ilckit.errors import ConfigError
from ilckit.io.csv_log import read_cartesian_log, write_cartesian_log
from ilckit.learning import IRLC
from ilckit.references import POINT_TO_POINT_DISPLACEMENT, point_to_point
from ilckit.runner import run_trial
from ilckit.sim.plant import Plant
from ilckit.sim.typical import typical_mismatch


@pytest.fixture()
def logged(panda, panda_model, tmp_path):
    position, rotation = panda_model.pose(panda.q_home)
    desired = point_to_point(position, rotation, np.array(POINT_TO_POINT_DISPLACEMENT), 2.0, 1e-3)
    trial = run_trial(Plant(panda, mismatch=typical_mismatch(panda, 0)), CartesianImpedance(panda_model), desired)
    log = write_cartesian_log(trial, tmp_path / "trial0.csv")
    return trial, log, tmp_path / "gains.toml"


def write_config(capsys, config, extra: str = "") -> None:
    capsys.readouterr()
    assert cli.main(["init-config", "--method", "irlc"]) == 0
    config.write_text(capsys.readouterr()[0] + extra)


def test_update_equals_the_in_process_law(capsys, logged, tmp_path) -> None:
    trial, log, config = logged
    write_config(capsys, config)
    out = tmp_path / "next.csv"
    code = cli.main(
        ["update", "--method", "irlc", "--log", str(log), "--config", str(config), "--out", str(out), "--json"]
    )
    summary = json.loads(capsys.readouterr()[0])
    assert code == 0 and {"V", "dV", "max_step", "warnings"} <= set(summary) and summary["dV"] is None
    expected = IRLC(beta=0.5, r_gain=[2.5] * 3 + [0.92] * 3).update(trial).reference.poses
    written = np.loadtxt(out, delimiter=",", skiprows=1)
    np.testing.assert_allclose(written[:, 0], trial.t, atol=1e-12)
    np.testing.assert_allclose(written[:, 1:4], expected[:, :3], atol=1e-9)
    # the same rotations (q and -q are one rotation; the file keeps the sign continuous)
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", written[:, 4:], expected[:, 3:])), 1.0, atol=1e-9)
    assert np.all(np.einsum("ij,ij->i", written[1:, 4:], written[:-1, 4:]) > 0)
    sidecar = json.loads(out.with_suffix(".json").read_text())
    assert len(sidecar["input_sha256"]) == 64 and sidecar["law"]["method"] == "irlc"


def test_existing_out_is_never_overwritten_without_force(capsys, logged, tmp_path) -> None:
    _, log, config = logged
    write_config(capsys, config)
    out = tmp_path / "next.csv"
    out.write_text("keep me")
    argv = ["update", "--method", "irlc", "--log", str(log), "--config", str(config), "--out", str(out)]
    assert cli.main(argv) == 2 and "--force" in capsys.readouterr()[1]
    assert out.read_text() == "keep me"
    assert cli.main([*argv, "--force"]) == 0 and out.read_text().startswith("t,x,y,z")


def test_safety_refuses_or_clips(capsys, logged, tmp_path) -> None:
    _, log, config = logged
    write_config(capsys, config.with_name("tight.toml"), "")
    tight = config.with_name("tight.toml")
    tight.write_text(
        tight.read_text().replace(
            "max_step = [0.03, 0.03, 0.03, 0.1, 0.1, 0.1]", "max_step = [1e-5, 1e-5, 1e-5, 1e-5, 1e-5, 1e-5]"
        )
    )
    out = tmp_path / "next.csv"
    argv = ["update", "--method", "irlc", "--log", str(log), "--config", str(tight), "--out", str(out)]
    assert cli.main(argv) == 2
    err = capsys.readouterr()[1]
    assert "max_step" in err and " at t = " in err and not out.exists()
    assert cli.main([*argv, "--clip", "--json"]) == 0
    summary = json.loads(capsys.readouterr()[0])
    assert max(summary["max_step"]) <= 1e-5 + 1e-15 and any("clipped" in w for w in summary["warnings"])


def test_previous_log_gives_delta_v(capsys, logged, tmp_path) -> None:
    trial, log, config = logged
    write_config(capsys, config)
    argv = ["update", "--method", "irlc", "--log", str(log), "--config", str(config), "--out", str(tmp_path / "n.csv")]
    assert cli.main([*argv, "--previous-log", str(log), "--json"]) == 0
    assert json.loads(capsys.readouterr()[0])["dV"] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda text: "", "empty"),
        (lambda text: text.replace("qw,", "qw_,", 1), "missing column"),
        (lambda text: text.replace(",vx,", ",x,", 1), "appear twice"),
        (lambda text: text.replace("\n0.001,", "\n0.001x,", 1), "not a number"),
        (lambda text: text.replace("\n0.001,", "\nnan,", 1), "finite"),
        (lambda text: text.replace("\n0.002,", "\n0.001,", 1), "does not increase"),
        (lambda text: text.replace("\n0.002,", "\n0.0025,", 1), "sample period"),
    ],
)
def test_bad_logs_fail_with_one_line(capsys, logged, tmp_path, edit, message) -> None:
    _, log, config = logged
    write_config(capsys, config)
    bad = tmp_path / "bad.csv"
    bad.write_text(edit(log.read_text()))
    out = tmp_path / "next.csv"
    code = cli.main(["update", "--method", "irlc", "--log", str(bad), "--config", str(config), "--out", str(out)])
    err = capsys.readouterr()[1].strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("ilckit: error:") and message in err[0]
    assert not out.exists()


def test_quaternions_renormalized_or_refused(logged, tmp_path) -> None:
    trial, _, _ = logged
    scaled = dict(trial.arrays)
    scaled["pose"] = trial["pose"].copy()
    scaled["pose"][:, 3:] *= 1.0005
    scaled["pose"][5, 3:] *= -1.0  # a sign flip
    from ilckit.trial import Trial

    log = write_cartesian_log(Trial(arrays=scaled, metadata={}), tmp_path / "q.csv")
    parsed = read_cartesian_log(log)
    dots = np.einsum("ij,ij->i", parsed.trial["pose"][:, 3:], trial["pose"][:, 3:])
    np.testing.assert_allclose(np.abs(dots), 1.0, atol=1e-12)  # the same rotations, renormalized
    assert any("renormalized" in w for w in parsed.warnings) and any("sign flips" in w for w in parsed.warnings)
    scaled["pose"][:, 3:] *= 1.01
    with pytest.raises(Exception, match="unit quaternions"):
        read_cartesian_log(write_cartesian_log(Trial(arrays=scaled, metadata={}), tmp_path / "q2.csv"))
    millimetres = dict(trial.arrays)
    millimetres["pose"] = trial["pose"].copy()
    millimetres["pose"][:, :3] *= 1000
    with pytest.raises(Exception, match="millimetres"):
        read_cartesian_log(write_cartesian_log(Trial(arrays=millimetres, metadata={}), tmp_path / "mm.csv"))


@pytest.mark.parametrize("method", ["ctrl-ilc", "cmd-ilc"])
def test_joint_update_equals_the_in_process_law(capsys, ra605, ra605_model, tmp_path, method: str) -> None:
    from ilckit.control import ComputedTorque, DisturbanceObserver
    from ilckit.io.csv_log import write_joint_log
    from ilckit.learning import JointILC
    from ilckit.references import sinusoid_mixture

    controller = ComputedTorque(ra605_model, dob=DisturbanceObserver())
    trial = run_trial(
        Plant(ra605, mismatch=typical_mismatch(ra605, 0)), controller, sinusoid_mixture(ra605.q_home, 2.0, 1e-3)
    )
    log = write_joint_log(trial, tmp_path / "joint0.csv")
    config = tmp_path / "gains.toml"
    capsys.readouterr()
    assert cli.main(["init-config", "--method", method]) == 0
    config.write_text(capsys.readouterr()[0])
    out = tmp_path / "next.csv"
    code = cli.main(
        ["update", "--method", method, "--log", str(log), "--config", str(config), "--out", str(out), "--json"]
    )
    assert code == 0 and {"V", "dV", "max_step", "warnings"} <= set(json.loads(capsys.readouterr()[0]))
    kind = "control" if method == "ctrl-ilc" else "command"
    expected = JointILC(controller.kp, controller.kd, 1e-3, kind=kind).update(trial).reference
    learned = expected.feedforward if kind == "control" else expected.offset
    written = np.loadtxt(out, delimiter=",", skiprows=1)
    np.testing.assert_allclose(written[:, 1:], learned, atol=1e-9)


def run_cli(capsys, argv: list[str]) -> tuple[int, dict | None, str]:
    capsys.readouterr()
    code = cli.main(argv)
    out, err = capsys.readouterr()
    return code, (json.loads(out) if code == 0 and "--json" in argv else None), err


def test_ilc_keeps_its_identified_model_in_the_sidecar(capsys, logged, panda, panda_model, tmp_path) -> None:
    from ilckit.learning import QLILC

    trial0, log0, config = logged
    capsys.readouterr()
    assert cli.main(["init-config", "--method", "ilc"]) == 0
    # the Q/L law inverts a poorly identified model of this trial (x: wn 3.3 rad/s, delta 0.05, fit error 27 %) and
    # its second step is metres: this test is about its state, so [safety] is opened wide
    text = capsys.readouterr()[0].split("[safety]")[0]
    wide = "[safety]\nmax_step = 1e3\nworkspace_min = [-1e3, -1e3, -1e3]\nworkspace_max = [1e3, 1e3, 1e3]\n"
    config.write_text(text + wide)
    base = ["update", "--method", "ilc", "--config", str(config), "--json"]
    # by default a flagged fit is refused, naming each DOF and why, and nothing is written
    code, _, err = run_cli(capsys, [*base, "--log", str(log0), "--out", str(tmp_path / "refused.csv")])
    assert code == 2 and "x: delta at its bound" in err and "rx: the input did not move it" in err, err
    assert err.count("\n") == 1 and not list(tmp_path.glob("refused*"))
    # the paper's G_c for the flagged DOFs only, asked for by name
    assert 'model = "identified"' in text
    config.write_text(text.replace('model = "identified"', 'model = "identified+paper"') + wide)
    code, summary, err = run_cli(capsys, [*base, "--log", str(log0), "--out", str(tmp_path / "next1.csv")])
    assert code == 0, err
    assert any("the paper's G_c stands in for the flagged or unexcited fits of x, rx, ry, rz" in w
               for w in summary["warnings"])  # fmt: skip
    assert any("identified from this log" in w for w in summary["warnings"])
    assert len(summary["criterion_margin"]) == 6
    law = QLILC(model="identified+paper")  # the in-process loop: one law object across iterations
    first = law.update(trial0)
    written = np.loadtxt(tmp_path / "next1.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(written[:, 1:4], first.reference.poses[:, :3], atol=1e-9)
    # trial 1 runs the written reference; its log has the commanded columns
    trial1 = run_trial(
        Plant(panda, mismatch=typical_mismatch(panda, 0)), CartesianImpedance(panda_model), first.reference
    )
    trial1.arrays["ref_pose"] = trial0["ref_pose"]
    log1 = write_cartesian_log(trial1, tmp_path / "trial1.csv")
    state = ["--state", str(tmp_path / "next1.json")]
    code, summary, err = run_cli(capsys, [*base, "--log", str(log1), "--out", str(tmp_path / "next2.csv"), *state])
    assert code == 0, err
    assert code == 0 and not any("identified" in w for w in summary["warnings"])
    second = law.update(trial1)
    written = np.loadtxt(tmp_path / "next2.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(written[:, 1:4], second.reference.poses[:, :3], atol=1e-9)
    fits = [json.loads((tmp_path / f"next{i}.json").read_text())["state"]["identified"] for i in (1, 2)]
    # the state keeps the models as identified (x: flagged, the paper's G_c stands in for it, named in paper_model_for)
    assert fits[0] == fits[1] and fits[0][0]["wn"] == pytest.approx(law.identified[0].wn, rel=1e-12)
    assert law.fits[0].wn == 3.78 and law.settings()["paper_model_for"] == ["x", "rx", "ry", "rz"]
    # without the state, the law would re-identify from trial 1: a different model
    again = QLILC(model="identified+paper").update(trial1)
    assert again.reference.poses[:, :3] != pytest.approx(second.reference.poses[:, :3], abs=1e-9)
    # a state of another law is refused
    code, _, err = run_cli(
        capsys, [*base, "--log", str(log1), "--out", str(tmp_path / "n3.csv"), "--state", str(tmp_path / "n.json")]
    )
    assert code == 2 and "does not exist" in err


def test_robot_gives_the_conditions_along_the_log(capsys, logged, tmp_path) -> None:
    trial, log, config = logged
    write_config(capsys, config)
    base = ["update", "--method", "irlc", "--log", str(log), "--robot", "panda", "--json", "--force"]
    code, summary, _ = run_cli(capsys, [*base, "--config", str(config), "--out", str(tmp_path / "n.csv")])
    conditions = summary["conditions"]
    assert code == 0 and conditions["from"] == "logged joints" and conditions["samples"] >= 400
    beta_max = conditions["beta_max"]
    assert 0 < beta_max < 2
    # the closed-form beta_max is the edge: the conditions hold just below it and fail just above
    for factor, holds in ((0.95, True), (1.05, False)):
        text = config.read_text().replace("beta = 0.5", f"beta = {factor * beta_max}")
        (tmp_path / "b.toml").write_text(text)
        code, summary, _ = run_cli(
            capsys, [*base, "--config", str(tmp_path / "b.toml"), "--out", str(tmp_path / "n.csv")]
        )
        assert code == 0 and summary["conditions"]["satisfied"] is holds
        assert any("conditions (18)-(20) fail" in w for w in summary["warnings"]) is not holds
    # without joint columns: inverse kinematics of the measured pose gives the same joints, so the same bound
    header, *rows = log.read_text().splitlines()
    keep = [i for i, name in enumerate(header.split(",")) if not name[:1] == "q" or not name[1:].isdigit()]
    stripped = tmp_path / "no_joints.csv"
    stripped.write_text("\n".join(",".join(r.split(",")[i] for i in keep) for r in [header, *rows]) + "\n")
    base[4] = str(stripped)
    code, summary, _ = run_cli(capsys, [*base, "--config", str(config), "--out", str(tmp_path / "n.csv")])
    assert summary["conditions"]["from"].startswith("inverse kinematics")
    assert summary["conditions"]["beta_max"] == pytest.approx(beta_max, rel=0.02)


def test_resample_onto_the_reference_time_base(capsys, logged, tmp_path) -> None:
    trial, log, config = logged
    write_config(capsys, config)
    reference = tmp_path / "reference.csv"  # the task's reference at 1 kHz
    ref = trial["ref_pose"]
    reference.write_text(
        "t,x,y,z,qx,qy,qz,qw\n"
        + "\n".join(",".join(repr(float(v)) for v in [t, *p]) for t, p in zip(trial.t, ref, strict=True))
    )
    header, *rows = log.read_text().splitlines()
    coarse = tmp_path / "coarse.csv"  # the robot logged at 500 Hz
    coarse.write_text("\n".join([header, *rows[::2]]) + "\n")
    argv = ["update", "--method", "irlc", "--log", str(coarse), "--config", str(config), "--reference", str(reference)]
    code, _, err = run_cli(capsys, [*argv, "--out", str(tmp_path / "n.csv")])
    assert code == 2 and "1001 samples every 0.002 s" in err and "2001 every 0.001 s" in err and "--resample" in err
    assert not (tmp_path / "n.csv").exists()
    code, summary, _ = run_cli(capsys, [*argv, "--out", str(tmp_path / "n.csv"), "--resample", "--json"])
    assert code == 0 and any("resampled" in w for w in summary["warnings"])
    written = np.loadtxt(tmp_path / "n.csv", delimiter=",", skiprows=1)
    expected = IRLC(beta=0.5, r_gain=[2.5] * 3 + [0.92] * 3).update(trial).reference.poses
    np.testing.assert_allclose(written[:, 0], trial.t, atol=1e-12)
    # the even samples are the logged ones: the next reference there is the same to the twist's interpolation
    np.testing.assert_allclose(written[::2, 1:4], expected[::2, :3], atol=1e-9)
    # odd samples: linear interpolation between logged ones; the largest error (about 10 um) is at the first
    # millisecond, where the impedance controller jerks the arm into motion; elsewhere below 5 um
    np.testing.assert_allclose(written[:, 1:4], expected[:, :3], atol=1.5e-5)
    np.testing.assert_allclose(written[3:, 1:4], expected[3:, :3], atol=5e-6)


def test_joint_laws_continue_from_the_state_when_the_log_lacks_the_correction(
    capsys, ra605, ra605_model, tmp_path
) -> None:
    from ilckit.control import ComputedTorque, DisturbanceObserver
    from ilckit.io.csv_log import write_joint_log
    from ilckit.learning import JointILC
    from ilckit.references import sinusoid_mixture

    controller = ComputedTorque(ra605_model, dob=DisturbanceObserver())
    plant = Plant(ra605, mismatch=typical_mismatch(ra605, 0))
    reference = sinusoid_mixture(ra605.q_home, 1.5, 1e-3)
    trial0 = run_trial(plant, controller, reference)
    config = tmp_path / "gains.toml"
    capsys.readouterr()
    assert cli.main(["init-config", "--method", "cmd-ilc"]) == 0
    config.write_text(capsys.readouterr()[0])
    base = ["update", "--method", "cmd-ilc", "--config", str(config), "--json"]
    log0 = write_joint_log(trial0, tmp_path / "trial0.csv")
    assert run_cli(capsys, [*base, "--log", str(log0), "--out", str(tmp_path / "r1.csv")])[0] == 0
    law = JointILC(controller.kp, controller.kd, 1e-3, kind="command")
    first = law.update(trial0).reference
    trial1 = run_trial(plant, controller, first)
    # the robot's log of trial 1 has t, qd, q but not the offset it ran: the state's file supplies it
    header, *rows = write_joint_log(trial1, tmp_path / "full.csv").read_text().splitlines()
    keep = [i for i, name in enumerate(header.split(",")) if not (name[:1] in "ru" and name[1:].isdigit())]
    log1 = tmp_path / "trial1.csv"
    log1.write_text("\n".join(",".join(r.split(",")[i] for i in keep) for r in [header, *rows]) + "\n")
    argv = [*base, "--log", str(log1), "--out", str(tmp_path / "r2.csv"), "--state", str(tmp_path / "r1.json")]
    code, summary, err = run_cli(capsys, argv)
    assert code == 0, err
    assert any("previous update's output" in w for w in summary["warnings"])
    expected = law.update(trial1).reference.offset
    np.testing.assert_allclose(np.loadtxt(tmp_path / "r2.csv", delimiter=",", skiprows=1)[:, 1:], expected, atol=1e-9)
    # without the state the log would read as iteration 0 (no offset): a different, wrong next offset
    code, summary, _ = run_cli(capsys, [*base, "--log", str(log1), "--out", str(tmp_path / "r3.csv")])
    wrong = np.loadtxt(tmp_path / "r3.csv", delimiter=",", skiprows=1)[:, 1:]
    assert np.abs(wrong - expected).max() > 1e-4


@pytest.mark.parametrize(
    ("case", "expected"),
    [
        ("missing config", "does not exist; write one with: ilckit init-config"),
        ("bad toml", "not valid TOML"),
        ("unknown key", "unknown key(s) ['gamma']"),
        ("wrong length", "[impedance].stiffness: give 1 or 6 finite numbers"),
        ("non-positive gain", "positive definite"),
        ("bad out suffix", "give a .csv (reference CSV), a .mcap (ROS 2 bag of PoseStamped) or a .bag"),
        ("state of another law", "is the state of --method cmd-ilc"),
        ("damaged bag", "cannot be read"),
        ("directory", "directory without metadata.yaml"),
    ],
)
def test_bad_configs_states_and_paths_fail_with_one_line(capsys, logged, tmp_path, case, expected) -> None:
    _, log, config = logged
    write_config(capsys, config)
    text = config.read_text()
    out, extra = tmp_path / "next.csv", []
    if case == "missing config":
        config = tmp_path / "none.toml"
    elif case == "bad toml":
        config.write_text(text + "\n[irlc\n")
    elif case == "unknown key":
        config.write_text(text.replace("beta = 0.5", "beta = 0.5\ngamma = 1"))
    elif case == "wrong length":
        config.write_text(text.replace("stiffness = [150, 150, 150, 15, 15, 15]", "stiffness = [150, 150]"))
    elif case == "non-positive gain":
        config.write_text(
            text.replace("stiffness = [150, 150, 150, 15, 15, 15]", "stiffness = [150, -1, 150, 15, 15, 15]")
        )
    elif case == "bad out suffix":
        out = tmp_path / "next.txt"
    elif case == "state of another law":
        (tmp_path / "other.json").write_text(json.dumps({"state": {"method": "cmd-ilc", "file": "r.csv"}}))
        extra = ["--state", str(tmp_path / "other.json")]
    elif case == "damaged bag":
        log = tmp_path / "broken.mcap"
        log.write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 40)
    elif case == "directory":
        log = tmp_path / "a_directory"
        log.mkdir()
    argv = ["update", "--method", "irlc", "--log", str(log), "--config", str(config), "--out", str(out), *extra]
    code = cli.main(argv)
    err = capsys.readouterr()[1].strip().splitlines()
    assert code == 2 and len(err) == 1 and expected in err[0], err
    assert not out.exists()


def test_safety_bounds_must_be_positive_and_the_box_ordered(capsys, logged, tmp_path) -> None:
    _, log, config = logged
    write_config(capsys, config)
    text = config.read_text()
    argv = ["update", "--method", "irlc", "--log", str(log), "--config", str(config), "--out", str(tmp_path / "n.csv")]
    for old, new, expected in (
        ("max_step = [0.03, 0.03, 0.03, 0.1, 0.1, 0.1]", "max_step = -0.5", "must be > 0"),
        ("workspace_max = [1.0, 1.0, 1.3]", "workspace_max = [1.0, 1.0, -1]", "below workspace_max"),
        ("max_step = [0.03, 0.03, 0.03, 0.1, 0.1, 0.1]", "max_stp = 1", "unknown key(s) ['max_stp']"),
        ("max_step = [0.03, 0.03, 0.03, 0.1, 0.1, 0.1]", "max_step = true", "finite numbers"),
        ("[safety]", "[safetyy]", "unknown section(s) ['safetyy']"),
    ):
        config.write_text(text.replace(old, new))
        code, _, err = run_cli(capsys, [*argv, "--clip"])
        assert code == 2 and expected in err, err
        assert not (tmp_path / "n.csv").exists()


def test_clipping_to_the_workspace_keeps_the_step_bound(capsys, logged, tmp_path) -> None:
    trial, log, config = logged
    write_config(capsys, config)
    top = float(trial["ref_pose"][:, 2].min())  # a box that cuts every commanded z below the lowest point
    config.write_text(config.read_text().replace("workspace_max = [1.0, 1.0, 1.3]", f"workspace_max = [1, 1, {top}]"))
    argv = ["update", "--method", "irlc", "--log", str(log), "--config", str(config), "--out", str(tmp_path / "n.csv")]
    code, summary, err = run_cli(capsys, [*argv, "--clip", "--json"])
    if code == 0:  # every clipped sample is within max_step of the commanded reference
        written = np.loadtxt(tmp_path / "n.csv", delimiter=",", skiprows=1)
        assert np.all(written[:, 3] <= top + 1e-12)
        assert np.abs(written[:, 1:4] - trial["cmd_pose"][:, :3]).max() <= 0.03 + 1e-9
        assert max(summary["max_step"][:3]) <= 0.03 + 1e-9
    else:
        assert "the commanded reference itself leaves the workspace" in err


def test_out_never_overwrites_an_input_and_reruns_do_not_wind_up(capsys, logged, tmp_path) -> None:
    _, log, config = logged
    write_config(capsys, config)
    before = log.read_bytes()
    argv = ["update", "--method", "irlc", "--log", str(log), "--config", str(config)]
    code, _, err = run_cli(capsys, [*argv, "--out", str(log), "--force"])
    assert code == 2 and "would overwrite --log" in err and log.read_bytes() == before
    out = tmp_path / "next.csv"
    results = []
    for _ in range(3):  # the same update rerun with --force is the same update
        assert run_cli(capsys, [*argv, "--out", str(out), "--force"])[0] == 0
        results.append(out.read_bytes())
    assert results[0] == results[1] == results[2]
    mode = out.stat().st_mode & 0o777
    assert mode & 0o044 == 0o044 or mode == 0o666 & ~_umask()  # readable like any file the user writes


def _umask() -> int:
    import os

    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_inputs_a_robot_cannot_have_made_are_refused(capsys, logged, tmp_path) -> None:
    _, log, config = logged
    write_config(capsys, config)
    argv = ["update", "--method", "irlc", "--log", str(log), "--config", str(config), "--out", str(tmp_path / "n.csv")]
    code, _, err = run_cli(capsys, [*argv, "--robot", "ra605"])
    assert code == 2 and "forward kinematics" in err
    code, _, err = run_cli(capsys, [*argv, "--robot", "panda", "--ee-frame", "panda_link8"])
    assert code == 2 and "--ee-frame applies to a URDF" in err
    for value, expected in (("-1", "must be a number > 0"), ("1e-9", "1/duration"), ("600", "Nyquist")):
        code, _, err = run_cli(capsys, [*argv, "--filter", value])
        assert code == 2 and expected in err, err
    header, *rows = log.read_text().splitlines()
    index = header.split(",").index("wx")
    cells = rows[5].split(",")
    cells[index] = "1e200"
    rows[5] = ",".join(cells)
    fast = tmp_path / "fast.csv"
    fast.write_text("\n".join([header, *rows]) + "\n")
    code, _, err = run_cli(capsys, [*argv[:4], str(fast), *argv[5:]])
    assert code == 2 and "twist wx = 1e+200 at sample 6" in err
    assert not (tmp_path / "n.csv").exists()


def test_text_encodings_and_trailing_commas(capsys, logged, tmp_path) -> None:
    _, log, config = logged
    write_config(capsys, config)
    text = log.read_text()
    variants = {
        "bom.csv": ("\ufeff" + text).encode(),
        "crlf.csv": text.replace("\n", "\r\n").encode(),
        "trailing.csv": text.replace("\n", ",\n").encode(),
    }
    for name, content in variants.items():
        (tmp_path / name).write_bytes(content)
        argv = ["update", "--method", "irlc", "--log", str(tmp_path / name), "--config", str(config)]
        assert run_cli(capsys, [*argv, "--out", str(tmp_path / f"n_{name}")])[0] == 0, name
    assert (tmp_path / "n_bom.csv").read_bytes() == (tmp_path / "n_crlf.csv").read_bytes()
    (tmp_path / "latin.csv").write_bytes(text.replace("t,x", "t\xe9,x", 1).encode("latin-1"))
    argv = ["update", "--method", "irlc", "--log", str(tmp_path / "latin.csv"), "--config", str(config)]
    code, _, err = run_cli(capsys, [*argv, "--out", str(tmp_path / "n.csv")])
    assert code == 2 and "not a UTF-8 text file" in err


def test_joint_laws_refuse_cartesian_options(capsys, tmp_path) -> None:
    capsys.readouterr()
    assert cli.main(["init-config", "--method", "ctrl-ilc"]) == 0
    (tmp_path / "j.toml").write_text(capsys.readouterr()[0])
    log = tmp_path / "j.csv"
    log.write_text("t,qd1,q1\n0,0,0\n0.001,0,0\n0.002,0,0\n")
    argv = ["update", "--method", "ctrl-ilc", "--log", str(log), "--config", str(tmp_path / "j.toml")]
    for extra, flag in ((["--filter", "5"], "--filter"), (["--robot", "ra605"], "--robot")):
        code, _, err = run_cli(capsys, [*argv, "--out", str(tmp_path / "u.csv"), *extra])
        assert code == 2 and f"{flag} applies to the Cartesian laws" in err


@pytest.mark.parametrize("method", ["irlc", "ilc", "ctrl-ilc", "cmd-ilc"])
def test_each_template_holds_the_presets_it_names(method: str) -> None:
    """The templates restate nothing: every gain and bound parses back to its one source, and the sources hold
    the papers' numbers (K, D, beta, R as printed in the IRLC paper; the DOB paper's kp = wn^2, kd = 2 wn)."""
    import tomllib

    from ilckit.gains import PAPER_BANDWIDTH, PAPER_DAMPING, PAPER_KD, PAPER_KP, PAPER_STIFFNESS
    from ilckit.learning.irlc import PAPER_SETTINGS
    from ilckit.learning.joint_ilc import PAPER_Q_CUTOFFS
    from ilckit.update import template
    from ilckit.update.config import QL_DEFAULTS
    from ilckit.update.safety import CARTESIAN_LIMITS, JOINT_STEP_DEFAULTS

    assert PAPER_STIFFNESS == (150.0,) * 3 + (15.0,) * 3 and PAPER_DAMPING == (50.0,) * 3 + (10.0,) * 3
    assert PAPER_SETTINGS == {"beta": 0.5, "r_gain": (2.5, 2.5, 2.5, 0.92, 0.92, 0.92)}
    assert PAPER_Q_CUTOFFS == (20.0, 13.0, 20.0, 10.0, 13.0, 13.0)
    np.testing.assert_array_equal(PAPER_KP, np.square(PAPER_BANDWIDTH))  # critically damped
    np.testing.assert_array_equal(PAPER_KD, 2.0 * np.asarray(PAPER_BANDWIDTH))
    config = tomllib.loads(template(method))
    if method in ("ctrl-ilc", "cmd-ilc"):
        assert config["controller"] == {"kp": list(PAPER_KP), "kd": list(PAPER_KD)}
        assert config["ilc"] == {"q_cutoff": list(PAPER_Q_CUTOFFS), "lead": 1}
        assert config["safety"] == {"max_step": JOINT_STEP_DEFAULTS[method]}
        return
    assert config["impedance"] == {"stiffness": list(PAPER_STIFFNESS), "damping": list(PAPER_DAMPING)}
    assert config["irlc"]["beta"] == PAPER_SETTINGS["beta"] and config["irlc"]["R"] == list(PAPER_SETTINGS["r_gain"])
    assert config["safety"] == {key: list(value) for key, value in CARTESIAN_LIMITS.items()}
    if method == "ilc":
        assert config["ilc"] == {**QL_DEFAULTS, "model": "identified"}


def test_the_library_call_writes_what_the_command_writes(capsys, logged, tmp_path) -> None:
    """``ilckit.update.run`` is the command without its parser: the same file, sidecar and summary."""
    from ilckit.update import UpdateOptions, run

    _, log, config = logged
    write_config(capsys, config)
    code, summary, _ = run_cli(
        capsys,
        [
            "update",
            "--method",
            "irlc",
            "--log",
            str(log),
            "--config",
            str(config),
            "--out",
            str(tmp_path / "a.csv"),
            "--json",
        ],
    )
    result = run(UpdateOptions(method="irlc", log=str(log), config=str(config), out=str(tmp_path / "b.csv")))
    assert code == 0 and result.out == tmp_path / "b.csv" and result.sidecar == tmp_path / "b.json"
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    assert json.loads(json.dumps(result.summary)) == summary and result.labels == ("x", "y", "z", "rx", "ry", "rz")
    with pytest.raises(ConfigError, match="--method 'pd': choose one of irlc, ilc, ctrl-ilc, cmd-ilc"):
        run(UpdateOptions(method="pd", log=str(log), config=str(config), out=str(tmp_path / "c.csv")))
    assert not (tmp_path / "c.csv").exists()


def test_the_update_package_parses_no_command_line() -> None:
    """No module of ilckit.update imports argparse or reads sys.argv: the command line stays in ilckit.cli."""
    import ast
    import pathlib

    import ilckit.update

    folder = pathlib.Path(ilckit.update.__file__).parent
    files = sorted(folder.glob("*.py"))
    assert len(files) >= 7
    for file in files:
        tree = ast.parse(file.read_text())
        imported = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        imported |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
        assert not {"argparse", "ilckit.cli"} & imported, file.name
        assert "argv" not in {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)}, file.name


def test_joint_summary_keys_keep_their_order(capsys, tmp_path) -> None:
    """The --json summary (and the sidecar) of a joint law: V, dV, the errors, max_step, convergence, warnings."""
    capsys.readouterr()
    assert cli.main(["init-config", "--method", "cmd-ilc"]) == 0
    text = capsys.readouterr()[0]
    for old, new in (("[20, 13, 20, 10, 13, 13]", "20"), ("[3600, 1600, 1225, 2500, 5625, 11025]", "3600")):
        text = text.replace(old, new)
    (tmp_path / "j.toml").write_text(text.replace("[120, 80, 70, 100, 150, 210]", "120"))
    t = np.arange(200) * 1e-3
    rows = [",".join(f"{v:.6g}" for v in (tk, np.sin(tk), 0.99 * np.sin(tk))) for tk in t]
    (tmp_path / "j.csv").write_text("t,qd1,q1\n" + "\n".join(rows) + "\n")
    argv = ["update", "--method", "cmd-ilc", "--log", str(tmp_path / "j.csv"), "--config", str(tmp_path / "j.toml")]
    capsys.readouterr()
    assert cli.main([*argv, "--out", str(tmp_path / "r.csv"), "--json"]) == 0
    summary = json.loads(capsys.readouterr()[0])
    order = ["V", "dV", "rms_error", "final_error", "max_step", "convergence", "warnings"]
    assert list(summary) == order and list(json.loads((tmp_path / "r.json").read_text())["summary"]) == order


def test_ilc_with_filter_names_the_missing_impedance_first(capsys, logged, tmp_path) -> None:
    """The checks keep their order: a gains file without [impedance] is named before --filter's refusal for ilc."""
    _, log, config = logged
    capsys.readouterr()
    assert cli.main(["init-config", "--method", "ilc"]) == 0
    text = capsys.readouterr()[0]
    config.write_text(
        text.replace("[impedance]", "# no impedance").replace("stiffness =", "# ").replace("damping =", "# ")
    )
    argv = ["update", "--method", "ilc", "--log", str(log), "--config", str(config), "--out", str(tmp_path / "n.csv")]
    code, _, err = run_cli(capsys, [*argv, "--filter", "5"])
    assert code == 2 and "[impedance] needs stiffness and damping" in err
    config.write_text(text)
    code, _, err = run_cli(capsys, [*argv, "--filter", "5"])
    assert code == 2 and "--filter applies to --method irlc" in err and not (tmp_path / "n.csv").exists()
