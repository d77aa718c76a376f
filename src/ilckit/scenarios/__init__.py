"""Task scenarios of both papers: a scene, a plant, a controller, a demonstration, a success test.

:data:`SCENARIOS` names them (:mod:`.registry`); importing this package loads no simulator, each
scenario's module loads when it is built or named here.
"""

from __future__ import annotations

import importlib

from ilckit.scenarios.registry import SCENARIOS, ScenarioEntry

_LAZY = {"Scenario": "ilckit.scenarios.base", "peg_in_hole": "ilckit.scenarios.peg"}


def __getattr__(name: str) -> object:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'ilckit.scenarios' has no attribute {name!r}")


__all__ = ["SCENARIOS", "Scenario", "ScenarioEntry", "peg_in_hole"]
