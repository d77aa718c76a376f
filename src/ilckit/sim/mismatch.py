"""How the simulated robot differs from the controller's nominal model.

A :class:`Mismatch` is applied when the MuJoCo plant is compiled (mass, inertia,
payload, armature, friction) and while it runs (torque noise and offsets). The
nominal model never sees it. ``Mismatch()`` is the exact plant: the plant then
equals the nominal model, which the tests use to check Pinocchio against MuJoCo.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from ilckit.errors import ConfigError


@dataclasses.dataclass(frozen=True)
class Mismatch:
    """Plant-versus-model differences; all random parts are drawn from ``seed``.

    Attributes:
        mass_scale: Factor on every link mass, or a dict from link name to factor.
        inertia_scale: Factor on every link's rotational inertia about its COM, or a dict;
            independent of ``mass_scale`` (scale both for a uniformly denser link).
        payload_mass: Extra mass rigidly attached to the end-effector frame [kg].
        payload_com: Its centre of mass in the end-effector frame [m], (3,).
        armature: Plant reflected rotor inertia N^2 Jm per joint [kg m^2], replacing the
            nominal value; None keeps the nominal.
        viscous: Plant viscous friction per joint [N m s/rad]; None keeps the nominal.
        coulomb: Plant Coulomb friction per joint [N m], as MuJoCo friction loss;
            None keeps the nominal.
        sigmoid_friction: Smooth friction of Gaz et al., a dict of per-joint ``phi1``
            [N m], ``phi2`` [s/rad], ``phi3`` [rad/s]:
            tau_f = phi1 / (1 + exp(-phi2 (qd + phi3))) - phi1 / (1 + exp(-phi2 phi3)),
            applied against the motion at every physics step; None for none.
        torque_noise: Standard deviation of the joint-torque noise per joint [N m], drawn anew
            for every trial (non-repetitive from trial to trial).
        noise_bandwidth: Cut-off [Hz] of the torque noise, one or one per joint: None draws
            white noise, one value per control period; a frequency low-passes it with a
            first-order filter (stationary from the trial's first sample, standard deviation
            ``torque_noise``).
        torque_offset: Constant joint-torque disturbance per joint [N m].
        seed: Seed of the torque noise.
    """

    mass_scale: float | dict[str, float] = 1.0
    inertia_scale: float | dict[str, float] = 1.0
    payload_mass: float = 0.0
    payload_com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    armature: tuple[float, ...] | None = None
    viscous: tuple[float, ...] | None = None
    coulomb: tuple[float, ...] | None = None
    sigmoid_friction: dict[str, tuple[float, ...]] | None = None
    torque_noise: float | tuple[float, ...] = 0.0
    torque_offset: float | tuple[float, ...] = 0.0
    noise_bandwidth: float | tuple[float, ...] | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        for field in ("mass_scale", "inertia_scale"):
            value = getattr(self, field)
            values = value.values() if isinstance(value, dict) else [value]
            if any(not np.isfinite(v) or v <= 0 for v in values):
                raise ConfigError(f"mismatch.{field} = {value!r}: scales must be finite and > 0")
        if not np.isfinite(self.payload_mass) or self.payload_mass < 0:
            raise ConfigError(f"mismatch.payload_mass = {self.payload_mass}: must be >= 0 [kg]")
        for field in ("armature", "viscous", "coulomb", "torque_noise"):
            value = getattr(self, field)
            if value is not None and (np.any(~np.isfinite(value)) or np.any(np.asarray(value) < 0)):
                raise ConfigError(f"mismatch.{field} = {value!r}: values must be finite and >= 0")
        bandwidth = None if self.noise_bandwidth is None else np.asarray(self.noise_bandwidth, dtype=float)
        if bandwidth is not None and (
            bandwidth.ndim > 1 or not np.all(np.isfinite(bandwidth)) or np.any(bandwidth <= 0)
        ):
            raise ConfigError(f"mismatch.noise_bandwidth = {self.noise_bandwidth!r}: give a cut-off > 0 [Hz] or None")
        if not isinstance(self.seed, int | np.integer) or self.seed < 0:
            raise ConfigError(f"mismatch.seed = {self.seed!r}: must be an integer >= 0")
        if self.sigmoid_friction is not None and set(self.sigmoid_friction) != {"phi1", "phi2", "phi3"}:
            raise ConfigError("mismatch.sigmoid_friction needs exactly the keys phi1, phi2, phi3")

    def scale_for(self, field: str, link: str) -> float:
        """The mass or inertia factor of ``link``."""
        value = getattr(self, field)
        return float(value.get(link, 1.0)) if isinstance(value, dict) else float(value)

    def per_joint(self, field: str, nominal: np.ndarray) -> np.ndarray:
        """A per-joint field broadcast to the joint count, or ``nominal`` if unset."""
        value = getattr(self, field)
        if value is None:
            return np.asarray(nominal, dtype=float)
        array = np.broadcast_to(np.asarray(value, dtype=float), nominal.shape).copy()
        return array

    def sigmoid_arrays(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(phi1, phi2, phi3) truncated to ``n`` joints, or None."""
        if self.sigmoid_friction is None:
            return None
        arrays = [np.asarray(self.sigmoid_friction[k], dtype=float)[:n] for k in ("phi1", "phi2", "phi3")]
        if any(a.shape != (n,) for a in arrays):
            raise ConfigError(f"mismatch.sigmoid_friction needs at least {n} values per parameter")
        return arrays[0], arrays[1], arrays[2]

    def metadata(self) -> dict[str, object]:
        """A JSON-ready copy of the fields."""
        out: dict[str, object] = {}
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if isinstance(value, dict):
                value = {k: np.asarray(v).tolist() for k, v in value.items()}
            elif isinstance(value, tuple | np.ndarray):
                value = np.asarray(value).tolist()
            out[field.name] = value
        return out

    @classmethod
    def sampled(
        cls,
        robot_links: list[str],
        nominal_armature: np.ndarray,
        *,
        seed: int,
        mass_spread: float = 0.2,
        armature_spread: float = 0.2,
        viscous: np.ndarray | None = None,
        coulomb: np.ndarray | None = None,
        friction_spread: float = 0.5,
        torque_noise: float | tuple[float, ...] = 0.0,
    ) -> Mismatch:
        """A plausible random plant, uniform draws from ``seed``.

        Masses and inertias within +-``mass_spread``, armature within +-``armature_spread``
        and friction within +-``friction_spread`` of the given estimates.
        """
        rng = np.random.default_rng(seed)
        masses = link_scales(robot_links, mass_spread, rng)
        n = len(nominal_armature)
        arm = nominal_armature * (1 + rng.uniform(-armature_spread, armature_spread, n))

        def spread(values: np.ndarray | None) -> tuple[float, ...] | None:
            if values is None:
                return None
            return tuple(np.asarray(values) * (1 + rng.uniform(-friction_spread, friction_spread, n)))

        return cls(
            mass_scale=masses,
            inertia_scale=masses,
            armature=tuple(arm),
            viscous=spread(viscous),
            coulomb=spread(coulomb),
            torque_noise=torque_noise,
            seed=seed,
        )


def link_scales(links: Sequence[str], spread: float, rng: np.random.Generator) -> dict[str, float]:
    """One factor per link, uniform within 1 +- ``spread``, drawn in ``links``' order.

    Every plant's mass and inertia draw is this one (the same factor scales a link's mass and its inertia).
    """
    return {name: float(1 + rng.uniform(-spread, spread)) for name in links}
