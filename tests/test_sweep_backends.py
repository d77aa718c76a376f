"""Sweep backends: a dead worker fails only its setting, --workers capped at the usable CPUs, Ray clusters.

The Ray tests run against a local cluster the test starts itself (``ray start --head --block``).
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from ilckit import cli
from ilckit.sweep import backends
from tests.test_sweep import read_rows as read_sweep_rows
from tests.test_sweep import run, without_seconds

#: 2 cut-offs on the RA605, 1.5 s trials, 2 iterations: about 1 s of simulation in all.
TINY = ["sweep", "--scenario", "joint-tracking", "--grid", "q_cutoff=10,20", "--duration", "1.5",
        "--iterations", "2", "--quiet"]  # fmt: skip


def read_rows(path: Path) -> list[dict[str, str]]:
    return without_seconds(read_sweep_rows(path))


def free_port() -> int:
    with socket.socket() as probe:  # a port nothing listens on once closed
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def forkserver_children(pid: int) -> list[int]:
    """Process ids whose parent is ``pid`` and that run the multiprocessing forkserver (or are forked from it)."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
                command = Path(f"/proc/{entry}/cmdline").read_bytes()
            except OSError:
                continue
            if int(stat.rpartition(")")[2].split()[1]) == pid and b"multiprocessing.forkserver" in command:
                found.append(int(entry))
    return found


@pytest.fixture(scope="module")
def process_rows(tmp_path_factory) -> list[dict[str, str]]:
    """The tiny sweep's rows on the process backend."""
    out = tmp_path_factory.mktemp("process") / "sweep"
    assert cli.main([*TINY, "--workers", "2", "--out", str(out)]) == 0
    return read_rows(out)


@pytest.fixture(scope="module")
def ray_cluster(tmp_path_factory):
    """``HOST:PORT`` of a local Ray cluster (2 CPUs) this module starts, and stops at its end.

    ``ray start --block`` stays in the foreground and stops the processes it started when terminated:
    unlike ``ray stop``, that leaves alone any other Ray instance on the machine.
    """
    port = free_port()
    command = [str(Path(sys.executable).with_name("ray")), "start", "--head", f"--port={port}", "--num-cpus=2",
               "--include-dashboard=false", "--disable-usage-stats", "--block"]  # fmt: skip
    log = (tmp_path_factory.mktemp("ray") / "ray.log").open("w")
    head = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        address = f"127.0.0.1:{port}"
        deadline = time.monotonic() + 60
        while True:  # up once the GCS port answers
            assert head.poll() is None and time.monotonic() < deadline, Path(log.name).read_text()
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                time.sleep(0.2)
        yield address
    finally:
        head.terminate()
        try:
            head.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(head.pid, signal.SIGKILL)
            head.wait()
        log.close()


# --- process backend -------------------------------------------------------------------------------------------------


def test_a_killed_worker_fails_only_its_setting(process_rows, tmp_path) -> None:
    """SIGKILL of the worker running the first of 3 settings: that setting fails, the others run in a fresh pool."""
    out = tmp_path / "sweep"
    argv = [sys.executable, "-m", "ilckit.cli", *TINY[:4], "q_cutoff=10,20,30", *TINY[5:], "--workers", "1",
            "--out", str(out)]  # fmt: skip
    sweep = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline, killed = time.monotonic() + 30, None
        while killed is None and time.monotonic() < deadline and sweep.poll() is None:
            workers = [w for server in forkserver_children(sweep.pid) for w in forkserver_children(server)]
            if workers:
                os.kill(workers[0], signal.SIGKILL)
                killed = workers[0]
            time.sleep(0.01)
        text, err = sweep.communicate(timeout=60)
    finally:
        if sweep.poll() is None:
            sweep.kill()
            sweep.wait()
    assert killed is not None, "no worker process appeared"
    assert sweep.returncode == 1, err
    assert "ran 2 of 3 settings" in text
    assert "ilckit: 1 setting(s) failed, first: q_cutoff=10" in err and "its worker process died" in err
    rows = read_rows(out)
    assert [r["q_cutoff"] for r in rows] == ["20.0", "30.0"]
    assert rows[0] == process_rows[1]  # the same row as in an undisturbed sweep
    assert "Traceback" not in err


