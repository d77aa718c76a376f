"""The learning laws by name: one entry each, with its options declared once.

Every door builds a law here: ``ilckit learn`` (its flags are these options), ``ilckit update``
(a gains file's ``[irlc]``/``[ilc]`` keys are these names), the sweeps, the reproductions and
``run.toml``. :func:`build_law` takes the options (by name or keyword) and the gains of the
controller that closes the loop (:class:`Gains`); :func:`make_law` takes the law's keywords
as they are. A law from another package registers a :class:`LawEntry` in :data:`LAWS` or
through the entry-point group ``ilckit.laws``.

Like every law, this module imports neither a controller nor a robot model: a controller's
gains are read from its attributes (:func:`gains_of`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping

import numpy as np

from ilckit.analysis.discretize import zoh_model
from ilckit.errors import ConfigError
from ilckit.learning.base import LearningLaw
from ilckit.learning.irlc import IRLC, PAPER_SETTINGS
from ilckit.learning.joint_ilc import PAPER_Q_CUTOFFS, JointILC
from ilckit.learning.norm_optimal import NormOptimalILC
from ilckit.learning.p_ilc import PTypeILC
from ilckit.learning.pd_ilc import PDTypeILC
from ilckit.learning.ql_ilc import DEFAULTS as QL_DEFAULTS
from ilckit.learning.ql_ilc import QLILC
from ilckit.registry import Option, Registry, resolve

SPACES = ("cartesian", "joint")


@dataclasses.dataclass(frozen=True)
class Gains:
    """What a law may take from the controller that closes the loop.

    Attributes:
        space: ``cartesian`` (a pose reference, 6 DOFs) or ``joint``.
        n: DOFs of the learned signal: 6 Cartesian, the robot's joints.
        dt: Control period [s].
        stiffness: Cartesian K diagonal [N/m, N m/rad] (Cartesian controllers).
        damping: Cartesian D diagonal [N s/m, N m s/rad].
        kp: Joint PD gains [1/s^2] (computed torque).
        kd: [1/s].
    """

    space: str
    n: int
    dt: float = 1e-3
    stiffness: tuple[float, ...] | None = None
    damping: tuple[float, ...] | None = None
    kp: tuple[float, ...] | None = None
    kd: tuple[float, ...] | None = None


def gains_of(controller: object) -> Gains:
    """The :class:`Gains` of a controller: K and D of a Cartesian one, kp, kd of a joint one."""
    dt = float(getattr(controller, "dt", 1e-3))
    if hasattr(controller, "stiffness"):
        k, d = (tuple(np.asarray(getattr(controller, a), float).tolist()) for a in ("stiffness", "damping"))
        return Gains("cartesian", 6, dt, stiffness=k, damping=d)
    kp, kd = (tuple(np.asarray(getattr(controller, a), float).tolist()) for a in ("kp", "kd"))
    return Gains("joint", len(kp), dt, kp=kp, kd=kd)


@dataclasses.dataclass(frozen=True)
class LawEntry:
    """One learning law a run can name.

    Attributes:
        name: What ``--method`` takes.
        description: One line (the paper and equation where it has one).
        spaces: The controllers' spaces it learns for (``cartesian``, ``joint``).
        options: Its settings, declared once.
        build: ``(options by keyword, defaults filled, gains) -> law``.
        make: ``(**keywords) -> law``: the law from its own keywords (:func:`make_law`).
    """

    name: str
    description: str
    spaces: tuple[str, ...]
    options: tuple[Option, ...]
    build: Callable[[dict[str, object], Gains], LearningLaw]
    make: Callable[..., LearningLaw]


#: Every learning law by name (entry points: group ``ilckit.laws``).
LAWS: Registry[LawEntry] = Registry("method", "ilckit.laws")


def build_law(
    name: str, options: Mapping[str, object] | None = None, gains: Gains | None = None, **runtime: object
) -> LearningLaw:
    """The law ``name`` with ``options`` (by option name or keyword) for a controller's ``gains``.

    ``runtime``: objects no option declares, passed on as keywords (a Q/L ILC's identified ``fits``).

    Raises:
        ConfigError: An unknown law, a law that does not learn in ``gains.space``, an unknown option
            or a value of the wrong kind.
    """
    entry = LAWS[name]
    gains = gains or Gains("cartesian", 6)
    if gains.space not in entry.spaces:
        allowed = ", ".join(names(gains.space))
        raise ConfigError(
            f"--method {entry.name} does not apply to a {gains.space}-space controller; choose one of {allowed}"
        )
    resolved = resolve(entry.options, options or {}, gains.n, f"method {entry.name}")
    return entry.build({**resolved, **runtime}, gains)


def law_options(name: str, options: Mapping[str, object] | None, n: int) -> dict[str, object]:
    """``options`` of law ``name`` checked and completed with the defaults, by option name (None left out).

    What a run records (``run.toml``'s ``[law]``): every setting the law ran with, spelled or not.
    """
    entry = LAWS[name]
    resolved = resolve(entry.options, options or {}, n, f"--method {entry.name}")
    return {o.name: _plain(resolved[o.keyword]) for o in entry.options if resolved[o.keyword] is not None}


def _plain(value: object) -> object:
    return list(value) if isinstance(value, tuple) else value


def make_law(method: str, **keywords: object) -> LearningLaw:
    """A law by name from its own keywords (``stiffness``, ``r_gain``, ...), no option resolved.

    For ``norm-optimal`` on joints, pass ``joint_gains=(kp, kd, dt)``: the models are then
    the ZOH discretizations of G(s) (feedforward) or G_r(s) (offset).
    """
    return LAWS[method].make(**keywords)


def names(space: str | None = None) -> tuple[str, ...]:
    """The laws that learn in ``space`` (every law for None)."""
    return LAWS.names(None if space is None else (lambda e: space in e.spaces))


def _target(options: dict[str, object], gains: Gains) -> str:
    target = options.get("target")
    if gains.space == "cartesian":
        if target not in (None, "reference"):
            raise ConfigError(f"--target {target}: a Cartesian controller's law learns the reference")
        return "reference"
    if target == "reference":
        raise ConfigError("--target reference applies to a Cartesian controller; use offset or feedforward")
    return str(target or "feedforward")


def _irlc(o: dict[str, object], g: Gains) -> LearningLaw:
    if o["r_gain"] is not None and o["upsilon"] is not None:
        raise ConfigError("irlc: give R or upsilon, not both")
    if o["r_gain"] is None and o["upsilon"] is None:
        o["r_gain"] = PAPER_SETTINGS["r_gain"]
    return IRLC(g.stiffness, g.damping, **o)  # type: ignore[arg-type]


def _joint(kind: str) -> Callable[[dict[str, object], Gains], LearningLaw]:
    def build(o: dict[str, object], g: Gains) -> LearningLaw:
        cutoff = o.pop("q_cutoff_hz")
        if cutoff is None:
            if g.n != len(PAPER_Q_CUTOFFS):
                raise ConfigError(f"q_cutoff (--q-cutoff): give {g.n} cut-offs [Hz] for this arm, or none (no filter)")
            cutoff = PAPER_Q_CUTOFFS
        return JointILC(g.kp, g.kd, g.dt, kind=kind, q_cutoff_hz=None if cutoff == "none" else cutoff, **o)  # type: ignore[arg-type]

    return build


def _p(cls: type) -> Callable[[dict[str, object], Gains], LearningLaw]:
    def build(o: dict[str, object], g: Gains) -> LearningLaw:
        return cls(**{**o, "target": _target(o, g)})  # type: ignore[no-any-return]

    return build


def _norm_optimal(o: dict[str, object], g: Gains) -> LearningLaw:
    o["target"] = _target(o, g)
    if g.space == "joint":
        o["joint_gains"] = (g.kp, g.kd, g.dt)
    return _make_norm_optimal(**o)


def _make_norm_optimal(**keywords: object) -> LearningLaw:
    gains = keywords.pop("joint_gains", None)
    if gains is not None:
        kp, kd, dt = gains  # type: ignore[misc]
        feedforward = keywords.get("target") == "feedforward"
        keywords["models"] = [
            zoh_model((np.array([1.0]) if feedforward else np.array([d, p]), np.array([1.0, d, p])), dt)
            for p, d in zip(kp, kd, strict=True)
        ]
    return NormOptimalILC(**keywords)  # type: ignore[arg-type]


_LEAD = Option("lead", "int", 1, "samples", "samples of lead on the error")
_TARGET = Option(
    "target", "str", None, "", "input to learn: a joint controller's offset or feedforward (default feedforward); "
    "a Cartesian controller's reference", choices=("reference", "offset", "feedforward"),
)  # fmt: skip

LAWS.add(LawEntry(
    "irlc", "Iterative Reference Learning Control, IRLC paper eq. (16) (or (13))", ("cartesian",),
    (
        Option("beta", "float", 0.5, "", "learning gain beta"),
        Option("R", "per_dof", None, "1/s", "R diagonal (default the paper's 2.5 / 0.92)", argument="r_gain"),
        Option("upsilon", "per_dof", None, "", "Upsilon diagonal instead of R: R = D^-1 (K - Upsilon)"),
        Option("error_rate", "str", "paper", "", "e_dot = -xi_dot (paper) or the full rate", choices=("paper", "full")),
        Option("form", "str", "reference", "", "eq. (16) or eq. (13)", choices=("reference", "feedforward")),
        Option("contact_threshold", "float", None, "N", "freeze/leak the update above this contact force",
               optional=True),  # fmt: skip
        Option("contact_mode", "str", "freeze", "", "above the threshold", choices=("freeze", "leak")),
        Option("leak", "float", 0.5, "", "fraction of the offset removed where in contact"),
        Option("max_step", "per_dof", None, "m, rad", "bound on the reference change per iteration"),
        Option("max_offset", "per_dof", None, "m, rad", "bound on |xi_d - xi_R|"),
        Option("lowpass", "float", None, "Hz", "zero-phase low-pass on the correction", argument="lowpass_hz"),
    ),
    _irlc, IRLC,
))  # fmt: skip
LAWS.add(LawEntry(
    "ilc", "the IRLC paper's Q/L-filter ILC, eqs. (37)-(40), G_c identified from the first trial", ("cartesian",),
    (
        Option("h_cutoff_hz", "float", QL_DEFAULTS["h_cutoff_hz"], "Hz", "high-pass H(z) cut-off", flag="--h-cutoff"),
        Option("q_cutoff_hz", "float", QL_DEFAULTS["q_cutoff_hz"], "Hz", "zero-phase low-pass Q(z)", flag="--q-cutoff"),
        Option("zero_radius", "float", QL_DEFAULTS["zero_radius"], "", "G(z)'s zeros beyond it: replaced by its gain"),
        Option(
            "model", "str", "identified", "", "G_c fitted to the first trial (flagged fits refused), the paper's, or "
            "theirs for flagged DOFs", choices=QLILC.MODELS, flag="--ilc-model",
        ),
    ),
    lambda o, g: QLILC(**o), QLILC,  # type: ignore[arg-type]
))  # fmt: skip
for _name, _kind, _what in (("ctrl-ilc", "control", "torque"), ("cmd-ilc", "command", "reference")):
    LAWS.add(LawEntry(
        _name, f"the DOB paper's {_kind}-based ILC (on the {_what})", ("joint",),
        (
            Option(
                "q_cutoff", "per_dof", None, "Hz", "robust filter cut-offs, zero phase (default the paper's per joint; "
                "none: no filter)", argument="q_cutoff_hz", optional=True,
            ),
            dataclasses.replace(_LEAD, help="samples of lead on the error (0 or 1)"),
        ),
        _joint(_kind), lambda _k=_kind, **kw: JointILC(kind=_k, **kw),  # type: ignore[misc]
    ))  # fmt: skip
LAWS.add(LawEntry(
    "p-ilc", "P-type ILC: u += gain e", SPACES,
    (Option("gain", "per_dof", 0.5, "", "P-type learning gain(s)"), _TARGET, _LEAD), _p(PTypeILC), PTypeILC,
))  # fmt: skip
LAWS.add(LawEntry(
    "pd-ilc", "PD-type ILC: u += gain e + derivative_gain e_dot", SPACES,
    (
        Option("gain", "per_dof", 0.5, "", "P-type learning gain(s)"),
        Option("derivative_gain", "per_dof", 0.05, "s", "PD-type derivative gain(s)"), _TARGET, _LEAD,
    ),
    _p(PDTypeILC), PDTypeILC,
))  # fmt: skip
LAWS.add(LawEntry(
    "norm-optimal", "norm-optimal ILC (lifted, Riccati solve)", SPACES,
    (
        Option("weight_error", "float", 1.0, "", "weight of the error"),
        Option("weight_input", "float", 0.0, "", "weight of the input"),
        Option("weight_change", "float", 1e-3, "", "weight of the input's change"),
        _TARGET,
    ),
    _norm_optimal, _make_norm_optimal,
))  # fmt: skip
LAWS.seal()
