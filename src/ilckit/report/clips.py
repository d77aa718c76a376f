"""Clips filmed while a learning run goes on, so that its report only embeds finished files.

A :class:`Filming` (what :class:`~ilckit.session.Session` starts with ``videos=True``) keeps one
rendering process for the run: it starts after trial 0 is written, while trial 1 runs on the
other core, and is handed each iteration the report will show as soon as that iteration is
written: iteration 0, the first success, and the last (known when its stop reason is). The
process replays the trial's joint path in the run's ``plant.xml`` (:mod:`ilckit.report.video`) into
``clips/iteration_NNN.webm``, written to a temporary name and renamed, so a file there is whole.

The joint path of an iteration is handed over in ``clips/job_NNN.npz`` (uncompressed, removed
once filmed), so that filming starts before the trial's compressed file is written: the last
clip is then the only thing a report waits for, and it starts 0.13 s sooner (a 6 s trial).
``clips/`` also holds ``requested`` (the iterations handed over, a line each), ``renderer.pid``
and, where rendering failed, ``iteration_NNN.error`` or ``error.json`` (no backend could make an
OpenGL context: ``{"gl": the user's MUJOCO_GL, "note": the report's line}``). The report
(:func:`collect`) waits for requested clips while their process lives, and renders itself what
is missing (older runs, a run reported with another ``MUJOCO_GL``, an interrupted one).

The process tries ``MUJOCO_GL`` (the user's, else egl, then osmesa) by replacing itself with the
next backend when the first cannot make a context; it has read no job before it does.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from ilckit.report.video import backends, failure_note, one_line
from ilckit.trial import Trial

CLIPS = "clips"
_REST, _TRIED, _USER = "ILCKIT_GL_REST", "ILCKIT_GL_TRIED", "ILCKIT_GL_USER"
#: The rendering processes started here (kept so that none is collected while it runs).
_LIVE: list[subprocess.Popen[bytes]] = []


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


class Filming:
    """The rendering process of one run directory, handed the iterations to film as they are written.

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
        if not xml.is_file() or not drawable(xml.read_text(encoding="utf-8")):
            return  # nothing to draw: the report says why
        self.folder.mkdir(exist_ok=True)
        for stale in ("requested", "error.json", *(p.name for p in self.folder.glob("job_*.npz"))):
            (self.folder / stale).unlink(missing_ok=True)
        order = backends()
        env = {**os.environ, "MUJOCO_GL": order[0], _REST: json.dumps(order[1:]), _TRIED: "[]",
               _USER: os.environ.get("MUJOCO_GL", "")}  # fmt: skip
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "ilckit.report.clips", str(run_dir)],
            stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
        )  # fmt: skip
        _LIVE[:] = [proc for proc in _LIVE if proc.poll() is None] + [self._proc]
        (self.folder / "renderer.pid").write_text(f"{self._proc.pid}\n")
        done = [r for r in self._rows if isinstance(r.get("iteration"), int)]
        success = [r for r in done if r.get("success")]
        earlier = dict.fromkeys(int(r["iteration"]) for r in done[:1] + success[:1])  # type: ignore[call-overload]
        for i in earlier:  # the earlier part's iteration 0 and first success, where it filmed none
            if not clip_path(run_dir, i).is_file():
                self._request(i)

    def after(self, row: dict[str, object], trial: Trial) -> None:
        """``trial`` ran and ``row`` is its summary: film it if the report will show it.

        The joint path goes to the process in a file of its own (uncompressed, deleted once
        filmed), so filming starts before the trial's compressed ``.npz`` is written.
        """
        earlier = self._rows
        self._rows = [*earlier, row]
        i = int(row["iteration"])  # type: ignore[call-overload]
        first_success = bool(row.get("success")) and not any(r.get("success") for r in earlier)
        if not earlier or first_success or row.get("stop_reason"):
            self._request(i, trial)

    def _request(self, i: int, trial: Trial | None = None) -> None:
        if self._proc is None or self._proc.stdin is None:
            return
        clip_path(self.run_dir, i).unlink(missing_ok=True)
        (self.folder / f"iteration_{i:03d}.error").unlink(missing_ok=True)
        if trial is not None:
            partial = self.folder / f".job_{i:03d}.npz"
            with partial.open("wb") as handle:
                np.savez(handle, q=trial["q_true"], t=trial["t"], tcp=np.asarray(trial["pose"])[:, :3])
            partial.replace(_job(self.run_dir, i))
        with (self.folder / "requested").open("a") as handle:
            handle.write(f"{i}\n")
        try:
            self._proc.stdin.write(f"{i}\n".encode())
            self._proc.stdin.flush()
        except (BrokenPipeError, OSError):  # it stopped (no OpenGL context): the report finds error.json
            self._proc.stdin = None

    def close(self) -> None:
        """No more iterations: the process finishes what it was handed and exits (nobody waits here).

        Clips left by an earlier, resumed part of the run that the report no longer shows are removed.
        """
        if self._proc is None:
            return
        if self._proc.stdin is not None:
            try:
                self._proc.stdin.close()
            except OSError:
                pass
            self._proc.stdin = None
        keep = set(chosen(self._rows))
        for path in self.folder.glob("iteration_*"):
            stem = path.name.split(".")[0]
            if stem[10:].isdigit() and int(stem[10:]) not in keep:
                path.unlink(missing_ok=True)


