"""Another package adds a law and a scenario as Python plug-ins do: entry points ``ilckit.laws``, ``ilckit.scenarios``.

The test builds a small package (a wheel of one module and its entry points), installs it with pip into a folder
of its own (``--target``, nothing of the test environment changed), and runs ``ilckit`` with that folder on the
path, in a fresh interpreter: no file of ilckit is touched.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import tomllib
import zipfile
from pathlib import Path

import pytest

MODULE = '''
"""A plug-in of ilckit: a law (P-type with a gain in percent) and a scenario (the Panda's short point-to-point)."""

from ilckit.learning.laws import LawEntry
from ilckit.learning.p_ilc import PTypeILC
from ilckit.registry import Option
from ilckit.scenarios.registry import ScenarioEntry


def _law(options, gains):
    return PTypeILC(options["percent"] / 100.0, target="reference")


LAW = LawEntry(
    "percent-p", "a plug-in's P-type law, its gain in percent", ("cartesian",),
    (Option("percent", "float", 30.0, "%", "learning gain in percent", flag="--percent"),), _law, PTypeILC,
)


def _scenario(*, seed, plant, controller, gains, dt, duration, reach):
    from ilckit.assembly import build
    from ilckit.scenarios.base import Scenario
    from ilckit.spec import RunSpec

    run = build(RunSpec(robot="panda", plant="nominal", seed=seed, dt=dt, duration=1.5))
    return Scenario("short-move", run.plant, run.controller, run.desired, lambda trial: True, None, {"reach": reach})


def scenarios():
    return [ScenarioEntry("short-move", "a plug-in's scenario", "cartesian", "panda",
                          (Option("reach", "float", 1.0, "", "unused"),), _scenario, "percent-p", 2)]
'''

ENTRY_POINTS = """[ilckit.laws]
percent-p = ilckit_toy_plugin:LAW

[ilckit.scenarios]
short-move = ilckit_toy_plugin:scenarios
"""


def _wheel(folder: Path) -> Path:
    """The plug-in as a wheel (the format pip installs): its module and its dist-info."""
    info = "ilckit_toy_plugin-0.1.dist-info"
    files = {
        "ilckit_toy_plugin.py": textwrap.dedent(MODULE),
        f"{info}/METADATA": "Metadata-Version: 2.1\nName: ilckit-toy-plugin\nVersion: 0.1\n",
        f"{info}/WHEEL": "Wheel-Version: 1.0\nGenerator: ilckit-test\nRoot-Is-Purelib: true\nTag: py3-none-any\n",
        f"{info}/entry_points.txt": ENTRY_POINTS,
    }
    files[f"{info}/RECORD"] = "".join(f"{name},,\n" for name in [*files, f"{info}/RECORD"])
    path = folder / "ilckit_toy_plugin-0.1-py3-none-any.whl"
    with zipfile.ZipFile(path, "w") as archive:
        for name, text in files.items():
            archive.writestr(name, text)
    return path


@pytest.fixture(scope="module")
def plugin_path(tmp_path_factory) -> str:
    folder = tmp_path_factory.mktemp("plugin")
    target = folder / "site"
    done = subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-index", "--target", str(target),
         str(_wheel(folder))],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return str(target)


def _ilckit(plugin_path: str, *argv: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([plugin_path, os.environ.get("PYTHONPATH", "")])}
    return subprocess.run(
        [sys.executable, "-m", "ilckit.cli", *argv], capture_output=True, text=True, timeout=300, env=env, cwd=cwd,
        check=False,
    )  # fmt: skip


def test_an_installed_plugin_adds_a_law_and_a_scenario(plugin_path: str, tmp_path: Path) -> None:
    done = _ilckit(plugin_path, "learn", "--help", cwd=tmp_path)
    assert done.returncode == 0 and "percent-p" in done.stdout and "--percent" in done.stdout
    done = _ilckit(plugin_path, "learn", "--scenario", "short-move", "--percent", "40", "--out", "run", "--quiet",
                   "--no-report", cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr
    spec = tomllib.loads((tmp_path / "run" / "run.toml").read_text())
    assert (spec["method"], spec["law"], spec["scenario"], spec["iterations"]) == (
        "percent-p",
        {"percent": 40.0},
        "short-move",
        2,
    )
    assert len((tmp_path / "run" / "summary.jsonl").read_text().splitlines()) == 2
    done = _ilckit(plugin_path, "learn", "--method", "percent-p", "--robot", "ra605", "--out", "x", cwd=tmp_path)
    assert done.returncode == 2 and "does not apply to a joint-space controller" in done.stderr


def test_without_the_plugin_its_names_are_unknown(tmp_path: Path) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "ilckit.cli", "learn", "--scenario", "short-move", "--out", "run"],
        capture_output=True, text=True, timeout=300, cwd=tmp_path, check=False,
    )  # fmt: skip
    assert done.returncode == 2 and "scenario 'short-move' is unknown" in done.stderr
