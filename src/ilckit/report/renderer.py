"""The rendering process of a run's clips (:mod:`ilckit.report.clips` starts it and hands it the iterations).

``python -m ilckit.report.renderer RUN_DIR`` takes the folder's ``clips/renderer.lock`` (``flock``,
held until it ends, across its replacements by the next ``MUJOCO_GL`` backend) and writes its pid
into it, then films each iteration number read from stdin into ``clips/iteration_NNN.webm``
(from ``clips/job_NNN.npz``, else the trial's file), publishing a clip only while
``clips/renderer.pid`` names it. Where a backend cannot make a context the process replaces
itself (``execve``: MuJoCo reads ``MUJOCO_GL`` once, at import) with the next one, before it has
read any job; where none can, it writes ``clips/error.json``.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np

from ilckit.io.outputs import write_whole
from ilckit.report.clips import _MODULE, _REST, _TRIED, _USER, CLIPS, _drop_jobs, _error_file, _job, _pid, clip_path
from ilckit.report.video import failure_note, one_line
from ilckit.trial import POSE, Q_TRUE, Q, T, Trial


def _lock(fd: int, path: Path, *, wait: float = 5.0) -> bool:
    """Hold ``path``'s lock until this process ends (across execve); False where another holds it ``wait`` seconds.

    Where the file system has no locks the renderer films all the same (others cannot tell that it runs).
    """
    import fcntl

    end = time.monotonic() + wait
    while True:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            break
        except BlockingIOError:
            if time.monotonic() > end:
                print(f"{path} is held by another process: not filming (the report renders)", file=sys.stderr)
                return False
            time.sleep(0.05)
        except OSError as exc:
            print(f"no lock on {path}: {one_line(exc)}", file=sys.stderr, flush=True)
            return True
    os.set_inheritable(fd, True)
    try:
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
    except OSError as exc:  # a full disk: it holds the lock, its pid is not known (it is not signalled)
        print(f"could not write its pid to {path}: {one_line(exc)}", file=sys.stderr, flush=True)
    return True


def serve(run_dir: Path) -> int:
    """The rendering process: film each iteration number read from stdin until it closes."""
    folder, pid = run_dir / CLIPS, os.getpid()
    first = os.environ.get(_TRIED, "[]") == "[]"
    if first:  # not again after replacing itself: the lock and the priority are kept across execve
        lock = os.open(folder / "renderer.lock", os.O_RDWR | os.O_CREAT, 0o644)
        if not _lock(lock, folder / "renderer.lock"):
            return 1  # another process holds it: the report renders what this one would have filmed
        if hasattr(os, "nice"):
            os.nice(10)  # the run comes first

    def ours() -> bool:  # the folder's renderer is still this process (not a new run's)
        return _pid(run_dir) == pid

    tried: list[str] = json.loads(os.environ.get(_TRIED, "[]"))
    try:
        from ilckit.report.video import _Scene

        scene = _Scene((run_dir / "plant.xml").read_text(encoding="utf-8"))
    except Exception as exc:  # noqa: BLE001 - every failure to start is one line in the report
        tried.append(f"MUJOCO_GL={os.environ.get('MUJOCO_GL')}: {one_line(exc)}")
        print(tried[-1], file=sys.stderr, flush=True)
        rest: list[str] = json.loads(os.environ.get(_REST, "[]"))
        if rest:  # the next backend in a fresh interpreter (MuJoCo reads MUJOCO_GL once, at import)
            env = {**os.environ, "MUJOCO_GL": rest[0], _REST: json.dumps(rest[1:]), _TRIED: json.dumps(tried)}
            env.pop("PYOPENGL_PLATFORM", None)  # MuJoCo set it for the backend that failed; it sets it again
            print(f"trying MUJOCO_GL={rest[0]}", file=sys.stderr, flush=True)
            os.execve(sys.executable, [sys.executable, "-m", _MODULE, str(run_dir)], env)
        if ours():
            error = {"gl": os.environ.get(_USER, ""), "note": failure_note(tried)}
            write_whole(folder / "error.json", json.dumps(error))
            _drop_jobs(folder)
        return 3
    print(f"rendering with MUJOCO_GL={os.environ.get('MUJOCO_GL')} (pid {pid})", file=sys.stderr, flush=True)
    try:
        for line in sys.stdin:
            if not ours():
                return 0
            i = int(line)
            partial = folder / f".iteration_{i:03d}.{pid}.partial.webm"
            try:
                if _job(run_dir, i).is_file():
                    with np.load(_job(run_dir, i)) as job:
                        q, t, tcp = job[Q], job[T], job["tcp"]
                else:
                    trial = Trial.load(run_dir / f"trial_{i:03d}.npz", (Q_TRUE, POSE))
                    q, t, tcp = trial[Q_TRUE], trial[T], np.asarray(trial[POSE])[:, :3]
                scene.clip(q, t, tcp, str(partial))
                if not ours():
                    return 0
                _job(run_dir, i).unlink(missing_ok=True)  # before the clip appears: a finished clip has no job left
                partial.replace(clip_path(run_dir, i))
            except Exception as exc:  # noqa: BLE001 - the report names the failed clip
                print(f"iteration {i}: {one_line(exc)}", file=sys.stderr, flush=True)
                if ours():
                    _job(run_dir, i).unlink(missing_ok=True)
                    _error_file(run_dir, i).write_text(one_line(exc) + "\n", encoding="utf-8")
            finally:
                partial.unlink(missing_ok=True)
    finally:
        scene.close()
    return 0


if __name__ == "__main__":
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))  # finally-clauses run: no partial file is left
    sys.exit(serve(Path(sys.argv[1])))
