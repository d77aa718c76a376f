"""The log readers: resampling against closed forms, property-based corruption, one error per bad file."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ilckit import cli
from ilckit.errors import IlckitError, TrajectoryError
from ilckit.geometry import quat_to_matrix, so3_exp
from ilckit.io.csv_log import read_cartesian_log, read_joint_log
from ilckit.io.resample import resample_linear, resample_poses

# -- resampling: exact where the closed form is linear in time ---------------------------------------------------


def rotation_about(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Quaternions (x, y, z, w) of rotations by ``angles`` about a unit ``axis``."""
    half = 0.5 * angles[:, None]
    return np.hstack([np.sin(half) * axis, np.cos(half)])


def test_linear_positions_and_constant_rate_rotations_resample_exactly() -> None:
    t_src = np.linspace(0.0, 2.0, 1001)  # 2 ms
    t_dst = np.linspace(0.0, 2.0, 2001)  # 1 ms
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    velocity, rate = np.array([0.1, -0.05, 0.02]), 0.7  # [m/s], [rad/s]
    poses = np.hstack([0.3 + np.outer(t_src, velocity), rotation_about(axis, rate * t_src)])
    out = resample_poses(t_src, poses, t_dst)
    # linear interpolation of a linear signal and slerp of a constant-rate rotation are exact
    np.testing.assert_allclose(out[:, :3], 0.3 + np.outer(t_dst, velocity), atol=1e-12)
    np.testing.assert_allclose(
        np.abs(np.einsum("ij,ij->i", out[:, 3:], rotation_about(axis, rate * t_dst))), 1, atol=1e-12
    )


def test_quadratic_positions_resample_within_the_interpolation_bound() -> None:
    h, a = 0.004, 3.0  # period [s], acceleration [m/s^2]
    t_src = np.arange(0, 1 + 1e-9, h)
    t_dst = np.arange(0, 1 + 1e-9, 0.001)
    out = resample_linear(t_src, 0.5 * a * t_src**2, t_dst)
    error = np.abs(out - 0.5 * a * t_dst**2)
    assert error.max() <= a * h**2 / 8 + 1e-15  # the closed-form bound of linear interpolation
    assert error.max() >= 0.9 * a * h**2 / 8  # and it is reached at the midpoints


def test_resampled_rotations_stay_continuous_across_a_sign_flip() -> None:
    t = np.linspace(0, 1, 11)
    quats = rotation_about(np.array([0.0, 0.0, 1.0]), np.linspace(0, 1, 11))
    quats[6:] *= -1  # the same rotations, opposite hemisphere after row 6
    out = resample_poses(t, np.hstack([np.zeros((11, 3)), quats]), np.linspace(0, 1, 101))
    angles = 2 * np.arctan2(np.linalg.norm(out[:, 3:6], axis=1) * np.sign(out[:, 5]), out[:, 6])
    np.testing.assert_allclose(np.abs(np.unwrap(angles)), np.linspace(0, 1, 101), atol=1e-12)


# -- property-based: any file is either a trial or one clean error -------------------------------------------------

HEADER = "t,x,y,z,qx,qy,qz,qw,ref_x,ref_y,ref_z,ref_qx,ref_qy,ref_qz,ref_qw"


def valid_rows(n: int, dt: float) -> list[list[float]]:
    rows = []
    for k in range(n):
        q = np.array([0.0, 0.0, math.sin(0.01 * k), math.cos(0.01 * k)])
        rows.append([k * dt, 0.4 + 0.001 * k, 0.0, 0.3, *q, 0.4, 0.0, 0.3, *q])
    return rows


def render(rows: list[list[object]], header: str = HEADER) -> str:
    return header + "\n" + "\n".join(",".join(str(v) for v in row) for row in rows) + "\n"


cells = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from(["", "nan", "inf", "-inf", "1e400", "abc", "0x10", " 1", "1,2", '"', "1e-3"]),
    st.integers(-(10**6), 10**6),
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    n=st.integers(2, 12),
    dt=st.sampled_from([1e-3, 2e-3, 0.01]),
    edits=st.lists(st.tuples(st.integers(0, 11), st.integers(0, 14), cells), max_size=4),
    drop=st.lists(st.integers(0, 11), max_size=2),
)
def test_corrupted_cartesian_logs_give_a_trial_or_one_clean_error(tmp_path_factory, n, dt, edits, drop) -> None:
    rows: list[list[object]] = valid_rows(n, dt)  # type: ignore[assignment]
    for row, col, value in edits:
        if row < len(rows):
            rows[row][col] = value
    for row in drop:
        if row < len(rows):
            rows[row] = rows[row][:-1]  # a short row
    path = tmp_path_factory.mktemp("prop") / "log.csv"
    path.write_text(render(rows))
    try:
        log = read_cartesian_log(path)
    except IlckitError as exc:
        message = str(exc)
        assert "\n" not in message and str(path) in message
        return
    trial = log.trial
    assert len(trial.t) == n and np.all(np.diff(trial.t) > 0)
    for name in ("pose", "ref_pose", "cmd_pose", "twist"):
        assert np.all(np.isfinite(trial[name]))
    np.testing.assert_allclose(np.linalg.norm(trial["pose"][:, 3:], axis=1), 1.0, atol=1e-12)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=st.text(alphabet=st.sampled_from(list("t,xyzq0123456789.-e\n nai")), max_size=300))
