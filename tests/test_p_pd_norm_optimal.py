"""Baselines: Arimoto P- and PD-type ILC, and lifted norm-optimal ILC against a dense solve."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import linalg, signal

from ilckit import kernels
from ilckit.errors import ConfigError
from ilckit.learning import norm_optimal
from ilckit.learning.norm_optimal import NormOptimalILC
from ilckit.learning.p_ilc import PTypeILC
from ilckit.learning.pd_ilc import PDTypeILC
from ilckit.references import minimum_jerk
from tests.test_ql_ilc import PAPER_POSITION, PAPER_ROTATION, linear_trial

H = 1e-3
PLANTS = [PAPER_POSITION] * 3 + [PAPER_ROTATION] * 3


def zoh_models() -> list[tuple[np.ndarray, np.ndarray]]:
    out = []
    for plant in PLANTS:
        b, a, _ = signal.cont2discrete(plant.transfer_function(), H, method="zoh")
        out.append((np.ravel(b), a))
    return out


def iterate(law, iterations: int, samples: int = 4000) -> list[float]:
    t = np.arange(samples) * H
    desired = np.zeros((samples, 6))
    desired[:, :3] = 0.2 * minimum_jerk((t - 0.2) / (t[-1] / 2))[:, None] * np.array([1.0, 0.5, -0.3])
    offset, norms = np.zeros_like(desired), []
    for _ in range(iterations):
        trial = linear_trial(PLANTS, offset, desired, t)
        norms.append(float(np.linalg.norm(trial["ref_pose"][:, :3] - trial["pose"][:, :3])))
        new = law.update(trial).reference
        offset = np.zeros_like(desired)
        offset[:, :3] = new.position - desired[:, :3]
    return norms


@pytest.mark.parametrize("law", [PTypeILC(0.5), PDTypeILC(0.3, 0.3)], ids=["p", "pd"])
def test_p_and_pd_type_reduce_the_error(law) -> None:
    norms = iterate(law, 6)
    assert all(b < a for a, b in zip(norms, norms[1:], strict=False))
    assert norms[-1] < 0.6 * norms[0]


def test_p_type_is_arimotos_law() -> None:
    """u^{i+1}(k) = u^i(k) + Gamma e^i(k + 1), on a hand-built trial."""
    t = np.arange(50) * H
    desired = np.zeros((50, 6))
    desired[:, 0] = np.linspace(0, 0.01, 50)
    trial = linear_trial(PLANTS, np.zeros((50, 6)), desired, t)
    new = PTypeILC(0.7).update(trial).reference
    e = trial["ref_pose"][:, 0] - trial["pose"][:, 0]
    np.testing.assert_allclose(new.position[:-1, 0] - desired[:-1, 0], 0.7 * e[1:], atol=1e-15)


def test_norm_optimal_equals_a_dense_lifted_solve() -> None:
    """The matrix-free CG solution equals (we G^T G + (wu + wd) I)^-1 (we G^T e - wu u) with G formed explicitly."""
    samples = 300
    models = zoh_models()
    law = NormOptimalILC(models, weight_error=1.0, weight_input=1e-4, weight_change=1e-3, tol=1e-12)
    t = np.arange(samples) * H
    desired = np.zeros((samples, 6))
    desired[:, :3] = 0.01 * np.sin(2 * np.pi * t)[:, None]
    offset = 1e-3 * np.cos(2 * np.pi * t)[:, None] * np.ones((1, 6))
    offset[:, 3:] = 0.0
    trial = linear_trial(PLANTS, offset, desired, t)
    new = law.update(trial).reference
    b, a = models[0]
    impulse = signal.lfilter(b, a, np.eye(samples)[0])
    lifted = linalg.toeplitz(impulse, np.zeros(samples))
    e = trial["ref_pose"][:, 0] - trial["pose"][:, 0]
    du = np.linalg.solve(lifted.T @ lifted + (1e-4 + 1e-3) * np.eye(samples), lifted.T @ e - 1e-4 * offset[:, 0])
    np.testing.assert_allclose(new.position[:, 0] - desired[:, 0], offset[:, 0] + du, atol=1e-9)


def test_norm_optimal_contracts_monotonically() -> None:
    norms = iterate(NormOptimalILC(zoh_models(), weight_change=1e-3), 5)
    assert all(b < a for a, b in zip(norms, norms[1:], strict=False))
    assert norms[1] < 0.01 * norms[0]


def test_joint_targets_use_the_joint_sign() -> None:
    """For r and u_ILC a positive input raises q~, so the P-type step is -Gamma q~(k + 1)."""
    from ilckit.trial import Trial

    samples = 20
    zeros = np.zeros((samples, 6))
    q = np.tile(np.linspace(0, 1e-3, samples)[:, None], (1, 6))
    arrays = {"t": np.arange(samples) * H, "q": q, "qd": zeros, "tau": zeros, "q_des": zeros}
    arrays.update(qd_des=zeros, qdd_des=zeros, r=zeros, u_ilc=zeros)
    trial = Trial(arrays=arrays, metadata={})
    new = PTypeILC(2.0, target="offset").update(trial).reference
    np.testing.assert_allclose(new.offset[:-1], -2.0 * (zeros - q)[1:], atol=1e-15)


def test_bad_parameters() -> None:
    with pytest.raises(ConfigError, match="target"):
        PTypeILC(target="torque")
    with pytest.raises(ConfigError, match="lead"):
        PTypeILC(lead=-1)
    with pytest.raises(ConfigError, match="weights"):
        NormOptimalILC(zoh_models(), weight_error=0.0)
    with pytest.raises(ConfigError, match="gain"):
        t = np.arange(10) * H
        PTypeILC(-1.0).update(linear_trial(PLANTS, np.zeros((10, 6)), np.zeros((10, 6)), t))


def test_norm_optimal_preconditioning_cuts_iterations_not_accuracy(monkeypatch) -> None:
    """Unit-gain models with wd = 1e-3: the normal matrix spans a factor ~1000, the circulant preconditioner
    brings the solve from hundreds of iterations to a few tens, to the same solution (1e-8 of the input)."""
    samples = 4000
    t = np.arange(samples) * H
    desired = np.zeros((samples, 6))
    desired[:, :3] = 0.2 * minimum_jerk((t - 0.2) / 2.0)[:, None] * np.array([1.0, 0.5, -0.3])
    trial = linear_trial(PLANTS, np.zeros_like(desired), desired, t)
    law = NormOptimalILC(zoh_models(), weight_change=1e-3, tol=1e-12)
    assert all(law.preconditioner(m, samples) is not None for m in law.models)
    exact = law.update(trial)  # compiled: the Riccati solution
    assert exact.info["solver"] == ("riccati" if kernels.compiled() else "cg")
    with kernels.reference():  # the reference path: conjugate gradients
        fast = law.update(trial)
        monkeypatch.setattr(norm_optimal, "PRECONDITION_ABOVE", np.inf)
        plain = NormOptimalILC(zoh_models(), weight_change=1e-3, tol=1e-12)
        slow = plain.update(trial)
    assert sum(fast.info["cg_iterations"]) * 4 < sum(slow.info["cg_iterations"])
    np.testing.assert_allclose(fast.step, slow.step, atol=1e-8 * np.abs(slow.step).max())
    np.testing.assert_allclose(exact.step, slow.step, atol=1e-8 * np.abs(slow.step).max())
    # joint feedforward models (|G| ~ 1 / kp): the diagonal is flat and plain gradients converge at once
    joint = NormOptimalILC([(np.array([0.0, 5e-7, 5e-7]), np.array([1.0, -1.9, 0.9025]))], target="feedforward")
    assert joint.preconditioner(joint.models[0], samples) is None
