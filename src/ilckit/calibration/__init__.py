"""Calibration: the papers' measurements of the uncontrolled or feedback-only robots, run on a plant.

:mod:`ilckit.calibration.panda` identifies G_c per DOF as the IRLC paper did;
:mod:`ilckit.calibration.ra605` measures the CT and CT+DOB rows of the DOB paper's
Table 1. Both can search a plant's physical parameters to match (:mod:`.search`).
These modules drive the simulator; the learning layer never imports them.
"""
