"""Trajectory benchmarks, two parts (--part qp|allocation|all).

allocation: on the four assignment maps (paths planned in a child process with a seed and an iteration bound,
so every run optimises the same paths), the duration of the default (optimised) allocation against the
straight-line rest-to-rest bound L / v_max + v_max / a_max, against today's allocation ('scaled': trapezoid
times, one uniform scaling), the report's preset, 'min-time', and a time-optimal reference: the same
geometric curve re-timed by TOPP-RA (toppra, per-axis limits; with v_max / sqrt(3) and a_max / sqrt(3) per
axis it is norm-conservative, with v_max and a_max per axis it is a lower bound on any norm-limited
re-timing of that curve). Dense checks at 10 kHz (limits) and 10^4 samples per piece (corridor), continuity
residuals, QP re-solves and time per re-solve, the stage's wall time (warm), and the tello flight of each
(RMSE, max error, rotor saturation, contact).

qp: for N = 5 .. 100 pieces and every back end, modelling time, solver time, total, cost relative to clarabel,
maximum corridor violation (mm) and the speed-up over slsqp.

The instance: a seeded random walk (segments 1-3 m), one corridor box per segment (its bounding box grown
by 0.3 m, so the boxes bind at the corners), degree 7, snap, C4, fixed waypoints, Bernstein containment.
Times are of a re-solve with the model already built (the cached cvxpy problem); the first build is
reported separately. Back ends that took over 20 s at some N are not run at larger N.
Run: .venv/bin/python benchmarks/trajectory.py [--part allocation] [--sizes 5,10,20,50,100]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
import warnings
from pathlib import Path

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


MAPS = Path(__file__).resolve().parent.parent / "maps"
PLAN = """
import json, sys
from quadplan import load_world, Robot, plan
w = load_world(sys.argv[1]); p = plan(w, Robot(), planner="RRTstar", time_limit=30.0, iterations=int(sys.argv[2]),
                                      seed=1)
print(json.dumps({"path": p.path.tolist(), "head": p.head, "tail": p.tail,
                  "length": p.length, "seeded": p.seeded}))
