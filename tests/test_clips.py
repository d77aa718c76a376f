"""Clips filmed while a run goes on (:mod:`ilckit.report.clips`): which iterations, what the files show against a
direct render of the same states, the report embedding them as they are, resume, interruption, no OpenGL context."""

from __future__ import annotations

import base64
import dataclasses
import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ilckit import cli
from ilckit.control import CartesianImpedance
from ilckit.learning.irlc import IRLC
from ilckit.references import POINT_TO_POINT_DISPLACEMENT, point_to_point
from ilckit.report import clips, write_report
from ilckit.report.clips import chosen, clip_path, collect
from ilckit.report.observers import report_observers
from ilckit.session import Session, StopRules
from ilckit.sim.plant import Plant
from ilckit.sim.typical import typical_mismatch
from ilckit.trial import Trial

NO_GL = "no OpenGL context for MuJoCo"
R_PAPER = [2.5, 2.5, 2.5, 0.92, 0.92, 0.92]
WEBM = b"\x1a\x45\xdf\xa3"  # EBML's magic number: the first bytes of every WebM file


def _gl(backend: str) -> bool:
    """Whether MuJoCo's offscreen renderer makes a context here with ``backend`` (in a fresh process, as it does)."""
    code = "import mujoco; mujoco.Renderer(mujoco.MjModel.from_xml_string('<mujoco/>'), 8, 8).close()"
    env = {**os.environ, "MUJOCO_GL": backend}
    env.pop("PYOPENGL_PLATFORM", None)  # egl refuses another backend's value (as the renderers' environment drops it)
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True).returncode == 0


GL = _gl(os.environ.get("MUJOCO_GL", "egl"))  # what the runs here use
EGL = GL if os.environ.get("MUJOCO_GL", "egl") == "egl" else _gl("egl")


def _session(panda, panda_model, out: Path, iterations: int, succeed_from: int | None = None, **kw) -> Session:  # type: ignore[no-untyped-def]
    """IRLC on the Panda's 4 s point-to-point move; success from trial ``succeed_from`` on (a counter)."""
    position, rotation = panda_model.pose(panda_model.robot.q_home)
    ref = point_to_point(position, rotation, np.array(POINT_TO_POINT_DISPLACEMENT), 4.0, 1e-3, hold=0.2, settle=1.8)
    calls = []

    def success(_trial: Trial) -> bool:
        calls.append(1)
        return succeed_from is not None and len(calls) > succeed_from

    mismatch = dataclasses.replace(typical_mismatch(panda, 0), torque_noise=0.05, seed=3)
    rules = StopRules(max_iterations=iterations, success=success)
    return Session(Plant(panda, mismatch=mismatch), CartesianImpedance(panda_model), IRLC(beta=0.5, r_gain=R_PAPER),
                   ref, rules=rules, out_dir=out, **{"observers": report_observers(videos=True), **kw})  # fmt: skip


def _wait(run: Path, iterations: list[int]) -> tuple[dict[int, Path], list[int], str]:
    """The run's clips once its renderer has finished them (at most a minute)."""
    return collect(run, iterations, deadline=time.monotonic() + 60)


def _frames(path: Path) -> tuple[dict, list[np.ndarray]]:  # type: ignore[type-arg]
    """The decoded frames of a clip (ffmpeg, through imageio-ffmpeg), and its stream's description."""
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    w, h = meta["size"]
    return meta, [np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in reader]


def test_the_filmed_iterations_are_zero_the_first_success_and_the_last() -> None:
    rows = [{"iteration": i, "success": i in (2, 3)} for i in range(5)]
    assert chosen(rows) == {0: "iteration 0", 2: "iteration 2: first success", 4: "iteration 4: the last"}
    assert chosen(rows[:1]) == {0: "iteration 0"}
    two = [{"iteration": 0, "success": None}, {"iteration": 1}]
    assert chosen(two) == {0: "iteration 0", 1: "iteration 1: the last"}
    assert chosen([{"iteration": 0, "success": True}]) == {0: "iteration 0"}
    assert chosen([]) == {}


