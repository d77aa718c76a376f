"""The import contract: learning from a recorded trial needs neither simulator nor robot model.

Each check runs in a fresh interpreter, so that nothing this test process imported counts.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from ilckit.control import CartesianImpedance, ComputedTorque, DisturbanceObserver
from ilckit.io.bag import write_cartesian_bag
from ilckit.io.csv_log import write_cartesian_log, write_joint_log
from ilckit.model import NominalModel
from ilckit.references import POINT_TO_POINT_DISPLACEMENT, point_to_point, sinusoid_mixture
from ilckit.robots import get_robot
from ilckit.runner import run_trial
from ilckit.sim.plant import Plant

#: What learning from a log must never load: the simulator, the robot model, the compiled loop and what wraps them.
FORBIDDEN = (
    "mujoco", "pinocchio", "matplotlib", "ilckit._loop", "ilckit.native", "ilckit.runner", "ilckit.model",
    "ilckit.control", "ilckit.sim.plant",
)  # fmt: skip
#: With --robot, the robot model may load (Pinocchio), the simulator and the compiled loop still not.
FORBIDDEN_WITH_ROBOT = ("mujoco", "ilckit._loop", "ilckit.native", "ilckit.runner", "ilckit.sim.plant")
LOADED = "sorted(m for m in {forbidden!r} if m in sys.modules)"


def fresh(code: str, *args: str) -> dict[str, object]:
    """Run ``code`` in a new interpreter; it prints one JSON object on its last line."""
    done = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code), *args], capture_output=True, text=True, timeout=120, check=False
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> dict[str, str]:
    """A free-space Panda trial and an RA605 CT + DOB trial, saved as .npz and as CSV logs, and the joint gains."""
    folder = tmp_path_factory.mktemp("recorded")
    panda = get_robot("panda")
    model = NominalModel(panda)
    position, rotation = model.pose(panda.q_home)
    reference = point_to_point(position, rotation, np.array(POINT_TO_POINT_DISPLACEMENT), 2.0, 1e-3)
    cartesian = run_trial(Plant(panda), CartesianImpedance(model), reference, progress=False)
    no_twist = write_cartesian_log(cartesian, folder / "cartesian_no_twist.csv").read_text().splitlines()
    header = no_twist[0].split(",")
    keep = [i for i, name in enumerate(header) if name not in ("vx", "vy", "vz", "wx", "wy", "wz")]
    (folder / "cartesian_no_twist.csv").write_text(
        "\n".join(",".join(row.split(",")[i] for i in keep) for row in no_twist) + "\n"
    )
    ra605 = get_robot("ra605")
    controller = ComputedTorque(NominalModel(ra605), dob=DisturbanceObserver())
    joint = run_trial(Plant(ra605), controller, sinusoid_mixture(ra605.q_home, 2.0, 1e-3), progress=False)
    gains = {"kp": controller.kp.tolist(), "kd": controller.kd.tolist(), "dt": controller.dt}
    (folder / "gains.json").write_text(json.dumps(gains))
    return {
        "cartesian": str(cartesian.save(folder / "cartesian.npz")),
        "joint": str(joint.save(folder / "joint.npz")),
        "cartesian_csv": str(write_cartesian_log(cartesian, folder / "cartesian.csv")),
        "cartesian_no_twist": str(folder / "cartesian_no_twist.csv"),
        "cartesian_mcap": str(write_cartesian_bag(cartesian, folder / "cartesian_bag")),
        "joint_csv": str(write_joint_log(joint, folder / "joint.csv")),
        "gains": str(folder / "gains.json"),
        "folder": str(folder),
    }


def test_learning_io_and_analysis_import_no_simulator() -> None:
    """Every module of ilckit.learning, io, analysis and update, and the kernels, trial, validate, geometry, gains."""
    loaded = fresh(
        f"""
        import importlib, json, pkgutil, sys
        import ilckit.learning, ilckit.io, ilckit.analysis, ilckit.update
        names = ["ilckit.kernels", "ilckit.trial", "ilckit.validate", "ilckit.geometry", "ilckit.gains"]
        for package in (ilckit.learning, ilckit.io, ilckit.analysis, ilckit.update):
            names += [m.name for m in pkgutil.walk_packages(package.__path__, package.__name__ + ".")]
        for name in names:
            importlib.import_module(name)
        print(json.dumps({{"modules": len(names), "loaded": {LOADED.format(forbidden=FORBIDDEN)}}}))
        """
    )
    assert loaded["loaded"] == [] and loaded["modules"] >= 27  # every submodule, io.bag's and update's included


def test_every_law_updates_a_trial_from_a_file_without_a_simulator(recorded) -> None:
    """Every law of ``make_law``, on a trial loaded from disk, its kernels compiled: mujoco and pinocchio stay out."""
    result = fresh(
        """
        import json, sys
        from ilckit import kernels
        from ilckit.learning import make_law
        from ilckit.trial import Trial

        cartesian, joint = Trial.load(sys.argv[1]), Trial.load(sys.argv[2])
        gains = json.load(open(sys.argv[3]))
        joint_gains = {"kp": gains["kp"], "kd": gains["kd"], "dt": gains["dt"]}
        laws = [
            ("irlc", cartesian, {"r_gain": 2.5}),
            ("ilc", cartesian, {"model": "identified+paper"}),
            ("ctrl-ilc", joint, joint_gains),
            ("cmd-ilc", joint, joint_gains),
            ("p-ilc", cartesian, {}),
            ("pd-ilc", joint, {"target": "offset"}),
            ("norm-optimal", cartesian, {}),
            ("norm-optimal", joint, {"joint_gains": (gains["kp"], gains["kd"], gains["dt"]), "target": "feedforward"}),
        ]
        steps = [float(abs(make_law(m, **o).update(t).step).max()) for m, t, o in laws]
        print(json.dumps({"compiled": kernels.compiled(), "steps": steps, "loaded": LOADED}))
        """.replace("LOADED", LOADED.format(forbidden=FORBIDDEN)),
        recorded["cartesian"],
        recorded["joint"],
        recorded["gains"],
    )
    assert result["loaded"] == [] and result["compiled"] is True
    assert len(result["steps"]) == 8 and all(np.isfinite(result["steps"])) and max(result["steps"]) > 0


def test_update_loads_no_simulator_and_only_pinocchio_with_a_robot(recorded) -> None:
    """``ilckit update`` on CSV and MCAP logs, every method: nothing forbidden without --robot; with --robot (and
    --twist-from-joints) the robot model may load, never the simulator or the compiled loop."""
    code = """
        import contextlib, io, json, sys
        from ilckit import cli

        forbidden, method, log, config, out, *extra = sys.argv[1:]
        text = io.StringIO()
        with contextlib.redirect_stdout(text):
            assert cli.main(["init-config", "--method", method]) == 0
        # a free-space trial leaves the rotations unexcited: Q/L takes the paper's G_c for them
        open(config, "w").write(text.getvalue().replace('model = "identified"', 'model = "identified+paper"'))
        with contextlib.redirect_stdout(io.StringIO()):
            status = cli.main(["update", "--method", method, "--log", log, "--config", config, "--out", out, *extra])
        print(json.dumps({"status": status, "loaded": sorted(m for m in json.loads(forbidden) if m in sys.modules)}))
        """
    folder = recorded["folder"]
    cases = [
        ("irlc", recorded["cartesian_csv"], "csv", []),
        ("ilc", recorded["cartesian_csv"], "csv", ["--clip"]),  # its first step on free space exceeds 3 cm
        ("irlc", recorded["cartesian_mcap"], "mcap", []),
        ("ctrl-ilc", recorded["joint_csv"], "csv", []),
        ("cmd-ilc", recorded["joint_csv"], "csv", []),
        ("irlc", recorded["cartesian_csv"], "csv", ["--robot", "panda"]),
        ("irlc", recorded["cartesian_no_twist"], "csv", ["--robot", "panda", "--twist-from-joints"]),
    ]
    for k, (method, log, suffix, extra) in enumerate(cases):
        forbidden = FORBIDDEN_WITH_ROBOT if "--robot" in extra else FORBIDDEN
        out = f"{folder}/next_{k}.{suffix}"
        result = fresh(code, json.dumps(forbidden), method, log, f"{folder}/{k}.toml", out, *extra)
        assert result == {"status": 0, "loaded": []}, (method, log, extra, result)
