"""quadplan beside two peer systems on the same problem: Drake's GcsTrajectoryOptimization and fastpathplanning.

The problem per map: quadplan's own exact free boxes for the default robot and margin (quadplan.world.freespace),
start and goal as `maps check` reports them (repaired where the file's points touch the margin; no escape legs),
rest to rest, ||v|| <= 2 m/s and ||a|| <= 2 m/s^2 (Euclidean). Every result is judged by one checker here: dense
samples (2,000 per second of flight) of position (inside some free box: the exact free space), speed and
acceleration norms; a result that leaves the boxes is invalid, one over a limit is slowed down uniformly until it
is not (durations are reported after that slow-down). Compute is CPU seconds of the solve (process time, this
process and its threads), median of `--rounds` interleaved rounds.

* quadplan: `plan --planner boxes` then the default `optimise` (its allocation, Clarabel, certified), and the same
  with `--time-allocation min-time`.
* fastpathplanning (Marcucci et al. 2023, `pip install fastpathplanning`): its polygonal phase and Bezier smoothing
  (degree from alpha: [0, 0, 1] = jerk); it has no speed or acceleration limits, so its total time T is found
  by bisection as the shortest for which its result meets both (12 steps), and compute is one solve at that T.
* Drake GcsTrajectoryOptimization (Marcucci et al. 2024, `pip install drake`): order-7 Bezier curves over the
  same boxes, time cost, rest-to-rest, continuity of velocity and acceleration, Clarabel for the convex
  relaxation and rounding (5 rounded paths), SNOPT for the restriction's nonlinear acceleration bounds
  (AddNonlinearDerivativeBounds). Three variants: 'cones' (the Euclidean speed as a Lorentz cone on every
  velocity control point, ||r'_k|| <= 2 h, and |a_i| <= 2/sqrt(3)), 'Euclid-safe' (per-axis |v_i|, |a_i| <=
  2/sqrt(3): inside the Euclidean limits by construction) and 'stock per-axis' (|v_i|, |a_i| <= 2, then slowed
  to the Euclidean limits).

The peers are an optional extra: `pip install -e '.[peers]'`. Each peer solve runs in its own process with a
time cap (`--cap`, default 300 s), so a peer that runs out of memory or time is reported as such.

Run: .venv/bin/python benchmarks/peers.py [--maps map1.txt,...] [--rounds 3] [--cap 300]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
VMAX = AMAX = 2.0

CHILD = textwrap.dedent('''
    import json, sys, time
    import numpy as np
    data = np.load(sys.argv[2])
    L, U, s, g = data["lo"], data["hi"], data["start"], data["goal"]
    vmax, amax = float(data["vmax"]), float(data["amax"])
    who = sys.argv[1]

    def judge(pos, vel, acc, T, per_second=2000):
        t = np.linspace(0.0, T, max(200, int(per_second * T)))
        P, V, A = pos(t), vel(t), acc(t)
        inside = np.zeros(len(t), bool)
        for k in range(0, len(L), 4096):
            lo, hi = L[k:k + 4096], U[k:k + 4096]
            inside |= np.any(np.all((P[:, None] >= lo[None] - 1e-6) & (P[:, None] <= hi[None] + 1e-6), axis=2),
                             axis=1)
        v = float(np.max(np.linalg.norm(V, axis=1)))
        a = float(np.max(np.linalg.norm(A, axis=1)))
        return bool(inside.all()), v, a, float(np.linalg.norm(P[0] - s) + np.linalg.norm(P[-1] - g))

    out = {}
    if who == "fpp":
        import contextlib, io
        import fastpathplanning as fpp
        with contextlib.redirect_stdout(io.StringIO()):
            S = fpp.SafeSet(L, U, verbose=False)

        def solve(T):
            with contextlib.redirect_stdout(io.StringIO()):
                p = fpp.plan(S, s, g, T, [0, 0, 1], der_init={1: np.zeros(3), 2: np.zeros(3)},
                             der_term={1: np.zeros(3), 2: np.zeros(3)}, verbose=False)
            d1 = p.derivative()
            d2 = d1.derivative()
            f = lambda c: (lambda t: np.array([c(x) for x in t]))
            return p, judge(f(p), f(d1), f(d2), p.duration if hasattr(p, "duration") else T)

        # the shortest T meeting both limits: grow until valid, then bisect
        hi_T = float(np.linalg.norm(g - s)) / vmax
        ok = False
        for _ in range(12):
            _, (inside, v, a, _) = solve(hi_T)
            if inside and v <= vmax * (1 + 1e-3) and a <= amax * (1 + 1e-3):
                ok = True
                break
            hi_T *= 1.6
        if not ok:
            print(json.dumps({"error": "no valid result up to T = %.1f s" % hi_T}))
            sys.exit(0)
        lo_T = hi_T / 1.6
        for _ in range(12):
            mid = (lo_T + hi_T) / 2
            _, (inside, v, a, _) = solve(mid)
            if inside and v <= vmax * (1 + 1e-3) and a <= amax * (1 + 1e-3):
                hi_T = mid
            else:
                lo_T = mid
        c0 = time.process_time()
        _, (inside, v, a, end) = solve(hi_T)
        out.update(duration=hi_T, cpu=time.process_time() - c0, inside=inside, vmax=v, amax=a, end=end)
    else:
        from pydrake.geometry.optimization import GraphOfConvexSetsOptions, HPolyhedron, Point
        from pydrake.planning import GcsTrajectoryOptimization
        from pydrake.solvers import Binding, ClarabelSolver, LorentzConeConstraint, SnoptSolver
        import logging
        logging.getLogger("drake").setLevel(logging.WARNING)
        c0 = time.process_time()
        gcs = GcsTrajectoryOptimization(3)
        main = gcs.AddRegions([HPolyhedron.MakeBox(lo, hi) for lo, hi in zip(L, U)], order=7, h_min=1e-3,
                              h_max=120.0)
        src = gcs.AddRegions([Point(s)], order=0)
        dst = gcs.AddRegions([Point(g)], order=0)
        e_in, e_out = gcs.AddEdges(src, main), gcs.AddEdges(main, dst)
        for e in (e_in, e_out):
            e.AddZeroDerivativeConstraints(1)
            e.AddZeroDerivativeConstraints(2)
        gcs.AddTimeCost()
        safe = who in ("gcs-euclid-safe", "gcs-cones")
        vb = vmax / np.sqrt(3) if safe else vmax
        ab = amax / np.sqrt(3) if safe else amax
        if who == "gcs-cones":  # ||7 (r_k+1 - r_k)|| <= vmax h per control point: the Euclidean speed, convex
            R, h = main.vertex_control_points(), main.vertex_duration()
            Am = np.zeros((4, 7))
            Am[0, 0] = vmax
            Am[1:, 1:4], Am[1:, 4:7] = -7.0 * np.eye(3), 7.0 * np.eye(3)
            for k in range(7):
                main.AddVertexConstraint(Binding[LorentzConeConstraint](
                    LorentzConeConstraint(Am, np.zeros(4)), np.concatenate([[h], R[:, k], R[:, k + 1]])))
        else:
            gcs.AddVelocityBounds(-vb * np.ones(3), vb * np.ones(3))
        gcs.AddNonlinearDerivativeBounds(-ab * np.ones(3), ab * np.ones(3), 2)
        gcs.AddPathContinuityConstraints(1)
        gcs.AddPathContinuityConstraints(2)
        opts = GraphOfConvexSetsOptions()
        opts.solver = ClarabelSolver()
        opts.restriction_solver = SnoptSolver()
        opts.max_rounded_paths = 5
        traj, res = gcs.SolvePath(src, dst, opts)
        cpu = time.process_time() - c0
        if not res.is_success():
            print(json.dumps({"error": "no solution (%s)" % res.get_solution_result(), "cpu": cpu}))
            sys.exit(0)
        T0 = traj.end_time() - traj.start_time()
        t0 = traj.start_time()
        pos = lambda t: np.array([traj.value(t0 + x).ravel() for x in t])
        vel = lambda t: np.array([traj.EvalDerivative(t0 + x, 1).ravel() for x in t])
        acc = lambda t: np.array([traj.EvalDerivative(t0 + x, 2).ravel() for x in t])
        inside, v, a, end = judge(pos, vel, acc, T0)
        k = max(1.0, v / vmax, np.sqrt(a / amax))  # the uniform slow-down to the Euclidean limits
        out.update(duration=T0 * k, raw_duration=T0, slowed=k, cpu=cpu, inside=inside, vmax=v / k,
                   amax=a / k ** 2, end=end)
    print(json.dumps(out))
''')


def problem(name: str):
    """Free boxes, repaired start and goal for the default robot (quadplan's own)."""
    from quadplan import Robot
    from quadplan.world import check_query, load_world
    from quadplan.world.freespace import free_space

    w = load_world(ROOT / "maps" / name)
    r = Robot()
    cq = check_query(w, r, w.query)
    fs = free_space(w, r)
    return w, r, cq, fs


def quadplan_run(w, r, cq, fs, allocation: str, **settings) -> dict:
    import time

    from quadplan import plan
    from quadplan.trajectory import TrajectorySettings, optimise
    from quadplan.world import Query

    c0 = time.process_time()  # from the points maps check reports (as the peers get them): no escape legs
    p = plan(w, r, Query(cq.start.position, cq.goal.position), "boxes", time_limit=60.0)
    res = optimise(p.path, w, r, TrajectorySettings(time_allocation=allocation, **settings),
                   head=p.head, tail=p.tail)
    cpu = time.process_time() - c0
    if not res.ok:
        return {"error": res.status, "cpu": cpu}
    tr = res.trajectory
    t = np.linspace(0, tr.duration, max(200, int(2000 * tr.duration)))
    P, V, A = tr.evaluate(t, 0), tr.evaluate(t, 1), tr.evaluate(t, 2)
    inside = np.asarray(fs.locate(P) >= 0)
    return {"duration": tr.duration, "cpu": cpu, "inside": bool(inside.all()),
            "vmax": float(np.max(np.linalg.norm(V, axis=1))), "amax": float(np.max(np.linalg.norm(A, axis=1))),
            "certified": bool(res.certified)}


def peer_run(who: str, npz: str, cap: float) -> dict:
    try:
        out = subprocess.run([sys.executable, "-c", CHILD, who, npz], capture_output=True, text=True, timeout=cap)
    except subprocess.TimeoutExpired:
        return {"error": f"no answer in {cap:g} s"}
    if out.returncode != 0:
        tail = (out.stderr.strip().splitlines() or [f"exit {out.returncode}"])[-1]
        return {"error": ("out of memory" if out.returncode in (-9, 137) else tail)[:120]}
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--maps", default="map1.txt,map2.txt,map3.txt,map4.txt,forest.txt")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds (median CPU)")
    ap.add_argument("--cap", type=float, default=300.0, help="seconds per peer solve")
    a = ap.parse_args()
    missing = []
    for mod in ("pydrake", "fastpathplanning"):
        try:
            __import__(mod)
        except ImportError:
            missing.append(mod)
    if missing:
        sys.exit(f"benchmarks/peers.py needs the peers extra ({', '.join(missing)} missing): "
                 "pip install -e '.[peers]'")
    systems = ["quadplan", "quadplan-min-time", "quadplan --limit-refine 4", "gcs-cones", "gcs-euclid-safe",
               "gcs-per-axis", "fpp"]
    table: dict[str, dict[str, dict]] = {s: {} for s in systems}
    for m in a.maps.split(","):
        w, r, cq, fs = problem(m)
        with tempfile.TemporaryDirectory() as d:
            npz = str(Path(d) / "problem.npz")
            np.savez(npz, lo=fs.lo, hi=fs.hi, start=cq.start.position, goal=cq.goal.position, vmax=VMAX, amax=AMAX)
            runs: dict[str, list[dict]] = {s: [] for s in systems}
            for _ in range(a.rounds):  # interleaved: each round runs every system once
                runs["quadplan"].append(quadplan_run(w, r, cq, fs, "optimised"))
                runs["quadplan-min-time"].append(quadplan_run(w, r, cq, fs, "min-time"))
                runs["quadplan --limit-refine 4"].append(quadplan_run(w, r, cq, fs, "optimised", limit_refine=4))
                for s in ("gcs-cones", "gcs-euclid-safe", "gcs-per-axis", "fpp"):
                    if runs[s] and "error" in runs[s][-1]:
                        continue  # a peer that failed or ran out is not run again
                    runs[s].append(peer_run(s, npz, a.cap))
        for s in systems:
            ok = [x for x in runs[s] if "error" not in x]
            if not ok:
                table[s][m] = runs[s][-1]
                continue
            best = dict(ok[-1])
            best["cpu"] = float(np.median([x["cpu"] for x in ok]))
            table[s][m] = best
        print(f"{m}: " + "; ".join(f"{s} {table[s][m].get('duration', float('nan')):.2f} s" for s in systems),
              file=sys.stderr, flush=True)
    maps = a.maps.split(",")
    print("| system | " + " | ".join(maps) + " |")
    print("|---|" + "---:|" * len(maps))

    def cell(x: dict) -> str:
        if "error" in x:
            return x["error"]
        valid = x["inside"] and x["vmax"] <= VMAX * (1 + 1e-3) and x["amax"] <= AMAX * (1 + 1e-3)
        return f"{x['duration']:.2f}" + ("" if valid else " INVALID")

    for s in systems:
        print(f"| {s}, duration s | " + " | ".join(cell(table[s][m]) for m in maps) + " |")
    for s in systems:
        print(f"| {s}, CPU s | " + " | ".join(f"{table[s][m]['cpu']:.2f}" if "cpu" in table[s][m] else "-"
                                             for m in maps) + " |")
    print("\nlimits checked by dense sampling (2,000 per second): max ||v|| / max ||a|| per system and map:")
    for s in systems:
        print(f"  {s}: " + ", ".join(f"{m} {table[s][m]['vmax']:.3f}/{table[s][m]['amax']:.3f}"
                                    for m in maps if "vmax" in table[s][m]))
    print("\nfastest valid per map:")
    for m in maps:
        valid = {s: table[s][m]["duration"] for s in systems if "duration" in table[s][m] and
                 table[s][m]["inside"] and table[s][m]["vmax"] <= VMAX * (1 + 1e-3) and
                 table[s][m]["amax"] <= AMAX * (1 + 1e-3)}
        if valid:
            best = min(valid, key=valid.get)
            q = valid.get("quadplan", float("nan"))
            print(f"  {m}: {best} {valid[best]:.2f} s; quadplan default {q:.2f} s = {q / valid[best]:.3f} x")


if __name__ == "__main__":
    main()
