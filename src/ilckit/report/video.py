"""Short videos of chosen iterations: MuJoCo's offscreen renderer, encoded by ffmpeg (imageio-ffmpeg).

A trial records the robot's true joint positions (``q_true``); replaying them in the
run's ``plant.xml`` shows what the simulated robot did. Rendering needs an OpenGL
context without a display: MuJoCo reads ``MUJOCO_GL`` when it is first imported, so
each video is rendered in a fresh process with ``MUJOCO_GL`` set to the user's choice,
else ``egl``, else ``osmesa``. Where none works the report says so in one line.

The clips are VP9 in WebM (every browser plays it; ffmpeg's libvpx encodes it in real
time), 320 x 240 at 12 frames per second, played at the trial's speed. Without multisampling
and with a 1024-pixel shadow map a frame takes 4 ms in software OpenGL (11 ms with MuJoCo's
defaults), which keeps the report's time within a tenth of the run's.
"""

from __future__ import annotations

import base64
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

WIDTH, HEIGHT, FPS = 320, 240, 12
BACKENDS = ("egl", "osmesa")


def _render(xml: str, clips: list[dict[str, np.ndarray]], outs: list[str]) -> None:
    """Render each clip's replay into its WebM file (runs in a child process; one model for all clips)."""
    import imageio_ffmpeg
    import mujoco

    model = mujoco.MjModel.from_xml_string(xml)
    model.vis.headlight.ambient[:] = 0.35
    model.vis.headlight.diffuse[:] = 0.75
    model.vis.quality.offsamples = 0  # multisampling costs 2.3x per frame in software OpenGL
    model.vis.quality.shadowsize = 1024
    data = mujoco.MjData(model)
    renderer = mujoco.Renderer(model, HEIGHT, WIDTH)
    try:
        for clip, out in zip(clips, outs, strict=True):
            q, t, tcp = clip["q"], clip["t"], clip["tcp"]
            data.qpos[: q.shape[1]] = q[0]
            mujoco.mj_forward(model, data)
            base = data.xpos[1]  # the first body: the arm's base (or its first link)
            centre = tcp.mean(axis=0)
            camera = mujoco.MjvCamera()  # the arm's outer two thirds and the task, from the front right, above
            camera.lookat[:] = 0.6 * centre + 0.4 * base
            camera.distance = float(1.3 * np.linalg.norm(centre - base) + 2.0 * np.ptp(tcp, axis=0).max() + 0.4)
            camera.azimuth, camera.elevation = 135.0, -22.0
            times = np.arange(t[0], t[-1] + 1e-9, 1.0 / FPS)
            samples = np.minimum(np.searchsorted(t, times), len(t) - 1)
            writer = imageio_ffmpeg.write_frames(
                out, (WIDTH, HEIGHT), fps=FPS, codec="libvpx-vp9", quality=None, bitrate="250k", macro_block_size=8,
                output_params=["-deadline", "realtime", "-cpu-used", "8", "-row-mt", "1"], ffmpeg_log_level="error",
            )  # fmt: skip
            writer.send(None)
            try:
                for k in samples:
                    data.qpos[: q.shape[1]] = q[k]
                    mujoco.mj_forward(model, data)
                    renderer.update_scene(data, camera)
                    writer.send(np.ascontiguousarray(renderer.render()))
            finally:
                writer.close()
    finally:
        renderer.close()


def _child(job: str) -> int:
    """Entry point of a rendering process: ``python -m ilckit.report.video JOB.npz``."""
    import json

    with np.load(job) as data:
        spec = json.loads(bytes(data["spec"]).decode())
        clips = [{key: data[f"{key}{k}"] for key in ("q", "t", "tcp")} for k in range(len(spec["outs"]))]
    try:
        _render(spec["xml"], clips, spec["outs"])
    except Exception as exc:  # noqa: BLE001 - the parent reads the one line and the code
        print(f"{type(exc).__name__}: {exc}".splitlines()[0], file=sys.stderr)
        return 3
    return 0


