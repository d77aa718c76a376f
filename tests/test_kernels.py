"""The compiled learning kernels (ilckit.kernels) against their numpy and scipy references.

Every kernel is compared with the code it replaces (which runs inside ``kernels.reference()``)
on random inputs that reach its special cases: rotations large enough for the atan, sin and
cos branches, odd lengths (the last sample of a pair), strided views, and rows of their own
filters. Every law's update is compared compiled against reference to 1e-9 of its largest
step, and no law may change the trial it learns from.
"""

from __future__ import annotations

import functools
import hashlib

import numpy as np
import pytest
from scipy import linalg, signal

from ilckit import kernels
from ilckit.analysis.irlc import index_of_zeta, zeta
from ilckit.control import CartesianImpedance
from ilckit.errors import LogError
from ilckit.geometry import offset_poses, pose_error_series, quat_to_matrix
from ilckit.learning import make_law
from ilckit.learning.norm_optimal import state_space
from ilckit.model import NominalModel
from ilckit.references import POINT_TO_POINT_DISPLACEMENT, check_time, point_to_point
from ilckit.robots import get_robot
from ilckit.runner import run_trial
from ilckit.scenarios.joint_tracking import JointTracking
from ilckit.sim.plant import Plant
from ilckit.sim.typical import typical_mismatch

#: Rounding: the kernels evaluate the same formulas in another order (series instead of atan,
#: sin and cos for small angles, a cascade section by section), so they agree to a few ulps.
KERNEL_RTOL = 1e-12
#: A whole law: the same tolerance the compiled closed loop meets against the Python loop.
LAW_RTOL = 1e-9


def random_poses(rng: np.random.Generator, n: int, spread: float) -> tuple[np.ndarray, np.ndarray]:
    """Pairs of (N, 7) poses whose rotations differ by angles up to about ``spread`` rad (unnormalized quaternions)."""
    a = rng.normal(size=(n, 7))
    b = a + spread * rng.normal(size=(n, 7))
    return a, b


def reference_of(function, *args, **kwargs):
    with kernels.reference():
        return function(*args, **kwargs)


def close(actual: np.ndarray, expected: np.ndarray, rtol: float = KERNEL_RTOL) -> None:
    expected = np.asarray(expected)
    np.testing.assert_allclose(actual, expected, rtol=0, atol=rtol * max(np.abs(expected).max(), 1e-300))


@pytest.mark.parametrize("n", [1, 2, 7, 1000])
@pytest.mark.parametrize("spread", [1e-4, 0.05, 2.0])  # series only, both branches, mostly atan / sin / cos
def test_rotation_kernels_match_numpy(n: int, spread: float) -> None:
    rng = np.random.default_rng(n + int(100 * spread))
    a, b = random_poses(rng, n, spread)
    offset = spread * rng.normal(size=(n, 6))
    close(pose_error_series(a, b), reference_of(pose_error_series, a, b))
    close(offset_poses(a, offset), reference_of(offset_poses, a, offset))
    close(quat_to_matrix(a[:, 3:]), reference_of(quat_to_matrix, a[:, 3:]))
    error, moved = kernels.pose_errors(a, b, offset_poses(a, offset))
    close(error.T, reference_of(pose_error_series, a, b))
    close(moved.T, reference_of(pose_error_series, offset_poses(a, offset), a))


def test_rotation_kernels_take_strided_views_and_half_turns() -> None:
    rng = np.random.default_rng(3)
    big = rng.normal(size=(40, 9))
    a, b = big[::2, 1:8], big[1::2, 2:9]  # neither rows nor columns contiguous
    close(pose_error_series(a, b), reference_of(pose_error_series, a, b))
    half_turn = np.array([[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]])  # w = 0: atan(inf) = pi / 2
    identity = np.array([[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]])
    np.testing.assert_allclose(pose_error_series(half_turn, identity), [[0, 0, 0, np.pi, 0, 0]], atol=1e-15)
    np.testing.assert_array_equal(pose_error_series(identity, identity), np.zeros((1, 6)))


