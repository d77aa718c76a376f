"""Plant-inversion ILC of the computed-torque + DOB paper: control-based and command-based.

Per joint j, with the error q~ = q_d - q of trial i:

    control-based:  u^{i+1}(k) = Q_t [u^i(k) - L_t q~^i(k+1)],   L_t = (z G_bar)^-1
    command-based:  r^{i+1}(k) = Q_r r^i(k) - L_r q~^i(k+1),     L_r = (z G_r_bar)^-1 ... see below

SIGN. The paper prints "+ L q~": but in its eqs. (2)-(4) u_ILC enters the torque with
a minus sign and r as a command offset, so q~ = G u_ILC + G_r r + d' (eqs. 7-9): a
positive input raises the error, and "+ L q~" with L = G^-1 doubles it every trial.
ilckit subtracts, which is what makes the paper's criterion ||Q (1 - z L G)|| < 1 and its
one-iteration convergence hold.

LEAD. G_bar (impulse invariance, Appendix) has relative degree 1: the input at k first
shows in q~(k+1), so L_t = (z G_bar)^-1 acts on q~(k+1) and z L_t G_bar = 1. G_r_bar has
relative degree 0 (the impulse response of G_r jumps at t = 0); in the sampled loop the
controller holds r(k) over [k, k+1), so the one-sample lead of the paper's law is kept
and L_r = G_r_bar^-1 is applied to q~(k + lead) with ``lead`` = 1 by default (0 available).
Both inverses are stable because both discretizations are minimum phase for critically
damped gains (Appendix; tested over a range of kp and T).

ROBUST FILTERS. Q is a Butterworth low-pass (order 2 for Q_t, relative degree > 1; order
3 for Q_r, > 2) at the paper's cut-offs (20, 13, 20, 10, 13, 13 Hz), applied offline
forwards and backwards (zero phase; its magnitude is then |Q|^2).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy import signal

from ilckit import kernels
from ilckit.analysis.discretize import frequency_response, is_minimum_phase, joint_models
from ilckit.errors import ConfigError
from ilckit.learning.base import Correction, LearningLaw, matched_denominator, require_arrays
from ilckit.references import JointReference, frozen
from ilckit.trial import Q_DES, QD_DES, QDD_DES, U_ILC, Q, R, T, Trial
from ilckit.validate import positive_diagonal

#: The paper's robust-filter cut-offs [Hz], joints 1-6.
PAPER_Q_CUTOFFS = (20.0, 13.0, 20.0, 10.0, 13.0, 13.0)


@dataclasses.dataclass(frozen=True)
class JointConvergence:
    """The criterion sup_w |Q (1 - z^lead L G)| per joint, for the law's model and for a check model.

    Attributes:
        model: Worst value per joint with G the impulse-invariant model itself (about 0:
            plant inversion is exact on its own model).
        zoh: Worst value per joint with G the zero-order-hold discretization of the same
            continuous loop (a model-mismatch check).
        holds: ``zoh < 1`` per joint.
    """

    model: list[float]
    zoh: list[float]
    holds: list[bool]


class JointILC(LearningLaw):
    """Control-based (``kind="control"``) or command-based (``kind="command"``) plant-inversion ILC.

    Args:
        kp: Proportional gains of the controller [1/s^2], (n,).
        kd: Derivative gains [1/s], (n,).
        dt: Sample period [s].
        kind: ``"control"`` (learns u_ILC) or ``"command"`` (learns r).
        q_cutoff_hz: Robust-filter cut-offs per joint [Hz]; None for no filter.
        lead: Samples of lead on the error (default 1, see the module docstring).
        sign: -1 (ilckit, see SIGN) or +1 (as printed; diverges, kept for the record).
    """

    def __init__(
        self,
        kp: object,
        kd: object,
        dt: float = 1e-3,
        *,
        kind: str = "control",
        q_cutoff_hz: object = PAPER_Q_CUTOFFS,
        lead: int = 1,
        sign: int = -1,
    ) -> None:
        kp_arr = np.asarray(kp, dtype=float).reshape(-1)
        n = kp_arr.size
        self.kp = positive_diagonal("kp", kp_arr, n, "1/s^2")
        self.kd = positive_diagonal("kd", kd, n, "1/s")
        if kind not in ("control", "command"):
            raise ConfigError(f"joint ILC kind = {kind!r}; choose 'control' or 'command'")
        if lead not in (0, 1):
            raise ConfigError(f"lead = {lead}; choose 0 or 1 samples")
        if sign not in (-1, 1):
            raise ConfigError(f"sign = {sign}; choose -1 or +1")
        if not dt > 0:
            raise ConfigError(f"dt = {dt}: the sample period must be > 0 [s]")
        self.dt, self.kind, self.lead, self.sign = float(dt), kind, lead, sign
        self.name = "ctrl-ilc" if kind == "control" else "cmd-ilc"
        self.q_cutoff = None if q_cutoff_hz is None else positive_diagonal("q_cutoff_hz", q_cutoff_hz, n, "Hz")
        if self.q_cutoff is not None and np.any(self.q_cutoff >= 0.5 / dt):
            raise ConfigError(f"q_cutoff_hz must be below the Nyquist frequency {0.5 / dt} Hz")
        self.order = 2 if kind == "control" else 3
        self.models = [joint_models(p, d, dt)[kind] for p, d in zip(self.kp, self.kd, strict=True)]
        self._convergence: JointConvergence | None = None
        self._sections: dict[tuple[int, float, bytes], kernels.Cascade] = {}  # Q
        self._designed: dict[bytes, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}  # every L and its zi
        self._inverses: dict[tuple[int, bytes, bytes], tuple[np.ndarray, np.ndarray]] = {}
        for j, (num, den) in enumerate(self.models):
            if not is_minimum_phase(num, den):
                raise ConfigError(
                    f"joint {j + 1}: the discretized model is not minimum phase; plant inversion is unstable"
                )

    def settings(self) -> dict[str, object]:
        """The law's parameters, JSON-ready."""
        return {
            "method": self.name,
            "kp": self.kp.tolist(),
            "kd": self.kd.tolist(),
            "dt": self.dt,
            "q_cutoff_hz": None if self.q_cutoff is None else self.q_cutoff.tolist(),
            "q_order": self.order,
            "lead": self.lead,
            "sign": self.sign,
        }

    def inverse(self, j: int) -> tuple[np.ndarray, np.ndarray]:
        """L of joint j as (b, a) in powers of z^-1: the inverse of the model with its delay removed."""
        num, den = self.models[j]
        key = (j, np.asarray(num, float).tobytes(), np.asarray(den, float).tobytes())
        if key not in self._inverses:
            num = np.trim_zeros(num, "f")
            num = np.trim_zeros(num, "b")  # zeros at z = 0 are the model's delay, covered by the lead
            self._inverses[key] = np.asarray(den, float) / num[0], num / num[0]
        return self._inverses[key]

    def learn_filter(self, error: np.ndarray, scale: float = 1.0) -> np.ndarray:
        """``scale`` times L applied to the error advanced by the lead, per joint, (N, n)."""
        lead, n = self.lead, len(error)
        advanced = error.T[:, lead:]  # per joint along the time axis (the kernels take any strides)
        b, a, zi = self._inverse_bank()
        # steady state for the error held at e[0] before the trial: zero initial conditions would
        # treat an initial error as a step, which the inverse turns into a spike at t = 0
        out = np.empty(error.shape)
        kernels.lfilter(scale * b, a, advanced, scale * zi * advanced[:, :1], out=out[: n - lead].T)
        if lead:
            # the last `lead` samples have no measured error ahead of them: hold the last learned value
            # (the error held after the trial would only have shaped these samples)
            out[n - lead :] = out[n - lead - 1]
        return out

    def _inverse_bank(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every joint's L as rows (b, a, zi), zero-padded to one length; zi the steady state for a unit input."""
        inverses = [self.inverse(j) for j in range(self.kp.size)]
        key = b"".join(b.tobytes() + b"|" + a.tobytes() for b, a in inverses)
        if key not in self._designed:
            taps = max(max(len(b), len(a)) for b, a in inverses)
            bank = np.zeros((3, len(inverses), taps))  # b, a, and zi in the first taps - 1 columns
            for j, (b, a) in enumerate(inverses):
                a = matched_denominator(b, a)  # the inverse is biproper after removing the delay
                bank[0, j, : len(b)], bank[1, j, : len(a)] = b, a
                bank[2, j, : len(a) - 1] = signal.lfilter_zi(b, a)
            self._designed = {key: (bank[0], bank[1], bank[2, :, : taps - 1])}  # the models rarely change
        return self._designed[key]

    def robust_filter(self, values: np.ndarray) -> np.ndarray:
        """Q per joint, zero phase (forwards and backwards): :func:`scipy.signal.sosfiltfilt`'s arithmetic.

        Always a new array (without a filter, a copy of ``values``).
        """
        if self.q_cutoff is None:
            return np.array(values)
        sections = self._filters()
        padlen = min(3 * (2 * len(sections[0]) + 1), values.shape[0] - 1)  # sosfiltfilt's default
        out = np.empty(values.shape)
        kernels.zero_phase(sections, values.T, padlen, out=out.T)  # every joint with its own cut-off, together
        return out

    def _filters(self) -> kernels.Cascade:
        """Q's second-order sections with one row per joint, zi from ``sosfilt_zi``: designed once."""
        assert self.q_cutoff is not None
        key = (self.order, self.dt, self.q_cutoff.tobytes())
        if key not in self._sections:
            designs = [signal.butter(self.order, c / (0.5 / self.dt), output="sos") for c in self.q_cutoff]
            states = [signal.sosfilt_zi(sos) for sos in designs]
            sections = [
                (
                    np.array([sos[k, :3] for sos in designs]),
                    np.array([sos[k, 3:] for sos in designs]),
                    np.array([zi[k] for zi in states]),
                )
                for k in range(len(designs[0]))
            ]
            self._sections = {key: kernels.cascade(sections)}
        return self._sections[key]

    def update(self, trial: Trial) -> Correction:
        """One iteration of the law from a joint trial (needs q_des, q, r, u_ilc)."""
        require_arrays(trial, (T, Q, Q_DES, R, U_ILC), self.name)
        if trial[Q].shape[1] != self.kp.size:
            raise ConfigError(f"{self.name}: the trial has {trial[Q].shape[1]} joints, the law {self.kp.size}")
        if abs(trial.dt - self.dt) > 1e-9 * self.dt:
            raise ConfigError(f"{self.name}: the trial's sample period {trial.dt} s differs from the law's {self.dt} s")
        error = trial[Q_DES] - trial[Q]
        learned = self.learn_filter(error, scale=self.sign)  # the sign in L's numerator: one pass less
        offset, feedforward = trial[R], trial[U_ILC]
        if self.kind == "control":
            learned += feedforward
            new = self.robust_filter(learned)
            step, feedforward = new - feedforward, new
        else:
            new = self.robust_filter(offset)
            new += learned
            step, offset = new - offset, new
        frozen(new)  # the reference's own, unshared: it keeps it without a copy
        reference = JointReference(
            t=trial.t,
            q=trial[Q_DES],
            qd=trial[QD_DES],
            qdd=trial[QDD_DES],
            offset=offset,
            feedforward=feedforward,
        )
        if self._convergence is None:
            self._convergence = self.convergence()
        info = {
            "rms_error": kernels.rms_columns(error).tolist(),
            "convergence_model": self._convergence.model,
            "convergence_zoh": self._convergence.zoh,
        }
        return Correction(
            reference=reference, step=step, kind="feedforward" if self.kind == "control" else "offset", info=info
        )

    def convergence(self, points: int = 2000) -> JointConvergence:
        """Evaluate sup_w |Q (1 - z^lead L G)| on a grid up to Nyquist, per joint."""
        freqs = np.linspace(0.0, 0.5 / self.dt, points)
        z = np.exp(2j * np.pi * freqs * self.dt)
        model, zoh = [], []
        for j in range(self.kp.size):
            b, a = self.inverse(j)
            lz = np.polyval(b[::-1], 1 / z) / np.polyval(a[::-1], 1 / z)
            if self.q_cutoff is None:
                q = np.ones_like(z)
            else:
                bq, aq = signal.butter(self.order, self.q_cutoff[j] / (0.5 / self.dt))
                q = np.abs(frequency_response(bq, aq, self.dt, freqs)) ** 2  # forwards and backwards
            g_model = frequency_response(*self.models[j], self.dt, freqs)
            if self.kind == "command":  # the law models the sampled loop as z^-lead G_r_bar (see LEAD)
                g_model = g_model * z ** (-self.lead)
            g_zoh = frequency_response(*self._zoh(j), self.dt, freqs)
            lead = z**self.lead
            model.append(float(np.max(np.abs(q * (1 + self.sign * lead * lz * g_model)))))
            zoh.append(float(np.max(np.abs(q * (1 + self.sign * lead * lz * g_zoh)))))
        return JointConvergence(model=model, zoh=zoh, holds=[v < 1 for v in zoh])

    def _zoh(self, j: int) -> tuple[np.ndarray, np.ndarray]:
        den = np.array([1.0, self.kd[j], self.kp[j]])
        num = np.array([1.0]) if self.kind == "control" else np.array([self.kd[j], self.kp[j]])
        numd, dend, _ = signal.cont2discrete((num, den), self.dt, method="zoh")
        return np.atleast_1d(np.squeeze(numd)), dend
