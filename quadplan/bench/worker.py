"""Run one RunSpec isolated from the sweep, with a timeout: in a fork of a warm zygote (zygote.py) where fork
exists, else in a fresh interpreter (execute_spawn). Every executor (local pool, Dask) goes through here, so
both produce the same rows: {'key', 'outcome' ok|crash|timeout, 'result' or None, 'wall' s, 'error',
'memory_mb' (the run's peak RSS, MB; None in spawn mode)}."""

from __future__ import annotations

import json
import queue
import subprocess
import sys
import time
from dataclasses import asdict

from .child import STAGE_MARK, last_stage
from .config import RunSpec
from .zygote import Zygote, fork_available


def execute_spawn(spec: RunSpec) -> dict:
    """The spec in a child interpreter of its own (the fallback where fork is unavailable): a crash (signal,
    no result) or a hang (timeout) becomes a 'crash' / 'timeout' outcome so the sweep goes on."""
    payload = json.dumps(asdict(spec))
    t0 = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, "-m", "quadplan.bench.child"], input=payload, capture_output=True,
                           text=True, timeout=spec.timeout)
    except subprocess.TimeoutExpired as e:
        err = e.stderr.decode(errors="replace") if isinstance(e.stderr, bytes) else (e.stderr or "")
        stage = last_stage(err)
        return {"key": spec.key, "outcome": "timeout", "result": None, "wall": time.perf_counter() - t0,
                "error": f"no result after {spec.timeout:g} s (in the {stage or 'set-up'} stage); the process was "
                         "killed", "memory_mb": None, "stage": stage}
    wall = time.perf_counter() - t0
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("{")]
    if p.returncode == 0 and lines:
        return {"key": spec.key, "outcome": "ok", "result": json.loads(lines[-1]), "wall": wall, "error": None,
                "memory_mb": None, "stage": None}
    stage = last_stage(p.stderr)
    err = ([ln for ln in p.stderr.strip().splitlines() if not ln.startswith(STAGE_MARK)] or [""])[-1][:300]
    how = f"killed by signal {-p.returncode}" if p.returncode < 0 else f"exit status {p.returncode}"
    return {"key": spec.key, "outcome": "crash", "result": None, "wall": wall, "stage": stage,
            "error": f"{how} in the {stage or 'set-up'} stage: {err}", "memory_mb": None}


def isolation_mode(mode: str | None = None) -> str:
    """'zygote' (fork from a warm process) where fork exists and QUADPLAN_NO_ZYGOTE is unset, else 'spawn'."""
    if mode not in (None, "zygote", "spawn"):
        raise ValueError(f"isolation mode {mode!r}: use 'zygote' or 'spawn'")
    if mode == "zygote" and not fork_available():
        return "spawn"
    return mode or ("zygote" if fork_available() else "spawn")


class WorkerPool:
    """`size` warm zygotes shared by the threads of an executor; execute(spec) forks the run from a free one.
    mode is 'zygote' or 'spawn' (no fork on this platform, or QUADPLAN_NO_ZYGOTE set)."""

    def __init__(self, size: int, mode: str | None = None) -> None:
        self.mode = isolation_mode(mode)
        self._free: queue.Queue[Zygote] = queue.Queue()
        self._all: list[Zygote] = []
        if self.mode == "zygote":
            self._all = [Zygote(wait=False) for _ in range(max(1, size))]
            for z in self._all:
                z.wait_ready()
                self._free.put(z)

    def execute(self, spec: RunSpec) -> dict:
        """One isolated run of spec (see the module docstring for the outcome dict)."""
        if self.mode == "spawn":
            return execute_spawn(spec)
        z = self._free.get()
        try:
            out = z.run(asdict(spec), spec.timeout)
        finally:
            self._free.put(z)
        out["key"] = spec.key
        return out

    def close(self) -> None:
        """Stop every zygote (a run still going dies with its zygote)."""
        for z in self._all:
            z.close()

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def execute(spec: RunSpec) -> dict:
    """One isolated run with a zygote of its own (for a single call; sweeps keep a WorkerPool)."""
    with WorkerPool(1) as pool:
        return pool.execute(spec)
