"""The reproductions by name: ``ilckit reproduce NAME`` runs one of :data:`EXPERIMENTS`.

Each is a function ``(out, *, iterations, progress, seed, plant) -> summary``; its markdown is in
:mod:`ilckit.papers.report`, and each number that misses the paper has an isolating variant in
:mod:`ilckit.papers.isolation`.
"""

from __future__ import annotations

from collections.abc import Callable

from ilckit.papers.dob import reproduce_dob_table1
from ilckit.papers.irlc import (
    reproduce_impedance_change,
    reproduce_irlc_vs_ilc,
    reproduce_peg_in_hole,
    reproduce_snap_fit,
)
from ilckit.papers.isolation import reproduce_isolation

#: Every reproduction by name, in the order ``reproduce all`` runs them.
EXPERIMENTS: dict[str, Callable[..., dict[str, object]]] = {
    "irlc-peg-in-hole": reproduce_peg_in_hole,
    "irlc-impedance-change": reproduce_impedance_change,
    "irlc-snap-fit": reproduce_snap_fit,
    "irlc-vs-ilc": reproduce_irlc_vs_ilc,
    "dob-ilc-table1": reproduce_dob_table1,
    "isolation": reproduce_isolation,
}
