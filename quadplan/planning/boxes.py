"""The `boxes` planner: shortest paths through the exact free-space decomposition (quadplan.world.freespace).

In the spirit of Marcucci et al., "Fast Path Planning Through Large Collections of Safe Boxes" (the
fastpathplanning package): (1) a graph of points on the faces shared by adjacent free boxes (each face's
centre and its point nearest the straight start-goal segment, plus start and goal), two points joined when
their faces bound a common box, weighted by their distance: the segment lies in that box (closed and convex),
so every graph path is a free polyline of exactly its graph length. Dijkstra (scipy) gives a sequence of
faces; (2) a small convex program (an SOCP for Clarabel) places one point on each face of the sequence so
that the polyline start -> faces -> goal is as short as possible, each segment inside one box; (3) up to
`rounds` times, the placed points join the graph and (1)-(2) repeat while the path shortens (the graph then
holds the last path, so a round never makes it longer). It is complete for the decomposition: it returns a
path whenever the free space connects start and goal and says 'infeasible' otherwise.

Why these points: with face centres alone routes are biased towards the middles of big boxes (on
maps/city.json the sequence placed at 598 m where RRT*'s own box sequence places at 578 m, and a distance
between the faces themselves, a lower bound, lets Dijkstra wander through touching faces at no cost: 12 %
longer); the points nearest the start-goal segment let the straight-ish routes over low buildings be seen.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from ..world.freespace import FreeSpace
from .contract import PlannerOutput, PlanTask
from .registry import BOXES_DEFAULTS


def _faces(fs: FreeSpace) -> tuple[np.ndarray, np.ndarray]:
    """The shared face of every adjacency edge as a (degenerate) box lo, hi (m, 3)."""
    i, j = fs.edges[:, 0], fs.edges[:, 1]
    return np.maximum(fs.lo[i], fs.lo[j]), np.minimum(fs.hi[i], fs.hi[j])



def _faces_by_box(fs: FreeSpace, ia: int, ib: int, m: int) -> list[list[int]]:
    """The faces bounding each box (m = the start in box ia, m + 1 = the goal in box ib)."""
    out: list[list[int]] = [[] for _ in range(fs.n_boxes)]
    for k, (i, j) in enumerate(fs.edges):
        out[i].append(k)
        out[j].append(k)
    out[ia].append(m)
    out[ib].append(m + 1)
    return out


def _nearest_on_faces(flo: np.ndarray, fhi: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The point of each face (box lo, hi (m, 3)) nearest the segment a-b: (m, 3). dist(a + t (b - a), box) is
    convex in t, so a ternary search over t (all faces at once) finds it."""
    lo_t, hi_t = np.zeros(len(flo)), np.ones(len(flo))

    def dist(t):
        x = a[None] + t[:, None] * (b - a)[None]
        return np.linalg.norm(np.clip(x, flo, fhi) - x, axis=1)

    for _ in range(60):  # (2/3)^60 ~ 3e-11 of the segment
        t1, t2 = lo_t + (hi_t - lo_t) / 3, hi_t - (hi_t - lo_t) / 3
        left = dist(t1) <= dist(t2)
        hi_t = np.where(left, t2, hi_t)
        lo_t = np.where(left, lo_t, t1)
    x = a[None] + ((lo_t + hi_t) / 2)[:, None] * (b - a)[None]
    return np.clip(x, flo, fhi)


class _PointGraph:
    """Points on the shared faces (node 0 the start, node 1 the goal), joined within each box. Points can be
    added; each is joined to every point already on a face of its boxes."""

    def __init__(self, fs: FreeSpace, flo, fhi, start, goal, ia: int, ib: int):
        m = len(flo)
        self.boxes_of = [(int(i), int(j)) for i, j in fs.edges] + [(ia, ia), (ib, ib)]  # face -> its two boxes
        self.members: list[list[int]] = [[] for _ in range(fs.n_boxes)]  # box -> the points on its faces
        self.pts = np.zeros((0, 3))
        self.face = np.zeros(0, int)
        self.rows: list[np.ndarray] = []
        self.cols: list[np.ndarray] = []
        self.wts: list[np.ndarray] = []
        self.add(np.vstack([start, goal]), np.array([m, m + 1]))
        self.add(np.vstack([(flo + fhi) / 2, _nearest_on_faces(flo, fhi, start, goal)]), np.tile(np.arange(m), 2))

    def add(self, points: np.ndarray, faces: np.ndarray) -> None:
        """Add points (k, 3) m lying on faces (k,) (m = start, m + 1 = goal)."""
        base = len(self.pts)
        self.pts = np.vstack([self.pts, points])
        self.face = np.concatenate([self.face, faces])
        for n, f in enumerate(faces.tolist(), start=base):
            i, j = self.boxes_of[f]
            old = self.members[i] if i == j else self.members[i] + self.members[j]
            if old:
                idx = np.asarray(old)
                self.rows.append(np.full(len(idx), n))
                self.cols.append(idx)
                # a floor on the weight: the sparse graph reads a 0 as no edge (the placed length is recomputed)
                self.wts.append(np.linalg.norm(self.pts[idx] - self.pts[n], axis=1) + 1e-9)
            self.members[i].append(n)
            if j != i:
                self.members[j].append(n)

    def shortest(self) -> list[int] | None:
        """The faces (m = start, m + 1 = goal) along the shortest start-goal path, or None when none exists."""
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import dijkstra

        n = len(self.pts)
        if not self.rows:
            return None
        g = coo_matrix((np.concatenate(self.wts), (np.concatenate(self.rows), np.concatenate(self.cols))),
                       shape=(n, n)).tocsr()
        dist, pred = dijkstra(g, directed=False, indices=0, return_predecessors=True)
        if not np.isfinite(dist[1]):
            return None
        nodes = [1]
        while nodes[-1] != 0:
            nodes.append(int(pred[nodes[-1]]))
        faces = [int(self.face[k]) for k in nodes[::-1]]
        return [f for k, f in enumerate(faces) if k == 0 or f != faces[k - 1]]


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


