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
The outer loop is BFGS on z = log T (durations stay positive, steps are relative) with an Armijo backtracking
line search. It stops when F falls by less than `rtol` relatively over 3 steps or the projected gradient is flat;
`max_resolves` solves is only a guard (the status then says how far from converged). A weight above the
default is reached by continuation (x10 stages, each kept only if it does not lengthen the trajectory);
'min-time' goes on with w x 10 until a stage gains < 0.1 % of the duration, so the limits bind.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .conic import ConicSolution

ALLOCATIONS = ("optimised", "min-time", "scaled")
DEFAULT_TIME_WEIGHT = 50.0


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

    @property
    def ok(self) -> bool:
        """True when a feasible allocation (and its trajectory) was found."""
        return self.solution is not None and self.solution.X is not None


def optimise_durations(solve: Callable[[np.ndarray, float], ConicSolution], T0: np.ndarray, J0: float, *,
                       time_weight: float = DEFAULT_TIME_WEIGHT, min_time: bool = False, max_resolves: int = 150,
                       rtol: float = 1e-4, gtol: float = 1e-5, t_floor: float = 1e-2, backoff: float = 1e-3,
                       rescale_steps: int = 3, price: float = 3.0, minimize: int = 4,
                       j_floor: float = 0.0) -> Allocation:
    """Durations (N,) s minimising F (module docstring) from the start T0 (N,) s.

    solve(T, penalty) re-solves the assembled slack model (conic.py) for durations T, pricing the squared
    slack of the limits at `penalty` (SI cost units), and returns its ConicSolution with the cost's gradient.
    J0 (SI cost units): the cost that normalises F (the corridor-only optimum at T0), never below j_floor (a
    cost of the limits' own scale: a zero-snap spline that fits its corridor has J0 ~ 1e-22, and a price
    proportional to it let the slack stretch every piece x17). The slack price is price x (1 + w) x J0.
    Before the quasi-Newton loop, `rescale_steps` local steps set each piece's duration so that its own limits
    just bind (T_i x its largest limit ratio, from the control points), a cheap warm start.

    Continuation: a weight above the default is reached through the default's optimum and steps of x10
    (50, 500, ..., w), each stage warm-started from the last and kept only if it is not longer, so a larger
    weight never gives a longer trajectory; 'min-time' goes on x10 until a stage gains < 0.1 % of the duration.
    Each stage stops when F falls by less than rtol (relative) over its last 3 steps, or the projected gradient
    (in log T, the floor's active bounds taken out) is below gtol; max_resolves is a guard, and when it stops
    the loop the status says so, with the last decrease and the projected gradient (how far from converged).
    The result's durations are scaled by (1 + the largest slack left) (1 + backoff), so that the limits hold
    strictly there for any back end. t_floor: no piece gets less than this (s); minimize: the derivative order
    of the cost (its curvature model)."""
    count = [0]
    timing = [0.0, 0.0]
    r = int(minimize)
    T = np.maximum(np.asarray(T0, float), t_floor)
    S0 = float(T.sum())
    w_goal = float(time_weight)
    J0 = max(float(J0), float(j_floor), 1e-300)

    def run(T, w):
        count[0] += 1
        sol = solve(T, price * (1.0 + w) * J0)
        timing[0] += sol.solve_time
        timing[1] += sol.model_time
        return sol

    w = min(w_goal, DEFAULT_TIME_WEIGHT)
    sol = run(T, w)
    if sol.X is None:
        return Allocation(T, None, count[0], timing[0], timing[1], (), w, sol.status)
    for _ in range(rescale_steps):
        if count[0] >= max_resolves:
            break
        u = np.clip(sol.ratio, 0.5, 2.0)
        if np.all(np.abs(u - 1.0) < 0.02):
            break
        Tn = np.maximum(T * u, t_floor)
        sn = run(Tn, w)
        if sn.X is None:
            break
        T, sol = Tn, sn

    def final(T, sol):  # the duration the allocation would hand on (slack taken out by scaling)
        return float(T.sum()) * (1.0 + (float(sol.slack.max()) if sol.slack.size else 0.0))

    history: list[float] = []
    T, sol, info = _bfgs(lambda t: run(t, w), T, sol, J0, S0, w, max_resolves - count[0], rtol, gtol, t_floor, r)
    history += info["history"]
    stages = 1
    while count[0] < max_resolves and (w < w_goal or min_time) and w < 1e8:
        w_next = min(w * 10.0, w_goal) if w < w_goal else w * 10.0
        s0 = run(T, w_next)  # the start again at this stage's slack price (F's cost term includes it)
        if s0.X is None:
            break
        Tn, sn, info_n = _bfgs(lambda t, w=w_next: run(t, w), T, s0, J0, S0, w_next, max_resolves - count[0],
                               rtol, gtol, t_floor, r)
        history += info_n["history"]
        stages += 1
        gain = final(T, sol) - final(Tn, sn)
        w = w_next
        if gain >= 0:  # a stage that would lengthen the trajectory is not taken (monotone in the weight)
            T, sol, info = Tn, sn, info_n
        else:
            info = {**info_n, "status": info["status"]}
        if min_time and w >= w_goal and gain < 1e-3 * final(T, sol):
            break
    status = info["status"]
    if status == "budget":
        fell = "no step taken yet" if not np.isfinite(info["decrease"]) else \
            f"F fell {info['decrease']:.1e} (relative) over its last 3 steps"
        status = (f"stopped after {count[0]} re-solves (the budget), not converged: {fell}, projected gradient "
                  f"{info['pgrad']:.1e} (tolerances {rtol:g}, {gtol:g})")
    elif stages > 1:
        status = f"{status} (weight {w:g} by continuation, {stages} stages)"
    left = float(sol.slack.max()) if sol.slack.size else 0.0
    T = T * (1.0 + left) * (1.0 + backoff)
    return Allocation(T, sol, count[0], timing[0], timing[1], tuple(history), w, status, left)


