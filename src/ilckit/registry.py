"""Registries: one entry per law, scenario, robot, plant, controller or log format, declared once.

A :class:`Registry` maps a name to an entry (a frozen dataclass with at least ``name`` and
``description``). Entries come from the package that owns them, registered where they are
defined, and from other installed packages through entry points (group ``ilckit.laws``,
``ilckit.scenarios``, ...): an entry point names an entry, or a function that returns one or a
list of them. Entry points load on the first lookup, so an import of ilckit stays cheap.

An entry's options are :class:`Option` s: name, type, unit, default, range and help, declared
once; the command line's flags and choices, ``--scenario-option``, ``run.toml``'s keys, a
registered law's ``init-config`` template and a registered scenario's sweep axes are read from
them. The module needs the standard library and numpy alone.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import math
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping
from typing import Generic, TypeVar

import numpy as np

from ilckit.errors import ConfigError

T = TypeVar("T")

#: The kinds of value an option takes.
KINDS = ("float", "int", "str", "bool", "per_dof")


@dataclasses.dataclass(frozen=True)
class Option:
    """One setting of a registered thing, declared once.

    Attributes:
        name: The key in ``run.toml`` (and a gains file); also the Python keyword unless ``argument``.
        kind: ``float``, ``int``, ``str``, ``bool`` or ``per_dof`` (1 or n numbers, one per DOF).
        default: The value when not given (None: not set, the thing's own rule applies; see ``help``).
        unit: The SI unit of the value ('' if none).
        help: One line for ``--help`` and the templates.
        choices: The values a ``str`` option takes, if limited.
        flag: The command-line flag (default ``--`` + name with hyphens).
        argument: The constructor's keyword, if it differs from ``name``.
        optional: ``none`` switches it off (a ``float``'s value is then None, a ``per_dof``'s ``"none"``).
        low: The smallest value allowed (each value of a ``per_dof``), or None.
        high: The largest, or None.
        closed: ``low`` itself is allowed (``high`` always is).
    """

    name: str
    kind: str
    default: object = None
    unit: str = ""
    help: str = ""
    choices: tuple[str, ...] | None = None
    flag: str | None = None
    argument: str | None = None
    optional: bool = False
    low: float | None = None
    high: float | None = None
    closed: bool = False

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"option {self.name}: kind {self.kind!r} is not one of {KINDS}")

    @property
    def cli_flag(self) -> str:
        """The command-line flag."""
        return self.flag or "--" + self.name.replace("_", "-")

    @property
    def label(self) -> str:
        """How a message names it: its key, and its flag where that differs (``R (--R)``, ``beta (--beta)``)."""
        return f"{self.name} ({self.cli_flag})"

    @property
    def keyword(self) -> str:
        """The constructor's keyword."""
        return self.argument or self.name

    def describe(self) -> str:
        """``help [unit] (default ...)`` for ``--help``."""
        unit = f" [{self.unit}]" if self.unit else ""
        bounds = f", {self.allowed()}" if self.allowed() else ""
        default = "" if self.default is None else f" (default {_show(self.default)})"
        return f"{self.help}{unit}{bounds}{default}"

    def parse(self, text: str) -> object:
        """A command-line string as this option's value, checked for its kind.

        A ``per_dof`` value is the list of its comma-separated numbers; :meth:`coerce` checks their count.
        """
        if self.optional and str(text).lower() == "none":
            return "none" if self.kind == "per_dof" else None
        if self.kind == "str":
            return self.coerce(text, 1)
        if self.kind == "bool":
            return self.coerce({"true": True, "false": False}.get(str(text).lower(), text), 1)
        try:
            values = [float(v) for v in str(text).split(",")]
        except ValueError:
            what = "comma-separated numbers, " + self._what(0) if self.kind == "per_dof" else self._what(0)
            raise ConfigError(f"{self.cli_flag} {text!r}: give {what}") from None
        if self.kind == "per_dof":  # its count and values: checked once n is known (coerce, or the owner's checks)
            return values
        if len(values) != 1 or (self.kind == "int" and not values[0].is_integer()):
            raise ConfigError(f"{self.cli_flag} {text!r}: give {self._what(0)}")
        try:
            return self.coerce(int(values[0]) if self.kind == "int" else values[0], 1)
        except ConfigError:
            raise ConfigError(f"{self.cli_flag} {text!r}: give {self._what(0)}") from None

    def coerce(self, value: object, n: int) -> object:
        """A value from Python or TOML checked against the kind (``per_dof``: a tuple of ``n`` floats).

        Raises:
            ConfigError: A value of the wrong kind, naming the option and what it takes.
        """
        if value is None:
            return None
        if self.optional and isinstance(value, str) and value.lower() == "none":
            return "none" if self.kind == "per_dof" else None
        bad = f"{self.label} = {value!r}: give "
        if self.kind == "per_dof":
            items = list(value) if isinstance(value, list | tuple | np.ndarray) else [value]
            if any(isinstance(v, bool) or not isinstance(v, int | float | np.floating | np.integer) for v in items):
                raise ConfigError(bad + self._what(n))
            array = np.array(items, dtype=float)
            if array.size == 1:
                array = np.full(n, array[0])
            if array.shape != (n,) or not np.all(np.isfinite(array)) or not all(self._inside(v) for v in array):
                raise ConfigError(bad + self._what(n))
            return tuple(float(v) for v in array)
        if self.kind in ("float", "int"):
            kinds = int | np.integer if self.kind == "int" else int | float | np.floating | np.integer
            if isinstance(value, bool) or not isinstance(value, kinds) or not math.isfinite(float(value)):
                raise ConfigError(bad + self._what(n))
            if not self._inside(float(value)):
                raise ConfigError(bad + self._what(n))
            return int(value) if self.kind == "int" else float(value)
        if self.kind == "bool":
            if not isinstance(value, bool):
                raise ConfigError(bad + "true or false")
            return value
        if not isinstance(value, str) or (self.choices is not None and value not in self.choices):
            raise ConfigError(bad + self._what(n))
        return value

    def check_kind(self, value: object) -> None:
        """Refuse a value of the wrong kind (a string for a number, a number for a flag).

        Its count and range are the owner's to check (whose messages say more: ``stiffness K[3] = nan``).

        Raises:
            ConfigError: Naming the option and what it takes.
        """
        number = (int, float, np.floating, np.integer)
        sequence = isinstance(value, list | tuple | np.ndarray)
        items = list(np.ravel(value)) if self.kind == "per_dof" and sequence else [value]
        if self.kind in ("per_dof", "float", "int"):
            ok = all(isinstance(v, number) and not isinstance(v, bool) for v in items)
        elif self.kind == "bool":
            ok = isinstance(value, bool)
        else:
            ok = isinstance(value, str)
        if not ok:
            what = "true or false" if self.kind == "bool" else "a string" if self.kind == "str" else self._what(0)
            raise ConfigError(f"{self.label} = {value!r}: give {what}")

    def _inside(self, value: float) -> bool:
        low_ok = self.low is None or (value >= self.low if self.closed else value > self.low)
        return low_ok and (self.high is None or value <= self.high)

    def allowed(self) -> str:
        """The range as text ('> 0', 'in [0, 1]'), '' if unbounded."""
        if self.low is None and self.high is None:
            return ""
        if self.high is None:
            return f"{'>=' if self.closed else '>'} {self.low:g}"
        if self.low is None:
            return f"<= {self.high:g}"
        return f"in {'[' if self.closed else '('}{self.low:g}, {self.high:g}]"

    def _what(self, n: int) -> str:
        unit = f" [{self.unit}]" if self.unit else ""
        bounds = f" {self.allowed()}" if self.allowed() else ""
        if self.kind == "per_dof":
            return f"1 or {n or 'n (one per DOF)'} finite numbers{bounds}{unit}"
        if self.kind == "float":
            return f"one finite number{bounds}{unit}"
        if self.kind == "int":
            return f"one integer{bounds}{unit}"
        return f"one of {', '.join(self.choices)}" if self.choices else "a string"


def _show(value: object) -> str:
    if isinstance(value, tuple | list):
        return ", ".join(_show(v) for v in value)
    return f"{value:g}" if isinstance(value, float) else str(value)


def by_flag(entries: Iterable[object]) -> dict[str, list[tuple[str, Option]]]:
    """The options of ``entries`` (each with ``name`` and ``options``) by flag: flag -> [(entry, option), ...].

    One flag serves every entry that declares it (``--lead`` for the laws that take a lead).
    """
    flags: dict[str, list[tuple[str, Option]]] = {}
    for entry in entries:
        for option in entry.options:  # type: ignore[attr-defined]
            flags.setdefault(option.cli_flag, []).append((entry.name, option))  # type: ignore[attr-defined]
    return flags


def flag_help(owners: list[tuple[str, Option]], where: str | None = None) -> str:
    """``--help`` of a flag its ``owners`` share: who takes it (``where``, else their names) and what it is."""
    option = owners[0][1]
    if len({o.describe() for _, o in owners}) == 1:
        text = f"{where or ', '.join(name for name, _ in owners)}: {option.describe()}"
    else:
        text = "; ".join(f"{name}: {o.describe()}" for name, o in owners)
    return text.replace("%", "%%")  # argparse formats help with %


def resolve(options: tuple[Option, ...], given: Mapping[str, object], n: int, where: str) -> dict[str, object]:
    """``given`` (by option name or keyword) checked against ``options``: keyword -> value, defaults filled.

    Raises:
        ConfigError: A key no option declares, or a value of the wrong kind.
    """
    by_key = {o.name: o for o in options} | {o.keyword: o for o in options}
    unknown = sorted(k for k in given if k not in by_key)
    if unknown:
        allowed = ", ".join(o.name for o in options) or "none"
        raise ConfigError(f"{where}: unknown option(s) {', '.join(unknown)}; allowed: {allowed}")
    out = {o.keyword: o.coerce(o.default, n) for o in options}
    for key, value in given.items():
        option = by_key[key]
        try:
            out[option.keyword] = option.coerce(value, n)
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None
    return out


class Registry(Generic[T]):
    """Entries by name, from their packages and from entry points of ``group``.

    Args:
        what: What an entry is, for messages (``law``, ``scenario``).
        group: The entry-point group other packages register into (``ilckit.laws``).
    """

    def __init__(self, what: str, group: str) -> None:
        self.what, self.group = what, group
        self._entries: dict[str, T] = {}
        self._aliases: dict[str, str] = {}
        self._loaded = False
        self._own: set[str] = set()  # ilckit's own entries (:meth:`seal`)
        self._plugins: set[str] = set()  # those of entry points

    def add(self, entry: T, *, aliases: tuple[str, ...] = (), replace: bool = False) -> T:
        """Register ``entry`` under its ``name`` (and ``aliases``); returns it.

        Raises:
            ValueError: The name is taken and ``replace`` is False.
        """
        name = str(entry.name)  # type: ignore[attr-defined]
        if name in self._entries and not replace:
            raise ValueError(f"{self.what} {name!r} is registered already")
        self._entries[name] = entry
        self._aliases.update({alias: name for alias in aliases})
        return entry

    def seal(self) -> None:
        """Mark the entries so far as ilckit's own (the owning module calls it once it has registered them)."""
        self._own = set(self._entries)

    def added(self) -> list[T]:
        """The entries registered at run time (neither ilckit's own nor a plug-in's): what a worker process lacks."""
        return [e for n, e in self._entries.items() if n not in self._own and n not in self._plugins]

    def remove(self, name: str) -> None:
        """Unregister ``name`` (a test's toy entry)."""
        self._entries.pop(name, None)
        self._aliases = {a: n for a, n in self._aliases.items() if n != name}

    def canonical(self, name: str) -> str:
        """The registered name of ``name`` (an alias resolved).

        Raises:
            ConfigError: An unknown name, listing the registered ones.
        """
        self._load_plugins()
        name = self._aliases.get(name, name)
        if name not in self._entries:
            raise ConfigError(f"{self.what} {name!r} is unknown; choose one of {', '.join(self.names())}")
        return name

    def __getitem__(self, name: str) -> T:
        return self._entries[self.canonical(name)]

    def __contains__(self, name: object) -> bool:
        self._load_plugins()
        return name in self._entries or name in self._aliases

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def names(self, where: Callable[[T], bool] | None = None, *, aliases: bool = False) -> tuple[str, ...]:
        """The registered names (those ``where`` accepts), in registration order; aliases last if asked."""
        self._load_plugins()
        names = [n for n, e in self._entries.items() if where is None or where(e)]
        if aliases:
            names += [a for a, n in self._aliases.items() if n in names]
        return tuple(names)

    def entries(self) -> list[T]:
        """Every entry, in registration order."""
        self._load_plugins()
        return list(self._entries.values())

    def _load_plugins(self) -> None:
        if self._loaded:
            return
        self._loaded = True
        for point in importlib.metadata.entry_points(group=self.group):
            try:
                loaded = point.load()
                made = loaded() if callable(loaded) and not hasattr(loaded, "name") else loaded
                for entry in made if isinstance(made, list | tuple) else [made]:
                    if getattr(entry, "name", None) in self._entries:
                        warnings.warn(
                            f"{self.group} entry point {point.name!r}: {self.what} {entry.name!r} is ilckit's own; "
                            "the plug-in's is not used (give it another name)", stacklevel=2,
                        )  # fmt: skip
                        continue
                    self.add(entry)
                    self._plugins.add(str(entry.name))
            except Exception as exc:  # a broken plug-in is named, and the built-in entries still work
                warnings.warn(f"{self.group} entry point {point.name!r} could not load: {exc}", stacklevel=2)
