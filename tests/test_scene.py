"""Scene objects: a table the TCP presses on, and a tool shape that carries mass."""

from __future__ import annotations

import numpy as np

from ilckit.control import CartesianImpedance
from ilckit.references import CartesianReference
from ilckit.runner import run_trial
from ilckit.sim.plant import Plant
from ilckit.sim.scene import Scene, Shape

K = np.array([150.0, 150.0, 150.0, 15.0, 15.0, 15.0])
D = np.array([50.0, 50.0, 50.0, 10.0, 10.0, 10.0])


def test_pressing_on_a_table_gives_k_times_penetration(panda, panda_model) -> None:
    """A reference 2 cm into a table: at rest the table pushes back K_z * 0.02 = 3 N (within 2 %).

    The tool is a small sphere at the TCP; the contact force seen by the robot,
    J^-T tau_ext, balances the spring on every axis.
    """
    position, rotation = panda_model.pose(panda.q_home)
    radius = 0.01
    table_top = position[2] - radius  # the sphere touches the table at the start
    scene = Scene().add_table(top_height=table_top, center=(position[0], position[1]))
    scene.add_tool(Shape("ball", "sphere", (radius,)))
    samples = 4001
    t = np.arange(samples) * 1e-3
    target = np.repeat(position[None], samples, 0)
    target[:, 2] -= 0.02
    reference = CartesianReference(t, target, np.repeat(rotation[None], samples, 0))
    trial = run_trial(Plant(panda, scene=scene), CartesianImpedance(panda_model, K, D), reference, q0=panda.q_home)
    wrench = trial["wrench_ext"][-200:].mean(axis=0)
    penetration = trial["pose"][-1, 2] - target[-1, 2]
    np.testing.assert_allclose(wrench[2], K[2] * penetration, rtol=0.02)
    np.testing.assert_allclose(wrench[2], 3.0, rtol=0.02)
    # laterally, table friction holds whatever offset the settling left: still F = K (xi - xi_d)
    deflection = trial["pose"][-1, :3] - target[-1]
    np.testing.assert_allclose(wrench[:3], K[:3] * deflection, atol=0.06)
    assert np.all(trial["pose"][:, 2] > table_top + radius - 1e-3)  # the sphere does not sink through


def test_tool_mass_is_felt_by_the_plant_only(panda, panda_model) -> None:
    """A 0.5 kg tool shape: the plant's gravity torque grows by J_v^T m g; the nominal model does not change."""
    import mujoco

    scene = Scene().add_tool(Shape("weight", "sphere", (0.02,), mass=0.5))
    plant = Plant(panda, scene=scene)
    plant.reset(panda.q_home)
    mujoco.mj_forward(plant.model, plant.data)
    jac = panda_model.jacobian(panda.q_home)
    expected = panda_model.gravity(panda.q_home) + jac[:3].T @ np.array([0.0, 0.0, 0.5 * 9.81])
    np.testing.assert_allclose(plant.data.qfrc_bias, expected, atol=1e-9)
    assert scene.tool_mass == 0.5
