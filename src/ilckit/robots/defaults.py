"""Defaults that work on any arm: home, references, gains and plant mismatch of a URDF robot.

The built-in robots have their papers' numbers. A robot from a URDF gets these,
each computed from its own model and stated in its metadata:

- **Home** (:func:`with_home`): of 4000 seeded configurations inside the joint limits
  (10 % of each range kept free at both ends; an unlimited joint within +-pi), the one
  with the best-conditioned TCP Jacobian among those with the TCP in front of the base
  (x >= 0.3 reach, |y| <= 0.5 x, z >= 0 in the root frame, x forward as in ROS REP-103) and
  gravity torques within half of every finite torque limit. The condition number is that
  of J with its translational rows divided by the arm's reach (a characteristic length,
  so it depends neither on the unit nor on the arm's size); for a 7-DOF Panda at
  ilckit's home it is 9. Where no sample meets a test, the test is dropped and the
  metadata says which.
- **Point-to-point reference** (:func:`point_to_point_displacement`): the Panda's
  (0.05, 0.15, 0.05) m scaled by reach / 0.855 m (the Panda's reach) when the arm is
  smaller, then halved until the end pose is reachable from home by inverse kinematics.
- **Sinusoids** (:func:`sinusoid_scale`): the DOB paper's amplitudes, reduced per joint
  where a quarter of the distance from home to the nearer limit, or a quarter of the
  speed limit, is smaller than the mixture's amplitude or peak speed; never enlarged.
- **Impedance gains** (:func:`impedance_gains`): per Cartesian axis, K = m w^2 and
  D = 2 m w, critically damped, m the TCP's apparent mass (or inertia) along that axis at
  home; w = 12 rad/s for translation and 36 rad/s for rotation (the IRLC paper's Panda
  gains, 150 N/m and 15 N m/rad, on the Panda's smallest apparent mass, 1.1 kg, and its
  rotational inertia, 0.012 kg m^2, are 11.6 and 35 rad/s). For translation or rotation,
  w is lowered where the sampled damping would be unstable (a long sample period), and
  the warnings say so. These gains need not meet IRLC's conditions (18)-(20):
  ``ilckit check irlc`` says whether they do.
- **Computed-torque gains**: kp = w^2, kd = 2 w at w = 30 rad/s
  (:data:`CT_BANDWIDTH`); the DOB cut-offs are the paper's six (15, 15, 8, 15, 30, 30 Hz)
  on a six-joint arm, :data:`DOB_CUTOFF` on every joint of another.
- **Typical mismatch** (:func:`ilckit.sim.typical.typical_mismatch`, its fraction here): link masses and inertias within
  +-10 % (uniform, seeded, as for the Panda), Coulomb friction 1 % of each joint's torque
  limit and viscous friction 1 % of it at the speed limit (the Panda's identified
  friction is 0.6-2.5 % of its limits). A joint without a torque limit takes twice its
  largest gravity torque over the home samples in its place, a joint without a speed
  limit 2 rad/s.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ilckit.gains import PAPER_DOB_CUTOFFS
from ilckit.robots.base import Robot
from ilckit.trial import Q

SAMPLES = 4000
LIMIT_MARGIN = 0.1  # of each joint's range, kept free at both ends
CONDITION_TARGET = 30.0
PANDA_REACH = 0.855  # [m], Franka's datasheet
IMPEDANCE_BANDWIDTH = 12.0  # [rad/s], translation
ROTATION_BANDWIDTH = 36.0  # [rad/s], rotation
CT_BANDWIDTH = 30.0  # [rad/s]
DOB_CUTOFF = 15.0  # [Hz], the DOB paper's value for its three base joints
FRICTION_FRACTION = 0.01
SINUSOID_SHARE = 0.25  # of the room to the nearer limit, and of the speed limit


def sample_space(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds of the home search, (n,) each [rad] or [m]."""
    lo, hi = np.array(robot.q_min, dtype=float), np.array(robot.q_max, dtype=float)
    unlimited = ~(np.isfinite(lo) & np.isfinite(hi))
    prismatic = np.array([j.type == "prismatic" for j in robot.tree.moving_joints])
    half = np.where(prismatic, 0.5, math.pi)  # [m] or [rad]
    lo[unlimited], hi[unlimited] = -half[unlimited], half[unlimited]
    margin = LIMIT_MARGIN * (hi - lo)
    return lo + margin, hi - margin


def _samples(robot: Robot, model) -> dict[str, np.ndarray]:  # type: ignore[no-untyped-def]
    """Seeded configurations with their TCP position, scaled-Jacobian condition and gravity."""
    lo, hi = sample_space(robot)
    rng = np.random.default_rng(0)
    q = np.vstack([0.5 * (lo + hi), lo + (hi - lo) * rng.random((SAMPLES - 1, robot.dof))])
    tcp = np.array([model.pose(x)[0] for x in q])
    shoulder = model.data.oMi[1].translation  # the first joint's origin (fixed by the joints before it)
    reach = float(np.linalg.norm(tcp - shoulder, axis=1).max())
    scale = np.diag([1.0 / max(reach, 1e-6)] * 3 + [1.0] * 3)
    cond = np.array([np.linalg.cond(scale @ np.reshape(model.jacobian(x), (6, -1))) for x in q])
    gravity = np.array([model.gravity(x) for x in q])
    return {"q": q, "tcp": tcp, "cond": cond, "gravity": gravity, "reach": np.array(reach)}


