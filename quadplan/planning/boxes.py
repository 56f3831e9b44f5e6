"""The `boxes` planner: shortest paths through the exact free-space decomposition (quadplan.world.freespace).

In the spirit of Marcucci et al., "Fast Path Planning Through Large Collections of Safe Boxes" (the
fastpathplanning package): (1) a graph of points on the faces shared by adjacent free boxes (each face's
centre and its point nearest the straight start-goal segment, plus start and goal), two points joined when
their faces bound a common box, weighted by their distance: the segment lies in that box (closed and convex),
so every graph path is a free polyline of exactly its graph length. Dijkstra (decompose.dijkstra) gives a sequence of
faces; (2) a small convex program (an SOCP for Clarabel) places one point on each face of the sequence so
that the polyline start -> faces -> goal is as short as possible, each segment inside one box; (3) up to
`rounds` times, the placed points join the graph and (1)-(2) repeat while the path shortens (the graph then
holds the last path, so a round never makes it longer). It is complete for the decomposition: it returns a
path whenever the free space connects start and goal and says 'infeasible' otherwise, at any size (a large
decomposition is searched on the boxes near the best route first, and the answer certified against the rest:
PRUNE_AT below).

Why these points: with face centres alone routes are biased towards the middles of big boxes (on
maps/city.json the sequence placed at 598 m where RRT*'s own box sequence places at 578 m, and a distance
between the faces themselves, a lower bound, lets Dijkstra wander through touching faces at no cost: 12 %
longer); the points nearest the start-goal segment let the straight-ish routes over low buildings be seen.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from ..status import ClarabelStatus, PlanStatus
from ..world.decompose import clique_edges, dijkstra, nearest_on_faces
from ..world.freespace import PINCH_TOL, FreeSpace, free_space
from .boxes_planner import DEFAULTS, PLANNER  # noqa: F401  (the record: there, importable here as before)
from .contract import PlannerOutput, PlanTask


def _faces(fs: FreeSpace) -> tuple[np.ndarray, np.ndarray]:
    """The shared face of every adjacency edge as a (degenerate) box lo, hi (m, 3)."""
    i, j = fs.edges[:, 0], fs.edges[:, 1]
    return np.maximum(fs.lo[i], fs.lo[j]), np.minimum(fs.hi[i], fs.hi[j])



class _PointGraph:
    """Points on the shared faces (node 0 the start, node 1 the goal), joined when a box holds both (the
    segment then lies in that box). Points can be added; the edges are made when a shortest path is asked
    for (decompose.clique_edges: compiled, every pair once)."""

    def __init__(self, fs: FreeSpace, flo, fhi, start, goal, ia: int, ib: int):
        m = len(flo)
        self.n_boxes = fs.n_boxes
        # face -> its two boxes (the start's and the goal's 'faces' m, m + 1 lie in one box each)
        self.box0 = np.concatenate([fs.edges[:, 0], [ia, ib]]).astype(np.int64)
        self.box1 = np.concatenate([fs.edges[:, 1], [ia, ib]]).astype(np.int64)
        self.pts = np.zeros((0, 3))
        self.face = np.zeros(0, int)
        self.add(np.vstack([start, goal]), np.array([m, m + 1]))
        self.add(np.vstack([(flo + fhi) / 2, nearest_on_faces(np.ascontiguousarray(flo), np.ascontiguousarray(fhi),
                                                              np.asarray(start, float), np.asarray(goal, float))]),
                 np.tile(np.arange(m), 2))

    def add(self, points: np.ndarray, faces: np.ndarray) -> None:
        """Add points (k, 3) m lying on faces (k,) (m = start, m + 1 = goal)."""
        self.pts = np.vstack([self.pts, points])
        self.face = np.concatenate([self.face, faces])

    def shortest(self, late=lambda: False) -> tuple[list[int], float] | None:
        """The faces (m = start, m + 1 = goal) along the shortest start-goal path and its length (m), or None when
        none exists (or when late() says the deadline passed after the edges were made)."""
        n = len(self.pts)
        rows, cols, wts = clique_edges(np.ascontiguousarray(self.pts), self.box0[self.face], self.box1[self.face],
                                       self.n_boxes)
        if not len(rows) or late():
            return None
        dist, pred = dijkstra(n, rows, cols, wts, 0, 1)  # from the start; stops once the goal's path is final
        if not np.isfinite(dist[1]):
            return None
        nodes = [1]
        while nodes[-1] != 0:
            nodes.append(int(pred[nodes[-1]]))
        faces = [int(self.face[k]) for k in nodes[::-1]]
        return [f for k, f in enumerate(faces) if k == 0 or f != faces[k - 1]], float(dist[1])


class CSC:
    """A compressed-sparse-column matrix from triplets (rows, cols, vals; no repeated position), as clarabel's
    Python API reads one (shape, indptr, indices, data, in canonical form: rows sorted within each column):
    the arrays scipy.sparse.csc_matrix((vals, (rows, cols)), shape) holds, without importing scipy.sparse
    (~0.3 s of a plan's command; tests/test_boxes_planner.py compares the two)."""

    format = "csc"
    has_canonical_format = True
    has_sorted_indices = True

    def __init__(self, rows, cols, vals, shape: tuple[int, int]):
        rows, cols = np.asarray(rows, np.int64).reshape(-1), np.asarray(cols, np.int64).reshape(-1)
        order = np.lexsort((rows, cols))
        self.shape = (int(shape[0]), int(shape[1]))
        self.indices = rows[order].astype(np.int32)
        self.data = np.asarray(vals, float).reshape(-1)[order]
        self.indptr = np.searchsorted(cols[order], np.arange(self.shape[1] + 1)).astype(np.int32)
        key = cols[order] * self.shape[0] + rows[order]
        if len(key) and (np.any(np.diff(key) == 0) or rows.min() < 0 or rows.max() >= self.shape[0]):
            raise ValueError("CSC: a repeated or out-of-range position")

    @property
    def nnz(self) -> int:
        return len(self.data)


def _place(start, goal, flo, fhi, nodes: list[int], m: int) -> tuple[np.ndarray, float]:
    """Points on the faces along `nodes` (start and goal fixed) minimising the polyline's length: a small SOCP
    (min sum t_j, ||p_{j+1} - p_j|| <= t_j, lo <= p <= hi) in Clarabel's own API (cvxpy's import alone would
    take 50 x the solve)."""
    import clarabel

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
    A = CSC(rows, cols, vals, (r, nx + nt))
    q = np.concatenate([np.zeros(nx), np.ones(nt)])
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    cones = [clarabel.NonnegativeConeT(n_box)] + [clarabel.SecondOrderConeT(4)] * (k + 1)
    sol = clarabel.DefaultSolver(CSC([], [], [], (nx + nt, nx + nt)), q, A, np.array(b), cones, settings).solve()
    if str(sol.status) not in ClarabelStatus.SOLUTION_PRESENT:  # cannot happen for a non-empty box sequence
        X = (lo + hi) / 2
    else:  # clip to the faces: the solver's tolerance must not leave them
        X = np.clip(np.asarray(sol.x)[:nx].reshape(k, 3), lo, hi)
    P = np.vstack([start, X, goal])
    return P, float(np.sum(np.linalg.norm(np.diff(P, axis=0), axis=1)))


# Past PRUNE_AT free boxes the face graph (two points per face, every pair within a box joined: ~150 edges per
# box) is built first on the PRUNE_AT boxes nearest the best route: a Dijkstra over the box graph (box centre ->
# shared face centre -> box centre) from the start's box and from the goal's gives each box the length of the
# best route through it, and the boxes with the smallest (at most 1 + PRUNE_SLACK x the shortest) are kept. Every
# box of that route is kept, so the kept boxes connect start and goal whenever the decomposition does (a path is
# always found). The answer is then certified against the boxes left out: no path touching box k is shorter than
# |start - box k| + |box k - goal| (distances to the closed box), so when every box left out is farther than the
# first round's shortest graph path, the full face graph's shortest paths lie in the kept boxes and the rounds
# give the same answer on both; otherwise the boxes left out that are not that far join and the plan is made
# again (the kept set only grows, up to the whole decomposition).
PRUNE_AT = 20_000
PRUNE_SLACK = 0.5


def _prune(fs: FreeSpace, start: np.ndarray, goal: np.ndarray, ia: int, ib: int,
           prune_at: int = PRUNE_AT) -> np.ndarray | None:
    """The indices of the free boxes near the best centre route (above); None when the box graph does not
    connect start and goal."""
    n = fs.n_boxes
    c = (fs.lo + fs.hi) / 2
    i, j = fs.edges[:, 0], fs.edges[:, 1]
    f = (np.maximum(fs.lo[i], fs.lo[j]) + np.minimum(fs.hi[i], fs.hi[j])) / 2
    w = np.linalg.norm(c[i] - f, axis=1) + np.linalg.norm(f - c[j], axis=1) + 1e-9
    d = np.vstack([dijkstra(n, i, j, w, a, -1)[0] for a in (ia, ib)])
    total = d[0] + np.linalg.norm(start - c[ia]) + d[1] + np.linalg.norm(goal - c[ib])
    best = float(total.min())
    if not np.isfinite(d[0, ib]):
        return None
    kth = float(np.partition(total, prune_at - 1)[prune_at - 1]) if n > prune_at else np.inf
    return np.flatnonzero(total <= min((1.0 + PRUNE_SLACK) * best, max(kth, best * (1 + 1e-9))))


def _subset(fs: FreeSpace, keep: np.ndarray) -> FreeSpace:
    """The boxes keep (indices) of fs, with the adjacency edges between them, as a FreeSpace of their own."""
    index = np.full(fs.n_boxes, -1)
    index[keep] = np.arange(len(keep))
    ek = (index[fs.edges[:, 0]] >= 0) & (index[fs.edges[:, 1]] >= 0)
    return FreeSpace(fs.lo[keep], fs.hi[keep], index[fs.edges[ek]], fs.areas[ek], fs.half_extents, fs.margin)


def detour_bound(fs: FreeSpace, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """A lower bound (m, one per box) on the length of any path from start to goal that touches the box: the
    distance from start to the closed box plus the box's distance to goal."""
    def dist(p):
        return np.linalg.norm(p - np.clip(p, fs.lo, fs.hi), axis=1)

    return dist(np.asarray(start, float)) + dist(np.asarray(goal, float))


def solve_boxes(fs: FreeSpace, start: np.ndarray, goal: np.ndarray, params: dict,
                want_tree: bool = False, deadline: float | None = None, first_round: float = 0.0,
                prune_at: int = PRUNE_AT) -> PlannerOutput:
    """Plan from start to goal (m) through the free boxes. The 'tree' (want_tree) is the face graph: vertices at
    the shared faces' centres, edges within a box. deadline (time.perf_counter()): no further round starts
    once it would end after it, and a plan whose rounds were not all done (or converged) by then is 'timeout', so
    the path returned is the same whatever the machine's speed or load. first_round (s): what the first round is
    expected to take (solve_task: the decomposition's own time; on the city a first round took 1.0-1.3 x it):
    with less time left it is not started (timeout), since none of a round's steps can be interrupted.
    prune_at: above this many free boxes the face graph is built on the boxes near the best route first, and
    certified against the others (PRUNE_AT above)."""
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
    if fs.n_boxes <= prune_at:
        return _rounds(fs, start, goal, int(ia), int(ib), params, want_tree, deadline, first_round, t0)[0]
    return _solve_pruned(fs, start, goal, int(ia), int(ib), params, want_tree, deadline, first_round, t0, prune_at)


def _solve_pruned(fs: FreeSpace, start, goal, ia: int, ib: int, params: dict, want_tree: bool, deadline,
                  first_round: float, t0: float, prune_at: int) -> PlannerOutput:
    """solve_boxes on a decomposition of more than prune_at boxes: on the boxes near the best route, grown until
    every box left out is certified farther than the first round's shortest graph path (PRUNE_AT above)."""
    keep = _prune(fs, start, goal, ia, ib, prune_at)
    if keep is None:
        return PlannerOutput("infeasible", time=time.perf_counter() - t0, iterations=0)
    bound = detour_bound(fs, start, goal)
    passes, expect = 0, first_round
    while True:
        passes += 1
        sub = _subset(fs, keep)
        sa, sb = sub.locate([start, goal])
        t_pass = time.perf_counter()
        out, first = _rounds(sub, start, goal, int(sa), int(sb), params, want_tree, deadline, expect, t0)
        expect = time.perf_counter() - t_pass
        left = np.ones(fs.n_boxes, bool)
        left[keep] = False
        near = np.flatnonzero(left & (bound <= first))
        where = (f"boxes: the face graph was built on {len(keep)} of the decomposition's {fs.n_boxes} free boxes "
                 f"(more than {prune_at}: those nearest the shortest route through box centres"
                 + (f", grown {passes - 1} time(s)" if passes > 1 else "") + ")")
        if out.status != PlanStatus.EXACT:
            return replace(out, time=time.perf_counter() - t0, notes=out.notes + (
                f"{where}; the plan on them did not end, so nothing is said of the boxes left out",))
        if not len(near):
            lo = float(bound[left].min()) if left.any() else np.inf
            return replace(out, time=time.perf_counter() - t0, notes=out.notes + (
                f"{where}; every box left out is at least {lo:.3f} m of path away (start -> box -> goal), more "
                f"than the first round's shortest graph path ({first:.3f} m), so the whole face graph gives the "
                "same path",))
        keep = np.union1d(keep, near)


def _rounds(fs: FreeSpace, start, goal, ia: int, ib: int, params: dict, want_tree: bool, deadline,
            first_round: float, t0: float) -> tuple[PlannerOutput, float]:
    """The rounds of solve_boxes on fs (start in box ia, goal in box ib, different boxes): the PlannerOutput and
    the first round's shortest graph path (m; inf when no round ran)."""
    flo, fhi = _faces(fs)
    m = len(flo)
    rounds = max(1, int(params.get("rounds", DEFAULTS["rounds"])))

    def late() -> bool:  # checked between the steps of a round (none of them can be interrupted)
        return deadline is not None and time.perf_counter() > deadline

    hopeless = deadline is not None and time.perf_counter() + first_round > deadline
    graph = None if hopeless or late() else _PointGraph(fs, flo, fhi, start, goal, ia, ib)
    best, best_P, history, first = np.inf, None, [], np.inf
    it = 0
    converged = False
    for it in range(1, rounds + 1):
        t_round = time.perf_counter()
        found = None if graph is None or late() else graph.shortest(late)
        if graph is None or late():
            break
        if found is None:
            return PlannerOutput("infeasible", time=time.perf_counter() - t0, iterations=it), first
        nodes, dist = found
        first = min(first, dist)
        P, L = _place(start, goal, flo, fhi, nodes, m)
        now = time.perf_counter()
        history.append((now - t0, min(best, L)))
        if L < best - 1e-9:
            best, best_P = L, P
        else:
            converged = True  # no shorter path: the rounds are done
            break
        if it == rounds:
            converged = True
            break
        # a round that would end past the deadline is not started (the next round takes about as long as this
        # one, whose graph was smaller); stopping here without the rounds done is a timeout, not a shorter run
        if deadline is not None and now + (now - t_round) > deadline:
            break
        graph.add(P[1:-1], np.array([k for k in nodes if k < m], int))  # the placed points join the graph
    if not converged:
        return PlannerOutput("timeout", time=time.perf_counter() - t0, iterations=it, history=history, notes=(
            f"timeout: the time limit ended the boxes planner in round {it} of up to {rounds}" +
            (f" (its path, {best:.3f} m, was still shortening)" if np.isfinite(best) else "") +
            "; a path cut by the clock would differ with the machine's load: give more time (--time)",)), first
    tree_v = tree_e = None
    if want_tree:  # the face graph at the faces' centres: faces joined when they bound a common box
        tree_v = np.vstack([(flo + fhi) / 2, start, goal])
        rows, cols, _ = clique_edges(tree_v, graph.box0, graph.box1, fs.n_boxes)
        tree_e = np.column_stack([cols, rows]).astype(int).reshape(-1, 2)
    return PlannerOutput("exact solution", raw=best_P, time=time.perf_counter() - t0, iterations=it, cost=best,
                         history=history, tree_vertices=tree_v, tree_edges=tree_e), first


def solve_task(task: PlanTask) -> PlannerOutput:
    """The registry's solve for boxes (contract.PlannerInfo.solve). Its time includes the decomposition's, made
    by plan()'s exact reachability check (task.check_time)."""
    if task.reach is not None and task.reach.pinch:  # through the closed contact: boxes PINCH_TOL wider, exact
        out = solve_boxes_through_pinch(task.world, task.robot, task.checker, task.start, task.goal, task.params,
                                        want_tree=task.want_tree, deadline=task.deadline, first_round=task.check_time)
    else:
        out = solve_boxes(free_space(task.world, task.robot), task.start, task.goal, task.params, task.want_tree,
                          task.deadline, first_round=task.check_time)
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


def solve_boxes_through_pinch(world, robot, checker, start, goal, params: dict, want_tree: bool = False,
                              deadline: float | None = None, first_round: float = 0.0) -> PlannerOutput:
    """solve_boxes where start and goal connect only through closed contact (a passage exactly as wide as the
    grown robot, freespace.Reachability.pinch): planned on the decomposition PINCH_TOL wider, its waypoints
    snapped onto the grown faces they are within a few PINCH_TOL of, and every segment then checked by the
    exact checker at the true margin; status 'abort' (with a note) if that check fails."""
    out = solve_boxes(free_space(world, robot, relax=PINCH_TOL), start, goal, params, want_tree, deadline,
                      first_round)
    if out.status != PlanStatus.EXACT:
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
