"""Trajectory QP benchmark: for N = 5 .. 100 pieces and every back end, modelling time, solver time, total,
cost relative to clarabel, maximum corridor violation (mm) and the speed-up over slsqp.

The instance: a seeded random walk (segments 1-3 m), one corridor box per segment (its bounding box grown
by 0.3 m, so the boxes bind at the corners), degree 7, snap, C4, fixed waypoints, Bernstein containment.
Times are of a re-solve with the model already built (the cached cvxpy problem); the first build is
reported separately. Back ends that took over 20 s at some N are not run at larger N.
Run: .venv/bin/python benchmarks/trajectory.py [--sizes 5,10,20,50,100]
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from quadplan.trajectory import ModelCache, QPSettings, Trajectory, qp_numbers, solve_qp, solver_names, trajectory_cost
from quadplan.trajectory.timing import trapezoid_times

warnings.filterwarnings("ignore")


def instance(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    steps = rng.normal(size=(n, 3))
    steps *= (rng.uniform(1, 3, n) / np.linalg.norm(steps, axis=1))[:, None]
    wp = np.vstack([np.zeros(3), np.cumsum(steps, axis=0)])
    lo = np.minimum(wp[:-1], wp[1:]) - 0.3
    hi = np.maximum(wp[:-1], wp[1:]) + 0.3
    T = trapezoid_times(wp, 2.0, 2.0)
    return wp, lo, hi, T


def violation_mm(traj: Trajectory, lo, hi, samples=2000) -> float:
    s = np.linspace(0, 1, samples)
    worst = 0.0
    for i in range(traj.n_segments):
        P = traj.evaluate(traj.breaks[i] + s * traj.durations[i])
        worst = max(worst, float(np.max(np.maximum(lo[i] - P, P - hi[i]))))
    return max(worst, 0.0) * 1000


def closed_form_unconstrained(n: int, repeats: int = 20) -> float:
    """Median ms of the kkt back end (equality-only optimum, no corridor) for n pieces."""
    wp, lo, hi, T = instance(n)
    cache = ModelCache()
    st = cache.structure(QPSettings(), n, with_inequalities=False)
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        num = qp_numbers(st, T, wp, lo, hi, np.full(3, -1e9), np.full(3, 1e9))
        solve_qp("kkt", st, num, cache)
        ts.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(ts))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="5,10,20,50,100")
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    backs = [b for b in solver_names() if b not in ("quintic", "kkt")]
    slow: set[str] = set()
    print("| N | back end | first build (ms) | modelling (ms) | solver (ms) | total (ms) | cost / clarabel |"
          " max violation (mm) | status | slsqp total / this |")
    print("|---:|---|---:|---:|---:|---:|---:|---:|---|---:|")
    for n in sizes:
        wp, lo, hi, T = instance(n)
        rows = {}
        for b in backs:
            if b in slow:
                rows[b] = None
                continue
            cache = ModelCache()
            st = cache.structure(QPSettings(), n)
            t0 = time.perf_counter()
            num = qp_numbers(st, T, wp, lo, hi, np.full(3, -1e9), np.full(3, 1e9))
            first = solve_qp(b, st, num, cache)
            first_total = time.perf_counter() - t0
            t0 = time.perf_counter()
            num = qp_numbers(st, T, wp, lo, hi, np.full(3, -1e9), np.full(3, 1e9))
            out = solve_qp(b, st, num, cache)
            total = time.perf_counter() - t0
            if first_total + total > 20:
                slow.add(b)
            traj = Trajectory(T, out.X.reshape(n, 8, 3)) if out.X is not None else None
            rows[b] = (first_total, out.model_time + (total - out.model_time - out.solve_time), out.solve_time,
                       total, trajectory_cost(traj, 4) if traj else np.nan,
                       violation_mm(traj, lo, hi) if traj else np.nan, out.status)
            del first
        ref = rows.get("clarabel")
        sl = rows.get("slsqp")
        for b in backs:
            r = rows[b]
            if r is None:
                print(f"| {n} | {b} | - | - | - | - | - | - | not run (over 20 s at a smaller N) | - |")
                continue
            rel = r[4] / ref[4] if ref and ref[4] == ref[4] else np.nan
            ratio = sl[3] / r[3] if sl else np.nan
            print(f"| {n} | {b} | {1e3 * r[0]:.1f} | {1e3 * r[1]:.2f} | {1e3 * r[2]:.2f} | {1e3 * r[3]:.2f} |"
                  f" {rel:.6f} | {r[5]:.2e} | {r[6]} | {ratio:.1f} |")
    print()
    for n in (10, 20, 100):
        print(f"kkt closed form (equality-only), N = {n}: {closed_form_unconstrained(n):.3f} ms (median of 20)")


if __name__ == "__main__":
    main()
