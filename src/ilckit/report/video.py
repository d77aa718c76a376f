"""Short videos of chosen iterations: MuJoCo's offscreen renderer, encoded by ffmpeg (imageio-ffmpeg).

A trial records the robot's true joint positions (``q_true``); replaying them in the
run's ``plant.xml`` shows what the simulated robot did. Rendering needs an OpenGL
context without a display: MuJoCo reads ``MUJOCO_GL`` when it is first imported, so
videos are rendered in processes of their own with ``MUJOCO_GL`` set to the user's choice,
else ``egl``, else ``osmesa``. Where none works the report says so in one line.

A run films its clips as it goes (:mod:`ilckit.report.clips`, one such process per run);
:class:`Videos` renders, when the report is written, those a run did not film (older runs,
``ilckit report`` on a run made with ``--no-report``).

The clips are VP9 in WebM (every browser plays it; ffmpeg's libvpx encodes it in real
time), 320 x 240 at 12 frames per second, played at the trial's speed. Without multisampling
and with a 1024-pixel shadow map a frame takes 3-4 ms in software OpenGL (11 ms with MuJoCo's
defaults): a 6 s clip takes 0.3 s once the process has started, which takes a second.
"""

from __future__ import annotations

import base64
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from ilckit.trial import Q, T

WIDTH, HEIGHT, FPS = 320, 240, 12
BACKENDS = ("egl", "osmesa")


class _Scene:
    """The run's plant in MuJoCo's offscreen renderer: replays a trial's joint path into a WebM file."""

    def __init__(self, xml: str) -> None:
        import mujoco

        self.model = mujoco.MjModel.from_xml_string(xml)
        self.model.vis.headlight.ambient[:] = 0.35
        self.model.vis.headlight.diffuse[:] = 0.75
        self.model.vis.quality.offsamples = 0  # multisampling costs 2.3x per frame in software OpenGL
        self.model.vis.quality.shadowsize = 1024
        self.data = mujoco.MjData(self.model)
        self.renderer = mujoco.Renderer(self.model, HEIGHT, WIDTH)  # where a missing OpenGL context shows

    def camera(self, q0: np.ndarray, tcp: np.ndarray) -> object:
        """The clip's camera: the arm's outer two thirds and the tool's path ``tcp`` (N, 3), from the front right."""
        import mujoco

        self.data.qpos[: len(q0)] = q0
        mujoco.mj_forward(self.model, self.data)
        base = self.data.xpos[1]  # the first body: the arm's base (or its first link)
        centre = tcp.mean(axis=0)
        camera = mujoco.MjvCamera()
        camera.lookat[:] = 0.6 * centre + 0.4 * base
        camera.distance = float(1.3 * np.linalg.norm(centre - base) + 2.0 * np.ptp(tcp, axis=0).max() + 0.4)
        camera.azimuth, camera.elevation = 135.0, -22.0
        return camera

    def frame(self, q: np.ndarray, camera: object) -> np.ndarray:
        """The robot at joint positions ``q`` seen by ``camera``: (HEIGHT, WIDTH, 3) uint8."""
        import mujoco

        self.data.qpos[: len(q)] = q
        mujoco.mj_forward(self.model, self.data)
        self.renderer.update_scene(self.data, camera)
        return np.ascontiguousarray(self.renderer.render())

    def clip(self, q: np.ndarray, t: np.ndarray, tcp: np.ndarray, out: str) -> None:
        """Film ``q`` (N, n) at times ``t`` (N,) at FPS frames per second, played at the trial's speed, into ``out``."""
        import imageio_ffmpeg

        camera = self.camera(q[0], tcp)
        writer = imageio_ffmpeg.write_frames(
            out, (WIDTH, HEIGHT), fps=FPS, codec="libvpx-vp9", quality=None, bitrate="250k", macro_block_size=8,
            output_params=["-f", "webm", "-deadline", "realtime", "-cpu-used", "8", "-row-mt", "1"],
            ffmpeg_log_level="error",
        )  # fmt: skip
        writer.send(None)
        try:
            for k in samples(t):
                writer.send(self.frame(q[k], camera))
        finally:
            writer.close()

    def close(self) -> None:
        self.renderer.close()


def samples(t: np.ndarray) -> np.ndarray:
    """The sample shown in each frame: the first at or after each frame's time (FPS frames per second from ``t[0]``)."""
    times = np.arange(t[0], t[-1] + 1e-9, 1.0 / FPS)
    return np.minimum(np.searchsorted(t, times), len(t) - 1)


def _render(xml: str, clips: list[dict[str, np.ndarray]], outs: list[str]) -> None:
    """Render each clip's replay into its WebM file (runs in a child process; one model for all clips)."""
    scene = _Scene(xml)
    try:
        for clip, out in zip(clips, outs, strict=True):
            scene.clip(clip[Q], clip[T], clip["tcp"], out)
    finally:
        scene.close()


def one_line(exc: BaseException) -> str:
    """``Type: message``, its first line."""
    return (f"{type(exc).__name__}: {exc}".splitlines() or [type(exc).__name__])[0]


def failure_note(tried: list[str]) -> str:
    """The report's one line when no backend could render (``tried``: ``MUJOCO_GL=b: error`` each)."""
    gl = any(word in " ".join(tried) for word in ("GL", "gl", "context", "display", "EGL"))
    what = "no OpenGL context for MuJoCo's offscreen renderer" if gl else "the videos could not be rendered"
    return f"{what} ({'; '.join(tried)}): the videos are left out"


def gl_env(backend: str) -> dict[str, str]:
    """This process's environment with ``MUJOCO_GL=backend`` for a rendering process.

    MuJoCo's egl and osmesa backends require ``PYOPENGL_PLATFORM`` unset or their own (and
    set it at import); where the user chose no ``MUJOCO_GL``, ilckit picks the backend, so
    a ``PYOPENGL_PLATFORM`` inherited from elsewhere would make it fail: it is left out.
    """
    env = {**os.environ, "MUJOCO_GL": backend}
    if not os.environ.get("MUJOCO_GL"):
        env.pop("PYOPENGL_PLATFORM", None)
    return env


def backends() -> list[str]:
    """The ``MUJOCO_GL`` values to try in order: the user's, else egl then osmesa."""
    user = os.environ.get("MUJOCO_GL")
    return [user] if user else list(BACKENDS)


def _child(job: str) -> int:
    """Entry point of a rendering process: ``python -m ilckit.report.video JOB.npz``."""
    import json

    with np.load(job) as data:
        spec = json.loads(bytes(data["spec"]).decode())
        clips = [{key: data[f"{key}{k}"] for key in ("q", "t", "tcp")} for k in range(len(spec["outs"]))]
    try:
        _render(spec["xml"], clips, spec["outs"])
    except Exception as exc:  # noqa: BLE001 - the parent reads the one line and the code
        print(one_line(exc), file=sys.stderr)
        return 3
    return 0


def _start(backend: str, jobs: list[Path]) -> list[subprocess.Popen[bytes]]:
    """Start one child process per job file with ``MUJOCO_GL=backend``."""
    return [
        subprocess.Popen(
            [sys.executable, "-m", "ilckit.report.video", str(job)],
            env=gl_env(backend),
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
        self.backends = backends()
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
            return [None] * len(self.outs), failure_note(tried)
        finally:
            self._tmp.cleanup()


if __name__ == "__main__":
    sys.exit(_child(sys.argv[1]))
