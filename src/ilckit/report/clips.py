"""Clips filmed while a learning run goes on, so that its report only embeds finished files.

A :class:`Filming` (what :class:`~ilckit.session.Session` starts with ``videos=True``) keeps one
rendering process for the run: it starts after trial 0, while trial 1 runs on the other core,
and is handed each iteration the report will show as soon as that iteration has run:
iteration 0, the first success, and the last (known when its stop reason is). The process
replays the trial's joint path in the run's ``plant.xml`` (:mod:`ilckit.report.video`) into
``clips/iteration_NNN.webm``, written to a temporary name and renamed, so a file there is whole.

The joint path is handed over in ``clips/job_NNN.npz`` (uncompressed, removed once filmed), so
filming starts before the trial's compressed file is written. ``clips/`` also holds
``requested`` (the iterations handed over, a line each), ``renderer.pid``, ``renderer.log``
(the process's own account: the backend it uses, what failed) and, where rendering failed,
``iteration_NNN.error`` or ``error.json`` (no backend could make an OpenGL context:
``{"gl": the user's MUJOCO_GL, "note": the report's line}``; remove it to try again under the
same ``MUJOCO_GL``). The report (:func:`collect`) waits for requested clips while their
process lives, and renders itself what is missing (older runs, a run reported with another
``MUJOCO_GL``, an interrupted one).

The process (:mod:`ilckit.report.renderer`) tries ``MUJOCO_GL`` (the user's, else egl, then
osmesa). It publishes a file only while ``renderer.pid`` names it, so a renderer left over from an
earlier run in the same folder (a killed ``reproduce``) writes nothing into the next one; a new run
stops it first. It holds ``clips/renderer.lock`` (``flock``) for as long as it runs, which is how
another process tells that it does (no pid is trusted alone: pids are reused). On Windows nothing is
filmed during the run (no ``flock``, no ``execve``): the report renders. A process that handed
clips over waits for them (a minute at most) before it exits, unless it leaves with ``os._exit``
(``reproduce``'s seed workers): a report then waits for them through the lock.
"""

from __future__ import annotations

import atexit
import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from ilckit.io.outputs import write_whole
from ilckit.report.video import backends, gl_env
from ilckit.trial import POSE, Q_TRUE, T, Trial

CLIPS = "clips"
_REST, _TRIED, _USER = "ILCKIT_GL_REST", "ILCKIT_GL_TRIED", "ILCKIT_GL_USER"
_MODULE = "ilckit.report.renderer"  # the rendering process (its command line names it)
#: The rendering processes started by this process, by resolved run directory.
_LIVE: dict[str, subprocess.Popen[bytes]] = {}


def clip_path(run_dir: Path, i: int) -> Path:
    """Where iteration ``i``'s clip is."""
    return run_dir / CLIPS / f"iteration_{i:03d}.webm"


def _job(run_dir: Path, i: int) -> Path:
    """The joint path of iteration ``i`` handed to the rendering process (the trial's file is read without it)."""
    return run_dir / CLIPS / f"job_{i:03d}.npz"


def chosen(rows: list[dict[str, object]]) -> dict[int, str]:
    """The iterations a report films, each with its caption: iteration 0, the first success, the last."""
    iterations = [int(r["iteration"]) for r in rows if isinstance(r.get("iteration"), int)]  # type: ignore[arg-type]
    if not iterations:
        return {}
    out = {iterations[0]: f"iteration {iterations[0]}"}
    success = [int(r["iteration"]) for r in rows if r.get("success") and isinstance(r.get("iteration"), int)]  # type: ignore[arg-type]
    if success:
        out.setdefault(success[0], f"iteration {success[0]}: first success")
    out.setdefault(iterations[-1], f"iteration {iterations[-1]}: the last")
    return out


def drawable(xml: str) -> bool:
    """Whether a plant has robot shapes to draw (a URDF without geometry has none: no black clip).

    sim/mjcf.py names the robot's own shapes ``LINK_col<k>`` and ``LINK_vis<k>``.
    """
    import re

    return re.search(r'<geom [^>]*name="[^"]+_(?:col|vis)\d+"', xml) is not None


def _key(run_dir: Path) -> str:
    return str(run_dir.resolve())


