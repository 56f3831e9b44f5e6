"""quadplan beside two peer systems on the same problem: Drake's GcsTrajectoryOptimization and fastpathplanning.

The problem per map: quadplan's own exact free boxes for the default robot and margin (quadplan.world.freespace),
start and goal as `maps check` reports them (repaired where the file's points touch the margin; no escape legs),
rest to rest (velocity and acceleration zero at both ends), ||v|| <= 2 m/s and ||a|| <= 2 m/s^2 (Euclidean).

One judge for every system (`judge`), reading each result as its Bezier pieces (durations s, control points m):
* containment: every control point and dense samples (2,000 per second of flight, >= 64 per piece) inside a free
  box (tolerance 1e-6 m);
* limits: max ||v||, ||a|| per piece exact (the roots of d/ds ||q^(k)||^2, beside the dense samples) within
  1e-6 relative of the limit;
* continuity: the jumps of q, v and a at every joint <= 1e-6 m, 1e-4 m/s, 1e-3 m/s^2 (Euclidean norms);
* rest at both ends: q within 1e-6 m of start / goal, ||v|| <= 1e-4 m/s, ||a|| <= 1e-3 m/s^2.
A result that fails any of these is printed INVALID with its reason; nothing is slowed down or repaired.

Systems (each solve in a fresh process: `--child`; CPU is process time of that solve, from the free boxes to the
trajectory, imports and loading excluded; the median over `--rounds` interleaved rounds):
* quadplan: `plan --planner boxes` then `optimise` with: the default settings; `time_allocation="min-time"`;
  `max_resolves=5`; `time_allocation="scaled"` with the limits in the QP (`QPSettings(vmax, amax)`, cones);
  `limit_refine=4`; the 'fast' preset (degree 5, C2, 4 allocation solves). A result that quadplan itself does
  not call certified optimal is not counted as valid.
* Drake GcsTrajectoryOptimization (Marcucci et al. 2024): Bezier curves of order 5 or 7 over the same boxes,
  time cost, zero velocity and acceleration at the source and target points, continuity of q(t) (not only of
  r(s)): `AddContinuityConstraints(1)` and `(2)`, nonconvex, so the relaxation (Clarabel) gets their convex
  surrogate and the rounded paths' restrictions go to SNOPT with its major feasibility tolerance at 1e-9 (at
  its default 1e-6, 'GCS 7 Euclid-safe' on map1 came back with an acceleration jump of 0.64 m/s^2 at a joint:
  the constraint is met multiplied out by h_u^2 h_v^2, not as a jump). Speed: 'cones' is
  the Euclidean limit as a Lorentz cone on every velocity control point, ||n (r_k+1 - r_k)|| <= vmax h (homogeneous
  in (r, h): the relaxation's perspective is exact); 'Euclid-safe' is per-axis |v_i| <= vmax / sqrt(3)
  (`AddVelocityBounds`). Acceleration: per-axis |a_i| <= amax / sqrt(3) (`AddNonlinearDerivativeBounds`), or
  ('Euclid a') the Euclidean limit on every acceleration control point in the restriction,
  amax^2 h^4 >= ||n (n-1) (r_k+2 - 2 r_k+1 + r_k)||^2, with `AddNonlinearDerivativeBounds(+-amax)` as its
  surrogate in the relaxation (SNOPT's major / minor iteration limits raised to 2,000 / 100,000 for it: at
  the defaults it stopped at the iteration limit on map1). 5 rounded paths. One more row poses order 7 with
  `AddPathContinuityConstraints` only (continuity of r(s)), as peers.py did before: the judge finds its jumps.
* fastpathplanning (Marcucci et al. 2023): its polygonal phase and Bezier smoothing (alpha [0, 0, 1], jerk;
  degree 7). It has no speed or acceleration limits, so its total time T is the shortest for which the judge
  passes its result: from the straight line's rest-to-rest time (no trajectory is faster) grow x1.5 until valid,
  then bisect to 1e-3 relative. Its CPU is the whole search; its SafeSet (the box graph, built once per map and
  reusable across queries) is reported beside it.

Per map: a Pareto table of every valid (duration, CPU) point, for each peer point the quadplan settings that
dominate it (duration <= and CPU <=), and each system's duration / T_lb. T_lb is quadplan's certified
`duration_lower_bound` when its TrajectoryResult carries one; otherwise L / vmax + vmax / amax with L the boxes
planner's path length, labelled "(boxes path length, not certified)".

Each solve has a cap of CPU time (`--cap`, default 300 CPU s) and of memory (`--memory`, default 6 GB of address
space); a peer that runs out of memory or time says so, and is not run again on that map.
The peers are an optional extra: `pip install -e '.[peers]'`.

With `--peers-from FILE` (an earlier run's `--json`; benchmarks/peers_results.json holds one) only the quadplan
systems run, and the saved peer rows (duration, CPU, valid or not) stand beside them: the quadplan side re-run
against the peers without Drake.

Run: .venv/bin/python benchmarks/peers.py [--maps map1.txt,...] [--rounds 3] [--cap 300] [--systems a,b]
     [--json FILE] [--peers-from benchmarks/peers_results.json]
"""

