"""Exceptions raised by ilckit.

Every error a user can cause derives from :class:`IlckitError`. Messages name
the offending field, the value that was given and what is allowed, so that the
command line can print them as one line and exit with code 2.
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


class KinematicsError(IlckitError, RuntimeError):
    """The robot model cannot do what was asked at a configuration: an unreachable pose, a singular Jacobian."""


class SolverError(IlckitError, RuntimeError):
    """A numerical solve did not converge (not a setting that was wrong, a problem the solver could not finish)."""

