"""The ``ilckit`` command line and the user-facing errors behind it.

Contract (see ``ilckit.cli``): every error a user can cause prints exactly one line
``ilckit: error: ...`` on stderr that names the field, exits with code 2, shows no
traceback and leaves an existing ``--out`` file untouched.
"""

from __future__ import annotations

import functools
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ilckit import cli
from ilckit.control import CartesianImpedance, ComputedTorque
from ilckit.errors import ConfigError, IlckitError, RobotError, TrajectoryError
from ilckit.geometry import matrix_to_quat
from ilckit.model import NominalModel
from ilckit.references import (
    CartesianReference,
    JointReference,
    check_time,
    load_reference_csv,
    point_to_point,
    sinusoid_mixture,
)
from ilckit.robots import build_robot, get_robot
from ilckit.robots.panda import robots_dir
from ilckit.robots.ra605 import URDF_PATH as RA605_URDF
from ilckit.sim.plant import Plant
from ilckit.sim.plants import get_plant
from ilckit.sim.typical import typical_mismatch
from ilckit.trial import Trial
from ilckit.validate import positive_diagonal

DT = 1e-3
TINY = 20  # samples in the small CSV references (0.019 s: simulates in milliseconds)
CART = ["t", "x", "y", "z", "qx", "qy", "qz", "qw"]
JOINTS = ["t"] + [f"q{i}" for i in range(1, 7)]


def panda_urdf() -> Path:
    return robots_dir() / "panda_description" / "urdf" / "panda.urdf"


# ---------------------------------------------------------------------------------------------
# helpers


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    """Run every test in its own folder, so that a default ``--out trial.npz`` lands there."""
    monkeypatch.chdir(tmp_path)


def run(argv, capsys):
    """``ilckit ARGV`` in-process: (exit code, stdout, stderr); argparse's SystemExit counts as an exit."""
    try:
        code = cli.main([str(a) for a in argv])
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def assert_user_error(code, err, *words):
    """Exit 2, no traceback, exactly one stderr line ``ilckit: error: ...`` containing ``words``."""
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, f"expected one error line, got:\n{err}"
    assert lines[0].startswith("ilckit: error: "), lines[0]
    line = lines[0].replace(os.getcwd(), "<tmp>")  # the words must come from the message, not a file name
    for word in words:
        assert word in line, f"{word!r} not in {line!r}"
    assert code == 2


def write_csv(path, header, rows) -> Path:
    path = Path(path)
    text = [",".join(header)] + [",".join(v if isinstance(v, str) else repr(float(v)) for v in row) for row in rows]
    path.write_text("\n".join(text) + "\n")
    return path


@functools.cache
def panda_home_pose() -> tuple[float, ...]:
    model = NominalModel(get_robot("panda"))
    position, rotation = model.pose(model.robot.q_home)
    return (*position, *matrix_to_quat(rotation[None])[0])


def joint_rows(n=TINY, dt=DT):
    from ilckit.robots.ra605 import Q_HOME

    return [[k * dt, *Q_HOME] for k in range(n)]


def cart_rows(n=TINY, dt=DT):
    return [[k * dt, *panda_home_pose()] for k in range(n)]


def with_value(rows, row, col, value):
    rows = [list(r) for r in rows]
    rows[row][col] = value
    return rows


@pytest.fixture()
def existing_out(tmp_path) -> Path:
    """A valid trial file that a failing command must leave byte-identical."""
    t = np.arange(5) * DT
    trial = Trial(arrays={"t": t, "q": np.ones((5, 6)), "qd": np.zeros((5, 6)), "tau": np.zeros((5, 6))}, metadata={})
    return trial.save(tmp_path / "keep.npz")


# ---------------------------------------------------------------------------------------------
# bad input on the command line: one line, exit 2, no traceback, --out untouched

