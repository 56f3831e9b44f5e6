"""Time allocation as an optimisation over the piece durations (Richter et al. 2013; GCOPTER / MINCO).

    minimise_T   F(T) = J*(T) / J0 + w * sum(T) / S0,    J*(T) = min_x { cost(x; T) : corridor, continuity,
                                                                          ||v|| <= vmax, ||a|| <= amax }

J*(T) is the optimal derivative cost of the (already assembled) QP for durations T, with the corridor and the
Euclidean speed / acceleration limits as hard constraints on the Bernstein control points, so every iterate
is a trajectory that stays in its boxes and within its limits at every t. J0 and S0 are the cost and total
time of the feasible start, so the time weight w is dimensionless: w = 1 trades one per cent of cost for one
per cent of total time. The gradient dJ*/dT comes from the solution's duals (conic.py, envelope theorem).

The inner problem prices a relative slack of each piece's limits (an exact penalty, conic.py), so it is
feasible and J* is finite for every T: no trial is lost to an infeasible QP and the gradient always exists.
The outer loop is a trust-region Newton method on z = log T (durations stay positive, steps are relative) with
the curvature of J* from the KKT sensitivity (conic.py), smoothed over the limits about to bind. It stops when
the Newton decrement or F's fall over 3 steps is below `rtol` (relative) or the projected gradient is flat;
`max_resolves` solves is only a guard (the status then says how far from converged). A weight above the
default is reached by continuation (x10 stages, each kept only if it does not lengthen the trajectory);
'min-time' goes on with w x 10 until a stage gains < 0.01 % of the duration (the limits bind) or its continuation
has used half again the solves of its first stage (min_time_share: issue 38 asked min-time for at most 1.5 x the
default's CPU; run to the end it took 1.5-5.7 x for the last 0.1-1 % of the duration).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from threadpoolctl import threadpool_limits

from ..status import AllocationStatus

if TYPE_CHECKING:
    from .conic import ConicSolution

ALLOCATIONS = ("optimised", "min-time", "scaled")
DEFAULT_TIME_WEIGHT = 2000.0


@dataclass(frozen=True, eq=False)
class Allocation:
    """The optimised durations T (N,) s, the last slack-model solution, the number of QP re-solves, their total
    solver and loading time (s), the objective F per accepted iterate, the final weight, how it ended, and the
    largest relative slack of the limits left at the optimum (taken out by scaling T)."""

    durations: np.ndarray
    solution: ConicSolution | None
    resolves: int
    solve_time: float
    model_time: float
    history: tuple[float, ...] = field(default=())
    weight: float = DEFAULT_TIME_WEIGHT
    status: str = "converged"
    slack: float = 0.0
    limit_parts: tuple[int, ...] | None = None  # per piece, the sub-intervals whose control points carry the limits

    @property
    def ok(self) -> bool:
        """True when a feasible allocation (and its trajectory) was found."""
        return self.solution is not None and self.solution.X is not None


# one BLAS thread: the loop's dense algebra (N x N eigen-decompositions, the curvature's N right-hand sides) is
# small, and OpenBLAS's threads doubled its CPU for no wall time (the forest: 2.99 s CPU for 1.62 s wall; one
# thread 1.13 s CPU, 2.22 s wall against 4.73 s on a loaded machine)
@threadpool_limits.wrap(limits=1, user_api="blas")
def optimise_durations(solve: Callable[[np.ndarray, float], ConicSolution], T0: np.ndarray, J0: float, *,
                       time_weight: float = DEFAULT_TIME_WEIGHT, min_time: bool = False, max_resolves: int = 150,
                       rtol: float = 1e-2, gtol: float = 1e-5, t_floor: float = 1e-2, backoff: float = 1e-3,
                       rescale_steps: int = 3, price: float = 3.0,
                       j_floor: float = 0.0, refine: Callable[[ConicSolution], bool] | None = None,
                       refine_rounds: int = 2, refine_rtol: float = 1e-3, stage_factor: float = 10.0,
                       min_time_gain: float = 1e-4, min_time_share: float | None = None,
                       start: np.ndarray | None = None) -> Allocation:
    """Durations (N,) s minimising F (module docstring) from the start T0 (N,) s.

    solve(T, penalty) re-solves the assembled slack model (conic.py) for durations T, pricing the squared
    slack of the limits at `penalty` (SI cost units), and returns its ConicSolution with the cost's gradient.
    J0 (SI cost units): the cost that normalises F (the corridor-only optimum at T0), never below j_floor (a
    cost of the limits' own scale: a zero-snap spline that fits its corridor has J0 ~ 1e-22, and a price
    proportional to it let the slack stretch every piece x17). The slack price is price x (1 + w) x J0.
    Before the Newton loop, `rescale_steps` local steps set each piece's duration so that its own limits
    just bind (T_i x its largest limit ratio, from the control points), a cheap warm start; start (N,) s: where
    the iterations begin (None: T0, which normalises F whatever the start).

    refine(sol) -> bool: called once the loop (and the continuation) has converged; it may switch solve's model
    to a tighter formulation of the limits (one whose feasible set contains the last one's) and says whether it
    did; the Newton loop then goes on there (to refine_rtol), up to refine_rounds times, each round kept only if it
    does not lengthen the trajectory.

    Continuation: a weight above the default is reached through the default's optimum and steps of x10
    (200, 2000, ..., w), each stage warm-started from the last and kept only if it is not longer, so a larger
    weight never gives a longer trajectory; 'min-time' goes on x stage_factor until a stage gains < min_time_gain
    of the duration or, with min_time_share, its stages past the first have used that share of the solves the
    first one took (the stage running then is kept if it is not longer, and the status says so).
    Each stage stops when the Newton decrement is below rtol / 10 of F, or F falls by less than rtol (relative)
    over its last 3 steps, or the projected gradient (in log T, the floor's active bounds taken out) is below
    gtol; max_resolves is a guard, and when it stops the loop the status says so, with the last Newton
    decrement and the projected gradient (how far from converged).
    The result's durations are scaled by (1 + the largest slack left) (1 + backoff), so that the limits hold
    strictly there for any back end. t_floor: no piece gets less than this (s)."""
    T = np.maximum(np.asarray(T0, float), t_floor)
    S0 = float(T.sum())
    if start is not None:
        T = np.maximum(np.asarray(start, float), t_floor)
    w_goal = float(time_weight)
    J0 = max(float(J0), float(j_floor), 1e-300)
    runs = _Runs(solve, price, J0)

    cap = max_resolves  # min-time's continuation: lowered once the first stage is done (min_time_share)

    def newton(T, sol, w, tol):  # one Newton stage at weight w, within what is left of the budget
        return _newton(lambda t: runs(t, w), T, sol, J0, S0, w, cap - runs.count, tol, gtol, t_floor)

    w = min(w_goal, DEFAULT_TIME_WEIGHT)
    sol = runs(T, w)
    if sol.X is None:
        return Allocation(T, None, runs.count, runs.solve_time, runs.model_time, (), w, sol.status)
    T, sol = _rescale(runs, T, sol, w, rescale_steps, max_resolves, t_floor)
    T, sol, info = newton(T, sol, w, rtol)
    history = list(info["history"])
    stages = 1
    capped = False
    while (w < w_goal or min_time) and w < 1e8:
        if min_time and w >= w_goal and min_time_share is not None and cap == max_resolves:
            cap = min(max_resolves, int(np.ceil(runs.count * (1.0 + min_time_share))))
        if runs.count >= cap:
            capped = cap < max_resolves
            break
        w_next = min(w * 10.0, w_goal) if w < w_goal else w * stage_factor
        s0 = runs(T, w_next)  # the start again at this stage's slack price (F's cost term includes it)
        if s0.X is None:
            break
        Tn, sn, info_n = newton(T, s0, w_next, rtol)
        history += info_n["history"]
        stages += 1
        gain = _final(T, sol) - _final(Tn, sn)
        w = w_next
        capped = cap < max_resolves and info_n["status"] == AllocationStatus.BUDGET
        if capped:  # min-time's share spent in this stage: it is kept if it gained, and said as its own status
            info_n = {**info_n, "status": info["status"]}
        if gain >= 0:  # a stage that would lengthen the trajectory is not taken (monotone in the weight)
            T, sol, info = Tn, sn, info_n
        else:
            info = {**info_n, "status": info["status"]}
        if capped:
            break
        if min_time and w >= w_goal and gain < min_time_gain * _final(T, sol):
            break
    # a tighter formulation of the limits where they bind (refine: switches solve's model and says whether it
    # changed; its feasible set contains the last one's, so T stays feasible), then the Newton loop again there,
    # to refine_rtol: from a near-optimal start F creeps down ~1e-4 a step (map2: 27 more solves at 1e-4, 10 at
    # 1e-3, and 0.06 % shorter)
    rounds = 0
    while refine is not None and rounds < refine_rounds and runs.count < cap and refine(sol):
        rounds += 1
        s0 = runs(T, w)
        if s0.X is None:
            break
        Tn, sn, info_n = newton(T, s0, w, refine_rtol)
        history += info_n["history"]
        if _final(Tn, sn) <= _final(T, sol):
            T, sol, info = Tn, sn, {**info_n, "status": info_n["status"] if info_n["status"] == AllocationStatus.BUDGET
                                    else info["status"]}
    status = _status(info, runs.count, stages, w, rounds, rtol, gtol)
    if capped:
        status += f"; min-time's continuation stopped at its share of solves ({min_time_share:g} x the first stage's)"
    left = float(sol.slack.max()) if sol.slack.size else 0.0
    T = T * (1.0 + left) * (1.0 + backoff)
    return Allocation(T, sol, runs.count, runs.solve_time, runs.model_time, tuple(history), w, status, left)


def path_trapezoid_times(waypoints: np.ndarray, vmax: float, amax: float) -> np.ndarray:
    """Per piece (N,), the time (s) a rest-to-rest trapezoid (or triangle) profile along the whole polyline takes
    over it: speed up at amax to vmax, cruise, slow down to rest at the end. The allocation's start: each piece
    at a speed it could have without its corners (the per-segment trapezoid, which stops at every waypoint, is
    the normalising T0; map2's 43.8 s against 15.4 s allocated). Over 2-4 fewer solves on maps 1-4."""
    L = np.linalg.norm(np.diff(np.asarray(waypoints, float), axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(L)])
    total = float(s[-1])
    d = min(vmax * vmax / (2.0 * amax), total / 2.0)  # the distance to speed up (and to slow down)
    top = float(np.sqrt(2.0 * amax * d))  # the profile's top speed
    up = np.sqrt(2.0 * np.minimum(s, d) / amax)
    cruise = np.clip(s - d, 0.0, total - 2.0 * d) / max(top, 1e-12)
    r = np.clip(s - (total - d), 0.0, d)
    down = (top - np.sqrt(np.maximum(top * top - 2.0 * amax * r, 0.0))) / amax
    return np.maximum(np.diff(up + cruise + down), 1e-3)


class _Runs:
    """The allocation's solves: solve(T, penalty) at a weight's slack price (price x (1 + w) x J0), counted, with
    their solver and loading times (s) summed."""

    def __init__(self, solve: Callable[[np.ndarray, float], ConicSolution], price: float, J0: float):
        self.solve, self.price, self.J0 = solve, price, J0
        self.count, self.solve_time, self.model_time = 0, 0.0, 0.0

    def __call__(self, T: np.ndarray, w: float) -> ConicSolution:
        self.count += 1
        sol = self.solve(T, self.price * (1.0 + w) * self.J0)
        self.solve_time += sol.solve_time
        self.model_time += sol.model_time
        return sol


def _rescale(runs: _Runs, T: np.ndarray, sol: ConicSolution, w: float, steps: int, max_resolves: int,
             t_floor: float) -> tuple[np.ndarray, ConicSolution]:
    """The warm start: up to `steps` local steps setting each piece's duration (s) so that its own limits just
    bind (T_i x its largest limit ratio, clipped to [0.5, 2]); stops when every ratio is within 2 % of 1."""
    for _ in range(steps):
        if runs.count >= max_resolves:
            break
        u = np.clip(sol.ratio, 0.5, 2.0)
        if np.all(np.abs(u - 1.0) < 0.02):
            break
        Tn = np.maximum(T * u, t_floor)
        sn = runs(Tn, w)
        if sn.X is None:
            break
        T, sol = Tn, sn
    return T, sol


def _final(T: np.ndarray, sol: ConicSolution) -> float:
    """The duration (s) the allocation would hand on at T (the slack taken out by scaling)."""
    return float(T.sum()) * (1.0 + (float(sol.slack.max()) if sol.slack.size else 0.0))


def _status(info: dict, count: int, stages: int, w: float, rounds: int, rtol: float, gtol: float) -> str:
    """How the allocation ended, in words: the last stage's status, the budget's note (how far from converged),
    the continuation's weight and stages, the limits' refinement rounds."""
    status = info["status"]
    if status == AllocationStatus.BUDGET:
        fell = "no step taken yet" if not np.isfinite(info["decrease"]) else \
            f"the Newton decrement {info['decrease']:.1e} of F"
        status = (f"stopped after {count} re-solves (the budget), not converged: {fell}, projected gradient "
                  f"{info['pgrad']:.1e} (tolerances {rtol:g}, {gtol:g})")
    elif stages > 1:
        status = f"{status} (weight {w:g} by continuation, {stages} stages)"
    if rounds:
        status = f"{status}; limits refined where they bind ({rounds} round{'s' if rounds > 1 else ''})"
    return status


def _model_hessian(sol, J0):
    """A diagonal model of F's curvature in z = log T, for a solution whose exact curvature is not to be had: the
    part of each piece's cost J_ip that scales as T_i^p has curvature p^2 J_ip / J0 (a derivative r: p = 1-2r)."""
    h = sum(p ** 2 * c for p, c in sol.power_cost) / J0
    return np.diag(np.maximum(h, 1e-3 * max(float(h.max()), 1e-12)))


def _accuracy(sol, J0):
    """How well a solve knows its F (relative to J0): |cost - its dual bound| / J0 (0 when it has no bound)."""
    b = sol.bound
    return abs(sol.cost - b) / J0 if b is not None and np.isfinite(b) else 0.0


def _tr_step(H, g, radius):
    """The step p minimising g'p + 1/2 p'Hp within ||p|| <= radius (the trust-region subproblem, by the
    eigen-decomposition of H and a bisection on the shift; the hard case is left to the shift's floor)."""
    lam, V = np.linalg.eigh(H)
    c = V.T @ g
    lo = max(0.0, -float(lam.min())) + 1e-12 * max(float(np.abs(lam).max()), 1e-300)

    def step(shift):
        return -V @ (c / (lam + shift))

    p = step(lo)
    if np.linalg.norm(p) <= radius:
        return p
    hi = lo + max(float(np.linalg.norm(g)) / radius, 1e-300)
    while np.linalg.norm(step(hi)) > radius:
        hi *= 2.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if np.linalg.norm(step(mid)) > radius:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-6 * hi:
            break
    return step(hi)


def _newton(run, T, sol, J0, S0, w, budget, rtol, gtol, t_floor, radius=0.5):
    """A trust-region Newton method on z = log T with the exact curvature of J* (ConicSolution.curvature: the
    KKT sensitivity, one sparse factorisation per accepted iterate). J* is not convex in log T and its curvature
    changes where a limit starts to bind, so the step is the model's minimiser within a radius (in log T) that
    grows after a step the model predicted well and shrinks after one it did not. It stops when the Newton
    decrement is below rtol / 10 of F, when F fell by less than rtol over the last 3 steps, or when the
    projected gradient is flat. Returns T, the solution and {status: converged / trust region: no further
    decrease / budget, history of F, decrease: the last Newton decrement (or 3-step fall), relative, pgrad: the
    projected gradient's largest entry}."""

    def F(s, T):
        return s.cost / J0 + w * float(T.sum()) / S0

    def grad_z(s, T):
        return T * (s.grad / J0 + w / S0)

    z = np.log(T)
    zmin = np.log(t_floor)
    f, g = F(sol, T), grad_z(sol, T)
    hist = [f]
    used = 0
    status = "converged"
    rel = float("inf")
    H = None
    while True:
        held = (z <= zmin + 1e-12) & (g > 0)  # a piece at the floor that would shrink further is held there
        free = ~held
        pg = float(np.max(np.abs(np.where(held, 0.0, g)), initial=0.0))
        if pg < gtol:
            break
        if H is None:
            C = sol.curvature()
            H = (C / J0 if C is not None else _model_hessian(sol, J0)) + np.diag(w * T / S0)
        Hf, gf = H[np.ix_(free, free)], g[free]
        lam, V = np.linalg.eigh(Hf)
        lam = np.maximum(np.abs(lam), 1e-6 * max(float(np.abs(lam).max()), 1e-300))
        rel = 0.5 * float(((V.T @ gf) ** 2 / lam).sum()) / max(abs(f), 1e-300)  # the Newton decrement, relative
        if rel < 0.1 * rtol:
            break
        p = np.zeros_like(z)
        p[free] = _tr_step(Hf, gf, radius)
        zt = np.maximum(z + p, zmin)
        p = zt - z
        pred = -(float(g @ p) + 0.5 * float(p @ H @ p))
        if used >= budget:
            status = AllocationStatus.BUDGET
            break
        Tt = np.exp(zt)
        st = run(Tt)
        used += 1
        ft = F(st, Tt) if st.X is not None and st.grad is not None else float("inf")
        ratio = (f - ft) / pred
        if ratio < 0.25:
            radius = 0.25 * float(np.linalg.norm(p))
        elif ratio > 0.75 and np.linalg.norm(p) > 0.9 * radius:
            radius *= 2.0
        if not ratio > 1e-4:
            # F is known to |cost - dual bound| / J0 (the solve's own accuracy: an answer Clarabel calls almost
            # solved is off by up to 0.5 % on the city); a step that predicts less than that cannot be told
            # from noise, and neither can a radius below 1e-6
            noise = _accuracy(sol, J0) + (_accuracy(st, J0) if np.isfinite(ft) else 0.0)
            if radius < 1e-6 or pred < noise:
                status = "trust region: no further decrease (F flat to the solver's tolerance)"
                break
            continue
        z, f, g, sol, T = zt, ft, grad_z(st, Tt), st, Tt
        H = None
        hist.append(f)
        fell = (hist[max(0, len(hist) - 4)] - f) / max(abs(f), 1e-300)  # over the last 3 steps
        if len(hist) > 3 and fell < rtol:
            rel = fell
            break
    pg = float(np.max(np.abs(np.where((z <= zmin + 1e-12) & (g > 0), 0.0, g)), initial=0.0))
    return T, sol, {"status": status, "history": hist, "decrease": rel, "pgrad": pg}