def test_random_text_is_a_trial_or_one_clean_error(tmp_path_factory, text) -> None:
    path = tmp_path_factory.mktemp("text") / "log.csv"
    path.write_text(text)
    for reader in (read_cartesian_log, read_joint_log):
        try:
            reader(path)
        except IlckitError as exc:
            assert "\n" not in str(exc)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(jitter=st.floats(0.0, 0.5), scale=st.floats(0.9995, 1.0005))
def test_quaternion_norms_and_jitter_within_tolerance_are_accepted(tmp_path_factory, jitter, scale) -> None:
    rows = valid_rows(6, 1e-3)
    for row in rows:
        row[4:8] = [v * scale for v in row[4:8]]
    rows[3][0] += jitter * 1e-3 * 0.01  # up to half of the 1 % period tolerance
    path = tmp_path_factory.mktemp("tol") / "log.csv"
    path.write_text(render(rows))
    log = read_cartesian_log(path)
    np.testing.assert_allclose(np.linalg.norm(log.trial["pose"][:, 3:], axis=1), 1.0, atol=1e-12)
    assert any("renormalized" in w for w in log.warnings) == (abs(scale - 1) > 1e-9)


# -- one exact file per error: CLI exit 2, one line naming the row or column, nothing written ------------------------

CARTESIAN_OK = render(valid_rows(5, 1e-3))
JOINT_HEADER = "t,qd1,qd2,q1,q2"
JOINT_OK = JOINT_HEADER + "\n" + "\n".join(f"{k * 1e-3},0.1,0.2,{0.1 + 1e-4 * k},0.2" for k in range(5)) + "\n"


def replace_line(text: str, line: int, new: str) -> str:
    lines = text.splitlines()
    lines[line - 1] = new
    return "\n".join(lines) + "\n"


def scaled_quaternion(text: str, line: int, factor: float) -> str:
    cells = text.splitlines()[line - 1].split(",")
    cells[4:8] = [repr(float(c) * factor) for c in cells[4:8]]
    return replace_line(text, line, ",".join(cells))


CARTESIAN_BAD = {
    "empty file": ("", "is empty"),
    "header only": (HEADER + "\n", "data row"),
    "missing column": (CARTESIAN_OK.replace(",qw,", ",qw_,", 1), "missing column(s) ['qw']"),
    "duplicated column": (CARTESIAN_OK.replace("t,x,y", "t,x,x", 1), "appear twice"),
    "non-numeric cell": (CARTESIAN_OK.replace("\n0.001,", "\n0.001ms,", 1), "line 3, column 't'"),
    "NaN": (CARTESIAN_OK.replace("\n0.002,0.402", "\n0.002,nan", 1), "line 4, column 'x'"),
    "inf": (CARTESIAN_OK.replace("\n0.002,0.402", "\n0.002,inf", 1), "values must be finite"),
    "repeated timestamp": (CARTESIAN_OK.replace("\n0.002,", "\n0.001,", 1), "does not increase"),
    "non-monotonic time": (CARTESIAN_OK.replace("\n0.002,", "\n0.0005,", 1), "does not increase"),
    "irregular sampling": (CARTESIAN_OK.replace("\n0.002,", "\n0.0025,", 1), "sample period"),
    "non-unit quaternion": (scaled_quaternion(CARTESIAN_OK, 3, 1.01), "norm 1.01"),
    "unequal row": (replace_line(CARTESIAN_OK, 4, CARTESIAN_OK.splitlines()[3] + ",7"), "line 4: 16 values"),
    "millimetres": (CARTESIAN_OK.replace(",0.3,", ",300.0,"), "millimetres"),
    "missing file": (None, "does not exist"),
}
JOINT_BAD = {
    "empty file": ("", "is empty"),
    "no desired joints": (JOINT_OK.replace("qd1,qd2", "a1,a2", 1), "no desired joint columns"),
    "missing measured joint": (JOINT_OK.replace(",q2", ",w2", 1), "missing column(s) ['q2']"),
    "duplicated column": (JOINT_OK.replace("q1,q2", "q1,q1", 1), "appear twice"),
    "non-numeric cell": (JOINT_OK.replace("\n0.001,0.1", "\n0.001,one", 1), "column 'qd1'"),
    "NaN": (JOINT_OK.replace("\n0.001,0.1", "\n0.001,nan", 1), "values must be finite"),
    "repeated timestamp": (JOINT_OK.replace("\n0.002,", "\n0.001,", 1), "does not increase"),
    "irregular sampling": (JOINT_OK.replace("\n0.002,", "\n0.0026,", 1), "sample period"),
    "unequal row": (JOINT_OK.replace("\n0.003,0.1,0.2", "\n0.003,0.1", 1), "line 5: 4 values"),
    "partial offsets": (
        JOINT_OK.replace("q1,q2\n", "q1,q2,r1\n").replace(",0.2\n", ",0.2,0.0\n"),
        "missing column(s) ['r2']",
    ),
}


