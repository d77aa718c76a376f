"""Where settings run: local worker processes (one BLAS thread each) or a Ray cluster."""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence

from ilckit.errors import ConfigError, IlckitError
from ilckit.learning.laws import LAWS
from ilckit.scenarios.registry import SCENARIOS
from ilckit.sweep.settings import Setting, SweepConfig, run_setting


class WorkerDied(IlckitError):
    """The worker process running a setting died (killed, out of memory) before the setting finished."""


def usable_cpus() -> int:
    """The CPUs this process may run on (its affinity mask where the OS has one, else the CPU count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - not on Linux
        return os.cpu_count() or 1


def capped_workers(workers: int) -> int:
    """``workers``, at most :func:`usable_cpus`; a one-line warning on stderr when it caps."""
    cpus = usable_cpus()
    if workers <= cpus:
        return workers
    print(
        f"ilckit: warning: --workers {workers}: this machine has {cpus} usable CPU(s); running {cpus}",
        file=sys.stderr,
    )
    return cpus


def run_processes(config: SweepConfig, settings: Sequence[Setting], workers: int) -> Iterator[tuple[Setting, object]]:
    """Run ``settings`` in a pool of ``workers`` processes; yield (setting, Outcome or exception) as each ends.

    ``workers`` is capped at the usable CPUs (:func:`capped_workers`). The pool uses the forkserver
    start method (spawn where there is none) with ilckit's modules preloaded in the server: workers
    start without re-importing, and build their MuJoCo and Pinocchio objects themselves. Workers
    ignore Ctrl-C (the sweep's process handles it), and exit on their own if the sweep's process dies.

    At most one setting per worker is in the pool at a time, so the settings in the pool are the
    running ones. If a worker process dies (killed, out of memory), the pool breaks: the settings
    running in it at that moment are yielded with a :class:`WorkerDied`, and the settings not yet
    started run in a fresh pool.
    """
    import concurrent.futures
    import multiprocessing
    from concurrent.futures.process import BrokenProcessPool

    if "forkserver" in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(["ilckit.sweep", "ilckit.session", "ilckit.learning", "ilckit.scenarios.peg",
                                        "ilckit.scenarios.snap_fit", "ilckit.scenarios.joint_tracking"])  # fmt: skip
    else:  # pragma: no cover - not on Linux
        context = multiprocessing.get_context("spawn")
    count = max(1, min(capped_workers(workers), len(settings)))
    waiting = list(settings)
    while waiting:
        pool = concurrent.futures.ProcessPoolExecutor(
            max_workers=count, mp_context=context, initializer=_init_worker, initargs=(os.getpid(), runtime_entries())
        )
        running: dict[concurrent.futures.Future[object], Setting] = {}
        finished = broken = False
        try:
            if context.get_start_method() == "forkserver":
                with one_thread_per_worker():  # the server's environment is the workers'
                    _start_forkserver()
            while waiting or running:
                with one_thread_per_worker(), _sigint_deferred():  # the workers start at the submits
                    while waiting and len(running) < count:
                        try:
                            future = pool.submit(run_setting, config, waiting[0])
                        except BrokenProcessPool:  # broke since the last wait: the setting goes to the next pool
                            broken = True
                            break
                        running[future] = waiting.pop(0)
                if broken:
                    break
                done, _ = concurrent.futures.wait(running, return_when=concurrent.futures.FIRST_COMPLETED)
                for future in done:
                    try:
                        outcome: object = future.result()
                    except BrokenProcessPool:  # a worker died: the settings in the pool are reported below
                        broken = True
                        continue
                    except Exception as exc:  # the setting's own error: it reruns on resume
                        outcome = exc
                    yield running.pop(future), outcome
                if broken:
                    break
            finished = True
        finally:
            if not finished:  # interrupted: stop the workers we started
                for future in running:
                    future.cancel()
                for process in list((getattr(pool, "_processes", None) or {}).values()):  # private: no public API
                    process.terminate()
            pool.shutdown(wait=True, cancel_futures=True)
        if broken:  # every setting left in the broken pool was running in it: they fail, the others go on
            for future, setting in running.items():
                try:
                    outcome = future.result(timeout=0)  # one may have finished just before the pool broke
                except (BrokenProcessPool, concurrent.futures.CancelledError, concurrent.futures.TimeoutError):
                    outcome = WorkerDied(
                        "its worker process died (killed, or out of memory) while it ran; "
                        "rerun the same command to retry it"
                    )
                except Exception as exc:
                    outcome = exc
                yield setting, outcome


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


def _start_forkserver() -> None:
    """Start multiprocessing's forkserver (unless it runs) with Ctrl-C blocked from its first instruction.

    The signal mask survives fork and exec: the server starts with SIGINT blocked, so a Ctrl-C while
    it preloads ilckit (about 1 s) raises nothing there and prints no traceback from it; the sweep's
    process handles the interruption (the server ignores SIGINT once it serves; the workers it forks
    get the default handler back, and ``_init_worker`` makes them ignore it). The resource tracker is
    started first because its own start unblocks SIGINT in the calling thread. SIGINT is blocked in
    the sweep's main thread only for the few milliseconds of the server's fork and exec, never
    ignored: a Ctrl-C in that window stays pending until unblocked, and one the kernel hands to
    another thread (a BLAS thread that does not block it) raises KeyboardInterrupt in the main thread
    at its next instruction. Ignoring it instead would discard such a signal, and the sweep would not stop.
    """
    from multiprocessing import forkserver, resource_tracker

    if threading.current_thread() is not threading.main_thread():  # only the main thread sets handlers
        forkserver.ensure_running()
        return
    resource_tracker.ensure_running()  # it unblocks SIGINT while it starts: before the block, not inside it
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        forkserver.ensure_running()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def start_daemon(target: Callable[[], None], name: str | None = None) -> threading.Thread:
    """Start a daemon thread that Ctrl-C is never delivered to (it blocks SIGINT from its start).

    A thread inherits its creator's signal mask. The kernel hands a process's SIGINT to any thread
    that does not block it; Python runs the handler in the main thread either way, but only a signal
    delivered to the main thread also wakes it from a blocking wait at once.
    """
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        thread = threading.Thread(target=target, name=name, daemon=True)
        thread.start()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)
    return thread


@contextlib.contextmanager
def _sigint_deferred() -> Iterator[None]:
    """Within the block, Ctrl-C is noted, not raised: the KeyboardInterrupt comes once the block ends.

    A submit waits for the forkserver to fork the new worker (for the first one, to preload ilckit). Interrupted
    there, the pool would shut down before it knew the worker, and the worker, started after the pool's queues
    were gone, would print a traceback. Deferred, the interruption stops a pool that knows all its workers.
    Only the main thread can set signal handlers: elsewhere the block changes nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    noted: list[object] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: noted.append(frame))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if noted:
            if callable(previous):
                previous(signal.SIGINT, noted[0])  # the default handler raises KeyboardInterrupt
            elif previous != signal.SIG_IGN:
                raise KeyboardInterrupt


