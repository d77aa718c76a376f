"""Controllers with one interface: Cartesian impedance, computed torque + PD, DOB."""

from ilckit.control.base import Controller
from ilckit.control.computed_torque import ComputedTorque, pd_gains
from ilckit.control.dob import DisturbanceObserver
from ilckit.control.franka_example import FrankaExampleImpedance
from ilckit.control.impedance import CartesianImpedance

__all__ = [
    "CartesianImpedance",
    "ComputedTorque",
    "Controller",
    "DisturbanceObserver",
    "FrankaExampleImpedance",
    "pd_gains",
]
