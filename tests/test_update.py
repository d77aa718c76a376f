"""``ilckit update`` on CSV logs: the same next reference as the in-process law, safety, bad logs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ilckit import cli
from ilckit.control import CartesianImpedance
from ilckit.io.csv_log import read_cartesian_log, write_cartesian_log
from ilckit.learning import IRLC
from ilckit.references import POINT_TO_POINT_DISPLACEMENT, point_to_point
from ilckit.robots import typical_mismatch
from ilckit.runner import run_trial
from ilckit.sim.plant import Plant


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
