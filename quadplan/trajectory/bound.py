"""A certified lower bound on the duration of any trajectory from start to goal: a bracket on the shortest path
length L in the robot's free space, then the rest-to-rest time for that length.

L. The free space of the robot centre is exactly the union of the free boxes (world.freespace). Any path from s
to g visits a chain of boxes B_0 ∋ s, ..., B_k ∋ g in which consecutive boxes meet (their closed intersection,
a *portal*, is not empty: a shared face, edge or corner), crossing from B_j-1 to B_j at a point x_j of that
portal, and each leg is at least the straight distance between its ends. So

    L = min over box chains of  min over x_j in portal_j of |x_1 - s| + sum |x_j+1 - x_j| + |g - x_k|,

a small SOCP per chain (the boxes planner's placement step). The chains are searched best first (branch and
bound): a partial chain B_0..B_k is bounded below by the same SOCP with its last leg to g taken as
max(|g - x_k|, D_k), where D_k is a Dijkstra distance from the goal over the portals (consecutive portals of one
box joined by their set distance: a lower bound on the rest of any path from that portal); a chain never visits
a box twice (the shortest path does not: a box is convex). The first complete chain taken from the queue is the
shortest (its value is below every open bound); when the node budget ends first, the bracket is [the smallest
open bound, the best complete chain found]. Every SOCP's lower value is its dual bound recomputed here from
Clarabel's dual point projected onto the dual cone (weak duality with the dual residual bounded over the
portals), not the solver's word; the upper value is the exact length of a polyline through the portals.

T. A rest-to-rest motion with |v| <= vmax and |a| <= amax (Euclidean) covers at most the trapezoid's distance:
T >= L / vmax + vmax / amax when L >= vmax^2 / amax, else 2 sqrt(L / amax) (L / vmax when the ends are not at
rest). Escape legs (a start or goal inside the margin, flown by the bare robot to the repaired point) add their
own length: the trajectory passes through their fixed waypoints. With free waypoints it need not: the search
then starts at the start itself and runs over the free boxes together with the legs' corridor boxes (duration_bound).
"""

from __future__ import annotations

import heapq
import time
from dataclasses import dataclass, replace

import numpy as np

from ..status import BoundStatus
from ..world.freespace import PINCH_TOL, FreeSpace, free_space

TOUCH = 1e-9  # m: boxes this close count as meeting (a superset of the true contacts keeps the bound valid)
DEFAULT_NODES = 400  # SOCP solves of the search, the default budget (deterministic: counted, not timed)


@dataclass(frozen=True)
class LengthBracket:
    """lower <= L <= upper (m) for the shortest free path from start to goal; exact when the search closed the
    gap (to the SOCPs' accuracy, upper - lower <= 1e-6 relative); nodes: SOCP solves; cpu: s of process time;
    status: 'exact', 'budget' (the node budget ended first: the bracket stands), 'straight line' (no
    decomposition to search: the bound is |g - s|) or 'unreachable' (no chain of boxes joins them)."""

    lower: float
    upper: float
    status: str
    nodes: int = 0
    cpu: float = 0.0

    @property
    def exact(self) -> bool:
        """True when the bracket is closed."""
        return self.status == BoundStatus.EXACT


@dataclass(frozen=True)
class DurationBound:
    """T_lb (s): no trajectory from start to goal within the free space, |v| <= vmax and |a| <= amax, is
    shorter. length: the bracket on the free part's L (m); legs: the escape legs' length (m); rest: both ends at
    rest (the trapezoid bound) or not (L / vmax)."""

    duration: float
    length: LengthBracket
    legs: float
    vmax: float
    amax: float
    rest: bool

    def summary(self) -> dict:
        """JSON-ready (traj.json's "duration_lower_bound" section)."""
        return {"duration_lower_bound": self.duration, "length_lower_bound": self.length.lower + self.legs,
                "length_upper_bound": self.length.upper + self.legs, "length_bound_status": self.length.status,
                "length_bound_nodes": self.length.nodes, "length_bound_cpu": self.length.cpu,
                "escape_legs": self.legs, "rest_to_rest": self.rest}


def rest_to_rest_time(L: float, vmax: float, amax: float, rest: bool = True) -> float:
    """The least time (s) to cover L m from rest to rest with speed <= vmax, acceleration <= amax (trapezoid or
    triangle profile); L / vmax when the ends need not be at rest."""
    L = max(float(L), 0.0)
    if not rest:
        return L / vmax
    if L >= vmax * vmax / amax:
        return L / vmax + vmax / amax
    return 2.0 * float(np.sqrt(L / amax))