from __future__ import annotations

import argparse
import importlib
import json
import subprocess
import sys
import time
from dataclasses import dataclass
from math import comb, sqrt
from pathlib import Path

import numpy as np

from quadplan.status import TrajectoryStatus

ROOT = Path(__file__).resolve().parent.parent
VMAX = AMAX = 2.0
REL = 1e-6  # limits: relative tolerance
POS_TOL, V_TOL, A_TOL = 1e-6, 1e-4, 1e-3  # m, m/s, m/s^2: containment, joints and ends
SNOPT_FEASIBILITY = 1e-9  # SNOPT's major feasibility tolerance for the restrictions (its default 1e-6 leaves jumps)
SNOPT_MAJOR, SNOPT_MINOR = 2000, 100_000  # iteration limits for the Euclidean-acceleration restriction

QUADPLAN = {  # name -> TrajectorySettings fields (qp: QPSettings fields)
    "quadplan default": {},
    "quadplan min-time": {"time_allocation": "min-time"},
    "quadplan --max-resolves 5": {"max_resolves": 5},
    "quadplan scaled + QP limits": {"time_allocation": "scaled", "qp": {"vmax": VMAX, "amax": AMAX}},
    "quadplan --limit-refine 4": {"limit_refine": 4},
    "quadplan --preset fast": {"qp": {"preset": "fast"}},  # degree 5, C2, FAST_RESOLVES allocation solves
}
GCS = {  # name -> (order, speed, acceleration, continuity)
    "GCS 7 cones + Euclid a": (7, "cones", "euclid", "time"),
    "GCS 7 cones": (7, "cones", "axis", "time"),
    "GCS 7 Euclid-safe": (7, "axis", "axis", "time"),
    "GCS 5 cones": (5, "cones", "axis", "time"),
    "GCS 5 Euclid-safe": (5, "axis", "axis", "time"),
    "GCS 7 cones path-continuity-only": (7, "cones", "axis", "path"),
}
FPP = "fastpathplanning"
SYSTEMS = [*QUADPLAN, *GCS, FPP]
ONCE = {"GCS 7 cones path-continuity-only"}  # an invalid formulation: one round shows it


@dataclass(frozen=True)
class Verdict:
    """The judge's findings for one trajectory: duration (s), max speed (m/s) and acceleration (m/s^2), the
    largest joint jumps of q, v, a (m, m/s, m/s^2) and the reasons it is invalid (empty: valid)."""

    duration: float
    vmax: float
    amax: float
    jumps: tuple[float, float, float]
    reasons: tuple[str, ...]

    @property
    def valid(self) -> bool:
        """True when every check passed."""
        return not self.reasons