def reach(robot: Robot, model=None) -> float:  # type: ignore[no-untyped-def]
    """The arm's reach [m]: the largest distance of the TCP from the first joint over the home samples."""
    if robot.home_choice:
        return float(robot.home_choice["reach"])  # type: ignore[arg-type]
    from ilckit.model import NominalModel

    return float(_samples(robot, model or NominalModel(robot))["reach"])


def with_home(robot: Robot, model=None) -> Robot:  # type: ignore[no-untyped-def]
    """``robot`` with the home configuration of the module docstring, stated in its metadata.

    ``model``: its :class:`~ilckit.model.NominalModel` if one is at hand (the home does not change it).
    """
    from ilckit.model import NominalModel

    model = model or NominalModel(robot)
    s = _samples(robot, model)
    reach = float(s["reach"])
    x, y, z = s["tcp"].T
    tests = {
        "TCP in front of the base": (x >= 0.3 * reach) & (np.abs(y) <= 0.5 * x) & (z >= 0),
        "gravity within half the torque limits": np.all(np.abs(s["gravity"]) <= 0.5 * robot.tau_max, axis=1),
    }
    ok = np.ones(len(x), dtype=bool)
    dropped = []
    for name, passed in tests.items():
        if np.any(ok & passed):
            ok &= passed
        else:
            dropped.append(name)
    best = int(np.flatnonzero(ok)[np.argmin(s["cond"][ok])])
    q_home = s[Q][best]
    choice = {
        "q_home": q_home.round(6).tolist(),
        "tcp": s["tcp"][best].round(4).tolist(),
        "condition": round(float(s["cond"][best]), 2),
        "reach": reach,
        "samples": SAMPLES,
        "dropped_tests": dropped,
    }
    line = (
        f"home chosen automatically: q = [{', '.join(f'{v:.3f}' for v in q_home)}] rad, TCP at "
        f"({', '.join(f'{v:.3f}' for v in s['tcp'][best])}) m, Jacobian condition {choice['condition']:.1f}"
        " (--q-home sets it)"
    )
    if dropped:
        line += f"; no configuration met: {', '.join(dropped)}"
    if choice["condition"] > CONDITION_TARGET:
        line += f"; the arm allows no condition below {CONDITION_TARGET:g} in the samples"
    q_home.setflags(write=False)
    return dataclasses.replace(robot, q_home=q_home, home_choice=choice, assumptions=(*robot.assumptions, line))


def check_mass_matrix(robot: Robot, model=None) -> None:  # type: ignore[no-untyped-def]
    """Refuse a model whose mass matrix is singular at home (a joint that moves no inertia).

    Raises:
        RobotError: M(q_home) has an eigenvalue below 1e-9 of its largest; names the joints.
    """
    from ilckit.errors import RobotError
    from ilckit.model import NominalModel

    mass = (model or NominalModel(robot)).mass_matrix(robot.q_home)
    eig, vectors = np.linalg.eigh(mass)
    if eig[0] > 1e-9 * max(eig[-1], 1e-300):
        return
    weak = [robot.joint_names[j] for j in np.flatnonzero(np.abs(vectors[:, 0]) > 0.3)]
    raise RobotError(
        f"robot '{robot.name}': the mass matrix is singular at home: joint {', '.join(weak)} moves no inertia "
        f"(smallest eigenvalue {eig[0]:.3g}); give the links beyond it their rotational inertia in <inertial>"
    )


def dob_cutoffs(robot: Robot) -> list[float]:
    """The DOB cut-offs [Hz] a URDF robot gets: the paper's six on a six-joint arm, else :data:`DOB_CUTOFF` each."""
    return list(PAPER_DOB_CUTOFFS) if robot.dof == len(PAPER_DOB_CUTOFFS) else [DOB_CUTOFF] * robot.dof


