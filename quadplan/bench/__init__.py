"""Benchmark harness: sweep configs, isolated runs, local and Dask executors, the SQLite store, reports."""

from .config import RunSpec, SweepConfig, TrajVariant, load_sweep
from .store import connect, done_keys, write_run
from .worker import execute

__all__ = ["RunSpec", "SweepConfig", "TrajVariant", "connect", "done_keys", "execute", "load_sweep", "write_run"]