def _to_monomial(n: int) -> np.ndarray:
    """M (n+1, n+1): monomial coefficients a = M @ c of a degree-n Bezier with control points c, on s in [0, 1]."""
    M = np.zeros((n + 1, n + 1))
    for i in range(n + 1):
        for j in range(i + 1):
            M[i, j] = comb(n, j) * comb(n - j, i - j) * (-1) ** (i - j)
    return M


def exact_max_norm(ctrl: np.ndarray) -> float:
    """max over s in [0, 1] of ||sum_j ctrl_j B_j(s)|| for Bezier coefficients ctrl (m+1, 3): the norm squared is a
    polynomial; its maximum is at an end or at a real root of its derivative in (0, 1)."""
    P = np.polynomial.polynomial
    a = _to_monomial(len(ctrl) - 1) @ ctrl
    sq = sum(np.convolve(a[:, d], a[:, d]) for d in range(3))  # ||.||^2, degree 2m (no trimming of zeros)
    cand = [0.0, 1.0]
    if len(sq) > 2 and np.any(sq[1:]):
        r = P.polyroots(P.polyder(sq))
        cand += [float(x.real) for x in r if abs(x.imag) < 1e-9 and 0.0 < x.real < 1.0]
    return float(np.sqrt(max(P.polyval(np.array(cand), sq).max(), 0.0)))


def judge(durations, points, lo, hi, start, goal, vmax: float = VMAX, amax: float = AMAX) -> Verdict:
    """Judge Bezier pieces (durations (N,) s, control points (N, n+1, 3) m, absolute) against the free boxes
    lo, hi (k, 3) m, the start and goal (3,) m, rest to rest, and the Euclidean limits (m/s, m/s^2)."""
    from quadplan.trajectory import Trajectory
    from quadplan.world.decompose import locate

    tr = Trajectory(np.asarray(durations, float), np.asarray(points, float))
    why = []
    box_lo, box_hi = np.ascontiguousarray(lo, float), np.ascontiguousarray(hi, float)

    def outside(P) -> np.ndarray:
        return locate(np.ascontiguousarray(P, float), box_lo, box_hi, POS_TOL) < 0

    cp = tr.control_points().reshape(-1, 3)
    if outside(cp).any():
        k = int(np.argmax(outside(cp)))
        why.append(f"control point {k} of piece {k // (tr.degree + 1)} outside every free box")
    per = np.maximum(64, np.ceil(2000 * tr.durations)).astype(int)
    t = np.concatenate([b + np.linspace(0.0, d, m) for b, d, m in zip(tr.breaks[:-1], tr.durations, per, strict=True)])
    out = outside(tr.evaluate(t, 0))
    if out.any():
        why.append(f"leaves the free boxes at t = {t[int(np.argmax(out))]:.3f} s ({int(out.sum())} samples)")
    peaks = []
    for k, lim, name, unit in ((1, vmax, "speed", "m/s"), (2, amax, "acceleration", "m/s^2")):
        c = tr.segment_derivative(k) / tr.durations[:, None, None] ** k
        exact = max(exact_max_norm(ci) for ci in c)
        sampled = float(np.max(np.linalg.norm(tr.evaluate(t, k), axis=1)))
        peak = max(exact, sampled)
        peaks.append(peak)
        if peak > lim * (1 + REL):
            why.append(f"max {name} {peak:.6f} {unit} > {lim:g}")
    jumps = []
    for k, tol, unit in ((0, POS_TOL, "m"), (1, V_TOL, "m/s"), (2, A_TOL, "m/s^2")):
        if tr.n_segments < 2:
            jumps.append(0.0)
            continue
        d = np.linalg.norm(tr.segment_values(k, 1.0)[:-1] - tr.segment_values(k, 0.0)[1:], axis=1)
        jumps.append(float(d.max()))
        if d.max() > tol:
            what = ("position", "velocity", "acceleration")[k]
            why.append(f"{what} jumps {d.max():.3g} {unit} at joint {int(np.argmax(d)) + 1} "
                       f"({int((d > tol).sum())} of {len(d)} joints over {tol:g})")
    ends = [np.linalg.norm(tr.evaluate([0.0], 0)[0] - start), np.linalg.norm(tr.evaluate([tr.duration], 0)[0] - goal)]
    if max(ends) > POS_TOL:
        why.append(f"does not start / end at the query ({max(ends):.2g} m off)")
    for k, tol, unit in ((1, V_TOL, "m/s"), (2, A_TOL, "m/s^2")):
        e = max(np.linalg.norm(tr.evaluate([0.0], k)), np.linalg.norm(tr.evaluate([tr.duration], k)))
        if e > tol:
            why.append(f"not at rest at an end (|{'va'[k - 1]}| = {e:.3g} {unit})")
    return Verdict(tr.duration, peaks[0], peaks[1], (jumps[0], jumps[1], jumps[2]), tuple(why))


