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
line search. It stops when F changes by less than `rtol` relatively, the gradient is flat, or after `max_resolves`
solves. 'min-time' repeats it with w x 10 (warm-started) until the total time changes by less than 1 %, so the
limits bind.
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
                       time_weight: float = DEFAULT_TIME_WEIGHT, min_time: bool = False, max_resolves: int = 40,
                       rtol: float = 1e-4, t_floor: float = 1e-2, backoff: float = 1e-3, rescale_steps: int = 3,
                       price: float = 3.0, minimize: int = 4) -> Allocation:
    """Durations (N,) s minimising F (module docstring) from the start T0 (N,) s.

    solve(T, penalty) re-solves the assembled slack model (conic.py) for durations T, pricing the squared
    slack of the limits at `penalty` (SI cost units), and returns its ConicSolution with the cost's gradient.
    J0 (SI cost units, > 0): the cost that normalises F (the corridor-only optimum at T0). The slack price is
    price x (1 + w) x J0. Before the quasi-Newton loop, `rescale_steps` local steps set each piece's duration so
    that its own limits just bind (T_i x its largest limit ratio, from the control points), a cheap warm start.
    The result's durations are scaled by (1 + the largest slack left) (1 + backoff), so that the limits hold
    strictly there for any back end. t_floor: no piece gets less than this (s); minimize: the derivative order
    of the cost (its curvature model)."""
    count = [0]
    timing = [0.0, 0.0]
    r = int(minimize)
    T = np.maximum(np.asarray(T0, float), t_floor)
    S0 = float(T.sum())
    w = float(time_weight)
    J0 = max(float(J0), 1e-12)

    def run(T, w):
        count[0] += 1
        sol = solve(T, price * (1.0 + w) * J0)
        timing[0] += sol.solve_time
        timing[1] += sol.model_time
        return sol

    sol = run(T, w)
    if sol.X is None:
        return Allocation(T, None, count[0], timing[0], timing[1], (), w, sol.status)
    for _ in range(rescale_steps):
        u = np.clip(sol.ratio, 0.5, 2.0)
        if np.all(np.abs(u - 1.0) < 0.02):
            break
        Tn = np.maximum(T * u, t_floor)
        sn = run(Tn, w)
        if sn.X is None:
            break
        T, sol = Tn, sn
    history: list[float] = []
    # min-time: stages at w, 10 w, 100 w, ... each with half of the budget left, until a stage gains < 1 %
    first = (max_resolves - count[0]) // 2 if min_time else max_resolves - count[0]
    T, sol, status, hist = _bfgs(lambda t: run(t, w), T, sol, J0, S0, w, first, rtol, t_floor, r)
    history += hist
    while min_time and count[0] < max_resolves and w < 1e8:
        before = float(T.sum())
        w *= 10.0
        left = max_resolves - count[0]
        T, sol, status, hist = _bfgs(lambda t, w=w: run(t, w), T, sol, J0, S0, w, max(left // 2, min(left, 8)),
                                     rtol, t_floor, r)
        history += hist
        if before - float(T.sum()) < 0.01 * before:
            break
    if status == "budget":
        status = f"stopped after {count[0]} re-solves (the budget)"
    left = float(sol.slack.max()) if sol.slack.size else 0.0
    T = T * (1.0 + left) * (1.0 + backoff)
    return Allocation(T, sol, count[0], timing[0], timing[1], tuple(history), w, status, left)


def _model_hessian(sol, J0, r):
    """A diagonal model of F's curvature in z = log T: each piece's cost scales as T_i^(1-2r), curvature
    (2r-1)^2 J_i / J0. (The slack's own curvature is left out: it holds for a piece moved alone, and made the
    first steps 100 x too short; BFGS learns the coupled directions.)"""
    h = (2 * r - 1) ** 2 * sol.piece_cost / J0
    return np.maximum(h, 1e-3 * max(float(h.max()), 1e-12))


def _bfgs(run, T, sol, J0, S0, w, budget, rtol, t_floor, r):
    """BFGS on z = log T from a diagonal curvature model, with Armijo backtracking."""

    def F(s, T):
        return s.cost / J0 + w * float(T.sum()) / S0

    def grad_z(s, T):
        return T * (s.grad / J0 + w / S0)

    z = np.log(T)
    zmin = np.log(t_floor)
    f, g = F(sol, T), grad_z(sol, T)
    H = np.diag(1.0 / _model_hessian(sol, J0, r))
    hist = [f]
    used = 0
    status = "converged"
    fresh = True  # H is the diagonal model (not yet updated)
    while used < budget:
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
            alpha *= 0.5
        if not accepted:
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
        if rel < rtol or np.max(np.abs(g)) < 1e-8:
            break
    else:
        status = "budget"
    return T, sol, status, hist