def _pid(run_dir: Path) -> int:
    try:
        return int((run_dir / CLIPS / "renderer.pid").read_text())
    except (OSError, ValueError):
        return -1


def _holder(run_dir: Path) -> int | None:
    """The pid of the process holding the folder's ``renderer.lock``, or None where none holds it.

    A renderer takes the lock (``flock``) when it starts and holds it until it ends, across
    its replacements by the next backend, and writes its pid into it; a lock cannot outlive
    its process, so neither a reused pid nor a zombie passes for a renderer.
    """
    try:
        import fcntl
    except ImportError:  # Windows: nothing films during a run
        return None
    try:
        with (run_dir / CLIPS / "renderer.lock").open("rb") as handle:
            try:
                fcntl.flock(handle, fcntl.LOCK_SH | fcntl.LOCK_NB)
            except BlockingIOError:  # held: a renderer runs
                try:
                    return int(handle.read() or b"0") or 0
                except ValueError:
                    return 0
            except OSError:  # no locks on this file system (NFS without lockd): no renderer is known to run
                return None
            fcntl.flock(handle, fcntl.LOCK_UN)
            return None
    except OSError:
        return None


def _is_renderer(pid: int, run_dir: Path) -> bool:
    """Whether ``pid`` is this module rendering ``run_dir`` (where /proc can tell; elsewhere the lock's word)."""
    if pid <= 1 or pid == os.getpid():
        return False
    proc = Path(f"/proc/{pid}/cmdline")
    if not Path("/proc/self/cmdline").exists():
        return True
    try:
        words = proc.read_bytes().split(b"\0")
    except OSError:
        return False
    return _MODULE.encode() in words and _key(run_dir).encode() in words


def _renderer(run_dir: Path) -> int | None:
    """The pid of the renderer holding ``run_dir``'s lock (0: it has not written it yet), or None.

    A process holding the lock whose command line is not this module on this folder is none.
    """
    pid = _holder(run_dir)
    return pid if pid == 0 or (pid is not None and _is_renderer(pid, run_dir)) else None


def running(run_dir: Path) -> bool:
    """Whether a rendering process of ``run_dir`` still runs (this process's own child, or one holding its lock)."""
    own = _LIVE.get(_key(run_dir))
    if own is not None and own.poll() is None:
        return True
    if own is not None:
        _LIVE.pop(_key(run_dir), None)  # reaped: no zombie stays in a long session
    return _renderer(run_dir) is not None


def stop(run_dir: Path, *, grace: float = 0.0) -> None:
    """Stop the rendering process of ``run_dir`` if one runs, and wait (5 s at most) until it has.

    This process's own child is given ``grace`` seconds to finish what it was handed; another
    process's renderer (one a killed run left) is stopped at once.
    """
    own = _LIVE.pop(_key(run_dir), None)
    if own is not None:
        _hang_up(own)
        with contextlib.suppress(subprocess.TimeoutExpired):
            own.wait(timeout=grace)
        if own.poll() is None:
            own.terminate()
            try:
                own.wait(timeout=5)
            except subprocess.TimeoutExpired:
                own.kill()
                own.wait()
    end, signalled = time.monotonic() + 5.0, False
    while (pid := _renderer(run_dir)) is not None and time.monotonic() < end:
        if pid and not signalled:  # 0: it holds the lock but has not written its pid yet
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGTERM)
            signalled = True
        time.sleep(0.02)


#: ilckit's own files in a run's clips folder (a fresh run removes these, and nothing else; the lock
#: only when no renderer holds it).
_OURS = ("iteration_*.webm", "iteration_*.error", "job_*.npz", ".job_*", ".iteration_*", ".error.json.*",
         ".renderer.pid.*", "requested", "renderer.pid", "renderer.log", "error.json")  # fmt: skip


def discard(run_dir: Path) -> None:
    """Stop the folder's renderer and remove its clips (a fresh run starts in the folder); other files stay."""
    stop(run_dir)
    folder = run_dir / CLIPS
    for pattern in _OURS:
        for path in folder.glob(pattern):
            with contextlib.suppress(OSError):
                path.unlink()
    _drop_lock(run_dir)
    with contextlib.suppress(OSError):
        folder.rmdir()  # only if it is empty now


