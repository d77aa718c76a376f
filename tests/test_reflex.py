"""The collision reflex a real Franka would trigger: the modelled estimate against closed forms, the stop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ilckit.analysis.reflex import ESTIMATE_CUTOFF_HZ, estimates, first_reflex
from ilckit.control import CartesianImpedance
from ilckit.errors import ConfigError
from ilckit.franka import FRANKA_ROS_COLLISION, CollisionThresholds, lowpass_gain
from ilckit.learning import IRLC
from ilckit.references import point_to_point
from ilckit.runner import run_trial
from ilckit.session import Session, StopRules
from ilckit.sim.plant import Plant
from ilckit.trial import Trial


def synthetic(wrench: np.ndarray, tau: np.ndarray) -> Trial:
    return Trial(arrays={"t": np.arange(len(wrench)) * 1e-3, "wrench_ext": wrench, "tau_ext": tau}, metadata={})


def test_a_force_step_crosses_where_the_first_order_estimate_does() -> None:
    """30 N in -z from sample 100: the estimate is 30 (1 - (1 - g)^(k - 99)), above 20 N first at
    k = 99 + ceil(ln(1/3) / ln(1 - g)) with libfranka's discretization g = h / (h + 1 / (2 pi f_c))."""
    n = 400
    wrench, tau = np.zeros((n, 6)), np.zeros((n, 7))
    wrench[100:, 2] = -30.0
    g = lowpass_gain(ESTIMATE_CUTOFF_HZ, 1e-3)
    estimate, _ = estimates(synthetic(wrench, tau))
    k = np.arange(100, n)
    np.testing.assert_allclose(estimate[100:, 2], -30.0 * (1 - (1 - g) ** (k - 99)), rtol=1e-12)
    reflex = first_reflex(synthetic(wrench, tau), FRANKA_ROS_COLLISION)
    expected = 99 + math.ceil(math.log(1 / 3) / math.log(1 - g))
    assert reflex is not None and (reflex.sample, reflex.signal, reflex.threshold) == (expected, "Fz", 20.0)
    assert reflex.value < -20.0 and reflex.t == pytest.approx(expected * 1e-3)
    assert reflex.describe().startswith(f"t = {expected * 1e-3:.3f} s, Fz -")
    # below the threshold: no reflex; a moment against its own 25 N m; a joint torque against its row
    wrench[100:, 2] = -19.9
    assert first_reflex(synthetic(wrench, tau), FRANKA_ROS_COLLISION) is None
    wrench[:] = 0.0
    wrench[50:, 4] = 26.0
    assert first_reflex(synthetic(wrench, tau), FRANKA_ROS_COLLISION).signal == "My"  # type: ignore[union-attr]
    wrench[:] = 0.0
    tau[200:, 6] = 12.5  # joint 7's threshold is 12 N m
    assert first_reflex(synthetic(wrench, tau), FRANKA_ROS_COLLISION).signal == "tau_7"  # type: ignore[union-attr]
    assert first_reflex(synthetic(wrench, tau[:, :6]), FRANKA_ROS_COLLISION) is None  # a 6-joint model: joints 1-6


def test_thresholds_are_checked() -> None:
    with pytest.raises(ConfigError, match=r"collision force thresholds .* give 6 finite values > 0"):
        CollisionThresholds((20.0,) * 5, (20.0,) * 7)
    with pytest.raises(ConfigError, match="collision torque thresholds"):
        CollisionThresholds((20.0,) * 6, (20.0,) * 6 + (math.nan,))


