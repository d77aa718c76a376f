"""Arimoto's P-type ILC: u^{i+1}(k) = u^i(k) + s Gamma_p e^i(k + lead), a baseline for fair comparisons.

On the reference offset, the joint command offset r or the feedforward u_ILC (:mod:`ilckit.learning.targets`).
"""

from __future__ import annotations

import numpy as np

from ilckit import kernels
from ilckit.errors import ConfigError
from ilckit.learning.base import Correction, LearningLaw
from ilckit.learning.targets import TARGETS, advance, correction, gains, inputs
from ilckit.trial import Trial


class PTypeILC(LearningLaw):
    """Arimoto's P-type ILC.

    Args:
        gain: Gamma_p per DOF (one value or one per DOF).
        target: ``"reference"``, ``"offset"`` (r) or ``"feedforward"`` (u_ILC).
        lead: Samples of lead on the error (1: the input at k first shows at k + 1).
    """

    name = "p-ilc"

    def __init__(self, gain: object = 0.5, *, target: str = "reference", lead: int = 1) -> None:
        if target not in TARGETS:
            raise ConfigError(f"target = {target!r}; choose one of {', '.join(TARGETS)}")
        if lead < 0:
            raise ConfigError(f"lead = {lead}: must be >= 0 samples")
        self.gain, self.target, self.lead = gain, target, int(lead)

    def settings(self) -> dict[str, object]:
        """The law's parameters, JSON-ready."""
        return {"method": self.name, "gain": np.asarray(self.gain).tolist(), "target": self.target, "lead": self.lead}

    def update(self, trial: Trial) -> Correction:
        """One P-type step."""
        u, e, s = inputs(trial, self.target)
        gp = gains("gain", self.gain, u.shape[1])
        u_new = kernels.pd_update(u, e, s, gp, np.zeros_like(gp), trial.dt, self.lead)  # the line below, compiled
        if u_new is None:
            u_new = u + s * gp * advance(e, self.lead)
        return correction(trial, self.target, u_new, u, {})
