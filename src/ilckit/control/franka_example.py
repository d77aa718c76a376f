"""franka_example_controllers' Cartesian impedance example, the controller a Franka user streams a reference into.

What the robot runs when a reference is played into the example's ``equilibrium_pose`` topic, as
each stack ships it (:mod:`ilckit.franka` cites every constant per stack and
version). Per control period k, with the measured q, dq:

    at k = 0 (activation): p_d, Q_d, p_0 <- the measured pose; q_ns <- the measured q
    e = (p - p_d, -R vec(Q^-1 Q_d))                               pose error to the equilibrium
    tau_task = J^T (-K e - D J dq)                                Cartesian PD
    tau_ns = (I - J^T J^T#) (k_ns (q_ns - q) - 2 sqrt(k_ns) dq)    nullspace PD toward q_ns
    tau_d = tau_task + tau_ns + C(q, dq) dq
    tau_d = tau_J_d + clip(tau_d - tau_J_d, -delta, delta)         the controller's rate limit (franka_ros)
    tau_d = g tau_d + (1 - g) tau_J_d                             the hardware layer's low-pass (franka_control)
    tau_d = tau_J_d + clip((tau_d - tau_J_d) / h, -r, r) h        libfranka's rate limit
    tau_J_d <- tau_d; the robot adds its gravity compensation G(q)
    K, D, k_ns <- a (target) + (1 - a) (value)                    the gain filter, after the command
    p_d <- a p_t + (1 - a) p_d,  Q_d <- slerp(Q_d, Q_t, a)        the equilibrium filter, after the command

with Q, Q_d unit quaternions (Q on Q_d's hemisphere), so the rotational error is sin(theta/2) times
the axis (half the angle for small errors); ``orientation_error="axis-angle"`` takes
log(R R_d^T) instead, the form of franka_ros up to 0.6. ``tau_J_d`` is the command the robot
received last (the robot state's field), zero before the first. J is the TCP Jacobian in the
base frame and J^T# its damped pseudo-inverse ``V diag(s / (s^2 + lambda^2)) U^T``. The target
p_t, Q_t of period k is the streamed pose that last reached the controller: the reference's
sample k when the stream reaches every period, else the last sample that the stream's rate
delivered (``stream_hz``). franka_ros2 jazzy's example writes its own demo target into the
target buffer after reading it (``updateMotionTarget``): a period that no new streamed pose
reached takes p_0 plus the demo arc at t = k h, keeping the last orientation read. The sum with
gravity is saturated at the joint limits.

Choices: the orientation filter is Eigen's slerp (the releases before 0.7.0 blend axis and angle
separately; the two agree to first order in a); the hardware limits take the control period h
as their sample time (libfranka's ``kDeltaT`` is 1 ms, the Franka's period). The arm is the
7-joint Panda (``panda7``); on the 6-joint ``panda`` the damped projector is small but not zero.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin

from ilckit import loop_fields as lf
from ilckit.control.base import Controller
from ilckit.errors import ConfigError
from ilckit.franka import FRANKA_PERIOD, FrankaProfile, demo_offsets, get_profile, lowpass_gain
from ilckit.geometry import matrix_to_quat, quat_to_matrix
from ilckit.model import LWA, NominalModel
from ilckit.references import CartesianReference
from ilckit.trial import CARTESIAN_SIGNALS
from ilckit.validate import positive_diagonal

ORIENTATION_ERRORS = ("quaternion", "axis-angle")


def quaternion_error(rotation: np.ndarray, q_d: np.ndarray) -> np.ndarray:
    """The example's rotational error ``-R vec(Q^-1 Q_d)`` of the TCP rotation R (Q on Q_d's hemisphere)."""
    q = matrix_to_quat(rotation)
    if float(np.dot(q_d, q)) < 0.0:
        q = -q
    inverse = np.array([-q[0], -q[1], -q[2], q[3]]) / float(np.dot(q, q))
    v1, w1, v2, w2 = inverse[:3], inverse[3], q_d[:3], q_d[3]
    vec = w1 * v2 + w2 * v1 + np.cross(v1, v2)  # the vector part of the Hamilton product Q^-1 Q_d
    return -rotation @ vec


def slerp(q0: np.ndarray, q1: np.ndarray, a: float) -> np.ndarray:
    """Eigen's ``Quaterniond::slerp(a, q1)`` from ``q0`` (x, y, z, w): the shorter arc, linear when nearly equal."""
    d = float(np.dot(q0, q1))
    if abs(d) >= 1.0 - np.finfo(float).eps:
        s0, s1 = 1.0 - a, a
    else:
        theta = np.arccos(abs(d))
        s0, s1 = np.sin((1.0 - a) * theta) / np.sin(theta), np.sin(a * theta) / np.sin(theta)
    return s0 * q0 + (s1 if d >= 0 else -s1) * q1


