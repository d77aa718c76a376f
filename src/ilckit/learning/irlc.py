"""Iterative Reference Learning Control, IRLC paper eqs. (13)-(16).

The paper's law (``error_rate="paper"``, ``form="reference"``):

    xi_d^{i+1} = xi_d^i + beta K^-1 D [R e^i - xi_dot^i],   e = xi_R - xi,   xi_d^0 = xi_R

The printed eq. (16) writes R (xi_R - e); substituting eqs. (13)-(14) into eq. (8) gives
R e (a step K^-1 Delta F_ff of the reference produces the same force as Delta F_ff), so
ilckit implements R e. Rotations: e_rot = log(R_R R^T) in the base frame and the
update is applied as a rotation, R_d^{i+1} = Exp(delta) R_d^i.

Options documented beside the paper's law (all off by default):

- ``error_rate="full"``: zeta = e_dot + R e with e_dot = xi_dot_R - xi_dot, for moving
  references (the paper assumes xi_dot_R = 0, eq. 12, and so drives R e - xi_dot to zero,
  leaving a lag of v / R on a moving reference).
- ``form="feedforward"``: eq. (13), F_ff^{i+1} = F_ff^i + beta D zeta^i through the
  controller's feedforward wrench; equivalent to the reference form (exactly for
  translation, to first order for rotation).
- ``contact_threshold`` [N]: where the measured external force exceeds it, the update
  is frozen (``contact_mode="freeze"``) or leaks the accumulated offset back towards
  xi_R by the fraction ``leak`` (``"leak"``), so a blocked motion does not wind up.
- ``max_step`` (per DOF, per iteration) and ``max_offset`` (per DOF, |xi_d - xi_R|) bounds.
- ``lowpass_hz``: a zero-phase 2nd-order Butterworth low-pass on the correction, since the
  law barely contracts above a few Hz.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

from ilckit import kernels
from ilckit.analysis.irlc import index_of_zeta, zeta
from ilckit.analysis.metrics import peak_contact_force, row_norms
from ilckit.errors import ConfigError
from ilckit.gains import PAPER_DAMPING, PAPER_STIFFNESS
from ilckit.geometry import offset_poses, pose_error_series, reference_twist
from ilckit.learning.base import Correction, LearningLaw, offset_reference, positive_scalar, require_arrays
from ilckit.references import CartesianReference
from ilckit.trial import CMD_POSE, CMD_WRENCH, POSE, REF_POSE, TWIST, WRENCH_EXT, T, Trial
from ilckit.validate import positive_diagonal

CARTESIAN = (T, POSE, TWIST, REF_POSE, CMD_POSE, CMD_WRENCH)
#: The IRLC paper's settings for the peg-in-hole and snap-fit (Sec. IV-B): beta 0.5, R 2.5 / 0.92 1/s.
PAPER_SETTINGS: dict[str, object] = {"beta": 0.5, "r_gain": (2.5, 2.5, 2.5, 0.92, 0.92, 0.92)}
#: ilckit's recommended settings for insertions, derived on the calibrated Panda (README, Results):
#: beta 0.5 and translational R 2.5 1/s (the paper's values), rotational R 0.34 1/s, and a
#: contact-aware update that leaks the correction back where the measured force exceeds 3 N (free
#: motion reads 0 N; resting on a face at least 4 N), which stops the windup and keeps success once
#: reached. Chosen by two sweeps over plant seeds 0-4 (9 iterations; the grids and results are in
#: docs/recommended/): the most seeds with a first success within 3 iterations, kept for 5 more, and
#: every peak below 50 N, then the lowest median. They are not inside Theorem III.1's conditions: with
#: R 0.34 in rotation, ``ilckit check irlc`` gives beta_max 0.43 (nominal model) and 0.41 (calibrated plant).
RECOMMENDED_SETTINGS: dict[str, object] = {
    "beta": 0.5,
    "r_gain": (2.5, 2.5, 2.5, 0.34, 0.34, 0.34),
    "contact_threshold": 3.0,
    "contact_mode": "leak",
}
#: What the compiled learning signal checks for NaN on its way.
SIGNAL_ARRAYS = (POSE, TWIST, REF_POSE)


class IRLC(LearningLaw):
    """The IRLC update law and its documented options (see the module docstring).

    Args:
        stiffness: Diagonal of K, (6,) [N/m, N m/rad] (the controller's).
        damping: Diagonal of D, (6,) [N s/m, N m s/rad].
        beta: Learning gain beta > 0.
        r_gain: Diagonal of R > 0, (6,) [1/s]; or give ``upsilon``.
        upsilon: Diagonal of Upsilon, (6,): R = D^-1 (K - Upsilon) (eq. 15).
        error_rate: ``"paper"`` (e_dot = -xi_dot) or ``"full"`` (xi_dot_R - xi_dot).
        form: ``"reference"`` (eq. 16) or ``"feedforward"`` (eq. 13).
        contact_threshold: External force norm [N] above which the update is frozen or leaks.
        contact_mode: ``"freeze"`` or ``"leak"``.
        leak: Fraction of the offset xi_d - xi_R removed per iteration where in contact.
        max_step: Bound on the per-iteration change per DOF, (6,) [m, rad] (reference form).
        max_offset: Bound on |xi_d - xi_R| per DOF, (6,) [m, rad] (reference form).
        lowpass_hz: Cut-off of the zero-phase low-pass on the correction [Hz].
    """

    name = "irlc"

    def __init__(
        self,
        stiffness: object = PAPER_STIFFNESS,
        damping: object = PAPER_DAMPING,
        beta: float = 0.5,
        r_gain: object = None,
        upsilon: object = None,
        *,
        error_rate: str = "paper",
        form: str = "reference",
        contact_threshold: float | None = None,
        contact_mode: str = "freeze",
        leak: float = 0.5,
        max_step: object = None,
        max_offset: object = None,
        lowpass_hz: float | None = None,
    ) -> None:
        self.stiffness = positive_diagonal("stiffness K", stiffness, 6, "N/m, N m/rad")
        self.damping = positive_diagonal("damping D", damping, 6, "N s/m, N m s/rad")
        self.beta = positive_scalar("beta", beta)
        if (r_gain is None) == (upsilon is None):
            raise ConfigError("irlc: give exactly one of R (r_gain) and Upsilon")
        if r_gain is not None:
            self.r_gain = positive_diagonal("R", r_gain, 6, "1/s")
        else:
            ups = np.broadcast_to(np.asarray(upsilon, dtype=float), (6,))
            r = (self.stiffness - ups) / self.damping
            self.r_gain = positive_diagonal("R = D^-1 (K - Upsilon)", r, 6, "1/s")
        self.upsilon = self.stiffness - self.r_gain * self.damping
        if error_rate not in ("paper", "full"):
            raise ConfigError(f"irlc: error_rate = {error_rate!r}; choose 'paper' or 'full'")
        if form not in ("reference", "feedforward"):
            raise ConfigError(f"irlc: form = {form!r}; choose 'reference' or 'feedforward'")
        if contact_mode not in ("freeze", "leak"):
            raise ConfigError(f"irlc: contact_mode = {contact_mode!r}; choose 'freeze' or 'leak'")
        if not 0.0 <= leak <= 1.0:
            raise ConfigError(f"irlc: leak = {leak}; must be in [0, 1]")
        self.error_rate, self.form, self.contact_mode, self.leak = error_rate, form, contact_mode, float(leak)
        self.contact_threshold = (
            None if contact_threshold is None else positive_scalar("contact_threshold", contact_threshold)
        )
        self.max_step = None if max_step is None else positive_diagonal("max_step", max_step, 6, "m, rad")
        self.max_offset = None if max_offset is None else positive_diagonal("max_offset", max_offset, 6, "m, rad")
        self.lowpass_hz = None if lowpass_hz is None else positive_scalar("lowpass_hz", lowpass_hz)

    def settings(self) -> dict[str, object]:
        """The law's parameters, JSON-ready."""
        return {
            "method": self.name,
            "stiffness": self.stiffness.tolist(),
            "damping": self.damping.tolist(),
            "beta": self.beta,
            "R": self.r_gain.tolist(),
            "upsilon": self.upsilon.tolist(),
            "error_rate": self.error_rate,
            "form": self.form,
            "contact_threshold": self.contact_threshold,
            "contact_mode": self.contact_mode,
            "leak": self.leak,
            "max_step": None if self.max_step is None else self.max_step.tolist(),
            "max_offset": None if self.max_offset is None else self.max_offset.tolist(),
            "lowpass_hz": self.lowpass_hz,
        }

    def update(self, trial: Trial) -> Correction:
        """Eq. (16) (or eq. 13) from one Cartesian trial; see the module docstring."""
        needed = CARTESIAN + (("wrench_ext",) if self.contact_threshold is not None else ())
        require_arrays(trial, needed, "irlc", checked=SIGNAL_ARRAYS)  # irlc_step checks those on its way
        gain = self.beta * self.damping if self.form == "feedforward" else self.beta * self.damping / self.stiffness
        rate = None
        if self.error_rate == "full":
            require_arrays(trial, ("ref_pose",), "irlc")
            rate = reference_twist(trial[REF_POSE], trial.dt)
        fast = kernels.irlc_step(trial, self.r_gain, gain, self.damping, rate)  # the lines below in one pass
        if fast is None:
            require_arrays(trial, SIGNAL_ARRAYS, "irlc")  # raises if the pass found inf or NaN
            z = zeta(trial, self.r_gain, error_rate=self.error_rate)
            step, index = gain * z, index_of_zeta(z, trial.t, self.damping, self.beta)
        else:
            step, index = fast[0], self.beta * fast[1]
        if self.lowpass_hz is not None:  # before the contact mask, so frozen samples stay frozen
            step = zero_phase_lowpass(step, self.lowpass_hz, trial.dt)
        cmd, ref = trial[CMD_POSE], trial[REF_POSE]
        in_contact = np.zeros(len(step), dtype=bool)
        if self.contact_threshold is not None:
            in_contact = row_norms(trial[WRENCH_EXT][:, :3]) > self.contact_threshold
            if self.contact_mode == "freeze" or self.form == "feedforward":
                step[in_contact] = 0.0
            else:
                offset = pose_error_series(cmd, ref)  # xi_d - xi_R
                step[in_contact] = -self.leak * offset[in_contact]
        if self.max_step is not None and self.form == "reference":
            step = np.clip(step, -self.max_step, self.max_step)
        if self.form == "feedforward":
            reference = CartesianReference.from_poses(trial.t, cmd, feedforward=trial[CMD_WRENCH] + step)
        elif self.max_offset is None:  # xi_d^{i+1}: position + step, rotation Exp(step) R_d
            reference, _, _ = offset_reference(trial.t, cmd, step, trial[CMD_WRENCH])
        else:
            poses = offset_poses(cmd, step)
            offset = np.clip(pose_error_series(poses, ref), -self.max_offset, self.max_offset)
            reference, step, _ = offset_reference(trial.t, ref, offset, trial[CMD_WRENCH], against=cmd)
            # step: what the bound left of it
        info: dict[str, object] = {
            "V": index,
            "contact_fraction": float(in_contact.mean()),
        }
        if WRENCH_EXT in trial:
            info["peak_contact_force_N"] = peak_contact_force(trial)
        kind = "wrench" if self.form == "feedforward" else "reference"
        correction = Correction(reference=reference, step=step, kind=kind, info=info)
        info["max_step"] = correction.max_step.tolist()
        return correction


def zero_phase_lowpass(values: np.ndarray, cutoff_hz: float, dt: float, order: int = 2) -> np.ndarray:
    """Butterworth low-pass run forwards and backwards (no phase lag), along axis 0."""
    nyquist = 0.5 / dt
    if cutoff_hz >= nyquist:
        raise ConfigError(f"lowpass cut-off {cutoff_hz} Hz must be below the Nyquist frequency {nyquist} Hz")
    sos = signal.butter(order, cutoff_hz / nyquist, output="sos")
    padlen = min(3 * (2 * len(sos) + 1), len(values) - 1)
    return signal.sosfiltfilt(sos, values, axis=0, padlen=padlen)
