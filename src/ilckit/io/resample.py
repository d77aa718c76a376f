"""Resampling logged signals onto another time base: linear for positions, slerp for orientations.

Used by ``ilckit update --resample`` when a trial was logged with another sample period or
length than the reference, and to put a bag's asynchronous topics on one time base.
Resampling never extrapolates: target times more than half a source period outside the
logged span are refused.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from ilckit.errors import LogError


def check_span(t_src: np.ndarray, t_dst: np.ndarray, what: str) -> None:
    """Refuse target times beyond half a source period outside ``t_src``."""
    half = 0.5 * float(np.mean(np.diff(t_src))) if len(t_src) > 1 else 0.0
    if t_dst[0] < t_src[0] - half - 1e-12 or t_dst[-1] > t_src[-1] + half + 1e-12:
        raise LogError(
            f"{what} spans t = {t_src[0]:.6g} .. {t_src[-1]:.6g} s, the reference {t_dst[0]:.6g} .. {t_dst[-1]:.6g} s; "
            "resampling does not extrapolate: log the whole reference duration"
        )


def resample_linear(t_src: np.ndarray, values: np.ndarray, t_dst: np.ndarray) -> np.ndarray:
    """Values (N,) or (N, m) at ``t_src`` linearly interpolated at ``t_dst`` (ends held within half a period)."""
    values = np.asarray(values, dtype=float)
    if values.ndim == 1:
        return np.interp(t_dst, t_src, values)
    return np.column_stack([np.interp(t_dst, t_src, values[:, j]) for j in range(values.shape[1])])


def resample_quaternions(t_src: np.ndarray, quats: np.ndarray, t_dst: np.ndarray) -> np.ndarray:
    """Unit quaternions (N, 4), ROS order x, y, z, w, slerped at ``t_dst``; signs kept continuous."""
    times = np.clip(t_dst, t_src[0], t_src[-1])
    out = Slerp(t_src, Rotation.from_quat(quats))(times).as_quat()
    # keep the hemisphere of the nearest source sample, so a continuous input stays continuous
    nearest = np.clip(np.searchsorted(t_src, times), 0, len(t_src) - 1)
    out *= np.where(np.einsum("ij,ij->i", out, quats[nearest]) < 0, -1.0, 1.0)[:, None]
    return out


def resample_poses(t_src: np.ndarray, poses: np.ndarray, t_dst: np.ndarray) -> np.ndarray:
    """Poses (N, 7) = position and ROS-order quaternion at ``t_dst``: linear positions, slerp orientations."""
    return np.column_stack(
        [resample_linear(t_src, poses[:, :3], t_dst), resample_quaternions(t_src, poses[:, 3:], t_dst)]
    )
