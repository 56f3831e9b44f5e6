"""The Dask side of the warm workers: a worker plugin through which each Dask worker process hosts one zygote
(imported only when a sweep runs on Dask)."""

from __future__ import annotations

from .._lazy import lazy
from .worker import WorkerPool


class ZygotePlugin(lazy.distributed.WorkerPlugin):
    """Starts a WorkerPool(1) (one warm zygote) when a Dask worker starts, stops it when the worker stops."""

    name = "quadplan-zygote"

    def __init__(self, mode: str | None = None) -> None:
        self.mode = mode
        self.pool = None

    def setup(self, worker) -> None:
        self.pool = WorkerPool(1, self.mode)

    def teardown(self, worker) -> None:
        if self.pool is not None:
            self.pool.close()