def runtime_entries() -> tuple[list[object], list[object]]:
    """The laws and scenarios registered at run time in this process (not ilckit's, not a plug-in's)."""
    return LAWS.added(), SCENARIOS.added()


def _register(entries: tuple[list[object], list[object]]) -> None:
    """Register the run-time laws and scenarios a sweep's process had (in a worker that lacks them)."""
    for registry, added in zip((LAWS, SCENARIOS), entries, strict=True):
        for entry in added:
            if entry.name not in registry:  # type: ignore[attr-defined]
                registry.add(entry)


def _registered_setting(entries: tuple[list[object], list[object]], config: SweepConfig, setting: Setting) -> object:
    """:func:`run_setting` in a Ray worker, the sweep's run-time laws and scenarios registered first."""
    _register(entries)
    return run_setting(config, setting)


def _init_worker(parent: int, entries: tuple[list[object], list[object]] = ([], [])) -> None:
    """Worker initializer: the run-time laws and scenarios registered, Ctrl-C ignored, an end when the sweep ends.

    Ctrl-C is the sweep's process's to handle. The end comes from a daemon thread that checks the sweep's
    process (and this worker's parent) every second.
    """
    _register(entries)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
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


#: Seconds ``ray.init`` may take to connect to a cluster before the sweep gives up.
RAY_CONNECT_SECONDS = 30.0


