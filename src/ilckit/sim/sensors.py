"""What the controller measures: quantized encoders and differentiated velocity."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ilckit import loop_fields as lf
from ilckit.errors import ConfigError


@dataclasses.dataclass(frozen=True)
class Sensors:
    """Joint sensing, sampled once per control period h.

    Attributes:
        resolution: Joint-side encoder resolution [rad], one value or one per joint;
            ``"robot"`` uses the robot's motor encoders through its gears (none if the
            robot does not know them); None measures exact positions.
        velocity_cutoff: Cut-off [Hz] of a first-order low-pass on the backward-difference
            velocity (q_k - q_{k-1}) / h; None for the raw difference; ``"exact"`` reads
            the simulator's joint velocity (for tests that isolate other effects).
    """

    resolution: str | float | tuple[float, ...] | None = "robot"
    velocity_cutoff: float | str | None = None

    def __post_init__(self) -> None:
        if isinstance(self.velocity_cutoff, str) and self.velocity_cutoff != "exact":
            raise ConfigError(
                f"sensors.velocity_cutoff = {self.velocity_cutoff!r}: give a frequency [Hz], None or 'exact'"
            )
        if isinstance(self.velocity_cutoff, int | float) and not self.velocity_cutoff > 0:
            raise ConfigError(f"sensors.velocity_cutoff = {self.velocity_cutoff}: must be > 0 [Hz]")
        if isinstance(self.resolution, str) and self.resolution != "robot":
            raise ConfigError(f"sensors.resolution = {self.resolution!r}: give [rad], None or 'robot'")


class SensorState:
    """Running state of :class:`Sensors` for one plant (preallocated, no per-step allocation)."""

    def __init__(self, sensors: Sensors, robot_resolution: np.ndarray | None, n: int, dt: float) -> None:
        resolution = robot_resolution if sensors.resolution == "robot" else sensors.resolution
        if resolution is None:
            self.resolution = None
        else:
            self.resolution = np.broadcast_to(np.asarray(resolution, dtype=float), (n,)).copy()
            if np.any(~(self.resolution > 0)):
                raise ConfigError(f"sensors.resolution = {resolution}: must be > 0 [rad]")
        self.exact_velocity = sensors.velocity_cutoff == "exact"
        cutoff = sensors.velocity_cutoff if isinstance(sensors.velocity_cutoff, int | float) else None
        self.alpha = 0.0 if cutoff is None else math.exp(-2.0 * math.pi * cutoff * dt)
        self.inv_dt = 1.0 / dt
        self.q = np.zeros(n)
        self.qd = np.zeros(n)
        self._prev = np.zeros(n)
        self._raw = np.zeros(n)

    #: What the compiled loop reads of the sensors (:mod:`ilckit.loop_fields`); ``loop_state()`` gives the values.
    LOOP_FIELDS = (
        lf.read("resolution", "n", optional=True, help="encoder resolution [rad]; None: exact positions"),
        lf.flag("exact_velocity"),
        lf.number("alpha", help="the velocity filter's pole (0: plain difference)"),
        lf.number("inv_dt", help="1 / period [1/s]"),
        *(lf.written(name, "n") for name in ("q", "qd", "prev", "raw")),
    )

    def loop_state(self) -> dict[str, object]:
        """What the compiled loop needs of the sensors: their settings and the arrays it samples into.

        The arrays it writes are this object's own: see :mod:`ilckit.native`.
        """
        return {
            "resolution": None if self.resolution is None else np.ascontiguousarray(self.resolution, dtype=float),
            "exact_velocity": bool(self.exact_velocity),
            "alpha": float(self.alpha),
            "inv_dt": float(self.inv_dt),
            "q": self.q,
            "qd": self.qd,
            "prev": self._prev,
            "raw": self._raw,
        }

    def reset(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Start from rest at ``q`` (velocity estimate ``qd``)."""
        self.quantize(q, self._prev)
        self.q[:] = self._prev
        self.qd[:] = qd

    def quantize(self, q: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Encoder reading of ``q``: the nearest multiple of the resolution."""
        if self.resolution is None:
            out[:] = q
        else:
            np.divide(q, self.resolution, out=out)
            np.rint(out, out=out)
            out *= self.resolution
        return out

    def sample(self, q_true: np.ndarray, qd_true: np.ndarray) -> None:
        """Take one sample; results in :attr:`q` and :attr:`qd`."""
        prev, q, qd = self._prev, self.q, self.qd
        prev[:] = q
        self.quantize(q_true, q)
        if self.exact_velocity:
            qd[:] = qd_true
        elif self.alpha:
            raw = self._raw
            np.subtract(q, prev, out=raw)
            raw *= (1.0 - self.alpha) * self.inv_dt
            qd *= self.alpha
            qd += raw
        else:
            np.subtract(q, prev, out=qd)
            qd *= self.inv_dt
