"""The "real robot": a torque-driven MuJoCo model with mismatch, noise and sensors."""

from __future__ import annotations

import math

import mujoco
import numpy as np
from scipy import signal
from scipy.special import expit

from ilckit import loop_fields as lf
from ilckit.errors import ConfigError, RobotError
from ilckit.robots.base import Robot
from ilckit.sim.mismatch import Mismatch
from ilckit.sim.mjcf import build_mjcf
from ilckit.sim.scene import Scene
from ilckit.sim.sensors import Sensors, SensorState

#: MuJoCo's warnings of an unstable simulation, each with what it found non-finite.
UNSTABLE = (
    (mujoco.mjtWarning.mjWARN_BADQPOS, "joint position"),
    (mujoco.mjtWarning.mjWARN_BADQVEL, "joint velocity"),
    (mujoco.mjtWarning.mjWARN_BADQACC, "joint acceleration"),
    (mujoco.mjtWarning.mjWARN_BADCTRL, "torque command"),
)


def coloured(white: np.ndarray, cutoff_hz: float | np.ndarray, dt: float) -> np.ndarray:
    """Unit-variance white noise (N, n) low-passed at ``cutoff_hz`` (one or one per column), still of unit variance.

    y_k = a y_{k-1} + sqrt(1 - a^2) w_k with a = exp(-2 pi f_c h) and y_0 = w_0: the AR(1)
    process in its stationary state from the first sample (autocorrelation a^|k|).
    """
    cutoffs = np.broadcast_to(np.asarray(cutoff_hz, dtype=float), (white.shape[1],))
    out = np.empty_like(white)
    for j, cutoff in enumerate(cutoffs):
        a = math.exp(-2.0 * math.pi * cutoff * dt)
        gain = math.sqrt(1.0 - a * a)
        out[:, j], _ = signal.lfilter([gain], [1.0, -a], white[:, j], zi=[(1.0 - gain) * white[0, j]])  # y_0 = w_0
    return out


