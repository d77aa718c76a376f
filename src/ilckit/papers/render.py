"""Stills of a scenario's first and last iteration, rendered by MuJoCo in a subprocess (a headless GL may crash)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ilckit.papers.runs import LearningRun
from ilckit.scenarios.base import Scenario
from ilckit.trial import Q_TRUE

_RENDER_SCRIPT = """
import sys
import mujoco
import numpy as np
xml, poses, out = sys.argv[1], sys.argv[2], sys.argv[3]
lookat = [float(v) for v in sys.argv[4:7]]
model = mujoco.MjModel.from_xml_path(xml)
data = mujoco.MjData(model)
renderer = mujoco.Renderer(model, 360, 480)
camera = mujoco.MjvCamera()
camera.lookat[:] = lookat
camera.distance, camera.azimuth, camera.elevation = 0.32, 135.0, -20.0
saved = np.load(poses)
images = []
for q in saved["q"]:
    data.qpos[: len(q)] = q
    mujoco.mj_forward(model, data)
    renderer.update_scene(data, camera)
    images.append(renderer.render().copy())
np.save(out, np.stack(images))
"""


def render_stills(scenario: Scenario, runs: list[LearningRun], path: Path, lookat: tuple[float, float, float]) -> str:
    """A rendered still of the tool at the end of iteration 0 and of the first success (cf. Figs. 4, 9).

    Rendering runs in a child process with ``MUJOCO_GL=egl`` (an off-screen context; set
    ``MUJOCO_GL=osmesa`` to use OSMesa instead). Without one it returns a note, never raises.
    """
    import os
    import tempfile

    poses, titles = [], []
    for run in runs:
        for i, label in ((0, "iteration 0"), (run.iterations_to_success, "first success")):
            if i is not None:
                poses.append(run.trial(i)[Q_TRUE][-1])
                titles.append(f"{run.name}: {label} ({i})")
    with tempfile.TemporaryDirectory() as tmp:
        xml, saved, images = Path(tmp) / "scene.xml", Path(tmp) / "q.npz", Path(tmp) / "images.npy"
        xml.write_text(scenario.plant.xml)
        np.savez(saved, q=np.array(poses))
        env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
        command = [sys.executable, "-c", _RENDER_SCRIPT, str(xml), str(saved), str(images), *map(str, lookat)]
        try:
            done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=180, check=False)
        except (OSError, subprocess.TimeoutExpired) as exc:
            return f"no rendered still: the renderer did not run ({exc})"
        if done.returncode != 0 or not images.exists():
            reason = (done.stderr.strip().splitlines() or ["unknown"])[-1]
            return f"no rendered still: no off-screen OpenGL context here ({reason})"
        stills = np.load(images)
    fig = Figure(figsize=(4 * len(stills), 3.4))
    axes = fig.subplots(1, len(stills), squeeze=False)
    for ax, image, title in zip(axes[0], stills, titles, strict=True):
        ax.imshow(image)
        ax.set_title(title, fontsize=9)
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return str(path)
