"""IRLC (IRLC paper eqs. 13-17) and Theorem III.1's conditions (18)-(20)."""

from __future__ import annotations

import numpy as np
import pytest

from ilckit.analysis.irlc import cartesian_dynamics_along, check_conditions, performance_index
from ilckit.errors import ConfigError, LogError
from ilckit.geometry import matrix_to_quat, quat_to_matrix, reference_twist, so3_exp, so3_log
from ilckit.learning.irlc import IRLC
from ilckit.trial import Trial

K = np.array([150.0, 150.0, 150.0, 15.0, 15.0, 15.0])
D = np.array([50.0, 50.0, 50.0, 10.0, 10.0, 10.0])
R = np.array([2.5, 2.5, 2.5, 0.92, 0.92, 0.92])
H = 1e-3


def hand_trial(seed: int, cmd_pose: np.ndarray | None = None, samples: int = 200) -> Trial:
    """A Cartesian trial with random measured poses and twists around a fixed xi_R (no simulator)."""
    t = np.arange(samples) * H
    s = np.sin(2 * np.pi * t)[:, None]
    ref_pos = np.array([0.5, 0.0, 0.3]) + 0.05 * s * np.array([1.0, -0.5, 0.3])
    ref_rot = so3_exp(0.2 * s * np.array([0.3, 1.0, -0.2])) @ np.diag([1.0, -1.0, -1.0])
    rng = np.random.default_rng(seed)
    pos = ref_pos + 0.01 * rng.normal(size=(samples, 3))
    rot = so3_exp(0.02 * rng.normal(size=(samples, 3))) @ ref_rot
    ref_pose = np.hstack([ref_pos, matrix_to_quat(ref_rot)])
    arrays = {
        "t": t,
        "q": np.zeros((samples, 6)),
        "qd": np.zeros((samples, 6)),
        "tau": np.zeros((samples, 6)),
        "pose": np.hstack([pos, matrix_to_quat(rot)]),
        "twist": rng.normal(size=(samples, 6)) * 0.05,
        "ref_pose": ref_pose,
        "cmd_pose": ref_pose.copy() if cmd_pose is None else cmd_pose,
        "cmd_wrench": np.zeros((samples, 6)),
        "wrench_ext": np.zeros((samples, 6)),
    }
    return Trial(arrays=arrays, metadata={})


def test_one_update_equals_eq16_by_hand() -> None:
    """xi_d^1 = xi_d^0 + beta K^-1 D [R e - xi_dot] (R e per the derivation, not the printed R(xi_R - e))."""
    trial = hand_trial(0)
    law = IRLC(K, D, beta=0.5, r_gain=R)
    new = law.update(trial).reference
    p, rot = trial["pose"][:, :3], quat_to_matrix(trial["pose"][:, 3:])
    p_ref, rot_ref = trial["ref_pose"][:, :3], quat_to_matrix(trial["ref_pose"][:, 3:])
    for k in (0, 57, 199):
        e = np.concatenate([p_ref[k] - p[k], so3_log(rot_ref[k] @ rot[k].T)])
        delta = 0.5 * D / K * (R * e - trial["twist"][k])
        np.testing.assert_allclose(new.position[k], trial["cmd_pose"][k, :3] + delta[:3], atol=1e-12)
        np.testing.assert_allclose(
            new.rotation[k], so3_exp(delta[3:]) @ quat_to_matrix(trial["cmd_pose"][k, 3:]), atol=1e-12
        )


def test_upsilon_gives_r_by_eq15() -> None:
    upsilon = np.array([25.0, 25.0, 25.0, 5.8, 5.8, 5.8])
    law = IRLC(K, D, beta=0.5, upsilon=upsilon)
    np.testing.assert_allclose(law.r_gain, (K - upsilon) / D, rtol=1e-15)
    np.testing.assert_allclose(law.upsilon, upsilon, rtol=1e-12)


def test_iterated_updates_equal_the_closed_form_eq17() -> None:
    """Positions: xi_d^N = xi_R + beta K^-1 D [R (N xi_R - sum_j xi^j) - sum_j xi_dot^j].

    This is eq. (17) with R e in place of the printed R (xi_R - e), and without the
    printed factor j in "j xi^j" (a typo: each past trial enters once).
    """
    law = IRLC(K, D, beta=0.5, r_gain=R)
    trials, cmd = [], None
    for j in range(4):
        trial = hand_trial(10 + j, cmd)
        trials.append(trial)
        cmd = law.update(trial).reference.poses
    n = len(trials)
    xi_r = trials[0]["ref_pose"][:, :3]
    sum_xi = sum(tr["pose"][:, :3] for tr in trials)
    sum_rate = sum(tr["twist"][:, :3] for tr in trials)
    closed = xi_r + 0.5 * D[:3] / K[:3] * (R[:3] * (n * xi_r - sum_xi) - sum_rate)
    np.testing.assert_allclose(cmd[:, :3], closed, atol=1e-12)


