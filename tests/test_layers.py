"""The layers point one way: read from the import graph of ``src/ilckit`` (every import, function-local ones too).

- ``robots`` (descriptions) imports neither ``sim`` (the simulated robot) nor ``control`` (the controllers);
- ``sim`` builds on ``robots`` and imports no controller;
- the learning laws import no controller, plant, model or runner (``tests/test_imports.py`` checks what loads);
- the command line imports neither ``sim`` nor ``control`` (``tests/test_registry_spec.py``);
- the learning loop (``session``) knows nothing of the report, its videos, or the reproductions;
- no two modules import each other, directly or around a circle.
"""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted((SRC / "ilckit").rglob("*.py")):
        name = ".".join(path.relative_to(SRC).with_suffix("").parts)
        out[name.removesuffix(".__init__")] = path
    return out


MODULES = _modules()


def _target(name: str) -> str | None:
    while name not in MODULES and "." in name:
        name = name.rsplit(".", 1)[0]
    return name if name in MODULES else None


def imports_of(path: Path) -> set[str]:
    """The ilckit modules ``path`` imports anywhere (``if TYPE_CHECKING:`` blocks left out)."""
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test):
                continue
            if isinstance(child, ast.ImportFrom) and child.module and not child.level:
                # "from pkg import sub" imports the submodule; "from pkg import name" the package
                for alias in child.names:
                    full = f"{child.module}.{alias.name}"
                    target = full if full in MODULES else _target(child.module)
                    if target:
                        found.add(target)
            elif isinstance(child, ast.Import):
                found.update(t for a in child.names if (t := _target(a.name)))
            visit(child)

    visit(ast.parse(path.read_text()))
    found.discard(".".join(path.relative_to(SRC).with_suffix("").parts).removesuffix(".__init__"))
    return found


GRAPH = {name: imports_of(path) for name, path in MODULES.items()}


def _in(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


def _crossing(source: str, targets: tuple[str, ...]) -> list[str]:
    return sorted(
        f"{m} -> {n}" for m, deps in GRAPH.items() if _in(m, source) for n in deps if any(_in(n, t) for t in targets)
    )


def test_robots_import_neither_the_simulator_nor_the_controllers() -> None:
    assert _crossing("ilckit.robots", ("ilckit.sim", "ilckit.control", "ilckit.runner", "ilckit.assembly")) == []


def test_the_simulator_imports_no_controller() -> None:
    assert _crossing("ilckit.sim", ("ilckit.control", "ilckit.controllers", "ilckit.runner", "ilckit.session")) == []


def test_the_laws_import_no_controller_plant_model_or_runner() -> None:
    forbidden = ("ilckit.control", "ilckit.sim", "ilckit.model", "ilckit.runner", "ilckit.assembly", "ilckit.robots")
    assert _crossing("ilckit.learning", forbidden) == []


def test_the_learning_loop_knows_nothing_of_reports_or_reproductions() -> None:
    assert _crossing("ilckit.session", ("ilckit.report", "ilckit.papers", "ilckit.cli", "ilckit.plotting")) == []


def test_no_module_imports_around_a_circle() -> None:
    """Tarjan's strongly connected components of the import graph: each module alone."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    circles: list[list[str]] = []

    def connect(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in GRAPH[v]:
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                circles.append(sorted(component))

    for module in GRAPH:
        if module not in index:
            connect(module)
    assert circles == []


def test_the_graph_sees_function_local_imports() -> None:
    """A check of the test itself: a function-local import is an edge (update's --robot path imports it lazily)."""
    assert "ilckit.update.robot" in GRAPH["ilckit.update.pipeline"]
    assert "ilckit.sim.plant" in GRAPH["ilckit.runner"]


def test_no_module_spells_a_signal_key_as_a_literal() -> None:
    """A trial's signals are read through ilckit.trial's names (trial[POSE]), each key spelled once there."""
    from ilckit.trial import SIGNALS

    found = []
    for module, path in MODULES.items():
        if module == "ilckit.trial":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            keys: list[ast.expr] = []
            if isinstance(node, ast.Subscript):
                keys = [node.slice]
            elif isinstance(node, ast.Compare) and all(isinstance(op, ast.In | ast.NotIn) for op in node.ops):
                keys = [node.left]
            elif isinstance(node, ast.Tuple | ast.List) and len(node.elts) >= 2:
                if all(isinstance(e, ast.Constant) and e.value in SIGNALS for e in node.elts):
                    keys = list(node.elts)
            found += [
                f"{module}:{k.lineno} {k.value!r}" for k in keys if isinstance(k, ast.Constant) and k.value in SIGNALS
            ]
    assert found == []
