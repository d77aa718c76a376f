"""Run one trial: a controller closes the loop on a plant along a reference."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

import ilckit
from ilckit import native
from ilckit.analysis.reflex import collision_thresholds, reflex_summary
from ilckit.control.base import Controller
from ilckit.errors import ConfigError, DivergenceError
from ilckit.franka import CollisionThresholds
from ilckit.model import NominalModel, cartesian_signals
from ilckit.progress import Progress
from ilckit.references import CartesianReference, JointReference
from ilckit.sim.plant import Plant
from ilckit.trial import CMD_POSE, CMD_WRENCH, REF_POSE, WRENCH_EXT, Trial

Wrench = np.ndarray | Callable[[float], np.ndarray] | None


def initial_configuration(model: NominalModel, reference: CartesianReference | JointReference) -> np.ndarray:
    """Joint positions at the reference's first sample (inverse kinematics from home for a pose)."""
    if isinstance(reference, JointReference):
        return np.array(reference.q[0])
    return model.inverse_kinematics(reference.position[0], reference.rotation[0], model.robot.q_home)


def wrench_row(wrench: Wrench, tk: float | None = None) -> np.ndarray:
    """One sample of ``run_trial``'s ``wrench`` (a function's value at ``tk``), checked; None means no wrench.

    Raises:
        ConfigError: A wrench that is not 6 finite numbers (force [N], moment [N m]).
    """
    value = wrench(tk) if callable(wrench) else wrench
    try:
        row = np.zeros(6) if value is None else np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        row = np.full(1, np.nan)  # not numbers: refused below, naming what was given
    if row.shape != (6,) or not np.all(np.isfinite(row)):
        at = f" at t = {tk:.4g} s" if callable(wrench) else ""
        raise ConfigError(
            f"wrench{at} is {value!r}: give 6 finite numbers, force [N] and moment [N m] at the TCP, in the base frame"
        )
    return row


def external_wrenches(wrench: Wrench, t: np.ndarray) -> np.ndarray | None:
    """``run_trial``'s ``wrench`` for the compiled loop: None, (1, 6) for a constant, (len(t), 6) for a function.

    A function of time is evaluated at every sample time, in order, before the loop: it must
    depend on ``t`` alone (a force that depends on the robot's state belongs in the scene, or
    run it with ``backend="python"``, which calls it at each sample as the trial runs).
    """
    if wrench is None:
        return None
    if not callable(wrench):
        return wrench_row(wrench)[None]
    return np.array([wrench_row(wrench, float(tk)) for tk in t])