# (id, argv after "simulate", words the message must contain); "{X}" names a file made by `files`
BAD_INPUT = [
    # robot
    ("robot-unknown", ["--robot", "nope"], ["robot 'nope'", "unknown", "panda, ra605"]),
    ("robot-urdf-missing", ["--robot", "{tmp}/missing.urdf", "--ee-frame", "tool0"], ["urdf", "does not exist"]),
    ("robot-urdf-no-ee-frame", ["--robot", "{panda_urdf}"], ["--ee-frame"]),
    (
        "robot-ee-frame-unknown",
        ["--robot", "{panda_urdf}", "--ee-frame", "X"],
        ["ee_frame 'X'", "is not a link of the URDF", "candidates"],
    ),
    ("robot-urdf-not-xml", ["--robot", "{not_xml}", "--ee-frame", "tool0"], ["urdf", "not valid XML"]),
    (
        "lock-unknown-joint",
        ["--robot", "{panda_urdf}", "--ee-frame", "panda_hand_tcp", "--lock", "nonexistent=0"],
        ["joint 'nonexistent'", "does not exist"],
    ),
    (
        "lock-fixed-joint",
        ["--robot", "{panda_urdf}", "--ee-frame", "panda_hand_tcp", "--lock", "panda_hand_joint=0"],
        ["lock", "panda_hand_joint", "already fixed"],
    ),
    (
        "lock-no-equals",
        ["--robot", "{panda_urdf}", "--lock", "panda_joint7"],
        ["--lock 'panda_joint7'", "JOINT=POSITION"],
    ),
    ("lock-not-a-number", ["--robot", "{panda_urdf}", "--lock", "panda_joint7=abc"], ["--lock 'abc'", "numbers"]),
    (
        "plant-urdf",
        ["--robot", "{ra605_urdf}", "--ee-frame", "tool0", "--plant", "estimate"],
        ["--plant estimate", "URDF robot has none"],
    ),
    ("plant-unknown", ["--plant", "nope"], ["--plant 'nope'", "calibrated, estimate"]),
    ("plant-other-robot", ["--robot", "ra605", "--plant", "{panda_plant}"], ["plant of panda", "not of ra605"]),
    ("plant-default-without-mismatch", ["--mismatch", "none", "--plant", "calibrated"], ["--plant calibrated"]),
    (
        "plant-without-mismatch",
        ["--mismatch", "none", "--plant", "estimate"],
        ["--plant estimate", "--mismatch typical"],
    ),
    # impedance gains
    ("stiffness-negative", ["--stiffness", "150,150,-1,15,15,15"], ["stiffness K[2] = -1.0", "positive definite"]),
    ("stiffness-zero", ["--stiffness", "0,150,150,15,15,15"], ["stiffness K[0] = 0.0", "positive definite"]),
    ("stiffness-nan", ["--stiffness", "150,150,150,nan,15,15"], ["stiffness K[3] = nan"]),
    ("stiffness-length", ["--stiffness", "150,150,150,15,15"], ["stiffness K has 5 values, expected 6"]),
    ("stiffness-text", ["--stiffness", "stiff"], ["--stiffness 'stiff'", "comma-separated numbers"]),
    ("damping-zero", ["--damping", "50,50,0,10,10,10"], ["damping D[2] = 0.0", "positive definite"]),
    ("damping-negative", ["--damping", "50,50,50,10,10,-10"], ["damping D[5] = -10.0", "positive definite"]),
    ("damping-text", ["--damping", "50;50"], ["--damping '50;50'"]),
    # computed-torque gains and DOB
    ("bandwidth-length", ["--robot", "ra605", "--bandwidth", "30,30"], ["bandwidth has 2 values, expected 6"]),
    ("bandwidth-negative", ["--robot", "ra605", "--bandwidth", "-30"], ["bandwidth", "positive definite"]),
    ("dob-cutoff-nyquist", ["--robot", "ra605", "--dob", "--dob-cutoff", "600"], ["dob cutoff", "Nyquist"]),
    ("dob-cutoff-negative", ["--robot", "ra605", "--dob", "--dob-cutoff=-5,15,8,15,30,30"], ["dob cutoff[0] = -5.0"]),
    ("dob-cutoff-text", ["--robot", "ra605", "--dob", "--dob-cutoff", "fast"], ["--dob-cutoff 'fast'"]),
    ("dob-cutoff-two", ["--robot", "ra605", "--dob", "--dob-cutoff", "15,15"], ["dob"]),
    # sample period, duration, substeps
    ("dt-zero", ["--dt", "0"], ["--dt 0.0", "sample period must be > 0"]),
    ("dt-negative", ["--dt", "-0.001"], ["--dt -0.001", "sample period must be > 0"]),
    ("dt-nan", ["--dt", "nan"], ["--dt nan", "sample period"]),
    ("dt-inf", ["--dt", "inf"], ["--dt inf", "sample period"]),
    ("duration-zero", ["--duration", "0"], ["--duration 0.0", "> 0"]),
    ("duration-negative", ["--duration", "-1"], ["--duration -1.0", "> 0"]),
    ("duration-nan", ["--duration", "nan"], ["--duration nan"]),
    ("duration-shorter-than-ramps", ["--robot", "ra605", "--duration", "0.9"], ["duration = 0.9 s", "ramp"]),
    ("substeps-zero", ["--substeps", "0", "--reference", "{cart}"], ["substeps = 0", ">= 1"]),
    # reference: name, kind, file contents
    ("reference-unknown", ["--reference", "bogus"], ["--reference 'bogus'", "point-to-point, sinusoids"]),
    ("reference-joint-for-impedance", ["--robot", "panda", "--reference", "{joint}"], ["impedance", "Cartesian"]),
    (
        "reference-cartesian-for-ct",
        ["--robot", "ra605", "--reference", "{cart}"],
        ["computed-torque", "joint reference"],
    ),
    (
        "reference-ct-explicit",
        ["--robot", "panda", "--controller", "computed-torque", "--reference", "{cart}"],
        ["computed-torque", "joint reference"],
    ),
    ("csv-nan-joint", ["--robot", "ra605", "--reference", "{joint_nan}"], ["reference.q", "NaN", "sample 5"]),
    ("csv-nan-cartesian", ["--robot", "panda", "--reference", "{cart_nan}"], ["reference poses", "NaN", "sample 7"]),
    ("csv-inf", ["--robot", "ra605", "--reference", "{joint_inf}"], ["NaN or infinite", "sample 2"]),
    ("csv-nan-time", ["--robot", "ra605", "--reference", "{t_nan}"], ["reference.t", "sample 3 is nan", "finite"]),
    ("csv-row-too-short", ["--robot", "ra605", "--reference", "{short_rows}"], ["every row must have 7 values"]),
    ("csv-too-few-joints", ["--robot", "ra605", "--reference", "{three_joints}"], ["3 joint columns", "'ra605' has 6"]),
    (
        "csv-too-many-joints",
        ["--robot", "ra605", "--reference", "{seven_joints}"],
        ["7 joint columns", "'ra605' has 6"],
    ),
    ("csv-unknown-columns", ["--robot", "ra605", "--reference", "{unknown_cols}"], ["columns", "neither Cartesian"]),
    ("csv-no-time-column", ["--robot", "ra605", "--reference", "{no_t}"], ["no 't' column"]),
    ("csv-not-a-number", ["--robot", "ra605", "--reference", "{text_cell}"], ["'abc'", "must be a number"]),
    ("csv-header-only", ["--robot", "ra605", "--reference", "{header_only}"], ["header row and at least 2 samples"]),
    ("csv-empty", ["--robot", "ra605", "--reference", "{empty}"], ["header row and at least 2 samples"]),
    ("csv-time-decreasing", ["--robot", "ra605", "--reference", "{t_back}"], ["sample period", "times must increase"]),
    (
        "csv-time-repeated",
        ["--robot", "panda", "--reference", "{t_same}"],
        ["sample period 0 s", "times must increase"],
    ),
    ("csv-time-nonuniform", ["--robot", "ra605", "--reference", "{t_uneven}"], ["sample periods range", "uniform"]),
    (
        "csv-period-vs-dt",
        ["--robot", "ra605", "--reference", "{joint}", "--dt", "0.002"],
        ["sample period 0.001", "--dt"],
    ),
    (
        "csv-shorter-than-duration",
        ["--robot", "ra605", "--reference", "{joint}", "--duration", "1"],
        ["--duration 1.0"],
    ),
    ("csv-zero-quaternion", ["--robot", "panda", "--reference", "{zero_quat}"], ["quaternion", "sample 4", "zero"]),
]


