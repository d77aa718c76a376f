"""What a scenario is: a scene and a plant, a controller, a demonstration and a success test."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from ilckit.control.base import Controller
from ilckit.references import CartesianReference, JointReference
from ilckit.sim.plant import Plant
from ilckit.trial import Trial


@dataclasses.dataclass
class Scenario:
    """One task set up for learning.

    Attributes:
        name: Short name.
        plant: The simulated robot with its scene (a fresh one per run: its noise stream
            continues across the run's trials).
        controller: The controller closing the loop.
        desired: The demonstration xi_R (or q_d), commanded in trial 0.
        success: Task-success predicate on a recorded trial (uses only the trial).
        q0: Initial joint positions of every trial.
        parameters: Every scenario parameter with its value, JSON-ready (for the report).
        tip_depth: Optional task signal per sample (for the peg: depth of the tip below the top face [m]).
    """

    name: str
    plant: Plant
    controller: Controller
    desired: CartesianReference | JointReference
    success: Callable[[Trial], bool]
    q0: object = None
    parameters: dict[str, object] = dataclasses.field(default_factory=dict)
    tip_depth: Callable[[Trial], object] | None = None
