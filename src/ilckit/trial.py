"""The record of one execution: every sampled signal plus metadata, saved as ``.npz``.

Arrays (N samples, n joints):

- ``t`` (N,) [s]; ``q``, ``qd`` (N, n) measured joint positions [rad] and velocities
  [rad/s]; ``tau`` (N, n) commanded torques [N m]; ``q_true`` (N, n) simulator truth;
  ``tau_ext`` (N, n) joint torques from contacts and applied wrenches [N m], as MuJoCo
  computed them in the last physics substep of period k (at t_k with one substep);
- ``pose`` (N, 7) TCP (x, y, z, qx, qy, qz, qw) from the measured joints and the
  nominal kinematics, as a robot reports it; ``twist`` (N, 6) (v, omega) = J qd;
  ``wrench_ext`` (N, 6) external wrench at the TCP in the base frame, J^-T tau_ext;
- Cartesian trials: ``cmd_pose`` (N, 7) the reference commanded to the controller
  (xi_d) and ``ref_pose`` (N, 7) the task's desired pose (xi_R); ``cmd_wrench`` (N, 6)
  feedforward; joint trials: ``q_des``, ``qd_des``, ``qdd_des``, ``r``, ``u_ilc``;
- controller terms as ``term_<name>``.

The JSON ``metadata`` entry holds the robot, controller gains, mismatch, seed, the
ilckit version and the file format version. Loading uses no pickle.
"""

from __future__ import annotations

import dataclasses
import json
import os
import stat
import tempfile
import zipfile
import zlib
from pathlib import Path

import numpy as np

from ilckit.errors import TrialFormatError

#: The signals of a trial by name, each key spelled once (units in the module docstring): code reads
#: ``trial[POSE]``, not ``trial["pose"]``. ``T`` is the time, ``R`` the command offset r of a joint trial.
T, Q, QD, TAU, Q_TRUE, TAU_EXT = "t", "q", "qd", "tau", "q_true", "tau_ext"
POSE, TWIST, WRENCH_EXT = "pose", "twist", "wrench_ext"
CMD_POSE, CMD_WRENCH, REF_POSE = "cmd_pose", "cmd_wrench", "ref_pose"
Q_DES, QD_DES, QDD_DES, CMD_Q, R, U_ILC = "q_des", "qd_des", "qdd_des", "cmd_q", "r", "u_ilc"
TERM_FORCE, TERM_POSE_ERROR = "term_force", "term_pose_error"  # the impedance controllers' recorded terms
#: The Cartesian signals the nominal kinematics give a trial (model.cartesian_signals; a Cartesian controller's
#: compiled loop records them as it computes them), with their columns.
CARTESIAN_SIGNALS = {POSE: 7, TWIST: 6, WRENCH_EXT: 6}
SIGNALS = (T, Q, QD, TAU, Q_TRUE, TAU_EXT, POSE, TWIST, WRENCH_EXT, CMD_POSE, CMD_WRENCH, REF_POSE, Q_DES, QD_DES,
           QDD_DES, CMD_Q, R, U_ILC, TERM_FORCE, TERM_POSE_ERROR)  # fmt: skip

FORMAT_VERSION = 1
_UMASK = os.umask(0)
os.umask(_UMASK)
REQUIRED = (T, Q, QD, TAU)