@pytest.fixture()
def files(tmp_path) -> dict[str, str]:
    """Every file the BAD_INPUT cases name."""
    rows, crow = joint_rows(), cart_rows()
    made = {
        "joint": write_csv(tmp_path / "joint.csv", JOINTS, rows),
        "cart": write_csv(tmp_path / "cart.csv", CART, crow),
        "joint_nan": write_csv(tmp_path / "joint_nan.csv", JOINTS, with_value(rows, 5, 3, "nan")),
        "cart_nan": write_csv(tmp_path / "cart_nan.csv", CART, with_value(crow, 7, 4, "NaN")),
        "joint_inf": write_csv(tmp_path / "joint_inf.csv", JOINTS, with_value(rows, 2, 1, "inf")),
        "t_nan": write_csv(tmp_path / "t_nan.csv", JOINTS, with_value(rows, 3, 0, "nan")),
        "short_rows": write_csv(tmp_path / "short_rows.csv", JOINTS, [r[:-1] for r in rows]),
        "three_joints": write_csv(tmp_path / "three.csv", JOINTS[:4], [r[:4] for r in rows]),
        "seven_joints": write_csv(tmp_path / "seven.csv", [*JOINTS, "q7"], [[*r, 0.0] for r in rows]),
        "unknown_cols": write_csv(tmp_path / "unknown.csv", ["t", "a", "b", "c"], [r[:4] for r in rows]),
        "no_t": write_csv(tmp_path / "no_t.csv", ["time", *JOINTS[1:]], rows),
        "text_cell": write_csv(tmp_path / "text.csv", JOINTS, with_value(rows, 4, 2, "abc")),
        "header_only": write_csv(tmp_path / "header_only.csv", JOINTS, rows[:1]),
        "t_back": write_csv(tmp_path / "t_back.csv", JOINTS, with_value(rows, 4, 0, 0.0025)),
        "t_same": write_csv(tmp_path / "t_same.csv", CART, with_value(crow, 6, 0, crow[5][0])),
        "t_uneven": write_csv(tmp_path / "t_uneven.csv", JOINTS, with_value(rows, 10, 0, 0.0105)),
        "zero_quat": write_csv(
            tmp_path / "zero_quat.csv", CART, [r[:4] + [0.0] * 4 if i == 4 else r for i, r in enumerate(crow)]
        ),
    }
    (tmp_path / "empty.csv").write_text("")
    (tmp_path / "not_xml.urdf").write_text("this is <not xml")
    made["empty"] = tmp_path / "empty.csv"
    made["not_xml"] = tmp_path / "not_xml.urdf"
    made["panda_plant"] = get_plant("panda", "estimate").save(tmp_path / "panda_plant.json")
    return {
        **{k: str(v) for k, v in made.items()},
        "tmp": str(tmp_path),
        "panda_urdf": str(panda_urdf()),
        "ra605_urdf": str(RA605_URDF),
    }


def fill(argv, files):
    return [a.format(**files) for a in argv]


@pytest.mark.parametrize(("argv", "words"), [c[1:] for c in BAD_INPUT], ids=[c[0] for c in BAD_INPUT])
def test_bad_input_is_one_error_line_and_exit_2(argv, words, files, existing_out, tmp_path, capsys):
    before = existing_out.read_bytes()
    listing = sorted(p.name for p in tmp_path.iterdir())
    code, out, err = run(["simulate", *fill(argv, files), "--out", existing_out, "--quiet"], capsys)
    assert_user_error(code, err, *words)
    assert "wrote" not in out
    # no lost data: the old trial is byte-identical and nothing else was written
    assert existing_out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == listing


