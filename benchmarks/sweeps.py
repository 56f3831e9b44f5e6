"""Sweep throughput: the same grid with 1 and 2 local workers and with Dask (LocalCluster, 2 workers), and the
per-run overhead of the harness (child interpreter, database) and of Dask against calling the pipeline
stages directly in this process.
Run: .venv/bin/python benchmarks/sweeps.py
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from quadplan.bench import load_sweep
from quadplan.bench.child import run_spec
from quadplan.bench.sweep import bench

ROOT = Path(__file__).resolve().parent.parent
GRID = f"""
[sweep]
name = "throughput"
maps = ["{ROOT / 'maps/map1.txt'}", "{ROOT / 'maps/map4.txt'}"]
runs = 6
seed = 1
time_limit = 0.5
stages = ["plan", "trajectory"]
planners = ["RRTstar"]
"""


def main() -> None:
    with tempfile.TemporaryDirectory() as d:
        cfg = Path(d) / "grid.toml"
        cfg.write_text(GRID.replace('planners = ["RRTstar"]\n', "").replace("[sweep]", 'planners = ["RRTstar"]\n'
                                                                                        "[sweep]"))
        specs = load_sweep(cfg).runs
        from dataclasses import asdict

        t0 = time.perf_counter()
        for s in specs:
            run_spec(asdict(s))
        direct = time.perf_counter() - t0
        times = {}
        for label, kw in (("1 worker", {"workers": 1}), ("2 workers", {"workers": 2}),
                          ("dask 2 workers", {"workers": 2, "scheduler": "local"})):
            t0 = time.perf_counter()
            bench(cfg, Path(d) / f"{label}.db", quiet=True, **kw)
            times[label] = time.perf_counter() - t0
    n = len(specs)
    print(f"{n} runs (RRT* 0.5 s + min-snap trajectory each, maps 1 and 4)\n")
    print("| executor | wall (s) | runs/s | speed-up vs 1 worker | overhead per run vs direct (s) |")
    print("|---|---:|---:|---:|---:|")
    print(f"| direct, in process (no isolation) | {direct:.1f} | {n / direct:.2f} | - | 0 |")
    for label, t in times.items():
        workers = 1 if label == "1 worker" else 2
        print(f"| {label} | {t:.1f} | {n / t:.2f} | {times['1 worker'] / t:.2f} | "
              f"{(t * workers - direct) / n:.2f} |")


if __name__ == "__main__":
    main()
