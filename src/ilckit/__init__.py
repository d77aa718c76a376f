"""ilckit: iterative learning control for robot manipulators.

``import ilckit`` gives every name the README's snippets use (:data:`__all__`): the robot, its
plant and model, the controllers, the references, ``run_trial``, the learning laws and session,
``Trial``, the log readers and the run specification. Each loads its module on first use, so
``import ilckit`` itself loads neither MuJoCo nor Pinocchio (a law learning from a log needs
neither).
"""

from __future__ import annotations

import importlib
from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("ilckit")
except PackageNotFoundError:  # running from a source tree
    __version__ = "0.0.0+source"

#: Each public name and the module that defines it.
_PUBLIC = {
    # robots, the nominal model, the plant
    "Robot": "ilckit.robots.base",
    "get_robot": "ilckit.robots",
    "typical_mismatch": "ilckit.sim.typical",
    "NominalModel": "ilckit.model",
    "Plant": "ilckit.sim.plant",
    "Mismatch": "ilckit.sim.mismatch",
    "Scene": "ilckit.sim.scene",
    "Sensors": "ilckit.sim.sensors",
    "PlantSpec": "ilckit.sim.plants",
    "get_plant": "ilckit.sim.plants",
    # controllers
    "CONTROLLERS": "ilckit.controllers",
    "CartesianImpedance": "ilckit.control",
    "ComputedTorque": "ilckit.control",
    "DisturbanceObserver": "ilckit.control",
    "FrankaExampleImpedance": "ilckit.control",
    # references and one trial
    "CartesianReference": "ilckit.references",
    "JointReference": "ilckit.references",
    "point_to_point": "ilckit.references",
    "sinusoid_mixture": "ilckit.references",
    "load_reference_csv": "ilckit.references",
    "run_trial": "ilckit.runner",
    "Trial": "ilckit.trial",
    # learning
    "LAWS": "ilckit.learning",
    "Gains": "ilckit.learning",
    "build_law": "ilckit.learning",
    "make_law": "ilckit.learning",
    "LearningLaw": "ilckit.learning",
    "Correction": "ilckit.learning",
    "IRLC": "ilckit.learning",
    "QLILC": "ilckit.learning",
    "JointILC": "ilckit.learning",
    "PTypeILC": "ilckit.learning",
    "PDTypeILC": "ilckit.learning",
    "NormOptimalILC": "ilckit.learning",
    "Session": "ilckit.session",
    "StopRules": "ilckit.session",
    "SCENARIOS": "ilckit.scenarios",
    # logs of real trials
    "read_cartesian_log": "ilckit.io.csv_log",
    "read_joint_log": "ilckit.io.csv_log",
    "read_cartesian_bag": "ilckit.io.bag",
    # the run specification
    "RunSpec": "ilckit.spec",
    "Run": "ilckit.assembly",
    "build": "ilckit.assembly",
    # errors
    "IlckitError": "ilckit.errors",
    "ConfigError": "ilckit.errors",
    "RobotError": "ilckit.errors",
    "TrajectoryError": "ilckit.errors",
    "LogError": "ilckit.errors",
    "KinematicsError": "ilckit.errors",
    "SolverError": "ilckit.errors",
    "DivergenceError": "ilckit.errors",
}

__all__ = ["__version__", *_PUBLIC]


def __getattr__(name: str) -> object:
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f"module 'ilckit' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # once loaded, a plain attribute
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_PUBLIC))