def test_error_output_is_a_single_line_even_for_long_messages(files, capsys):
    """The ee-frame message lists every frame of the Panda: still one line."""
    code, _, err = run(["simulate", "--robot", files["panda_urdf"], "--ee-frame", "nope"], capsys)
    assert_user_error(code, err, "all links:", "panda_hand_tcp", "panda_link0")


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["simulate", "--dt", "0", "--out", "keep.npz"], ["--dt 0.0", "sample period"]),
        (
            ["simulate", "--robot", "{panda_urdf}", "--ee-frame", "panda_hand_tcp", "--lock", "nonexistent=0"],
            ["joint 'nonexistent'"],
        ),
        (["simulate", "--stiffness", "150,150,-1,15,15,15", "--out", "keep.npz"], ["stiffness K[2]"]),
    ],
    ids=["dt-zero", "lock-unknown", "stiffness-negative"],
)
def test_real_process_exits_with_2(argv, words, files, existing_out, tmp_path):
    before = existing_out.read_bytes()
    proc = subprocess.run(
        [sys.executable, "-m", "ilckit.cli", *fill(argv, files)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert_user_error(proc.returncode, proc.stderr, *words)
    assert proc.stdout == ""
    assert existing_out.read_bytes() == before
    assert not (tmp_path / "trial.npz").exists()


def test_missing_example_robot_data_is_a_user_error(monkeypatch, tmp_path, capsys):
    """Without example-robot-data the Panda cannot be built: say which package to install."""
    import sysconfig

    monkeypatch.setattr(sysconfig, "get_paths", lambda: dict.fromkeys(("purelib", "platlib", "data"), str(tmp_path)))
    code, _, err = run(["robots"], capsys)
    assert_user_error(code, err, "example-robot-data", "pip install")


def test_keyboard_interrupt_exits_130(monkeypatch, capsys):
    def interrupted(_args):
        raise KeyboardInterrupt

    from ilckit.cli import simulate

    monkeypatch.setattr(simulate, "cmd_robots", interrupted)
    code, _, err = run(["robots"], capsys)
    assert code == 130
    assert err.strip() == "ilckit: interrupted"


# ---------------------------------------------------------------------------------------------
# regressions of bugs found and fixed in src


@pytest.mark.parametrize(
    "argv",
    [["simulate", "--dt", "abc"], ["simulate", "--controller", "pid"], ["simulate", "--substeps", "1.5"]],
    ids=["dt-text", "controller-choice", "substeps-float"],
)
def test_argparse_errors_follow_the_one_line_contract(argv, capsys):
    code, _, err = run(argv, capsys)
    assert_user_error(code, err, argv[1])


@pytest.mark.parametrize("mismatch", ["typical", "none"])
def test_negative_seed_is_a_user_error(mismatch, files, capsys):
    code, _, err = run(
        ["simulate", "--robot", "ra605", "--reference", files["joint"], "--mismatch", mismatch, "--seed", "-1"], capsys
    )
    assert_user_error(code, err, "--seed")


def test_simulate_runs_the_named_plant_and_records_it(files, capsys):
    """--plant picks the plant of --mismatch typical; the RA605's controller gets that plant's F0."""
    for name in ("calibrated", "estimate"):
        code, _, err = run(
            ["simulate", "--robot", "ra605", "--reference", files["joint"], "--plant", name, "--quiet"], capsys
        )
        assert code == 0, err
        meta = Trial.load("trial.npz").metadata
        spec = get_plant("ra605", name)
        assert meta["plant"]["name"] == name
        assert meta["mismatch"]["armature"] == pytest.approx(spec.mismatch(0).armature, rel=1e-12)
        viscous, coulomb = spec.nominal_friction or ((0.0,) * 6, (0.0,) * 6)
        assert meta["controller"]["friction_viscous"] == pytest.approx(viscous, rel=1e-12)
        assert meta["controller"]["friction_coulomb"] == pytest.approx(coulomb, rel=1e-12)


def test_single_dob_cutoff_applies_to_every_joint(files, capsys):
    code, _, err = run(
        ["simulate", "--robot", "ra605", "--dob", "--dob-cutoff", "10", "--reference", files["joint"], "--quiet"],
        capsys,
    )
    assert code == 0, err
    assert Trial.load("trial.npz").metadata["controller"]["dob"]["cutoff_hz"] == [10.0] * 6


def test_lock_with_a_builtin_robot_is_not_silently_ignored(capsys):
    # --reference bogus fails later, so that a buggy build does not simulate
    code, _, err = run(["simulate", "--robot", "panda", "--lock", "nonexistent=0", "--reference", "bogus"], capsys)
    assert_user_error(code, err, "lock")


@pytest.mark.parametrize("extra", [True, False], ids=["row-too-long", "row-too-short"])
def test_ragged_csv_says_how_many_values_a_row_needs(extra, tmp_path, capsys):
    rows = joint_rows()
    rows[3] = [*rows[3], 1.0] if extra else rows[3][:-1]
    path = write_csv(tmp_path / "ragged.csv", JOINTS, rows)
    code, _, err = run(["simulate", "--robot", "ra605", "--reference", path], capsys)
    assert_user_error(code, err, "7 values")
    assert "must be a number" not in err


def test_bad_plot_path_is_a_user_error_and_keeps_out(files, existing_out, capsys):
    before = existing_out.read_bytes()
    argv = ["simulate", "--robot", "ra605", "--reference", files["joint"], "--out", existing_out, "--quiet"]
    code, _, err = run([*argv, "--plot", "trial.pngg"], capsys)
    assert_user_error(code, err, "--plot")
    assert existing_out.read_bytes() == before


@pytest.mark.parametrize("where", ["inside-a-file", "a-directory"])
def test_unwritable_out_is_a_user_error(where, files, tmp_path, capsys):
    out = Path(files["joint"]) / "trial.npz" if where == "inside-a-file" else tmp_path
    code, _, err = run(["simulate", "--robot", "ra605", "--reference", files["joint"], "--out", out], capsys)
    assert_user_error(code, err, "--out")


# ---------------------------------------------------------------------------------------------
# happy paths


def test_robots_lists_panda_and_ra605(capsys):
    code, out, err = run(["robots"], capsys)
    assert code == 0
    assert err == ""
    lines = {line.split()[0]: line for line in out.splitlines()}
    for name in ("panda", "ra605"):
        assert name in lines
        assert lines[name].split()[1:3] == ["6", "DOF"]


def test_robots_in_a_real_process(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "ilckit.cli", "robots"], cwd=tmp_path, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0
    assert [line.split()[:3] for line in proc.stdout.splitlines()][:2] == [["panda", "6", "DOF"], ["ra605", "6", "DOF"]]


def test_simulate_ra605_with_dob_writes_trial_and_plot(capsys):
    argv = ["simulate", "--robot", "ra605", "--dob", "--duration", "1.5", "--out", "ra.npz", "--plot", "ra.png"]
    code, out, err = run([*argv, "--quiet"], capsys)
    assert code == 0, err
    assert err == ""  # --quiet: no progress bar
    assert "wrote ra.npz (1501 samples, 1.500 s)" in out
    assert "joint RMS error [deg]" in out
    png = Path("ra.png").read_bytes()
    assert len(png) > 1000
    assert png.startswith(b"\x89PNG\r\n\x1a\n")

    trial = Trial.load("ra.npz")
    n = 1501
    assert trial.t.shape == (n,)
    assert trial.t[-1] == pytest.approx(1.5, abs=1e-12)
    assert trial.dt == pytest.approx(DT, rel=1e-9)
    for name in ("q", "qd", "tau", "q_true", "q_des", "qd_des", "qdd_des", "term_u_dob", "term_u_fb"):
        assert trial[name].shape == (n, 6), name
        assert np.all(np.isfinite(trial[name])), name
    meta = trial.metadata
    assert meta["robot"]["name"] == "ra605"
    assert meta["controller"]["kind"] == "computed-torque"
    assert meta["controller"]["dob"]["cutoff_hz"] == [15.0, 15.0, 8.0, 15.0, 30.0, 30.0]
    assert meta["reference_kind"] == "joint"
    assert meta["dt"] == DT
    # computed torque + DOB tracks the paper's sinusoids to well under a degree
    rms_deg = np.degrees(np.sqrt(np.mean((trial["q_des"] - trial["q"]) ** 2, axis=0)))
    assert np.all(rms_deg < 1.0), rms_deg


def test_simulate_panda_writes_cartesian_trial(capsys):
    code, out, err = run(["simulate", "--robot", "panda", "--duration", "1.5", "--out", "p.npz", "--quiet"], capsys)
    assert code == 0, err
    assert "wrote p.npz (1501 samples, 1.500 s)" in out
    assert "TCP position error" in out
    trial = Trial.load("p.npz")
    n = 1501
    assert trial["pose"].shape == (n, 7)
    assert trial["twist"].shape == (n, 6)
    assert trial["cmd_pose"].shape == (n, 7)
    assert trial["q"].shape == (n, 6)
    np.testing.assert_allclose(np.linalg.norm(trial["pose"][:, 3:], axis=1), 1.0, atol=1e-12)
    # the trial starts at the reference's first pose (inverse kinematics of the nominal model)
    np.testing.assert_allclose(trial["pose"][0, :3], trial["cmd_pose"][0, :3], atol=1e-8)
    # the point-to-point reference moves by (0.05, 0.15, 0.05) m
    np.testing.assert_allclose(trial["cmd_pose"][-1, :3] - trial["cmd_pose"][0, :3], [0.05, 0.15, 0.05], atol=1e-12)
    # twist = J qd agrees with the backward difference of the TCP position (qd is that difference)
    velocity = np.diff(trial["pose"][:, :3], axis=0) / DT
    assert np.max(np.abs(velocity - trial["twist"][1:, :3])) < 0.02  # [m/s], O(h) discretization
    meta = trial.metadata
    assert meta["controller"]["kind"] == "impedance"
    assert meta["controller"]["stiffness"] == [150.0, 150.0, 150.0, 15.0, 15.0, 15.0]
    assert meta["reference_kind"] == "cartesian"


def test_simulate_panda_gains_reach_the_metadata(capsys):
    argv = ["simulate", "--robot", "panda", "--duration", "1.1", "--out", "g.npz", "--quiet"]
    code, _, err = run([*argv, "--stiffness", "300", "--damping", "60,60,60,12,12,12", "--mismatch", "none"], capsys)
    assert code == 0, err
    controller = Trial.load("g.npz").metadata["controller"]
    assert controller["stiffness"] == [300.0] * 6
    assert controller["damping"] == [60.0, 60.0, 60.0, 12.0, 12.0, 12.0]


def test_cartesian_csv_round_trip(tmp_path, capsys):
    """A trial's measured pose, written as a Cartesian CSV, is the next trial's reference."""
    code, _, err = run(["simulate", "--robot", "panda", "--duration", "1.2", "--out", "first.npz", "--quiet"], capsys)
    assert code == 0, err
    first = Trial.load("first.npz")
    rows = np.column_stack([first.t, first["pose"]])
    csv = write_csv(tmp_path / "pose.csv", CART, rows)

    code, out, err = run(["simulate", "--robot", "panda", "--reference", csv, "--out", "second.npz", "--quiet"], capsys)
    assert code == 0, err
    assert "wrote second.npz (1201 samples, 1.200 s)" in out
    second = Trial.load("second.npz")
    np.testing.assert_allclose(second.t, first.t, rtol=0, atol=1e-15)
    np.testing.assert_allclose(second["cmd_pose"][:, :3], first["pose"][:, :3], rtol=0, atol=1e-15)
    # same rotation: the quaternions agree up to sign
    dots = np.abs(np.sum(second["cmd_pose"][:, 3:] * first["pose"][:, 3:], axis=1))
    np.testing.assert_allclose(dots, 1.0, atol=1e-12)
    # and the second trial starts where the first one did
    np.testing.assert_allclose(second["pose"][0, :3], first["pose"][0, :3], atol=1e-8)


def test_joint_csv_reference_trimmed_to_duration(files, capsys):
    argv = ["simulate", "--robot", "ra605", "--reference", files["joint"], "--duration", "0.01", "--out", "j.npz"]
    code, out, err = run([*argv, "--quiet"], capsys)
    assert code == 0, err
    assert "wrote j.npz (11 samples, 0.010 s)" in out
    trial = Trial.load("j.npz")
    assert trial.t.shape == (11,)
    from ilckit.robots.ra605 import Q_HOME

    np.testing.assert_allclose(trial["q_des"], np.tile(Q_HOME, (11, 1)), rtol=0, atol=1e-15)
    np.testing.assert_allclose(trial["qd_des"], 0.0, atol=1e-12)


def test_simulate_user_urdf_with_locked_joints(capsys):
    argv = ["simulate", "--robot", panda_urdf(), "--ee-frame", "panda_hand_tcp", "--mismatch", "none"]
    locks = ["--lock", "panda_joint7=1.5708", "--lock", "panda_finger_joint1=0", "--lock", "panda_finger_joint2=0.0"]
    code, _, err = run([*argv, *locks, "--duration", "1.1", "--out", "u.npz", "--quiet"], capsys)
    assert code == 0, err
    trial = Trial.load("u.npz")
    assert trial["q"].shape == (1101, 6)
    assert trial.metadata["robot"]["locked"] == {
        "panda_joint7": 1.5708,
        "panda_finger_joint1": 0.0,
        "panda_finger_joint2": 0.0,
    }


def test_default_out_is_trial_npz_in_the_working_folder(files, tmp_path, capsys):
    code, out, err = run(["simulate", "--robot", "ra605", "--reference", files["joint"]], capsys)
    assert code == 0, err
    assert "wrote trial.npz" in out
    assert Trial.load(tmp_path / "trial.npz").t.shape == (TINY,)
    assert "\r" not in err  # 0.019 s: no progress bar by default


# ---------------------------------------------------------------------------------------------
# the same errors at the API level


def test_get_robot_errors():
    with pytest.raises(RobotError, match="robot 'nope' is unknown"):
        get_robot("nope")
    with pytest.raises(RobotError, match="end-effector frame"):
        get_robot(str(panda_urdf()))
    with pytest.raises(RobotError, match="does not exist"):
        get_robot("/no/such/robot.urdf", ee_frame="tool0")
    with pytest.raises(RobotError, match="joint 'nonexistent' does not exist"):
        get_robot(str(panda_urdf()), ee_frame="panda_hand_tcp", lock={"nonexistent": 0.0})


def test_robot_errors_are_ilckit_and_value_errors():
    with pytest.raises(ValueError):
        get_robot("nope")
    for error in (ConfigError, RobotError, TrajectoryError):
        assert issubclass(error, IlckitError)
        assert issubclass(error, ValueError)


def test_build_robot_errors():
    urdf = panda_urdf()
    with pytest.raises(RobotError, match="ee_frame 'tool0' is not a link of the URDF"):
        build_robot(urdf, ee_frame="tool0")
    moving = [f"panda_joint{i}" for i in range(1, 8)] + ["panda_finger_joint1", "panda_finger_joint2"]
    with pytest.raises(RobotError, match="no moving joints left"):
        build_robot(urdf, ee_frame="panda_hand_tcp", lock={**dict.fromkeys(moving, 0.0), "panda_joint4": -1.0})
    with pytest.raises(RobotError, match="q_home has 3 values, expected one per joint"):
        build_robot(urdf, ee_frame="panda_hand_tcp", q_home=[0.0, 0.1, 0.2])
    with pytest.raises(RobotError, match="tau_max has 2 values"):
        build_robot(urdf, ee_frame="panda_hand_tcp", tau_max=[1.0, 2.0])


def test_typical_mismatch_of_a_urdf_robot_is_the_generic_one():
    """A URDF (even the RA605's own) gets the generic typical mismatch, the built-in RA605 its papers' estimate."""
    robot = build_robot(RA605_URDF, ee_frame="tool0")
    assert robot.name == "ra605_710" and not robot.builtin
    generic = typical_mismatch(robot)
    np.testing.assert_allclose(generic.coulomb, 0.01 * robot.tau_max, rtol=1e-12)
    assert typical_mismatch(get_robot("ra605")).armature is not None and generic.armature is None


def test_positive_diagonal():
    np.testing.assert_array_equal(positive_diagonal("K", 2.0, 3, "N/m"), [2.0, 2.0, 2.0])
    with pytest.raises(ConfigError, match=r"K has 2 values, expected 3"):
        positive_diagonal("K", [1.0, 2.0], 3, "N/m")
    for bad, index in (([1.0, -1.0, 1.0], 1), ([1.0, 1.0, 0.0], 2), ([math.nan, 1.0, 1.0], 0), ([1, math.inf, 1], 1)):
        with pytest.raises(ConfigError, match=rf"K must be positive definite: K\[{index}\]"):
            positive_diagonal("K", bad, 3, "N/m")


def test_impedance_rejects_non_positive_definite_gains(panda_model):
    with pytest.raises(ConfigError, match=r"stiffness K\[2\] = -1.0"):
        CartesianImpedance(panda_model, stiffness=[150, 150, -1, 15, 15, 15])
    with pytest.raises(ConfigError, match=r"damping D\[1\] = 0.0"):
        CartesianImpedance(panda_model, damping=[50, 0, 50, 10, 10, 10])
    with pytest.raises(ConfigError, match="stiffness K has 3 values"):
        CartesianImpedance(panda_model, stiffness=[1, 2, 3])


@pytest.mark.parametrize("dt", [0.0, -1e-3, math.nan, math.inf])
def test_controllers_reject_bad_sample_period(dt, panda_model, ra605_model):
    with pytest.raises(ConfigError, match="sample period must be > 0"):
        CartesianImpedance(panda_model, dt=dt)
    with pytest.raises(ConfigError, match="sample period must be > 0"):
        ComputedTorque(ra605_model, dt=dt)


@pytest.mark.parametrize("dt", [0, 0.0, -1e-3, math.nan, math.inf])
def test_plant_rejects_bad_sample_period(dt, ra605):
    with pytest.raises(ConfigError, match="sample period must be > 0"):
        Plant(ra605, dt=dt)


def test_plant_rejects_bad_substeps_and_start(ra605):
    with pytest.raises(ConfigError, match="substeps = 0"):
        Plant(ra605, substeps=0)
    with pytest.raises(ConfigError, match="substeps = 2.0"):
        Plant(ra605, substeps=2.0)
    plant = Plant(ra605)
    with pytest.raises(ConfigError, match="expected 6 finite joint positions"):
        plant.reset(np.zeros(5))
    with pytest.raises(ConfigError, match="expected 6 finite joint positions"):
        plant.reset(np.full(6, math.nan))


def test_controllers_reject_the_wrong_reference(panda_model, ra605_model):
    t = np.arange(10) * DT
    joint = JointReference(t=t, q=np.zeros((10, 6)))
    p, r = panda_model.pose(panda_model.robot.q_home)
    cartesian = CartesianReference(t=t, position=np.tile(p, (10, 1)), rotation=np.tile(r, (10, 1, 1)))
    with pytest.raises(ConfigError, match="needs a Cartesian reference"):
        CartesianImpedance(panda_model).start(joint, 10)
    with pytest.raises(ConfigError, match="reference has 10 samples, the trial needs 11"):
        CartesianImpedance(panda_model).start(cartesian, 11)
    with pytest.raises(ConfigError, match="needs a joint reference"):
        ComputedTorque(ra605_model).start(cartesian, 10)
    with pytest.raises(ConfigError, match="give kp and kd, or a bandwidth"):
        ComputedTorque(panda_model)
    with pytest.raises(ConfigError, match="give both kp and kd"):
        ComputedTorque(ra605_model, kp=[100.0] * 6)


def test_check_time():
    assert check_time(np.arange(5) * 0.002) == pytest.approx(0.002, rel=1e-12)
    with pytest.raises(TrajectoryError, match="at least 2 samples"):
        check_time(np.array([0.0]))
    with pytest.raises(TrajectoryError, match="at least 2 samples"):
        check_time(np.zeros((3, 2)))
    with pytest.raises(TrajectoryError, match="sample 1 is nan"):
        check_time(np.array([0.0, math.nan, 0.002]))
    with pytest.raises(TrajectoryError, match="sample 2 is inf"):
        check_time(np.array([0.0, 0.001, math.inf]))
    with pytest.raises(TrajectoryError, match="sample period -0.001 s at sample 1 is not positive"):
        check_time(np.array([0.0, 0.001, 0.0]))
    with pytest.raises(TrajectoryError, match="sample period 0 s at sample 0"):
        check_time(np.array([0.0, 0.0, 0.001]))
    with pytest.raises(TrajectoryError, match="sample periods range"):
        check_time(np.array([0.0, 0.001, 0.0025]))


def test_one_check_time_for_references_and_logs() -> None:
    """The tolerance is the argument: 1e-6 of a period for a reference, 1 % for a log, none before resampling."""
    from ilckit.io.trial_log import LOG_TIME_TOLERANCE

    jitter = np.arange(6) * 0.001
    jitter[3] += 0.001 * 0.005  # one period 0.5 % long, the next 0.5 % short
    with pytest.raises(TrajectoryError, match="sample periods range from 0.000995 to 0.001005 s"):
        check_time(jitter)
    assert check_time(jitter, tolerance=LOG_TIME_TOLERANCE) == pytest.approx(0.001, rel=1e-12)
    uneven = np.array([0.0, 0.001, 0.003, 0.004])
    with pytest.raises(
        TrajectoryError, match=r"log 'a.csv': sample periods range .* from line 3 to line 4\); pass --re"
    ):
        check_time(
            uneven, "log 'a.csv'", tolerance=LOG_TIME_TOLERANCE, row="line {}", first_row=2, fix="pass --resample"
        )
    assert check_time(uneven, tolerance=None) == pytest.approx(0.004 / 3, rel=1e-12)
    with pytest.raises(
        TrajectoryError, match="0 s at line 3 is not positive .time 0.001 at line 4 does not increase after"
    ):
        check_time(np.array([0.0, 0.001, 0.001]), "log", tolerance=None, row="line {}", first_row=2)


def test_a_pickled_reference_recomputes_its_poses() -> None:
    import pickle

    t = np.arange(5) * 1e-3
    reference = CartesianReference(t, np.ones((5, 3)), np.tile(np.eye(3), (5, 1, 1)))
    poses = reference.poses
    assert reference.poses is poses and not poses.flags.writeable  # once, read-only
    copy = pickle.loads(pickle.dumps(reference))
    assert "poses" not in copy.__dict__
    np.testing.assert_array_equal(copy.poses, poses)
    assert not copy.poses.flags.writeable
    # every array of a copied reference is frozen again (a trial keeps them without a copy)
    import copy as copying
    import dataclasses

    joint = JointReference(t, np.zeros((5, 2)))
    for original in (reference, joint):
        for twin in (pickle.loads(pickle.dumps(original)), copying.deepcopy(original)):
            for field in dataclasses.fields(twin):
                value = getattr(twin, field.name)
                assert not value.flags.writeable, field.name
                np.testing.assert_array_equal(value, getattr(original, field.name))


def test_per_dof_takes_one_or_n_finite_numbers() -> None:
    from ilckit.validate import per_dof

    np.testing.assert_array_equal(per_dof("[irlc].R", 2, 3), [2.0, 2.0, 2.0])
    np.testing.assert_array_equal(per_dof("[irlc].R", [1, 2.5, 3], 3), [1.0, 2.5, 3.0])
    for bad in ([1.0, 2.0], True, "3", [1.0, math.nan, 2.0], [1.0, True, 2.0]):
        with pytest.raises(ConfigError, match=r"\[irlc\].R: give 1 or 3 finite numbers, got"):
            per_dof("[irlc].R", bad, 3)


def test_cartesian_reference_errors():
    t = np.arange(4) * DT
    position, rotation = np.zeros((4, 3)), np.tile(np.eye(3), (4, 1, 1))
    bad = position.copy()
    bad[2, 1] = math.nan
    with pytest.raises(TrajectoryError, match="reference.position has NaN or infinite values at sample 2"):
        CartesianReference(t=t, position=bad, rotation=rotation)
    with pytest.raises(TrajectoryError, match=r"reference.position has shape \(4, 2\), expected \(4, 3\)"):
        CartesianReference(t=t, position=position[:, :2], rotation=rotation)
    with pytest.raises(TrajectoryError, match="reference.rotation has shape"):
        CartesianReference(t=t, position=position, rotation=rotation[:3])
    with pytest.raises(TrajectoryError, match="reference.feedforward has shape"):
        CartesianReference(t=t, position=position, rotation=rotation, feedforward=np.zeros((4, 3)))
    ff = np.zeros((4, 6))
    ff[3, 5] = math.inf
    with pytest.raises(TrajectoryError, match="reference.feedforward has NaN or infinite values at sample 3"):
        CartesianReference(t=t, position=position, rotation=rotation, feedforward=ff)
    with pytest.raises(TrajectoryError, match="times must increase"):
        CartesianReference(t=t[::-1], position=position, rotation=rotation)
    poses = np.tile([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], (4, 1))
    with pytest.raises(TrajectoryError, match=r"expected \(N, 7\)"):
        CartesianReference.from_poses(t, poses[:, :6])
    nan_poses = poses.copy()
    nan_poses[1, 4] = math.nan
    with pytest.raises(TrajectoryError, match="reference poses has NaN"):
        CartesianReference.from_poses(t, nan_poses)
    zero = poses.copy()
    zero[2, 3:] = 0.0
    with pytest.raises(TrajectoryError, match="quaternion at sample 2 is zero"):
        CartesianReference.from_poses(t, zero)


def test_joint_reference_errors():
    t = np.arange(4) * DT
    with pytest.raises(TrajectoryError, match=r"reference.q has shape \(4,\), expected \(4, n_joints\)"):
        JointReference(t=t, q=np.zeros(4))
    with pytest.raises(TrajectoryError, match=r"reference.q has shape \(3, 6\)"):
        JointReference(t=t, q=np.zeros((3, 6)))
    q = np.zeros((4, 6))
    q[1, 2] = math.nan
    with pytest.raises(TrajectoryError, match="reference.q has NaN or infinite values at sample 1"):
        JointReference(t=t, q=q)
    with pytest.raises(TrajectoryError, match="reference.qd has shape"):
        JointReference(t=t, q=np.zeros((4, 6)), qd=np.zeros((4, 5)))
    with pytest.raises(TrajectoryError, match="reference.offset has shape"):
        JointReference(t=t, q=np.zeros((4, 6)), offset=np.zeros((4, 2)))
    ff = np.zeros((4, 6))
    ff[0, 0] = math.nan
    with pytest.raises(TrajectoryError, match="reference.feedforward has NaN"):
        JointReference(t=t, q=np.zeros((4, 6)), feedforward=ff)


def test_builtin_references_reject_short_durations():
    with pytest.raises(TrajectoryError, match="must exceed the hold before and the settle after"):
        point_to_point(np.zeros(3), np.eye(3), np.ones(3), 1.0, DT)
    with pytest.raises(TrajectoryError, match="must exceed twice the ramp"):
        sinusoid_mixture(np.zeros(6), 1.0, DT)


@pytest.mark.parametrize("dt", [0.0, -1e-3])
@pytest.mark.parametrize("builtin", ["point_to_point", "sinusoid_mixture"])
def test_builtin_references_reject_bad_sample_period(builtin, dt):
    with pytest.raises(IlckitError, match="dt"):
        if builtin == "point_to_point":
            point_to_point(np.zeros(3), np.eye(3), np.ones(3), 2.0, dt)
        else:
            sinusoid_mixture(np.zeros(6), 2.0, dt)


def test_load_reference_csv(files, tmp_path):
    joint = load_reference_csv(files["joint"])
    assert isinstance(joint, JointReference)
    assert joint.q.shape == (TINY, 6)
    assert joint.dt == pytest.approx(DT, rel=1e-9)
    cart = load_reference_csv(files["cart"])
    assert isinstance(cart, CartesianReference)
    np.testing.assert_allclose(cart.poses[0], panda_home_pose(), atol=1e-12)
    logged = write_csv(tmp_path / "log.csv", ["t"] + [f"qd{i}" for i in range(1, 7)], joint_rows())
    assert load_reference_csv(logged).q.shape == (TINY, 6)  # a trial log's desired joints


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("missing", "does not exist"),
        ("header_only", "need a header row and at least 2 samples"),
        ("text_cell", "every value must be a number"),
        ("short_rows", "every row must have 7 values like the header"),
        ("no_t", "no 't' column"),
        ("unknown_cols", "neither Cartesian"),
        ("joint_nan", "reference.q has NaN"),
        ("cart_nan", "reference poses has NaN"),
        ("t_back", "times must increase"),
    ],
)
def test_load_reference_csv_errors(name, message, files, tmp_path):
    path = files.get(name, tmp_path / "missing.csv")
    with pytest.raises(TrajectoryError, match=message):
        load_reference_csv(path)
