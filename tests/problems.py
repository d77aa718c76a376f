"""Reference problems with known answers, shared by the tests."""

from __future__ import annotations

import numpy as np
from scipy import signal

from ilckit.references import minimum_jerk
from ilckit.trial import Trial

H = 1e-3


def one_dof_impedance(
    cmd_x: np.ndarray, *, mass: float = 10.6, stiffness: float = 150.0, damping: float = 50.0, force: float = -2.0
) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH response of m x'' = K (x_d - x) - D x' + F from rest at x_d(0): positions and velocities."""
    a = np.array([[0.0, 1.0], [-stiffness / mass, -damping / mass]])
    b = np.array([[0.0, 0.0], [stiffness / mass, 1.0 / mass]])
    ad, bd, *_ = signal.cont2discrete((a, b, np.eye(2), np.zeros((2, 2))), H, method="zoh")
    state = np.array([cmd_x[0], 0.0])
    out = np.empty((len(cmd_x), 2))
    for k, xd in enumerate(cmd_x):
        out[k] = state
        state = ad @ state + bd @ np.array([xd, force])
    return out[:, 0], out[:, 1]


def one_dof_reference(distance: float = 0.2, move: float = 2.0, total: float = 4.0) -> np.ndarray:
    """A minimum-jerk move of ``distance`` [m] over ``move`` seconds from t = 0, then rest until ``total``."""
    t = np.arange(int(round(total / H)) + 1) * H
    return distance * minimum_jerk(t / move)


def one_dof_trial(cmd_x: np.ndarray, ref_x: np.ndarray, **kw: float) -> Trial:
    """A Cartesian trial whose x axis is the 1-DOF impedance (other DOFs at rest, identity rotation)."""
    x, v = one_dof_impedance(cmd_x, **kw)
    samples = len(x)
    quat = np.tile([0.0, 0.0, 0.0, 1.0], (samples, 1))
    zeros3, zeros6 = np.zeros((samples, 3)), np.zeros((samples, 6))

    def pose(values: np.ndarray) -> np.ndarray:
        xyz = zeros3.copy()
        xyz[:, 0] = values
        return np.hstack([xyz, quat])

    twist = zeros6.copy()
    twist[:, 0] = v
    arrays = {"t": np.arange(samples) * H, "q": zeros6, "qd": zeros6, "tau": zeros6, "pose": pose(x), "twist": twist}
    arrays.update(ref_pose=pose(ref_x), cmd_pose=pose(cmd_x), cmd_wrench=zeros6)
    return Trial(arrays=arrays, metadata={})
