"""Planner benchmark: success over seeds, time to first solution, cost after the time limit relative to the
best cost seen, and iterations/s with the real exact checker vs an always-valid checker (same planner, same
Python call overhead) -- per map and planner, report-rrtstar alongside.

Every run is its own process (OMPL seeds once per process). Usage:
    .venv/bin/python benchmarks/planning.py [--seeds 20] [--time 1] [--planners RRTstar,report-rrtstar]
        [--maps map1,map2,map3,map4] [--workers 2]
"""

from __future__ import annotations

import argparse
import math
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def one_run(map_name: str, planner: str, seed: int, time_limit: float, always_valid: bool) -> dict:
    """One planning run in this (fresh) process; returns its metrics."""
    from quadplan.planning import ompl_plan, plan
    from quadplan.world import Robot, load_world

    world = load_world(ROOT / "maps" / f"{map_name}.txt")
    if always_valid:  # the same kernels on an empty world with unbounded free space: everything is valid
        import numpy as np

        from quadplan.world import World, make_checker

        empty = World(world.bounds_lo, world.bounds_hi, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)))
        free = make_checker(empty, Robot(), bounds_shrink=-1e9)
        original = ompl_plan._solve_ompl

        def with_free_space(*a, **k):
            return original(*a, **{**k, "validity": free})

        ompl_plan._solve_ompl = with_free_space
    r = plan(world, Robot(), planner=planner, time_limit=time_limit, seed=seed)
    from quadplan.world.verify import sampled_path_free

    verified = sampled_path_free(r.margin_part(), world, Robot())[0] if r.solved else False
    first = float(r.cost_history[0, 0]) if len(r.cost_history) else (r.time if r.solved else math.nan)
    return {"map": map_name, "planner": planner, "seed": seed, "solved": r.solved, "first": first,
            "cost": r.cost if r.solved else math.nan, "iters_per_s": r.iterations / max(r.time, 1e-9),
            "always_valid": always_valid, "seeded": r.seeded, "verified": verified}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--time", type=float, default=1.0)
    ap.add_argument("--planners", default="RRTstar,InformedRRTstar,BITstar,AORRTC,RRTConnect,report-rrtstar")
    ap.add_argument("--maps", default="map1,map2,map3,map4")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    maps = args.maps.split(",")
    planners = args.planners.split(",")
    jobs = [(m, p, s, args.time, False) for m in maps for p in planners for s in range(1, args.seeds + 1)]
    jobs += [(m, p, 1, args.time, True) for m in maps for p in planners if p != "report-rrtstar"]
    with ProcessPoolExecutor(args.workers, max_tasks_per_child=1) as ex:
        futures = [ex.submit(one_run, *j) for j in jobs]
        rows = []
        for i, f in enumerate(futures):
            try:
                rows.append(f.result())
            except Exception as e:  # a planner that kills its process counts as a failure
                m, p, s, _, av = jobs[i]
                rows.append({"map": m, "planner": p, "seed": s, "solved": False, "first": math.nan, "verified": False,
                             "cost": math.nan, "iters_per_s": math.nan, "always_valid": av, "crash": str(e)})
    print(f"{args.seeds} seeds per cell, {args.time:g} s per run, each run in a fresh process\n")
    print("| map | planner | success | verified free | first solution median (s) | cost median / best seen |"
          " iter/s real | iter/s always-valid | ratio |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for m in maps:
        real = [r for r in rows if r["map"] == m and not r["always_valid"]]
        best = np.nanmin([r["cost"] for r in real]) if any(r["solved"] for r in real) else math.nan
        for p in planners:
            rs = [r for r in real if r["planner"] == p]
            ok = [r for r in rs if r["solved"]]
            av = [r for r in rows if r["map"] == m and r["planner"] == p and r["always_valid"]]
            ips = np.nanmedian([r["iters_per_s"] for r in rs])
            ips_av = av[0]["iters_per_s"] if av else math.nan
            first = np.nanmedian([r["first"] for r in ok]) if ok else math.nan
            cost = np.nanmedian([r["cost"] for r in ok]) / best if ok else math.nan
            ver = sum(1 for r in ok if r.get("verified"))
            print(f"| {m} | {p} | {len(ok)}/{len(rs)} | {ver}/{len(ok)} | {first:.3f} | {cost:.3f} | {ips:,.0f} | "
                  f"{ips_av:,.0f} | {ips / ips_av if ips_av == ips_av else math.nan:.2f} |")


if __name__ == "__main__":
    main()