def _check_reachable(address: str, source: str) -> None:
    """Refuse at once a ``HOST:PORT`` (or ``ray://HOST:PORT``) where nothing listens: Ray would retry for minutes.

    ``source`` names where the address came from (``--ray-address ADDRESS`` or ``RAY_ADDRESS=ADDRESS``).
    """
    import socket

    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not port.isdigit():
        return  # "auto" or another form Ray resolves itself
    try:
        socket.create_connection((host, int(port)), timeout=5.0).close()
    except OSError as exc:
        raise ConfigError(
            f"{source}: nothing answers at {host}:{port} ({exc.strerror or exc}); "
            f"start the cluster (ray start --head) or {_address_fix(source)}"
        ) from None


def _address_fix(source: str) -> str:
    """How to fix a bad address, by where it came from."""
    if source.startswith("RAY_ADDRESS"):
        return "fix RAY_ADDRESS (or unset it to start a local instance, or pass --ray-address)"
    return "fix the address"


class _DropSigtermNotice:
    """Logging filter: Ray's notice that ``ray.init`` outside the main thread sets no SIGTERM handler."""

    def filter(self, record: object) -> bool:  # noqa: D102
        return "SIGTERM handler is not set" not in str(getattr(record, "msg", ""))


def _connect(ray: object, address: str, source: str) -> None:
    """``ray.init(address)``, given up after :data:`RAY_CONNECT_SECONDS`.

    Ray retries a connection for minutes (a port that is open but not a Ray cluster's, a cluster
    still starting), and ``ray.init`` has no timeout: it runs in a daemon thread the sweep stops
    waiting for.

    Raises:
        ConfigError: The cluster refused the connection, or did not answer within the deadline.
    """
    import logging

    failure: list[BaseException] = []

    def connect() -> None:
        try:
            ray.init(address=address, log_to_driver=False, logging_level=logging.WARNING)  # type: ignore[attr-defined]
        except BaseException as exc:  # handed to the sweep's thread
            failure.append(exc)

    notices = logging.getLogger("ray._private.worker")
    quiet = _DropSigtermNotice()
    notices.addFilter(quiet)  # type: ignore[arg-type]
    try:
        thread = start_daemon(connect, name="ray.init")
        thread.join(RAY_CONNECT_SECONDS)
    finally:
        notices.removeFilter(quiet)  # type: ignore[arg-type]
    if thread.is_alive():
        raise ConfigError(
            f"{source}: no Ray cluster answered within {RAY_CONNECT_SECONDS:g} s (is it a Ray head's GCS port, "
            f"6379 by default?); check the cluster (ray status) or {_address_fix(source)}"
        )
    if failure:
        exc = failure[0]
        if isinstance(exc, (ConnectionError, RuntimeError, ValueError, TimeoutError)):
            raise ConfigError(f"{source}: cannot reach a Ray cluster ({exc})".splitlines()[0]) from None
        raise exc


@contextlib.contextmanager
def ray_connection(workers: int, address: str | None = None) -> Iterator[object]:
    """The ``ray`` module, initialized: as it is, or connected to a cluster, or a local instance.

    The cluster is ``address`` (``--ray-address``), else the one ``RAY_ADDRESS`` names (as in
    ``ray job submit`` or on a head node). With neither, a local instance of ``workers`` CPUs
    starts, ``workers`` capped at the usable CPUs (:func:`capped_workers`). What it starts or
    connects, it shuts down at the end of the block.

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
            source = f"--ray-address {address}"
        elif os.environ.get("RAY_ADDRESS"):
            address = os.environ["RAY_ADDRESS"]
            source = f"RAY_ADDRESS={address}"
        if address:
            _check_reachable(address, source)
            _connect(ray, address, source)
        else:
            cpus = capped_workers(workers)
            try:
                with one_thread_per_worker():  # "local": a new instance, whatever the environment says
                    ray.init(
                        address="local", num_cpus=cpus, include_dashboard=False, log_to_driver=False,
                        logging_level=logging.WARNING,
                    )  # fmt: skip
            except (ConnectionError, RuntimeError, ValueError) as exc:
                raise ConfigError(f"--backend ray: cannot start a local Ray instance ({exc})".splitlines()[0]) from None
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
        task = ray.remote(num_cpus=1, max_retries=0)(_registered_setting)  # type: ignore[attr-defined]
        entries = runtime_entries()
        waiting, running = list(settings), {}
        try:
            while waiting or running:
                while waiting and len(running) < workers:
                    setting = waiting.pop(0)
                    running[task.remote(entries, config, setting)] = setting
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