# ----------------------------------------------------------------------------------------------- the children
def _problem(map_path: str):
    from quadplan import Robot
    from quadplan.world import check_query, load_world
    from quadplan.world.freespace import free_space

    w = load_world(Path(map_path))
    r = Robot()
    cq = check_query(w, r, w.query)
    return w, r, cq.start.position, cq.goal.position, free_space(w, r)


def rest_to_rest_time(length: float, vmax: float = VMAX, amax: float = AMAX) -> float:
    """The shortest rest-to-rest time (s) over a path of this length (m) under the speed and acceleration limits."""
    from quadplan.trajectory.timing import trapezoid_times

    return float(trapezoid_times(np.array([[0.0, 0.0, 0.0], [length, 0.0, 0.0]]), vmax, amax)[0])


def child_quadplan(name: str, map_path: str) -> dict:
    """One quadplan solve: boxes planner, then optimise with the named settings."""
    from dataclasses import replace

    from quadplan import plan
    from quadplan.trajectory import TrajectorySettings, optimise
    from quadplan.trajectory.qp import QPSettings, preset
    from quadplan.world import Query

    # imports excluded from the CPU, as for the peers: what the stage imports on first use (quadplan/_lazy.py's
    # lazy_module aliases; ~0.26 s, counted in the solve before they were imported here)
    importlib.import_module("scipy.sparse.linalg"), importlib.import_module("scipy.linalg")
    importlib.import_module("clarabel")
    w, r, s, g, _ = _problem(map_path)
    fields = dict(QUADPLAN[name])
    qp = fields.pop("qp", None)
    settings = TrajectorySettings(**fields)
    if qp is not None:
        name = qp.pop("preset", None)  # a preset's own fields (QPSettings(preset=...) alone sets only the name)
        settings = replace(settings, qp=preset(name, **qp) if name else QPSettings(**qp))
    c0 = time.process_time()
    p = plan(w, r, Query(s, g), "boxes", time_limit=60.0)
    res = optimise(p.path, w, r, settings, head=p.head, tail=p.tail)
    cpu = time.process_time() - c0
    length = float(np.sum(np.linalg.norm(np.diff(p.path, axis=0), axis=1)))
    out = {"cpu": cpu, "status": res.status, "certified": bool(res.certified), "path_length": length,
           "duration_lower_bound": getattr(res, "duration_lower_bound", None)}
    if not res.ok:
        return {**out, "error": f"no trajectory ({res.status})"}
    tr = res.trajectory
    if not (res.status == TrajectoryStatus.OPTIMAL and res.certified):
        out["invalid"] = f"quadplan says {res.status}, certified {res.certified}"
    return {**out, "durations": tr.durations.tolist(), "points": tr.control_points().tolist()}