def test_offset_reference_is_the_moved_poses_their_matrices_and_the_step() -> None:
    rng = np.random.default_rng(4)
    base, against = random_poses(rng, 501, 0.02)
    offset = 0.03 * rng.normal(size=(501, 6))
    out = kernels.offset_reference(base, offset, against=against, poses=True)
    moved = reference_of(offset_poses, base, offset)
    close(out["poses"], moved)
    close(out["position"], moved[:, :3])
    close(out["rotation"], reference_of(quat_to_matrix, moved[:, 3:]))
    close(out["step"], reference_of(pose_error_series, moved, against))
    assert all(array.flags.writeable and array.base is None for array in out.values())  # new arrays, the caller's


@pytest.mark.parametrize("rows", [1, 2, 5, 6, 7, 13])
@pytest.mark.parametrize("order", [0, 1, 2, 3, 5])
def test_lfilter_is_scipy_per_row(rows: int, order: int) -> None:
    rng = np.random.default_rng(10 * rows + order)
    x = rng.normal(size=(rows, 301)).cumsum(axis=1)
    b = rng.normal(size=(rows, order + 1))
    a = np.hstack([np.ones((rows, 1)) * 2.0, 0.1 * rng.normal(size=(rows, order))])  # stable, a[0] != 1
    zi = rng.normal(size=(rows, order))
    expected = np.stack([signal.lfilter(b[r], a[r], x[r], zi=zi[r])[0] for r in range(rows)])
    close(kernels.lfilter(b, a, x, zi), expected)
    shared = np.stack([signal.lfilter(b[0], a[0], r, zi=z)[0] for r, z in zip(x, zi, strict=True)])
    close(kernels.lfilter(b[0], a[0], x, zi), shared)  # one filter for every row
    backwards = np.stack([signal.lfilter(b[r], a[r], x[r, ::-1], zi=zi[r])[0][::-1] for r in range(rows)])
    close(kernels.lfilter(b, a, x, zi, reverse=True), backwards)
    close(kernels.lfilter(b, a, x, zi, reverse=True, trim=4), backwards[:, 4:-4])
    out = np.zeros((301, rows))  # written through a transposed view
    kernels.lfilter(b, a, x, zi, out=out.T)
    close(out.T, expected)


@pytest.mark.parametrize("padlen", [0, 6, 15])
def test_zero_phase_is_filtfilt_and_sosfiltfilt(padlen: int) -> None:
    rng = np.random.default_rng(padlen)
    x = rng.normal(size=(6, 500)).cumsum(axis=1)
    b, a = signal.butter(1, 0.1)
    filters = kernels.cascade([(b, a, signal.lfilter_zi(b, a))])
    expected = signal.filtfilt(b, a, x, padlen=padlen)
    close(kernels.zero_phase(filters, x, padlen), expected)
    close(reference_of(kernels.zero_phase, filters, x, padlen), expected)
    # one 3rd-order Butterworth per row, as second-order sections: sosfiltfilt row by row
    designs = [signal.butter(3, c, output="sos") for c in (0.02, 0.05, 0.1, 0.02, 0.3, 0.04)]
    states = [signal.sosfilt_zi(sos) for sos in designs]
    sections = [
        (np.array([s[k, :3] for s in designs]), np.array([s[k, 3:] for s in designs]), np.array([z[k] for z in states]))
        for k in range(2)
    ]
    expected = np.stack([signal.sosfiltfilt(sos, row, padlen=padlen) for sos, row in zip(designs, x, strict=True)])
    close(kernels.zero_phase(kernels.cascade(sections), x, padlen), expected)


