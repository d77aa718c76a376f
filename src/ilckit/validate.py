"""Validation of per-DOF gains and levels, shared by the controllers and the learning laws.

It needs numpy alone: a learning law that checks its gains here loads no robot model.
"""

from __future__ import annotations

import numpy as np

from ilckit.errors import ConfigError


def positive_diagonal(name: str, values: object, n: int, unit: str, *, allow_zero: bool = False) -> np.ndarray:
    """A length-``n`` array of finite positive gains (the diagonal of a positive-definite matrix).

    ``allow_zero`` accepts zeros too (a positive semi-definite diagonal, e.g. friction levels).

    Raises:
        ConfigError: Wrong length, or a value that is not finite and > 0 (>= 0 with ``allow_zero``).
    """
    array = np.array(values, dtype=float).reshape(-1)
    if array.size == 1:
        array = np.full(n, float(array[0]))
    if array.shape != (n,):
        raise ConfigError(f"{name} has {array.size} values, expected {n} (one per DOF) [{unit}]")
    bad = np.flatnonzero(~(np.isfinite(array) & ((array >= 0) if allow_zero else (array > 0))))
    if bad.size:
        i = int(bad[0])
        kind, bound = ("non-negative", ">= 0") if allow_zero else ("positive definite", "> 0")
        raise ConfigError(f"{name} must be {kind}: {name}[{i}] = {array[i]}; give {n} finite values {bound} [{unit}]")
    array.setflags(write=False)
    return array
