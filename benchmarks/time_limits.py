"""Time limits held: the planner's whole window (set-up, solve, simplification, shortcutting) against its time
limit, per planner and map, in one process (the exact infeasibility check before it is reported apart).
Run: .venv/bin/python benchmarks/time_limits.py
"""

from __future__ import annotations

from pathlib import Path

from quadplan import Robot, load_world, plan

ROOT = Path(__file__).resolve().parent.parent
PLANNERS = ("RRTstar", "RRTConnect", "BITstar", "PRMstar", "KPIECE1", "report-rrtstar")


def main() -> None:
    print("| map | planner | limit (s) | wall (s) | over the limit (ms) | solve (s) | simplify (s) | status |")
    print("|---|---|---:|---:|---:|---:|---:|---|")
    worst = 0.0
    for m in ("map1.txt", "map3.txt", "city.json"):
        w = load_world(ROOT / "maps" / m)
        plan(w, Robot(), planner="RRTConnect", time_limit=0.1, tree=False)  # kernels and decomposition loaded
        for planner in PLANNERS:
            for tl in (0.2, 1.0):
                p = plan(w, Robot(), planner=planner, time_limit=tl, tree=False)
                over = 1000 * (p.wall_time - tl)
                worst = max(worst, over)
                print(f"| {m} | {planner} | {tl:.1f} | {p.wall_time:.3f} | {over:+.0f} | {p.time:.3f} | "
                      f"{p.simplify_time:.3f} | {p.status} |")
    print(f"\nlargest overrun: {worst:+.0f} ms (target: within 50 ms)")


if __name__ == "__main__":
    main()
