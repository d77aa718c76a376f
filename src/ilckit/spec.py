"""The run specification: one typed object that names everything a run is built from.

A :class:`RunSpec` names the robot, its plant and seed, the controller and its gains, the
reference or the scenario, the learning law and its settings, the duration and the stop
rules. :func:`ilckit.assembly.build` turns it into the objects of a run; the command line
only turns flags into a spec; every run directory keeps its spec as ``run.toml``, and
``ilckit learn --spec run.toml`` reruns it.

This module is plain data (the standard library, ``tomli_w`` to write TOML): reading a spec
loads no robot model and no simulator.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import tomli_w

from ilckit.errors import ConfigError
from ilckit.io.outputs import write_whole
from ilckit.validate import read_toml

#: The file a run directory keeps its spec in.
SPEC_FILE = "run.toml"
#: Trials of a run without a scenario unless it says.
DEFAULT_ITERATIONS = 6
#: The plants a spec names besides a calibrated plant's name or a plant file.
PLANT_KINDS = ("typical", "nominal")


@dataclasses.dataclass
class RunSpec:
    """Everything a run is built from.

    Attributes:
        robot: ``panda``, ``panda7``, ``ra605`` (``ilckit robots``) or a URDF file's path (None: ``panda``,
            or the scenario's robot).
        urdf: A URDF robot's options: ``ee_frame``, ``lock`` (joint -> position [rad]), ``keep``,
            ``package_dirs`` (name -> folder), ``inertials`` (a TOML file), ``q_home`` [rad], ``tau_max`` [N m].
        plant: The simulated robot: a named plant of the robot (``calibrated``, ``estimate``), a plant
            JSON file, ``typical`` (the robot's typical mismatch) or ``nominal`` (the model itself);
            None: the robot's default (its calibrated plant where it has one, else ``typical``).
        seed: Seed of the mismatch draw and of the noise.
        dt: Control period [s].
        substeps: Physics steps per control period (None: the scenario's or 1).
        controller: A name of ``ilckit.controllers`` (None: the robot's or the scenario's default).
        gains: The controller's settings: ``stiffness``, ``damping`` [N/m, N m/rad; N s/m, N m s/rad],
            ``bandwidth`` [rad/s], ``dob`` (bool), ``dob_cutoff`` [Hz], a Franka profile's fields.
        reference: A built-in reference (``point-to-point``, ``sinusoids``) or a CSV file; or None.
        scenario: A registered scenario (``ilckit.scenarios.SCENARIOS``); excludes ``reference``.
        scenario_options: The scenario's options.
        duration: Trial length [s] (None: the reference's or the scenario's default).
        method: A learning law of ``ilckit.learning.LAWS`` (None: simulate only).
        law: The law's options, by the names ``ilckit learn --help`` lists (``beta``, ``R``, ...).
        iterations: Trials at most (None: the scenario's, else :data:`DEFAULT_ITERATIONS`).
        tolerance: Stop once the RMS error norm falls below this [m or rad].
        divergence_factor: Stop when the error norm grows this much over its best.
        stop_step: Stop when a reference step exceeds this per DOF [m, rad].
        stop_on_success: Stop at the scenario's first success.
        stop_at_reflex: A Franka: end a trial where its collision reflex would stop it.
        max_contact_force: Stop (as diverged) once a trial's peak contact force exceeds this [N].
    """

    robot: str | None = None
    urdf: dict[str, Any] = dataclasses.field(default_factory=dict)
    plant: str | None = None
    seed: int = 0
    dt: float = 1e-3
    substeps: int | None = None
    controller: str | None = None
    gains: dict[str, Any] = dataclasses.field(default_factory=dict)
    reference: str | None = None
    scenario: str | None = None
    scenario_options: dict[str, Any] = dataclasses.field(default_factory=dict)
    duration: float | None = None
    method: str | None = None
    law: dict[str, Any] = dataclasses.field(default_factory=dict)
    iterations: int | None = None
    tolerance: float | None = None
    divergence_factor: float = 3.0
    stop_step: tuple[float, ...] | None = None
    stop_on_success: bool = False
    stop_at_reflex: bool = False
    max_contact_force: float | None = None

    def __post_init__(self) -> None:
        _check_types(self)
        if not (isinstance(self.dt, int | float) and math.isfinite(self.dt) and self.dt > 0):
            raise ConfigError(f"--dt {self.dt}: the sample period must be > 0 [s], e.g. 0.001")
        if self.duration is not None and not (math.isfinite(self.duration) and self.duration > 0):
            raise ConfigError(f"--duration {self.duration}: must be > 0 [s]")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f"--seed {self.seed}: must be an integer >= 0")
        if self.iterations is not None and self.iterations < 1:
            raise ConfigError(f"--iterations {self.iterations}: run at least 1 trial")
        if not self.divergence_factor > 1:
            raise ConfigError(f"--divergence-factor {self.divergence_factor}: must be > 1")
        if self.scenario is not None and self.reference is not None:
            raise ConfigError(f"--scenario {self.scenario} and --reference {self.reference}: give one, not both")
        if self.stop_step is not None:
            self.stop_step = tuple(float(v) for v in self.stop_step)

    def to_dict(self) -> dict[str, Any]:
        """The spec as TOML-ready data: what is None or empty is left out (TOML has no null)."""
        out: dict[str, Any] = {}
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if value is None or value == {} or value == ():
                continue
            out[field.name] = _plain(value)
        return out

    def to_toml(self, note: str = "") -> str:
        """The spec as TOML (``run.toml``); ``note``: a comment line on what the spec does not hold."""
        head = "# ilckit run specification: ilckit learn --spec run.toml reruns this run\n"
        if note:
            head += f"# {note}\n"
        return head + tomli_w.dumps(self.to_dict())

    def write(self, folder: Path, note: str = "") -> Path:
        """Write ``folder/run.toml`` whole (a kill leaves the earlier file or none)."""
        path = Path(folder) / SPEC_FILE
        write_whole(path, self.to_toml(note))
        return path

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "spec") -> RunSpec:
        """A spec from :meth:`to_dict`'s data.

        Raises:
            ConfigError: An unknown key or a value of the wrong type, naming it.
        """
        fields = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - fields)
        if unknown:
            raise ConfigError(f"{where}: unknown key(s) {', '.join(unknown)}; allowed: {', '.join(sorted(fields))}")
        try:
            return cls(**data)
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None

    @classmethod
    def load(cls, path: str | Path) -> RunSpec:
        """The spec of a ``run.toml`` (or of the run directory that holds one).

        Raises:
            ConfigError: Missing, not TOML, or not a spec.
        """
        file = Path(path) / SPEC_FILE if Path(path).is_dir() else Path(path)
        data = read_toml(file, "--spec", "give a run's run.toml or its folder")
        return cls.from_dict(data, f"--spec '{path}'")

    def replace(self, **changes: Any) -> RunSpec:
        """A copy with ``changes``."""
        return dataclasses.replace(self, **changes)


#: Each field's kind, for a spec read from a file: its flag names it in a message.
_KINDS = {
    "robot": "str", "plant": "str", "controller": "str", "reference": "str", "scenario": "str", "method": "str",
    "seed": "int", "iterations": "int", "substeps": "int", "dt": "float", "duration": "float", "tolerance": "float",
    "divergence_factor": "float", "max_contact_force": "float", "stop_on_success": "bool", "stop_at_reflex": "bool",
    "urdf": "table", "gains": "table", "scenario_options": "table", "law": "table", "stop_step": "numbers",
}  # fmt: skip


def _check_types(spec: RunSpec) -> None:
    """Refuse a field of the wrong type (a hand-edited run.toml), naming it and its flag."""
    for name, kind in _KINDS.items():
        value = getattr(spec, name)
        if value is None and kind not in ("bool", "table"):
            continue
        ok = {
            "str": isinstance(value, str),
            "int": isinstance(value, int) and not isinstance(value, bool),
            "float": isinstance(value, int | float) and not isinstance(value, bool),
            "bool": isinstance(value, bool),
            "table": isinstance(value, dict),
            "numbers": isinstance(value, list | tuple)
            and all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in value),
        }[kind]
        if not ok:
            what = {"str": "a string", "int": "an integer", "float": "a number", "bool": "true or false",
                    "table": "a [table]", "numbers": "a list of finite numbers"}[kind]  # fmt: skip
            flag = "--" + name.replace("_", "-")
            raise ConfigError(f"{name} ({flag}) = {value!r}: give {what}")


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items() if v is not None}
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    return value
