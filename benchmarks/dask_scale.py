"""Issue 24's large sweep: N plan-only runs (RRTConnect, 0.05 s each, map1) on a Dask cluster started as separate
processes on loopback (`dask scheduler`, then `dask worker --nworkers W --nthreads 1`), one database, interrupted
once and resumed; then `quadplan report` and `quadplan.results.load` on a database of 100,000 rows.

Measured side by side in this run:
1. the machine's own two-process scaling (the same CPU-bound loop in 1, 2, then 1 process: benchmarks/sweeps.py),
   read twice before, twice between and twice after the sweeps, the median the reference (this machine is
   shared: single readings ranged 1.3-2.5 x within minutes);
2. the sweep's throughput on 1 worker (a `--subset` of the runs) and on 2 workers (all N, interrupted by SIGINT
   after `--interrupt` s and finished with `--resume`), and their ratio beside (1);
3. the stored rows (every run exactly once), and the report and load times on 10^5 rows (the sweep's rows copied
   with fresh run ids until there are 100,000: a synthetic database of real rows).

The same sweep on Slurm: start the cluster with dask-jobqueue (README, "Dask and Slurm") and pass its
scheduler_address to `quadplan bench --scheduler`; the code path is the one exercised here (a scheduler reached
by address, workers in other processes).

Run: .venv/bin/python benchmarks/dask_scale.py [--runs 10000] [--subset 1000] [--interrupt 60]
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SPIN = 12_000_000  # loop length of one machine-scaling reading (~1 s per process on this machine)
BIN = Path(sys.executable).parent


def config(runs: int, name: str) -> str:
    return f"""
[sweep]
name = "{name}"
maps = ["map1.txt"]
margin = 0.25
robot = [0.10, 0.10, 0.05]
queries = "map"
runs = {runs}
seed = 1
time_limit = 0.05
stages = ["plan"]

