"""The two papers' experiments rebuilt in simulation: the registry ``ilckit reproduce`` runs.

- :mod:`~ilckit.papers.irlc`: the IRLC paper (peg-in-hole, changed impedance, snap-fit, IRLC vs Q/L);
- :mod:`~ilckit.papers.dob`: the DOB paper's Table 1 on the RA605;
- :mod:`~ilckit.papers.isolation`: the experiments that isolate why a prediction misses;
- :mod:`~ilckit.papers.seeds`: every experiment over plant seeds, on every usable core;
- :mod:`~ilckit.papers.report`: REPORT.md; :mod:`~ilckit.papers.plots`, :mod:`~ilckit.papers.render`: figures;
- :mod:`~ilckit.papers.runs`: one law's learning run with the divergence guard.

Nothing here is imported by the learning path, and matplotlib is used through its
object-oriented API only: importing a reproduction switches no backend.
"""
