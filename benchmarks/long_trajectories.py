"""Long trajectories, linear in their pieces (issue 38 item 3): the default trajectory stage's CPU at 100, 200 and
500 pieces and on a 1,600-building city, for this tree's quadplan and for a baseline revision's (default 3a880aa,
before the curvature's probing and blocked solves), both imported into this one process (the baseline's package
extracted with `git archive` as `quadplan_base`), so the ratio holds whatever the machine's load.

The N-piece case: a zigzag path (legs of 6 m, 4 m sideways) in an empty 10 m tall world, 3 m corridor pieces
(max_pieces off, so it has about N pieces), vmax = amax = 2. The city: city(40, 5, 3), this tree's boxes planner's
path (for both), the default settings (its certified bound's CPU printed apart: bound.py has its own budget).

Prints per case: pieces, re-solves, CPU s (baseline, this tree, ratio), CPU per piece in ms (the slope), duration
(s) and status of both.

Run: .venv/bin/python benchmarks/long_trajectories.py [--pieces 100,200,500] [--no-city] [--baseline REV]
     [--no-baseline]
"""

from __future__ import annotations

import argparse
import importlib
import time

import numpy as np
from baseline import load_baseline


def zigzag(pkg, n_pieces: int):
    """A path of n_pieces / 2 legs of 6 m (4 m sideways, 4.47 m ahead in x) and an empty world around it (pkg's
    World)."""
    legs = max(1, n_pieces // 2)
    x = np.arange(legs + 1) * np.sqrt(6.0**2 - 4.0**2)
    y = np.where(np.arange(legs + 1) % 2 == 0, 3.0, 7.0)
    path = np.column_stack([x + 3.0, y, np.full(legs + 1, 5.0)])
    World = importlib.import_module(f"{pkg.__name__}.world.model").World
    world = World([0, 0, 0], [float(x[-1]) + 6.0, 10.0, 10.0], np.zeros((0, 3)), np.zeros((0, 3)),
                  np.zeros((0, 3)), "zigzag")
    return path, world, 0, 0


def city_case(pkg, planned=None):
    """city(40, 5, 3) (pkg's World) and its boxes path: planned (path, head, tail) when given, else pkg's planner's.
    Every package optimises this tree's path: one input for both (a baseline's own planner may not run beside this
    tree's: the boxes planner's registry is shared, so a baseline's plan() met this tree's PlannerOutput)."""
    w = importlib.import_module(f"{pkg.__name__}.world.generate").city(40, 5.0, 3.0)
    if planned is None:
        p = pkg.plan(w, pkg.Robot(), planner="boxes", time_limit=60.0)
        planned = (p.path, p.head, p.tail)
    path, head, tail = planned
    return path, w, head, tail


def stage(pkg, case, **settings):
    """CPU s of pkg's optimise() on case (path, world, head, tail) with the default settings but bound_nodes=0
    and the given ones, and its result."""
    path, world, head, tail = case
    s = pkg.TrajectorySettings(bound_nodes=0, **settings)
    t0 = time.process_time()
    r = pkg.optimise(path, world, pkg.Robot(), s, head=head, tail=tail)
    return time.process_time() - t0, r


def show(name, new, base):
    (cn, rn), (cb, rb) = new, base if base is not None else (float("nan"), None)
    N = rn.corridor.n_boxes
    dn = rn.trajectory.duration if rn.ok else float("nan")
    db = rb.trajectory.duration if rb is not None and rb.ok else float("nan")
    print(f"{name:12s} {N:6d} {rn.resolves:4d} {cb:8.2f} {cn:8.2f} {cb / cn:6.2f} {1e3 * cb / N:8.1f} "
          f"{1e3 * cn / N:8.1f} {db:9.2f} {dn:9.2f}  {rb.status if rb is not None else '-'} / {rn.status}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pieces", default="100,200,500")
    ap.add_argument("--no-city", action="store_true")
    ap.add_argument("--baseline", default="3a880aa", help="the git revision to compare with")
    ap.add_argument("--no-baseline", action="store_true")
    a = ap.parse_args()
    import quadplan

    pkgs = [quadplan] + ([] if a.no_baseline else [load_baseline(a.baseline)])
    for pkg in pkgs:  # warm: imports and compiled kernels
        stage(pkg, zigzag(pkg, 8), max_pieces=None)
    print(f"baseline {a.baseline if not a.no_baseline else '-'}; CPU s of the trajectory stage (bound excluded)")
    print(f"{'case':12s} {'pieces':>6s} {'res':>4s} {'base s':>8s} {'new s':>8s} {'ratio':>6s} {'base ms/N':>8s} "
          f"{'new ms/N':>8s} {'base T s':>9s} {'new T s':>9s}  status (base / new)")
    for n in (int(k) for k in a.pieces.split(",") if k.strip()):
        runs = [stage(pkg, zigzag(pkg, n), max_pieces=None) for pkg in pkgs]
        show(f"{n} pieces", runs[0], runs[1] if len(runs) > 1 else None)
    if not a.no_city:
        path, _, head, tail = city_case(quadplan)
        cases = [city_case(pkg, (path, head, tail)) for pkg in pkgs]
        runs = [stage(pkg, case) for pkg, case in zip(pkgs, cases, strict=True)]
        show("city 1,600", runs[0], runs[1] if len(runs) > 1 else None)
        path, w, head, tail = cases[0]
        t0 = time.process_time()
        b = importlib.import_module("quadplan.trajectory.optimise").trajectory_bound(
            w, quadplan.Robot(), quadplan.TrajectorySettings(), path, head, tail)
        print(f"  city: its certified bound alone {time.process_time() - t0:.2f} CPU s; new duration / bound "
              f"{runs[0][1].trajectory.duration / b.duration:.3f}")


if __name__ == "__main__":
    main()