def child_gcs(name: str, map_path: str) -> dict:
    """One GcsTrajectoryOptimization solve in the named formulation."""
    import logging

    from pydrake.geometry.optimization import GraphOfConvexSets, GraphOfConvexSetsOptions, HPolyhedron, Point
    from pydrake.planning import GcsTrajectoryOptimization
    from pydrake.solvers import Binding, ClarabelSolver, LorentzConeConstraint, SnoptSolver, SolverOptions

    logging.getLogger("drake").setLevel(logging.WARNING)
    order, speed, accel, continuity = GCS[name]
    _, _, s, g, fs = _problem(map_path)
    c0 = time.process_time()
    gcs = GcsTrajectoryOptimization(3)
    boxes = [HPolyhedron.MakeBox(lo, hi) for lo, hi in zip(fs.lo, fs.hi, strict=True)]
    main = gcs.AddRegions(boxes, order=order, h_min=1e-3, h_max=120.0)
    src, dst = gcs.AddRegions([Point(s)], order=0), gcs.AddRegions([Point(g)], order=0)
    for e in (gcs.AddEdges(src, main), gcs.AddEdges(main, dst)):
        e.AddZeroDerivativeConstraints(1)
        e.AddZeroDerivativeConstraints(2)
    gcs.AddTimeCost()
    R, h, n = main.vertex_control_points(), main.vertex_duration(), order
    if speed == "cones":  # ||n (r_k+1 - r_k)|| <= vmax h on every velocity control point
        A = np.zeros((4, 7))
        A[0, 0] = VMAX
        A[1:, 1:4], A[1:, 4:7] = -n * np.eye(3), n * np.eye(3)
        for k in range(n):
            main.AddVertexConstraint(Binding[LorentzConeConstraint](
                LorentzConeConstraint(A, np.zeros(4)), np.concatenate([[h], R[:, k], R[:, k + 1]])))
    else:
        gcs.AddVelocityBounds(-VMAX / sqrt(3) * np.ones(3), VMAX / sqrt(3) * np.ones(3))
    if accel == "euclid":
        gcs.AddNonlinearDerivativeBounds(-AMAX * np.ones(3), AMAX * np.ones(3), 2)
        restriction = {GraphOfConvexSets.Transcription.kRestriction}
        for k in range(n - 1):
            d2 = n * (n - 1) * (R[:, k + 2] - 2 * R[:, k + 1] + R[:, k])
            main.AddVertexConstraint(AMAX ** 2 * h ** 4 - d2.dot(d2) >= 0, restriction)
    else:
        gcs.AddNonlinearDerivativeBounds(-AMAX / sqrt(3) * np.ones(3), AMAX / sqrt(3) * np.ones(3), 2)
    for k in (1, 2):
        (gcs.AddContinuityConstraints if continuity == "time" else gcs.AddPathContinuityConstraints)(k)
    opts = GraphOfConvexSetsOptions()
    opts.solver = ClarabelSolver()
    opts.restriction_solver = SnoptSolver()
    so, snopt = SolverOptions(), SnoptSolver().solver_id()
    so.SetOption(snopt, "Major feasibility tolerance", SNOPT_FEASIBILITY)
    if accel == "euclid":
        so.SetOption(snopt, "Major iterations limit", SNOPT_MAJOR)
        so.SetOption(snopt, "Iterations limit", SNOPT_MINOR)
    opts.restriction_solver_options = so
    opts.max_rounded_paths = 5
    traj, res = gcs.SolvePath(src, dst, opts)
    cpu = time.process_time() - c0
    if not res.is_success():
        return {"cpu": cpu, "error": f"no solution ({res.get_solution_result()})"}
    segs = [traj.segment(i) for i in range(traj.get_number_of_segments())]
    segs = [x for x in segs if x.order() > 0]  # the source and target points: order 0, 1e-6 s, at rest
    return {"cpu": cpu, "durations": [x.end_time() - x.start_time() for x in segs],
            "points": [np.asarray(x.control_points()).T.tolist() for x in segs]}