def contacts(lo: np.ndarray, hi: np.ndarray, tol: float = TOUCH, chunk: int = 1_000_000) -> np.ndarray:
    """Pairs (i, j), i < j, of boxes whose closed sets meet (within tol): (m, 2). A sweep over x: each box's
    candidates are the boxes after it in x order that start before it ends, tested all at once in chunks of
    about `chunk` candidate pairs (city(40, 5, 3)'s 6,627 free boxes: 0.24 s in a loop over the boxes, 0.08 s so)."""
    n = len(lo)
    if n < 2:
        return np.zeros((0, 2), int)
    order = np.argsort(lo[:, 0], kind="stable")
    slo, shi = lo[order], hi[order]
    ends = np.searchsorted(slo[:, 0], shi[:, 0] + tol, side="right")
    count = np.maximum(ends - np.arange(n) - 1, 0)
    first = np.concatenate([[0], np.cumsum(count)])
    out = []
    a0 = 0
    while a0 < n:  # boxes a0..a1-1 and their candidates
        a1 = max(a0 + 1, int(np.searchsorted(first, first[a0] + chunk, side="right")) - 1)
        a1 = min(a1, n)
        a = np.repeat(np.arange(a0, a1), count[a0:a1])
        b = a + 1 + np.arange(len(a)) - (first[a] - first[a0])
        ok = np.all((slo[b] <= shi[a] + tol) & (slo[a] <= shi[b] + tol), axis=1)
        out.append(np.column_stack([a[ok], b[ok]]))
        a0 = a1
    pairs = np.vstack(out)
    if not len(pairs):
        return np.zeros((0, 2), int)
    return np.sort(order[pairs], axis=1)


def _box_distance(alo, ahi, blo, bhi) -> np.ndarray:
    """Euclidean distance between boxes (k, 3) pairwise in rows: (k,)."""
    gap = np.maximum(0.0, np.maximum(alo - bhi, blo - ahi))
    return np.linalg.norm(gap, axis=-1)


class _Graph:
    """Boxes, their contacts, the portals (closed intersections, widened to tol where only near) and the
    goal-distance heuristic D per portal."""

    def __init__(self, lo, hi, goal, goal_boxes):
        self.lo, self.hi = lo, hi
        pairs = contacts(lo, hi)
        i, j = pairs[:, 0], pairs[:, 1]
        plo, phi = np.maximum(lo[i], lo[j]), np.minimum(hi[i], hi[j])
        self.plo, self.phi = np.minimum(plo, phi), np.maximum(plo, phi)  # a near contact: the gap between them
        self.pairs = pairs
        self.nbr: list[dict[int, int]] = [dict() for _ in range(len(lo))]
        for k, (a, b) in enumerate(pairs):
            self.nbr[a][int(b)] = k
            self.nbr[b][int(a)] = k
        self.D = self._goal_distance(goal, goal_boxes)

    def _goal_distance(self, goal, goal_boxes) -> np.ndarray:
        """Dijkstra from the goal over the portals: D[p] <= the length of any path from portal p to the goal."""
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import dijkstra

        m = len(self.pairs)
        rows, cols = [], []
        for nb in self.nbr:
            ks = np.fromiter(nb.values(), int, len(nb))
            if len(ks) > 1:
                r, c = np.triu_indices(len(ks), 1)
                rows.append(ks[r])
                cols.append(ks[c])
        rows = np.concatenate(rows) if rows else np.zeros(0, int)
        cols = np.concatenate(cols) if cols else np.zeros(0, int)
        w = _box_distance(self.plo[rows], self.phi[rows], self.plo[cols], self.phi[cols])
        gk = np.array(sorted({k for b in goal_boxes for k in self.nbr[b].values()}), int)
        g = np.asarray(goal, float)
        wg = _box_distance(self.plo[gk], self.phi[gk], g[None], g[None]) if len(gk) else np.zeros(0)
        # a zero-weight edge is dropped by scipy's sparse graph: the smallest positive float stands for it
        tiny = np.finfo(float).tiny
        G = coo_matrix((np.concatenate([np.maximum(w, tiny), np.maximum(wg, tiny)]),
                        (np.concatenate([rows, gk]), np.concatenate([cols, np.full(len(gk), m)]))),
                       shape=(m + 1, m + 1)).tocsr()
        d = dijkstra(G, directed=False, indices=m)[:m]
        return np.where(np.isfinite(d), np.maximum(d - 1e-12 * (1 + d), 0.0), np.inf)


