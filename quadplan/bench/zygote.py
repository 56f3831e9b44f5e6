"""Warm isolated workers: a zygote process imports everything and loads the compiled kernels once, then forks a
fresh child for every run.

    parent (sweep)  --JSON line-->  zygote (warm, never touches OMPL's RNG)  --fork-->  child: run_spec(spec)
                    <--JSON line--                                          <--pipe--

Isolation is what the one-interpreter-per-run design gave: a child that crashes (a signal, os._exit) or hangs
loses only its run; OMPL's process-wide seed is set once in a process that has never sampled (the zygote only
imports modules and warms numba kernels, it builds no OMPL object). What it saves is the interpreter start-up,
the imports and the kernel loads (0.9-1.9 s per run before): the per-run cost is a fork.

Lifetimes: a child times itself out (SIGALRM with the default action, which the kernel delivers whatever the
child is doing) and dies with the zygote (PR_SET_PDEATHSIG on Linux); the zygote dies with the sweep (its own
death signal, and end-of-file on its stdin, which the kernel closes when the parent dies however it dies). A
zygote lives in its own process group, so a Ctrl-C in the terminal reaches the sweep only, which then stops
its zygotes.

Where os.fork does not exist (Windows) or QUADPLAN_NO_ZYGOTE is set, the sweep falls back to one fresh
interpreter per run (worker.execute_spawn) and says so.
"""

from __future__ import annotations

import ctypes
import json
import math
import os
import select
import signal
import subprocess
import sys
import tempfile
import time

from .. import pipeline  # noqa: F401  (planning, trajectory, flight, world: what every run imports)
from .._lazy import lazy
from ..flight import FlightSettings
from ..flight.simulate import warm_kernels
from ..pipeline import Scenario
from ..planning import boxes, ompl_plan, report_rrtstar  # noqa: F401  (the solves the records name; OMPL itself: load_planning)
from ..planning.plan import load_planning, plan
from ..planning.registry import describe_planners
from ..schema import _adapter
from ..status import RunOutcome
from ..trajectory import TrajectorySettings, conic, solvers  # noqa: F401
from ..world.freespace import clear_cache
from ..world.model import Query, Robot, World
from . import child  # noqa: F401
from .child import STAGE_MARK, last_stage

PR_SET_PDEATHSIG = 1


def fork_available() -> bool:
    """True where runs can be forked from a warm zygote."""
    return hasattr(os, "fork") and not os.environ.get("QUADPLAN_NO_ZYGOTE")


def _die_with_parent() -> None:
    """Ask the kernel to SIGKILL this process when its parent dies (Linux; elsewhere stdin EOF serves)."""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
        except (OSError, AttributeError):
            pass


def warm() -> float:
    """Import every stage and load every compiled kernel a run uses, without touching OMPL's RNG; seconds."""
    t0 = time.perf_counter()
    lazy.cvxpy  # noqa: B018  (imported now: every back end's modelling layer but clarabel-direct's, ~1 s)

    for kind in (Scenario, TrajectorySettings, FlightSettings):  # the settings loaders a run builds
        _adapter(kind)
    describe_planners()  # every planner's parameter table, read in a fork: children inherit them, RNG untouched
    load_planning()  # OMPL's modules, the collision and the exact decomposition's kernels
    _warm_plan()  # every first-call cost of the planning stage besides
    warm_kernels()  # flight kernels
    return time.perf_counter() - t0


def _warm_plan() -> None:
    """One plan on a small wall world with the boxes planner, which draws no random numbers (OMPL's RNG stays
    untouched, so a child's seed still takes): the query check, the exact decomposition and its search, the
    shortcut. Without it every fork paid their first calls itself, 60-110 ms per run (measured: RRTConnect on
    map1 at a 0.05 s limit timed out before its planner started in 830 of 1,000 runs; 0 of 1,000 after)."""
    import numpy as np

    world = World(np.zeros(3), np.full(3, 10.0), np.array([[4.0, 0.0, 0.0]]), np.array([[6.0, 10.0, 6.0]]),
                  np.full((1, 3), 0.5), source="<zygote warm-up>")
    plan(world, Robot(), Query([2.0, 5.0, 2.0], [8.0, 5.0, 2.0]), "boxes", time_limit=60.0)
    clear_cache()  # the warm-up's decomposition is no run's