#: Run ``python -m ilckit.cli ARGS`` with the signal state a terminal's shell gives a child (SIGINT unblocked,
#: default action), whatever the test process's own is (what pytest, Ray or an earlier test left): exec keeps it.
AS_FROM_A_SHELL = (
    "import os, signal, sys; signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT}); "
    "signal.signal(signal.SIGINT, signal.SIG_DFL); os.execv(sys.executable, [sys.executable, '-m', 'ilckit.cli', "
    "*sys.argv[1:]])"
)


def signal_state(pid: int) -> str:
    """The SigBlk, SigIgn and SigCgt lines of a process (for the failure message)."""
    try:
        lines = Path(f"/proc/{pid}/status").read_text().splitlines()
    except OSError:
        return "gone"
    return " ".join(line.replace("\t", "") for line in lines if line.startswith(("SigBlk", "SigIgn", "SigCgt")))


def test_ctrl_c_while_the_forkserver_preloads_prints_one_line(tmp_path) -> None:
    """SIGINT to the whole process group (as a terminal's Ctrl-C) once the forkserver exists: no traceback."""
    argv = [sys.executable, "-c", AS_FROM_A_SHELL, *TINY, "--workers", "2", "--out", str(tmp_path / "sweep")]
    sweep = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 30
        while not forkserver_children(sweep.pid) and time.monotonic() < deadline and sweep.poll() is None:
            time.sleep(0.005)
        assert forkserver_children(sweep.pid), "no forkserver appeared"
        state = signal_state(sweep.pid)
        os.killpg(sweep.pid, signal.SIGINT)
        text, err = sweep.communicate(timeout=60)
    finally:
        if sweep.poll() is None:
            sweep.kill()
            sweep.wait()
    assert sweep.returncode == 130 and err == "ilckit: interrupted\n", (sweep.returncode, err, text[-200:], state)


def test_helper_threads_never_take_a_ctrl_c() -> None:
    """A SIGINT handed to a helper thread while the sweep ignores it would be lost: they block it."""
    masks: list[set[int]] = []
    before = signal.pthread_sigmask(signal.SIG_BLOCK, [])
    backends.start_daemon(lambda: masks.append(signal.pthread_sigmask(signal.SIG_BLOCK, []))).join(10)
    assert signal.SIGINT in masks[0]
    assert signal.pthread_sigmask(signal.SIG_BLOCK, []) == before  # the caller's mask is back


def test_workers_beyond_the_usable_cpus_are_capped_with_a_warning(capsys, monkeypatch, process_rows, tmp_path) -> None:
    monkeypatch.setattr(backends, "usable_cpus", lambda: 1)
    code, _, err = run(capsys, *TINY, "--workers", "999", "--out", str(tmp_path / "sweep"))
    assert code == 0
    assert err == "ilckit: warning: --workers 999: this machine has 1 usable CPU(s); running 1\n"
    assert read_rows(tmp_path / "sweep") == process_rows


def test_usable_cpus_is_the_workers_default() -> None:
    from ilckit.cli import build_parser

    args = build_parser().parse_args(["sweep", "--scenario", "joint-tracking", "--grid", "lead=0", "--out", "x"])
    assert args.workers == backends.usable_cpus() == len(os.sched_getaffinity(0))


# --- Ray -------------------------------------------------------------------------------------------------------------


def test_ray_address_of_a_live_cluster_gives_the_process_rows(capsys, ray_cluster, process_rows, tmp_path) -> None:
    """--ray-address to the cluster the test started: the same rows as the process backend, and disconnected after."""
    import ray

    code, text, err = run(
        capsys, *TINY, "--backend", "ray", "--ray-address", ray_cluster, "--workers", "2", "--out", str(tmp_path)
    )
    assert code == 0, err
    assert "ran 2 of 2 settings (0 already in results.csv) with 2 ray worker(s)" in text
    assert read_rows(tmp_path) == process_rows
    assert not ray.is_initialized()


