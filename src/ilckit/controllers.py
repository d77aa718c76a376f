"""The controllers by name: one entry each, the names every command, scenario and sweep takes.

``impedance`` is the IRLC paper's eq. (8); the three Franka profiles are franka_example_controllers'
Cartesian impedance example as each stack ships it (:mod:`ilckit.franka`);
``computed-torque`` is the DOB paper's eqs. (2), (4). ``franka-example`` is ``franka_ros``'s
earlier name.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

from ilckit.errors import ConfigError
from ilckit.franka import ALIASES, PROFILES, STREAM_WARNING
from ilckit.registry import Option, by_flag

if TYPE_CHECKING:  # the registry itself loads no robot model: the command line reads its names
    from ilckit.control.base import Controller
    from ilckit.model import NominalModel


@dataclasses.dataclass(frozen=True)
class ControllerEntry:
    """One controller a run can name.

    Attributes:
        name: What ``--controller`` takes.
        description: One line.
        space: ``cartesian`` (follows a pose reference) or ``joint``.
        profile: The Franka profile it runs, or None.
        options: Its settings (a run's ``gains``, the command line's flags), declared once.
    """

    name: str
    description: str
    space: str
    profile: str | None = None
    options: tuple[Option, ...] = ()


_K = Option("stiffness", "per_dof", None, "N/m, N m/rad", "impedance K diagonal, 1 or 6 values")
_D = Option("damping", "per_dof", None, "N s/m, N m s/rad", "impedance D diagonal, 1 or 6 values")
IMPEDANCE_OPTIONS = (
    dataclasses.replace(_K, help="impedance K diagonal, 1 or 6 values (default the paper's 150 / 15)"),
    dataclasses.replace(_D, help="impedance D diagonal, 1 or 6 values (default the paper's 50 / 10)"),
)
#: A Franka profile's fields a run may change (:class:`~ilckit.control.franka_example.FrankaExampleImpedance`).
PROFILE_OPTIONS = (
    dataclasses.replace(_K, help="impedance K diagonal, 1 or 6 values (default the stack's published)"),
    dataclasses.replace(_D, help="impedance D diagonal, 1 or 6 values (default 2 sqrt(K), as the stack sets it)"),
    Option("nullspace_stiffness", "float", None, "N m/rad", "nullspace stiffness (franka_ros 0.5, franka_ros2 20)"),
    Option("filter_params", "float", None, "", "filter of pose and gains per period, (0, 1] (0.005)"),
    Option(
        "delta_tau_max", "float", None, "N m", "the controller's torque change per period (franka_ros 1; ros2 none)"
    ),
    Option("stream_hz", "float", None, "Hz", "rate at which the streamed reference reaches the controller (jazzy 500)"),
)
COMPUTED_TORQUE_OPTIONS = (
    Option("bandwidth", "per_dof", None, "rad/s", "natural frequencies of the PD (default the paper's; a URDF arm 30)"),
    Option("dob", "bool", None, "", "add the disturbance observer"),
    Option("dob_cutoff", "per_dof", None, "Hz", "the observer's cut-offs (default the paper's)"),
)


CONTROLLERS: dict[str, ControllerEntry] = {
    "impedance": ControllerEntry(
        "impedance", "the IRLC paper's Cartesian impedance, eq. (8)", "cartesian", options=IMPEDANCE_OPTIONS
    ),
    **{
        name: ControllerEntry(name, profile.description, "cartesian", name, PROFILE_OPTIONS)
        for name, profile in PROFILES.items()
    },
    "computed-torque": ControllerEntry(
        "computed-torque",
        "the DOB paper's computed torque + PD, eqs. (2), (4) (with --dob its observer)",
        "joint",
        options=COMPUTED_TORQUE_OPTIONS,
    ),
}


def canonical(name: str) -> str:
    """The registered name of ``name`` (an alias resolved).

    Raises:
        ConfigError: An unknown controller.
    """
    name = ALIASES.get(name, name)
    if name not in CONTROLLERS:
        raise ConfigError(f"controller {name!r} is unknown; choose one of {', '.join(choices())}")
    return name


def choices() -> tuple[str, ...]:
    """Every name ``--controller`` takes, aliases last."""
    return (*CONTROLLERS, *ALIASES)


def cartesian_names() -> tuple[str, ...]:
    """The controllers that follow a Cartesian reference, aliases included."""
    return tuple(n for n in choices() if CONTROLLERS[canonical(n)].space == "cartesian")


def franka_names() -> tuple[str, ...]:
    """The Franka profiles, aliases included."""
    return tuple(n for n in choices() if CONTROLLERS[canonical(n)].profile is not None)


def option_flags() -> dict[str, list[tuple[str, Option]]]:
    """Every controller option by its flag: flag -> [(controller, option), ...]."""
    return by_flag(CONTROLLERS.values())


def stream_warning(name: str) -> str | None:
    """The one-line warning for a controller that does not follow a streamed reference, else None."""
    entry = CONTROLLERS[canonical(name)]
    return STREAM_WARNING if entry.profile is not None and PROFILES[entry.profile].demo_motion else None


def cartesian_controller(
    name: str, model: NominalModel, stiffness: object = None, damping: object = None, *, dt: float = 1e-3,
    **options: object,
) -> Controller:  # fmt: skip
    """A Cartesian controller by name; ``stiffness``/``damping`` None: its own defaults (the paper's, a profile's).

    ``options``: a Franka profile's fields (:class:`~ilckit.control.franka_example.FrankaExampleImpedance`).

    Raises:
        ConfigError: An unknown or joint-space controller, or options the controller does not take.
    """
    from ilckit.control.franka_example import FrankaExampleImpedance
    from ilckit.control.impedance import CartesianImpedance

    entry = CONTROLLERS[canonical(name)]
    if entry.space != "cartesian":
        raise ConfigError(
            f"controller {name!r} follows a joint reference; choose one of {', '.join(cartesian_names())}"
        )
    kw: dict[str, object] = {k: v for k, v in (("stiffness", stiffness), ("damping", damping)) if v is not None}
    if entry.profile is None:
        if options:
            raise ConfigError(f"{', '.join(sorted(options))} apply to a Franka profile, not to controller {name!r}")
        return CartesianImpedance(model, dt=dt, **kw)  # type: ignore[arg-type]
    return FrankaExampleImpedance(model, profile=entry.profile, dt=dt, **kw, **options)