def test_time_steps_mean_is_numpys_to_the_bit_and_bad_samples_are_found() -> None:
    rng = np.random.default_rng(5)
    for n in (2, 3, 8, 9, 127, 128, 129, 1000, 10001, 12347):
        t = np.cumsum(rng.uniform(0.9e-3, 1.1e-3, n))
        first, positive, mean, low, high = kernels.time_steps(t)
        assert (first, positive) == (-1, -1)
        assert mean == np.mean(np.diff(t)) and low == np.diff(t).min() and high == np.diff(t).max()
    t = np.arange(100) * 1e-3
    t[40] = t[39]
    assert kernels.time_steps(t)[:2] == (-1, 39)
    t[60] = np.inf
    assert kernels.time_steps(t)[:2] == (60, -1)
    assert check_time(np.arange(50) * 1e-3) == reference_of(check_time, np.arange(50) * 1e-3)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_the_fused_passes_see_a_bad_value_in_every_column_and_sample(bad: float) -> None:
    """pose_errors and irlc_step check what they read: any column, either sample of a pair, the odd last one."""
    rng = np.random.default_rng(8)
    for n in (1, 2, 5):
        clean = [rng.normal(size=(n, 7)) for _ in range(3)] + [rng.normal(size=(n, 6))]
        assert kernels.pose_errors(*clean[:3]) is not None
        t = np.arange(n) * 1e-3
        signals = {"t": t, "ref_pose": clean[0], "pose": clean[1], "twist": clean[3]}
        assert kernels.irlc_step(signals, np.ones(6), np.ones(6), np.ones(6), None) is not None
        for which in range(4):
            for row in range(n):
                for col in range(clean[which].shape[1]):
                    damaged = [x.copy() for x in clean]
                    damaged[which][row, col] = bad
                    if which < 3:
                        assert kernels.pose_errors(*damaged[:3]) is None, (which, row, col)
                    if which in (0, 1, 3):
                        arrays = {"t": t, "ref_pose": damaged[0], "pose": damaged[1], "twist": damaged[3]}
                        assert kernels.irlc_step(arrays, np.ones(6), np.ones(6), np.ones(6), None) is None


def ql_by_numpy(ref, pose, cmd, complement, inverse, leads, low_pass, padlen):
    """QLILC.update's reference lines, on the reference kernels: what kernels.ql_correction must equal."""
    from ilckit.learning.ql_ilc import QLFilters, apply_inverses

    with kernels.reference():
        error = np.ascontiguousarray(pose_error_series(ref, pose).T)
        offset = np.ascontiguousarray(pose_error_series(cmd, ref).T)
        error = kernels.lfilter(complement[0], complement[1], error, complement[2] * error[:, :1])
        filters = []
        for i, lead in enumerate(leads):
            f = QLFilters(
                plant=(None, None), inverse=(inverse[0][i], inverse[1][i]), lead=lead, high_pass=None, low_pass=None
            )
            f.__dict__["_steady"] = {"inverse": (inverse[0][i], inverse[1][i], inverse[2][i])}
            filters.append(f)
        f0 = filters[0]
        f0.__dict__["_bank"] = {tuple(id(f) for f in filters): inverse}
        raw = apply_inverses(filters, error) + offset
        return kernels.zero_phase(kernels.cascade([low_pass]), raw, padlen).T


@pytest.mark.parametrize(
    "n, padlen", [(7, 0), (7, 6), (512, 6), (512, 511), (513, 100), (1300, 0), (1300, 6), (1300, 511)]
)
def test_ql_correction_equals_its_numpy_lines_across_tiles_and_leads(n: int, padlen: int) -> None:
    rng = np.random.default_rng(n + padlen)
    ref, pose = random_poses(rng, n, 0.01)
    cmd = ref + 0.01 * rng.normal(size=(n, 7))
    complement = (np.array([0.006, 0.006]), np.array([1.0, -0.988]), np.array([0.994]))
    low_pass = (np.array([0.27, 0.0]), np.array([1.0, -0.73]), np.array([0.73]))
    b = np.hstack([rng.uniform(0.5, 2, (6, 1)), rng.normal(size=(6, 2))])
    a = np.hstack([np.ones((6, 1)), 0.3 * rng.uniform(-1, 1, (6, 1)), np.zeros((6, 1))])
    zi = np.array([signal.lfilter_zi(bi, ai) for bi, ai in zip(b, a, strict=True)])
    leads = [2, 1, 0, 3, 2, 5]  # one per DOF, as identified models with and without their zero give
    expected = ql_by_numpy(ref, pose, cmd, complement, (b, a, zi), leads, low_pass, padlen)
    got = kernels.ql_correction(ref, pose, cmd, complement, (b, a, zi), leads, low_pass, padlen)
    close(got, expected)


