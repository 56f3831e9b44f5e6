"""Planner benchmark: success over seeds, time to first solution, cost after the time limit relative to the
best cost seen, and iterations/s with the real exact checker vs an always-valid checker (same planner, same
Python call overhead) -- per map and planner, report-rrtstar alongside.

Every run is its own process (the always-valid checker is patched in per process). Usage:
    .venv/bin/python benchmarks/planning.py [--seeds 20] [--time 1] [--planners RRTstar,report-rrtstar]
        [--maps map1,map2,map3,map4] [--workers 2]
"""

from __future__ import annotations

import argparse
import math
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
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

        def with_free_space(request):
            return original(replace(request, validity=free))

        ompl_plan._solve_ompl = with_free_space
    r = plan(world, Robot(), planner=planner, time_limit=time_limit, seed=seed)
    from quadplan.world.verify import sampled_path_free

    verified = sampled_path_free(r.margin_part(), world, Robot())[0] if r.solved else False
    first = float(r.cost_history[0, 0]) if len(r.cost_history) else (r.time if r.solved else math.nan)
    return {"map": map_name, "planner": planner, "seed": seed, "solved": r.solved, "first": first,
            "cost": r.cost if r.solved else math.nan, "iters_per_s": r.iterations / max(r.time, 1e-9),
            "always_valid": always_valid, "seeded": r.seeded, "verified": verified}


def se3_run(map_file: str, space: str, checker: str, time_limit: float) -> dict:
    """RRTstar iterations per second over r3 or se3 in this (fresh) process; checker 'compiled' (world/obb.py)
    or 'python-fcl' (the FclScene reference through Python, the first build's SE3 checker)."""
    from quadplan.planning import ompl_plan, plan
    from quadplan.world import Robot, load_world

    if checker == "python-fcl":
        from quadplan.world.fcl_scene import FclScene

        ompl_plan.ObbChecker = FclScene  # the same pose_valid / motion_valid interface
    w = load_world(ROOT / "maps" / map_file)
    plan(w, Robot(), planner="RRTConnect", space=space, time_limit=0.2, tree=False)  # kernels loaded
    r = plan(w, Robot(), planner="RRTstar", space=space, time_limit=time_limit, tree=False)
    return {"map": map_file, "space": space, "checker": checker, "solved": r.solved,
            "iters_per_s": r.iterations / max(r.time, 1e-9), "edges_per_s": r.edge_checks / max(r.time, 1e-9)}


def se3_table(time_limit: float = 1.0) -> None:
    """SE3 beside R3: RRTstar iterations per second, the compiled oriented-box checker against python-fcl."""
    cases = [(m, sp, ck) for m in ("map1.txt", "city.json") for sp, ck in
             (("r3", "compiled"), ("se3", "compiled"), ("se3", "python-fcl"))]
    with ProcessPoolExecutor(1, max_tasks_per_child=1) as ex:
        rows = [ex.submit(se3_run, m, sp, ck, time_limit).result() for m, sp, ck in cases]
    print(f"\nRRTstar, {time_limit:g} s, one fresh process each\n")
    print("| map | space | checker | solved | iterations/s | edge checks/s | SE3 compiled vs python-fcl |")
    print("|---|---|---|---|---:|---:|---:|")
    for r in rows:
        ref = [x for x in rows if x["map"] == r["map"] and x["space"] == "se3" and x["checker"] == "python-fcl"]
        ratio = r["iters_per_s"] / ref[0]["iters_per_s"] if r["space"] == "se3" and r["checker"] == "compiled" \
            else float("nan")
        print(f"| {r['map']} | {r['space']} | {r['checker']} | {r['solved']} | {r['iters_per_s']:,.0f} | "
              f"{r['edges_per_s']:,.0f} | {'-' if ratio != ratio else f'{ratio:.0f} x'} |")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--time", type=float, default=1.0)
    ap.add_argument("--planners", default="RRTstar,InformedRRTstar,BITstar,AORRTC,RRTConnect,report-rrtstar")
    ap.add_argument("--maps", default="map1,map2,map3,map4")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--se3-only", action="store_true", help="only the SE3-beside-R3 table")
    args = ap.parse_args()
    if args.se3_only:
        se3_table(args.time)
        return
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
    se3_table(args.time)


if __name__ == "__main__":
    main()
