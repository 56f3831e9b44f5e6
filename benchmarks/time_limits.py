"""Time limits held: the whole plan() call (what `quadplan plan` spends planning: the query check, the exact
infeasibility check, set-up, solve, simplification, shortcutting, the isolated fork) against the planner's time
limit, for every planner on every shipped map, warm (kernels and decomposition loaded once per map first).
Target: every ratio <= 1.05.

Run: .venv/bin/python benchmarks/time_limits.py [--limit 1] [--maps map1.txt,...] [--planners RRT,...]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from quadplan import Robot, load_world, plan
from quadplan.planning import planner_names

ROOT = Path(__file__).resolve().parent.parent
MAPS = ("map1.txt", "map2.txt", "map3.txt", "map4.txt", "forest.txt", "window.txt", "two-windows.txt", "city.json")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--limit", type=float, default=1.0)
    ap.add_argument("--maps", default=",".join(MAPS))
    ap.add_argument("--planners", default=",".join(n for n in planner_names() if n != "boxes"))
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    tl = a.limit
    print("| map | planner | limit (s) | whole call (s) | ratio | planner window (s) | solve (s) | status |")
    print("|---|---|---:|---:|---:|---:|---:|---|")
    worst = (0.0, "")
    for m in a.maps.split(","):
        w = load_world(ROOT / "maps" / m)
        plan(w, Robot(), planner="RRTConnect", time_limit=0.1, tree=False, isolate=True)  # warm
        for planner in a.planners.split(","):
            t0 = time.perf_counter()
            p = plan(w, Robot(), planner=planner, time_limit=tl, tree=False, seed=a.seed, isolate=True)
            whole = time.perf_counter() - t0
            ratio = whole / tl
            if ratio > worst[0]:
                worst = (ratio, f"{planner} on {m}")
            print(f"| {m} | {planner} | {tl:g} | {whole:.3f} | {ratio:.3f} | {p.wall_time:.3f} | {p.time:.3f} | "
                  f"{p.status} |", flush=True)
    print(f"\nworst: {worst[0]:.3f} x the limit ({worst[1]}); target <= 1.05")


if __name__ == "__main__":
    main()
