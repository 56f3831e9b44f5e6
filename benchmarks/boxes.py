"""Narrow passages and infeasibility: the exact free-space decomposition and the `boxes` planner against
RRT* (OMPL) on maps/window.txt (10 cm of slack), maps/two-windows.txt (two windows with 5 cm of slack), the
same wall with a margin too large for it, and maps/city.json.

Per world: decomposition time and box count; `boxes` success, wall time per run (warm, in this process) and
path length; RRT* and RRTConnect success over seeds at 1 s, each run in its own process (as the harness runs
them), and their best length; the time `maps check` / `plan` take to say infeasible. On the city, the
boxes path against the best RRT* path of --city-time seconds (default 10) over 3 seeds.

Then `sampler=boxes` (samples drawn from the decomposition, planning/samplers.py) against each planner's own
uniform sampling, for the planners that can take it (PRM, PRM*, the report's RRT*; OMPL 2.0.1's Python
bindings offer no hook for the others): success over seeds at 1 s and the median length, two runs at a time.
Run: .venv/bin/python benchmarks/boxes.py [--seeds 10] [--city-time 10] [--sampler-only]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from quadplan.status import PlanStatus

MAPS = Path(__file__).resolve().parent.parent / "maps"
CHILD = """
import json, sys
from quadplan import load_world, Robot, plan
w = load_world(sys.argv[1])
p = plan(w, Robot(margin=float(sys.argv[4])), planner=sys.argv[2], time_limit=float(sys.argv[3]), seed=int(sys.argv[5]))
print(json.dumps({"status": p.status, "length": p.length if p.solved else None, "time": p.time}))
"""


def ompl_run(world: Path, planner: str, time_limit: float, margin: float, seed: int) -> dict:
    out = subprocess.run([sys.executable, "-c", CHILD, str(world), planner, str(time_limit), str(margin), str(seed)],
                         capture_output=True, text=True)
    if out.returncode != 0:
        return {"status": f"exit {out.returncode}", "length": None, "time": None}
    return json.loads(out.stdout.strip().splitlines()[-1])


SAMPLER_PLANNERS = ("PRMstar", "PRM", "report-rrtstar")


def sampler_table(seeds: int) -> None:
    """sampler=boxes beside uniform sampling on the narrow-passage maps, every run its own process."""
    cases = [(name, f"{p}:sampler={smp}", seed) for name in ("window.txt", "two-windows.txt")
             for p in SAMPLER_PLANNERS for smp in ("uniform", "boxes") for seed in range(1, seeds + 1)]
    with ThreadPoolExecutor(2) as ex:  # two child processes at a time (the machine has 2 cores)
        res = list(ex.map(lambda c: ompl_run(MAPS / c[0], c[1], 1.0, 0.25, c[2]), cases))
    print(f"\nsampler=boxes against uniform sampling, 1 s, {seeds} seeds, margin 0.25 m\n")
    print("| world | planner | sampler | solved | median length (m) |")
    print("|---|---|---|---:|---:|")
    for name in ("window.txt", "two-windows.txt"):
        for p in SAMPLER_PLANNERS:
            for smp in ("uniform", "boxes"):
                rs = [r for c, r in zip(cases, res, strict=True) if c[0] == name and c[1] == f"{p}:sampler={smp}"]
                ok = [r["length"] for r in rs if r["status"] == PlanStatus.EXACT]
                print(f"| {name} | {p} | {smp} | {len(ok)}/{len(rs)} | "
                      f"{np.median(ok) if ok else float('nan'):.3f} |")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--city-time", type=float, default=10.0)
    ap.add_argument("--sampler-only", action="store_true", help="only the sampler=boxes table")
    args = ap.parse_args()
    if args.sampler_only:
        sampler_table(args.seeds)
        return
    from quadplan import Robot, load_world, plan
    from quadplan.world.freespace import clear_cache, free_space

    plan(load_world(MAPS / "window.txt"), Robot(), planner="boxes")  # warm: imports (cvxpy), kernels
    print("| world | margin (m) | free boxes | decomposition (ms) | boxes solved | boxes ms / run (warm) |"
          " boxes length (m) | RRTstar 1 s | RRTConnect 1 s | best OMPL length (m) | infeasible said in (ms) |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for name, margin in (("window.txt", 0.25), ("two-windows.txt", 0.25), ("two-windows.txt", 0.30)):
        path = MAPS / name
        w = load_world(path)
        r = Robot(margin=margin)
        clear_cache()
        t0 = time.perf_counter()
        fs = free_space(w, r)
        dec = time.perf_counter() - t0
        runs = []
        for _ in range(args.seeds):
            t0 = time.perf_counter()
            p = plan(w, r, planner="boxes")
            runs.append((p.status, time.perf_counter() - t0, p.length))
        solved = sum(s == "exact solution" for s, _, _ in runs)
        infeasible = [t for s, t, _ in runs if s == "infeasible"]
        ompl = {}
        for planner in ("RRTstar", "RRTConnect"):
            res = [ompl_run(path, planner, 1.0, margin, seed) for seed in range(1, args.seeds + 1)]
            ompl[planner] = res
        lengths = [x["length"] for v in ompl.values() for x in v if x["length"] is not None]
        succ = {k: sum(x["status"] == PlanStatus.EXACT for x in v) for k, v in ompl.items()}
        length = np.median([L for s, _, L in runs if s == "exact solution"]) if solved else float("nan")
        print(f"| {name} | {margin:.2f} | {fs.n_boxes} | {1e3 * dec:.2f} | {solved}/{args.seeds} |"
              f" {1e3 * np.median([t for _, t, _ in runs]):.1f} | {length:.3f} |"
              f" {succ['RRTstar']}/{args.seeds} | {succ['RRTConnect']}/{args.seeds} |"
              f" {min(lengths) if lengths else float('nan'):.3f} |"
              f" {1e3 * np.median(infeasible) if infeasible else float('nan'):.1f} |")
    # the city: decomposition, boxes, and RRT* with a long budget
    w = load_world(MAPS / "city.json")
    clear_cache()
    t0 = time.perf_counter()
    fs = free_space(w, Robot())
    dec = time.perf_counter() - t0
    t0 = time.perf_counter()
    p = plan(w, Robot(), planner="boxes")
    tb = time.perf_counter() - t0
    rrt = [ompl_run(MAPS / "city.json", "RRTstar", args.city_time, 0.25, s) for s in (1, 2, 3)]
    best = min((x["length"] for x in rrt if x["length"] is not None), default=float("nan"))
    print()
    print("| city | free boxes | decomposition (s) | boxes (s, decomposition cached) | boxes length (m) |"
          f" best RRTstar {args.city_time:g} s of 3 seeds (m) | boxes / RRTstar |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    print(f"| city.json | {fs.n_boxes} | {dec:.3f} | {tb:.3f} | {p.length:.2f} | {best:.2f} | {p.length / best:.4f} |")
    sampler_table(args.seeds)


if __name__ == "__main__":
    main()