def child_fpp(map_path: str) -> dict:
    """fastpathplanning at the shortest total time T whose result the judge passes; CPU over the whole search."""
    import contextlib
    import io

    import fastpathplanning as fpp

    _, _, s, g, fs = _problem(map_path)
    c0 = time.process_time()
    with contextlib.redirect_stdout(io.StringIO()):
        S = fpp.SafeSet(fs.lo, fs.hi, verbose=False)
    prep = time.process_time() - c0
    c0 = time.process_time()
    solves = 0

    def attempt(T: float):
        nonlocal solves
        solves += 1
        try:
            with contextlib.redirect_stdout(io.StringIO()):
                p = fpp.plan(S, s, g, T, [0, 0, 1], der_init={1: np.zeros(3), 2: np.zeros(3)},
                             der_term={1: np.zeros(3), 2: np.zeros(3)}, verbose=False)
        except Exception as e:  # a solve that fails at this T is not a valid result at it
            return None, f"{type(e).__name__}: {e}"
        d = [b.b - b.a for b in p.beziers]
        pts = [np.asarray(b.points, float) for b in p.beziers]
        v = judge(d, pts, fs.lo, fs.hi, s, g)
        return (d, pts) if v.valid else None, "; ".join(v.reasons)

    lo_T = rest_to_rest_time(float(np.linalg.norm(g - s)))  # no trajectory at all is faster
    hi_T, best, why = lo_T, None, ""
    for _ in range(30):
        best, why = attempt(hi_T)
        if best is not None:
            break
        lo_T, hi_T = hi_T, hi_T * 1.5
    if best is None:
        return {"cpu": time.process_time() - c0, "error": f"no valid result up to T = {hi_T:.1f} s ({why})"}
    while hi_T - lo_T > 1e-3 * hi_T:
        mid = 0.5 * (lo_T + hi_T)
        found, _ = attempt(mid)
        if found is not None:
            hi_T, best = mid, found
        else:
            lo_T = mid
    cpu = time.process_time() - c0
    return {"cpu": cpu, "prep_cpu": prep, "solves": solves, "durations": best[0],
            "points": [p.tolist() for p in best[1]]}


def child(who: str, map_path: str) -> None:
    """Run one solve and print its JSON line (the parent reads the last line)."""
    if who in QUADPLAN:
        out = child_quadplan(who, map_path)
    elif who in GCS:
        out = child_gcs(who, map_path)
    else:
        out = child_fpp(map_path)
    print(json.dumps(out))


# ----------------------------------------------------------------------------------------------- the parent
def run_child(who: str, map_path: str, cap: float, memory_gb: float) -> dict:
    """One solve in a fresh process, capped at cap CPU seconds (RLIMIT_CPU: a busy machine does not make a solve
    run out of time) and memory_gb of address space (RLIMIT_AS); a wall guard of 10 x cap + 60 s backs them up."""
    import resource
    import signal

    def limits() -> None:
        resource.setrlimit(resource.RLIMIT_CPU, (int(cap) + 1, int(cap) + 10))
        resource.setrlimit(resource.RLIMIT_AS, (int(memory_gb * 2 ** 30),) * 2)

    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", who, map_path]
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=10 * cap + 60, preexec_fn=limits)
    except subprocess.TimeoutExpired:
        return {"error": f"out of time: no answer within {10 * cap + 60:g} s of wall time"}
    if out.returncode != 0:
        err = out.stderr.strip().splitlines() or [f"exit {out.returncode}"]
        if out.returncode in (-signal.SIGXCPU, -signal.SIGKILL) and not any("Error" in x for x in err[-3:]):
            return {"error": f"out of time: over the {cap:g} CPU s cap"}
        if any("MemoryError" in x or "bad_alloc" in x or "Cannot allocate" in x for x in err):
            return {"error": f"out of memory: over the {memory_gb:g} GB cap"}
        return {"error": err[-1][:160]}
    return json.loads(out.stdout.strip().splitlines()[-1])


def _dominators(point, qp_points) -> list[str]:
    return [q for q, (d, c) in qp_points.items() if d <= point[0] and c <= point[1]]


