"""The everyday loop (issue 38): CPU seconds of whole commands (children included), of each stage in process,
and each map's trajectory duration against its certified lower bound, beside the targets.

CPU, not wall: this machine is shared and often loaded. A command's CPU is its process and its children's
(resource.getrusage(RUSAGE_CHILDREN) around it), the median of --rounds runs; 'cold' runs with an empty kernel
cache (QUADPLAN_CACHE_DIR in a fresh directory: numba compiles), 'warm' with the user's cache. Beside the targets:
the run without its files and figures (the difference is what the figures, drawn in a background process, and
the files cost) and the floor (python importing numpy, scipy and numba and loading the collision kernels: what a
plan pays before any of quadplan's own work).

Run: .venv/bin/python benchmarks/loop.py [--rounds 3] [--maps map1,map2,map3,map4] [--cold] [--baseline REV]
     [--no-commands]
"""

from __future__ import annotations

import argparse
import importlib
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
QUADPLAN = [sys.executable, "-m", "quadplan.cli"]


# what any command that loads a kernel pays before quadplan's own work: the interpreter, numpy, scipy (the graph
# search; numba's first kernel load imports scipy.linalg too), numba and its target context (the first kernel)
FLOOR = ("import numpy, scipy.sparse.csgraph, numba\nfrom quadplan.world.geometry import load_kernels\n"
         "load_kernels()")


