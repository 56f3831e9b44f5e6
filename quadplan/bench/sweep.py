"""bench(): run a sweep into a database with a progress bar; what `quadplan bench` calls."""

from __future__ import annotations

import signal
import sqlite3
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from ..errors import ConfigError, QuadplanError
from ..status import RunOutcome
from .config import load_sweep
from .executors import check_scheduler, pending, run_dask, run_local, usable_cores
from .store import claim, connect, done_keys, owner_id, record_software, write_run
from .worker import isolation_mode


def bench(config: str | Path, db: str | Path, *, workers: int | None = None, scheduler: str | None = None,
          resume: bool = False, quiet: bool = False, dry_run: bool = False, retry_failed: bool = False) -> dict:
    """Run (or with dry_run only describe) a sweep; returns counts {total, skipped, done, failed, elsewhere,
    seconds}. retry_failed (with resume): crashed and timed-out runs run again. Another sweep on the same
    database shares the work: each run is claimed first (store.claim), so none is done twice. Ctrl-C stops
    within a second or two, keeps every finished run, and says how to resume."""
    if scheduler is not None and not dry_run:
        check_scheduler(scheduler)  # before the sweep is expanded and the database made
    sweep = load_sweep(config)
    console = Console(quiet=quiet, stderr=True)
    if dry_run:
        print(sweep.describe())
        return {"total": len(sweep.runs), "skipped": 0, "done": 0, "failed": 0, "seconds": 0.0}
    workers = _workers(workers, scheduler, console)
    if retry_failed and not resume:
        raise ConfigError("--retry-failed reruns the failed runs of a stored sweep: give it with --resume")
    conn = connect(db)
    todo, already = _pending(conn, sweep, db, resume, retry_failed)
    if todo:
        record_software(conn, sweep.name)
    counts = {"total": len(sweep.runs), "skipped": already, "done": 0, "failed": 0, "elsewhere": 0}
    claims = _Claims(connect(db, any_thread=True), owner_id())
    t0 = time.perf_counter()
    progress = _progress(console, quiet)
    with progress:
        task = progress.add_task(sweep.name, total=len(todo), failures=0)
        on_result = _storer(conn, sweep, config, db, counts, progress, task)
        if isolation_mode() == "spawn":
            console.print("note: os.fork is unavailable here (or QUADPLAN_NO_ZYGOTE is set): every run starts "
                          "a fresh interpreter (~1 s of start-up per run)")
        counts["isolation"] = _execute(todo, workers, scheduler, on_result, claims, conn, progress,
                                       lambda: _stopped_line(counts, already, len(sweep.runs), config, db))
    claims.release()
    claims.conn.close()
    conn.close()
    counts["seconds"] = time.perf_counter() - t0
    return counts


def _workers(workers: int | None, scheduler: str | None, console: Console) -> int:
    """The number of parallel runs: --workers checked (1..1024), at most the cores on a local sweep, else one
    per core."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= 1024):
        raise ConfigError(f"--workers {workers}: a whole number of parallel runs, 1..1024 (leave it out for one per "
                          "core)")
    cores = usable_cores()
    if workers is not None and workers > cores and scheduler in (None, "local"):
        console.print(f"note: --workers {workers}: this machine runs {cores} at once (its cores); using {cores}")
        workers = cores
    return workers or cores


def _pending(conn: sqlite3.Connection, sweep, db, resume: bool, retry_failed: bool) -> tuple[list, int]:
    """The sweep's runs not stored yet and how many are; a sweep partly stored is refused without --resume."""
    todo = pending(sweep.runs, done_keys(conn, retry_failed))
    already = len(sweep.runs) - len(todo)
    if already and not resume:
        raise ConfigError(f"{db}: {already} of the {len(sweep.runs)} runs of this sweep are stored already; "
                          "use --resume to complete it (or another --db)")
    return todo, already


@dataclass(frozen=True)
class _Claims:
    """This sweep's claims on runs (store.claim), through one connection the executor's threads share one at a
    time (lock)."""

    conn: sqlite3.Connection
    owner: str
    lock: threading.Lock = field(default_factory=threading.Lock)

    def claim(self, spec) -> bool:
        """Claim the run (False: another sweep on the database has it)."""
        with self.lock:
            return claim(self.conn, spec.key, self.owner)

    def release(self) -> None:
        """Drop every claim of this sweep (the runs not stored become free for others)."""
        self.conn.execute("DELETE FROM quadplan_claims WHERE owner = ?", (self.owner,))


