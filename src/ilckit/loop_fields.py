"""What the compiled loop reads of an object, declared once by its class.

A plant, its sensors, a controller and an observer each declare, as ``LOOP_FIELDS``, the fields
the compiled loop (``ilckit._loop``) reads of them: name, kind and shape. Their ``loop_state()``
gives the values by the same names. :mod:`ilckit.native` checks the values against the
declaration and hands both to the extension, whose binding (``_native/module.cpp``) checks
every array's dtype, layout and shape against the declared shape generically; the loop
(``_native/loop.cpp``) reads each field by name once, before the first sample, and refuses a
trial in which a declared field was not read or an undeclared one was asked for. So a new
parameter of a controller is its Python class (the declaration, the value) and ``loop.cpp``
(its use): ``docs/architecture.md``.

Shapes are tuples of sizes: an int, ``"n"`` (the robot's joints), ``"nv"`` (the MuJoCo model's
degrees of freedom, a scene's included), ``"N"`` as the first size (at least one row per sample
of the trial), ``"*"`` as the first size (any number of rows) or ``"1|N"`` (one row, or one per
sample). Plain data: no numpy, no simulator.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Kind = Literal["in", "out", "number", "flag", "integer", "group"]
KINDS: tuple[str, ...] = ("in", "out", "number", "flag", "integer", "group")
ROW_SIZES: tuple[str, ...] = ("N", "*", "1|N")  # sizes allowed first only


@dataclass(frozen=True)
class Field:
    """One field the compiled loop reads.

    An array it reads (``in``) or writes (``out``), a number, a flag, an integer, or a group of
    fields (another object's, e.g. a controller's observer).

    ``optional``: the value may be None (the loop then runs without it: no noise, no wrench).
    ``of``: a group's class, whose own ``LOOP_FIELDS`` declare the group's fields.
    """

    name: str
    kind: Kind
    shape: tuple[int | str, ...] = ()
    optional: bool = False
    of: type | None = None
    help: str = ""

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"loop field {self.name!r}: kind {self.kind!r} is not one of {KINDS}")
        arrays = self.kind in ("in", "out")
        if arrays != bool(self.shape):
            raise ValueError(f"loop field {self.name!r}: an array has a shape, a {self.kind} has none")
        for i, size in enumerate(self.shape):
            allowed = isinstance(size, int) and size > 0 or size in ("n", "nv") or (i == 0 and size in ROW_SIZES)
            if not allowed:
                raise ValueError(f"loop field {self.name!r}: size {size!r} at axis {i} is not allowed")
        if (self.kind == "group") != (self.of is not None):
            raise ValueError(f"loop field {self.name!r}: a group, and only a group, has a class of its own (of=)")

    @property
    def fields(self) -> tuple[Field, ...]:
        """A group's fields: its class's ``LOOP_FIELDS``."""
        return tuple(getattr(self.of, "LOOP_FIELDS", ()))


def read(name: str, *shape: int | str, optional: bool = False, help: str = "") -> Field:
    """An array the loop reads (float64, C order)."""
    return Field(name, "in", tuple(shape), optional, help=help)


def written(name: str, *shape: int | str, optional: bool = False, help: str = "") -> Field:
    """An array the loop writes (its owner's own, float64, C order, writable)."""
    return Field(name, "out", tuple(shape), optional, help=help)


def number(name: str, help: str = "") -> Field:
    """A float the loop reads."""
    return Field(name, "number", help=help)


def flag(name: str, help: str = "") -> Field:
    """A bool the loop reads."""
    return Field(name, "flag", help=help)


def integer(name: str, help: str = "") -> Field:
    """An int the loop reads."""
    return Field(name, "integer", help=help)


def group(name: str, of: type, *, optional: bool = False, help: str = "") -> Field:
    """Another object's fields, as its class ``of`` declares them (its ``loop_state()``).

    E.g. a controller's observer; None if optional and absent.
    """
    return Field(name, "group", (), optional, of, help=help)


def names(fields: tuple[Field, ...]) -> tuple[str, ...]:
    """The declared names, in order."""
    return tuple(f.name for f in fields)