@pytest.fixture(scope="module")
def filmed(panda, tmp_path_factory) -> Path:  # type: ignore[no-untyped-def]
    """Five iterations, success from iteration 2, filmed as they run; the run's clips waited for."""
    from ilckit.model import NominalModel

    out = tmp_path_factory.mktemp("film") / "run"
    during: list[bool] = []

    def look(row: dict) -> None:  # type: ignore[type-arg]
        if row["iteration"] == 3:  # while the run goes on: iteration 0's clip is there (or why not)
            end = time.monotonic() + 30
            while not (clip_path(out, 0).is_file() or (out / "clips" / "error.json").is_file()):
                if time.monotonic() > end:
                    break
                time.sleep(0.02)
            during.append(clip_path(out, 0).is_file())

    result = _session(panda, NominalModel(panda), out, 5, succeed_from=2, on_iteration=look).run()
    assert [r["success"] for r in result.rows] == [False, False, True, True, True]
    assert during == [GL]  # filmed before the run ended
    _wait(out, [0, 2, 4])  # the last clip is finished after the session returns
    return out


def test_a_session_films_what_the_report_shows_as_it_runs(filmed: Path) -> None:
    """Iterations 0, 2 (first success) and 4 (the last) were handed over, in that order, and nothing else (without
    an OpenGL context, until its renderer had stopped)."""
    asked = (filmed / "clips" / "requested").read_text().split()
    assert asked == ["0", "2", "4"] if GL else asked == ["0", "2", "4"][: len(asked)] and asked
    files = sorted(p.name for p in (filmed / "clips").iterdir())
    if not GL:
        note = json.loads((filmed / "clips" / "error.json").read_text())["note"]
        assert note.startswith(NO_GL)
        assert files == ["error.json", "renderer.lock", "renderer.log", "renderer.pid", "requested"]  # no job left
        return
    assert files == ["iteration_000.webm", "iteration_002.webm", "iteration_004.webm", "renderer.lock", "renderer.log",
                     "renderer.pid", "requested"]  # fmt: skip


RAW = """
import sys, numpy as np
from pathlib import Path
from ilckit.report.video import _Scene
from ilckit.trial import Trial
run, i, frames = Path(sys.argv[1]), int(sys.argv[2]), [int(k) for k in sys.argv[3].split(",")]
trial = Trial.load(run / f"trial_{i:03d}.npz", ("q_true", "pose"))
scene = _Scene((run / "plant.xml").read_text())
camera = scene.camera(trial["q_true"][0], trial["pose"][:, :3])
t = trial["t"]
out = [scene.frame(trial["q_true"][min(int(np.searchsorted(t, t[0] + k / 12)), len(t) - 1)], camera) for k in frames]
np.save(sys.argv[4], np.stack(out))
"""


@pytest.mark.skipif(not GL, reason="the clips' content needs an OpenGL context; without one the note is tested")
def test_each_clip_is_its_trial_replayed(filmed: Path, tmp_path: Path) -> None:
    """Against frames rendered without encoding, in a process of their own, from the trial's recorded joints at
    each frame's time: 12 frames per second over the 4 s trial, 320 x 240, VP9; each decoded frame is within the
    codec's loss of its own moment's render and farther from the other moment's."""
    from ilckit.report.video import FPS, HEIGHT, WIDTH

    meta, frames = _frames(clip_path(filmed, 4))
    assert clip_path(filmed, 4).read_bytes()[:4] == WEBM and meta["codec"].startswith("vp9")
    assert tuple(meta["size"]) == (WIDTH, HEIGHT) and meta["fps"] == FPS == 12
    t = Trial.load(filmed / "trial_004.npz", ("q_true",))["t"]
    assert t[-1] - t[0] == pytest.approx(4.0) and len(frames) == 4 * FPS + 1  # 0, 1/12, ..., 4 s
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    picked = (6, 24)  # 0.5 s and 2.0 s: the move's start and end
    code = [sys.executable, "-c", RAW, str(filmed), "4", ",".join(map(str, picked)), str(tmp_path / "raw.npy")]
    subprocess.run(code, env=env, check=True)
    raw = np.load(tmp_path / "raw.npy").astype(float)
    for n, k in enumerate(picked):
        own = np.abs(frames[k] - raw[n]).mean()
        other = np.abs(frames[k] - raw[1 - n]).mean()
        assert own < 3.0, (k, own)  # VP9 at 250 kbit/s: a few levels of 255 on average
        assert other > 1.5 * own, (k, own, other)  # and it shows its own moment, not another