def _progress(console: Console, quiet: bool) -> Progress:
    """The sweep's progress bar: runs done of the total, failures, elapsed time and ETA."""
    return Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                    TextColumn("failures {task.fields[failures]}"), TimeElapsedColumn(), TextColumn("ETA"),
                    TimeRemainingColumn(), console=console, disable=quiet)


def _storer(conn: sqlite3.Connection, sweep, config, db, counts: dict, progress: Progress, task):
    """on_result(spec, out) for the executors: store the run (one transaction), count it, advance the bar. A
    database that stops taking writes mid-sweep is a QuadplanError saying what is kept and how to resume."""
    def on_result(spec, out):
        if out["outcome"] == RunOutcome.ELSEWHERE:  # another sweep on this database has it
            counts["elsewhere"] += 1
            progress.update(task, advance=1)
            return
        try:
            write_run(conn, sweep.name, spec, out)
        except sqlite3.OperationalError as e:  # a full disk or an I/O error mid-sweep: what is stored stays
            raise QuadplanError(f"{db}: cannot store run {spec.key[:12]} ({e}); the {counts['done']} runs of this "
                                f"session stored before it are kept ({counts['skipped'] + counts['done']} of "
                                f"{len(sweep.runs)}); free some space and run `quadplan bench {config} --db {db} "
                                "--resume`") from None
        counts["done"] += 1
        if out["outcome"] != RunOutcome.OK or not out["result"]["plan"]["solved"]:
            counts["failed"] += 1
        progress.update(task, advance=1, failures=counts["failed"])

    return on_result


def _stopped_line(counts: dict, already: int, total: int, config, db) -> str:
    """What an interrupted sweep says (with --quiet too: the command that resumes is what a script needs)."""
    return (f"stopped: {counts['done']} runs of this session stored in {db} ({already + counts['done']} of {total} "
            f"in all); `quadplan bench {config} --db {db} --resume` finishes the sweep")


def _execute(todo: list, workers: int, scheduler: str | None, on_result, claims: _Claims,
             conn: sqlite3.Connection, progress: Progress, stopped) -> str:
    """Run the pending runs on Dask (scheduler) or local warm workers, SIGINT/SIGTERM stopping them as Ctrl-C
    does; returns the isolation the executor used. On an error or an interruption the claims are dropped and
    the database closed before it propagates (stopped(): the line an interruption prints)."""
    stop = threading.Event()
    restore = _stop_on_signals(None if scheduler else stop)
    try:
        if scheduler:
            return run_dask([s for s in todo if claims.claim(s)], scheduler, workers, on_result)
        return run_local(todo, workers, on_result, claim=claims.claim, stop=stop)
    except QuadplanError:
        progress.stop()
        try:
            claims.release()
        except sqlite3.Error:  # the disk that stopped the sweep may refuse this too; claims expire
            pass
        conn.close()
        raise
    except KeyboardInterrupt as e:
        if stop.is_set():  # the signal's name, for the exit status
            e.args = (getattr(stop, "name", "SIGINT"),)
        progress.stop()
        claims.release()
        conn.close()
        print(stopped(), file=sys.stderr)
        raise
    finally:
        restore()


def _stop_on_signals(event: threading.Event | None = None):
    """SIGINT and SIGTERM stop the sweep as Ctrl-C does (KeyboardInterrupt in this thread: the runs in flight
    are killed, the claims dropped, the resume command printed), however the sweep was started: `cmd &` in a
    script starts it with SIGINT ignored, and SIGTERM killed it without a word. event: set instead, for an
    executor that looks at it between results (raising at an arbitrary point could leave a lock of the futures
    or the progress bar held, and the shut-down waited on it). Returns what restores the handlers before (a
    no-op off the main thread, where signals cannot be handled)."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None

    def stop(signum, frame):
        for sig in (signal.SIGINT, signal.SIGTERM):  # the clean-up (well under 2 s) is not cut by a second one
            signal.signal(sig, signal.SIG_IGN)
        name = signal.Signals(signum).name
        if event is None:
            raise KeyboardInterrupt(name)
        event.name = name
        event.set()

    before = {sig: signal.signal(sig, stop) for sig in (signal.SIGINT, signal.SIGTERM)}

    def restore():
        for sig, handler in before.items():
            signal.signal(sig, handler)

    return restore
