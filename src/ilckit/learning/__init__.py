"""Learning laws with one interface, ``update(trial) -> Correction``."""

from __future__ import annotations

import numpy as np

from ilckit.analysis.discretize import zoh_model
from ilckit.errors import ConfigError
from ilckit.learning.base import Correction, LearningLaw
from ilckit.learning.irlc import IRLC
from ilckit.learning.joint_ilc import JointILC
from ilckit.learning.norm_optimal import NormOptimalILC
from ilckit.learning.p_ilc import PTypeILC
from ilckit.learning.pd_ilc import PDTypeILC
from ilckit.learning.ql_ilc import QLILC


def make_law(method: str, **options: object) -> LearningLaw:
    """A law by its command-line name: irlc, ilc, ctrl-ilc, cmd-ilc, p-ilc, pd-ilc, norm-optimal.

    For ``norm-optimal`` on joints, pass ``joint_gains=(kp, kd, dt)``: the models are then
    the ZOH discretizations of G(s) (feedforward) or G_r(s) (offset).
    """
    if method == "irlc":
        return IRLC(**options)  # type: ignore[arg-type]
    if method == "ilc":
        return QLILC(**options)  # type: ignore[arg-type]
    if method in ("ctrl-ilc", "cmd-ilc"):
        return JointILC(kind="control" if method == "ctrl-ilc" else "command", **options)  # type: ignore[arg-type]
    if method == "p-ilc":
        return PTypeILC(**options)  # type: ignore[arg-type]
    if method == "pd-ilc":
        return PDTypeILC(**options)  # type: ignore[arg-type]
    if method == "norm-optimal":
        gains = options.pop("joint_gains", None)
        if gains is not None:
            kp, kd, dt = gains  # type: ignore[misc]
            feedforward = options.get("target") == "feedforward"
            models = [
                zoh_model((np.array([1.0]) if feedforward else np.array([d, p]), np.array([1.0, d, p])), dt)
                for p, d in zip(kp, kd, strict=True)
            ]
            options["models"] = models
        return NormOptimalILC(**options)  # type: ignore[arg-type]
    raise ConfigError(f"unknown method '{method}'")


__all__ = [
    "IRLC",
    "QLILC",
    "Correction",
    "JointILC",
    "LearningLaw",
    "NormOptimalILC",
    "PDTypeILC",
    "PTypeILC",
    "make_law",
]