def test_ql_correction_refuses_a_padding_beyond_its_first_tile() -> None:
    rng = np.random.default_rng(9)
    ref, pose = random_poses(rng, 2000, 0.01)
    filt = (np.array([1.0, 0.0]), np.array([1.0, 0.0]), np.array([0.0]))
    bank = (np.ones((6, 2)), np.hstack([np.ones((6, 1)), np.zeros((6, 1))]), np.zeros((6, 1)))
    assert kernels.ql_correction(ref, pose, ref, filt, bank, [0] * 6, filt, kernels.QL_TILE) is None  # numpy then
    from ilckit import _kernels  # type: ignore[attr-defined]

    with pytest.raises(ValueError, match="padlen"):
        _kernels.ql_correction(
            ref,
            pose,
            ref,
            np.array([1.0, 0, 1, 0, 0]),
            *bank,
            np.zeros(6, np.int64),
            np.array([1.0, 0, 1, 0, 0]),
            600,
            np.empty((6, 2000)),
        )


def test_lfilter_into_an_overlapping_output_is_what_a_separate_one_gets() -> None:
    rng = np.random.default_rng(10)
    x = rng.normal(size=(3, 200))
    b, a, zi = np.array([0.2, 0.3]), np.array([1.0, -0.5]), rng.normal(size=(3, 1))
    for reverse, trim in ((False, 0), (True, 0), (True, 5), (False, 5)):
        expected = reference_of(kernels.lfilter, b, a, x, zi, reverse=reverse, trim=trim)
        buffer = x.copy()
        out = buffer[:, : 200 - 2 * trim]  # overlaps the input, shifted by trim
        close(kernels.lfilter(b, a, buffer, zi, reverse=reverse, trim=trim, out=out), expected)


def test_references_copy_what_they_did_not_freeze() -> None:
    from ilckit.references import CartesianReference, frozen

    t = np.arange(5) * 1e-3
    rotation = np.tile(np.eye(3), (5, 1, 1))
    mine = np.zeros((5, 3))
    view = mine[:]
    mine.setflags(write=False)  # read-only, but a writable view of it exists
    reference = CartesianReference(t, mine, rotation)
    view[0, 0] = 1.0
    assert reference.position[0, 0] == 0.0  # copied
    kept = frozen(np.zeros((5, 3)))
    assert CartesianReference(t, kept, rotation).position is kept  # ilckit's own: kept without a copy
    with pytest.raises(ValueError, match="owns its data"):
        frozen(np.zeros((5, 6))[:, :3])


def test_a_trial_shares_its_references_frozen_arrays_and_the_next_reference_keeps_them() -> None:
    trial = trials()["joint"]
    assert not trial["q_des"].flags.writeable and not trial["u_ilc"].flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        trial["u_ilc"][0, 0] = 1.0
    law = build("ctrl-ilc", "joint", {})
    reference = law.update(trial).reference
    assert reference.q is trial["q_des"] and reference.offset is trial["r"]  # unchanged inputs: not copied
    assert not reference.feedforward.flags.writeable and reference.feedforward is not trial["u_ilc"]


def test_checks_find_every_non_finite_value() -> None:
    for bad in (np.nan, np.inf, -np.inf):
        for where in (0, 7, 8, 12345, 59999):
            x = np.ones((10000, 6))
            x.flat[where] = bad
            assert not kernels.all_finite(x)
    assert kernels.all_finite(np.full((3, 5), 1e308))
    x = np.random.default_rng(6).normal(size=(1001, 6))
    np.testing.assert_array_equal(kernels.abs_max_columns(x), np.abs(x).max(axis=0))
    close(kernels.rms_columns(x), np.sqrt(np.mean(x**2, axis=0)))
    x[500, 2], x[0, 4] = np.nan, np.nan  # a NaN in the middle or first stays, as numpy's max
    np.testing.assert_array_equal(kernels.abs_max_columns(x), np.abs(x).max(axis=0))


@pytest.mark.parametrize("lead", [0, 1, 3])
def test_pd_update_is_the_numpy_formula(lead: int) -> None:
    rng = np.random.default_rng(lead)
    u, e = rng.normal(size=(400, 6)), rng.normal(size=(400, 6)).cumsum(axis=0)
    gp, gd, dt = rng.uniform(0, 1, 6), rng.uniform(0, 0.1, 6), 1e-3
    shifted = np.vstack([e[lead:], np.repeat(e[-1:], lead, axis=0)])
    rate = np.gradient(e, dt, axis=0)
    rate = np.vstack([rate[lead:], np.repeat(rate[-1:], lead, axis=0)])
    close(kernels.pd_update(u, e, -1.0, gp, gd, dt, lead), u - (gp * shifted + gd * rate))