def report_map(m: str, runs: dict[str, list[dict]], verdicts: dict[str, list[Verdict | None]],
               saved: dict | None = None) -> dict:
    """Print the map's Pareto table; returns {system: row} for the JSON record. saved: this map's record from an
    earlier run's --json (--peers-from): its rows stand for the systems not run now, its T_lb where none of
    this run's results carries a certified one."""
    rows: dict[str, dict] = {}
    for s, rs in runs.items():
        ok = [(r, v) for r, v in zip(rs, verdicts[s], strict=True) if v is not None]
        bad = [r["error"] for r in rs if "error" in r]
        if not ok:
            rows[s] = {"state": bad[-1] if bad else "not run"}
            continue
        reasons = [x for r, v in ok for x in ([r["invalid"]] if "invalid" in r else []) + list(v.reasons)]
        durs = [v.duration for _, v in ok]
        row = {"duration": float(np.median(durs)), "duration_spread": float(max(durs) - min(durs)),
               "cpu": float(np.median([r["cpu"] for r, _ in ok])), "cpus": [r["cpu"] for r, _ in ok],
               "vmax": max(v.vmax for _, v in ok), "amax": max(v.amax for _, v in ok),
               "jumps": [max(v.jumps[k] for _, v in ok) for k in range(3)], "rounds": len(ok)}
        if "prep_cpu" in ok[0][0]:
            row["prep_cpu"] = float(np.median([r["prep_cpu"] for r, _ in ok]))
            row["solves"] = ok[0][0]["solves"]
        row["state"] = "INVALID: " + "; ".join(dict.fromkeys(reasons)) if reasons or bad else "valid"
        if bad and not reasons:
            row["state"] = f"{len(ok)} of {len(rs)} rounds answered; another: " + bad[-1]  # not a valid point
        rows[s] = row
    for s, row in (saved or {}).get("rows", {}).items():
        rows.setdefault(s, dict(row, saved=True))
    qd = [r for r in runs.get("quadplan default", []) if "path_length" in r]
    cert = [r["duration_lower_bound"] for rs in runs.values() for r in rs
            if r.get("duration_lower_bound") is not None]
    if cert:
        t_lb, label = float(min(cert)), "certified (quadplan's duration_lower_bound)"
    elif saved and "T_lb" in saved:
        t_lb, label = float(saved["T_lb"]), saved["T_lb_label"] + ", saved"
    elif qd:
        t_lb, label = rest_to_rest_time(qd[0]["path_length"]), "(boxes path length, not certified)"
    else:
        t_lb, label = float("nan"), "unknown"
    valid = {s: r for s, r in rows.items() if r["state"] == "valid"}
    qp_points = {s: (r["duration"], r["cpu"]) for s, r in valid.items() if s in QUADPLAN}
    print(f"\n### {m}: T_lb = {t_lb:.3f} s {label}\n")
    print("| system | duration s | CPU s (median) | duration / T_lb | Pareto | dominated by (quadplan, "
          "duration <= and CPU <=) |")
    print("|---|---:|---:|---:|:---:|---|")
    pts = {s: (r["duration"], r["cpu"]) for s, r in valid.items()}
    for s in sorted(valid, key=lambda x: valid[x]["duration"]):
        d, c = pts[s]
        front = not any(o != s and pts[o][0] <= d and pts[o][1] <= c and pts[o] != (d, c) for o in pts)
        dom = "" if s in QUADPLAN else (", ".join(_dominators((d, c), qp_points)) or "none")
        extra = f" (+{valid[s]['prep_cpu']:.2f} SafeSet, {valid[s]['solves']} solves)" if "prep_cpu" in valid[s] \
            else ""
        extra += " (saved)" if valid[s].get("saved") else ""
        print(f"| {s} | {d:.3f} | {c:.2f}{extra} | {d / t_lb:.3f} | {'yes' if front else ''} | {dom} |")
    for s, r in rows.items():
        if s in valid:
            continue
        if "duration" in r:
            print(f"| {s} | {r['duration']:.3f} | {r['cpu']:.2f} | {r['duration'] / t_lb:.3f} | | {r['state']} |")
        else:
            print(f"| {s} | - | - | - | | {r['state']} |")
    return {"T_lb": t_lb, "T_lb_label": label, "rows": rows}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps", default="map1.txt,map2.txt,map3.txt,map4.txt,forest.txt")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds (median CPU)")
    ap.add_argument("--cap", type=float, default=300.0, help="CPU seconds per solve before it counts as out of time")
    ap.add_argument("--memory", type=float, default=6.0, help="GB of address space per solve (out of memory above)")
    ap.add_argument("--systems", default=",".join(SYSTEMS), help="comma-separated subset of: " + ", ".join(SYSTEMS))
    ap.add_argument("--json", type=Path, help="write every round's numbers here")
    ap.add_argument("--peers-from", type=Path, metavar="FILE",
                    help="an earlier run's --json (e.g. benchmarks/peers_results.json): its peer rows are reused "
                         "and only the quadplan systems run (no Drake needed)")
    ap.add_argument("--child", nargs=2, metavar=("SYSTEM", "MAP"), help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        child(*a.child)
        return
    systems = [s.strip() for s in a.systems.split(",") if s.strip()]
    unknown = [s for s in systems if s not in SYSTEMS]
    if unknown:
        sys.exit(f"--systems: unknown {', '.join(map(repr, unknown))}; choose from {', '.join(SYSTEMS)}")
    if a.rounds < 1 or not a.cap > 0 or not a.memory > 0:
        sys.exit(f"--rounds {a.rounds} --cap {a.cap:g} --memory {a.memory:g}: each must be > 0")
    saved = {}
    if a.peers_from:
        try:
            saved = json.loads(a.peers_from.read_text())
        except (OSError, ValueError) as e:
            sys.exit(f"--peers-from {a.peers_from}: not readable as an earlier run's --json ({e}); give the file "
                     "peers.py --json wrote")
        saved = {m: {"T_lb": r["T_lb"], "T_lb_label": r["T_lb_label"],
                     "rows": {x: v for x, v in r["rows"].items() if x not in QUADPLAN}}
                 for m, r in saved.get("maps", saved).items()}
        systems = [s for s in systems if s in QUADPLAN]
    missing = []
    for mod in ("pydrake", "fastpathplanning"):
        try:
            __import__(mod)
        except ImportError:
            missing.append(mod)
    if missing and any(s not in QUADPLAN for s in systems):
        sys.exit(f"benchmarks/peers.py needs the peers extra ({', '.join(missing)} missing): "
                 "pip install -e '.[peers]'")
    record = {}
    for m in a.maps.split(","):
        path = ROOT / "maps" / m
        if not path.is_file():
            sys.exit(f"--maps: no map {path}")
        _, _, s, g, fs = _problem(str(path))
        runs: dict[str, list[dict]] = {x: [] for x in systems}
        verdicts: dict[str, list[Verdict | None]] = {x: [] for x in systems}
        for k in range(a.rounds):  # interleaved: each round runs every system once, each in a fresh process
            for x in systems:
                if (x in ONCE and k) or (runs[x] and "error" in runs[x][-1] and x not in QUADPLAN):
                    continue  # a peer that failed or ran out is not run again
                r = run_child(x, str(path), a.cap, a.memory)
                runs[x].append(r)
                verdicts[x].append(judge(r["durations"], r["points"], fs.lo, fs.hi, s, g) if "points" in r else None)
                v = verdicts[x][-1]
                print(f"{m} round {k + 1}: {x}: " + (f"{v.duration:.3f} s, CPU {r['cpu']:.2f} s, "
                      + ("valid" if v.valid and "invalid" not in r else "INVALID") if v else r.get("error", "?")),
                      file=sys.stderr, flush=True)
        if a.peers_from and m not in saved:
            print(f"--peers-from {a.peers_from}: no saved results for {m}; only quadplan's are shown",
                  file=sys.stderr)
        record[m] = report_map(m, runs, verdicts, saved.get(m))
        record[m]["runs"] = {x: [{k: v for k, v in r.items() if k not in ("points", "durations")} for r in rs]
                             for x, rs in runs.items()}
        if a.json:
            a.json.write_text(json.dumps(record, indent=1) + "\n")


if __name__ == "__main__":
    main()
