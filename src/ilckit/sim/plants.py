"""Named plants of the built-in robots: what the simulated robot is, calibrated or estimated.

A :class:`PlantSpec` says how the "real" robot differs from the controller's nominal
model: rotor inertia as the joint-torque interface presents it, joint friction, link
mass and inertia errors (drawn from a seed), non-repetitive torque noise, and the
friction estimate F0 that a computed-torque controller knows. Every scenario, sweep,
reproduction and ``ilckit calibrate`` takes one by name:

- ``calibrated`` (the default): the parameters ``ilckit calibrate ROBOT --fit`` chose on
  a paper's measurement of the uncontrolled or feedback-only robot (the IRLC paper's
  identified G_c; the CT and CT+DOB rows of the DOB paper's Table 1). What each value
  is and why it is plausible is in :data:`BUILTIN`.
- ``estimate``: the earlier guesses (rotor inertia 0.3 / 0.1 kg m^2 on the Panda; on
  the RA605 class-typical friction that the controller does not know at all), kept so
  both can be compared.
- the path of a JSON file that ``ilckit calibrate --fit`` wrote.

The learning results (iterations to success, the ILC rows of Table 1) are never part of
a calibration: they are what the calibrated plants predict.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from ilckit.errors import ConfigError
from ilckit.sim.mismatch import Mismatch

PANDA_LINKS = tuple(f"panda_link{i}" for i in range(1, 8)) + ("panda_hand",)
RA605_LINKS = tuple(f"link_{i}" for i in range(1, 7))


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
        if self.robot not in ("panda", "ra605"):
            raise ConfigError(f"plant '{self.name}': robot '{self.robot}' has no named plants; use panda or ra605")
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
        from ilckit.robots.panda import GAZ_FRICTION, GAZ_LINEAR_FRICTION

        if not isinstance(seed, int | np.integer) or seed < 0:
            raise ConfigError(f"seed = {seed!r}: must be an integer >= 0")
        rng = np.random.default_rng(seed)
        if self.robot == "panda":
            # the draw order of the insertion tasks' plant since its first version: one factor per link
            scale = {name: float(1 + rng.uniform(-self.mass_spread, self.mass_spread)) for name in PANDA_LINKS}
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


def _estimates() -> dict[tuple[str, str], PlantSpec]:
    from ilckit.robots.ra605 import ARMATURE, FRICTION_ESTIMATE

    panda = PlantSpec(
        robot="panda", name="estimate", armature=(0.3, 0.3, 0.3, 0.3, 0.1, 0.1), mass_spread=0.1, sigmoid_scale=1.0,
        notes="earlier guess: rotor inertia 0.3 kg m^2 on joints 1-4 and 0.1 on 5-6 (N^2 Jm, not public), Gaz et al.'s "
        "sigmoid friction, link masses and inertias within +-10 %",
    )  # fmt: skip
    noise = (1.0, 1.0, 0.5, 0.1, 0.1, 0.05)
    ra = PlantSpec(
        robot="ra605", name="estimate", armature=tuple(ARMATURE), mass_spread=0.2, armature_spread=0.2,
        viscous=tuple(FRICTION_ESTIMATE["viscous"]), coulomb=tuple(FRICTION_ESTIMATE["coulomb"]),
        friction_spread=0.5, torque_noise=noise,
        notes="earlier guess: class-typical friction within +-50 % that the controller does not know (no F0), masses "
        "and rotor inertia within +-20 %, white torque noise",
    )  # fmt: skip
    return {("panda", "estimate"): panda, ("ra605", "estimate"): ra}


def builtin() -> dict[tuple[str, str], PlantSpec]:
    """Every built-in plant by (robot, name)."""
    from ilckit.sim.calibrated import CALIBRATED

    return {**_estimates(), **{(spec.robot, spec.name): spec for spec in CALIBRATED}}


def get_plant(robot: str, plant: str | PlantSpec = "calibrated") -> PlantSpec:
    """A named plant of ``robot``, a :class:`PlantSpec`, or one read from a JSON file's path.

    Raises:
        ConfigError: No such plant, or a file's plant is of another robot.
    """
    if isinstance(plant, PlantSpec):
        spec = plant
    else:
        table = builtin()
        if (robot, plant) in table:
            return table[(robot, plant)]
        if not (plant.endswith(".json") or Path(plant).is_file()):
            names = sorted(n for r, n in table if r == robot)
            if not names:
                raise ConfigError(f"named plants exist for panda and ra605, not for '{robot}'")
            raise ConfigError(f"--plant '{plant}' is not a plant of {robot} ({', '.join(names)}) nor a plant file")
        spec = PlantSpec.load(plant)
    if spec.robot != robot:
        raise ConfigError(f"--plant '{spec.name}' is a plant of {spec.robot}, not of {robot}")
    return spec


def seven_joint(mismatch: Mismatch) -> Mismatch:
    """A Panda plant's mismatch for ``panda7``: the same links and joints 1-6, joint 7 added as the nominal one.

    Joint 7 has no rotor inertia, friction, noise or offset beyond the model's (the calibrations
    are on the 6-joint arm, which holds joint 7 locked; nothing measured says more about it).
    """

    def pad(value, joint7: float = 0.0):  # type: ignore[no-untyped-def]
        if value is None:
            return value
        values = (float(value),) * 6 if np.ndim(value) == 0 else tuple(value)[:6]
        return (*values, joint7)

    sigmoid = mismatch.sigmoid_friction
    if sigmoid is not None:
        sigmoid = {k: (*tuple(v)[:6], 0.0 if k == "phi1" else 1.0) for k, v in sigmoid.items()}
    return dataclasses.replace(
        mismatch, armature=pad(mismatch.armature), viscous=pad(mismatch.viscous), coulomb=pad(mismatch.coulomb),
        sigmoid_friction=sigmoid, torque_noise=pad(mismatch.torque_noise), torque_offset=pad(mismatch.torque_offset),
        # joint 7's cut-off is arbitrary (its noise is zero) but must be > 0
        noise_bandwidth=None if mismatch.noise_bandwidth is None else pad(mismatch.noise_bandwidth, 1.0),
    )  # fmt: skip
