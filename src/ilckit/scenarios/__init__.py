"""Task scenarios of both papers: a scene, a plant, a controller, a demonstration, a success test."""

from ilckit.scenarios.base import Scenario
from ilckit.scenarios.peg import peg_in_hole

__all__ = ["Scenario", "peg_in_hole"]
