"""bench(): run a sweep into a database with a progress bar; what `quadplan bench` calls."""

from __future__ import annotations

import sqlite3
import threading
import time
from pathlib import Path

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
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    if scheduler is not None and not dry_run:
        check_scheduler(scheduler)  # before the sweep is expanded and the database made
    sweep = load_sweep(config)
    console = Console(quiet=quiet, stderr=True)
    if dry_run:
        print(sweep.describe())
        return {"total": len(sweep.runs), "skipped": 0, "done": 0, "failed": 0, "seconds": 0.0}
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= 1024):
        raise ConfigError(f"--workers {workers}: a whole number of parallel runs, 1..1024 (leave it out for one per "
                          "core)")
    cores = usable_cores()
    if workers is not None and workers > cores and scheduler in (None, "local"):
        console.print(f"note: --workers {workers}: this machine runs {cores} at once (its cores); using {cores}")
        workers = cores
    workers = workers or cores
    if retry_failed and not resume:
        raise ConfigError("--retry-failed reruns the failed runs of a stored sweep: give it with --resume")
    conn = connect(db)
    stored = done_keys(conn, retry_failed)
    todo = pending(sweep.runs, stored)
    already = len(sweep.runs) - len(todo)
    if already and not resume:
        raise ConfigError(f"{db}: {already} of the {len(sweep.runs)} runs of this sweep are stored already; "
                          "use --resume to complete it (or another --db)")
    if todo:
        record_software(conn, sweep.name)
    counts = {"total": len(sweep.runs), "skipped": already, "done": 0, "failed": 0, "elsewhere": 0}
    owner = owner_id()
    claims = connect(db, any_thread=True)  # used by the executor's threads, one at a time (claims_lock)
    claims_lock = threading.Lock()

    def claim_run(spec) -> bool:
        with claims_lock:
            return claim(claims, spec.key, owner)

    t0 = time.perf_counter()
    progress = Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                        TextColumn("failures {task.fields[failures]}"), TimeElapsedColumn(), TextColumn("ETA"),
                        TimeRemainingColumn(), console=console, disable=quiet)
    with progress:
        task = progress.add_task(sweep.name, total=len(todo), failures=0)

        def on_result(spec, out):
            if out["outcome"] == RunOutcome.ELSEWHERE:  # another sweep on this database has it
                counts["elsewhere"] += 1
                progress.update(task, advance=1)
                return
            try:
                write_run(conn, sweep.name, spec, out)
            except sqlite3.OperationalError as e:  # a full disk or an I/O error mid-sweep: what is stored stays
                raise QuadplanError(f"{db}: cannot store run {spec.key[:12]} ({e}); the {counts['done']} runs of this "
                                    f"session stored before it are kept ({already + counts['done']} of "
                                    f"{len(sweep.runs)}); free some space and run `quadplan bench {config} --db {db} "
                                    "--resume`") from None
            counts["done"] += 1
            if out["outcome"] != RunOutcome.OK or not out["result"]["plan"]["solved"]:
                counts["failed"] += 1
            progress.update(task, advance=1, failures=counts["failed"])

        mode = isolation_mode()
        if mode == "spawn":
            console.print("note: os.fork is unavailable here (or QUADPLAN_NO_ZYGOTE is set): every run starts "
                          "a fresh interpreter (~1 s of start-up per run)")
        stop = threading.Event()
        restore = _stop_on_signals(None if scheduler else stop)
        try:
            if scheduler:
                counts["isolation"] = run_dask([s for s in todo if claim_run(s)], scheduler, workers, on_result)
            else:
                counts["isolation"] = run_local(todo, workers, on_result, claim=claim_run, stop=stop)
        except QuadplanError:
            progress.stop()
            try:
                claims.execute("DELETE FROM quadplan_claims WHERE owner = ?", (owner,))
            except sqlite3.Error:  # the disk that stopped the sweep may refuse this too; claims expire
                pass
            conn.close()
            raise
        except KeyboardInterrupt as e:
            if stop.is_set():  # the signal's name, for the exit status
                e.args = (getattr(stop, "name", "SIGINT"),)
            progress.stop()
            claims.execute("DELETE FROM quadplan_claims WHERE owner = ?", (owner,))
            conn.close()
            import sys

            # said with --quiet too: the command that resumes is what a script needs
            print(f"stopped: {counts['done']} runs of this session stored in {db} "
                  f"({already + counts['done']} of {len(sweep.runs)} in all); "
                  f"`quadplan bench {config} --db {db} --resume` finishes the sweep", file=sys.stderr)
            raise
        finally:
            restore()
    claims.execute("DELETE FROM quadplan_claims WHERE owner = ?", (owner,))
    claims.close()
    conn.close()
    counts["seconds"] = time.perf_counter() - t0
    return counts


def _stop_on_signals(event: threading.Event | None = None):
    """SIGINT and SIGTERM stop the sweep as Ctrl-C does (KeyboardInterrupt in this thread: the runs in flight
    are killed, the claims dropped, the resume command printed), however the sweep was started: `cmd &` in a
    script starts it with SIGINT ignored, and SIGTERM killed it without a word. event: set instead, for an
    executor that looks at it between results (raising at an arbitrary point could leave a lock of the futures
    or the progress bar held, and the shut-down waited on it). Returns what restores the handlers before (a
    no-op off the main thread, where signals cannot be handled)."""
    import signal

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