"""


def planned(name: str, iterations: int) -> dict:
    """The map's RRT* path, planned in its own interpreter (seeded once, iteration bound: reproducible)."""
    out = subprocess.run([sys.executable, "-c", PLAN, str(MAPS / f"{name}.txt"), str(iterations)],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def toppra_duration(traj, vmax: float, amax: float, grid: int = 2000) -> float:
    """Duration (s) of the time-optimal re-timing of traj's curve under per-axis |v| <= vmax, |a| <= amax,
    rest to rest. The curve is handed to toppra by arc length (a cubic spline through 20,000 points of it):
    parametrised by our own time it is stationary at both ends (zero v, a, j), which toppra cannot start from."""
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    ta.setup_logging("WARNING")
    t = np.linspace(0.0, traj.duration, 20_000)
    P = traj.evaluate(t)
    sigma = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
    keep = np.concatenate([[True], np.diff(sigma) > 1e-9])
    path = ta.SplineInterpolator(sigma[keep], P[keep])
    cons = [constraint.JointVelocityConstraint(np.array([[-vmax, vmax]] * 3)),
            constraint.JointAccelerationConstraint(np.array([[-amax, amax]] * 3))]
    inst = algo.TOPPRA(cons, path, gridpoints=np.linspace(*path.path_interval, grid),
                       parametrizer="ParametrizeConstAccel")
    out = inst.compute_trajectory(0.0, 0.0)
    return float(out.duration) if out is not None else float("nan")


def dense_checks(res) -> tuple[float, float, float, float]:
    """(max speed, max |acceleration| at 10 kHz, corridor violation in mm at 10^4 samples per piece, fraction of
    time above 0.8 v_max)."""
    traj, cor = res.trajectory, res.corridor
    t = np.arange(0.0, traj.duration, 1e-4)
    v = np.linalg.norm(traj.evaluate(t, 1), axis=1)
    a = np.linalg.norm(traj.evaluate(t, 2), axis=1)
    s = np.linspace(0, 1, 10_000)
    worst = 0.0
    for i in range(traj.n_segments):
        P = traj.evaluate(traj.breaks[i] + s * traj.durations[i])
        worst = max(worst, float(np.max(np.maximum(cor.lo[i] - P, P - cor.hi[i]))))
    return float(v.max()), float(a.max()), max(worst, 0.0) * 1e3, float(np.mean(v > 0.8 * 2.0))


def allocation_table(iterations: int) -> None:
    from quadplan import Robot, load_world
    from quadplan.flight import fly
    from quadplan.trajectory import QPSettings, TrajectorySettings, optimise, preset

    vmax = amax = 2.0
    main_today = {"map1": 25.7, "map2": 22.5, "map3": 52.3, "map4": 43.0}  # issue 13's table, main at 3f71aae
    print("| map | L (m) | bound (s) | scaled (s) | report preset (s) | optimised (s) | min-time (s) |"
          " decomposition corridor (s, cost / grown's) |"
          " TOPP-RA per-axis v,a (s) | TOPP-RA v,a / sqrt 3 (s) | optimised / bound | scaled / optimised |"
          " optimised / TOPP-RA per-axis | time > 0.8 v_max | max v, a at 10 kHz | corridor mm | continuity |"
          " re-solves | ms / re-solve | stage wall (s) |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|")
    flights = []
    for name in ("map1", "map2", "map3", "map4"):
        p = planned(name, iterations)
        world, robot = load_world(MAPS / f"{name}.txt"), Robot()
        path, kw = np.array(p["path"]), {"head": p["head"], "tail": p["tail"]}
        L = p["length"]
        bound = L / vmax + vmax / amax
        runs = {}
        for label, st in (("scaled", TrajectorySettings(time_allocation="scaled")),
                          ("report", TrajectorySettings(qp=preset("report"), time_allocation="scaled")),
                          ("optimised", TrajectorySettings()),
                          ("min-time", TrajectorySettings(time_allocation="min-time")),
                          ("decomposition", TrajectorySettings(qp=QPSettings(corridor="decomposition")))):
            optimise(path, world, robot, st, **kw)  # warm: imports, compiled kernels
            t0 = time.perf_counter()
            res = optimise(path, world, robot, st, **kw)
            runs[label] = (res, time.perf_counter() - t0)
        res, wall = runs["optimised"]
        d = {k: r.trajectory.duration if r.ok else float("nan") for k, (r, _) in runs.items()}
        tp = toppra_duration(res.trajectory, vmax, amax)
        tp3 = toppra_duration(res.trajectory, vmax / np.sqrt(3), amax / np.sqrt(3))
        vm, am, viol, fast = dense_checks(res)
        print(f"| {name} | {L:.1f} | {bound:.1f} | {d['scaled']:.2f} | {d['report']:.2f} | {d['optimised']:.2f} |"
              f" {d['min-time']:.2f} | {d['decomposition']:.2f}, {runs['decomposition'][0].cost / res.cost:.2f} |"
              f" {tp:.2f} | {tp3:.2f} | {d['optimised'] / bound:.3f} |"
              f" {d['scaled'] / d['optimised']:.2f} | {d['optimised'] / tp:.3f} | {100 * fast:.0f} % |"
              f" {vm:.4f}, {am:.4f} | {viol:.1e} | {res.continuity.max():.1e} | {res.resolves} |"
              f" {1e3 * res.allocation_time / max(res.resolves, 1):.1f} | {wall:.2f} |")
        f = fly(res.trajectory, "tello", "px4-pid", world=world, robot=robot)
        m = f.metrics
        flights.append((name, d["optimised"], main_today[name], m))
    print()
    print("| map | optimised (s) | main's default (s, issue 13) | main / optimised | flight status | RMSE (cm) |"
          " max error (cm) | saturated (s) | collided | min clearance (m) |")
    print("|---|---:|---:|---:|---|---:|---:|---:|---|---:|")
    for name, dur, today, m in flights:
        print(f"| {name} | {dur:.2f} | {today:.1f} | {today / dur:.2f} | {m.get('status', '')} |"
              f" {100 * m['rmse']:.2f} | {100 * m['max_error']:.2f} | {m['saturation_time']:.2f} |"
              f" {m['collided']} | {m['min_clearance']:.3f} |")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--part", choices=["qp", "allocation", "all"], default="all")
    ap.add_argument("--sizes", default="5,10,20,50,100")
    ap.add_argument("--iterations", type=int, default=3000, help="RRT* iterations for the allocation part's paths")
    args = ap.parse_args()
    if args.part in ("allocation", "all"):
        allocation_table(args.iterations)
        print()
    if args.part == "allocation":
        return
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
            traj = Trajectory(T, out.X.reshape(n, 8, 3), origin=num.piece_origin) if out.X is not None else None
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