def _child(spec: dict, timeout: float, wfd: int, log: int, target) -> None:
    """In the forked child: own death signal and alarm, output to the log, result to the pipe, no teardown."""
    code = 0
    try:
        os.setpgid(0, 0)
        _die_with_parent()
        signal.signal(signal.SIGALRM, signal.SIG_DFL)
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        signal.alarm(max(1, math.ceil(timeout)))  # the child's own time limit, honoured even if we are gone
        os.dup2(log, 1)
        os.dup2(log, 2)
        import faulthandler

        faulthandler.enable(file=2)  # a crash's Python stack goes to the run's log (its error message)
        if target is None:
            from .child import run_spec as target

        data = json.dumps(target(spec)).encode()
        view = memoryview(data)
        while view:
            n = os.write(wfd, view)
            view = view[n:]
    except BaseException as e:  # noqa: BLE001  (anything: report it as the run's crash)
        try:
            os.write(log, f"\n{type(e).__name__}: {e}\n".encode())
        except OSError:
            pass
        code = 1
    os._exit(code)


def run_forked(spec: dict, timeout: float, stdin_fd: int | None = None, target=None) -> dict:
    """Fork one child for spec, wait for its result at most timeout s; {'outcome', 'result', 'wall', 'error',
    'memory_mb'}. stdin_fd: a descriptor whose end-of-file means the parent is gone (kill the child, exit).
    target(spec) -> JSON-able dict is what the child runs (child.run_spec unless given)."""
    rfd, wfd = os.pipe()
    log = tempfile.TemporaryFile()
    t0 = time.perf_counter()
    pid = os.fork()
    if pid == 0:
        os.close(rfd)
        _child(spec, timeout, wfd, log.fileno(), target)
    os.close(wfd)
    chunks, deadline, outcome = [], t0 + timeout, None
    watch = [rfd] + ([stdin_fd] if stdin_fd is not None else [])
    while True:
        left = deadline - time.perf_counter()
        if left <= 0:
            outcome = "timeout"
            break
        ready, _, _ = select.select(watch, [], [], left)
        if stdin_fd is not None and stdin_fd in ready:
            # no request comes while a run is going, so a readable stdin is end-of-file: the parent is gone
            _kill(pid)
            os._exit(0)
        if rfd in ready:
            b = os.read(rfd, 1 << 20)
            if not b:
                break
            chunks.append(b)
    os.close(rfd)
    if outcome == RunOutcome.TIMEOUT:
        _kill(pid)
    _, status, usage = os.wait4(pid, 0)
    wall = time.perf_counter() - t0
    memory = usage.ru_maxrss / 1024.0  # kB on Linux: the child's peak resident set (inherited pages included)
    if os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0 and chunks and outcome != RunOutcome.TIMEOUT:
        return {"outcome": "ok", "result": json.loads(b"".join(chunks)), "wall": wall, "memory_mb": memory,
                "error": None, "stage": None}

    log.seek(0)
    text = log.read().decode(errors="replace")
    stage = last_stage(text)
    if outcome == RunOutcome.TIMEOUT:
        return {"outcome": "timeout", "result": None, "wall": wall, "memory_mb": memory, "stage": stage,
                "error": f"no result after {timeout:g} s (in the {stage or 'set-up'} stage); the process was killed"}
    tail = [ln for ln in text.splitlines() if ln.strip() and not ln.startswith(STAGE_MARK)]
    how = (f"killed by signal {os.WTERMSIG(status)}" if os.WIFSIGNALED(status)
           else f"exit status {os.WEXITSTATUS(status)}")
    if os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGALRM:
        return {"outcome": "timeout", "result": None, "wall": wall, "memory_mb": memory, "stage": stage,
                "error": f"no result after {timeout:g} s (in the {stage or 'set-up'} stage); the run's own alarm "
                         "killed it"}
    return {"outcome": "crash", "result": None, "wall": wall, "memory_mb": memory, "stage": stage,
            "error": f"{how} in the {stage or 'set-up'} stage: {(tail or [''])[-1][:300]}"}