def test_ray_address_variable_of_a_live_cluster_is_used(capsys, monkeypatch, ray_cluster, process_rows, tmp_path):
    """RAY_ADDRESS set (as in ``ray job submit``) and no --ray-address: the sweep runs on that cluster."""
    import ray

    monkeypatch.setenv("RAY_ADDRESS", ray_cluster)
    code, text, err = run(capsys, *TINY, "--backend", "ray", "--workers", "2", "--out", str(tmp_path))
    assert code == 0, err
    assert "ran 2 of 2 settings" in text and "num_cpus" not in err
    assert read_rows(tmp_path) == process_rows
    assert not ray.is_initialized()


def test_ray_address_variable_pointing_nowhere_is_one_line(capsys, monkeypatch, tmp_path) -> None:
    port = free_port()
    monkeypatch.setenv("RAY_ADDRESS", f"127.0.0.1:{port}")
    code, _, err = run(capsys, *TINY, "--backend", "ray", "--out", str(tmp_path))
    assert code == 2 and err.count("\n") == 1, err
    assert err.startswith(f"ilckit: error: RAY_ADDRESS=127.0.0.1:{port}: nothing answers") and "unset it" in err
    assert not (tmp_path / "sweep.json").exists()


def test_a_port_that_is_not_ray_gives_up_at_the_deadline(tmp_path) -> None:
    """A listening port that is not a Ray cluster's: one line naming --ray-address at the deadline (3 s here)."""
    with socket.socket() as listener:
        listener.bind(("127.0.0.1", 0))
        listener.listen(64)
        port = listener.getsockname()[1]
        stop = threading.Event()

        def accept() -> None:  # take connections, answer nothing
            listener.settimeout(0.2)
            held = []
            while not stop.is_set():
                try:
                    held.append(listener.accept()[0])
                except OSError:
                    pass
            for conn in held:
                conn.close()

        thread = threading.Thread(target=accept, daemon=True)
        thread.start()
        script = (
            "import sys; from ilckit.sweep import backends; backends.RAY_CONNECT_SECONDS = 3.0; "
            "from ilckit import cli; sys.exit(cli.main(sys.argv[1:]))"
        )
        argv = [sys.executable, "-c", script, *TINY, "--backend", "ray", "--ray-address", f"127.0.0.1:{port}",
                "--out", str(tmp_path)]  # fmt: skip
        start = time.monotonic()
        try:
            done = subprocess.run(argv, capture_output=True, text=True, timeout=60)
        finally:
            stop.set()
            thread.join()
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert done.stderr.startswith(f"ilckit: error: --ray-address 127.0.0.1:{port}: no Ray cluster answered within 3 s")
    assert time.monotonic() - start < 20 and not (tmp_path / "sweep.json").exists()


def test_the_forkserver_starts_with_ctrl_c_blocked(tmp_path) -> None:
    """_start_forkserver alone, in a fresh process: a SIGINT while the server preloads prints no traceback there."""
    (tmp_path / "interrupts_itself.py").write_text(
        "import os, signal, time\n"
        "os.kill(os.getpid(), signal.SIGINT)  # a Ctrl-C arriving while the server preloads\n"
        "time.sleep(0.2)\n"
        "print('preload survived', flush=True)\n"
    )
    script = (  # run in tmp_path: the server imports the preload module from its working directory
        "import multiprocessing, time\n"
        "from ilckit.sweep.backends import _start_forkserver\n"
        "multiprocessing.get_context('forkserver').set_forkserver_preload(['interrupts_itself'])\n"
        "_start_forkserver()\n"
        "time.sleep(1.5)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=60, check=False, cwd=tmp_path
    )
    assert done.returncode == 0, done.stderr
    assert "preload survived" in done.stdout and "KeyboardInterrupt" not in done.stderr, done.stderr