def test_feedforward_form_is_beta_d_zeta() -> None:
    trial = hand_trial(3)
    law = IRLC(K, D, beta=0.5, r_gain=R, form="feedforward")
    correction = law.update(trial)
    reference_form = IRLC(K, D, beta=0.5, r_gain=R).update(trial)
    # the wrench step is K times the position step of the reference form (exact for translation)
    np.testing.assert_allclose(correction.step[:, :3], K[:3] * reference_form.step[:, :3], atol=1e-12)
    np.testing.assert_allclose(correction.reference.position, trial["cmd_pose"][:, :3], atol=1e-15)
    assert correction.kind == "wrench"


def test_full_error_rate_uses_reference_twist() -> None:
    trial = hand_trial(4)
    paper = IRLC(K, D, beta=0.5, r_gain=R).update(trial).step
    full = IRLC(K, D, beta=0.5, r_gain=R, error_rate="full").update(trial).step
    expected = 0.5 * D / K * reference_twist(trial["ref_pose"], H)
    np.testing.assert_allclose(full[:, :3] - paper[:, :3], expected[:, :3], atol=1e-12)


def test_reference_twist_of_a_known_motion() -> None:
    t = np.arange(500) * H
    position = np.stack([0.1 * t, np.zeros_like(t), 0.2 * t**2], axis=1)
    rotation = so3_exp(np.outer(0.3 * t, [0.0, 0.0, 1.0]))
    twist = reference_twist(np.hstack([position, matrix_to_quat(rotation)]), H)
    np.testing.assert_allclose(twist[1:-1, 0], 0.1, atol=1e-12)
    np.testing.assert_allclose(twist[1:-1, 2], 0.4 * t[1:-1], atol=1e-9)
    np.testing.assert_allclose(twist[:, 5], 0.3, atol=1e-9)


def test_contact_freeze_and_bounds() -> None:
    trial = hand_trial(5)
    trial.arrays["wrench_ext"][50:100, 2] = 30.0
    frozen = IRLC(K, D, beta=0.5, r_gain=R, contact_threshold=10.0).update(trial)
    assert np.abs(frozen.step[50:100]).max() < 1e-15 and np.abs(frozen.step[:50]).min() > 0.0
    assert frozen.info["contact_fraction"] == pytest.approx(0.25)
    assert frozen.info["peak_contact_force_N"] == pytest.approx(30.0)
    bounded = IRLC(K, D, beta=0.5, r_gain=R, max_step=[1e-4] * 6).update(trial)
    assert np.abs(bounded.step).max() <= 1e-4 + 1e-12


def test_contact_leak_pulls_back_towards_the_desired_pose() -> None:
    samples = 200
    base = hand_trial(6, samples=samples)
    cmd = base["ref_pose"].copy()
    cmd[:, 2] -= 0.01  # the commanded reference sits 1 cm below xi_R
    trial = hand_trial(6, cmd, samples)
    trial.arrays["wrench_ext"][:, 2] = 50.0  # in contact everywhere
    new = IRLC(K, D, beta=0.5, r_gain=R, contact_threshold=10.0, contact_mode="leak", leak=0.5).update(trial)
    np.testing.assert_allclose(new.reference.position[:, 2] - trial["ref_pose"][:, 2], -0.005, atol=1e-12)


def test_max_offset_bounds_the_reference() -> None:
    law = IRLC(K, D, beta=1.0, r_gain=R, max_offset=[0.002] * 3 + [0.01] * 3)
    cmd = None
    for j in range(5):
        trial = hand_trial(20 + j, cmd)
        cmd = law.update(trial).reference.poses
    offset = cmd[:, :3] - trial["ref_pose"][:, :3]
    assert np.abs(offset).max() <= 0.002 + 1e-12


def test_lowpass_removes_high_frequencies() -> None:
    from ilckit.learning.irlc import zero_phase_lowpass

    t = np.arange(4000) * H
    slow, fast = np.sin(2 * np.pi * 0.5 * t), np.sin(2 * np.pi * 100.0 * t)
    out = zero_phase_lowpass(np.stack([slow, slow + fast], axis=1), 5.0, H)
    inner = slice(500, -500)  # away from the ends
    np.testing.assert_allclose(out[inner, 0], slow[inner], atol=2e-3)  # no lag, no attenuation at 0.5 Hz
    np.testing.assert_allclose(out[inner, 1], slow[inner], atol=3e-3)  # 100 Hz removed
    trial = hand_trial(7, samples=2000)
    raw = IRLC(K, D, beta=0.5, r_gain=R).update(trial).step
    smooth = IRLC(K, D, beta=0.5, r_gain=R, lowpass_hz=5.0).update(trial).step
    assert np.std(np.diff(smooth, axis=0)) < 0.05 * np.std(np.diff(raw, axis=0))