def _start(backend: str, jobs: list[Path]) -> list[subprocess.Popen[bytes]]:
    """Start one child process per job file with ``MUJOCO_GL=backend``."""
    env = {**os.environ, "MUJOCO_GL": backend}
    return [
        subprocess.Popen(
            [sys.executable, "-m", "ilckit.report.video", str(job)],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )  # fmt: skip
        for job in jobs
    ]


def _wait(procs: list[subprocess.Popen[bytes]]) -> list[str]:
    """Each process's error line, or ``""``."""
    errors = []
    for proc in procs:
        _, err = proc.communicate(timeout=900)
        lines = err.decode(errors="replace").strip().splitlines()
        errors.append("" if proc.returncode == 0 else (lines or [f"exit code {proc.returncode}"])[-1])
    return errors


class Videos:
    """Videos rendering in the background: :meth:`result` waits for them.

    The jobs are shared out over ``workers`` processes, started at once, so the report can
    load its data meanwhile. A backend whose processes all fail is taken as unavailable and
    the next one is tried (in :meth:`result`).

    Args:
        jobs: Each with ``xml`` (MJCF text), ``q`` (N, n), ``t`` (N,) and ``tcp`` (N, 3).
        workers: Processes rendering at once.
    """

    def __init__(self, jobs: list[dict[str, object]], *, workers: int = 2) -> None:
        import json

        self._tmp = tempfile.TemporaryDirectory()
        tmp = Path(self._tmp.name)
        self.outs = [tmp / f"clip{k}.webm" for k in range(len(jobs))]
        shares: dict[tuple[int, str], list[int]] = {}
        for k, job in enumerate(jobs):  # each process takes clips of one model
            shares.setdefault((k % max(1, workers), str(job["xml"])), []).append(k)
        self.files: list[tuple[Path, list[int]]] = []
        for w, ((_, xml), ks) in enumerate(shares.items()):
            arrays = {f"{key}{i}": jobs[k][key] for i, k in enumerate(ks) for key in ("q", "t", "tcp")}
            spec = json.dumps({"xml": xml, "outs": [str(self.outs[k]) for k in ks]}).encode()
            self.files.append((tmp / f"job{w}.npz", ks))
            np.savez(self.files[-1][0], spec=np.frombuffer(spec, dtype=np.uint8), **arrays)  # type: ignore[arg-type]
        user = os.environ.get("MUJOCO_GL")
        self.backends = [user] if user else list(BACKENDS)
        self._procs = _start(self.backends[0], [path for path, _ in self.files]) if jobs else []

    def result(self) -> tuple[list[str | None], str]:
        """One data URI (``data:video/webm;base64,...``) per job, None where it failed, and a note.

        The note names the failed clips (``""`` if none), or is the one-line reason when no
        OpenGL context could be made with any backend (every URI None).
        """
        try:
            if not self.outs:
                return [], ""
            tried = []
            for k, backend in enumerate(self.backends):
                procs = self._procs if k == 0 else _start(backend, [path for path, _ in self.files])
                errors = _wait(procs)
                if all(errors):
                    tried.append(f"MUJOCO_GL={backend}: {errors[0]}")
                    continue
                failed = {i: err for (_, ks), err in zip(self.files, errors, strict=True) if err for i in ks}
                uris = [
                    None if i in failed or not out.is_file()
                    else "data:video/webm;base64," + base64.b64encode(out.read_bytes()).decode("ascii")
                    for i, out in enumerate(self.outs)
                ]  # fmt: skip
                return uris, "; ".join(f"clip {i}: {e}" for i, e in failed.items())
            gl = any(word in " ".join(tried) for word in ("GL", "gl", "context", "display", "EGL"))
            what = "no OpenGL context for MuJoCo's offscreen renderer" if gl else "the videos could not be rendered"
            return [None] * len(self.outs), f"{what} ({'; '.join(tried)}): the videos are left out"
        finally:
            self._tmp.cleanup()


if __name__ == "__main__":
    sys.exit(_child(sys.argv[1]))