def test_a_trial_stopped_at_the_reflex_is_the_prefix_of_the_whole_one(panda, panda_model) -> None:
    """The Panda pressed 4 cm into a table (K 150 N/m: about 6 N, then more as it rises): thresholds of 4 N make the
    reflex fire; the stopped trial ends at that sample and equals the whole trial up to it (causality); a session
    then stops with the reason."""
    from ilckit.sim.scene import Scene, Shape

    position, rotation = panda_model.pose(panda.q_home)
    scene = Scene().add_table(top_height=position[2] - 0.065, center=(position[0], position[1]))
    scene.add_tool(Shape("ball", "sphere", (0.02,)))
    reference = point_to_point(position, rotation, np.array([0.0, 0.0, -0.08]), 1.5, 1e-3)
    low = CollisionThresholds((4.0, 4.0, 4.0, 25.0, 25.0, 25.0), FRANKA_ROS_COLLISION.torque, "test")

    def trial(stop: bool) -> Trial:
        plant = Plant(panda, scene=scene, substeps=2)
        return run_trial(plant, CartesianImpedance(panda_model), reference, progress=False, collision=low,
                         stop_at_reflex=stop)  # fmt: skip

    whole, stopped = trial(False), trial(True)
    crossed = whole.metadata["reflex"]["crossed"]
    assert crossed is not None and crossed["signal"] in ("Fx", "Fy", "Fz") and stopped.metadata["reflex"]["stopped"]
    assert len(stopped.t) == crossed["sample"] + 1 < len(whole.t)
    for name, values in stopped.arrays.items():
        np.testing.assert_array_equal(values, whole[name][: len(stopped.t)], err_msg=name)
    default = run_trial(Plant(panda, scene=scene, substeps=2), CartesianImpedance(panda_model), reference,
                        progress=False)  # fmt: skip
    assert default.metadata["reflex"]["thresholds"]["source"] == "franka_ros franka_control_node.yaml"  # the Panda's
    assert "reflex" not in run_trial(Plant(panda), CartesianImpedance(panda_model), reference, progress=False,
                                     collision=None).metadata  # fmt: skip
    # the session: the robot stopped the trial, so the run ends there with the reason
    import dataclasses

    plant = Plant(dataclasses.replace(panda, collision=low), scene=scene, substeps=2)
    law = IRLC(np.array([150.0] * 3 + [15.0] * 3), np.array([50.0] * 3 + [10.0] * 3), r_gain=[2.5] * 3 + [0.92] * 3)
    session = Session(plant, CartesianImpedance(panda_model), law, reference, rules=StopRules(max_iterations=3),
                      stop_at_reflex=True)  # fmt: skip
    result = session.run()
    assert len(result.rows) == 1 and result.stop_reason.startswith("reflex: the robot stopped trial 0 at t = ")
    assert result.rows[0]["reflex_t_s"] == pytest.approx(crossed["t"])


def test_a_run_folder_and_its_report_data_say_where_the_reflex_would_stop(panda, panda_model, tmp_path) -> None:
    """summary.jsonl's rows carry the reflex of each trial (text and time), and the report's run data passes them
    to the page (its iteration badge and the success plot's markers)."""
    import dataclasses
    import json

    from ilckit.report.data import load_run
    from ilckit.sim.scene import Scene, Shape

    position, rotation = panda_model.pose(panda.q_home)
    scene = Scene().add_table(top_height=position[2] - 0.065, center=(position[0], position[1]))
    scene.add_tool(Shape("ball", "sphere", (0.02,)))
    reference = point_to_point(position, rotation, np.array([0.0, 0.0, -0.08]), 1.5, 1e-3)
    low = CollisionThresholds((4.0, 4.0, 4.0, 25.0, 25.0, 25.0), FRANKA_ROS_COLLISION.torque, "test")
    plant = Plant(dataclasses.replace(panda, collision=low), scene=scene, substeps=2)
    law = IRLC(np.array([150.0] * 3 + [15.0] * 3), np.array([50.0] * 3 + [10.0] * 3), r_gain=[2.5] * 3 + [0.92] * 3)
    Session(plant, CartesianImpedance(panda_model), law, reference, rules=StopRules(max_iterations=2),
            out_dir=tmp_path / "run").run()  # fmt: skip
    rows = [json.loads(line) for line in (tmp_path / "run" / "summary.jsonl").read_text().splitlines()]
    assert all(r["reflex"].startswith("t = ") and r["reflex_t_s"] > 0 for r in rows)
    page = load_run(tmp_path / "run", "run")
    assert [r["reflex"] for r in page["rows"]] == [r["reflex"] for r in rows]


def test_the_thresholds_and_the_stop_are_flags_of_every_franka(tmp_path, capsys) -> None:
    from ilckit import cli

    out = str(tmp_path / "a.npz")
    argv = ["simulate", "--robot", "panda", "--duration", "2", "--quiet", "--out", out]
    assert cli.main([*argv, "--collision-force", "30,30,30,25,25,25", "--stop-at-reflex"]) == 0
    assert Trial.load(out).metadata["reflex"]["thresholds"] == {
        "force": [30.0, 30.0, 30.0, 25.0, 25.0, 25.0], "torque": list(FRANKA_ROS_COLLISION.torque), "source": "given",
    }  # fmt: skip
    assert cli.main([*argv, "--robot", "panda7", "--controller", "franka_ros2-stream",
                     "--collision-torque", "9,9,9,9,9,9,9"]) == 0  # fmt: skip
    assert Trial.load(out).metadata["reflex"]["thresholds"]["torque"] == [9.0] * 7
    capsys.readouterr()
    assert cli.main(["simulate", "--robot", "ra605", "--duration", "2", "--quiet", "--out", out,
                     "--stop-at-reflex"]) == 2  # fmt: skip
    assert "--stop-at-reflex: robot 'ra605' has no collision reflex" in capsys.readouterr()[1]
    assert cli.main([*argv, "--collision-force", "20,20"]) == 2
    assert "collision force thresholds (20.0, 20.0): give 6 finite values > 0" in capsys.readouterr()[1]