def test_performance_index_eq21() -> None:
    trial = hand_trial(8)
    from ilckit.analysis.irlc import zeta

    z = zeta(trial, R)
    expected = 0.5 * np.trapezoid(np.einsum("ki,i,ki->k", z, D, z), trial.t)
    assert performance_index(trial, D, 0.5, R) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"beta": 0.0, "r_gain": R}, "beta"),
        ({"beta": -1.0, "r_gain": R}, "beta"),
        ({"beta": 0.5, "r_gain": [2.5, 2.5, -1, 1, 1, 1]}, "R"),
        ({"beta": 0.5}, "exactly one"),
        ({"beta": 0.5, "upsilon": [200.0] * 6}, "Upsilon"),
        ({"beta": 0.5, "r_gain": [1.0] * 5}, "R"),
        ({"beta": 0.5, "r_gain": R, "error_rate": "fast"}, "error_rate"),
        ({"beta": 0.5, "r_gain": R, "form": "joint"}, "form"),
        ({"beta": 0.5, "r_gain": R, "contact_mode": "stop"}, "contact_mode"),
        ({"beta": 0.5, "r_gain": R, "leak": 2.0}, "leak"),
        ({"beta": 0.5, "r_gain": R, "contact_threshold": -1.0}, "contact_threshold"),
    ],
)
def test_bad_parameters(kwargs: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        IRLC(K, D, **kwargs)


def test_bad_trials() -> None:
    law = IRLC(K, D, beta=0.5, r_gain=R)
    trial = hand_trial(9)
    del trial.arrays["ref_pose"]
    with pytest.raises(LogError, match="ref_pose"):  # a trial's content: a LogError, not a setting
        law.update(trial)
    trial = hand_trial(9)
    trial.arrays["pose"][10, 0] = np.nan
    with pytest.raises(LogError, match="NaN"):
        law.update(trial)


def test_paper_gains_satisfy_the_conditions_per_group(panda_model) -> None:
    """K 150/15, D 50/10, beta 0.5, R 2.5/0.92: per-group conditions hold, 0.5 < beta_max < 2; beta 2.5 fails."""
    from ilckit.analysis.irlc import joint_trajectory
    from ilckit.references import POINT_TO_POINT_DISPLACEMENT, point_to_point

    position, rotation = panda_model.pose(panda_model.robot.q_home)
    reference = point_to_point(position, rotation, np.array(POINT_TO_POINT_DISPLACEMENT), 4.0, 0.01)
    q, qd = joint_trajectory(panda_model, reference, 5)
    m_xi, c_xi = cartesian_dynamics_along(panda_model, q, qd)
    report = check_conditions(m_xi, c_xi, D, K, 0.5, R)
    assert report.satisfied and report.holds["translation"] and report.holds["rotation"]
    summary = report.as_dict()
    assert 0.5 < summary["beta_max"] < 2.0
    assert not check_conditions(m_xi, c_xi, D, K, 2.5, R).satisfied
    # consistency: just below beta_max the conditions hold, just above they fail
    beta_max = summary["beta_max"]
    assert check_conditions(m_xi, c_xi, D, K, beta_max - 1e-6, R).satisfied
    assert not check_conditions(m_xi, c_xi, D, K, beta_max + 1e-6, R).satisfied


def test_conditions_on_a_one_dof_closed_form() -> None:
    """Scalar M = m, C = 0: g_edot = (2 - beta) d - 2 r m, g_e = (2 - beta) d + 2 u / r, s = |u / r - r m|."""
    m, d, k, r, beta = 10.0, 50.0, 150.0, 2.5, 0.5
    u = k - r * d
    m_xi = np.tile(np.eye(6) * m, (2, 1, 1))
    c_xi = np.zeros_like(m_xi)
    report = check_conditions(m_xi, c_xi, np.full(6, d), np.full(6, k), beta, np.full(6, r))
    g1, g2, s = (2 - beta) * d - 2 * r * m, (2 - beta) * d + 2 * u / r, abs(u / r - r * m)
    assert report.g_edot["translation"] == pytest.approx(g1)
    assert report.g_e["translation"] == pytest.approx(g2)
    assert report.margin_20["translation"] == pytest.approx(np.sqrt(g1 * g2) - s)


def test_one_dof_check_paper_law_versus_full_error_rate() -> None:
    """m = 10.6 kg, K = 150, D = 50, beta 0.5, R 2.5, a 0.2 m minimum-jerk move over 2 s, -2 N, 4 s trials.

    The paper's law drives zeta = R e - xi_dot to zero: the final error falls from 13.5 mm to
    2.6 mm in 3 iterations while the RMS error during the motion only falls from 38.6 to 30.5
    mm; with the full error rate the RMS falls to 6.4 mm (0.05 mm tolerances).
    """
    from tests.problems import one_dof_reference, one_dof_trial

    ref = one_dof_reference()
    results = {}
    for rate in ("paper", "full"):
        law, cmd, rows = IRLC(K, D, beta=0.5, r_gain=R, error_rate=rate), ref.copy(), []
        for _ in range(4):
            trial = one_dof_trial(cmd, ref)
            e = ref - trial["pose"][:, 0]
            rows.append((1000 * abs(e[-1]), 1000 * np.sqrt(np.mean(e**2))))
            cmd = law.update(trial).reference.position[:, 0]
        results[rate] = rows
    paper, full = results["paper"], results["full"]
    assert paper[0] == pytest.approx((13.47, 38.63), abs=0.05)
    assert paper[3] == pytest.approx((2.63, 30.54), abs=0.05)
    assert full[3][1] == pytest.approx(6.42, abs=0.05)


def test_reference_and_feedforward_forms_give_the_same_trials(panda, panda_model) -> None:
    """Eq. (16) through xi_d and eq. (13) through F_ff: the next trials agree.

    Translation is exactly equivalent (K Delta xi_d = Delta F_ff); rotation only to first order
    (log(Exp(d) R_d R^T) = d + log(R_d R^T) + O(|d| |e|)), so the poses agree to 10 um for
    corrections of millimetres, and the input forces to 0.01 N.
    """
    from ilckit.control import CartesianImpedance
    from ilckit.references import POINT_TO_POINT_DISPLACEMENT, point_to_point
    from ilckit.runner import run_trial
    from ilckit.sim.plant import Plant
    from ilckit.sim.typical import typical_mismatch

    position, rotation = panda_model.pose(panda.q_home)
    desired = point_to_point(position, rotation, np.array(POINT_TO_POINT_DISPLACEMENT), 2.0, H)
    first = run_trial(Plant(panda, mismatch=typical_mismatch(panda, 0)), CartesianImpedance(panda_model), desired)
    nexts = []
    for form in ("reference", "feedforward"):
        reference = IRLC(K, D, beta=0.5, r_gain=R, form=form).update(first).reference
        plant = Plant(panda, mismatch=typical_mismatch(panda, 0))
        nexts.append(run_trial(plant, CartesianImpedance(panda_model), reference, desired=desired))
    a, b = nexts
    np.testing.assert_allclose(a["pose"][:, :3], b["pose"][:, :3], atol=1e-5)
    np.testing.assert_allclose(a["term_force"][:, :3], b["term_force"][:, :3], atol=1e-2)


def test_contact_aware_update_stops_at_a_wall(panda, panda_model) -> None:
    """A wall 3 cm before the end of a 15 cm move: the paper's law keeps pushing the reference into it;
    with a 10 N contact threshold the reference goes no deeper than its first-trial value + 1 mm."""
    from ilckit.control import CartesianImpedance
    from ilckit.references import point_to_point
    from ilckit.runner import run_trial
    from ilckit.sim.plant import Plant
    from ilckit.sim.scene import Scene, Shape

    position, rotation = panda_model.pose(panda.q_home)
    desired = point_to_point(position, rotation, np.array([0.0, 0.15, 0.0]), 3.0, H, hold=0.2, settle=1.0)
    wall_y = position[1] + 0.12
    scene = Scene().add_box("wall", (0.2, 0.01, 0.2), (position[0], wall_y + 0.01 + 0.02, position[2]))
    scene.add_tool(Shape("ball", "sphere", (0.02,)))
    depth = {}
    for name, threshold in (("paper", None), ("contact", 10.0)):
        law = IRLC(K, D, beta=0.5, r_gain=R, contact_threshold=threshold)
        plant, reference, reached = Plant(panda, scene=scene), desired, []
        for _ in range(4):
            trial = run_trial(plant, CartesianImpedance(panda_model), reference, desired=desired, q0=panda.q_home)
            reference = law.update(trial).reference
            reached.append(float(reference.position[:, 1].max() - position[1]))
        depth[name] = reached
    paper, contact = depth["paper"], depth["contact"]
    assert paper[-1] > paper[0] + 0.01  # winds up: > 1 cm deeper than after the first update
    assert contact[-1] < contact[0] + 0.001


def test_lowpass_does_not_leak_into_frozen_samples() -> None:
    trial = hand_trial(11, samples=1000)
    trial.arrays["wrench_ext"][400:600, 2] = 30.0
    step = IRLC(K, D, beta=0.5, r_gain=R, contact_threshold=10.0, lowpass_hz=5.0).update(trial).step
    assert np.abs(step[400:600]).max() < 1e-15 and np.abs(step[:400]).max() > 0
