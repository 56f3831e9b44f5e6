"""The `boxes` planner: shortest paths through the exact free-space decomposition (quadplan.world.freespace).

In the spirit of Marcucci et al., "Fast Path Planning Through Large Collections of Safe Boxes" (the
fastpathplanning package): (1) a graph whose nodes are the faces shared by adjacent free boxes (plus start and
goal), two nodes joined when they bound the same box, weighted by the distance between the faces' centres (the
distance between the faces themselves, a lower bound, let Dijkstra wander through touching faces at no cost:
12 % longer paths on maps/city.json);
Dijkstra gives a sequence of boxes; (2) a small convex program (an SOCP for Clarabel) places one point on each
shared face so that the polyline start -> faces -> goal is as short as possible, each segment inside one box
(a box is convex, so the segment is free); (3) `rounds` times, the graph's weights become the lengths the
convex program found and (1)-(2) repeat while the path shortens. It is complete for the decomposition: it
returns a path whenever the free space connects start and goal and says 'infeasible' otherwise.
"""

from __future__ import annotations

import heapq
import time

import numpy as np

from ..world.freespace import FreeSpace
from .registry import BOXES_DEFAULTS


def _faces(fs: FreeSpace) -> tuple[np.ndarray, np.ndarray]:
    """The shared face of every adjacency edge as a (degenerate) box lo, hi (m, 3)."""
    i, j = fs.edges[:, 0], fs.edges[:, 1]
    return np.maximum(fs.lo[i], fs.lo[j]), np.minimum(fs.hi[i], fs.hi[j])


def _dijkstra(n: int, adj: list[list[tuple[int, float]]], s: int, t: int) -> list[int] | None:
    dist = np.full(n, np.inf)
    prev = np.full(n, -1)
    dist[s] = 0.0
    heap = [(0.0, s)]
    while heap:
        d, u = heapq.heappop(heap)
        if u == t:
            break
        if d > dist[u]:
            continue
        for v, w in adj[u]:
            if d + w < dist[v]:
                dist[v] = d + w
                prev[v] = u
                heapq.heappush(heap, (d + w, v))
    if not np.isfinite(dist[t]):
        return None
    out = [t]
    while out[-1] != s:
        out.append(int(prev[out[-1]]))
    return out[::-1]


def _graph(fs: FreeSpace, start, goal, ia: int, ib: int, weights: dict | None):
    """Face graph: node k < m is face k; m is the start, m+1 the goal. Edge weights: centre distances, or the
    lengths of the last convex program where known (weights)."""
    flo, fhi = _faces(fs)
    nlo, nhi = np.vstack([flo, start, goal]), np.vstack([fhi, start, goal])
    m = len(flo)
    by_box: list[list[int]] = [[] for _ in range(fs.n_boxes)]
    for k, (i, j) in enumerate(fs.edges):
        by_box[i].append(k)
        by_box[j].append(k)
    by_box[ia].append(m)
    by_box[ib].append(m + 1)
    adj: list[list[tuple[int, float]]] = [[] for _ in range(m + 2)]
    box_of_pair: dict[tuple[int, int], int] = {}
    for b, nodes in enumerate(by_box):
        for x in nodes:
            for y in nodes:
                if x < y:
                    w = weights.get((x, y)) if weights else None
                    if w is None:  # the distance between the faces' centres
                        c = (nlo[x] + nhi[x] - nlo[y] - nhi[y]) / 2
                        w = float(np.sqrt(c @ c))
                    adj[x].append((y, w))
                    adj[y].append((x, w))
                    box_of_pair[(x, y)] = b
    return flo, fhi, adj, box_of_pair, m


