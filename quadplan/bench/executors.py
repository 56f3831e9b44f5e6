"""Executors: a local pool (threads that each hand one run at a time to a warm zygote, worker.py) and Dask
distributed (each Dask worker process hosts a zygote through a worker plugin). Both go through
WorkerPool.execute, so they produce the same rows."""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, as_completed, wait

from .._lazy import lazy
from ..errors import ConfigError, QuadplanError
from ..status import RunOutcome
from .config import RunSpec
from .worker import WorkerPool, isolation_mode


def run_local(specs: list[RunSpec], workers: int, on_result: Callable[[RunSpec, dict], None],
              mode: str | None = None, claim: Callable[[RunSpec], bool] | None = None,
              stop: threading.Event | None = None) -> str:
    """Run specs `workers` at a time, each isolated; on_result is called in this thread. claim(spec) -> False
    skips a run another sweep has (outcome 'elsewhere'). Ctrl-C stops the runs in flight at once (their zygotes
    are killed; nothing of them is stored) and re-raises. stop: an event a signal handler sets; it is looked
    at between results (every 0.1 s), where stopping cannot leave a lock of this thread's held, and raises
    KeyboardInterrupt there. Returns the isolation mode."""
    by_key = {s.key: s for s in specs}
    pool = WorkerPool(workers, mode)
    ex = ThreadPoolExecutor(max_workers=max(1, workers))

    def job(s: RunSpec) -> dict:
        if claim is not None and not claim(s):
            return {"key": s.key, "outcome": "elsewhere", "result": None}
        return pool.execute(s)

    try:
        futures = [ex.submit(job, s) for s in specs]
        if stop is None:
            for f in as_completed(futures):
                out = f.result()
                if out["outcome"] != RunOutcome.STOPPED:
                    on_result(by_key[out["key"]], out)
        else:
            waiting = set(futures)
            while waiting:
                if stop.is_set():
                    raise KeyboardInterrupt("stopped")
                done, waiting = wait(waiting, timeout=0.1, return_when=FIRST_COMPLETED)
                for f in done:
                    out = f.result()
                    if out["outcome"] != RunOutcome.STOPPED:
                        on_result(by_key[out["key"]], out)
            if stop.is_set():
                raise KeyboardInterrupt("stopped")
    except BaseException:
        pool.close()  # first: the runs in flight end now, so the threads return
        ex.shutdown(wait=True, cancel_futures=True)
        raise
    ex.shutdown(wait=True)
    pool.close()
    return pool.mode


def _execute_on_dask_worker(specs: list[RunSpec]) -> list[dict]:
    """One Dask task: a batch of runs, each forked from this worker's warm zygote in turn."""
    get_worker = lazy.distributed.get_worker

    from .dask_plugin import ZygotePlugin  # here: defining it imports dask.distributed (~1 s)

    pool = get_worker().plugins[ZygotePlugin.name].pool
    return [pool.execute(s) for s in specs]


def batch_size(runs: int, workers: int) -> int:
    """Runs per Dask task: batches of up to 16, with at least 8 tasks per worker (so the work spreads evenly and
    the progress moves); 1 for a small sweep. Why batches: docs/notes/measurements.md, "Benchmarks"."""
    return max(1, min(16, runs // (8 * max(1, workers))))


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity, else os.cpu_count())."""
    import os

    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def check_scheduler(scheduler: str) -> str:
    """The --scheduler value, checked before any work: 'local', or the address of a running Dask scheduler
    (tcp://HOST:PORT or tls://HOST:PORT, port 1..65535) that accepts a connection within 5 s; ConfigError in
    one line otherwise (was a traceback, after a 30 s wait for a closed port)."""
    import socket
    from urllib.parse import urlsplit

    if scheduler == "local":
        return scheduler
    hint = "give 'local' (a LocalCluster on this machine) or a running scheduler's tcp://HOST:PORT"
    try:
        u = urlsplit(scheduler)
        port = u.port
    except ValueError as e:
        raise ConfigError(f"--scheduler {scheduler!r}: not an address ({e}); {hint}") from None
    if u.scheme not in ("tcp", "tls") or not u.hostname or port is None or u.path not in ("", "/"):
        raise ConfigError(f"--scheduler {scheduler!r}: not 'local' nor tcp://HOST:PORT; {hint}")
    try:
        with socket.create_connection((u.hostname, port), timeout=5):
            pass
    except OSError as e:
        raise ConfigError(f"--scheduler {scheduler}: no scheduler answers there ({e.strerror or e}); start one "
                          f"(`dask scheduler`) or {hint}") from None
    return scheduler


def run_dask(specs: list[RunSpec], scheduler: str, workers: int, on_result: Callable[[RunSpec, dict], None],
             mode: str | None = None) -> str:
    """Run specs on Dask: scheduler 'local' starts a LocalCluster on loopback with `workers` processes, else
    the address of a running scheduler (tcp://HOST:PORT, e.g. one started by dask-jobqueue on Slurm). Every
    Dask worker hosts a warm zygote (ZygotePlugin); a task is a batch of runs (batch_size: by the cluster's
    worker threads), each still isolated in its own fork and stored as its batch returns. Returns the
    isolation mode."""
    Client, LocalCluster = lazy.distributed.Client, lazy.distributed.LocalCluster
    dask_completed = lazy.distributed.as_completed

    cluster = None
    if scheduler == "local":
        cluster = LocalCluster(n_workers=max(1, workers), threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None)
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as e:
            raise QuadplanError(f"--scheduler {scheduler}: cannot connect ({e}); nothing was run") from None
    from .dask_plugin import ZygotePlugin  # here: defining it imports dask.distributed (~1 s)

    by_key = {s.key: s for s in specs}
    plugin = ZygotePlugin(mode)
    try:
        client.register_plugin(plugin, name=ZygotePlugin.name)
        n = batch_size(len(specs), sum(client.nthreads().values()) or workers)
        batches = [specs[i:i + n] for i in range(0, len(specs), n)]
        futures = client.map(_execute_on_dask_worker, batches, pure=False)
        for f in dask_completed(futures):
            for out in f.result():
                on_result(by_key[out["key"]], out)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return isolation_mode(mode)


def pending(specs: Iterable[RunSpec], done: set[str]) -> list[RunSpec]:
    """The specs whose key is not stored yet."""
    return [s for s in specs if s.key not in done]
