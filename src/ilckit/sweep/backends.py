"""Where settings run: local worker processes (one BLAS thread each) or a Ray cluster."""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Iterator, Sequence

from ilckit.errors import ConfigError
from ilckit.sweep.settings import Setting, SweepConfig, run_setting


def run_processes(config: SweepConfig, settings: Sequence[Setting], workers: int) -> Iterator[tuple[Setting, object]]:
    """Run ``settings`` in a pool of ``workers`` processes; yield (setting, Outcome or exception) as each ends.

    The pool uses the forkserver start method (spawn where there is none) with ilckit's modules
    preloaded in the server: workers start without re-importing, and build their MuJoCo and
    Pinocchio objects themselves. A worker exits on its own if the sweep's process dies.
    """
    import concurrent.futures
    import multiprocessing

    if "forkserver" in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(["ilckit.sweep", "ilckit.session", "ilckit.learning", "ilckit.scenarios.peg",
                                        "ilckit.scenarios.snap_fit", "ilckit.scenarios.joint_tracking"])  # fmt: skip
    else:  # pragma: no cover - not on Linux
        context = multiprocessing.get_context("spawn")
    pool = concurrent.futures.ProcessPoolExecutor(
        max_workers=max(1, min(workers, len(settings))), mp_context=context,
        initializer=_exit_with_parent, initargs=(os.getpid(),),
    )  # fmt: skip
    with one_thread_per_worker():  # the workers (and the forkserver) start at the first submits
        futures = {pool.submit(run_setting, config, s): s for s in settings}
    finished = False
    try:
        for future in concurrent.futures.as_completed(futures):
            try:
                outcome: object = future.result()
            except Exception as exc:  # a worker's error or a crashed pool: that setting reruns on resume
                outcome = exc
            yield futures[future], outcome
        finished = True
    finally:
        if not finished:  # interrupted: stop the workers we started
            for future in futures:
                future.cancel()
            for process in list((getattr(pool, "_processes", None) or {}).values()):  # private: no public API
                process.terminate()
        pool.shutdown(wait=True, cancel_futures=True)


#: Thread-count variables of OpenBLAS, OpenMP and MKL.
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


@contextlib.contextmanager
def one_thread_per_worker() -> Iterator[None]:
    """Within the block, processes started inherit one BLAS/OpenMP thread each (unless the user set a count).

    Each worker is one CPU's worth of work: a BLAS thread pool per worker would oversubscribe the cores.
    """
    unset = [name for name in THREAD_VARIABLES if name not in os.environ]
    os.environ.update(dict.fromkeys(unset, "1"))
    try:
        yield
    finally:
        for name in unset:
            os.environ.pop(name, None)


def _exit_with_parent(parent: int) -> None:
    """Worker initializer: a daemon thread that ends the worker once the sweep's process is gone."""
    import threading

    ppid = os.getppid()

    def watch() -> None:
        while True:
            time.sleep(1.0)
            try:
                os.kill(parent, 0)
            except OSError:
                os._exit(1)
            if os.getppid() != ppid:  # the forkserver (or the parent) exited
                os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def _check_reachable(address: str) -> None:
    """Refuse at once a ``HOST:PORT`` (or ``ray://HOST:PORT``) where nothing listens: Ray would retry for minutes."""
    import socket

    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not port.isdigit():
        return  # "auto" or another form Ray resolves itself
    try:
        socket.create_connection((host, int(port)), timeout=5.0).close()
    except OSError as exc:
        raise ConfigError(
            f"--ray-address {address}: nothing answers at {host}:{port} ({exc.strerror or exc}); "
            "start the cluster (ray start --head) or fix the address"
        ) from None


@contextlib.contextmanager
def ray_connection(workers: int, address: str | None = None) -> Iterator[object]:
    """The ``ray`` module, initialized: as it is, or connected to ``address``, or a local instance of ``workers`` CPUs.

    What it starts or connects, it shuts down at the end of the block.

    Raises:
        ConfigError: Ray is not installed, or the cluster cannot be reached.
    """
    try:
        import ray
    except ImportError:
        raise ConfigError("--backend ray needs Ray, which is not installed: pip install ilckit[ray]") from None
    import logging

    started = not ray.is_initialized()
    if started:
        if address:
            _check_reachable(address)
        try:
            if address:
                ray.init(address=address, log_to_driver=False, logging_level=logging.WARNING)
            else:
                with one_thread_per_worker():
                    ray.init(
                        num_cpus=workers, include_dashboard=False, log_to_driver=False, logging_level=logging.WARNING
                    )
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise ConfigError(f"--ray-address {address}: cannot reach a Ray cluster ({exc})".splitlines()[0]) from None
    try:
        yield ray
    finally:
        if started:
            ray.shutdown()


def run_ray(
    config: SweepConfig, settings: Sequence[Setting], workers: int, address: str | None = None
) -> Iterator[tuple[Setting, object]]:
    """Run ``settings`` as Ray tasks, at most ``workers`` at once; yield (setting, Outcome or exception).

    Uses a Ray instance already initialized in this process, else connects to ``address``,
    else starts a local one with ``workers`` CPUs (:func:`ray_connection`). The cluster's
    nodes need the same ilckit installed.
    """
    with ray_connection(workers, address) as ray:
        task = ray.remote(num_cpus=1, max_retries=0)(run_setting)  # type: ignore[attr-defined]
        waiting, running = list(settings), {}
        try:
            while waiting or running:
                while waiting and len(running) < workers:
                    setting = waiting.pop(0)
                    running[task.remote(config, setting)] = setting
                done, _ = ray.wait(list(running), num_returns=1)  # type: ignore[attr-defined]
                for ref in done:
                    setting = running.pop(ref)
                    try:
                        outcome: object = ray.get(ref)  # type: ignore[attr-defined]
                    except Exception as exc:  # the task's error (RayTaskError wraps it) or a lost worker
                        outcome = getattr(exc, "cause", None) or exc
                    yield setting, outcome
        finally:
            for ref in running:
                ray.cancel(ref, force=True)  # type: ignore[attr-defined]
