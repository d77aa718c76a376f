"""franka_example_controllers' Cartesian impedance example, the controller a Franka user streams a reference into.

What the robot runs when ilckit's reference is played into that controller's
``equilibrium_pose`` topic (franka_ros's ``cartesian_impedance_example_controller``; franka_ros2's
example has the same structure). Per control period, with the measured q, dq:

    e = (p - p_d, -R vec(Q^-1 Q_d))                              pose error to the equilibrium
    tau_task = J^T (-K e - D J dq)                               Cartesian PD
    tau_ns = (I - J^T J^T#) (k_ns (q_ns - q) - 2 sqrt(k_ns) dq)   nullspace PD toward the start q_ns
    tau_d = tau_task + tau_ns + C(q, dq) dq
    tau_d = tau_d[k-1] + clip(tau_d - tau_d[k-1], -delta, delta) torque-rate limit
    p_d <- a p_t + (1 - a) p_d,  Q_d <- slerp(Q_d, Q_t, a)       equilibrium filter, after the command

with Q, Q_d the measured and the equilibrium orientations as unit quaternions (Q on Q_d's
hemisphere), so the rotational error is sin(theta/2) times the axis (half the angle for small
errors). The robot adds its own gravity compensation G(q) to the command (libfranka's torque
interface excludes gravity); the sum is saturated at the joint limits. J is the TCP Jacobian
in the base frame, J^T# its damped pseudo-inverse ``V diag(s / (s^2 + lambda^2)) U^T`` (the
example's ``pseudoInverse`` with damping 0.2), p_t, Q_t the streamed target (the reference's
sample k) and the equilibrium starts at the reference's first pose.

Published defaults: K 200 N/m and 10 N m/rad, D = 2 sqrt(K) (damping ratio 1 for a unit
mass), nullspace stiffness 20, ``filter_params`` a = 0.005 per 1 ms sample (a first-order lag
of time constant h / a = 0.2 s), ``delta_tau_max`` 1 N m per sample. Choices where the
publications differ: the orientation filter is a slerp (franka_ros's later versions blend
axis and angle separately; the two agree to first order in a); the gains are taken at their
targets (the example also low-passes online gain changes, which a fixed-gain trial never
makes); the rate limit's previous command starts at zero. Later franka_ros versions take the full
angle instead, e = (p - p_d, log(R R_d^T)) (``orientation_error="axis-angle"``), which doubles the
rotational stiffness for small errors; the default is the quaternion form of franka_ros2's example
and of the franka_ros versions that filter with slerp. The arm is the 7-joint Panda
(``panda7``); on the 6-joint ``panda`` the damped projector is small but not zero.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ilckit.control.base import Controller
from ilckit.errors import ConfigError
from ilckit.geometry import matrix_to_quat, quat_to_matrix
from ilckit.model import LWA, NominalModel
from ilckit.references import CartesianReference
from ilckit.validate import positive_diagonal

#: The example's published defaults (franka_example_controllers, compliance_param.cfg and the header).
PUBLISHED = {
    "stiffness": (200.0, 200.0, 200.0, 10.0, 10.0, 10.0),  # K [N/m] x3, [N m/rad] x3
    "nullspace_stiffness": 20.0,  # k_ns [N m/rad]
    "filter_params": 0.005,  # a per control period
    "delta_tau_max": 1.0,  # [N m] per control period
    "pinv_damping": 0.2,  # lambda of the damped pseudo-inverse
}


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
    """franka_example_controllers' Cartesian impedance example (see the module docstring).

    Args:
        model: Nominal model (kinematics, Coriolis, the robot's gravity compensation).
        stiffness: Diagonal of K, (6,) [N/m] x3, [N m/rad] x3 (default: the example's 200 / 10).
        damping: Diagonal of D, (6,); default 2 sqrt(K), the example's damping ratio 1.
        nullspace_stiffness: k_ns [N m/rad]; its damping is 2 sqrt(k_ns).
        filter_params: a of the equilibrium filter per control period, in (0, 1]; 1: no filter.
        delta_tau_max: Largest change of the command per control period [N m].
        pinv_damping: lambda of the damped pseudo-inverse in the nullspace projector (0: exact).
        coriolis: Add C(q, dq) dq, as the example does.
        orientation_error: ``quaternion`` (-R vec(Q^-1 Q_d), the default) or ``axis-angle`` (log(R R_d^T)).
        dt: Control period [s].
    """

    kind = "franka-example"

    def __init__(
        self,
        model: NominalModel,
        stiffness: object = PUBLISHED["stiffness"],
        damping: object = None,
        *,
        nullspace_stiffness: float = PUBLISHED["nullspace_stiffness"],  # type: ignore[assignment]
        filter_params: float = PUBLISHED["filter_params"],  # type: ignore[assignment]
        delta_tau_max: float = PUBLISHED["delta_tau_max"],  # type: ignore[assignment]
        pinv_damping: float = PUBLISHED["pinv_damping"],  # type: ignore[assignment]
        coriolis: bool = True,
        orientation_error: str = "quaternion",
        dt: float = 1e-3,
    ) -> None:
        super().__init__(model, dt)
        if orientation_error not in ORIENTATION_ERRORS:
            raise ConfigError(f"orientation_error = {orientation_error!r}: choose {' or '.join(ORIENTATION_ERRORS)}")
        self.orientation_error = orientation_error
        self.stiffness = positive_diagonal("stiffness K", stiffness, 6, "N/m, N m/rad")
        self.damping = positive_diagonal(
            "damping D", 2.0 * np.sqrt(self.stiffness) if damping is None else damping, 6, "N s/m, N m s/rad"
        )
        for name, value, low, high in (
            ("nullspace_stiffness", nullspace_stiffness, 0.0, np.inf),
            ("filter_params", filter_params, 0.0, 1.0),
            ("delta_tau_max", delta_tau_max, 0.0, np.inf),
            ("pinv_damping", pinv_damping, 0.0, np.inf),
        ):
            ok = np.isfinite(value) and (
                low < value <= high if name in ("filter_params", "delta_tau_max") else value >= low
            )
            if not ok:
                raise ConfigError(f"{name} = {value}: give a finite value in {'(0, 1]' if high == 1 else '[0, inf)'}")
        self.nullspace_stiffness, self.filter_params = float(nullspace_stiffness), float(filter_params)
        self.delta_tau_max, self.pinv_damping, self.coriolis = float(delta_tau_max), float(pinv_damping), coriolis

    def start(self, reference: object, samples: int) -> None:
        """Bind a :class:`CartesianReference`; the equilibrium starts at its first pose, q_ns at the first q."""
        if not isinstance(reference, CartesianReference):
            raise ConfigError("the franka-example controller needs a Cartesian reference (t, x, y, z, qx, qy, qz, qw)")
        if len(reference.t) < samples:
            raise ConfigError(f"reference has {len(reference.t)} samples, the trial needs {samples}")
        self._position = reference.position
        self._target_quat = reference.poses[:, 3:].copy()  # the reference's quaternions (computed once per reference)
        # the callback keeps each new target on the hemisphere of the previous one
        flips = np.sign(np.einsum("ij,ij->i", self._target_quat[1:], self._target_quat[:-1]) + 0.5)
        self._target_quat[1:] *= np.cumprod(flips)[:, None]
        # the controller's state (written in place: the compiled loop writes the same arrays)
        self._p_d = reference.position[0].copy()
        self._q_d = self._target_quat[0].copy()
        self._q_ns = np.zeros(self.n)
        self._q_ns_set = np.zeros(1)  # 1 once q_ns is the configuration at start
        self._tau_prev = np.zeros(self.n)
        self.terms = {
            "force": np.zeros((samples, 6)),
            "pose_error": np.zeros((samples, 6)),
            "equilibrium": np.zeros((samples, 7)),
            "tau_nullspace": np.zeros((samples, self.n)),
        }

    def torque(self, q: np.ndarray, qd: np.ndarray, k: int) -> np.ndarray:
        """The example's command at sample ``k`` plus the robot's gravity compensation."""
        m, d, fid = self.model.model, self.model.data, self.model.ee_id
        if not self._q_ns_set[0]:
            self._q_ns[:] = q  # the nullspace equilibrium: the configuration at start
            self._q_ns_set[0] = 1.0
        pin.computeJointJacobians(m, d, q)
        placement = pin.updateFramePlacement(m, d, fid)
        jac = pin.getFrameJacobian(m, d, fid, LWA)
        self.terms["equilibrium"][k, :3], self.terms["equilibrium"][k, 3:] = self._p_d, self._q_d
        if self.orientation_error == "quaternion":
            rotational = quaternion_error(placement.rotation, self._q_d)
        else:
            rotational = pin.log3(placement.rotation @ quat_to_matrix(self._q_d).T)
        error = np.concatenate([placement.translation - self._p_d, rotational])
        self.terms["pose_error"][k] = -error  # xi_d - xi, as the other impedance controller records it
        force = -self.stiffness * error - self.damping * (jac @ qd)
        self.terms["force"][k] = force
        ns = damped_projector(jac, self.pinv_damping) @ (
            self.nullspace_stiffness * (self._q_ns - q) - 2.0 * np.sqrt(self.nullspace_stiffness) * qd
        )
        self.terms["tau_nullspace"][k] = ns
        gravity = pin.computeGeneralizedGravity(m, d, q).copy()
        tau_d = jac.T @ force + ns
        if self.coriolis:
            tau_d += pin.nonLinearEffects(m, d, q, qd) - gravity
        tau_d = self._tau_prev + np.clip(tau_d - self._tau_prev, -self.delta_tau_max, self.delta_tau_max)
        self._tau_prev[:] = tau_d
        # the equilibrium filter, after the command (as the example updates it)
        a = self.filter_params
        self._p_d[:] = a * self._position[k] + (1.0 - a) * self._p_d
        self._q_d[:] = slerp(self._q_d, self._target_quat[k], a)
        return np.clip(tau_d + gravity, -self.tau_max, self.tau_max)

    def loop_state(self) -> dict[str, object]:
        """What the compiled loop needs of the controller: gains, the started reference, its state and terms.

        The arrays it writes are this object's own: see :mod:`ilckit.native`.
        """
        f64 = np.ascontiguousarray
        return {
            "stiffness": f64(self.stiffness, dtype=float),
            "damping": f64(self.damping, dtype=float),
            "position": f64(self._position, dtype=float),
            "target_quat": f64(self._target_quat, dtype=float),
            "nullspace_stiffness": self.nullspace_stiffness,
            "filter_params": self.filter_params,
            "delta_tau_max": self.delta_tau_max,
            "pinv_damping": self.pinv_damping,
            "coriolis": bool(self.coriolis),
            "quaternion_error": self.orientation_error == "quaternion",
            "tau_max": f64(self.tau_max, dtype=float),
            "p_d": self._p_d,
            "q_d": self._q_d,
            "q_ns": self._q_ns,
            "q_ns_set": self._q_ns_set,
            "tau_prev": self._tau_prev,
            **{name: self.terms[name] for name in ("force", "pose_error", "equilibrium", "tau_nullspace")},
        }

    def metadata(self) -> dict[str, object]:
        """Gains and options, JSON-ready."""
        return {
            **super().metadata(),
            "stiffness": self.stiffness.tolist(),
            "damping": self.damping.tolist(),
            "nullspace_stiffness": self.nullspace_stiffness,
            "filter_params": self.filter_params,
            "delta_tau_max": self.delta_tau_max,
            "pinv_damping": self.pinv_damping,
            "coriolis": self.coriolis,
            "orientation_error": self.orientation_error,
        }