def requested(run_dir: Path) -> set[int]:
    """The iterations handed to the run's rendering process."""
    try:
        return {int(line) for line in (run_dir / CLIPS / "requested").read_text().split()}
    except (OSError, ValueError):
        return set()


def _alive(pid: int) -> bool:
    """Whether the rendering process ``pid`` still runs (a zombie, or another program under its pid, does not)."""
    if pid <= 0:  # no pid file (kill(-1, 0) would ask about every process)
        return False
    try:
        os.kill(pid, 0)
    except (OSError, OverflowError):
        return False
    proc = Path(f"/proc/{pid}")
    if not proc.is_dir():  # no /proc (macOS): the pid alone
        return True
    try:
        state = (proc / "stat").read_text().rsplit(")", 1)[1].split()[0]
        cmdline = (proc / "cmdline").read_bytes()
    except (OSError, IndexError):
        return False
    # while it replaces itself with the next backend the command line can read empty for a moment
    return state != "Z" and (not cmdline or b"ilckit.report.clips" in cmdline)


def collect(run_dir: Path, iterations: list[int], *, timeout: float = 300.0) -> tuple[dict[int, Path], list[int], str]:
    """The clips filmed during the run: ``(ready, missing, note)``.

    Waits for each requested clip while its process lives (at most ``timeout`` seconds in all).
    ``missing`` are the iterations to render now; ``note`` is the run's one line where its
    process could make no OpenGL context under the same ``MUJOCO_GL`` as now (nothing is then
    missing: rendering again would fail the same way).
    """
    folder = run_dir / CLIPS
    asked = requested(run_dir)
    try:
        pid = int((folder / "renderer.pid").read_text())
    except (OSError, ValueError):
        pid = -1
    end = time.monotonic() + timeout
    ready: dict[int, Path] = {}
    waiting = [i for i in iterations if i in asked]
    while True:
        for i in list(waiting):
            if clip_path(run_dir, i).is_file() or (folder / f"iteration_{i:03d}.error").is_file():
                waiting.remove(i)
        error = _error(folder)
        if not waiting or error is not None or not _alive(pid) or time.monotonic() > end:
            break
        time.sleep(0.02)
    for i in iterations:
        if clip_path(run_dir, i).is_file():
            ready[i] = clip_path(run_dir, i)
    error = _error(folder)
    if error is not None and error.get("gl") == os.environ.get("MUJOCO_GL", ""):
        return ready, [], str(error.get("note", ""))
    return ready, [i for i in iterations if i not in ready], ""


def _error(folder: Path) -> dict[str, object] | None:
    try:
        value = json.loads((folder / "error.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return value if isinstance(value, dict) else None


def _serve(run_dir: Path) -> int:
    """The rendering process: film each iteration number read from stdin until it closes."""
    folder = run_dir / CLIPS
    tried: list[str] = json.loads(os.environ.get(_TRIED, "[]"))
    try:
        from ilckit.report.video import _Scene

        scene = _Scene((run_dir / "plant.xml").read_text(encoding="utf-8"))
    except Exception as exc:  # noqa: BLE001 - every failure to start is one line in the report
        tried.append(f"MUJOCO_GL={os.environ.get('MUJOCO_GL')}: {one_line(exc)}")
        rest: list[str] = json.loads(os.environ.get(_REST, "[]"))
        if rest:  # the next backend in a fresh interpreter (MuJoCo reads MUJOCO_GL once, at import)
            env = {**os.environ, "MUJOCO_GL": rest[0], _REST: json.dumps(rest[1:]), _TRIED: json.dumps(tried)}
            env.pop("PYOPENGL_PLATFORM", None)  # MuJoCo set it for the backend that failed; it sets it again
            sys.stdout.flush()
            os.execve(sys.executable, [sys.executable, "-m", "ilckit.report.clips", str(run_dir)], env)
        error = {"gl": os.environ.get(_USER, ""), "note": failure_note(tried)}
        partial = folder / ".error.json.partial"
        partial.write_text(json.dumps(error) + "\n", encoding="utf-8")
        partial.replace(folder / "error.json")
        return 3
    try:
        for line in sys.stdin:
            i = int(line)
            out = clip_path(run_dir, i)
            partial = folder / f".iteration_{i:03d}.partial.webm"
            try:
                if _job(run_dir, i).is_file():
                    with np.load(_job(run_dir, i)) as job:
                        q, t, tcp = job["q"], job["t"], job["tcp"]
                else:
                    trial = Trial.load(run_dir / f"trial_{i:03d}.npz", ("q_true", "pose"))
                    q, t, tcp = trial["q_true"], trial["t"], np.asarray(trial["pose"])[:, :3]
                scene.clip(q, t, tcp, str(partial))
                _job(run_dir, i).unlink(missing_ok=True)  # before the clip appears: a finished clip has no job left
                partial.replace(out)
            except Exception as exc:  # noqa: BLE001 - the report names the failed clip
                partial.unlink(missing_ok=True)
                _job(run_dir, i).unlink(missing_ok=True)
                (folder / f"iteration_{i:03d}.error").write_text(one_line(exc) + "\n", encoding="utf-8")
    finally:
        scene.close()
    return 0


__all__ = ["CLIPS", "Filming", "chosen", "clip_path", "collect", "drawable", "requested"]

if __name__ == "__main__":
    sys.exit(_serve(Path(sys.argv[1])))
