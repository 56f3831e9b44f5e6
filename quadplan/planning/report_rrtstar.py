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
from .contract import PlannerOutput, PlanTask, cut_budget_note
from .report_rrtstar_planner import DEFAULTS, PLANNER  # noqa: F401  (the record: there, importable here as before)


class _Tree:
    """The report's RRT* tree as it grows: vertices V (cap, 3) m (the first n used), parent index (-1: the
    root), cost to come (m) and each vertex's children; edges counts the segment checks made (free)."""

    __slots__ = ("V", "parent", "cost", "children", "n", "edges", "F", "I")

    def __init__(self, start: np.ndarray, F, I, cap: int = 4096):
        self.V = np.empty((cap, 3))
        self.parent = np.full(cap, -1, dtype=np.int64)
        self.cost = np.full(cap, math.inf)
        self.V[0], self.cost[0], self.n = start, 0.0, 1
        self.children: list[list[int]] = [[]]
        self.edges = 0
        self.F, self.I = F, I

    def free(self, a, b) -> bool:
        """The exact segment check, counted."""
        self.edges += 1
        return segment_free(a[0], a[1], a[2], b[0], b[1], b[2], self.F, self.I)

    def add(self, x: np.ndarray, par: int, c: float) -> int:
        """Add vertex x under par with cost to come c (m); its index."""
        if self.n == len(self.V):
            cap = 2 * len(self.V)
            self.V = np.resize(self.V, (cap, 3))
            self.parent = np.concatenate([self.parent, np.full(cap - len(self.parent), -1, dtype=np.int64)])
            self.cost = np.concatenate([self.cost, np.full(cap - len(self.cost), math.inf)])
        k = self.n
        self.V[k], self.parent[k], self.cost[k] = x, par, c
        self.children.append([])
        self.children[par].append(k)
        self.n += 1
        return k

    def best_parent(self, new: np.ndarray, near: np.ndarray, dn: np.ndarray, near_i: int) -> tuple[int, float]:
        """The cheapest parent of new among near (distances dn to every vertex) whose segment is free, else
        near_i; and the cost to come through it."""
        order = near[np.argsort(self.cost[near] + dn[near])]
        par, c_new = near_i, self.cost[near_i] + float(np.linalg.norm(new - self.V[near_i]))
        for j in order:
            cj = self.cost[j] + dn[j]
            if cj >= c_new:
                break
            if self.free(self.V[j], new):
                return int(j), float(cj)
        return par, c_new

    def rewire(self, k: int, near: np.ndarray, dn: np.ndarray) -> None:
        """Re-parent the near vertices through k where that is cheaper (and their subtrees' costs with them)."""
        par, c_new = int(self.parent[k]), self.cost[k]
        for j in near:
            cj = c_new + dn[j]
            if cj < self.cost[j] - 1e-12 and j != par and self.free(self.V[k], self.V[j]):
                delta = self.cost[j] - cj
                self.children[int(self.parent[j])].remove(int(j))
                self.parent[j] = k
                self.children[k].append(int(j))
                _lower_subtree(int(j), delta, self.children, self.cost)

    def chain(self, goal: np.ndarray, goal_parent: int) -> np.ndarray:
        """The path (m, 3) from the root to goal through goal_parent."""
        out = [goal]
        j = goal_parent
        while j >= 0:
            out.append(self.V[j])
            j = self.parent[j]
        return np.array(out[::-1])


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
    lo, hi = checker.free_lo, checker.free_hi
    tree = _Tree(np.asarray(start, float), checker.F, checker.I)
    goal_parent, best = -1, math.inf
    history: list[tuple[float, float]] = []
    draws = 0
    it = 0
    limit_t = math.inf if time_limit is None else float(time_limit)
    limit_i = math.inf if iterations is None else int(iterations)
    t0 = time.perf_counter()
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
        V = tree.V[: tree.n]
        d = np.linalg.norm(V - x, axis=1)
        near_i = int(np.argmin(d))
        if d[near_i] == 0.0:
            continue
        new = x if d[near_i] <= step else V[near_i] + (x - V[near_i]) * (step / d[near_i])
        if not tree.free(V[near_i], new):
            continue
        dn = np.linalg.norm(V - new, axis=1)
        near = np.flatnonzero(dn <= radius)
        par, c_new = tree.best_parent(new, near, dn, near_i)
        k = tree.add(new, par, c_new)
        tree.rewire(k, near, dn)
        # connect the goal
        dg = float(np.linalg.norm(goal - new))
        if dg <= goal_radius and c_new + dg < best and tree.free(new, goal):
            goal_parent = k
        if goal_parent >= 0:
            c = tree.cost[goal_parent] + float(np.linalg.norm(goal - tree.V[goal_parent]))
            if c < best - 1e-12:
                best = c
                history.append((time.perf_counter() - t0, best))
    elapsed = time.perf_counter() - t0
    raw, status = np.zeros((0, 3)), "timeout"
    if goal_parent >= 0:
        raw, status = tree.chain(goal, goal_parent), "exact solution"
        if history:
            history.append((elapsed, best))
    tree_v = tree_e = None
    if want_tree:
        tree_v = tree.V[: tree.n].copy()
        child = np.flatnonzero(tree.parent[: tree.n] >= 0)
        tree_e = np.stack([tree.parent[child], child], axis=1)
    return PlannerOutput(status=status, raw=raw, time=elapsed, iterations=it, cost=best, history=history,
                         edge_checks=tree.edges, samples=draws, seeded=seed is not None, tree_vertices=tree_v,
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