def joint_config(tmp_path, capsys):
    capsys.readouterr()
    assert cli.main(["init-config", "--method", "cmd-ilc"]) == 0
    text = capsys.readouterr()[0].replace("[3600, 1600, 1225, 2500, 5625, 11025]", "[3600, 1600]")
    text = text.replace("[120, 80, 70, 100, 150, 210]", "[120, 80]").replace("[20, 13, 20, 10, 13, 13]", "[20, 13]")
    path = tmp_path / "joint.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("kind", "case"), [("cartesian", c) for c in CARTESIAN_BAD] + [("joint", c) for c in JOINT_BAD]
)
def test_every_bad_log_fails_with_one_line_and_writes_nothing(capsys, tmp_path, kind, case) -> None:
    content, expected = (CARTESIAN_BAD if kind == "cartesian" else JOINT_BAD)[case]
    log = tmp_path / "bad.csv"
    if content is not None:
        log.write_text(content)
    if kind == "cartesian":
        capsys.readouterr()
        assert cli.main(["init-config", "--method", "irlc"]) == 0
        config = tmp_path / "gains.toml"
        config.write_text(capsys.readouterr()[0])
        method = "irlc"
    else:
        config, method = joint_config(tmp_path, capsys), "cmd-ilc"
    before = None if content is None else log.read_bytes()
    out = tmp_path / "next.csv"
    code = cli.main(["update", "--method", method, "--log", str(log), "--config", str(config), "--out", str(out)])
    err = capsys.readouterr()[1].strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("ilckit: error:"), err
    assert expected in err[0] and str(log) in err[0]
    assert not out.exists() and not out.with_suffix(".json").exists()
    assert before is None or log.read_bytes() == before  # the input is never touched


def test_the_good_files_of_the_table_are_good(tmp_path) -> None:
    (tmp_path / "c.csv").write_text(CARTESIAN_OK)
    (tmp_path / "j.csv").write_text(JOINT_OK)
    assert len(read_cartesian_log(tmp_path / "c.csv").trial.t) == 5
    assert read_joint_log(tmp_path / "j.csv").trial["q"].shape == (5, 2)


def test_a_quaternion_within_tolerance_is_renormalized_not_refused(tmp_path) -> None:
    (tmp_path / "c.csv").write_text(scaled_quaternion(CARTESIAN_OK, 3, 1.0008))
    log = read_cartesian_log(tmp_path / "c.csv")
    assert any("renormalized" in w for w in log.warnings)
    rotation = quat_to_matrix(log.trial["pose"][1, 3:])
    np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-12)


def test_sign_flips_are_made_continuous(tmp_path) -> None:
    flipped = scaled_quaternion(CARTESIAN_OK, 4, -1.0)
    (tmp_path / "c.csv").write_text(flipped)
    log = read_cartesian_log(tmp_path / "c.csv")
    quats = log.trial["pose"][:, 3:]
    assert np.all(np.einsum("ij,ij->i", quats[1:], quats[:-1]) > 0) and any("sign flips" in w for w in log.warnings)
    # row k is a rotation by 0.02 k rad about z
    np.testing.assert_allclose(quat_to_matrix(quats[2]), so3_exp(np.array([0, 0, 0.04])), atol=1e-12)


def test_joint_resample_onto_a_uniform_grid(tmp_path) -> None:
    jittery = JOINT_OK.replace("\n0.002,", "\n0.0026,", 1)
    (tmp_path / "j.csv").write_text(jittery)
    with pytest.raises(TrajectoryError, match="--resample"):
        read_joint_log(tmp_path / "j.csv")
    log = read_joint_log(tmp_path / "j.csv", resample=True)
    np.testing.assert_allclose(log.trial.t, np.arange(5) * 1e-3, atol=1e-15)
    # q1 is linear in the row index, so at t = 2 ms it lies between the rows at 1 and 2.6 ms
    np.testing.assert_allclose(log.trial["q"][2, 0], 0.1 + 1e-4 * (1 + 1 / 1.6), atol=1e-15)
