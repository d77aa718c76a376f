"""Computed torque with the nominal model plus PD, computed-torque + DOB paper eqs. (2) and (4).

    tau = M0(q) (qdd_d + u_fb + u_DOB - u_ILC) + C0(q, qd) qd + G0(q) + F0(qd_d)   (2)
    u_fb = -[Kd (r_dot - q~_dot) + Kp (r - q~)],   q~ = q_d - q                      (4)

so each joint behaves as q~ = G(s) [u_ILC + (kd s + kp) r + (1 - Q_DOB) d] with
G(s) = 1 / (s^2 + kd s + kp) (eq. 7). The nominal friction F0 is evaluated at the
desired velocity, as the paper does, from the robot's nominal viscous and Coulomb
values. r and u_ILC come from the :class:`~ilckit.references.JointReference`.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ilckit import loop_fields as lf
from ilckit.control.base import Controller
from ilckit.control.dob import DisturbanceObserver
from ilckit.errors import ConfigError
from ilckit.gains import PAPER_KD, PAPER_KP
from ilckit.model import NominalModel
from ilckit.references import JointReference
from ilckit.validate import positive_diagonal


def pd_gains(bandwidth: object, damping_ratio: object = 1.0, n: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """Kp = wn^2 and kd = 2 zeta wn for natural frequencies ``bandwidth`` [rad/s]."""
    wn = positive_diagonal("bandwidth", bandwidth, n, "rad/s")
    zeta = positive_diagonal("damping_ratio", damping_ratio, n, "-")
    return wn * wn, 2.0 * zeta * wn


class ComputedTorque(Controller):
    """Computed torque + PD (+ optional DOB), eqs. (2), (4), (5).

    Give either ``kp`` and ``kd`` or a ``bandwidth`` (natural frequency per joint) and
    a damping ratio (critically damped by default). With neither, the RA605 uses the
    paper's gains; other robots must give one.

    Args:
        model: Nominal model M0, C0, G0 (and the robot's nominal friction F0).
        kp: Proportional gains [1/s^2], (n,).
        kd: Derivative gains [1/s], (n,).
        bandwidth: Natural frequencies wn [rad/s], (n,).
        damping_ratio: Damping ratios, (n,).
        dob: A disturbance observer, or None for CT + PD only.
        friction: The nominal friction F0 as (viscous [N m s/rad], Coulomb [N m]) per joint,
            the controller's estimate of the robot's friction; None takes the robot's
            nominal values.
        dt: Control period [s].
    """

    kind = "computed-torque"

    def __init__(
        self,
        model: NominalModel,
        kp: object = None,
        kd: object = None,
        *,
        bandwidth: object = None,
        damping_ratio: object = 1.0,
        dob: DisturbanceObserver | None = None,
        friction: tuple[object, object] | None = None,
        dt: float = 1e-3,
    ) -> None:
        super().__init__(model, dt)
        n = self.n
        if kp is not None or kd is not None:
            if kp is None or kd is None:
                raise ConfigError("computed torque: give both kp and kd, or a bandwidth")
            self.kp = positive_diagonal("kp", kp, n, "1/s^2")
            self.kd = positive_diagonal("kd", kd, n, "1/s")
        elif bandwidth is not None:
            self.kp, self.kd = pd_gains(bandwidth, damping_ratio, n)
        elif model.robot.name == "ra605":
            self.kp = positive_diagonal("kp", PAPER_KP, n, "1/s^2")
            self.kd = positive_diagonal("kd", PAPER_KD, n, "1/s")
        else:
            raise ConfigError(f"computed torque for '{model.robot.name}': give kp and kd, or a bandwidth [rad/s]")
        if dob is not None and dob.cutoff_hz.shape != (n,):
            raise ConfigError(f"dob has {dob.cutoff_hz.size} cut-offs, the robot has {n} joints")
        if dob is not None and abs(dob.dt - self.dt) > 1e-15:
            raise ConfigError(f"dob was discretized at {dob.dt} s, the controller runs at {self.dt} s")
        self.dob = dob
        if friction is None:
            self.viscous = np.asarray(model.robot.viscous, dtype=float)
            self.coulomb = np.asarray(model.robot.coulomb, dtype=float)
        else:
            if len(friction) != 2:
                raise ConfigError("computed torque: give friction as (viscous, coulomb), one value per joint each")
            self.viscous = positive_diagonal("friction viscous", friction[0], n, "N m s/rad", allow_zero=True)
            self.coulomb = positive_diagonal("friction coulomb", friction[1], n, "N m", allow_zero=True)

    def start(self, reference: object, samples: int) -> None:
        """Bind a :class:`JointReference`; precompute r_dot and the nominal friction F0(qd_d)."""
        if not isinstance(reference, JointReference):
            raise ConfigError("the computed-torque controller needs a joint reference (t, q1..qn)")
        if reference.q.shape[1] != self.n:
            raise ConfigError(f"reference has {reference.q.shape[1]} joints, the robot has {self.n}")
        if len(reference.t) < samples:
            raise ConfigError(f"reference has {len(reference.t)} samples, the trial needs {samples}")
        self._q, self._qd, self._qdd = reference.q, reference.qd, reference.qdd
        self._r = reference.offset
        self._rdot = np.gradient(reference.offset, self.dt, axis=0)
        self._u_ilc = reference.feedforward
        self._friction = self.viscous * reference.qd + self.coulomb * np.sign(reference.qd)
        if self.dob is not None:
            self.dob.reset()
        self.terms = {"u_fb": np.zeros((samples, self.n)), "u_dob": np.zeros((samples, self.n))}

    def torque(self, q: np.ndarray, qd: np.ndarray, k: int) -> np.ndarray:
        """Eq. (2) at sample ``k``; records u_fb and u_DOB."""
        error = self._q[k] - q
        u_fb = self.terms["u_fb"][k]
        u_fb[:] = self.kp * (error - self._r[k]) + self.kd * (self._qd[k] - qd - self._rdot[k])
        acc = self._qdd[k] + u_fb - self._u_ilc[k]
        if self.dob is not None:
            u_dob = self.dob.step(error, self._u_ilc[k] - u_fb)
            self.terms["u_dob"][k] = u_dob
            acc += u_dob
        tau = pin.rnea(self.model.model, self.model.data, q, qd, acc) + self._friction[k]
        return np.clip(tau, -self.tau_max, self.tau_max, out=tau)

    #: The compiled loop's name of this controller (``_native/loop.cpp``) and what it reads of it.
    LOOP = "computed_torque"
    LOOP_RECORDS: tuple[str, ...] = ()  # the trial's Cartesian signals come after the loop
    LOOP_FIELDS = (
        lf.read("kp", "n", help="[1/s^2]"),
        lf.read("kd", "n", help="[1/s]"),
        *(lf.read(name, "N", "n") for name in ("q_des", "qd_des", "qdd_des", "r", "r_dot", "u_ilc")),
        lf.read("friction", "N", "n", help="nominal friction F0(qd_d) [N m]"),
        lf.read("tau_max", "n", help="[N m]"),
        lf.written("u_fb", "N", "n", help="term"),
        lf.written("u_dob", "N", "n", help="term"),
        lf.group("dob", DisturbanceObserver, optional=True, help="the observer's; None: no observer"),
    )

    def loop_state(self) -> dict[str, object]:
        """What the compiled loop needs of the controller: gains, the started reference, its terms, the DOB's.

        The arrays it writes are this object's own: see :mod:`ilckit.native`.
        """
        f64 = np.ascontiguousarray
        return {
            "kp": f64(self.kp, dtype=float),
            "kd": f64(self.kd, dtype=float),
            "q_des": f64(self._q, dtype=float),
            "qd_des": f64(self._qd, dtype=float),
            "qdd_des": f64(self._qdd, dtype=float),
            "r": f64(self._r, dtype=float),
            "r_dot": f64(self._rdot, dtype=float),
            "u_ilc": f64(self._u_ilc, dtype=float),
            "friction": f64(self._friction, dtype=float),
            "tau_max": f64(self.tau_max, dtype=float),
            "u_fb": self.terms["u_fb"],
            "u_dob": self.terms["u_dob"],
            "dob": None if self.dob is None else self.dob.loop_state(),
        }

    def metadata(self) -> dict[str, object]:
        """Gains and options, JSON-ready."""
        return {
            **super().metadata(),
            "kp": self.kp.tolist(),
            "kd": self.kd.tolist(),
            "friction_viscous": self.viscous.tolist(),
            "friction_coulomb": self.coulomb.tolist(),
            "dob": None if self.dob is None else self.dob.metadata(),
        }
