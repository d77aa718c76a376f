"""Sweep grids: the sweepable parameters of each scenario, their ranges, and ``NAME=START:STOP:COUNT`` parsing.

The papers' scenarios have their tables here (the columns of their ``results.csv``); any other registered
scenario (:data:`ilckit.scenarios.SCENARIOS`) sweeps its own numeric options and its law's, read from their
declarations.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from typing import NamedTuple

from ilckit.errors import ConfigError
from ilckit.learning.laws import LAWS
from ilckit.registry import Option
from ilckit.scenarios.registry import SCENARIOS as REGISTERED

IRLC_SCENARIOS = ("peg-in-hole", "snap-fit")
#: The papers' scenarios, whose parameter tables are written here.
PAPER_SCENARIOS = (*IRLC_SCENARIOS, "joint-tracking")
#: The most settings one sweep may have (a bigger grid is a typo or wants several sweeps).
MAX_SETTINGS = 10_000


class Parameter(NamedTuple):
    """A sweepable parameter: unit, meaning and the allowed range."""

    unit: str
    meaning: str
    low: float
    high: float = math.inf
    closed: bool = False  # low (and a finite high) included
    integer: bool = False
    high_closed: bool | None = None  # a finite high included (None: as ``closed``), as a declared Option's is

    def allowed(self) -> str:
        """The allowed range as text, e.g. '> 0' or 'an integer in 0..1'."""
        if self.integer:
            return (
                f"an integer in {self.low:g}..{self.high:g}" if self.high < math.inf else f"an integer >= {self.low:g}"
            )
        if self.high == math.inf:
            return f"{'>=' if self.closed else '>'} {self.low:g}" if self.low > -math.inf else "any number"
        if self.low == -math.inf:
            return f"{'<=' if self.high_included else '<'} {self.high:g}"
        return f"in {'[' if self.closed else '('}{self.low:g}, {self.high:g}{']' if self.high_included else ')'}"

    @property
    def high_included(self) -> bool:
        """Whether a finite ``high`` itself is allowed."""
        return self.closed if self.high_closed is None else self.high_closed


SEED = Parameter("", "plant seed (mismatch and noise)", 0, closed=True, integer=True)
IRLC_PARAMETERS = {
    "beta": Parameter("", "learning gain beta", 0.0),
    "R": Parameter("1/s", "R in translation (x, y, z)", 0.0),
    "R_rot": Parameter("1/s", "R in rotation (rx, ry, rz)", 0.0),
    "contact_threshold": Parameter("N", "contact-aware update above this force; 0 turns it off", 0.0, closed=True),
    "leak": Parameter("", "fraction of the offset removed per iteration in contact", 0.0, 1.0, closed=True),
    "stiffness": Parameter("N/m", "impedance K in translation (controller and law)", 0.0),
    "damping": Parameter("N s/m", "impedance D in translation (controller and law)", 0.0),
    "seed": SEED,
}
_PAPERS: dict[str, dict[str, Parameter]] = {
    "peg-in-hole": {**IRLC_PARAMETERS, "clearance": Parameter("mm", "radial clearance of the hole", 0.0, 10.0)},
    "snap-fit": IRLC_PARAMETERS,
    "joint-tracking": {
        "q_cutoff": Parameter("Hz", "robust-filter cut-off Q, every joint", 0.0, 500.0),
        "lead": Parameter("samples", "lead on the error", 0, 1, closed=True, integer=True),
        "seed": SEED,
    },
}


def _parameter(option: Option) -> Parameter:
    low = -math.inf if option.low is None else option.low
    high = math.inf if option.high is None else option.high
    return Parameter(option.unit, option.help, low, high, option.closed, option.kind == "int", high_closed=True)


def registered_parameters(scenario: str, method: str | None = None) -> dict[str, Parameter]:
    """A registered scenario's sweepable parameters: its numeric options, then its law's, and the seed.

    The law is ``method``, else the scenario's own.
    """
    entry = REGISTERED[scenario]
    out: dict[str, Parameter] = {}
    for option in (*entry.options, *LAWS[method or entry.method].options):
        if option.kind in ("float", "int") and option.name not in out:
            out[option.name] = _parameter(option)
    return {**out, "seed": SEED}


class _Parameters(Mapping[str, dict[str, Parameter]]):
    """Each scenario's sweepable parameters: the papers' tables, the others' declarations."""

    def __getitem__(self, scenario: str) -> dict[str, Parameter]:
        if scenario in _PAPERS:
            return _PAPERS[scenario]
        if scenario not in REGISTERED:
            raise KeyError(scenario)
        return registered_parameters(scenario)

    def __iter__(self) -> Iterator[str]:
        return iter(scenario_names())

    def __len__(self) -> int:
        return len(scenario_names())


#: Each scenario's sweepable parameters, by scenario name.
PARAMETERS: Mapping[str, dict[str, Parameter]] = _Parameters()


