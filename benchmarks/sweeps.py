"""Harness throughput and start-up, measured side by side in one run.

1. Per-run overhead: the same plan-only RRTstar runs (0.2 s each on map1) called directly in this process (no
   isolation), forked from a warm zygote (today's isolation), and in a fresh interpreter each (the first
   build's isolation, the fallback without fork). Overhead per run = (wall - planning time) / runs.
2. A 100-run 0.2 s sweep through `bench` on 1 and 2 local workers and on Dask (LocalCluster, 2 workers),
   beside this machine's own two-process scaling (the same CPU-bound loop in 1 and in 2 processes), so a busy
   machine is not mistaken for a slow harness.
3. Start-up: `quadplan --help`, `quadplan planners`, `import quadplan`, and `quadplan run maps/map1.txt` (plan 1
   s, trajectory, flight, figures, no video) as subprocesses, warm caches.
Run: .venv/bin/python benchmarks/sweeps.py [--runs 100]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict
from pathlib import Path

from quadplan.bench import load_sweep
from quadplan.bench.child import run_spec
from quadplan.bench.sweep import bench
from quadplan.bench.worker import WorkerPool, execute_spawn

ROOT = Path(__file__).resolve().parent.parent
QUADPLAN = [sys.executable, "-m", "quadplan.cli"]


def grid(runs: int) -> str:
    return f"""
[sweep]
name = "throughput"
maps = ["{ROOT / 'maps/map1.txt'}"]
runs = {runs}
seed = 1
time_limit = 0.2
stages = ["plan"]
[[planners]]
name = "RRTstar"
"""


def _spin(n: int) -> float:
    t0 = time.perf_counter()
    x = 0
    for i in range(n):
        x += i * i % 7
    return time.perf_counter() - t0


def machine_scaling(n: int = 6_000_000) -> float:
    """Throughput of 2 processes over 1 on the same CPU-bound loop (2.0 on two idle cores): 1 process, then 2,
    then 1 again, the two 1-process times averaged (a neighbour's load that comes or goes between them would
    otherwise read as super-linear or as no scaling at all)."""
    ctx = mp.get_context("fork" if hasattr(mp, "get_context") else None)

    def timed(procs: int) -> float:
        with ctx.Pool(procs) as p:
            p.map(_spin, [1000] * procs)  # the pool's processes are up before the clock starts
            t0 = time.perf_counter()
            p.map(_spin, [n, n], chunksize=1)
            return time.perf_counter() - t0

    one_a = timed(1)
    two = timed(2)
    one_b = timed(1)
    return 0.5 * (one_a + one_b) / two


def overhead(specs, n: int) -> list[tuple[str, float, float, int]]:
    """(label, wall s, planning s, runs) for direct, zygote and spawn on the first n specs."""
    out = []
    sub = specs[:n]
    n = len(sub)
    run_spec(asdict(sub[0]))  # this process's one-off costs (kernel loads, imports) are not a run's
    t0 = time.perf_counter()
    plan = sum(run_spec(asdict(s))["plan"]["time"] for s in sub)
    out.append(("direct, in this process (no isolation)", time.perf_counter() - t0, plan, n))
    with WorkerPool(1, "zygote") as pool:
        t0 = time.perf_counter()
        plan = sum(pool.execute(s)["result"]["plan"]["time"] for s in sub)
        out.append(("forked from a warm zygote", time.perf_counter() - t0, plan, n))
    t0 = time.perf_counter()
    plan = sum(execute_spawn(s)["result"]["plan"]["time"] for s in sub)
    out.append(("fresh interpreter per run (spawn)", time.perf_counter() - t0, plan, n))
    return out


def startup() -> list[tuple[str, float]]:
    with tempfile.TemporaryDirectory() as d:
        cases = [("quadplan --help", QUADPLAN + ["--help"]), ("quadplan planners", QUADPLAN + ["planners"]),
                 ("python -c 'import quadplan'", [sys.executable, "-c", "import quadplan"]),
                 ("quadplan run maps/map1.txt (plan 1 s, no video)",
                  QUADPLAN + ["run", str(ROOT / "maps/map1.txt"), "--time", "1", "--out", d])]
        rows = []
        for label, cmd in cases:
            best = float("inf")
            for _ in range(3):
                t0 = time.perf_counter()
                subprocess.run(cmd, check=True, capture_output=True, cwd=ROOT)
                best = min(best, time.perf_counter() - t0)
            rows.append((label, best))
        return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--overhead-runs", type=int, default=10)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        cfg = Path(d) / "grid.toml"
        cfg.write_text(grid(args.runs))
        specs = load_sweep(cfg).runs
        rows = overhead(specs, args.overhead_runs)
        scaling = machine_scaling()
        sweeps = {}
        for label, kw in (("1 worker", {"workers": 1}), ("2 workers", {"workers": 2}),
                          ("Dask, 2 workers", {"workers": 2, "scheduler": "local"})):
            t0 = time.perf_counter()
            bench(cfg, Path(d) / f"{label}.db", quiet=True, **kw)
            sweeps[label] = time.perf_counter() - t0
    print(f"## Per-run overhead ({args.overhead_runs} plan-only RRTstar runs of 0.2 s on map1)\n")
    print("| isolation | wall (s) | solve time (s) | wall per run (ms) | harness overhead per run vs direct (ms) |")
    print("|---|---:|---:|---:|---:|")
    direct = rows[0][1] / rows[0][3]
    for label, wall, plan, n in rows:
        print(f"| {label} | {wall:.2f} | {plan:.2f} | {1000 * wall / n:.0f} | {1000 * (wall / n - direct):+.0f} |")
    work = args.runs * 0.2
    print(f"\n## A {args.runs}-run sweep of 0.2 s plans through `bench` (planning alone: {work:.0f} s)\n")
    print("| executor | wall (s) | wall / planning time | speed-up vs 1 worker |")
    print("|---|---:|---:|---:|")
    for label, t in sweeps.items():
        print(f"| {label} | {t:.1f} | {t / work:.2f} | {sweeps['1 worker'] / t:.2f} |")
    print(f"\nthis machine's own 2-process scaling (a CPU-bound loop, 2 processes vs 1): {scaling:.2f} x")
    print("\n## Start-up (best of 3, warm caches)\n")
    print("| command | wall (s) |")
    print("|---|---:|")
    for label, t in startup():
        print(f"| {label} | {t:.2f} |")


if __name__ == "__main__":
    main()