def impedance_gains(robot: Robot, model, dt: float = 1e-3) -> tuple[list[float], list[float], tuple[float, float]]:  # type: ignore[no-untyped-def]
    """Stiffness and damping diagonals (6,) of the module docstring at the robot's home, and the w each block got.

    Per Cartesian axis u, m_u = 1 / (u^T J M^-1 J^T u) is the TCP's apparent mass (or
    inertia) along u alone (Khatib's effective mass): K_u = m_u w^2, D_u = 2 m_u w,
    critically damped at w. Where a block's gains would make the sampled damping
    unstable (the largest eigenvalue of M^-1 J^T D J times ``dt`` above 0.5: a light wrist
    under a heavy arm), that block's w is lowered until it is not: the translational and
    rotational w [rad/s] returned are below 12 and 36 where they were lowered.
    """
    q = robot.q_home
    jac = np.reshape(model.jacobian(q), (6, -1))
    mass = model.mass_matrix(q)
    mobility = np.diag(jac @ np.linalg.solve(mass, jac.T))
    movable = mobility > 1e-9 * mobility.max()
    apparent = np.where(movable, 1.0 / np.where(movable, mobility, 1.0), 0.0)
    for block in (slice(0, 3), slice(3, 6)):  # an axis the arm cannot move: its gain acts on nothing (J's row is 0);
        free = apparent[block][movable[block]]  # it gets its block's smallest, or 1, to stay finite and positive
        apparent[block] = np.where(movable[block], apparent[block], free.min() if free.size else 1.0)
    stiffness, damping, bandwidths = np.zeros(6), np.zeros(6), []
    for block, w in ((slice(0, 3), IMPEDANCE_BANDWIDTH), (slice(3, 6), ROTATION_BANDWIDTH)):
        d = np.zeros(6)
        d[block] = 2.0 * apparent[block] * w
        rate = np.linalg.eigvals(np.linalg.solve(mass, jac.T @ np.diag(d) @ jac)).real.max()
        if rate * dt > 0.5:  # (a block the arm cannot move has rate 0)
            w *= 0.5 / (rate * dt)
        stiffness[block], damping[block] = apparent[block] * w * w, 2.0 * apparent[block] * w
        bandwidths.append(float(w))
    return stiffness.tolist(), damping.tolist(), (bandwidths[0], bandwidths[1])


def point_to_point_displacement(robot: Robot, model, base: tuple[float, float, float]) -> np.ndarray:  # type: ignore[no-untyped-def]
    """The point-to-point motion [m], (3,), scaled and checked as in the module docstring."""
    from ilckit.errors import RobotError

    displacement = np.asarray(base, dtype=float) * min(1.0, reach(robot, model) / PANDA_REACH)
    p0, r0 = model.pose(robot.q_home)
    for _ in range(5):
        if _reachable(robot, model, p0 + displacement, r0):
            return displacement
        smallest = displacement
        displacement = displacement / 2
    if robot.dof < 3:
        fix = "give a --reference file"
    else:
        fix = (
            "give --q-home or a --reference file"
            if robot.home_choice
            else "give another --q-home or a --reference file"
        )
    raise RobotError(
        f"robot '{robot.name}': no point-to-point motion down to {np.linalg.norm(smallest) * 1000:.0f} mm from home is "
        f"reachable with the orientation held; {fix}"
    )


def _reachable(robot: Robot, model, position: np.ndarray, rotation: np.ndarray) -> bool:  # type: ignore[no-untyped-def]
    """Whether inverse kinematics reaches the pose from home inside the joint limits (to 0.1 mm).

    An arm with fewer than six joints is asked for the position only.
    """
    from ilckit.errors import KinematicsError

    try:
        model.inverse_kinematics(
            position, rotation, robot.q_home, tol=1e-4, bounds=(robot.q_min, robot.q_max),
            position_only=robot.dof < 6, damping=1e-4,
        )  # fmt: skip
    except KinematicsError:
        return False
    return True


def sinusoid_scale(robot: Robot) -> np.ndarray:
    """Per-joint factor (n,) on the DOB paper's sinusoid amplitudes, in (0, 1]."""
    from ilckit.references import SINUSOID_AMPLITUDES, SINUSOID_FREQUENCIES

    amplitude = sum(SINUSOID_AMPLITUDES)
    speed = sum(a * 2 * math.pi * f for a, f in zip(SINUSOID_AMPLITUDES, SINUSOID_FREQUENCIES, strict=True))
    room = np.minimum(robot.q_home - robot.q_min, robot.q_max - robot.q_home)
    factor = np.minimum(SINUSOID_SHARE * room / amplitude, SINUSOID_SHARE * robot.qd_max / speed)
    return np.clip(factor, 1e-3, 1.0)


def friction_levels(robot: Robot, model=None) -> tuple[tuple[float, ...], tuple[float, ...]]:  # type: ignore[no-untyped-def]
    """The typical mismatch's Coulomb [N m] and viscous [N m s/rad] friction per joint (module docstring)."""
    reference = np.array(robot.tau_max, dtype=float)
    if not np.all(np.isfinite(reference)):  # twice the largest gravity torque over the home samples
        from ilckit.model import NominalModel

        model = model or NominalModel(robot)
        lo, hi = sample_space(robot)
        q = lo + (hi - lo) * np.random.default_rng(0).random((200, robot.dof))
        peak = 2.0 * np.abs(np.array([model.gravity(x) for x in q])).max(axis=0)
        reference = np.where(np.isfinite(reference), reference, np.maximum(peak, 1e-3))
    speed = np.where(np.isfinite(robot.qd_max), robot.qd_max, 2.0)
    coulomb = FRICTION_FRACTION * reference
    return tuple(coulomb.tolist()), tuple((coulomb / speed).tolist())