def _model_hessian(sol, J0, r):
    """A diagonal model of F's curvature in z = log T: each piece's cost scales as T_i^(1-2r), curvature
    (2r-1)^2 J_i / J0. (The slack's own curvature is left out: it holds for a piece moved alone, and made the
    first steps 100 x too short; BFGS learns the coupled directions.)"""
    h = (2 * r - 1) ** 2 * sol.piece_cost / J0
    return np.maximum(h, 1e-3 * max(float(h.max()), 1e-12))


def _bfgs(run, T, sol, J0, S0, w, budget, rtol, gtol, t_floor, r):
    """BFGS on z = log T from a diagonal curvature model, with Armijo backtracking. Returns T, the solution and
    {status: converged / line search: no further decrease / budget, history of F, decrease: F's relative
    decrease over the last 3 steps, pgrad: the projected gradient's largest entry}."""

    def F(s, T):
        return s.cost / J0 + w * float(T.sum()) / S0

    def grad_z(s, T):
        return T * (s.grad / J0 + w / S0)

    z = np.log(T)
    zmin = np.log(t_floor)

    def projected(g, z):  # a piece at the floor that would shrink further is held there
        return np.where((z <= zmin + 1e-12) & (g > 0), 0.0, g)

    f, g = F(sol, T), grad_z(sol, T)
    H = np.diag(1.0 / _model_hessian(sol, J0, r))
    hist = [f]
    used = 0
    status = "converged"
    fresh = True  # H is the diagonal model (not yet updated)
    rel = float("inf")
    while True:
        pg = float(np.max(np.abs(projected(g, z)), initial=0.0))
        if pg < gtol:
            break
        if used >= budget:
            status = "budget"
            break
        p = -H @ g
        if not np.all(np.isfinite(p)) or g @ p >= 0:  # not a descent direction: restart from steepest descent
            H = np.diag(1.0 / _model_hessian(sol, J0, r))
            p = -H @ g
        big = np.max(np.abs(p))
        if big > 0.3:  # at most a factor e^0.3 per piece and step
            p *= 0.3 / big
        alpha, accepted = 1.0, False
        for _ in range(8):
            if used >= budget:
                break
            zt = np.maximum(z + alpha * p, zmin)
            Tt = np.exp(zt)
            st = run(Tt)
            used += 1
            if st.X is not None and st.grad is not None:
                ft = F(st, Tt)
                if ft <= f + 1e-4 * float(g @ (zt - z)):  # Armijo on the step actually taken
                    accepted = True
                    break
                # the minimum of the quadratic through f, the slope and this trial, kept in [0.1, 0.5] alpha
                # (a step of 1 overshoots ~10x where the slack's curvature dominates: halving wasted 3 solves)
                slope = float(g @ (zt - z)) / alpha
                curv = 2.0 * (ft - f - slope * alpha) / alpha ** 2
                alpha = float(np.clip(-slope / curv, 0.1 * alpha, 0.5 * alpha)) if curv > 0 else 0.5 * alpha
                continue
            alpha *= 0.5
        if not accepted:
            if used >= budget:
                status = "budget"
                break
            if fresh:  # the model's own step failed too: as far as this loop goes
                status = "line search: no further decrease"
                break
            H = np.diag(1.0 / _model_hessian(sol, J0, r))  # a stale quasi-Newton matrix: restart from the model
            fresh = True
            continue
        fresh = False
        gt = grad_z(st, Tt)
        s_, y_ = zt - z, gt - g
        sy = float(s_ @ y_)
        if sy > 1e-12:
            rho = 1.0 / sy
            I = np.eye(len(z))
            H = (I - rho * np.outer(s_, y_)) @ H @ (I - rho * np.outer(y_, s_)) + rho * np.outer(s_, s_)
        rel = (hist[max(0, len(hist) - 3)] - ft) / max(abs(ft), 1e-300)  # decrease over the last 3 steps
        z, f, g, sol, T = zt, ft, gt, st, Tt
        hist.append(f)
        if rel < rtol:
            break
    pg = float(np.max(np.abs(projected(g, z)), initial=0.0))
    return T, sol, {"status": status, "history": hist, "decrease": rel, "pgrad": pg}