def test_a_run_the_reflex_stopped_plots_and_reports(panda, panda_model, tmp_path) -> None:
    """Stopped at trial 0 (run.json and plant.xml still written) and at trial 1 (after a learning iteration: trial 0
    commands a shallower press, IRLC's next reference presses deeper, measured 130 -> 180 N): learning.png and the
    report's data are made; the stopped row has the errors and no V; the best iteration leaves it out; a resume
    keeps it."""
    import dataclasses
    import json

    from ilckit.plotting import plot_learning
    from ilckit.report.data import load_run, read_info
    from ilckit.sim.scene import Scene, Shape

    position, rotation = panda_model.pose(panda.q_home)
    scene = Scene().add_table(top_height=position[2] - 0.065, center=(position[0], position[1]))
    scene.add_tool(Shape("ball", "sphere", (0.02,)))
    desired = point_to_point(position, rotation, np.array([0.0, 0.0, -0.08]), 1.5, 1e-3)
    start = point_to_point(position, rotation, np.array([0.0, 0.0, -0.055]), 1.5, 1e-3)
    law = IRLC(np.array([150.0] * 3 + [15.0] * 3), np.array([50.0] * 3 + [10.0] * 3), r_gain=[2.5] * 3 + [0.92] * 3)
    first = run_trial(Plant(panda, scene=scene, substeps=2), CartesianImpedance(panda_model), start, desired=desired,
                      progress=False, collision=None)  # fmt: skip
    peak = float(np.abs(estimates(first)[0][:, :3]).max())  # trial 0's largest force component, as estimated
    for name, force, stopped_at in (("at0", 4.0, 0), ("at1", 1.1 * peak, 1)):
        low = CollisionThresholds((force,) * 3 + (1e4,) * 3, (1e4,) * 7, "test")  # the force alone decides

        def session(plant: Plant, name: str = name) -> Session:
            return Session(plant, CartesianImpedance(panda_model), law, desired, rules=StopRules(max_iterations=4),
                           out_dir=tmp_path / name, stop_at_reflex=True, first_reference=start)  # fmt: skip

        result = session(Plant(dataclasses.replace(panda, collision=low), scene=scene, substeps=2)).run()
        assert result.stop_reason.startswith(f"reflex: the robot stopped trial {stopped_at} at t = ")
        assert result.best_iteration == 0  # the stopped trial is no candidate
        rows = [json.loads(line) for line in (tmp_path / name / "summary.jsonl").read_text().splitlines()]
        assert len(rows) == stopped_at + 1 and rows[-1]["stopped"] and rows[-1]["V"] is None
        assert rows[-1]["position_rms_mm"] > 0 and rows[-1]["peak_contact_force_N"] > force
        assert (tmp_path / name / "plant.xml").is_file() and "law" in read_info(tmp_path / name)
        assert plot_learning(tmp_path / name).is_file()
        assert load_run(tmp_path / name, name)["rows"][-1]["reflex"] == rows[-1]["reflex"]
        plant = Plant(dataclasses.replace(panda, collision=low), scene=scene, substeps=2)
        resumed = session(plant).run(resume=True)
        assert resumed.stop_reason == result.stop_reason and len(resumed.rows) == len(rows)


def test_streaming_into_jazzy_is_warned_by_simulate_and_learn(tmp_path, capsys) -> None:
    from ilckit import cli

    common = ["--robot", "panda7", "--controller", "franka_ros2-jazzy", "--quiet"]
    assert cli.main(["simulate", *common, "--duration", "2", "--out", str(tmp_path / "a.npz")]) == 0
    out = capsys.readouterr()[0]
    assert "warning: franka_ros2-jazzy: the published cartesian_impedance_example_controller writes its demo arc" in out
    assert cli.main(["learn", *common, "--method", "irlc", "--iterations", "1", "--duration", "2.5",
                     "--out", str(tmp_path / "run"), "--no-report"]) == 0  # fmt: skip
    err = capsys.readouterr()[1]
    assert err.count("warning: franka_ros2-jazzy:") == 1 and "franka_ros2-stream" in err
    assert cli.main(["simulate", *common, "--dt", "0.002", "--duration", "2", "--out", str(tmp_path / "b.npz")]) == 2
    assert "a Franka runs its controllers at 1 kHz" in capsys.readouterr()[1]
    assert cli.main(["check", "irlc", "--robot", "panda", "--stop-at-reflex"]) == 2
    assert "--stop-at-reflex applies to a trial (simulate, learn), not to check irlc" in capsys.readouterr()[1]
