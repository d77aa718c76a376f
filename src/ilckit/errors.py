"""Exceptions raised by ilckit, by kind.

Every error ilckit raises on purpose derives from :class:`IlckitError`; the command line
prints each as one line and exits with code 2. What a user configured wrongly is a
:class:`ConfigError` (and :class:`RobotError`, :class:`TrajectoryError` for a robot or a
reference); what went wrong while running has its own class: :class:`LogError` (a recorded
log's content), :class:`KinematicsError` (inverse kinematics, a singular Jacobian),
:class:`SolverError` (a solve that did not converge), :class:`DivergenceError` (the simulated
plant blew up). Messages name the field, the value and what to do.
"""

from __future__ import annotations


class IlckitError(Exception):
    """Root of all errors that ilckit raises on purpose."""


class ConfigError(IlckitError, ValueError):
    """A parameter, gain or option has an invalid value."""


class RobotError(IlckitError, ValueError):
    """A robot description cannot be built (unknown name, bad URDF, bad joint)."""


class TrajectoryError(IlckitError, ValueError):
    """A reference trajectory is malformed (shape, NaN, time base)."""


class TrialFormatError(IlckitError, ValueError):
    """A trial file is missing, corrupt or written by a newer ilckit."""


class LogError(TrajectoryError):
    """A recorded trial log's content cannot be learned from (NaN, a broken time base, missing or torn signals)."""


class DivergenceError(IlckitError, RuntimeError):
    """The simulated plant diverged (MuJoCo reset a non-finite state): the gains or the step are too large."""


class KinematicsError(IlckitError, RuntimeError):
    """The robot model cannot do what was asked at a configuration: an unreachable pose, a singular Jacobian."""


class SolverError(IlckitError, RuntimeError):
    """A numerical solve did not converge (not a setting that was wrong, a problem the solver could not finish)."""
