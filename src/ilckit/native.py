"""Glue to the compiled closed loop (``ilckit._loop``); the Python loop in :mod:`ilckit.runner` is the reference.

Until the extension is built this module reports it unavailable and the runner uses
the Python loop.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

try:  # pragma: no cover - depends on the build
    from ilckit import _loop  # type: ignore[attr-defined]
except ImportError:  # pragma: no cover
    _loop = None


def why_not(plant: object, controller: object, wrench: object) -> str:
    """Why the compiled loop cannot run this trial ('' if it can)."""
    if _loop is None:
        return "the compiled extension ilckit._loop is not built"
    return ""


def supports(plant: object, controller: object, wrench: object) -> bool:
    """True if the compiled loop can run this plant and controller."""
    return why_not(plant, controller, wrench) == ""


def run_loop(
    plant: object,
    controller: object,
    samples: int,
    q: np.ndarray,
    qd: np.ndarray,
    tau: np.ndarray,
    q_true: np.ndarray,
    tau_ext: np.ndarray,
    *,
    progress: Callable[[int], None] | None = None,
) -> None:
    """Run the whole closed loop in compiled code, filling the arrays in place."""
    raise NotImplementedError("ilckit._loop is not built")