[[planners]]
name = "RRTConnect"
"""


class Cluster:
    """A Dask scheduler and one `dask worker` process with `workers` worker processes, on loopback."""

    def __init__(self, workers: int, d: Path):
        self.sched = subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0",
                                       "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                      text=True)
        self.address = None
        t0 = time.time()
        while self.address is None and time.time() - t0 < 60:
            line = self.sched.stderr.readline()
            m = re.search(r"Scheduler at:\s+(tcp://\S+)", line)
            if m:
                self.address = m.group(1)
        if self.address is None:
            raise RuntimeError("the Dask scheduler did not start")
        self.work = subprocess.Popen([str(BIN / "dask"), "worker", self.address, "--nworkers", str(workers),
                                      "--nthreads", "1", "--no-dashboard", "--local-directory", str(d)],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        from dask.distributed import Client

        with Client(self.address) as c:
            c.wait_for_workers(workers, timeout=120)

    def close(self):
        for p in (self.work, self.sched):
            p.terminate()
            try:
                p.wait(30)
            except subprocess.TimeoutExpired:
                p.kill()


def bench(cfg: Path, db: Path, address: str, resume: bool = False, interrupt: float | None = None):
    cmd = [str(BIN / "quadplan"), "bench", str(cfg), "--db", str(db), "--scheduler", address]
    if resume:
        cmd.append("--resume")
    t0 = time.perf_counter()
    # SIGINT back to its default in the sweep: a benchmark started in the background (`cmd &`, nohup) has it
    # ignored, the sweep would inherit that and never see the interrupt (it then ran to its end with exit 0)
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    if interrupt is not None:
        try:
            p.wait(interrupt)
        except subprocess.TimeoutExpired:
            p.send_signal(signal.SIGINT)
    out = p.communicate()[0]
    if interrupt is not None and p.returncode == 0:
        print(f"note: the sweep was not interrupted (it finished in {time.perf_counter() - t0:.1f} s, before or "
              "despite the SIGINT)", flush=True)
    return time.perf_counter() - t0, p.returncode, out.strip().splitlines()[-1:] or [""]


def rows(db: Path) -> tuple[int, int]:
    with sqlite3.connect(db) as c:
        n = c.execute("select count(*) from runs").fetchone()[0]
        distinct = c.execute("select count(distinct seed) from runs").fetchone()[0]
    return n, distinct


def grow(db: Path, target: int) -> int:
    """Copy the database's run rows (and their progress rows) with fresh ids until it has `target` runs."""
    with sqlite3.connect(db) as c:
        cols = [r[1] for r in c.execute("pragma table_info(runs)")]
        other = [x for x in cols if x != "id"]
        pcols = [r[1] for r in c.execute("pragma table_info(progress)")]
        n = base = c.execute("select count(*) from runs").fetchone()[0]
        base_max = c.execute("select max(id) from runs").fetchone()[0]
        k = 1
        while n < target:
            take = min(base, target - n)
            off = k * base_max
            c.execute(f"insert into runs (id, {', '.join(other)}) select id + {off}, {', '.join(other)} from runs "
                      f"where id <= {base_max} order by id limit {take}")
            if pcols:
                pother = [x for x in pcols if x != "runid"]
                c.execute(f"insert into progress (runid, {', '.join(pother)}) select runid + {off}, "
                          f"{', '.join(pother)} from progress where runid in "
                          f"(select id from runs where id <= {base_max} order by id limit {take})")
            n += take
            k += 1
        c.commit()
        return c.execute("select count(*) from runs").fetchone()[0]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=10_000)
    ap.add_argument("--subset", type=int, default=1_000, help="runs for the 1-worker throughput")
    ap.add_argument("--interrupt", type=float, default=60.0, help="SIGINT the 2-worker sweep after this many s")
    a = ap.parse_args()
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from sweeps import machine_scaling

    # the machine's own scaling, twice before, between and after the sweeps (a shared machine's neighbours come
    # and go: single readings here ranged 1.3-2.5 x within minutes); the median is the reference
    scalings = [machine_scaling(SPIN), machine_scaling(SPIN)]
    print(f"machine's own two-process scaling: {scalings[0]:.2f} / {scalings[1]:.2f} x (before the sweeps)",
          flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        one, full = d / "one.toml", d / "full.toml"
        one.write_text(config(a.subset, "dask-1"))
        full.write_text(config(a.runs, "dask-2"))
        c1 = Cluster(1, d)
        try:
            t1, rc1, last1 = bench(one, d / "one.db", c1.address)
        finally:
            c1.close()
        per1 = t1 / a.subset
        print(f"1 worker: {a.subset} runs in {t1:.1f} s ({1e3 * per1:.1f} ms per run), exit {rc1}: {last1[0]}",
              flush=True)
        scalings += [machine_scaling(SPIN), machine_scaling(SPIN)]
        print(f"machine's own two-process scaling: {scalings[-2]:.2f} / {scalings[-1]:.2f} x (between them)",
              flush=True)
        c2 = Cluster(2, d)
        try:
            ta, rca, lasta = bench(full, d / "full.db", c2.address, interrupt=a.interrupt)
            stored_a = rows(d / "full.db")[0]
            print(f"2 workers: interrupted after {ta:.1f} s (exit {rca}, {stored_a} runs stored): {lasta[0]}",
                  flush=True)
            tb, rcb, lastb = bench(full, d / "full.db", c2.address, resume=True)
        finally:
            c2.close()
        scalings += [machine_scaling(SPIN), machine_scaling(SPIN)]
        scaling = float(np.median(scalings))
        n, distinct = rows(d / "full.db")
        t2 = ta + tb
        per2 = t2 / a.runs
        speed = per1 / per2
        print(f"2 workers: resumed, {tb:.1f} s more (exit {rcb}): {lastb[0]}")
        print(f"stored: {n} runs, {distinct} distinct seeds (each run once: {n == distinct == a.runs})")
        print(f"throughput: 2 workers {1e3 * per2:.1f} ms per run vs 1 worker {1e3 * per1:.1f}: {speed:.2f} x; "
              f"the machine's own 2-process scaling {scaling:.2f} x (median of "
              f"{' / '.join(f'{x:.2f}' for x in scalings)}: 2 before, 2 between, 2 after): {speed / scaling:.2f} of it "
              "(target >= 0.9)")
        big = grow(d / "full.db", 100_000)
        t0 = time.perf_counter()
        r = subprocess.run([str(BIN / "quadplan"), "report", str(d / "full.db"), "--out", str(d / "report")],
                           capture_output=True, text=True)
        t_rep = time.perf_counter() - t0
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", f"import quadplan.results as r; x = r.load({str(d / 'full.db')!r}); "
                        "print(len(x.runs))"], check=True, capture_output=True)
        t_load = time.perf_counter() - t0
        print(f"{big} rows: quadplan report {t_rep:.2f} s (exit {r.returncode}), quadplan.results.load "
              f"{t_load:.2f} s as a new process (target: report <= 10 s)")
        if r.returncode:
            print(r.stderr.strip()[-500:])
        os.sync()


if __name__ == "__main__":
    main()