def _drop_lock(run_dir: Path) -> None:
    """Remove a lock file no renderer holds (a new renderer then starts from an empty one: no stale pid in it)."""
    if _holder(run_dir) is None:
        with contextlib.suppress(OSError):
            (run_dir / CLIPS / "renderer.lock").unlink()


def _hang_up(proc: subprocess.Popen[bytes]) -> None:
    """Close the pipe to a renderer: it finishes what it was handed and exits."""
    if proc.stdin is not None:
        with contextlib.suppress(OSError):
            proc.stdin.close()
        proc.stdin = None


@atexit.register
def _finish() -> None:  # the clips handed over are finished before this process ends (or a minute passes)
    end = time.monotonic() + 60.0
    for proc in list(_LIVE.values()):
        _hang_up(proc)
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(timeout=max(0.0, end - time.monotonic()))


class Filming:
    """The rendering process of one run directory, handed the iterations to film as they run.

    Nothing here stops the run: a clip that cannot be handed over is left to the report.

    Args:
        run_dir: The run directory (``plant.xml`` and the trials are read from it).
        rows: The rows already written (a resumed run): clips of iteration 0 or the first
            success that are missing are requested at once.
    """

    def __init__(self, run_dir: Path, rows: list[dict[str, object]] | None = None) -> None:
        self.run_dir = run_dir
        self.folder = run_dir / CLIPS
        self._proc: subprocess.Popen[bytes] | None = None
        self._rows: list[dict[str, object]] = list(rows or [])
        xml = run_dir / "plant.xml"
        if os.name == "nt" or not xml.is_file() or not drawable(xml.read_text(encoding="utf-8")):
            return  # nothing to draw (the report says why), or no filming here (the report renders)
        stop(run_dir, grace=2.0)  # the earlier part's renderer (what it has not filmed is asked again below)
        self.folder.mkdir(exist_ok=True)
        stale_names = ("requested", "error.json", "renderer.pid", "renderer.log", "job_*.npz", ".job_*", ".iteration_*",
                       ".error.json.*", ".renderer.pid.*")  # fmt: skip
        for pattern in stale_names:
            for stale in self.folder.glob(pattern):
                stale.unlink(missing_ok=True)
        order = backends()
        env = {**gl_env(order[0]), _REST: json.dumps(order[1:]), _TRIED: "[]", _USER: os.environ.get("MUJOCO_GL", "")}
        with (self.folder / "renderer.log").open("wb") as log:
            self._proc = subprocess.Popen(
                [sys.executable, "-m", _MODULE, _key(run_dir)],
                stdin=subprocess.PIPE, stdout=log, stderr=log, env=env,
            )  # fmt: skip
        _LIVE[_key(run_dir)] = self._proc
        try:
            write_whole(self.folder / "renderer.pid", f"{self._proc.pid}\n")
        except OSError:
            stop(run_dir)
            self._proc = None
            raise
        done = [r for r in self._rows if isinstance(r.get("iteration"), int)]
        success = [r for r in done if r.get("success")]
        earlier = dict.fromkeys(int(r["iteration"]) for r in done[:1] + success[:1])  # type: ignore[call-overload]
        for i in earlier:  # the earlier part's iteration 0 and first success, where it filmed none
            if not clip_path(run_dir, i).is_file():
                self._request(i)

    def after(self, row: dict[str, object], trial: Trial) -> None:
        """``trial`` ran and ``row`` is its summary: film it if the report will show it."""
        earlier = self._rows
        self._rows = [*earlier, row]
        i = int(row["iteration"])  # type: ignore[call-overload]
        first_success = bool(row.get("success")) and not any(r.get("success") for r in earlier)
        if not earlier or first_success or row.get("stop_reason"):
            self._request(i, trial)

    def _request(self, i: int, trial: Trial | None = None) -> None:
        proc = self._proc
        if proc is None or proc.stdin is None:
            return
        if proc.poll() is not None:  # it stopped (no OpenGL context: error.json says so)
            self._hang_up()
            return
        clip_path(self.run_dir, i).unlink(missing_ok=True)
        (self.folder / f"iteration_{i:03d}.error").unlink(missing_ok=True)
        try:
            if trial is not None:
                partial = self.folder / f".job_{i:03d}.npz"
                with partial.open("wb") as handle:
                    np.savez(handle, q=trial[Q_TRUE], t=trial[T], tcp=np.asarray(trial[POSE])[:, :3])
                partial.replace(_job(self.run_dir, i))
            with (self.folder / "requested").open("a") as handle:
                handle.write(f"{i}\n")
            proc.stdin.write(f"{i}\n".encode())
            proc.stdin.flush()
        except OSError:  # a full disk, or the process stopped meanwhile: the report renders this one
            (self.folder / f".job_{i:03d}.npz").unlink(missing_ok=True)
            _job(self.run_dir, i).unlink(missing_ok=True)
            self._hang_up()

    def _hang_up(self) -> None:
        if self._proc is not None:
            _hang_up(self._proc)

    def close(self) -> None:
        """No more iterations: the process finishes what it was handed and exits (nobody waits here).

        Clips left by an earlier, resumed part of the run that the report no longer shows are removed.
        """
        if self._proc is None:
            return
        self._hang_up()
        if self._proc.poll() is not None or (self.folder / "error.json").exists():  # it stopped early
            _drop_jobs(self.folder)
        keep = set(chosen(self._rows))
        for path in [*self.folder.glob("iteration_*.webm"), *self.folder.glob("iteration_*.error")]:
            stem = path.name.split(".")[0]
            if stem[10:].isdigit() and int(stem[10:]) not in keep:
                path.unlink(missing_ok=True)