@dataclasses.dataclass
class Trial:
    """One trial: named arrays on a common time base plus JSON metadata.

    The arrays that :func:`ilckit.runner.run_trial` takes from the reference (``cmd_wrench``,
    ``q_des``, ``qd_des``, ``qdd_des``, ``cmd_q``, ``r``, ``u_ilc``) are the reference's own
    read-only arrays: replace them rather than edit them in place.
    """

    arrays: dict[str, np.ndarray]
    metadata: dict[str, object]

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.arrays[name]
        except KeyError:
            raise KeyError(f"trial has no array '{name}'. Arrays: {', '.join(sorted(self.arrays))}") from None

    def __contains__(self, name: str) -> bool:
        return name in self.arrays

    @property
    def t(self) -> np.ndarray:
        """Sample times [s], (N,)."""
        return self.arrays["t"]

    @property
    def dt(self) -> float:
        """Sample period [s]."""
        return float(self.t[1] - self.t[0])

    def save(self, path: str | Path) -> Path:
        """Write the trial as ``.npz`` atomically (a crash never leaves half a file).

        Returns:
            The path written.
        """
        path = Path(path)
        meta = {**self.metadata, "format_version": FORMAT_VERSION}
        payload = {name: np.ascontiguousarray(a) for name, a in self.arrays.items()}
        payload["metadata"] = np.array(json.dumps(meta))
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=path.name, suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "wb") as handle:
                np.savez_compressed(handle, **payload)
            os.chmod(tmp, stat.S_IMODE(path.stat().st_mode) if path.exists() else 0o666 & ~_UMASK)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return path

    @classmethod
    def load(cls, path: str | Path, fields: tuple[str, ...] | None = None) -> Trial:
        """Read a trial written by :meth:`save`.

        Args:
            path: The ``.npz`` file.
            fields: Read only these arrays (and the required ones) of the file, where present;
                None reads every array. Each array is a compressed member, so reading fewer is faster.

        Raises:
            TrialFormatError: Missing, corrupt, not a trial, or from a newer format.
        """
        path = Path(path)
        if not path.is_file():
            raise TrialFormatError(f"trial file '{path}' does not exist")
        corrupt = (
            zipfile.BadZipFile,
            zlib.error,
            NotImplementedError,
            RuntimeError,
            KeyError,
            OSError,
            ValueError,
            EOFError,
        )
        try:
            loaded = np.load(path, allow_pickle=False)
            if not isinstance(loaded, np.lib.npyio.NpzFile):
                raise TrialFormatError(f"trial file '{path}' holds a bare array, not an .npz trial")
            with loaded as npz:
                wanted = (
                    npz.files if fields is None else [n for n in npz.files if n in {*fields, *REQUIRED, "metadata"}]
                )
                arrays = {name: npz[name] for name in wanted}
        except corrupt as exc:
            raise TrialFormatError(f"trial file '{path}' is corrupt or not an .npz ({exc}); re-run the trial") from exc
        if "metadata" not in arrays:
            raise TrialFormatError(f"trial file '{path}' has no 'metadata' entry; it was not written by ilckit")
        try:
            metadata = json.loads(str(arrays.pop("metadata")))
        except json.JSONDecodeError as exc:
            raise TrialFormatError(f"trial file '{path}': metadata is not valid JSON ({exc})") from exc
        if not isinstance(metadata, dict):
            raise TrialFormatError(
                f"trial file '{path}': metadata is {type(metadata).__name__}, expected a JSON object"
            )
        version = metadata.get("format_version")
        if not isinstance(version, int) or isinstance(version, bool):
            raise TrialFormatError(f"trial file '{path}': metadata lacks an integer format_version")
        if version > FORMAT_VERSION:
            raise TrialFormatError(
                f"trial file '{path}' has format {version} (written by ilckit {metadata.get('ilckit_version')}); "
                f"this ilckit reads up to format {FORMAT_VERSION}: upgrade ilckit"
            )
        missing = [name for name in REQUIRED if name not in arrays]
        if missing:
            raise TrialFormatError(f"trial file '{path}' lacks arrays {missing}")
        if arrays["t"].ndim != 1:
            raise TrialFormatError(f"trial file '{path}': 't' has shape {arrays['t'].shape}, expected (N,)")
        n = len(arrays["t"])
        bad = [name for name, a in arrays.items() if a.ndim == 0 or len(a) != n]
        if bad:
            raise TrialFormatError(f"trial file '{path}': arrays {bad} do not have {n} samples like 't'")
        return cls(arrays=arrays, metadata=metadata)