class Plant:
    """A simulated robot sampled every control period ``dt``.

    The physics runs ``substeps`` MuJoCo steps of ``dt / substeps`` per control
    period with the commanded torque held (zero-order hold). Disturbances enter as
    generalized forces: the mismatch's torque offset and noise, its sigmoid friction
    (evaluated at every physics step) and an optional external wrench at the TCP.

    Args:
        robot: The robot description.
        mismatch: Plant-versus-model differences.
        scene: Objects around the robot.
        sensors: Encoder and velocity sensing.
        dt: Control period h [s].
        substeps: Physics steps per control period.
        geometry: Include the robot's own collision shapes.
    """

    def __init__(
        self,
        robot: Robot,
        *,
        mismatch: Mismatch | None = None,
        scene: Scene | None = None,
        sensors: Sensors | None = None,
        dt: float = 1e-3,
        substeps: int = 1,
        geometry: bool = True,
    ) -> None:
        if not (isinstance(dt, int | float) and np.isfinite(dt) and dt > 0):
            raise ConfigError(f"dt = {dt}: the sample period must be > 0 [s], e.g. 0.001")
        if not (isinstance(substeps, int) and substeps >= 1):
            raise ConfigError(f"substeps = {substeps}: must be an integer >= 1")
        self.robot = robot
        self.mismatch = mismatch or Mismatch()
        self.scene = scene or Scene()
        self.dt = float(dt)
        self.substeps = substeps
        self.xml = build_mjcf(robot, self.mismatch, self.scene, self.dt / substeps, geometry=geometry)
        try:
            self.model = mujoco.MjModel.from_xml_string(self.xml)
        except ValueError as exc:  # a mesh MuJoCo cannot read, an inertia it refuses: one line, not a traceback
            reason = " ".join(str(exc).split())
            raise RobotError(
                f"robot '{robot.name}': MuJoCo cannot build its plant ({reason}); fix that element of the URDF (a "
                "body's inertia is its links' merged: check the links fixed to it too)"
            ) from None
        self.data = mujoco.MjData(self.model)
        n = robot.dof
        self.n = n
        self.ee_site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, robot.ee_frame)
        self.ee_body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, robot.ee_frame)
        self.sensor_spec = sensors or Sensors()
        self.sensors = SensorState(self.sensor_spec, robot.encoder_resolution, n, self.dt)
        self._sigmoid = self.mismatch.sigmoid_arrays(n)
        if self._sigmoid is not None:
            phi1, phi2, phi3 = self._sigmoid
            self._sigmoid_offset = phi1 / (1.0 + np.exp(-phi2 * phi3))
        self._offset = np.broadcast_to(np.asarray(self.mismatch.torque_offset, float), (n,)).copy()
        self._noise_std = np.broadcast_to(np.asarray(self.mismatch.torque_noise, float), (n,)).copy()
        self._rng = np.random.default_rng(self.mismatch.seed)
        self._noise = np.zeros((0, n))
        self._external = np.zeros(n)  # J^T F of the applied external wrench this period
        self._base = np.zeros(n)
        self._jacp = np.zeros((3, self.model.nv))
        self._jacr = np.zeros((3, self.model.nv))
        self._frictionloss = bool(np.any(self.model.dof_frictionloss[:n] > 0))
        self._disturbance = self._offset.copy()
        self._friction = np.zeros(n)
        if self._sigmoid is not None:
            self._phi2phi3 = self._sigmoid[1] * self._sigmoid[2]
        # Views into MjData, fetched once (attribute access costs more than the arithmetic).
        # The robot's joints come first; scene bodies with joints (fixtures) add DOFs after them.
        self._ctrl, self._applied = self.data.ctrl, self.data.qfrc_applied[:n]
        self._qpos, self._qvel = self.data.qpos[:n], self.data.qvel[:n]

    @property
    def rng_state(self) -> dict[str, object]:
        """The state of the plant's random stream (its noise): what a resumed run restores (JSON-ready)."""
        return _plain(self._rng.bit_generator.state)

    @rng_state.setter
    def rng_state(self, state: dict[str, object]) -> None:
        self._rng.bit_generator.state = state

    #: What the compiled loop reads of the plant (:mod:`ilckit.loop_fields`); ``loop_state()`` gives the values.
    LOOP_FIELDS = (
        lf.integer("substeps", help="mj_step calls per control period"),
        lf.written("disturbance", "n", help="offset + external [N m]"),
        lf.written("external", "n", help="J^T F of the external wrench [N m]"),
        lf.read("offset", "n", help="the mismatch's torque offset [N m]"),
        lf.integer("ee_site", help="the TCP site of mj_jacSite"),
        lf.written("jacp", 3, "nv", help="scratch"),
        lf.written("jacr", 3, "nv", help="scratch"),
        lf.read("noise", "*", "n", optional=True, help="the trial's torque noise per period [N m]; None: none"),
        lf.written("base", "n", help="scratch"),
        lf.written("friction", "n", help="scratch: the sigmoid friction [N m]"),
        *(
            lf.read(name, "n", optional=True, help="the sigmoid friction; None: none")
            for name in ("phi1", "phi2", "phi2phi3", "sigmoid_offset")
        ),
    )

    def loop_state(self) -> dict[str, object]:
        """What the compiled loop needs of the plant: substeps, torque inputs and friction, by name.

        The arrays it writes are this object's own: see :mod:`ilckit.native`.
        """
        state: dict[str, object] = {
            "substeps": self.substeps,
            "disturbance": self._disturbance,
            "external": self._external,
            "offset": self._offset,
            "ee_site": int(self.ee_site),
            "jacp": self._jacp,
            "jacr": self._jacr,
            "noise": np.ascontiguousarray(self._noise, dtype=float) if len(self._noise) else None,
            "base": self._base,
            "friction": self._friction,
            **dict.fromkeys(("phi1", "phi2", "phi2phi3", "sigmoid_offset")),
        }
        if self._sigmoid is not None:
            state.update(
                phi1=np.ascontiguousarray(self._sigmoid[0], dtype=float),
                phi2=np.ascontiguousarray(self._sigmoid[1], dtype=float),
                phi2phi3=np.ascontiguousarray(self._phi2phi3, dtype=float),
                sigmoid_offset=np.ascontiguousarray(self._sigmoid_offset, dtype=float),
            )
        return state

    def reset(self, q0: np.ndarray, qd0: np.ndarray | None = None, *, periods: int = 0) -> None:
        """Put the robot at ``q0`` [rad] (velocity ``qd0``) and draw noise for ``periods`` periods.

        Noise continues the plant's random stream, so successive trials see different
        (non-repetitive) noise while a whole session stays reproducible from the seed.
        """
        q0 = np.asarray(q0, dtype=float)
        if q0.shape != (self.n,) or not np.all(np.isfinite(q0)):
            raise ConfigError(f"q0 = {q0.tolist()}: expected {self.n} finite joint positions [rad]")
        qd0 = np.zeros(self.n) if qd0 is None else np.asarray(qd0, dtype=float)
        mujoco.mj_resetData(self.model, self.data)
        self._qpos[:] = q0
        self._qvel[:] = qd0
        mujoco.mj_forward(self.model, self.data)
        self.sensors.reset(q0, qd0)
        if np.any(self._noise_std > 0) and periods > 0:
            self._noise = self._rng.standard_normal((periods, self.n))
            if self.mismatch.noise_bandwidth is not None:
                self._noise = coloured(self._noise, self.mismatch.noise_bandwidth, self.dt)
            self._noise *= self._noise_std
        else:
            self._noise = np.zeros((0, self.n))
        self._external[:] = 0.0
        self._disturbance[:] = self._offset

    def set_external_wrench(self, wrench: np.ndarray | None) -> None:
        """Apply a wrench (force [N], moment [N m]) at the TCP, in the base frame, until changed."""
        if wrench is None:
            self._external[:] = 0.0
            self._disturbance[:] = self._offset
            return
        mujoco.mj_jacSite(self.model, self.data, self._jacp, self._jacr, self.ee_site)
        self._external[:] = self._jacp[:, : self.n].T @ wrench[:3] + self._jacr[:, : self.n].T @ wrench[3:]
        np.add(self._offset, self._external, out=self._disturbance)

    def step(self, tau: np.ndarray, k: int = 0) -> None:
        """Hold torque ``tau`` [N m] for one control period (sample index ``k`` for noise)."""
        model, data = self.model, self.data
        self._ctrl[:] = tau
        base = self._base
        if k < len(self._noise):
            np.add(self._disturbance, self._noise[k], out=base)
        else:
            base[:] = self._disturbance
        if self._sigmoid is None:
            self._applied[:] = base
            for _ in range(self.substeps):
                mujoco.mj_step(model, data)
        else:
            phi1, phi2, phi2phi3 = self._sigmoid[0], self._sigmoid[1], self._phi2phi3
            friction, qvel, applied = self._friction, self._qvel, self._applied
            for _ in range(self.substeps):
                # tau_f = phi1 expit(phi2 qd + phi2 phi3) - phi1 expit(phi2 phi3)
                np.multiply(phi2, qvel, out=friction)
                friction += phi2phi3
                expit(friction, out=friction)
                friction *= phi1
                np.subtract(base, friction, out=applied)
                applied += self._sigmoid_offset
                mujoco.mj_step(model, data)
        self.sensors.sample(self._qpos, self._qvel)

    def instability(self) -> str | None:
        """What MuJoCo found unstable since the last :meth:`reset` (it resets such a state), or None."""
        for kind, what in UNSTABLE:
            warning = self.data.warning[kind]
            if warning.number:
                count, index = warning.number, warning.lastinfo
                return f"MuJoCo found a non-finite or huge {what} {count} time(s) (index {index}) and reset it"
        return None

    @property
    def q_true(self) -> np.ndarray:
        """True joint positions [rad] (a view; copy to keep)."""
        return self._qpos

    @property
    def tau_ext(self) -> np.ndarray:
        """Joint torques from contacts and the applied external wrench [N m], (n,), new array.

        MuJoCo's joint friction loss is a constraint too; its rows (a unit Jacobian on their
        DOF) are removed, so free motion reads zero external torque.
        """
        out = self.data.qfrc_constraint[: self.n] + self._external
        if self._frictionloss:
            d = self.data
            rows = np.flatnonzero(d.efc_type[: d.nefc] == mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF)
            ids = d.efc_id[rows]
            keep = ids < self.n
            np.subtract.at(out, ids[keep], d.efc_force[rows[keep]])
        return out


def _plain(value: object) -> object:
    """A random stream's state with numpy integers as Python ints (JSON-ready)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return int(value) if isinstance(value, np.integer) else value
