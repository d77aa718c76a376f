"""Learning laws with one interface, ``update(trial) -> Correction``; by name in :data:`LAWS` (:mod:`.laws`)."""

from __future__ import annotations

from ilckit.learning.base import Correction, LearningLaw
from ilckit.learning.irlc import IRLC
from ilckit.learning.joint_ilc import JointILC
from ilckit.learning.laws import LAWS, Gains, LawEntry, build_law, gains_of, make_law
from ilckit.learning.norm_optimal import NormOptimalILC
from ilckit.learning.p_ilc import PTypeILC
from ilckit.learning.pd_ilc import PDTypeILC
from ilckit.learning.ql_ilc import QLILC

__all__ = [
    "IRLC",
    "QLILC",
    "Correction",
    "JointILC",
    "LearningLaw",
    "NormOptimalILC",
    "PDTypeILC",
    "PTypeILC",
    "LAWS",
    "Gains",
    "LawEntry",
    "build_law",
    "gains_of",
    "make_law",
]