def test_the_report_embeds_the_run_s_clips_without_rendering(filmed: Path, tmp_path: Path, monkeypatch) -> None:
    """The report renders nothing itself (Videos would fail the test) and carries each file's bytes as they are."""
    import ilckit.report.video as video

    def refuse(*_args, **_kwargs):  # type: ignore[no-untyped-def]
        raise AssertionError("the report rendered a clip the run had filmed")

    monkeypatch.setattr(video, "Videos", refuse)
    page = write_report(filmed, tmp_path / "r.html", progress=False).read_text()
    if not GL:
        assert NO_GL in page and "<video" not in page
        return
    for i, caption in ((0, "iteration 0"), (2, "iteration 2: first success"), (4, "iteration 4: the last")):
        uri = "data:video/webm;base64," + base64.b64encode(clip_path(filmed, i).read_bytes()).decode()
        assert f"src='{uri}'" in page and f"<figcaption>{caption}</figcaption>" in page
    assert page.count("<video") == 3 and "<p class='note'>" not in page


def test_a_resumed_run_films_its_new_last_iteration_and_drops_the_old(panda, panda_model, tmp_path: Path) -> None:
    out = tmp_path / "run"
    _session(panda, panda_model, out, 2).run()
    _wait(out, [0, 1])
    (out / "clips" / "iteration_001.png").write_bytes(b"a user's still")  # not ilckit's: it stays
    _session(panda, panda_model, out, 4).run(resume=True)
    _wait(out, [0, 3])
    # iteration 0 was filmed before (without an OpenGL context it was not, and is asked again)
    assert (out / "clips" / "requested").read_text().split() == (["3"] if GL else ["0", "3"])
    names = sorted(p.name for p in (out / "clips").glob("iteration_*"))
    assert names == (["iteration_000.webm", "iteration_001.png", "iteration_003.webm"] if GL else ["iteration_001.png"])


def test_a_clip_the_run_did_not_finish_is_rendered_by_the_report(filmed: Path, tmp_path: Path) -> None:
    """The rendering process was killed before the last clip: no file, no live process; the report renders it."""
    run = tmp_path / "run"
    subprocess.run(["cp", "-r", str(filmed), str(run)], check=True)
    clip_path(run, 4).unlink(missing_ok=True)
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (run / "clips" / "renderer.pid").write_text(f"{dead.pid}\n")
    ready, missing, note = _wait(run, [0, 2, 4])
    assert missing == ([4] if GL else []) and sorted(ready) == ([0, 2] if GL else [])
    page = write_report(run, tmp_path / "r.html", progress=False).read_text()
    if GL:
        assert clip_path(run, 4).is_file() is False  # rendered for the page, not written into the run
        assert page.count("<video") == 3 and "<figcaption>iteration 4: the last</figcaption>" in page
    else:
        assert NO_GL in page and "<video" not in page


def test_without_an_opengl_context_the_run_says_so_and_another_backend_films_later(
    panda, panda_model, tmp_path: Path, monkeypatch
) -> None:
    """MUJOCO_GL=osmesa (not installed here, or failing as a missing one does): one line, in the run's clips folder
    and the report; a report written later under another MUJOCO_GL renders the clips itself."""
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    out = tmp_path / "run"
    _session(panda, panda_model, out, 2).run()
    _wait(out, [0, 1])
    record = out / "clips" / "error.json"
    error = json.loads(record.read_text()) if record.exists() else {"note": ""}
    if error["note"].startswith(NO_GL):  # osmesa cannot make a context here
        assert error["gl"] == "osmesa" and "MUJOCO_GL=osmesa: " in error["note"]
        page = write_report(out, tmp_path / "a.html", progress=False).read_text()
        notes = re.findall(r"<p class='note'>([^<]*)</p>", page)
        assert len(notes) == 1 and notes[0].startswith(NO_GL) and "<video" not in page
    monkeypatch.delenv("MUJOCO_GL")  # now egl, then osmesa
    page = write_report(out, tmp_path / "b.html", progress=False).read_text()
    assert page.count("<video") == 2 if EGL or GL else NO_GL in page
    assert not record.exists() or json.loads(record.read_text()) == error  # the run's record is not rewritten


