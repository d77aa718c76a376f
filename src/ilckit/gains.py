"""The papers' controller gains, each written once.

The controllers take them as defaults, the learning laws that need the controller's gains
(IRLC's K and D, eq. 16) and ``ilckit init-config``'s templates read them here. Plain tuples:
importing this module loads nothing, so the learning path and ``ilckit update`` can use it
without the robot model.
"""

from __future__ import annotations

#: The IRLC paper's Cartesian impedance (eq. 8): translation 150 N/m, 50 N s/m; rotation 15 N m/rad, 10 N m s/rad.
PAPER_STIFFNESS = (150.0, 150.0, 150.0, 15.0, 15.0, 15.0)  # K [N/m] x3, [N m/rad] x3
PAPER_DAMPING = (50.0, 50.0, 50.0, 10.0, 10.0, 10.0)  # D [N s/m] x3, [N m s/rad] x3

#: The DOB paper's RA605 PD gains (eq. 4): critically damped, wn = 60, 40, 35, 50, 75, 105 rad/s.
PAPER_KP = (3600.0, 1600.0, 1225.0, 2500.0, 5625.0, 11025.0)  # [1/s^2]
PAPER_KD = (120.0, 80.0, 70.0, 100.0, 150.0, 210.0)  # [1/s]
PAPER_BANDWIDTH = (60.0, 40.0, 35.0, 50.0, 75.0, 105.0)  # [rad/s]

#: The DOB paper's Q_DOB cut-off frequencies [Hz] for the RA605 joints 1-6.
PAPER_DOB_CUTOFFS = (15.0, 15.0, 8.0, 15.0, 30.0, 30.0)