def command_cpu(args: list[str], env: dict | None = None) -> float:
    """CPU seconds (user + system) of one command and its children (args: the quadplan command's arguments, or
    ['-c', code]: python running code)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    cmd = [sys.executable, *args] if args[:1] == ["-c"] else [*QUADPLAN, *args]
    subprocess.run(cmd, check=False, capture_output=True, env=env, cwd=ROOT)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def commands(rounds: int, cold: bool) -> list[tuple[str, float, str]]:
    out = tempfile.mkdtemp(prefix="loop-")
    rows = [("--help", ["--help"], "<= 0.15"), ("--version", ["--version"], "<= 0.15"),
            ("planners", ["planners"], "<= 0.15"),
            ("plan map1 --planner boxes", ["plan", "maps/map1.txt", "--planner", "boxes", "--out", f"{out}/p",
                                           "--quiet"], "<= 0.5"),
            ("traj map1 --planner boxes", ["traj", "maps/map1.txt", "--planner", "boxes", "--out", f"{out}/t",
                                           "--quiet"], "<= 1.2"),
            ("run map1 --seed 1 --iterations 3000", ["run", "maps/map1.txt", "--seed", "1", "--iterations", "3000",
                                                     "--out", f"{out}/r", "--quiet"], "<= 2.0"),
            ("  run map1 ... --no-files (no figures)", ["run", "maps/map1.txt", "--seed", "1",
                                                                  "--iterations", "3000", "--no-files", "--quiet"],
             "-"),
            ("floor: numpy+scipy+numba+kernel load", ["-c", FLOOR], "-")]
    table = []
    for name, args, target in rows:
        cpu = statistics.median(command_cpu(args) for _ in range(rounds))
        table.append((f"{name} (warm)", cpu, target))
    if cold:
        with tempfile.TemporaryDirectory() as cache:
            env = {**os.environ, "QUADPLAN_CACHE_DIR": cache}
            env.pop("NUMBA_CACHE_DIR", None)
            table.append(("plan map1 --planner boxes (cold cache)", command_cpu(rows[3][1], env), "-"))
    return table


ALLOCATIONS = (("default", {}), ("min-time", {"time_allocation": "min-time"}),
               ("scaled", {"time_allocation": "scaled"}),
               ("refine-times", {"time_allocation": "scaled", "refine_times": True}),
               ("fast", {"qp": {"preset": "fast"}}))


def stages(maps: list[str], pkg=None, skip: tuple[str, ...] = ()) -> list[tuple]:
    """Per map, in this process (warm), with package pkg (quadplan, or a baseline's: baseline.py): boxes plan CPU,
    then per allocation (ALLOCATIONS but `skip`) the trajectory stage's CPU without the bound, the bound's own
    CPU, the duration, T_lb and duration / T_lb."""
    from dataclasses import replace

    pkg = pkg or importlib.import_module("quadplan")
    shipped_or_path = importlib.import_module(f"{pkg.__name__}.world.shipped").shipped_or_path
    rows = []
    for m in maps:
        w = pkg.load_world(shipped_or_path(m))
        t0 = time.process_time()
        p = pkg.plan(w, pkg.Robot(), planner="boxes", time_limit=60.0)
        t_plan = time.process_time() - t0
        bound = None
        for label, fields in ALLOCATIONS:
            if label in skip:
                continue
            s = importlib.import_module(f"{pkg.__name__}.schema").load(pkg.TrajectorySettings, fields, label)
            t0 = time.process_time()
            r = pkg.optimise(p.path, w, pkg.Robot(), replace(s, bound_nodes=0), head=p.head, tail=p.tail)
            cpu = time.process_time() - t0
            if bound is None:
                t0 = time.process_time()
                bound = importlib.import_module(f"{pkg.__name__}.trajectory.optimise").trajectory_bound(
                    w, pkg.Robot(), s, p.path, p.head, p.tail)
                t_bound = time.process_time() - t0
            T = r.trajectory.duration if r.ok else float("nan")
            rows.append((m, label, t_plan, cpu, t_bound, T, bound.duration, T / bound.duration,
                         bound.length.status, r.status))
    return rows


def print_stages(title: str, rows: list[tuple], before: list[tuple] | None = None) -> None:
    """The stage table; with `before` (the same rows from a baseline), its CPU and T / T_lb beside."""
    print(f"\n## {title}")
    print(f"{'map':6s} {'allocation':12s} {'plan s':>7s} {'traj s':>7s} {'bound s':>8s} {'T s':>8s} {'T_lb s':>8s} "
          f"{'T/T_lb':>7s}" + (f" {'was s':>7s} {'was T/T_lb':>10s}" if before is not None else "")
          + "  bound   status   (targets: T/T_lb <= 1.15, map3 <= 1.25; traj <= 0.5 s)")
    old = {(r[0], r[1]): r for r in before or ()}
    for m, label, tp, tc, tb, T, lb, gap, bs, st in rows:
        was = old.get((m, label))
        extra = "" if before is None else (f" {was[3]:7.3f} {was[7]:10.3f}" if was else f" {'-':>7s} {'-':>10s}")
        print(f"{m:6s} {label:12s} {tp:7.3f} {tc:7.3f} {tb:8.3f} {T:8.3f} {lb:8.3f} {gap:7.3f}{extra}  {bs:7s} {st}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--maps", default="map1,map2,map3,map4")
    ap.add_argument("--cold", action="store_true", help="also one command with an empty kernel cache")
    ap.add_argument("--baseline", help="a git revision whose stages are measured beside (e.g. 3a880aa)")
    ap.add_argument("--no-commands", action="store_true", help="only the stages")
    a = ap.parse_args()
    if not a.no_commands:
        print("## Commands: CPU s (process and children), median of", a.rounds)
        print(f"{'command':48s} {'CPU s':>8s}  target")
        for name, cpu, target in commands(a.rounds, a.cold):
            print(f"{name:48s} {cpu:8.3f}  {target}")
    before = None
    maps = [x.strip() for x in a.maps.split(",") if x.strip()]
    if a.baseline:
        from baseline import load_baseline

        # the baseline's refine-times took 36-108 CPU s on maps 1-3 and over 300 s on map4: not re-run
        # (and 'fast', a preset it may not have)
        before = stages(maps, load_baseline(a.baseline), skip=("refine-times", "fast"))
    print_stages("Stages in process (warm): boxes path, trajectory stage (allocation + QP, no bound), the bound "
                 "alone" + (f"; 'was': revision {a.baseline} in this process" if a.baseline else ""),
                 stages(maps), before)


if __name__ == "__main__":
    main()