def test_a_backend_that_cannot_make_a_context_hands_over_to_the_next(
    panda, panda_model, tmp_path: Path, monkeypatch
) -> None:
    """MUJOCO_GL unset and a first backend that fails everywhere (MuJoCo refuses an unknown MUJOCO_GL at import):
    the process replaces itself with egl, keeping its pid and the iterations handed to it."""
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.setattr(clips, "backends", lambda: ["no-such-backend", "egl"])
    out = tmp_path / "run"
    _session(panda, panda_model, out, 2).run()
    _wait(out, [0, 1])
    log = (out / "clips" / "renderer.log").read_text()
    pid = int((out / "clips" / "renderer.pid").read_text())
    assert "MUJOCO_GL=no-such-backend: RuntimeError: invalid value for environment variable MUJOCO_GL" in log
    assert "trying MUJOCO_GL=egl" in log
    error = out / "clips" / "error.json"
    if EGL:
        assert f"rendering with MUJOCO_GL=egl (pid {pid})" in log  # the same process
        assert clip_path(out, 0).is_file() and clip_path(out, 1).is_file() and not error.exists()
    else:  # both were tried, each named
        note = json.loads(error.read_text())["note"]
        assert "MUJOCO_GL=no-such-backend: " in note and "MUJOCO_GL=egl: " in note


def test_a_renderer_publishes_only_while_its_folder_names_it(panda, panda_model, filmed: Path, tmp_path: Path) -> None:
    """A renderer left by an earlier run (renderer.pid now names another process) writes nothing and exits; a fresh
    run in the folder stops the earlier renderer and removes its clips, and its digests."""
    run = tmp_path / "run"
    shutil.copytree(filmed, run)
    filming = clips.Filming(run, [])
    (run / "clips" / "renderer.pid").write_text("1\n")  # a new run's renderer took the folder over
    filming._request(1, Trial.load(run / "trial_001.npz"))
    filming.close()
    assert filming._proc is not None and filming._proc.wait(timeout=60) == (0 if GL else 3)
    assert not clip_path(run, 1).exists() and not list((run / "clips").glob(".iteration_*"))
    assert (run / "clips" / "job_001.npz").exists()  # not its own to remove any more
    # a fresh run here: the earlier renderer is stopped, its clips and the digests of the earlier run go
    (run / "summary.jsonl").unlink()
    filming = clips.Filming(run, [])
    proc = filming._proc
    (run / "clips" / "holiday.mp4").write_bytes(b"a user's file")  # not ilckit's: it stays
    (run / "report_data" / "notes.txt").write_text("the user's")
    _session(panda, panda_model, run, 1, observers=report_observers(videos=False)).run()
    assert proc is not None and proc.poll() is not None  # stopped
    assert sorted(p.name for p in (run / "clips").iterdir()) == ["holiday.mp4"]
    assert sorted(p.name for p in (run / "report_data").iterdir()) == ["iteration_000.json", "notes.txt"]


LOCK = """
import fcntl, os, sys, time
fd = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT)
fcntl.flock(fd, fcntl.LOCK_EX)
os.write(fd, str(os.getpid()).encode())
print("locked", flush=True)
time.sleep(60)
"""