MODELS = [
    (np.array([0.0, 0.01, 0.009]), np.array([1.0, -1.8, 0.81])),  # double pole, ZOH-like (b[0] = 0)
    (np.array([0.5, 0.2]), np.array([1.0, -0.5])),  # first order with feedthrough
    (np.array([0.0, 1e-4, 0.9e-4]), np.array([1.0, -1.98, 0.9802])),  # lightly damped: ill-conditioned lifted form
    (np.array([0.1, 0.0, 0.05, 0.02]), np.array([2.0, -0.4, 0.1, 0.05])),  # third order, a[0] != 1
    (np.array([0.0, 0.02, 0.01, 0.0, 0.0, 0.004]), np.array([1.0, -0.5, 0.1, 0.0, 0.02, -0.01])),  # fifth order
]


@pytest.mark.parametrize("model", MODELS)
def test_riccati_is_the_dense_lifted_solution(model: tuple[np.ndarray, np.ndarray]) -> None:
    """du = (we G'G + (wu + wd) I)^-1 (we G' r - wu u) with G the Toeplitz matrix of the impulse response."""
    samples, we, wu, wd = 300, 1.0, 1e-4, 1e-3
    impulse = signal.lfilter(*model, np.eye(samples)[0])
    lifted = linalg.toeplitz(impulse, np.zeros(samples))
    rng = np.random.default_rng(7)
    r, u = rng.normal(size=(samples, 3)), rng.normal(size=(samples, 3))  # three DOFs, one model (an odd pair out)
    bank = kernels.riccati_bank([state_space(model)] * 3, we, wu + wd, samples)
    du = kernels.riccati_solve(bank, we, wu, r, u)
    normal = we * lifted.T @ lifted + (wu + wd) * np.eye(samples)
    exact = np.linalg.solve(normal, we * lifted.T @ r - wu * u)
    close(du, exact, rtol=1e-10)
    close(kernels.riccati_solve(bank, we, wu, -r, u, sign=-1.0, total=True), u + exact, rtol=1e-10)
    b, a = model  # the realization is the model
    ss = state_space(model)
    response = [ss[3]] + [ss[2] @ np.linalg.matrix_power(ss[0], k) @ ss[1] for k in range(20)]
    np.testing.assert_allclose(response, signal.lfilter(b, a, np.eye(21)[0]), atol=1e-14)


@functools.cache
def trials() -> dict[str, object]:
    """A 2 s free-space Panda trial, a 2 s RA605 CT + DOB trial, and the joint controller."""
    robot = get_robot("panda")
    model = NominalModel(robot)
    position, rotation = model.pose(robot.q_home)
    reference = point_to_point(position, rotation, np.array(POINT_TO_POINT_DISPLACEMENT), 2.0, 1e-3)
    cartesian = run_trial(Plant(robot, mismatch=typical_mismatch(robot, 0)), CartesianImpedance(model), reference)
    task = JointTracking(duration=2.0)
    controller = task.controller(dob=True)
    joint = run_trial(task.plant(), controller, task.reference)
    return {"cartesian": cartesian, "joint": joint, "controller": controller}


def law_configurations() -> list[tuple[str, str, dict[str, object]]]:
    irlc = {"r_gain": (2.5, 2.5, 2.5, 0.92, 0.92, 0.92)}
    return [
        ("irlc", "cartesian", irlc),
        ("irlc", "cartesian", {**irlc, "error_rate": "full", "lowpass_hz": 5.0, "max_step": 1e-4}),
        ("irlc", "cartesian", {**irlc, "contact_threshold": 0.5, "contact_mode": "leak", "max_offset": 2e-4}),
        ("irlc", "cartesian", {**irlc, "form": "feedforward", "contact_threshold": 0.5}),
        ("ilc", "cartesian", {"model": "identified+paper"}),  # the test trial does not move every DOF
        ("ctrl-ilc", "joint", {}),
        ("cmd-ilc", "joint", {}),
        ("cmd-ilc", "joint", {"q_cutoff_hz": None, "lead": 0}),
        ("p-ilc", "cartesian", {}),
        ("pd-ilc", "cartesian", {"lead": 3}),
        ("p-ilc", "joint", {"target": "offset"}),
        ("pd-ilc", "joint", {"target": "feedforward"}),
        ("norm-optimal", "cartesian", {}),
        ("norm-optimal", "joint", {"target": "feedforward"}),
    ]