def _place(start, goal, flo, fhi, nodes: list[int], m: int) -> tuple[np.ndarray, float]:
    """Points on the faces along `nodes` (start and goal fixed) minimising the polyline's length: a small SOCP
    (min sum t_j, ||p_{j+1} - p_j|| <= t_j, lo <= p <= hi) in Clarabel's own API (cvxpy's import alone would
    take 50 x the solve)."""
    import clarabel
    import scipy.sparse as sp

    inner = [k for k in nodes if k < m]
    if not inner:
        P = np.vstack([start, goal])
        return P, float(np.linalg.norm(goal - start))
    k = len(inner)
    lo, hi = flo[inner], fhi[inner]
    nx, nt = 3 * k, k + 1  # unknowns: the k points (x, y, z each), then one t per leg
    rows, cols, vals, b = [], [], [], []
    r = 0
    # boxes: p <= hi, -p <= -lo
    for sign, bound in ((1.0, hi), (-1.0, lo)):
        rows += list(range(r, r + nx))
        cols += list(range(nx))
        vals += [sign] * nx
        b += list(sign * bound.reshape(-1))
        r += nx
    n_box = r
    # legs j = 0..k: (t_j, p_{j+1} - p_j) in the second-order cone; s = b - A x
    ends = [None, *range(k), None]  # None: a fixed end (start or goal)
    for j in range(k + 1):
        rows.append(r)
        cols.append(nx + j)
        vals.append(-1.0)
        b.append(0.0)
        a_, c_ = ends[j], ends[j + 1]
        for ax in range(3):
            const = 0.0
            if c_ is None:
                const += goal[ax]
            else:
                rows.append(r + 1 + ax)
                cols.append(3 * c_ + ax)
                vals.append(-1.0)
            if a_ is None:
                const -= start[ax]
            else:
                rows.append(r + 1 + ax)
                cols.append(3 * a_ + ax)
                vals.append(1.0)
            b.append(const)
        r += 4
    A = sp.csc_matrix((vals, (rows, cols)), shape=(r, nx + nt))
    q = np.concatenate([np.zeros(nx), np.ones(nt)])
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    cones = [clarabel.NonnegativeConeT(n_box)] + [clarabel.SecondOrderConeT(4)] * (k + 1)
    sol = clarabel.DefaultSolver(sp.csc_matrix((nx + nt, nx + nt)), q, A, np.array(b), cones, settings).solve()
    if str(sol.status) not in ("Solved", "AlmostSolved"):  # cannot happen for a non-empty box sequence
        X = (lo + hi) / 2
    else:  # clip to the faces: the solver's tolerance must not leave them
        X = np.clip(np.asarray(sol.x)[:nx].reshape(k, 3), lo, hi)
    P = np.vstack([start, X, goal])
    return P, float(np.sum(np.linalg.norm(np.diff(P, axis=0), axis=1)))


def solve_boxes(fs: FreeSpace, start: np.ndarray, goal: np.ndarray, params: dict, want_tree: bool = False) -> dict:
    """Plan from start to goal (m) through the free boxes; the same result dictionary as solve_ompl. The
    'tree' (want_tree) is the face graph: vertices at the shared faces' centres, edges within a box."""
    t0 = time.perf_counter()
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    ia, ib = fs.locate([start, goal])
    empty = np.zeros((0, 3))
    base = {"orientations": None, "state_checks": 0, "edge_checks": 0, "seeded": False, "simplify_time": 0.0,
            "tree_vertices": None, "tree_edges": None}
    if ia < 0 or ib < 0:
        return {**base, "status": "invalid start" if ia < 0 else "invalid goal", "raw": empty, "simplified": empty,
                "time": time.perf_counter() - t0, "iterations": 0, "cost": float("nan"),
                "history": np.zeros((0, 2))}
    if ia == ib:  # one box holds both: the straight segment
        P = np.vstack([start, goal])
        L = float(np.linalg.norm(goal - start))
        return {**base, "status": "exact solution", "raw": P, "simplified": P, "time": time.perf_counter() - t0,
                "iterations": 1, "cost": L, "history": np.array([[time.perf_counter() - t0, L]])}
    weights: dict = {}
    best, best_P, history = np.inf, None, []
    rounds = max(1, int(params.get("rounds", BOXES_DEFAULTS["rounds"])))
    it = 0
    for it in range(1, rounds + 1):
        flo, fhi, adj, _, m = _graph(fs, start, goal, int(ia), int(ib), weights)
        nodes = _dijkstra(m + 2, adj, m, m + 1)
        if nodes is None:
            return {**base, "status": "infeasible", "raw": empty, "simplified": empty,
                    "time": time.perf_counter() - t0, "iterations": it, "cost": float("nan"),
                    "history": np.zeros((0, 2))}
        P, L = _place(start, goal, flo, fhi, nodes, m)
        history.append((time.perf_counter() - t0, min(best, L)))
        if L < best - 1e-9:
            best, best_P = L, P
        else:
            break
        seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
        for (x, y), w in zip(zip(nodes[:-1], nodes[1:], strict=True), seg, strict=True):
            weights[(min(x, y), max(x, y))] = float(w)
    if want_tree:
        centres = np.vstack([(flo + fhi) / 2, start, goal])
        pairs = np.array([(x, y) for x in range(len(adj)) for y, _ in adj[x] if x < y], int).reshape(-1, 2)
        base = {**base, "tree_vertices": centres, "tree_edges": pairs}
    return {**base, "status": "exact solution", "raw": best_P, "simplified": best_P,
            "time": time.perf_counter() - t0, "iterations": it, "cost": best,
            "history": np.array(history, float).reshape(-1, 2)}