def _chain_socp(start, goal, plo, phi, tail_floor: float | None):
    """min |x_1 - s| + sum |x_j+1 - x_j| + t, t >= |g - x_k| (and t >= tail_floor), x_j in [plo_j, phi_j]:
    (certified lower value, upper value: the exact length of the polyline, its points (k, 3))."""
    import clarabel
    import scipy.sparse as sp

    k = len(plo)
    nx = 3 * k
    n = nx + k + 1  # the points, then k legs before x_k and the tail
    rows, cols, vals, b = [], [], [], []
    # the portals: x <= phi, -x <= -plo
    eye = np.arange(nx)
    rows += [eye, nx + eye]
    cols += [eye, eye]
    vals += [np.ones(nx), -np.ones(nx)]
    b += [phi.reshape(-1), -plo.reshape(-1)]
    r = 2 * nx
    cones = [clarabel.NonnegativeConeT(2 * nx + (tail_floor is not None))]
    if tail_floor is not None:  # -t <= -D
        rows.append(np.array([r]))
        cols.append(np.array([n - 1]))
        vals.append(np.array([-1.0]))
        b.append(np.array([-tail_floor]))
        r += 1
    # legs: (t_j, x_j+1 - x_j) in the second-order cone, as s = b - A x: s = (t, c_next - c_prev)
    ends = [None, *range(k), None]
    for j in range(k + 1):
        rows.append(np.array([r]))
        cols.append(np.array([nx + j]))
        vals.append(np.array([-1.0]))
        const = np.zeros(3)
        a_, c_ = ends[j], ends[j + 1]
        if c_ is None:
            const += goal
        else:
            rows.append(r + 1 + np.arange(3))
            cols.append(3 * c_ + np.arange(3))
            vals.append(-np.ones(3))
        if a_ is None:
            const -= start
        else:
            rows.append(r + 1 + np.arange(3))
            cols.append(3 * a_ + np.arange(3))
            vals.append(np.ones(3))
        b += [np.zeros(1), const]
        cones.append(clarabel.SecondOrderConeT(4))
        r += 4
    A = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(r, n))
    bv = np.concatenate(b)
    q = np.ones(n)
    q[:nx] = 0.0
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = 1e-10
    settings.tol_feas = 1e-10
    sol = clarabel.DefaultSolver(sp.csc_matrix((n, n)), q, A, bv, cones, settings).solve()
    X = np.clip(np.asarray(sol.x)[:nx].reshape(k, 3), plo, phi) if len(sol.x) else (plo + phi) / 2
    P = np.vstack([start, X, goal])
    legs = np.linalg.norm(np.diff(P, axis=0), axis=1)
    upper = float(legs.sum()) if tail_floor is None else float(legs[:-1].sum() + max(legs[-1], tail_floor))
    lower = _dual_bound(np.asarray(sol.z), A, bv, q, 2 * nx + (tail_floor is not None), k + 1, plo, phi, start,
                        goal)
    return min(lower, upper), upper, X


def _dual_bound(z, A, b, q, n_nonneg: int, n_soc: int, plo, phi, start, goal) -> float:
    """A lower bound on min q'x s.t. b - A x in K from any dual point z: z projected onto K* (= K), then weak
    duality q'x >= -b'z + r'x with r = q + A'z, and r'x bounded below over the feasible x (points in their
    portals, legs between 0 and the largest distance those portals allow)."""
    if len(z) != len(b) or not np.all(np.isfinite(z)):
        return 0.0
    z = z.copy()
    z[:n_nonneg] = np.maximum(z[:n_nonneg], 0.0)
    for c in range(n_soc):  # projection onto the second-order cone {(t, u): |u| <= t}
        s = n_nonneg + 4 * c
        t, u = z[s], z[s + 1:s + 4]
        nu = float(np.linalg.norm(u))
        if nu <= t:
            continue
        if nu <= -t:
            z[s:s + 4] = 0.0
        else:
            a = (t + nu) / 2
            z[s], z[s + 1:s + 4] = a, a * u / nu
    r = q + A.T @ z
    k = len(plo)
    pts = np.vstack([start, plo, phi, goal])
    diam = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))
    xmin = np.concatenate([plo.reshape(-1), np.zeros(k + 1)])
    xmax = np.concatenate([phi.reshape(-1), np.full(k + 1, diam)])
    return float(-b @ z + np.sum(np.minimum(r * xmin, r * xmax)))


