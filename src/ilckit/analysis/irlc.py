"""IRLC's learning signal, performance index and convergence conditions (Theorem III.1).

Signals (IRLC paper, eqs. 11, 14, 21):

    e = xi_R - xi            (position difference; rotation log(R_R R^T), base frame)
    zeta = e_dot + R e        with e_dot = -xi_dot (the paper: xi_R held, eq. 12)
                              or e_dot = xi_dot_R - xi_dot (``error_rate="full"``)
    V = beta * integral zeta^T D zeta dt

Conditions (18)-(20), as ilckit evaluates them (the printed ones use "g_e" twice):

    g_edot = (2 - beta) lambda_min(D) - 2 lambda_max(R) lambda_max(M_xi)          (18)
    g_e    = (2 - beta) lambda_min(D) - 2 lambda_max(sym C_xi) + 2 lambda_min(R^-1 Upsilon)   (19)
    sqrt(g_edot g_e) > sigma_max(R^-1 Upsilon - R M_xi - C_xi)                   (20)

C_xi is not symmetric: in a quadratic form x^T C x only its symmetric part counts, so
(19) uses lambda_max((C + C^T) / 2). The off-diagonal block B of Omega (eq. 36) is not
symmetric either; Omega = [[g_edot I, B], [B^T, g_e I]] >= 0 exactly when both g > 0
and g_edot g_e >= sigma_max(B)^2, so (20) uses B's largest singular value. In (18) the
matrix R multiplies M_xi; lambda_max(R) lambda_max(M_xi) bounds lambda_max(R M_xi).
Because the matrices mix [m] and [rad], the conditions are evaluated for the whole
6x6 matrices as printed and per DOF group (translation, rotation).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ilckit.geometry import pose_error_series, reference_twist
from ilckit.trial import POSE, Q_TRUE, QD, REF_POSE, TWIST, Trial

GROUPS = {"translation": slice(0, 3), "rotation": slice(3, 6), "whole": slice(0, 6)}


def zeta(trial: Trial, r_gain: np.ndarray, *, error_rate: str = "paper") -> np.ndarray:
    """The learning signal zeta = e_dot + R e (eq. 14) of a Cartesian trial, (N, 6)."""
    out = pose_error_series(trial[REF_POSE], trial[POSE])
    out *= r_gain
    if error_rate == "full":
        out += reference_twist(trial[REF_POSE], trial.dt) - trial[TWIST]
    else:
        out -= trial[TWIST]
    return out


def performance_index(
    trial: Trial, damping: np.ndarray, beta: float, r_gain: np.ndarray, *, error_rate: str = "paper"
) -> float:
    """V = beta * integral zeta^T D zeta dt (eq. 21), trapezoidal rule over the trial."""
    return index_of_zeta(zeta(trial, r_gain, error_rate=error_rate), trial.t, damping, beta)


def index_of_zeta(z: np.ndarray, t: np.ndarray, damping: np.ndarray, beta: float) -> float:
    """V of eq. (21) from a learning signal zeta already computed, (N, 6) on times ``t`` [s]."""
    d = np.broadcast_to(np.asarray(damping, dtype=float), (z.shape[1],))
    weighted = z[:, 0] * z[:, 0] * d[0]  # zeta^T D zeta, summed DOF by DOF (numpy's order for short rows)
    for j in range(1, z.shape[1]):
        weighted += z[:, j] * z[:, j] * d[j]
    return float(beta * np.trapezoid(weighted, t))


@dataclasses.dataclass(frozen=True)
class ConditionReport:
    """Theorem III.1's conditions along a trajectory.

    Attributes:
        g_edot: min over time of condition (18) per group, [group] -> float.
        g_e: min over time of condition (19) per group.
        margin_20: min over time of sqrt(g_edot g_e) - sigma_max(B) per group (NaN where a g < 0).
        holds: per group, all three conditions hold at every sample.
        beta_max: per group, the largest beta for which they would hold (0 if none).
        satisfied: the conditions hold per DOF group (translation and rotation).
    """

    g_edot: dict[str, float]
    g_e: dict[str, float]
    margin_20: dict[str, float]
    holds: dict[str, bool]
    beta_max: dict[str, float]

    @property
    def satisfied(self) -> bool:
        """True if the per-group conditions hold for translation and rotation.

        The per-group test drops the blocks of M_xi and C_xi that couple translation and
        rotation: it is necessary, not sufficient, for Omega >= 0 of the whole 6x6 matrices
        (``holds["whole"]``, which mixes [m] and [rad] and fails for most practical gains).
        """
        return self.holds["translation"] and self.holds["rotation"]

    def as_dict(self) -> dict[str, object]:
        """JSON-ready summary; ``beta_max`` is the per-group bound (translation and rotation)."""
        return {
            "satisfied": self.satisfied,
            "beta_max": min(self.beta_max["translation"], self.beta_max["rotation"]),
            "g_edot_min": self.g_edot,
            "g_e_min": self.g_e,
            "margin_20_min": self.margin_20,
            "holds": self.holds,
            "beta_max_per_group": self.beta_max,
        }


def check_conditions(
    m_xi: np.ndarray,
    c_xi: np.ndarray,
    damping: np.ndarray,
    stiffness: np.ndarray,
    beta: float,
    r_gain: np.ndarray,
) -> ConditionReport:
    """Evaluate (18)-(20) at every sample of M_xi (N, 6, 6) and C_xi (N, 6, 6).

    Upsilon = K - R D (eq. 15). beta_max follows in closed form: with x = (2 - beta) lambda_min(D),
    the conditions read x > b1, x > b2 and (x - b1)(x - b2) > s^2, so
    x > ((b1 + b2) + sqrt((b1 - b2)^2 + 4 s^2)) / 2 at every sample.
    """
    upsilon = stiffness - r_gain * damping
    out: dict[str, dict[str, float]] = {"g_edot": {}, "g_e": {}, "margin": {}, "beta_max": {}}
    holds: dict[str, bool] = {}
    for group, sl in GROUPS.items():
        m, c = m_xi[:, sl, sl], c_xi[:, sl, sl]
        d_min = float(np.min(damping[sl]))
        r = r_gain[sl]
        ru = upsilon[sl] / r
        b1 = 2.0 * np.max(r) * np.linalg.eigvalsh(m)[:, -1]
        b2 = 2.0 * np.linalg.eigvalsh(0.5 * (c + np.swapaxes(c, 1, 2)))[:, -1] - 2.0 * np.min(ru)
        block = np.diag(ru)[None] - r[None, :, None] * m - c
        s = np.linalg.svd(block, compute_uv=False)[:, 0]
        x = (2.0 - beta) * d_min
        g1, g2 = x - b1, x - b2
        with np.errstate(invalid="ignore"):
            margin = np.where((g1 > 0) & (g2 > 0), np.sqrt(np.clip(g1 * g2, 0, None)) - s, np.nan)
        x_needed = 0.5 * ((b1 + b2) + np.sqrt((b1 - b2) ** 2 + 4 * s**2))
        out["g_edot"][group] = float(g1.min())
        out["g_e"][group] = float(g2.min())
        out["margin"][group] = float(np.nanmin(margin)) if np.any(np.isfinite(margin)) else float("nan")
        out["beta_max"][group] = float(max(0.0, 2.0 - x_needed.max() / d_min))
        holds[group] = bool(np.all(g1 > 0) and np.all(g2 > 0) and np.all(np.isfinite(margin)) and np.all(margin > 0))
    return ConditionReport(out["g_edot"], out["g_e"], out["margin"], holds, out["beta_max"])


def cartesian_dynamics_along(
    model: object, q: np.ndarray, qd: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """M_xi and C_xi (eqs. 3-4) at every sample of a joint trajectory, (N, 6, 6) each."""
    qd = np.zeros_like(q) if qd is None else qd
    m_xi, c_xi = np.empty((len(q), 6, 6)), np.empty((len(q), 6, 6))
    for k in range(len(q)):
        m_xi[k], c_xi[k], _ = model.cartesian_dynamics(q[k], qd[k])  # type: ignore[attr-defined]
    return m_xi, c_xi


#: The report's (and ``check irlc --scenario``'s) sampling of a first trial: every 25th sample.
TRIAL_EVERY = 25


def dynamics_along_trial(model: object, trial: object, every: int = TRIAL_EVERY) -> tuple[np.ndarray, np.ndarray]:
    """M_xi and C_xi at every ``every``-th sample of a trial's measured joint path (``q_true``, ``qd``)."""
    step = slice(None, None, every)
    return cartesian_dynamics_along(model, trial[Q_TRUE][step], trial[QD][step])  # type: ignore[index]


def joint_trajectory(model: object, reference: object, every: int) -> tuple[np.ndarray, np.ndarray]:
    """Joint positions along a Cartesian reference (inverse kinematics every ``every`` samples) and their rates."""
    idx = np.arange(0, len(reference.t), every)  # type: ignore[attr-defined]
    q = np.empty((len(idx), model.nq))  # type: ignore[attr-defined]
    guess = model.robot.q_home  # type: ignore[attr-defined]
    for i, k in enumerate(idx):
        guess = model.inverse_kinematics(reference.position[k], reference.rotation[k], guess)  # type: ignore[attr-defined]
        q[i] = guess
    t = reference.t[idx]  # type: ignore[attr-defined]
    qd = np.gradient(q, t, axis=0) if len(t) > 1 else np.zeros_like(q)
    return q, qd
