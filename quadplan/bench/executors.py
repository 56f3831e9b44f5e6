"""Executors: a local pool (threads that each wait on one isolated child interpreter) and Dask distributed.
Both call worker.execute, so they produce the same rows."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor, as_completed

from .config import RunSpec
from .worker import execute


def run_local(specs: list[RunSpec], workers: int, on_result: Callable[[RunSpec, dict], None]) -> None:
    """Run specs `workers` at a time, each in its own child process; on_result is called in this thread."""
    by_key = {s.key: s for s in specs}
    with ThreadPoolExecutor(max_workers=max(1, workers)) as ex:
        futures = [ex.submit(execute, s) for s in specs]
        for f in as_completed(futures):
            out = f.result()
            on_result(by_key[out["key"]], out)


def run_dask(specs: list[RunSpec], scheduler: str, workers: int, on_result: Callable[[RunSpec, dict], None]
             ) -> None:
    """Run specs on Dask: scheduler 'local' starts a LocalCluster on loopback with `workers` processes, else
    the address of a running scheduler (tcp://HOST:PORT, e.g. one started by dask-jobqueue on Slurm)."""
    from dask.distributed import Client, LocalCluster
    from dask.distributed import as_completed as dask_completed

    cluster = None
    if scheduler == "local":
        cluster = LocalCluster(n_workers=max(1, workers), threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None)
        client = Client(cluster)
    else:
        client = Client(scheduler)
    by_key = {s.key: s for s in specs}
    try:
        futures = client.map(execute, specs, pure=False)
        for f in dask_completed(futures):
            out = f.result()
            on_result(by_key[out["key"]], out)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def pending(specs: Iterable[RunSpec], done: set[str]) -> list[RunSpec]:
    """The specs whose key is not stored yet."""
    return [s for s in specs if s.key not in done]