def test_a_renderer_is_told_by_its_lock_not_by_a_pid(tmp_path: Path) -> None:
    """A live process that is not the folder's renderer (a reused pid) is neither waited for nor signalled, nor is
    one holding the lock whose command line is not a renderer's on this folder; a renderer is, and stop() ends it."""
    run = tmp_path / "run"
    (run / "clips").mkdir(parents=True)
    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (run / "clips" / "renderer.pid").write_text(f"{other.pid}\n")
        assert not clips.running(run)
        clips.stop(run)
        assert other.poll() is None  # not signalled
        lock = str(run / "clips" / "renderer.lock")
        stranger = subprocess.Popen([sys.executable, "-c", LOCK, lock], stdout=subprocess.PIPE, text=True)
        assert stranger.stdout is not None and stranger.stdout.readline().strip() == "locked"
        assert not clips.running(run)  # something holds the lock, but its command line is not a renderer's
        start = time.monotonic()
        clips.stop(run)
        assert stranger.poll() is None and time.monotonic() - start < 1.0  # neither signalled nor waited for
        stranger.kill()
        stranger.wait()
        # a renderer's command line: this module on this folder
        holder = subprocess.Popen([sys.executable, "-c", LOCK, lock, "ilckit.report.renderer", str(run.resolve())],
                                  stdout=subprocess.PIPE, text=True)  # fmt: skip
        assert holder.stdout is not None and holder.stdout.readline().strip() == "locked"
        assert clips.running(run)
        start = time.monotonic()
        clips.stop(run)
        assert holder.wait(timeout=10) == -15 and time.monotonic() - start < 5  # SIGTERM, waited for
        assert not clips.running(run)
    finally:
        other.kill()
        other.wait()


def test_a_renderer_that_cannot_take_the_lock_leaves_its_clips_to_the_report(filmed: Path, tmp_path: Path) -> None:
    """Another process holds the folder's lock and is not stopped: the new renderer gives up after 5 s, says why in
    renderer.log, and a report waits no longer than that for what it was handed (it renders it)."""
    run = tmp_path / "run"
    shutil.copytree(filmed, run)
    clips.discard(run)
    (run / "clips").mkdir()
    stranger = subprocess.Popen([sys.executable, "-c", LOCK, str(run / "clips" / "renderer.lock")],
                                stdout=subprocess.PIPE, text=True)  # fmt: skip
    try:
        assert stranger.stdout is not None and stranger.stdout.readline().strip() == "locked"
        filming = clips.Filming(run, [])
        filming._request(0, Trial.load(run / "trial_000.npz"))
        start = time.monotonic()
        ready, missing, _ = collect(run, [0], deadline=start + 60)
        assert ready == {} and missing == [0] and time.monotonic() - start < 10
        assert filming._proc is not None and filming._proc.wait(timeout=10) == 1
        assert "is held by another process: not filming" in (run / "clips" / "renderer.log").read_text()
        filming.close()
        assert stranger.poll() is None  # not signalled
    finally:
        stranger.kill()
        stranger.wait()


def test_filming_and_digests_never_stop_a_run(panda, panda_model, tmp_path: Path, monkeypatch) -> None:
    """No renderer can start (Popen fails) and report_data cannot be made (a file by that name): the run finishes
    with every trial and row, and its report renders the clips itself."""

    def fail(*_args, **_kwargs):  # type: ignore[no-untyped-def]
        raise OSError(12, "Cannot allocate memory")

    out = tmp_path / "run"
    out.mkdir()
    (out / "report_data").write_text("in the way")
    monkeypatch.setattr(clips.subprocess, "Popen", fail)
    result = _session(panda, panda_model, out, 2).run()
    monkeypatch.undo()
    assert len(result.rows) == 2 and all((out / f"trial_{i:03d}.npz").is_file() for i in range(2))
    assert len((out / "summary.jsonl").read_text().splitlines()) == 2 and not clip_path(out, 0).exists()
    page = write_report(out, tmp_path / "r.html", progress=False).read_text()
    assert page.count("<video") == 2 if GL else NO_GL in page


def test_reproduce_films_seed_0_s_runs_and_not_the_other_seeds(tmp_path: Path) -> None:
    out = tmp_path / "res"
    argv = ["reproduce", "irlc-peg-in-hole", "--iterations", "1", "--seeds", "2", "--quiet", "--out", str(out)]
    assert cli.main(argv) == 0
    task = out / "irlc-peg-in-hole"
    for law in ("paper_law", "recommended"):
        assert (task / law / "clips" / "requested").read_text().split() == ["0"]
    assert not list((task / "seeds").rglob("clips"))
    page = (out / "report.html").read_text()
    assert page.count("<video") == 2 if GL else NO_GL in page
    assert cli.main([*argv[:-1], str(tmp_path / "plain"), "--no-video"]) == 0
    assert not list((tmp_path / "plain").rglob("clips"))
