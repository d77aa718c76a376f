"""Mass properties for a URDF that has none (``--inertials FILE``).

ROS-Industrial descriptions carry no ``<inertial>``: their URDFs are for planning, not
dynamics. A dynamics model needs each moving link's mass, centre of mass and inertia;
this file gives them without editing the URDF. One TOML table per link::

    [link_1]
    mass = 80.0                       # [kg]
    com = [0.0, 0.0, 0.2]             # [m], in the link frame
    inertia = [4.0, 4.0, 1.0, 0, 0, 0]  # ixx, iyy, izz, ixy, ixz, iyz [kg m^2] about the COM

The numbers replace the URDF's for the links named; other links keep theirs.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ilckit.errors import RobotError
from ilckit.robots.urdf_parts import Inertial
from ilckit.validate import read_toml

KEYS = ("mass", "com", "inertia")


def load_inertials(path: str | Path) -> dict[str, Inertial]:
    """The mass properties in ``path``, by link name.

    Raises:
        RobotError: The file is missing, is not TOML, or a table lacks or misstates a key.
    """
    path = Path(path)
    tables = read_toml(path, "--inertials", "give a TOML file of link masses and inertias (README, Robots)", RobotError)
    out = {}
    for link, table in tables.items():
        where = f"--inertials '{path}', [{link}]"
        if not isinstance(table, dict):
            raise RobotError(f"{where}: expected a table with {', '.join(KEYS)}")
        missing = [k for k in KEYS if k not in table]
        extra = sorted(set(table) - set(KEYS))
        if missing or extra:
            what = f"lacks {', '.join(missing)}" if missing else f"has unknown keys {', '.join(extra)}"
            keys = "mass [kg], com [x, y, z] [m], inertia [ixx, iyy, izz, ixy, ixz, iyz]"
            raise RobotError(f"{where} {what}; give {keys}")
        try:
            mass = float(table["mass"])
            com = np.array(table["com"], dtype=float)
            values = np.array(table["inertia"], dtype=float)
        except (TypeError, ValueError):
            raise RobotError(f"{where}: mass, com and inertia must be numbers") from None
        if com.shape != (3,) or values.shape != (6,):
            raise RobotError(f"{where}: com needs 3 numbers and inertia 6 (ixx, iyy, izz, ixy, ixz, iyz)")
        if not (math.isfinite(mass) and mass > 0 and np.all(np.isfinite(com)) and np.all(np.isfinite(values))):
            raise RobotError(f"{where}: the mass must be > 0 [kg] and every number finite")
        ixx, iyy, izz, ixy, ixz, iyz = values
        inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        out[link] = Inertial(mass=mass, com=com, inertia=inertia)
    return out
