"""Each robot's typical mismatch: a plausible plant drawn from a seed, for any robot.

``--mismatch typical`` (``--plant typical``) and :func:`typical_mismatch` are one thing:

- the Panda (``panda``, ``panda7``): Gaz et al.'s sigmoid joint friction (which the controller
  does not compensate; on ``panda7`` joint 7's too) and link masses and inertias within +-10 %;
- the RA605: masses and inertias within +-20 %, rotor inertia within +-20 %, and the friction
  estimate of :data:`ilckit.robots.ra605.FRICTION_ESTIMATE` within +-50 % (the nominal model
  has none);
- any other (URDF) robot: link masses and inertias within +-10 %, Coulomb friction
  :data:`ilckit.robots.defaults.FRICTION_FRACTION` of each joint's torque limit and viscous
  friction that fraction at the speed limit (:func:`ilckit.robots.defaults.friction_levels`).

Every draw of link masses and inertias is :func:`ilckit.sim.mismatch.link_scales`.
"""

from __future__ import annotations

import numpy as np

from ilckit.robots.base import Robot
from ilckit.robots.defaults import friction_levels
from ilckit.robots.panda import GAZ_FRICTION
from ilckit.robots.panda import LINKS as PANDA_LINKS
from ilckit.robots.ra605 import ARMATURE as RA605_ARMATURE
from ilckit.robots.ra605 import FRICTION_ESTIMATE
from ilckit.robots.ra605 import LINKS as RA605_LINKS
from ilckit.sim.mismatch import Mismatch, link_scales


def typical_mismatch(robot: Robot, seed: int = 0) -> Mismatch:
    """The typical mismatch of ``robot`` (see the module docstring), drawn from ``seed``."""
    if robot.name in ("panda", "panda7") and robot.builtin:
        scale = link_scales(PANDA_LINKS, 0.1, np.random.default_rng(seed))
        joints = 7 if robot.name == "panda7" else 6
        friction = {k: tuple(v[:joints]) for k, v in GAZ_FRICTION.items()}
        return Mismatch(mass_scale=scale, inertia_scale=scale, sigmoid_friction=friction, seed=seed)
    if robot.name == "ra605" and robot.builtin:
        return Mismatch.sampled(
            list(RA605_LINKS), RA605_ARMATURE, seed=seed, mass_spread=0.2, armature_spread=0.2,
            viscous=FRICTION_ESTIMATE["viscous"], coulomb=FRICTION_ESTIMATE["coulomb"],
            friction_spread=0.5,
        )  # fmt: skip
    return _generic(robot, seed)


def _generic(robot: Robot, seed: int) -> Mismatch:
    scale = link_scales(tuple(robot.tree.links), 0.1, np.random.default_rng(seed))
    coulomb, viscous = friction_levels(robot)
    return Mismatch(mass_scale=scale, inertia_scale=scale, coulomb=coulomb, viscous=viscous, seed=seed)