def build(method: str, kind: str, options: dict[str, object]):
    options = dict(options)
    if method in ("ctrl-ilc", "cmd-ilc") or (method == "norm-optimal" and kind == "joint"):
        c = trials()["controller"]
        if method == "norm-optimal":
            options["joint_gains"] = (c.kp, c.kd, c.dt)
        else:
            options.update(kp=c.kp, kd=c.kd, dt=c.dt)
    return make_law(method, **options)


def fingerprint(trial) -> dict[str, str]:
    return {name: hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest() for name, a in trial.arrays.items()}


@pytest.mark.parametrize("method, kind, options", law_configurations())
def test_every_law_compiled_equals_its_reference_and_leaves_the_trial_alone(
    method: str, kind: str, options: dict[str, object]
) -> None:
    trial = trials()[kind]
    before = fingerprint(trial)
    fast, slow = build(method, kind, options), build(method, kind, options)
    compiled = [fast.update(trial) for _ in range(2)]  # the second update runs on what the first designed
    with kernels.reference():
        reference = [slow.update(trial) for _ in range(2)]
    assert fingerprint(trial) == before
    assert all(c.step.flags.writeable for c in compiled) and all(r.step.flags.writeable for r in reference)
    tolerance = 1e-7 if method == "norm-optimal" else LAW_RTOL  # the reference solves by CG to 1e-8
    for c, r in zip(compiled, reference, strict=True):
        close(c.step, r.step, rtol=tolerance)
        for field in ("position", "rotation", "feedforward", "q", "offset"):
            if hasattr(r.reference, field):
                close(getattr(c.reference, field), getattr(r.reference, field), rtol=tolerance)
        for key in ("V", "contact_fraction", "rms_error"):
            if key in r.info:
                close(np.asarray(c.info[key]), np.asarray(r.info[key]), rtol=LAW_RTOL)


def test_irlc_signal_kernel_is_zeta_and_its_index() -> None:
    trial = trials()["cartesian"]
    r_gain, damping = np.array([2.5, 2.5, 2.5, 0.9, 0.9, 0.9]), np.array([50.0, 50, 50, 10, 10, 10])
    gain = 0.3 * damping / np.array([150.0, 150, 150, 15, 15, 15])
    step, integral = kernels.irlc_step(trial, r_gain, gain, damping, None)
    z = reference_of(zeta, trial, r_gain)
    close(step, gain * z)
    close(np.array(integral), np.array(reference_of(index_of_zeta, z, trial.t, damping, 1.0)))


def test_a_nan_in_a_pose_is_named_by_the_law() -> None:
    """The compiled pose-error pass checks the pose arrays on its way; a NaN there still gets the array's name."""
    trial = trials()["cartesian"]
    for name in ("pose", "ref_pose", "cmd_pose", "twist"):
        for value in (np.nan, np.inf):
            arrays = {k: np.array(v) for k, v in trial.arrays.items()}
            arrays[name][len(arrays[name]) // 2, -1] = value  # a quaternion's w: not every inf survives the log
            damaged = type(trial)(arrays=arrays, metadata=trial.metadata)
            for method in ("ilc", "p-ilc", "norm-optimal", "irlc"):
                if method != "irlc" and name == "twist":
                    continue
                options = {"r_gain": 1.0} if method == "irlc" else {"model": "paper"} if method == "ilc" else {}
                for warm in (False, True):  # a first update identifies; later ones take the fused passes
                    law = make_law(method, **options)
                    if warm:
                        law.update(trial)
                    with pytest.raises(LogError, match=f"'{name}' has NaN or infinite values"):
                        law.update(damaged)
    assert kernels.pose_errors(*(np.full((4, 7), 1.0),) * 2, np.full((4, 7), np.nan)) is None


def test_the_switch_runs_the_reference_code() -> None:
    assert kernels.compiled() and kernels.why_not() == ""  # the package's build always compiles the extension
    with kernels.reference():
        assert not kernels.compiled() and "reference" in kernels.why_not()
        assert kernels.pose_error(np.zeros((3, 7)), np.zeros((3, 7))) is None
    assert kernels.compiled()
