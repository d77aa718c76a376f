"""PD-type ILC: u^{i+1}(k) = u^i(k) + s [Gamma_p e^i(k + lead) + Gamma_d e_dot^i(k + lead)], a baseline.

On the reference offset, the joint command offset r or the feedforward u_ILC (:mod:`ilckit.learning.targets`).
"""

from __future__ import annotations

import numpy as np

from ilckit import kernels
from ilckit.learning.base import Correction
from ilckit.learning.p_ilc import PTypeILC
from ilckit.learning.targets import advance, correction, gains, inputs
from ilckit.trial import Trial


class PDTypeILC(PTypeILC):
    """PD-type ILC: the P-type law plus Gamma_d times the error rate (central differences).

    Args:
        gain: Gamma_p per DOF.
        derivative_gain: Gamma_d per DOF [s].
        target: As for :class:`PTypeILC`.
        lead: As for :class:`PTypeILC`.
    """

    name = "pd-ilc"

    def __init__(
        self, gain: object = 0.5, derivative_gain: object = 0.05, *, target: str = "reference", lead: int = 1
    ) -> None:
        super().__init__(gain, target=target, lead=lead)
        self.derivative_gain = derivative_gain

    def settings(self) -> dict[str, object]:
        """The law's parameters, JSON-ready."""
        return {**super().settings(), "derivative_gain": np.asarray(self.derivative_gain).tolist()}

    def update(self, trial: Trial) -> Correction:
        """One PD-type step."""
        u, e, s = inputs(trial, self.target)
        n = u.shape[1]
        gp, gd = gains("gain", self.gain, n), gains("derivative_gain", self.derivative_gain, n)
        u_new = kernels.pd_update(u, e, s, gp, gd, trial.dt, self.lead)  # the lines below, compiled
        if u_new is None:
            rate = np.gradient(e, trial.dt, axis=0)
            u_new = u + s * advance(gp * e + gd * rate, self.lead)
        return correction(trial, self.target, u_new, u, {})
