"""The everyday loop (issue 38): CPU seconds of whole commands (children included), of each stage in process,
and each map's trajectory duration against its certified lower bound, beside the targets.

CPU, not wall: this machine is shared and often loaded. A command's CPU is its process and its children's
(resource.getrusage(RUSAGE_CHILDREN) around it), the median of --rounds runs; 'cold' runs with an empty kernel
cache (QUADPLAN_CACHE_DIR in a fresh directory: the kernels' extension is built, or numba compiles them),
'warm' with the user's cache. Beside the targets: the run without its files and figures (the difference is what
the figures, drawn in a background process, and the files cost), the floor (python importing numpy and loading
the collision kernels: what a plan pays before any of quadplan's own work), and the plan and the floor through
numba's JIT instead of the ahead-of-time extension (QUADPLAN_KERNELS=jit).

Run: .venv/bin/python benchmarks/loop.py [--rounds 3] [--maps map1,map2,map3,map4] [--cold] [--baseline REV]
     [--no-commands] [--no-stages]
"""

from __future__ import annotations

import argparse
import importlib
import io
import os
import resource
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
QUADPLAN = [sys.executable, "-m", "quadplan.cli"]


# what any command that loads a kernel pays before quadplan's own work: the interpreter, numpy and the kernels
# (the extension compiled ahead of time, quadplan._aot); and what it paid through numba's JIT (numba and its
# target context, scipy: the graph search then, and numba's first kernel load imports scipy.linalg)
FLOOR = "import numpy\nfrom quadplan.world.geometry import load_kernels\nload_kernels()"
FLOOR_JIT = ("import numpy, scipy.sparse.csgraph, numba\nfrom quadplan.world.geometry import load_kernels\n"
             "load_kernels()")


def command_cpu(args: list[str], env: dict | None = None, cwd: Path = ROOT) -> float:
    """CPU seconds (user + system) of one command and its children (args: the quadplan command's arguments, or
    ['-c', code]: python running code), run in cwd (whose quadplan package it imports: `python -m` and `-c`
    put the working directory first on sys.path)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    cmd = [sys.executable, *args] if args[:1] == ["-c"] else [*QUADPLAN, *args]
    subprocess.run(cmd, check=False, capture_output=True, env=env, cwd=cwd)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def baseline_tree(rev: str) -> Path:
    """Revision rev's quadplan package and maps in a temporary directory (a command run there uses them)."""
    tmp = Path(tempfile.mkdtemp(prefix="loop-base-"))
    got = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "quadplan", "maps"], capture_output=True)
    if got.returncode:
        sys.exit(f"baseline {rev!r}: {got.stderr.decode().strip()}")
    with tarfile.open(fileobj=io.BytesIO(got.stdout)) as tar:
        tar.extractall(tmp, filter="data")
    return tmp


def commands(rounds: int, cold: bool, base: Path | None = None) -> list[tuple]:
    """(name, CPU s, target, baseline CPU s or None) per command: medians of `rounds`, this tree's and (base) the
    baseline tree's runs interleaved, after one untimed run of each tree's `run` (its kernels cached)."""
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
            ("floor: numpy + kernel load", ["-c", FLOOR], "-")]
    jit = {**os.environ, "QUADPLAN_KERNELS": "jit"}  # numba's JIT (its cache) instead of the extension
    rows_env = [(r, None) for r in rows] + [
        (("  plan map1 --planner boxes, numba's JIT", rows[3][1], "-"), jit),
        (("  floor, numba's JIT: numpy+scipy+numba+kernels", ["-c", FLOOR_JIT], "-"), jit)]
    trees = [ROOT] + ([base] if base is not None else [])
    if base is not None:
        for tree in trees:
            command_cpu(rows[5][1], cwd=tree)
    table = []
    for (name, args, target), env in rows_env:
        cpu = {tree: [] for tree in trees}
        for _ in range(rounds):
            for tree in trees:
                cpu[tree].append(command_cpu(args, env, cwd=tree))
        was = statistics.median(cpu[base]) if base is not None else None
        table.append((f"{name} (warm)", statistics.median(cpu[ROOT]), target, was))
    if cold:
        for name, extra in (("builds the extension", {}), ("numba's JIT compiles", {"QUADPLAN_KERNELS": "jit"})):
            with tempfile.TemporaryDirectory() as cache:
                env = {**os.environ, "QUADPLAN_CACHE_DIR": cache, **extra}
                env.pop("NUMBA_CACHE_DIR", None)
                table.append((f"plan map1 --planner boxes (cold cache: {name})", command_cpu(rows[3][1], env), "-",
                              None))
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
    for name in ("scipy.sparse.linalg", "scipy.linalg", "clarabel"):  # what the stage imports on first use (the
        importlib.import_module(name)  # lazy aliases): not in the first map's first row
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
    ap.add_argument("--baseline", help="a git revision whose commands and stages are measured beside (e.g. 3a880aa)")
    ap.add_argument("--no-commands", action="store_true", help="only the stages")
    ap.add_argument("--no-stages", action="store_true", help="only the commands")
    a = ap.parse_args()
    if not a.no_commands:
        base = baseline_tree(a.baseline) if a.baseline else None
        print("## Commands: CPU s (process and children), median of", a.rounds,
              f"(was: revision {a.baseline}, interleaved)" if base else "")
        print(f"{'command':48s} {'CPU s':>8s}" + (f" {'was s':>8s}" if base else "") + "  target")
        for name, cpu, target, was in commands(a.rounds, a.cold, base):
            print(f"{name:48s} {cpu:8.3f}" + (f" {was:8.3f}" if base else "") + f"  {target}")
    if a.no_stages:
        return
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
