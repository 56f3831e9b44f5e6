"""Collision-check throughput: exact kernels (grid broadphase and brute force) and python-fcl.

Prints point checks/s and us per segment on random worlds of 20, 200 and 2000 boxes, called one at a time
from Python (as OMPL calls them). Baseline in the same run: the brute-force kernel and FCL.
Run: .venv/bin/python benchmarks/collision.py
"""

from __future__ import annotations

import time

import numpy as np

from quadplan.world import FclScene, Robot, World, make_checker
from quadplan.world.geometry import point_free, point_free_brute, segment_free, segment_free_brute


def random_world(n: int, seed: int = 0) -> World:
    """n boxes of 0.2-2 m in a cube whose volume grows with n (constant density)."""
    rng = np.random.default_rng(seed)
    side = 10.0 * (n / 20) ** (1 / 3)
    lo = rng.uniform(0, side - 1, size=(n, 3))
    hi = lo + rng.uniform(0.2, 2.0, size=(n, 3))
    return World([0, 0, 0], [side] * 3, lo, hi, np.zeros((n, 3)))


def rate(fn, args_list) -> float:
    """Calls per second over the argument list (best of 3)."""
    best = 0.0
    for _ in range(3):
        t = time.perf_counter()
        for a in args_list:
            fn(*a)
        best = max(best, len(args_list) / (time.perf_counter() - t))
    return best


def main() -> None:
    robot = Robot()
    rows = []
    for n in (20, 200, 2000):
        w = random_world(n)
        c = make_checker(w, robot)
        scene = FclScene(w, robot)
        rng = np.random.default_rng(1)
        P = rng.uniform(w.bounds_lo, w.bounds_hi, size=(20000, 3))
        # RRT-like edges: a random direction, up to 2 m (the planner's range on the assignment maps)
        D = rng.normal(size=(20000, 3))
        D *= (rng.uniform(0.1, 2.0, 20000) / np.linalg.norm(D, axis=1))[:, None]
        B = np.clip(P + D, w.bounds_lo, w.bounds_hi)
        F, I = c.F, c.I
        pts = [(float(x), float(y), float(z), F, I) for x, y, z in P]
        segs = [(*map(float, a), *map(float, b), F, I) for a, b in zip(P, B, strict=True)]
        point_free(*pts[0])
        segment_free(*segs[0])
        point_free_brute(*pts[0])
        segment_free_brute(*segs[0])
        exact_p = rate(point_free, pts)
        brute_p = rate(point_free_brute, pts)
        fcl_p = rate(scene.pose_valid, [(p,) for p in P[:5000]])
        exact_s = rate(segment_free, segs)
        brute_s = rate(segment_free_brute, segs)
        rows.append((n, exact_p, brute_p, fcl_p, 1e6 / exact_s, 1e6 / brute_s))
    print("| boxes | exact grid points/s | exact brute points/s | FCL points/s | grid / FCL |"
          " exact grid us/segment | exact brute us/segment |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for n, ep, bp, fp, es, bs in rows:
        print(f"| {n} | {ep:,.0f} | {bp:,.0f} | {fp:,.0f} | {ep / fp:.1f} x | {es:.2f} | {bs:.2f} |")
    base = rows[0]
    print(f"\ngrowth 20 -> 2000 boxes (100 x boxes): grid points {base[1] / rows[-1][1]:.2f} x slower, "
          f"grid segments {rows[-1][4] / base[4]:.2f} x slower; brute segments {rows[-1][5] / base[5]:.2f} x")


if __name__ == "__main__":
    main()
