"""The scenarios by name: one entry each, with its options declared once.

``ilckit learn --scenario NAME``, ``ilckit sweep``, the reproductions and ``run.toml`` build a
scenario here. An entry's ``build`` takes the run's seed, plant, controller and gains (the
spec's fields) and its own options, and returns a :class:`~ilckit.scenarios.base.Scenario`.
Another package registers a :class:`ScenarioEntry` in :data:`SCENARIOS` or through the
entry-point group ``ilckit.scenarios``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import TYPE_CHECKING

from ilckit.errors import ConfigError
from ilckit.registry import Option, Registry

if TYPE_CHECKING:
    from ilckit.scenarios.base import Scenario


@dataclasses.dataclass(frozen=True)
class ScenarioEntry:
    """One scenario a run can name.

    Attributes:
        name: What ``--scenario`` takes.
        description: One line (the paper and section it rebuilds).
        space: ``cartesian`` or ``joint``: the controllers it runs.
        robot: The robot it is set up on.
        options: Its own settings, declared once.
        build: ``(seed=, plant=, controller=, gains=, dt=, duration=, **options) -> Scenario``;
            ``plant`` and ``controller`` None: the scenario's defaults, ``gains`` the controller's settings.
        method: The law it is learned with unless a run names one.
        iterations: Trials unless a run says (as the reproduction runs it).
    """

    name: str
    description: str
    space: str
    robot: str
    options: tuple[Option, ...]
    build: Callable[..., Scenario]
    method: str
    iterations: int


#: joint-tracking's success (the paper has no task predicate): the RMS joint-error norm at most this [mrad].
JOINT_SUCCESS_RMS_MRAD = 0.5

#: Every scenario by name (entry points: group ``ilckit.scenarios``).
SCENARIOS: Registry[ScenarioEntry] = Registry("scenario", "ilckit.scenarios")


def _peg(*, seed, plant, controller, gains, dt, duration, clearance):  # type: ignore[no-untyped-def]
    from ilckit.scenarios.peg import peg_in_hole  # loaded when built (module docstring)

    _no_duration("peg-in-hole", duration)
    stiffness, damping, rest = _split(gains)
    return peg_in_hole(
        seed=seed, plant=plant or "calibrated", dt=dt, controller=controller or "impedance", stiffness=stiffness,
        damping=damping, controller_options=rest, **({} if clearance is None else {"clearance": clearance}),
    )  # fmt: skip


def _snap(*, seed, plant, controller, gains, dt, duration, latch_scale):  # type: ignore[no-untyped-def]
    from ilckit.scenarios.snap_fit import snap_fit  # loaded when built (module docstring)

    _no_duration("snap-fit", duration)
    stiffness, damping, rest = _split(gains)
    return snap_fit(
        seed=seed, plant=plant or "calibrated", dt=dt, controller=controller or "impedance", stiffness=stiffness,
        damping=damping, controller_options=rest, latch_scale=latch_scale,
    )  # fmt: skip


def _joint(*, seed, plant, controller, gains, dt, duration, dob, success_rms):  # type: ignore[no-untyped-def]
    from ilckit.scenarios.joint_tracking import DURATION, joint_tracking  # loaded when built (module docstring)

    if controller not in (None, "computed-torque"):
        raise ConfigError(f"--controller {controller}: scenario joint-tracking runs computed-torque")
    if gains:
        flags = ", ".join("--" + g.replace("_", "-") for g in gains)
        raise ConfigError(
            f"{flags}: scenario joint-tracking runs the DOB paper's gains (its observer: --scenario-option dob=false)"
        )
    return joint_tracking(
        seed=seed,
        plant=plant or "calibrated",
        dt=dt,
        duration=duration or DURATION,
        dob=dob,
        success_rms_mrad=success_rms,
    )


def _no_duration(name: str, duration: float | None) -> None:
    if duration is not None:
        raise ConfigError(f"--duration: scenario {name} runs its demonstration's length; give no --duration")


def _split(gains: dict[str, object]) -> tuple[object, object, dict[str, object]]:
    rest = dict(gains)
    return rest.pop("stiffness", None), rest.pop("damping", None), rest


SCENARIOS.add(ScenarioEntry(
    "peg-in-hole", "IRLC paper Sec. IV-B: a peg into a hole of 0.75 mm clearance on the Panda", "cartesian", "panda",
    (Option("clearance", "float", None, "m", "radial clearance of the hole (default 0.75 mm)", low=0.0, high=0.01,
            flag="--scenario-option clearance"),), _peg, "irlc", 16,
))  # fmt: skip
SCENARIOS.add(ScenarioEntry(
    "snap-fit", "IRLC paper Sec. IV-C: snap a switch into its socket on the Panda", "cartesian", "panda",
    (Option("latch_scale", "float", 1.0, "", "factor on the latch's spring and preload", low=0.0,
            flag="--scenario-option latch_scale"),), _snap, "irlc", 12,
))  # fmt: skip
SCENARIOS.add(ScenarioEntry(
    "joint-tracking", "DOB paper Sec. IV: 4 sinusoids per joint on the RA605, computed torque", "joint", "ra605",
    (
        Option("dob", "bool", True, "", "with the paper's disturbance observer", flag="--scenario-option dob"),
        Option("success_rms", "float", JOINT_SUCCESS_RMS_MRAD, "mrad", "success: RMS joint-error norm at most this",
               low=0.0, flag="--scenario-option success_rms"),  # fmt: skip
    ),
    _joint, "ctrl-ilc", 5,
))  # fmt: skip
SCENARIOS.seal()
