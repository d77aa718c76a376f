"""The controller interface: one torque per control period."""

from __future__ import annotations

import abc

import numpy as np

from ilckit.errors import ConfigError
from ilckit.model import NominalModel


class Controller(abc.ABC):
    """A discrete-time controller closed at period ``dt``.

    Subclasses bind a reference in :meth:`start` and compute one torque per sample in
    :meth:`torque`. Internal signals worth recording go in :attr:`terms`, arrays of
    shape (N, dim) preallocated by :meth:`start` and filled row by row.

    Args:
        model: The nominal model the controller knows.
        dt: Control period h [s].
    """

    kind = "controller"

    def __init__(self, model: NominalModel, dt: float = 1e-3) -> None:
        if not (np.isfinite(dt) and dt > 0):
            raise ConfigError(f"dt = {dt}: the sample period must be > 0 [s], e.g. 0.001")
        self.model = model
        self.dt = float(dt)
        self.n = model.nq
        self.tau_max = np.asarray(model.robot.tau_max, dtype=float)
        self.terms: dict[str, np.ndarray] = {}

    @abc.abstractmethod
    def start(self, reference: object, samples: int) -> None:
        """Bind ``reference`` and reset internal state for a trial of ``samples`` periods."""

    @abc.abstractmethod
    def torque(self, q: np.ndarray, qd: np.ndarray, k: int) -> np.ndarray:
        """Joint torques [N m] for measured ``q`` [rad], ``qd`` [rad/s] at sample ``k``."""

    def metadata(self) -> dict[str, object]:
        """Gains and options, JSON-ready."""
        return {"kind": self.kind, "dt": self.dt}