def run_trial(
    plant: Plant,
    controller: Controller,
    reference: CartesianReference | JointReference,
    *,
    q0: np.ndarray | None = None,
    desired: CartesianReference | JointReference | None = None,
    wrench: Wrench = None,
    progress: bool | None = None,
    extra_metadata: dict[str, object] | None = None,
    backend: str = "auto",
    collision: CollisionThresholds | str | None = "default",
    stop_at_reflex: bool = False,
) -> Trial:
    """Simulate one trial and return its :class:`~ilckit.trial.Trial`.

    At sample k the controller sees the sensors' reading of the state at t_k and its
    torque is held over [t_k, t_k + h). Pose, twist and external wrench are the nominal
    kinematics of the recorded joints: the compiled impedance loop records them from the
    controller's own kinematics at each sample, otherwise they are computed after the loop.

    Args:
        plant: The simulated robot.
        controller: Any :class:`~ilckit.control.Controller`.
        reference: The reference commanded in this trial (xi_d or q_d with r, u_ILC).
        q0: Initial joint positions [rad]; defaults to the first sample of ``desired`` (or of
            ``reference``), so every trial of a learning session starts at the same place.
        desired: The task's desired reference (xi_R) if it differs from ``reference``.
        wrench: External wrench at the TCP (force [N], moment [N m]) in the base frame,
            constant (6,) or a function of time alone (None: no wrench at that time); the
            compiled loop evaluates the function at every sample time before it runs.
        progress: Show a progress bar; by default for trials longer than 1 s.
        extra_metadata: Added to the trial's metadata.
        backend: ``"python"`` runs the reference loop in Python; ``"native"`` the compiled
            loop (identical trials, faster); ``"auto"`` the compiled one where it supports
            the plant and controller.
        collision: The collision thresholds of the robot's reflex (:mod:`ilckit.analysis.reflex`):
            ``"default"`` the controller's (a Franka profile's stack), else the robot's (the Panda's:
            franka_ros's); None: no reflex. The trial's metadata ``reflex`` says where it would
            have stopped the robot.
        stop_at_reflex: End the trial where the reflex would stop the robot (every signal cut
            after that sample; the simulation is causal, so the record up to it is the same).

    Raises:
        ConfigError: Sample periods of reference, controller and plant disagree.
    """
    h = reference.dt
    if abs(h - plant.dt) > 1e-9 * plant.dt or abs(controller.dt - plant.dt) > 1e-9 * plant.dt:
        raise ConfigError(
            f"sample periods differ: reference {h} s, controller {controller.dt} s, plant {plant.dt} s; use one h"
        )
    model = controller.model
    samples = len(reference.t)
    n = plant.n
    controller.start(reference, samples)
    q0 = initial_configuration(model, desired or reference) if q0 is None else np.asarray(q0, dtype=float)
    plant.reset(q0, periods=samples)

    q, qd, tau, q_true, tau_ext = (np.empty((samples, n)) for _ in range(5))
    sensors = plant.sensors
    torque, step = controller.torque, plant.step
    if wrench is not None and not callable(wrench):
        wrench_row(wrench)  # a bad constant is refused before any work
    t = reference.t
    bar = Progress(samples, f"{controller.kind} trial", enabled=t[-1] > 1.0 if progress is None else progress)
    if backend not in ("auto", "python", "native"):
        raise ConfigError(f"backend = {backend!r}: choose 'auto', 'python' or 'native'")
    use_native = backend != "python" and native.supports(plant, controller)
    signals = None
    if backend == "native" and not use_native:
        raise ConfigError(f"backend 'native': {native.why_not(plant, controller)}; use backend='python'")
    chunk = max(samples // 50, 1)
    if use_native:
        wrenches = external_wrenches(wrench, t)
        signals = native.run_loop(
            plant,
            controller,
            samples,
            q,
            qd,
            tau,
            q_true,
            tau_ext,
            wrenches=wrenches,
            progress=bar.update,
            checked=True,
        )
    constant = None if wrench is None or callable(wrench) else wrench_row(wrench)
    for k in range(0 if not use_native else samples, samples):
        if wrench is not None:
            plant.set_external_wrench(constant if constant is not None else wrench_row(wrench, float(t[k])))
        q[k] = sensors.q
        qd[k] = sensors.qd
        q_true[k] = plant.q_true
        tau_k = torque(sensors.q, sensors.qd, k)
        tau[k] = tau_k
        step(tau_k, k)
        tau_ext[k] = plant.tau_ext
        if k % chunk == 0:
            bar.update(k)
    bar.close()
    problem = plant.instability() or (None if np.all(np.isfinite(q_true)) else "a joint position is not finite")
    if problem is not None:
        raise DivergenceError(
            f"the simulated plant diverged: {problem}; lower the gains, shorten --dt or add --substeps"
        )

    arrays: dict[str, np.ndarray] = {"t": t.copy(), "q": q, "qd": qd, "tau": tau, "q_true": q_true, "tau_ext": tau_ext}
    if not use_native:
        arrays.update(cartesian_signals(model, q, qd, tau_ext))
    elif signals is None:
        arrays.update(native.cartesian_signals(model, q, qd, tau_ext))
    else:  # the compiled impedance loop recorded them from its own kinematics
        arrays.update(signals)
    desired = desired or reference
    # The reference's own arrays are frozen (read-only, never changed): the trial records them
    # without a copy, and a law's next reference keeps what it does not change without one either
    # (a 10 s, 6-joint array is 480 kB; sharing keeps a session's working set in the cache).
    if isinstance(reference, CartesianReference):
        arrays[CMD_POSE] = reference.poses
        arrays[CMD_WRENCH] = reference.feedforward
        arrays[REF_POSE] = desired.poses  # type: ignore[union-attr]
    else:
        arrays.update(q_des=desired.q, qd_des=desired.qd, qdd_des=desired.qdd)  # type: ignore[union-attr]
        arrays.update(cmd_q=reference.q, r=reference.offset, u_ilc=reference.feedforward)
    for name, values in controller.terms.items():
        arrays[f"term_{name}"] = values
    robot = plant.robot
    metadata: dict[str, object] = {
        "ilckit_version": ilckit.__version__,
        "robot": robot.metadata(),
        "controller": controller.metadata(),
        "mismatch": plant.mismatch.metadata(),
        "seed": plant.mismatch.seed,
        "dt": plant.dt,
        "substeps": plant.substeps,
        "sensors": dataclasses.asdict(plant.sensor_spec),
        "reference_kind": "cartesian" if isinstance(reference, CartesianReference) else "joint",
        "warnings": [*getattr(robot, "assumptions", ()), *limit_warnings(robot, q_true, qd)],
        "backend": "native" if use_native else "python",
        **(extra_metadata or {}),
    }
    trial = Trial(arrays=arrays, metadata=metadata)
    thresholds = collision_thresholds(controller, robot) if collision == "default" else collision
    if thresholds is not None and WRENCH_EXT in trial:
        if isinstance(thresholds, str):
            raise ConfigError(f"collision = {thresholds!r}: give CollisionThresholds, 'default' or None")
        reflex = reflex_summary(trial, thresholds)
        crossed = reflex["crossed"]
        if stop_at_reflex and isinstance(crossed, dict):
            end = int(crossed["sample"]) + 1  # type: ignore[call-overload]
            trial = Trial(arrays={k: v[:end] for k, v in arrays.items()}, metadata=metadata)
            reflex["stopped"] = True
        metadata["reflex"] = reflex
    return trial


def limit_warnings(robot: object, q: np.ndarray, qd: np.ndarray) -> list[str]:
    """Human-readable notes on joint position and speed limits exceeded during the trial."""
    out = []
    for j, name in enumerate(robot.joint_names):  # type: ignore[attr-defined]
        lo, hi, vmax = robot.q_min[j], robot.q_max[j], robot.qd_max[j]  # type: ignore[attr-defined]
        if np.any(q[:, j] < lo) or np.any(q[:, j] > hi):
            out.append(
                f"{name} left its range [{lo:.4g}, {hi:.4g}] rad (min {q[:, j].min():.4g}, max {q[:, j].max():.4g})"
            )
        if np.any(np.abs(qd[:, j]) > vmax):
            out.append(f"{name} exceeded its speed limit {vmax:.4g} rad/s (peak {np.abs(qd[:, j]).max():.4g})")
    return out