def solve_boxes(fs: FreeSpace, start: np.ndarray, goal: np.ndarray, params: dict,
                want_tree: bool = False) -> PlannerOutput:
    """Plan from start to goal (m) through the free boxes. The 'tree' (want_tree) is the face graph: vertices at
    the shared faces' centres, edges within a box."""
    t0 = time.perf_counter()
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    ia, ib = fs.locate([start, goal])
    if ia < 0 or ib < 0:
        return PlannerOutput("invalid start" if ia < 0 else "invalid goal", time=time.perf_counter() - t0)
    if ia == ib:  # one box holds both: the straight segment
        P = np.vstack([start, goal])
        L = float(np.linalg.norm(goal - start))
        return PlannerOutput("exact solution", raw=P, time=time.perf_counter() - t0, iterations=1, cost=L,
                             history=[[time.perf_counter() - t0, L]])
    flo, fhi = _faces(fs)
    m = len(flo)
    graph = _PointGraph(fs, flo, fhi, start, goal, int(ia), int(ib))
    best, best_P, history = np.inf, None, []
    rounds = max(1, int(params.get("rounds", BOXES_DEFAULTS["rounds"])))
    it = 0
    for it in range(1, rounds + 1):
        nodes = graph.shortest()
        if nodes is None:
            return PlannerOutput("infeasible", time=time.perf_counter() - t0, iterations=it)
        P, L = _place(start, goal, flo, fhi, nodes, m)
        history.append((time.perf_counter() - t0, min(best, L)))
        if L < best - 1e-9:
            best, best_P = L, P
        else:
            break
        graph.add(P[1:-1], np.array([k for k in nodes if k < m], int))  # the placed points join the graph
    tree_v = tree_e = None
    if want_tree:  # the face graph at the faces' centres: faces joined when they bound a common box
        tree_v = np.vstack([(flo + fhi) / 2, start, goal])
        pairs = [(x, y) for faces in _faces_by_box(fs, int(ia), int(ib), m) for a, x in enumerate(faces)
                 for y in faces[a + 1:]]
        tree_e = np.array(pairs, int).reshape(-1, 2)
    return PlannerOutput("exact solution", raw=best_P, time=time.perf_counter() - t0, iterations=it, cost=best,
                         history=history, tree_vertices=tree_v, tree_edges=tree_e)


def solve_task(task: PlanTask) -> PlannerOutput:
    """The registry's solve for boxes (contract.PlannerInfo.solve). Its time includes the decomposition's, made
    by plan()'s exact reachability check (task.check_time)."""
    from ..world.freespace import free_space

    if task.reach is not None and task.reach.pinch:  # through the closed contact: boxes PINCH_TOL wider, exact
        out = solve_boxes_through_pinch(task.world, task.robot, task.checker, task.start, task.goal, task.params,
                                        want_tree=task.want_tree)
    else:
        out = solve_boxes(free_space(task.world, task.robot), task.start, task.goal, task.params, task.want_tree)
    return replace(out, time=out.time + task.check_time)


def _snap_to_faces(P: np.ndarray, world, robot, tol: float) -> np.ndarray:
    """Each coordinate within tol m of a grown obstacle face or a shrunk bound (on its axis) moved onto it."""
    infl = robot.inflation
    out = np.array(P, float)
    for a in range(3):
        faces = np.unique(np.concatenate([world.lo[:, a] - infl[a], world.hi[:, a] + infl[a],
                                          [world.bounds_lo[a] + infl[a], world.bounds_hi[a] - infl[a]]]))
        k = np.clip(np.searchsorted(faces, out[:, a]), 1, len(faces) - 1)
        near = np.where(np.abs(faces[k - 1] - out[:, a]) <= np.abs(faces[k] - out[:, a]), faces[k - 1], faces[k])
        out[:, a] = np.where(np.abs(near - out[:, a]) <= tol, near, out[:, a])
    return out


def solve_boxes_through_pinch(world, robot, checker, start, goal, params: dict,
                              want_tree: bool = False) -> PlannerOutput:
    """solve_boxes where start and goal connect only through closed contact (a passage exactly as wide as the
    grown robot, freespace.Reachability.pinch): planned on the decomposition PINCH_TOL wider, its waypoints
    snapped onto the grown faces they are within a few PINCH_TOL of, and every segment then checked by the
    exact checker at the true margin; status 'abort' (with a note) if that check fails."""
    from ..world.freespace import PINCH_TOL, free_space

    out = solve_boxes(free_space(world, robot, relax=PINCH_TOL), start, goal, params, want_tree)
    if out.status != "exact solution":
        return out
    P = _snap_to_faces(out.raw, world, robot, 4 * PINCH_TOL)
    P[0], P[-1] = start, goal
    segments = zip(P[:-1], P[1:], strict=True)
    if all(checker.point_valid(p) for p in P) and all(checker.segment_valid(a, b) for a, b in segments):
        L = float(np.sum(np.linalg.norm(np.diff(P, axis=0), axis=1)))
        return replace(out, raw=P, simplified=P, cost=L, notes=(
            f"the path touches the grown obstacles on both sides of the passage (its waypoints snapped onto the "
            f"faces, within {4 * PINCH_TOL:g} m; every segment checked exactly)",))
    empty = np.zeros((0, 3))
    return replace(out, status="abort", raw=empty, simplified=empty, cost=float("nan"), notes=(
        "the path through the passage exactly as wide as the grown robot did not pass the exact check at the "
        "true margin after snapping onto the faces",))