def parameters(scenario: str, method: str | None = None) -> dict[str, Parameter]:
    """The sweepable parameters of ``scenario`` learned with ``method`` (the papers': their tables)."""
    if scenario in _PAPERS:
        return _PAPERS[scenario]
    return registered_parameters(scenario, method)


def scenario_names() -> tuple[str, ...]:
    """Every scenario a sweep takes: the registered ones (the papers' first)."""
    return REGISTERED.names()


class Axis(NamedTuple):
    """One grid axis: a parameter name and its values."""

    name: str
    values: tuple[float, ...]


def parse_grid(items: Sequence[str], scenario: str, method: str | None = None) -> list[Axis]:
    """Axes from ``NAME=START:STOP:COUNT`` (inclusive linspace) or ``NAME=v1,v2,...`` items.

    Values are rounded to 12 significant digits (so they print and read back exactly).

    Raises:
        ConfigError: A malformed item, an unknown or repeated name, or a value out of range.
    """
    if scenario not in scenario_names():
        raise ConfigError(f"--scenario '{scenario}' is unknown; choose one of {', '.join(scenario_names())}")
    allowed = parameters(scenario, method)
    axes: list[Axis] = []
    for item in items:
        name, sep, spec = (part.strip() for part in item.partition("="))
        if not sep or not name or not spec:
            raise ConfigError(f"--grid '{item}': write NAME=START:STOP:COUNT or NAME=v1,v2,...; e.g. beta=0.2:1.5:8")
        if name not in allowed:
            raise ConfigError(
                f"--grid '{item}': scenario {scenario} has no parameter '{name}'; sweepable: {', '.join(allowed)}"
            )
        if any(axis.name == name for axis in axes):
            raise ConfigError(f"--grid names '{name}' twice; give each parameter once")
        parameter = allowed[name]
        values = [_checked(item, name, parameter, v) for v in _values(item, spec, parameter.integer)]
        if len(set(values)) != len(values):
            raise ConfigError(f"--grid '{item}' repeats a value; give each value once")
        axes.append(Axis(name, tuple(values)))
    if not axes:
        raise ConfigError("--grid is empty; give at least one NAME=START:STOP:COUNT")
    total = math.prod(len(axis.values) for axis in axes)
    if total > MAX_SETTINGS:
        sizes = " x ".join(str(len(axis.values)) for axis in axes)
        raise ConfigError(
            f"--grid has {total} settings ({sizes}); at most {MAX_SETTINGS}: split the sweep or coarsen it"
        )
    return axes


def _number(item: str, text: str, integer: bool = False) -> float:
    try:
        value = int(text) if integer and text.lstrip("+-").isdigit() else float(text)
    except ValueError:
        raise ConfigError(f"--grid '{item}': '{text}' is not a number") from None
    if not math.isfinite(value):
        raise ConfigError(f"--grid '{item}': '{text}' is not a finite number")
    return value


def _values(item: str, spec: str, integer: bool = False) -> list[float]:
    if ":" not in spec:
        values = [_number(item, v.strip(), integer) for v in spec.split(",")]
        if len(values) > MAX_SETTINGS:
            raise ConfigError(f"--grid '{item}': {len(values)} values; at most {MAX_SETTINGS} settings in a sweep")
        return values
    parts = spec.split(":")
    if len(parts) != 3:
        raise ConfigError(f"--grid '{item}': a range is START:STOP:COUNT, e.g. beta=0.2:1.5:8")
    start, stop = _number(item, parts[0]), _number(item, parts[1])
    try:
        count = int(parts[2])
    except ValueError:
        count = 0
    if count < 1:
        raise ConfigError(f"--grid '{item}': COUNT '{parts[2]}' must be an integer >= 1")
    if count > MAX_SETTINGS:
        raise ConfigError(f"--grid '{item}': COUNT {count}; at most {MAX_SETTINGS} settings in a sweep")
    if count == 1 and start != stop:
        raise ConfigError(f"--grid '{item}': COUNT 1 needs START == STOP; give COUNT >= 2 or one value")
    step = (stop - start) / (count - 1) if count > 1 else 0.0
    return [start + i * step if i < count - 1 else stop for i in range(count)]


def _checked(item: str, name: str, parameter: Parameter, value: float) -> float:
    if not isinstance(value, int):  # integers (seeds) stay exact; floats print and read back exactly
        value = float(f"{value:.12g}")
    if parameter.integer:
        if value != round(value):
            raise ConfigError(f"--grid '{item}': {name} = {value:g} must be {parameter.allowed()}")
        value = int(round(value))
    above = value >= parameter.low if parameter.closed or parameter.integer else value > parameter.low
    below = value <= parameter.high if parameter.high_included or parameter.integer else value < parameter.high
    if not (above and below):
        raise ConfigError(f"--grid '{item}': {name} = {value:g} is out of range; {name} must be {parameter.allowed()}")
    return value


def option_flag(name: str) -> str:
    """The command-line flag of a fixed option, for messages."""
    return "--success-rms" if name == "success_rms_mrad" else f"--{name.replace('_', '-')}"
