"""A plant of a built-in robot as data: :class:`PlantSpec` (the named plants are in :mod:`ilckit.sim.plants`)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from ilckit.errors import ConfigError
from ilckit.robots import with_named_plants
from ilckit.robots.panda import GAZ_FRICTION, GAZ_LINEAR_FRICTION
from ilckit.robots.panda import LINKS as PANDA_LINKS
from ilckit.robots.ra605 import LINKS as RA605_LINKS
from ilckit.sim.mismatch import Mismatch, link_scales


@dataclasses.dataclass(frozen=True)
class PlantSpec:
    """One named plant of a built-in robot; :meth:`mismatch` draws its seeded parts.

    Attributes:
        robot: ``panda`` or ``ra605``.
        name: The plant's name.
        armature: Rotor inertia per joint as the plant presents it [kg m^2], (n,).
        mass_spread: Link masses and inertias drawn uniformly within +-this factor.
        armature_spread: Rotor inertia drawn within +-this factor (RA605).
        sigmoid_scale: Panda: Gaz et al.'s sigmoid joint friction with phi1 times this, one
            factor or one per joint (None for no sigmoid friction).
        viscous: Plant viscous joint friction [N m s/rad], (n,), or None.
        coulomb: Plant Coulomb joint friction [N m], (n,), or None.
        friction_spread: Viscous and Coulomb friction drawn within +-this factor.
        nominal_friction: The friction estimate F0 a computed-torque controller knows, as
            (viscous, coulomb) per joint, or None for none.
        torque_noise: Standard deviation of the non-repetitive joint-torque noise [N m].
        noise_bandwidth: Its first-order cut-off [Hz], one or one per joint (None: white per control period).
        calibrated_on: The measurement the plant was calibrated on ('' for an estimate).
        notes: Where the values come from.
    """

    robot: str
    name: str
    armature: tuple[float, ...]
    mass_spread: float = 0.1
    armature_spread: float = 0.0
    sigmoid_scale: float | tuple[float, ...] | None = None
    viscous: tuple[float, ...] | None = None
    coulomb: tuple[float, ...] | None = None
    friction_spread: float = 0.0
    nominal_friction: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    torque_noise: float | tuple[float, ...] = 0.0
    noise_bandwidth: float | tuple[float, ...] | None = None
    calibrated_on: str = ""
    notes: str = ""

    def __post_init__(self) -> None:
        if self.robot not in with_named_plants():
            names = " or ".join(with_named_plants())
            raise ConfigError(f"plant '{self.name}': robot '{self.robot}' has no named plants; use {names}")
        n = 6
        for field, one, unit in (
            ("armature", False, "kg m^2"), ("viscous", False, "N m s/rad"), ("coulomb", False, "N m"),
            ("sigmoid_scale", True, "-"), ("torque_noise", True, "N m"),
        ):  # fmt: skip
            if getattr(self, field) is not None:
                object.__setattr__(self, field, self._joint_values(field, getattr(self, field), n, one, unit))
        if self.noise_bandwidth is not None:
            band = self._joint_values("noise_bandwidth", self.noise_bandwidth, n, True, "Hz")
            if np.any(np.asarray(band) == 0):
                raise ConfigError(
                    f"plant '{self.name}': noise_bandwidth needs cut-offs > 0 [Hz] (None for white noise)"
                )
            object.__setattr__(self, "noise_bandwidth", band)
        for field in ("mass_spread", "armature_spread", "friction_spread"):
            value = getattr(self, field)
            if not (np.isfinite(value) and 0 <= value < 1):
                raise ConfigError(f"plant '{self.name}': {field} = {value}; give a factor in [0, 1)")
        if self.nominal_friction is not None:
            if len(self.nominal_friction) != 2:
                raise ConfigError(f"plant '{self.name}': nominal_friction is (viscous, coulomb), {n} values >= 0 each")
            pair = tuple(
                self._joint_values("nominal_friction", x, n, False, "N m s/rad, N m") for x in self.nominal_friction
            )
            object.__setattr__(self, "nominal_friction", pair)

    def _joint_values(self, field: str, value: object, n: int, one: bool, unit: str) -> float | tuple[float, ...]:
        """``value`` as n finite values >= 0 (or, if ``one``, a single one); a float or a tuple of floats."""
        array = np.asarray(value, dtype=float)
        sizes = (1, n) if one else (n,)
        if array.ndim > 1 or array.size not in sizes or not np.all(np.isfinite(array)) or np.any(array < 0):
            count = f"1 or {n}" if one else f"{n}"
            raise ConfigError(f"plant '{self.name}': {field} needs {count} finite values >= 0 [{unit}]")
        return float(array) if array.ndim == 0 else tuple(float(v) for v in array)

    def mismatch(self, seed: int, *, friction: str | None = None) -> Mismatch:
        """The plant's mismatch for ``seed`` (mass draws, friction draws, noise stream).

        ``friction`` overrides all of the Panda's joint friction for isolating experiments:
        ``sigmoid`` (the plant's own), ``coulomb`` (Gaz et al.'s linear model's Coulomb
        levels as MuJoCo friction loss) or ``none``.
        """
        if not isinstance(seed, int | np.integer) or seed < 0:
            raise ConfigError(f"seed = {seed!r}: must be an integer >= 0")
        rng = np.random.default_rng(seed)
        if self.robot == "panda":
            # the draw order of the insertion tasks' plant since its first version: one factor per link
            scale = link_scales(PANDA_LINKS, self.mass_spread, rng)
            kind = friction or ("sigmoid" if self.sigmoid_scale is not None else "none")
            if kind not in ("sigmoid", "coulomb", "none"):
                raise ConfigError(f"friction = {kind!r}: choose sigmoid, coulomb or none")
            sigmoid = None
            if kind == "sigmoid":
                factor = np.asarray(1.0 if self.sigmoid_scale is None else self.sigmoid_scale, dtype=float)
                sigmoid = {k: tuple(v[:6] * (factor if k == "phi1" else 1.0)) for k, v in GAZ_FRICTION.items()}
            # the plant's own viscous and Coulomb friction, unless ``friction`` overrides all of it
            viscous, coulomb = (None, None) if friction is not None else (self.viscous, self.coulomb)
            if kind == "coulomb":
                coulomb = tuple(GAZ_LINEAR_FRICTION["coulomb"][:6])
            return Mismatch(
                mass_scale=scale, inertia_scale=scale, armature=self.armature, sigmoid_friction=sigmoid,
                viscous=viscous, coulomb=coulomb, torque_noise=self.torque_noise,
                noise_bandwidth=self.noise_bandwidth, seed=seed,
            )  # fmt: skip
        if friction is not None:
            raise ConfigError("friction applies to the Panda's plants; the RA605's friction is its viscous and coulomb")
        sampled = Mismatch.sampled(
            list(RA605_LINKS), np.asarray(self.armature), seed=seed, mass_spread=self.mass_spread,
            armature_spread=self.armature_spread, viscous=None if self.viscous is None else np.asarray(self.viscous),
            coulomb=None if self.coulomb is None else np.asarray(self.coulomb), friction_spread=self.friction_spread,
        )  # fmt: skip
        return dataclasses.replace(sampled, torque_noise=self.torque_noise, noise_bandwidth=self.noise_bandwidth)

    def metadata(self) -> dict[str, object]:
        """Every field, JSON-ready."""
        return json.loads(json.dumps(dataclasses.asdict(self)))

    def save(self, path: str | Path) -> Path:
        """Write the plant as JSON (``ilckit ... --plant PATH`` reads it back)."""
        path = Path(path)
        path.write_text(json.dumps(self.metadata(), indent=1) + "\n")
        return path

    @classmethod
    def load(cls, path: str | Path) -> PlantSpec:
        """A plant written by :meth:`save`.

        Raises:
            ConfigError: Missing file, not JSON, or unknown or invalid fields.
        """
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except OSError as exc:
            raise ConfigError(f"--plant '{path}': cannot read it ({exc.strerror}); give a plant name or file") from None
        except (UnicodeDecodeError, json.JSONDecodeError):
            raise ConfigError(
                f"--plant '{path}' is not a plant JSON file (ilckit calibrate --fit writes one)"
            ) from None
        fields = {f.name for f in dataclasses.fields(cls)}
        if not isinstance(data, dict) or not {"robot", "name", "armature"} <= set(data) or set(data) - fields:
            extra = sorted(set(data) - fields) if isinstance(data, dict) else []
            raise ConfigError(f"--plant '{path}': not a plant file (needs robot, name, armature; unknown: {extra})")
        if data.get("nominal_friction") is not None:
            data["nominal_friction"] = tuple(tuple(x) for x in data["nominal_friction"])
        for key in ("armature", "viscous", "coulomb"):
            if isinstance(data.get(key), list):
                data[key] = tuple(data[key])
        for key in ("torque_noise", "sigmoid_scale", "noise_bandwidth"):
            if isinstance(data.get(key), list):
                data[key] = tuple(data[key])
        try:
            return cls(**data)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"--plant '{path}': {exc}") from None
