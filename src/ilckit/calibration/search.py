"""A bounded, derivative-free search over a plant's physical parameters, with its log.

The objectives are simulated measurements (identified fits, RMS and maximum errors):
piecewise smooth at best, since a fit can jump between local minima and Coulomb friction
switches. A compass (coordinate pattern) search needs no gradient, stays inside the box,
and every point it tries is logged: try +-step on each parameter in turn, keep a better
point, halve every step after a sweep without improvement, stop when the steps are below
``tolerance`` of their ranges or after ``max_evaluations``.
"""

from __future__ import annotations

import csv
import dataclasses
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from ilckit.errors import ConfigError


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One searched parameter: its name, its unit and its bounds (documented where it is defined)."""

    name: str
    unit: str
    low: float
    high: float
    start: float

    def __post_init__(self) -> None:
        if not (self.low <= self.start <= self.high and self.low < self.high):
            raise ConfigError(
                f"parameter {self.name}: need low <= start <= high, got {self.low}, {self.start}, {self.high}"
            )


@dataclasses.dataclass
class SearchResult:
    """The best point found and every evaluation made."""

    best: dict[str, float]
    objective: float
    log: list[dict[str, object]]

    def write_log(self, path: Path) -> Path:
        """Write every evaluation as one CSV row (evaluation, parameters, objective, details)."""
        keys: list[str] = []
        for row in self.log:
            keys += [k for k in row if k not in keys]
        with path.open("w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=keys)
            writer.writeheader()
            writer.writerows(self.log)
        return path


def compass_search(
    objective: Callable[[dict[str, float]], tuple[float, dict[str, object]]],
    parameters: Sequence[Parameter],
    *,
    initial_step: float = 0.25,
    tolerance: float = 0.02,
    max_evaluations: int = 80,
    progress: Callable[[int, float], None] | None = None,
) -> SearchResult:
    """Minimize ``objective(point) -> (value, details)`` over the box of ``parameters``.

    Steps start at ``initial_step`` of each range; ``progress(evaluations, best)`` after each.
    """
    log: list[dict[str, object]] = []

    def evaluate(point: np.ndarray) -> float:
        values = {p.name: float(v) for p, v in zip(parameters, point, strict=True)}
        value, details = objective(values)
        log.append({"evaluation": len(log), **values, "objective": value, **details})
        if progress is not None:
            progress(len(log), min(float(r["objective"]) for r in log))  # type: ignore[arg-type]
        return value

    low = np.array([p.low for p in parameters])
    high = np.array([p.high for p in parameters])
    point = np.array([p.start for p in parameters], dtype=float)
    best = evaluate(point)
    steps = initial_step * (high - low)
    while len(log) < max_evaluations and np.any(steps > tolerance * (high - low)):
        improved = False
        for i in range(len(parameters)):
            for sign in (1.0, -1.0):
                if len(log) >= max_evaluations:
                    break
                trial = point.copy()
                trial[i] = np.clip(point[i] + sign * steps[i], low[i], high[i])
                if trial[i] == point[i]:
                    continue
                value = evaluate(trial)
                if value < best:
                    point, best, improved = trial, value, True
                    break
        if not improved:
            steps /= 2
    return SearchResult({p.name: float(v) for p, v in zip(parameters, point, strict=True)}, best, log)