def length_bracket(fs: FreeSpace | None, start, goal, max_nodes: int = DEFAULT_NODES) -> LengthBracket:
    """The bracket on the shortest free path's length from start to goal (m) through the free boxes fs, by
    best-first branch and bound over box chains (module docstring), at most max_nodes SOCP solves."""
    t0 = time.process_time()
    s, g = np.asarray(start, float), np.asarray(goal, float)
    straight = float(np.linalg.norm(g - s))
    if fs is None or fs.n_boxes == 0:
        return LengthBracket(straight, np.inf, "straight line")
    lo, hi = fs.lo, fs.hi
    # the boxes a path from p may begin in (within 1e-6 m: a point on the margin's surface, rounded)
    inside = lambda p: np.flatnonzero(np.all((lo <= p + 1e-6) & (p - 1e-6 <= hi), axis=1))  # noqa: E731
    sb, gb = inside(s), inside(g)
    if not len(sb) or not len(gb):
        return LengthBracket(straight, np.inf, "straight line", cpu=time.process_time() - t0)
    if set(sb) & set(gb):  # one box holds both: the segment
        return LengthBracket(straight, straight, "exact", cpu=time.process_time() - t0)
    graph = _Graph(lo, hi, g, gb)
    goal_set = set(int(b) for b in gb)
    heap: list = []
    count = 0  # a tie-breaker, so heap entries never compare their chains
    for b in sb:
        heapq.heappush(heap, (straight, count, False, (int(b),), ()))
        count += 1
    upper, nodes = np.inf, 0
    while heap and nodes < max_nodes:
        bound, _, complete, chain, portals = heap[0]
        if complete or bound >= upper - 1e-9 * (1 + upper):
            break  # the smallest bound is a whole chain's own value (or the best one's): nothing open is shorter
        heapq.heappop(heap)
        for c, p in graph.nbr[chain[-1]].items():
            if c in chain:
                continue
            done = c in goal_set
            if not done and not np.isfinite(graph.D[p]):
                continue  # no way on to the goal from this portal
            ps = (*portals, p)
            idx = np.array(ps)
            lower, up, _ = _chain_socp(s, g, graph.plo[idx], graph.phi[idx], None if done else float(graph.D[p]))
            nodes += 1
            if done:
                upper = min(upper, up)
            # the parent's bound holds for every completion of it, this child's too
            heapq.heappush(heap, (max(lower, bound), count, done, (*chain, c), ps))
            count += 1
    cpu = time.process_time() - t0
    if not heap:
        return LengthBracket(np.inf, np.inf, "unreachable", nodes, cpu)
    lower = min(heap[0][0], upper)
    exact = np.isfinite(upper) and upper - lower <= 1e-6 * (1 + upper)
    return LengthBracket(lower, upper, "exact" if exact else "budget", nodes, cpu)


def _with_boxes(fs: FreeSpace | None, extra: tuple[np.ndarray, np.ndarray] | None) -> FreeSpace | None:
    """fs with the boxes extra = (lo, hi) (k, 3) m appended (their contacts are found by the search itself)."""
    if extra is None or not len(extra[0]):
        return fs
    lo, hi = (np.asarray(a, float).reshape(-1, 3) for a in extra)
    if fs is None:
        return FreeSpace(lo, hi, np.zeros((0, 2), int), np.zeros(0), (0.0, 0.0, 0.0), 0.0)
    return replace(fs, lo=np.vstack([fs.lo, lo]), hi=np.vstack([fs.hi, hi]))


def duration_bound(world, robot, start, goal, legs: float, vmax: float, amax: float, rest: bool = True,
                   max_nodes: int = DEFAULT_NODES, extra: tuple[np.ndarray, np.ndarray] | None = None
                   ) -> DurationBound:
    """T_lb for a trajectory whose free part runs from start to goal (m, valid for the robot with its margin)
    plus escape legs of `legs` m: the bracket on L in the exact free space (world.freespace), or, where the
    decomposition joins them only through closed contact (a passage exactly as wide as the grown robot), in the
    decomposition PINCH_TOL wider (a superset: still a bound); else the straight line.

    extra (lo, hi) (k, 3) m: boxes the trajectory may also use (free waypoints: the escape legs' corridor boxes,
    in which the bare robot flies from a start inside the margin); the search then runs over the free boxes and
    these together. Any curve from start to goal inside that union visits a chain of its boxes, so the module's
    argument holds for the union as it does for the free boxes (a superset of the curve's region: still a bound)."""
    t0 = time.process_time()
    br = length_bracket(_with_boxes(free_space(world, robot), extra), start, goal, max_nodes)
    if br.status == BoundStatus.UNREACHABLE:
        br = length_bracket(_with_boxes(free_space(world, robot, relax=PINCH_TOL), extra), start, goal, max_nodes)
    if br.status == BoundStatus.UNREACHABLE:
        br = LengthBracket(float(np.linalg.norm(np.asarray(goal, float) - np.asarray(start, float))), np.inf,
                           "straight line", br.nodes)
    br = LengthBracket(br.lower, br.upper, br.status, br.nodes, time.process_time() - t0)
    return DurationBound(rest_to_rest_time(br.lower + legs, vmax, amax, rest), br, float(legs), float(vmax),
                         float(amax), bool(rest))
