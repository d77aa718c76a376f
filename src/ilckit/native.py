"""Glue to the compiled closed loop (``ilckit._loop``); the Python loop in :mod:`ilckit.runner` is the reference.

The compiled loop runs :func:`ilckit.runner.run_trial`'s loop for a
:class:`~ilckit.control.CartesianImpedance`, a :class:`~ilckit.control.FrankaExampleImpedance` or a
:class:`~ilckit.control.ComputedTorque`
(with or without its :class:`~ilckit.control.DisturbanceObserver`) on a
:class:`~ilckit.sim.plant.Plant`, with the same arithmetic: Pinocchio's C++ library on
a model built from the same URDF with the same armature, and ``mj_step`` on the
plant's own ``mjData``. Each plant, sensor state, controller and observer declares what the
loop reads of it (``LOOP_FIELDS``, :mod:`ilckit.loop_fields`) and gives the values through its own
``loop_state()`` (this module reads no private field); :func:`pack` checks the one against the
other and the extension checks every array against its declared shape. The arrays the loop
writes are theirs, so their state after a trial is what the Python loop leaves.

An external wrench at the TCP (constant, or a function of time evaluated at every sample
before the loop) is applied as the Python loop applies it: J^T F at the state of each sample.

Not supported (the runner then uses the Python loop): controller, plant, sensor or observer
subclasses (the compiled loop is these classes' arithmetic, which a
subclass may change), a nominal model that no longer matches its
robot's URDF, and an extension built against other MuJoCo or Pinocchio libraries than
the ones loaded. :func:`why_not` says which.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable

import numpy as np

from ilckit import loop_fields as lf
from ilckit.trial import CARTESIAN_SIGNALS, POSE, Q_TRUE, QD, TAU, TAU_EXT, TWIST, WRENCH_EXT, Q

try:  # pragma: no cover - depends on the build
    import mujoco
    import pinocchio as pin  # loads libpinocchio_*.so before the extension needs them

    from ilckit import _loop  # type: ignore[attr-defined]

    _IMPORT_ERROR = ""
except ImportError as exc:  # pragma: no cover
    _loop = None
    _IMPORT_ERROR = str(exc)

#: Native models per NominalModel (built once from the robot's URDF).
_MODELS: weakref.WeakKeyDictionary[object, object] = weakref.WeakKeyDictionary()
_TEST_POINT: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def available() -> bool:
    """True if the compiled extension is importable and matches the loaded libraries."""
    return _library_problem() == ""


def _library_problem() -> str:
    if _loop is None:
        return f"the compiled extension ilckit._loop is not available ({_IMPORT_ERROR})"
    if not hasattr(_loop, "CONTROLLERS"):
        return "ilckit._loop is older than this ilckit (no CONTROLLERS table); reinstall ilckit"
    if _loop.mujoco_version() != _loop.MUJOCO_HEADER_VERSION:
        return (
            f"ilckit._loop was built against MuJoCo {_loop.MUJOCO_HEADER_VERSION} but "
            f"MuJoCo {mujoco.mj_version()} is loaded; reinstall ilckit"
        )
    if _loop.PINOCCHIO_VERSION != pin.__version__:
        return (
            f"ilckit._loop was built against Pinocchio {_loop.PINOCCHIO_VERSION} but "
            f"Pinocchio {pin.__version__} is loaded; reinstall ilckit"
        )
    return ""


def _test_point(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if n not in _TEST_POINT:
        rng = np.random.default_rng(1234)
        _TEST_POINT[n] = tuple(rng.uniform(-1.0, 1.0, (3, n)))  # type: ignore[assignment]
    return _TEST_POINT[n]


def _native_model(model: object) -> tuple[object | None, str]:
    """The compiled twin of a NominalModel, checked against it; (None, reason) if there is none."""
    from ilckit.model import NominalModel

    if type(model) is not NominalModel:
        return None, f"the controller's model is a {type(model).__name__}, not a NominalModel"
    pm = model.model  # type: ignore[attr-defined]
    native = _MODELS.get(model)
    if native is None:
        robot = model.robot  # type: ignore[attr-defined]
        try:
            native = _loop.Model(robot.tree.to_urdf(), _f64(robot.armature), robot.ee_frame)
        except (ValueError, RuntimeError) as exc:
            return None, f"the compiled loop cannot build the robot's model ({exc})"
        _MODELS[model] = native
    # the Python model may have been changed since it was built: compare both on a test point
    if (native.nq, native.nv, native.ee_id) != (pm.nq, pm.nv, model.ee_id):  # type: ignore[attr-defined]
        return None, "the nominal model's dimensions or TCP frame differ from its robot's URDF"
    q, v, a = _test_point(pm.nv)
    tau = np.empty(pm.nv)
    native.rnea(q, v, a, tau)
    data = pm.createData()
    position, rotation = np.empty(3), np.empty((3, 3))
    native.frame_pose(q, position, rotation)
    pin.framesForwardKinematics(pm, data, q)
    placement = data.oMf[model.ee_id]  # type: ignore[attr-defined]
    if not (
        np.array_equal(tau, pin.rnea(pm, data, q, v, a))
        and np.array_equal(position, placement.translation)
        and np.array_equal(rotation, placement.rotation)
    ):
        return None, "the nominal Pinocchio model was changed after it was built from its robot's URDF"
    return native, ""


def why_not(plant: object, controller: object) -> str:
    """Why the compiled loop cannot run this plant and controller ('' if it can); any external wrench runs compiled."""
    problem = _library_problem()
    if problem:
        return problem
    from ilckit.control.dob import DisturbanceObserver
    from ilckit.sim.plant import Plant
    from ilckit.sim.sensors import SensorState

    if type(plant) is not Plant:
        return f"the plant is a {type(plant).__name__}, the compiled loop knows Plant only"
    if type(plant.sensors) is not SensorState:
        return f"the plant's sensors are a {type(plant.sensors).__name__}, the compiled loop knows SensorState only"
    if vars(type(controller)).get("LOOP") not in _loop.CONTROLLERS:  # by the class itself: a subclass may differ
        return (
            f"the controller is a {type(controller).__name__}; the compiled loop runs the classes that declare a LOOP "
            f"it knows ({', '.join(_loop.CONTROLLERS)}), not subclasses"
        )
    dob = getattr(controller, "dob", None)
    if dob is not None and type(dob) is not DisturbanceObserver:
        return f"the observer is a {type(dob).__name__}, the compiled loop knows DisturbanceObserver only"
    n = plant.n
    m = plant.model
    if m.nu != n or m.nq < n or m.nv < n:
        return f"the MuJoCo model has nq={m.nq}, nv={m.nv}, nu={m.nu}; the compiled loop needs nu = {n} <= nq, nv"
    # the robot's joints first, one coordinate each: the loop reads qpos[:n], qvel[:n] as the Plant does;
    # a scene's own joints (a latch, a free object) follow and are left to mj_step
    one = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    if m.njnt < n or not all(
        int(m.jnt_type[j]) in one and m.jnt_qposadr[j] == j and m.jnt_dofadr[j] == j for j in range(n)
    ):
        return "the robot's joints are not the MuJoCo model's first joints, one coordinate each"
    if controller.model.nq != n:  # type: ignore[attr-defined]
        return f"the controller's model has {controller.model.nq} joints, the plant {n}"  # type: ignore[attr-defined]
    _, problem = _native_model(controller.model)  # type: ignore[attr-defined]
    return problem


def supports(plant: object, controller: object) -> bool:
    """True if the compiled loop can run this plant and controller."""
    return why_not(plant, controller) == ""


def _f64(array: object) -> np.ndarray:
    return np.ascontiguousarray(array, dtype=float)


def run_loop(
    plant: object,
    controller: object,
    samples: int,
    q: np.ndarray,
    qd: np.ndarray,
    tau: np.ndarray,
    q_true: np.ndarray,
    tau_ext: np.ndarray,
    *,
    wrenches: np.ndarray | None = None,
    progress: Callable[[int], None] | None = None,
    checked: bool = False,
) -> dict[str, np.ndarray] | None:
    """Run the whole closed loop in compiled code, filling the arrays in place.

    The caller has started the controller and reset the plant, as
    :func:`ilckit.runner.run_trial` does; ``progress(k)`` is called after every 2 % of
    the samples (with the GIL, which the loop releases otherwise). ``wrenches`` is the
    external wrench at the TCP, (1, 6) constant or (samples, 6), as
    :func:`ilckit.runner.external_wrenches` gives it; ``checked``: the caller has just found
    :func:`supports` True for this plant and controller (it is not asked again).

    Returns:
        For a :class:`~ilckit.control.CartesianImpedance` or a
        :class:`~ilckit.control.FrankaExampleImpedance`, the trial's ``pose`` (N, 7), ``twist``
        and ``wrench_ext`` (N, 6), recorded from the controller's own kinematics at each sample
        (:func:`cartesian_signals` would compute them again); None for a computed-torque trial.

    Raises:
        RuntimeError: :func:`supports` is False for this plant and controller.
        mujoco.FatalError: MuJoCo raised an error in ``mj_step`` (as in the Python loop).
    """
    if getattr(getattr(progress, "__self__", None), "enabled", True) is False:
        progress = None  # a disabled ilckit.progress.Progress: the loop then never takes the GIL
    problem = "" if checked else why_not(plant, controller)  # checked: the caller asked supports() just now
    if problem:
        raise RuntimeError(f"the compiled loop cannot run this trial: {problem}")
    native = _MODELS.get(controller.model) if checked else None  # type: ignore[attr-defined]
    if native is None:
        native, problem = _native_model(controller.model)  # type: ignore[attr-defined]
        if native is None:
            raise RuntimeError(f"the compiled loop cannot run this trial: {problem}")
    wrench = None if wrenches is None else _f64(wrenches)
    trial = {Q: q, QD: qd, TAU: tau, Q_TRUE: q_true, TAU_EXT: tau_ext, "wrench": wrench}
    records = type(controller).LOOP_RECORDS  # type: ignore[attr-defined]
    signals = {name: np.empty((samples, CARTESIAN_SIGNALS[name])) for name in records}
    trial.update(signals)
    objects = (plant, plant.sensors, controller)  # type: ignore[attr-defined]
    packed = [pack(type(obj).__name__, type(obj).LOOP_FIELDS, obj.loop_state()) for obj in objects]
    packed.append(pack("trial", trial_fields(records), trial))
    owners = (
        *((type(obj).__name__, f"{type(obj).__name__}.LOOP_FIELDS") for obj in objects),
        ("trial", "ilckit.native.TRIAL_FIELDS"),
    )
    _run(
        _loop.run_loop,
        native,
        type(controller).LOOP,  # type: ignore[attr-defined]
        plant.model._address,  # type: ignore[attr-defined]
        plant.data._address,  # type: ignore[attr-defined]
        int(samples),
        int(plant.n),  # type: ignore[attr-defined]
        owners,
        *packed,
        progress,
    )
    return signals or None


#: What the trial gives the loop (run_trial's arrays): the records it fills, the external wrench it applies;
#: the Cartesian records only where the controller declares them (``LOOP_RECORDS``).
TRIAL_FIELDS: tuple[lf.Field, ...] = (
    *(lf.written(name, "N", "n") for name in (Q, QD, TAU, Q_TRUE, TAU_EXT)),
    *(lf.written(name, "N", cols) for name, cols in CARTESIAN_SIGNALS.items()),
    lf.read("wrench", "1|N", 6, optional=True, help="force [N], moment [N m] at the TCP, base frame"),
)


def trial_fields(records: tuple[str, ...]) -> tuple[lf.Field, ...]:
    """:data:`TRIAL_FIELDS` of a trial whose controller records ``records`` (its ``LOOP_RECORDS``)."""
    return tuple(f for f in TRIAL_FIELDS if f.name not in CARTESIAN_SIGNALS or f.name in records)


def pack(owner: str, declared: tuple[lf.Field, ...], values: dict[str, object]) -> list:
    """One object's fields as ``_loop.run_loop`` takes them: (name, kind, value, declared shape) in declared order.

    A group's value is (where its fields are declared, its packed fields).

    ``values`` is the object's ``loop_state()``: it must give every declared name, once, and no
    other; a None only where the field is optional. The extension resolves the shapes (``n``,
    ``nv``, ``N``, ``*``, ``1|N``) from the trial and the models and checks every array.

    Raises:
        RuntimeError: the values do not match the declaration (a defect of the class, not of the input).
    """
    declared_names = lf.names(declared)
    if len(set(declared_names)) != len(declared_names):
        twice = sorted({n for n in declared_names if declared_names.count(n) > 1})
        raise RuntimeError(f"{owner}: LOOP_FIELDS declares {twice} twice")
    if set(values) != set(declared_names):
        missing = sorted(set(declared_names) - set(values))
        extra = sorted(set(values) - set(declared_names))
        raise RuntimeError(
            f"{owner}.loop_state() does not match its LOOP_FIELDS: missing {missing}, undeclared {extra}"
        )
    packed = []
    for field in declared:
        value = values[field.name]
        if value is None and not field.optional:
            raise RuntimeError(f"{owner}.{field.name} is None but LOOP_FIELDS does not declare it optional")
        if field.kind == "group" and value is not None:
            if not isinstance(value, dict):
                raise RuntimeError(f"{owner}.{field.name} must be a loop_state() dict")
            value = (f"{field.of.__name__}.LOOP_FIELDS", pack(f"{owner}.{field.name}", field.fields, value))
        packed.append((field.name, field.kind, value, list(field.shape)))
    return packed


def _run(function: Callable[..., None], *args: object) -> None:
    try:
        function(*args)
    except _loop.MujocoError as exc:  # as the Python loop's mujoco.mj_step raises it
        raise mujoco.FatalError(str(exc)) from None


def cartesian_signals(model: object, q: np.ndarray, qd: np.ndarray, tau_ext: np.ndarray) -> dict[str, np.ndarray]:
    """:func:`ilckit.model.cartesian_signals` (pose, twist, wrench_ext) in compiled code.

    Falls back to the Python function where the compiled loop is not available for ``model``.
    """
    from ilckit.model import cartesian_signals as reference

    native = None if _library_problem() else _native_model(model)[0]
    if native is None:
        return reference(model, q, qd, tau_ext)  # type: ignore[arg-type]
    q, qd, tau_ext = _f64(q), _f64(qd), _f64(tau_ext)
    samples = len(q)
    out = {name: np.empty((samples, columns)) for name, columns in CARTESIAN_SIGNALS.items()}
    native.cartesian_signals(q, qd, tau_ext, out[POSE], out[TWIST], out[WRENCH_EXT])
    return out