def _kill(pid: int) -> None:
    for target in (lambda: os.killpg(pid, signal.SIGKILL), lambda: os.kill(pid, signal.SIGKILL)):
        try:
            target()
            return
        except (ProcessLookupError, PermissionError):
            continue


def serve() -> None:
    """The zygote's loop: warm up, say so, then one JSON request line in -> one JSON response line out."""
    _die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the sweep's to handle; it stops us
    out = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)  # anything a library prints goes to stderr, never into the protocol
    seconds = warm()
    import gc

    gc.collect()
    gc.freeze()  # the warm heap is never scanned again, so a child's collections copy none of its pages
    out.write(json.dumps({"ready": True, "warm_seconds": seconds, "pid": os.getpid()}) + "\n")
    out.flush()
    stdin = sys.stdin.buffer
    for line in iter(stdin.readline, b""):
        req = json.loads(line)
        res = run_forked(req["spec"], float(req["timeout"]), stdin_fd=stdin.fileno())
        out.write(json.dumps(res) + "\n")
        out.flush()
    os._exit(0)


class Zygote:
    """The parent's handle on one zygote process: run(spec_dict, timeout) -> outcome dict; close()."""

    def __init__(self, wait: bool = True) -> None:
        self.log = tempfile.TemporaryFile()
        self.proc = subprocess.Popen([sys.executable, "-m", "quadplan.bench.zygote"], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=self.log, start_new_session=True)
        self.warm_seconds, self.pid, self.closed = None, None, False
        if wait:
            self.wait_ready()

    def wait_ready(self) -> None:
        """Block until the zygote has warmed up (start several, then wait for each: they warm in parallel)."""
        if self.pid is not None:
            return
        hello = self.proc.stdout.readline()
        if not hello:
            self.proc.wait()
            self.log.seek(0)
            tail = [ln for ln in self.log.read().decode(errors="replace").splitlines() if ln.strip()]
            raise RuntimeError(f"the zygote process ended before it was ready: {(tail or ['?'])[-1]}")
        info = json.loads(hello)
        self.warm_seconds, self.pid = float(info["warm_seconds"]), int(info["pid"])

    def run(self, spec: dict, timeout: float) -> dict:
        """One run in a fresh fork; if the zygote itself is gone, the run is a crash and the zygote restarts."""
        try:
            self.proc.stdin.write((json.dumps({"spec": spec, "timeout": timeout}) + "\n").encode())
            self.proc.stdin.flush()
            line = self.proc.stdout.readline()
        except (BrokenPipeError, OSError):
            line = b""
        if not line:
            if self.closed:  # stopped by the sweep (Ctrl-C): the run was cut short, not crashed
                return {"outcome": "stopped", "result": None, "wall": None, "memory_mb": None, "stage": None,
                        "error": "the sweep was stopped during this run"}
            self.close()
            self.__init__()
            return {"outcome": "crash", "result": None, "wall": None, "memory_mb": None, "stage": None,
                    "error": "the worker's zygote process died during the run"}
        return json.loads(line)

    def close(self) -> None:
        """Stop the zygote (its running child dies with it)."""
        self.closed = True
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                self.proc.kill()
        self.proc.wait()
        for f in (self.proc.stdin, self.proc.stdout, self.log):
            try:
                f.close()
            except OSError:
                pass


if __name__ == "__main__":
    serve()
