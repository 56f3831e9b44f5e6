"""The founding report's RRT* (its Algorithm 1), in numpy, as the baseline every OMPL planner is compared to.

Each iteration: sample (the goal with probability goal_bias), find the nearest vertex, steer towards the
sample by at most step_size, keep the new vertex if the edge is collision-free, choose the cheapest parent
among the vertices within `radius`, then rewire those neighbours through the new vertex when that is
cheaper. The goal is connected when a vertex within goal_radius sees it. Same exact checks as OMPL's runs.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from ..world.geometry import ExactChecker, segment_free
from .contract import Param, PlannerInfo, PlannerOutput, PlanTask, cut_budget_note


def solve_report_rrtstar(checker: ExactChecker, start: np.ndarray, goal: np.ndarray, params: dict, *,
                         time_limit: float | None, iterations: int | None, seed: int | None,
                         want_tree: bool = False, box_draws=None) -> PlannerOutput:
    """Run the report's RRT* from start to goal (m); a PlannerOutput as every planner. box_draws (a
    samplers.BoxSampling, for sampler=boxes): samples come from the free-space boxes instead of uniformly
    from the bounds."""
    step = float(params["step_size"])
    bias = float(params["goal_bias"])
    radius = float(params["radius"])
    goal_radius = float(params["goal_radius"])
    rng = np.random.default_rng(seed)
    F, I = checker.F, checker.I
    lo, hi = checker.free_lo, checker.free_hi
    cap = 4096
    V = np.empty((cap, 3))
    parent = np.full(cap, -1, dtype=np.int64)
    cost = np.full(cap, math.inf)
    V[0], cost[0], n = start, 0.0, 1
    children: list[list[int]] = [[]]
    goal_parent, best = -1, math.inf
    history: list[tuple[float, float]] = []
    edges = 0
    draws = 0
    it = 0
    limit_t = math.inf if time_limit is None else float(time_limit)
    limit_i = math.inf if iterations is None else int(iterations)
    t0 = time.perf_counter()

    def free(a, b) -> bool:
        nonlocal edges
        edges += 1
        return segment_free(a[0], a[1], a[2], b[0], b[1], b[2], F, I)

    while it < limit_i and time.perf_counter() - t0 < limit_t:
        it += 1
        if rng.random() < bias:
            x = goal
        elif box_draws is not None:
            draws += 1
            u = rng.random(5)
            x = np.array(box_draws.draw(u[0], u[1], (u[2], u[3], u[4])))
        else:
            x = rng.uniform(lo, hi)
        d = np.linalg.norm(V[:n] - x, axis=1)
        near_i = int(np.argmin(d))
        if d[near_i] == 0.0:
            continue
        new = x if d[near_i] <= step else V[near_i] + (x - V[near_i]) * (step / d[near_i])
        if not free(V[near_i], new):
            continue
        dn = np.linalg.norm(V[:n] - new, axis=1)
        near = np.flatnonzero(dn <= radius)
        # choose the best parent
        order = near[np.argsort(cost[near] + dn[near])]
        par, c_new = near_i, cost[near_i] + float(np.linalg.norm(new - V[near_i]))
        for j in order:
            cj = cost[j] + dn[j]
            if cj >= c_new:
                break
            if free(V[j], new):
                par, c_new = int(j), float(cj)
                break
        if n == cap:
            cap *= 2
            V = np.resize(V, (cap, 3))
            parent = np.concatenate([parent, np.full(cap - len(parent), -1, dtype=np.int64)])
            cost = np.concatenate([cost, np.full(cap - len(cost), math.inf)])
        k = n
        V[k], parent[k], cost[k] = new, par, c_new
        children.append([])
        children[par].append(k)
        n += 1
        # rewire
        for j in near:
            cj = c_new + dn[j]
            if cj < cost[j] - 1e-12 and j != par and free(new, V[j]):
                delta = cost[j] - cj
                children[int(parent[j])].remove(int(j))
                parent[j] = k
                children[k].append(int(j))
                _lower_subtree(int(j), delta, children, cost)
        # connect the goal
        dg = float(np.linalg.norm(goal - new))
        if dg <= goal_radius and c_new + dg < best and free(new, goal):
            goal_parent = k
        if goal_parent >= 0:
            c = cost[goal_parent] + float(np.linalg.norm(goal - V[goal_parent]))
            if c < best - 1e-12:
                best = c
                history.append((time.perf_counter() - t0, best))
    elapsed = time.perf_counter() - t0
    raw = np.zeros((0, 3))
    status = "timeout"
    if goal_parent >= 0:
        chain = [goal]
        j = goal_parent
        while j >= 0:
            chain.append(V[j])
            j = parent[j]
        raw = np.array(chain[::-1])
        status = "exact solution"
        if history:
            history.append((elapsed, best))
    tree_v = tree_e = None
    if want_tree:
        tree_v = V[:n].copy()
        child = np.flatnonzero(parent[:n] >= 0)
        tree_e = np.stack([parent[child], child], axis=1)
    return PlannerOutput(status=status, raw=raw, time=elapsed, iterations=it, cost=best, history=history,
                         edge_checks=edges, samples=draws, seeded=seed is not None, tree_vertices=tree_v,
                         tree_edges=tree_e)


def solve_task(task: PlanTask) -> PlannerOutput:
    """The registry's solve for report-rrtstar (contract.PlannerInfo.solve)."""
    out = solve_report_rrtstar(task.checker, task.start, task.goal, task.params, time_limit=task.seconds_left(),
                               iterations=task.iterations, seed=task.seed, want_tree=task.want_tree,
                               box_draws=task.box_draws)
    if task.iterations is not None and task.time_limit is not None and out.iterations < task.iterations:
        out = replace(out, notes=out.notes + (cut_budget_note(task.name, task.time_limit, out.iterations,
                                                               task.iterations),))
    return out


def _lower_subtree(root: int, delta: float, children: list[list[int]], cost: np.ndarray) -> None:
    """Propagate a cost decrease of `delta` to every descendant of `root` (root included)."""
    stack = [root]
    while stack:
        j = stack.pop()
        cost[j] -= delta
        stack.extend(children[j])


DEFAULTS = {"step_size": 1.0, "goal_bias": 0.1, "radius": 2.5, "goal_radius": 1.0}  # m, a probability, m, m
PLANNER = PlannerInfo(
    "report-rrtstar", solve_task, {k: Param(k, "", float, v) for k, v in DEFAULTS.items()}, spaces=("r3",),
    objectives=("length",), goal_tolerance=False, box_sampling=True,
    summary="the founding report's RRT* (numpy), for comparison")
