"""Cartesian impedance control, IRLC eq. (8) with the feedforward of eq. (10).

    F = K (xi_d - xi) - D xi_dot + G_xi(q) + F_ff,    tau = J^T F

with J^T G_xi = G(q). The pose error xi_d - xi is (p_d - p, log(R_d R^T)) in the
base frame and xi_dot = J qd is the TCP twist (v, omega) in the base frame; see
:mod:`ilckit.geometry`. As in eq. (8), damping acts on the absolute twist, not on
the error rate. Torques are saturated at the robot's limits.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ilckit import loop_fields as lf
from ilckit.control.base import Controller
from ilckit.errors import ConfigError
from ilckit.gains import PAPER_DAMPING, PAPER_STIFFNESS
from ilckit.model import LWA, NominalModel
from ilckit.references import CartesianReference
from ilckit.trial import CARTESIAN_SIGNALS
from ilckit.validate import positive_diagonal


class CartesianImpedance(Controller):
    """Cartesian impedance controller with diagonal stiffness and damping.

    Args:
        model: Nominal model (gravity and kinematics).
        stiffness: Diagonal of K, (6,): [N/m] x3, [N m/rad] x3.
        damping: Diagonal of D, (6,): [N s/m] x3, [N m s/rad] x3.
        coriolis: Also cancel C(q, qd) qd (not part of eq. 8; off by default).
        dt: Control period [s].
    """

    kind = "impedance"

    def __init__(
        self,
        model: NominalModel,
        stiffness: object = PAPER_STIFFNESS,
        damping: object = PAPER_DAMPING,
        *,
        coriolis: bool = False,
        dt: float = 1e-3,
    ) -> None:
        super().__init__(model, dt)
        self.stiffness = positive_diagonal("stiffness K", stiffness, 6, "N/m, N m/rad")
        self.damping = positive_diagonal("damping D", damping, 6, "N s/m, N m s/rad")
        self.coriolis = coriolis
        self._error = np.zeros(6)
        self._reference: CartesianReference | None = None

    def start(self, reference: object, samples: int) -> None:
        """Bind a :class:`CartesianReference` of at least ``samples`` samples."""
        if not isinstance(reference, CartesianReference):
            raise ConfigError("the impedance controller needs a Cartesian reference (t, x, y, z, qx, qy, qz, qw)")
        if len(reference.t) < samples:
            raise ConfigError(f"reference has {len(reference.t)} samples, the trial needs {samples}")
        self._reference = reference
        self._position = reference.position
        self._rotation = reference.rotation
        self._ff = reference.feedforward
        self._has_ff = bool(np.any(reference.feedforward))
        self.terms = {"force": np.zeros((samples, 6)), "pose_error": np.zeros((samples, 6))}
        self._forces, self._errors = self.terms["force"], self.terms["pose_error"]
        self._relative = np.zeros((3, 3))
        self._twist = np.zeros(6)
        self._tau = np.zeros(self.n)
        self._tau_min = -self.tau_max

    def torque(self, q: np.ndarray, qd: np.ndarray, k: int) -> np.ndarray:
        """Eq. (8) + (10) at sample ``k``; records the force F and the pose error."""
        m, d, fid = self.model.model, self.model.data, self.model.ee_id
        pin.computeJointJacobians(m, d, q)
        placement = pin.updateFramePlacement(m, d, fid)
        jac = pin.getFrameJacobian(m, d, fid, LWA)
        error = self._errors[k]
        np.subtract(self._position[k], placement.translation, out=error[:3])
        np.dot(self._rotation[k], placement.rotation.T, out=self._relative)
        error[3:] = pin.log3(self._relative)
        force = self._forces[k]
        np.multiply(self.stiffness, error, out=force)
        np.dot(jac, qd, out=self._twist)
        self._twist *= self.damping
        force -= self._twist
        if self._has_ff:
            force += self._ff[k]
        tau = np.dot(jac.T, force, out=self._tau)
        if self.coriolis:
            tau += pin.nonLinearEffects(m, d, q, qd)
        else:
            tau += pin.computeGeneralizedGravity(m, d, q)
        np.minimum(tau, self.tau_max, out=tau)
        return np.maximum(tau, self._tau_min, out=tau)

    #: The compiled loop's name of this controller (``_native/loop.cpp``) and what it reads of it.
    LOOP = "impedance"
    LOOP_RECORDS = tuple(CARTESIAN_SIGNALS)  # the loop records the trial's kinematics as it computes them
    LOOP_FIELDS = (
        lf.read("stiffness", 6, help="K [N/m, N m/rad]"),
        lf.read("damping", 6, help="D [N s/m, N m s/rad]"),
        lf.read("position", "N", 3, help="the started reference [m]"),
        lf.read("rotation", "N", 3, 3),
        lf.read("feedforward", "N", 6, help="wrench feedforward [N, N m]"),
        lf.flag("has_ff"),
        lf.flag("coriolis"),
        lf.read("tau_max", "n", help="[N m]"),
        lf.written("force", "N", 6, help="term"),
        lf.written("pose_error", "N", 6, help="term"),
    )

    def loop_state(self) -> dict[str, object]:
        """What the compiled loop needs of the controller: gains, the started reference, its terms.

        The arrays it writes are this object's own: see :mod:`ilckit.native`.
        """
        f64 = np.ascontiguousarray
        return {
            "stiffness": f64(self.stiffness, dtype=float),
            "damping": f64(self.damping, dtype=float),
            "position": f64(self._position, dtype=float),
            "rotation": f64(self._rotation, dtype=float),
            "feedforward": f64(self._ff, dtype=float),
            "has_ff": bool(self._has_ff),
            "coriolis": bool(self.coriolis),
            "tau_max": f64(self.tau_max, dtype=float),
            "force": self.terms["force"],
            "pose_error": self.terms["pose_error"],
        }

    def metadata(self) -> dict[str, object]:
        """Gains and options, JSON-ready."""
        return {
            **super().metadata(),
            "stiffness": self.stiffness.tolist(),
            "damping": self.damping.tolist(),
            "coriolis": self.coriolis,
        }