def damped_pinv(matrix: np.ndarray, damping: float) -> np.ndarray:
    """``V diag(s / (s^2 + damping^2)) U^T`` of ``matrix``: its pseudo-inverse for damping 0."""
    u, s, vt = np.linalg.svd(matrix, full_matrices=False)
    inverse = np.where(s > 0, s / (s * s + damping * damping), 0.0) if damping > 0 else np.where(s > 1e-12, 1 / s, 0.0)
    return (vt.T * inverse) @ u.T


def nullspace_projector(jac: np.ndarray, damping: float) -> np.ndarray:
    """``I - J^T (J^T)#``: joint torques that leave the TCP wrench zero (exactly so for damping 0)."""
    jt = jac.T
    return np.eye(jt.shape[0]) - jt @ damped_pinv(jt, damping)


def damped_projector(jac: np.ndarray, damping: float) -> np.ndarray:
    """:func:`nullspace_projector` in closed form, ``I - J^T (J J^T + damping^2 I)^-1 J`` (a full-rank J).

    The damped least-squares identity ``(J^T)# = (J J^T + lambda^2 I)^-1 J``: one 6 x 6 solve
    per sample instead of an SVD (the controller and the compiled loop use it).
    """
    gram = jac @ jac.T
    gram[np.diag_indices(6)] += damping * damping
    return np.eye(jac.shape[1]) - jac.T @ np.linalg.solve(gram, jac)


