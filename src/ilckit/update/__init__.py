"""Learning between real trials: the log of trial i in, the reference for trial i+1 out.

``ilckit update`` is a thin command over this package; a script or another tool calls it the
same way::

    from ilckit.update import UpdateOptions, run
    result = run(UpdateOptions(method="irlc", log="trial0.csv", config="gains.toml", out="next.csv"))
    result.summary["V"], result.out

Modules, one step each:

- :mod:`~ilckit.update.options`: :class:`UpdateOptions`, the call's inputs (the command's flags).
- :mod:`~ilckit.update.config`: the TOML gains file, its templates (:func:`template`, filled
  from the presets) and the law it describes.
- :mod:`~ilckit.update.safety`: the ``[safety]`` bounds, refused or clipped.
- :mod:`~ilckit.update.state`: the output, its sidecar and the state a later call continues from.
- :mod:`~ilckit.update.robot`: what ``--robot`` adds (Pinocchio, never MuJoCo).
- :mod:`~ilckit.update.pipeline`: the two pipelines, Cartesian and joint (:func:`run`).

Without ``robot`` nothing here imports MuJoCo or Pinocchio (``tests/test_imports.py``).
"""

from ilckit.update.config import METHODS, methods, template
from ilckit.update.options import UpdateOptions
from ilckit.update.pipeline import UpdateResult, run

__all__ = ["METHODS", "methods", "UpdateOptions", "UpdateResult", "run", "template"]