def _drop_jobs(folder: Path) -> None:
    """Remove the joint paths handed over (a renderer that stopped will film none of them)."""
    for job in folder.glob("job_*.npz"):
        with contextlib.suppress(OSError):
            job.unlink()


def requested(run_dir: Path) -> set[int]:
    """The iterations handed to the run's rendering process."""
    try:
        return {int(line) for line in (run_dir / CLIPS / "requested").read_text().split()}
    except (OSError, ValueError):
        return set()


def collect(run_dir: Path, iterations: list[int], *, deadline: float) -> tuple[dict[int, Path], list[int], str]:
    """The clips filmed during the run: ``(ready, missing, note)``.

    Waits for each requested clip while its process runs, until ``deadline``
    (``time.monotonic()``; shared by every run of a report), then stops the process.
    ``missing`` are the iterations to render now; ``note`` is the run's one line where its
    process could make no OpenGL context under the same ``MUJOCO_GL`` as now (nothing is then
    missing: rendering again would fail the same way).
    """
    folder = run_dir / CLIPS
    asked = requested(run_dir)
    waiting = [i for i in iterations if i in asked]
    while True:
        waiting = [i for i in waiting if not (clip_path(run_dir, i).is_file() or _error_file(run_dir, i).is_file())]
        if not waiting or _error(folder) is not None or not running(run_dir):
            break
        if time.monotonic() > deadline:  # this process's own renderer is stopped; another run's is left alone
            if _key(run_dir) in _LIVE:
                stop(run_dir)
            break
        time.sleep(0.02)
    ready = {i: clip_path(run_dir, i) for i in iterations if clip_path(run_dir, i).is_file()}
    if _error(folder) is not None or not running(run_dir):
        _drop_jobs(folder)
    note = gl_failure(run_dir)
    return ready, [] if note else [i for i in iterations if i not in ready], note


def gl_failure(run_dir: Path) -> str:
    """The run's one line where its renderer could not start under the same ``MUJOCO_GL`` as now, or "".

    That is no OpenGL context with any backend, or a scene that would not load: rendering here
    would fail the same way, so the report says so and leaves the videos out.
    """
    folder = run_dir / CLIPS
    error = _error(folder)
    if error is None or error.get("gl") != os.environ.get("MUJOCO_GL", "") or not error.get("note"):
        return ""
    return f"{error['note']} (the run's {folder / 'error.json'}: remove it to try again)"


def _error_file(run_dir: Path, i: int) -> Path:
    return run_dir / CLIPS / f"iteration_{i:03d}.error"


def _error(folder: Path) -> dict[str, object] | None:
    try:
        value = json.loads((folder / "error.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return value if isinstance(value, dict) else None


__all__ = ["CLIPS", "Filming", "chosen", "clip_path", "collect", "discard", "drawable", "gl_failure", "requested",
           "running", "stop"]  # fmt: skip