class FrankaExampleImpedance(Controller):
    """franka_example_controllers' Cartesian impedance example as a stack ships it (see the module docstring).

    Args:
        model: Nominal model (kinematics, Coriolis, the robot's gravity compensation).
        stiffness: Target K diagonal, (6,) [N/m] x3, [N m/rad] x3; default the profile's.
        damping: Target D diagonal, (6,); default 2 sqrt(K), as both stacks set it.
        profile: A :class:`~ilckit.franka.FrankaProfile` or its name (``franka_ros``,
            ``franka_ros2-jazzy``, ``franka_ros2-stream``; ``franka-example`` is ``franka_ros``).
        coriolis: Add C(q, dq) dq, as the example does.
        dt: Control period [s].
        **changes: Any other profile field (``nullspace_stiffness``, ``filter_params``,
            ``delta_tau_max``, ``command_cutoff_hz``, ``torque_rate_limit``, ``pinv_damping``,
            ``orientation_error``, ``gains_from_zero``, ``nullspace_stiffness_start``,
            ``demo_motion``, ``stream_hz``, ``collision_force``, ``collision_torque``).
    """

    kind = "franka-example"  # the class; an instance's kind is its profile's name

    def __init__(
        self,
        model: NominalModel,
        stiffness: object = None,
        damping: object = None,
        *,
        profile: FrankaProfile | str = "franka_ros",
        coriolis: bool = True,
        dt: float = 1e-3,
        **changes: object,
    ) -> None:
        super().__init__(model, dt)
        if abs(self.dt - FRANKA_PERIOD) > 1e-12:
            raise ConfigError(
                f"dt = {dt}: a Franka runs its controllers at 1 kHz (libfranka's kDeltaT); give dt = 0.001 s"
            )
        base = get_profile(profile) if isinstance(profile, str) else profile
        unknown = sorted(set(changes) - {f.name for f in dataclasses.fields(FrankaProfile)} - {"name", "description"})
        if unknown:
            raise ConfigError(f"FrankaExampleImpedance: unknown option {', '.join(unknown)}")
        self.profile = dataclasses.replace(base, **changes) if changes else base  # type: ignore[arg-type]
        p = self.profile
        self.kind = p.name
        if p.orientation_error not in ORIENTATION_ERRORS:
            raise ConfigError(f"orientation_error = {p.orientation_error!r}: choose {' or '.join(ORIENTATION_ERRORS)}")
        self.orientation_error = p.orientation_error
        self.stiffness = positive_diagonal(
            "stiffness K", p.stiffness if stiffness is None else stiffness, 6, "N/m, N m/rad"
        )
        self.damping = positive_diagonal(
            "damping D", 2.0 * np.sqrt(self.stiffness) if damping is None else damping, 6, "N s/m, N m s/rad"
        )
        for name, value, low, high in (
            ("nullspace_stiffness", p.nullspace_stiffness, 0.0, math.inf),
            ("nullspace_stiffness_start", p.nullspace_stiffness_start, 0.0, math.inf),
            ("filter_params", p.filter_params, 0.0, 1.0),
            ("pinv_damping", p.pinv_damping, 0.0, math.inf),
        ):
            value = float(value)  # type: ignore[arg-type]
            ok = math.isfinite(value) and (low < value <= high if name == "filter_params" else value >= low)
            if not ok:
                raise ConfigError(f"{name} = {value}: give a finite value in {'(0, 1]' if high == 1 else '[0, inf)'}")
        for name in ("delta_tau_max", "command_cutoff_hz", "torque_rate_limit", "stream_hz"):
            value = getattr(p, name)
            if value is not None and not (math.isfinite(float(value)) and float(value) > 0):
                raise ConfigError(f"{name} = {value}: give a finite value > 0, or None for none")
        #: Control periods per streamed pose (1: every period).
        self.stream_every = 1
        if p.stream_hz is not None:
            every = 1.0 / (float(p.stream_hz) * self.dt)
            self.stream_every = int(round(every))
            if abs(every - round(every)) > 1e-6 or round(every) < 1:
                raise ConfigError(
                    f"stream_hz = {p.stream_hz}: the stream's period must be a whole number of control periods "
                    f"({self.dt:g} s), e.g. {1 / self.dt:g} or {0.5 / self.dt:g} Hz"
                )
        self.collision = p.collision  # the stack's reflex thresholds (checked)
        self.nullspace_stiffness, self.filter_params = float(p.nullspace_stiffness), float(p.filter_params)
        self.pinv_damping, self.coriolis = float(p.pinv_damping), coriolis
        #: The limits and filter of the torque path (inf, or gain 1: none).
        self.delta_tau_max = math.inf if p.delta_tau_max is None else float(p.delta_tau_max)
        self.command_gain = 1.0 if p.command_cutoff_hz is None else lowpass_gain(float(p.command_cutoff_hz), self.dt)
        self.rate_step = math.inf if p.torque_rate_limit is None else float(p.torque_rate_limit) * self.dt

    def start(self, reference: object, samples: int) -> None:
        """Bind a :class:`CartesianReference` as the stream; the state is set at the first period, measured."""
        if not isinstance(reference, CartesianReference):
            raise ConfigError(f"the {self.kind} controller needs a Cartesian reference (t, x, y, z, qx, qy, qz, qw)")
        if len(reference.t) < samples:
            raise ConfigError(f"reference has {len(reference.t)} samples, the trial needs {samples}")
        quat = reference.poses[:samples, 3:].copy()
        # the callback keeps each new target on the hemisphere of the previous one
        flips = np.where(np.einsum("ij,ij->i", quat[1:], quat[:-1]) < 0.0, -1.0, 1.0)
        quat[1:] *= np.cumprod(flips)[:, None]
        k = np.arange(samples)
        every = self.stream_every
        delivered = k - k % every  # the streamed sample that last reached the controller at period k
        self._target_position = np.ascontiguousarray(reference.position[:samples][delivered])
        self._target_quat = np.ascontiguousarray(quat[delivered])
        demo = np.zeros(samples)
        offsets = np.zeros((samples, 3))
        if self.profile.demo_motion:  # a period no new pose reached: the buffer holds the demo target
            demo[k % every != 0] = 1.0
            offsets[:] = demo_offsets(k * self.dt)
        self._demo, self._demo_offset = demo, offsets
        # the controller's state (written in place: the compiled loop writes the same arrays)
        self._p_d, self._q_d, self._p_0 = np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(3)
        self._q_ns = np.zeros(self.n)
        self._active = np.zeros(1)  # 1 once activated at the first period
        self._tau_sent = np.zeros(self.n)  # tau_J_d: the last command the robot received (gravity excluded)
        zero = self.profile.gains_from_zero
        self._k_now = np.zeros(6) if zero else np.array(self.stiffness, dtype=float)
        self._d_now = np.zeros(6) if zero else np.array(self.damping, dtype=float)
        self._kns_now = np.array([float(self.profile.nullspace_stiffness_start)])
        self.terms = {
            "force": np.zeros((samples, 6)),
            "pose_error": np.zeros((samples, 6)),
            "equilibrium": np.zeros((samples, 7)),
            "tau_nullspace": np.zeros((samples, self.n)),
        }

    def torque(self, q: np.ndarray, qd: np.ndarray, k: int) -> np.ndarray:
        """The example's command at sample ``k`` through the stack's torque path, plus the robot's gravity."""
        m, d, fid = self.model.model, self.model.data, self.model.ee_id
        pin.computeJointJacobians(m, d, q)
        placement = pin.updateFramePlacement(m, d, fid)
        jac = pin.getFrameJacobian(m, d, fid, LWA)
        if not self._active[0]:  # activation: the measured pose is equilibrium and demo origin, q the nullspace target
            self._p_d[:] = placement.translation
            self._p_0[:] = placement.translation
            self._q_d[:] = matrix_to_quat(placement.rotation)
            self._q_ns[:] = q
            self._active[0] = 1.0
        self.terms["equilibrium"][k, :3], self.terms["equilibrium"][k, 3:] = self._p_d, self._q_d
        if self.orientation_error == "quaternion":
            rotational = quaternion_error(placement.rotation, self._q_d)
        else:
            rotational = pin.log3(placement.rotation @ quat_to_matrix(self._q_d).T)
        error = np.concatenate([placement.translation - self._p_d, rotational])
        self.terms["pose_error"][k] = -error  # xi_d - xi, as the other impedance controller records it
        force = -self._k_now * error - self._d_now * (jac @ qd)
        self.terms["force"][k] = force
        kns = float(self._kns_now[0])
        ns = damped_projector(jac, self.pinv_damping) @ (kns * (self._q_ns - q) - 2.0 * math.sqrt(kns) * qd)
        self.terms["tau_nullspace"][k] = ns
        gravity = pin.computeGeneralizedGravity(m, d, q).copy()
        tau_d = jac.T @ force + ns
        if self.coriolis:
            tau_d += pin.nonLinearEffects(m, d, q, qd) - gravity
        last = self._tau_sent
        if math.isfinite(self.delta_tau_max):  # saturateTorqueRate against tau_J_d
            tau_d = last + np.clip(tau_d - last, -self.delta_tau_max, self.delta_tau_max)
        if self.command_gain != 1.0:  # libfranka's lowpassFilter against tau_J_d
            tau_d = self.command_gain * tau_d + (1.0 - self.command_gain) * last
        if math.isfinite(self.rate_step):  # libfranka's limitRate against tau_J_d
            rate = self.rate_step / self.dt
            tau_d = last + np.clip((tau_d - last) / self.dt, -rate, rate) * self.dt
        self._tau_sent[:] = tau_d
        # the filters, after the command (as the example updates them)
        a = self.filter_params
        self._k_now[:] = a * self.stiffness + (1.0 - a) * self._k_now
        self._d_now[:] = a * self.damping + (1.0 - a) * self._d_now
        self._kns_now[0] = a * self.nullspace_stiffness + (1.0 - a) * kns
        target = self._p_0 + self._demo_offset[k] if self._demo[k] else self._target_position[k]
        self._p_d[:] = a * target + (1.0 - a) * self._p_d
        self._q_d[:] = slerp(self._q_d, self._target_quat[k], a)
        return np.clip(tau_d + gravity, -self.tau_max, self.tau_max)

    #: The compiled loop's name of this controller (``_native/loop.cpp``) and what it reads of it.
    LOOP = "franka_example"
    LOOP_RECORDS = tuple(CARTESIAN_SIGNALS)  # the loop records the trial's kinematics as it computes them
    LOOP_FIELDS = (
        lf.read("stiffness", 6, help="target K"),
        lf.read("damping", 6, help="target D"),
        lf.read("position", "N", 3, help="the streamed target that reached period k [m]"),
        lf.read("target_quat", "N", 4, help="its quaternion (x, y, z, w), sign continuous"),
        lf.read("demo", "N", help="1 where the demo target replaces the stream's position"),
        lf.read("demo_offset", "N", 3, help="the demo target's offset from the activation position [m]"),
        *(lf.number(name) for name in ("nullspace_stiffness", "filter_params")),
        lf.number("delta_tau_max", help="the controller's rate limit per period [N m]; inf: none"),
        lf.number("command_gain", help="the hardware low-pass gain; 1: none"),
        lf.number("rate_step", help="the hardware rate limit per period [N m]; inf: none"),
        lf.number("dt", help="the control period [s]"),
        lf.number("pinv_damping"),
        lf.flag("coriolis"),
        lf.flag("quaternion_error", help="-R vec(Q^-1 Q_d); false: log(R R_d^T)"),
        lf.read("tau_max", "n", help="[N m]"),
        lf.written("p_d", 3, help="state: the filtered equilibrium [m]"),
        lf.written("q_d", 4, help="state"),
        lf.written("p_0", 3, help="state: the position at activation [m]"),
        lf.written("q_ns", "n", help="state: the nullspace equilibrium [rad]"),
        lf.written("active", 1, help="state: 1 once activated"),
        lf.written("tau_sent", "n", help="state: tau_J_d, the last command received, gravity excluded [N m]"),
        lf.written("k_now", 6, help="state: the filtered K"),
        lf.written("d_now", 6, help="state: the filtered D"),
        lf.written("kns_now", 1, help="state: the filtered nullspace stiffness"),
        lf.written("force", "N", 6, help="term"),
        lf.written("pose_error", "N", 6, help="term"),
        lf.written("equilibrium", "N", 7, help="term"),
        lf.written("tau_nullspace", "N", "n", help="term"),
    )

    def loop_state(self) -> dict[str, object]:
        """What the compiled loop needs of the controller: gains, the started stream, its state and terms.

        The arrays it writes are this object's own: see :mod:`ilckit.native`.
        """
        f64 = np.ascontiguousarray
        return {
            "stiffness": f64(self.stiffness, dtype=float),
            "damping": f64(self.damping, dtype=float),
            "position": self._target_position,
            "target_quat": self._target_quat,
            "demo": self._demo,
            "demo_offset": self._demo_offset,
            "nullspace_stiffness": self.nullspace_stiffness,
            "filter_params": self.filter_params,
            "delta_tau_max": self.delta_tau_max,
            "command_gain": self.command_gain,
            "rate_step": self.rate_step,
            "dt": self.dt,
            "pinv_damping": self.pinv_damping,
            "coriolis": bool(self.coriolis),
            "quaternion_error": self.orientation_error == "quaternion",
            "tau_max": f64(self.tau_max, dtype=float),
            "p_d": self._p_d,
            "q_d": self._q_d,
            "p_0": self._p_0,
            "q_ns": self._q_ns,
            "active": self._active,
            "tau_sent": self._tau_sent,
            "k_now": self._k_now,
            "d_now": self._d_now,
            "kns_now": self._kns_now,
            **{name: self.terms[name] for name in ("force", "pose_error", "equilibrium", "tau_nullspace")},
        }

    def metadata(self) -> dict[str, object]:
        """The profile, gains and options, JSON-ready."""
        p = self.profile
        return {
            **super().metadata(),
            "profile": p.name,
            "stiffness": self.stiffness.tolist(),
            "damping": self.damping.tolist(),
            "nullspace_stiffness": self.nullspace_stiffness,
            "nullspace_stiffness_start": float(p.nullspace_stiffness_start),
            "gains_from_zero": bool(p.gains_from_zero),
            "filter_params": self.filter_params,
            "delta_tau_max": p.delta_tau_max,
            "command_cutoff_hz": p.command_cutoff_hz,
            "torque_rate_limit": p.torque_rate_limit,
            "pinv_damping": self.pinv_damping,
            "coriolis": self.coriolis,
            "orientation_error": self.orientation_error,
            "demo_motion": bool(p.demo_motion),
            "stream_hz": p.stream_hz,
            "collision": self.collision.as_dict(),
        }
