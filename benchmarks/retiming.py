"""How close the allocation is to time-optimal: each trajectory's own geometric curve re-timed time-optimally
with the Euclidean limits ||v|| <= v_max and ||a|| <= a_max (the same limits quadplan enforces), rest to rest.

The re-timing is the convex formulation of Verscheure et al. (2009, "Time-optimal path tracking for robots: a
convex optimization approach"): along the curve q(s) (s: the trajectory's own time), b(s) = sdot^2 and
a(s) = sddot on a grid, b' = 2a, ||q'(s)||^2 b <= v_max^2, ||q'(s) a + q''(s) b|| <= a_max, minimise
sum 2 ds / (sqrt(b_k) + sqrt(b_k+1)); posed in cvxpy and solved with Clarabel. The grid has `--grid` points per
second of the curve (the limits hold at the grid points; the ratio converges as the grid is refined, reported
at two densities). Paths: RRT* seed 1, 3,000 iterations (iteration-bounded, so every run optimises the same).

Prints per map, allocation and limit_refine (the binding pieces' limits on that many sub-intervals once the
allocation has converged; 1: off): the duration, the re-timing's duration, their ratio (target <= 1.03, issue
25), the allocation's status and re-solves and its CPU time. The forest's RRT* path (seed 1) is approximate:
its row uses the boxes planner's path.

Run: .venv/bin/python benchmarks/retiming.py [--maps map1.txt,...] [--allocations optimised,min-time]
     [--limit-refine 1,4] [--grid 40]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from quadplan import Robot, load_world, plan
from quadplan.status import PlanStatus, SolverStatus
from quadplan.trajectory import TrajectorySettings, optimise

ROOT = Path(__file__).resolve().parent.parent


def retime(traj, vmax: float, amax: float, per_second: float) -> float:
    """The time-optimal rest-to-rest duration (s) of traj's curve under Euclidean limits (module docstring)."""
    import cvxpy as cp

    K = max(50, int(np.ceil(traj.duration * per_second)))
    s = np.linspace(0.0, traj.duration, K + 1)
    d1 = traj.evaluate(s, 1)  # q'(s): the curve's velocity in its own time
    d2 = traj.evaluate(s, 2)
    ds = float(s[1] - s[0])
    b = cp.Variable(K + 1, nonneg=True)
    a = cp.Variable(K + 1)
    c = cp.Variable(K + 1, nonneg=True)
    cons = [b[1:] - b[:-1] == 2 * ds * a[:-1], b[0] == 0, b[K] == 0, c <= cp.sqrt(b),
            cp.multiply(np.sum(d1 ** 2, axis=1), b) <= vmax ** 2]
    acc = cp.multiply(d1, cp.reshape(a, (K + 1, 1), order="C")) + cp.multiply(d2, cp.reshape(b, (K + 1, 1),
                                                                                          order="C"))
    cons.append(cp.norm(acc, 2, axis=1) <= amax)
    prob = cp.Problem(cp.Minimize(2 * ds * cp.sum(cp.inv_pos(c[:-1] + c[1:]))), cons)
    prob.solve(solver="CLARABEL")
    if prob.status not in SolverStatus.SOLUTION_PRESENT:
        return float("nan")
    return float(prob.value)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--maps", default="map1.txt,map2.txt,map3.txt,map4.txt,forest.txt")
    ap.add_argument("--allocations", default="optimised,min-time")
    ap.add_argument("--grid", type=float, default=40.0, help="re-timing grid points per second of the curve")
    ap.add_argument("--limit-refine", default="1,4",
                    help="comma-separated limit_refine values, each run with every allocation (1: off)")
    a = ap.parse_args()
    print("| map | allocation | limit_refine | duration (s) | re-timed (s), grid g | re-timed, grid 2g | ratio (2g) |"
          " status | re-solves | CPU (s) |")
    print("|---|---|---:|---:|---:|---:|---:|---|---:|---:|")
    worst: dict[str, float] = {}
    for m in a.maps.split(","):
        w = load_world(ROOT / "maps" / m)
        p = plan(w, Robot(), planner="RRTstar", iterations=3000, time_limit=120, seed=1)
        label = m
        if p.status != PlanStatus.EXACT:  # the forest at this seed: an approximate path has no goal leg
            p = plan(w, Robot(), planner="boxes", time_limit=120)
            label = f"{m} (boxes path: RRT* seed 1 is approximate)"
        head, tail = p.head, p.tail
        for alloc in a.allocations.split(","):
            for refine in (int(k) for k in a.limit_refine.split(",")):
                s = TrajectorySettings(time_allocation=alloc, limit_refine=refine)
                c0 = time.process_time()
                r = optimise(p.path, w, Robot(), s, head=head, tail=tail)
                cpu = time.process_time() - c0
                if not r.ok:
                    print(f"| {label} | {alloc} | {refine} | failed: {r.status} | | | | | | |")
                    continue
                t1 = retime(r.trajectory, s.vmax, s.amax, a.grid)
                t2 = retime(r.trajectory, s.vmax, s.amax, 2 * a.grid)
                ratio = r.trajectory.duration / t2
                key = f"{alloc}, limit_refine {refine}"
                worst[key] = max(worst.get(key, 0.0), ratio)
                st = next((x for x in r.attempts if x.startswith("time allocation")), "")
                print(f"| {label} | {alloc} | {refine} | {r.trajectory.duration:.3f} | {t1:.3f} | {t2:.3f} |"
                      f" {ratio:.3f} | {st.removeprefix('time allocation: ')[:60]} | {r.resolves} | {cpu:.2f} |",
                      flush=True)
    print()
    for key, v in worst.items():
        print(f"worst ratio, {key}: {v:.3f} (target <= 1.03)")


if __name__ == "__main__":
    main()
