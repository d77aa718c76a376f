"""Validation of per-DOF values: gains and levels of the controllers and laws, and configuration vectors.

It needs numpy alone: a learning law that checks its gains here loads no robot model.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np

from ilckit.errors import ConfigError


def broadcast(values: object, n: int) -> np.ndarray:
    """``values`` as a flat float array, one value repeated for all ``n`` DOFs (its length is the caller's to check)."""
    array = np.array(values, dtype=float).reshape(-1)
    return np.full(n, float(array[0])) if array.size == 1 else array


def per_dof(name: str, raw: object, n: int) -> np.ndarray:
    """A configuration value that is one number for every DOF or exactly ``n`` numbers, all finite.

    ``raw`` is what a file gave (a number or a list): booleans and strings are refused, not
    converted. Gains are then checked by the law or controller that takes them
    (:func:`positive_diagonal`).

    Raises:
        ConfigError: Not 1 or ``n`` finite numbers, naming ``name`` and what was given.
    """
    items = raw if isinstance(raw, list | tuple) else [raw]
    if any(isinstance(v, bool) or not isinstance(v, int | float) for v in items):
        raise ConfigError(f"{name}: give 1 or {n} finite numbers, got {raw!r}")
    value = broadcast(items, n)
    if value.shape != (n,) or not np.all(np.isfinite(value)):
        raise ConfigError(f"{name}: give 1 or {n} finite numbers, got {raw!r}")
    return value


def positive_diagonal(name: str, values: object, n: int, unit: str, *, allow_zero: bool = False) -> np.ndarray:
    """A length-``n`` array of finite positive gains (the diagonal of a positive-definite matrix).

    ``allow_zero`` accepts zeros too (a positive semi-definite diagonal, e.g. friction levels).

    Raises:
        ConfigError: Wrong length, or a value that is not finite and > 0 (>= 0 with ``allow_zero``).
    """
    array = broadcast(values, n)
    if array.shape != (n,):
        raise ConfigError(f"{name} has {array.size} values, expected {n} (one per DOF) [{unit}]")
    bad = np.flatnonzero(~(np.isfinite(array) & ((array >= 0) if allow_zero else (array > 0))))
    if bad.size:
        i = int(bad[0])
        kind, bound = ("non-negative", ">= 0") if allow_zero else ("positive definite", "> 0")
        raise ConfigError(f"{name} must be {kind}: {name}[{i}] = {array[i]}; give {n} finite values {bound} [{unit}]")
    array.setflags(write=False)
    return array


def read_toml(path: str | Path, flag: str, fix: str, error: type[Exception] = ConfigError) -> dict[str, object]:
    """The tables of the TOML file ``path`` that option ``flag`` named.

    Raises:
        error: Missing (``fix`` says what to give) or not valid TOML, naming ``flag`` and the file.
    """
    file = Path(path)
    if not file.is_file():
        raise error(f"{flag} '{path}' does not exist; {fix}")
    try:
        return tomllib.loads(file.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise error(f"{flag} '{path}' is not valid TOML ({exc}); {fix}") from None
