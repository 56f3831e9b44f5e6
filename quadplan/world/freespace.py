"""The exact free space of a box world as a set of axis-aligned boxes with their adjacency graph.

For an axis-aligned robot box plus margin, the free space of its centre is the bounds shrunk by the inflation
(half extents + margin) minus the open interiors of the obstacles grown by the same: a union of boxes. It is
decomposed by recursive splitting (a k-d tree over the obstacles' faces): a region that meets no grown obstacle
is a free box; one that lies inside a grown obstacle is dropped; any other region is split at the median of the
obstacle faces strictly inside it, on the axis with the most of them. Every split is at an obstacle face, so
each leaf is wholly free or wholly inside an obstacle: the free leaves cover the free space exactly (every free
point is in some box, no box meets an obstacle's open interior). Neighbouring free leaves with the same cross
section are then merged, axis by axis, until none is left to merge. Two boxes are adjacent when they share a
face of positive area; the graph's connected components answer "is the goal reachable" exactly.

Touching is allowed (ExactChecker's and ObbChecker's convention; python-fcl calls exact face contact a collision,
so tests compare against it with a box 1 nm smaller): boxes are closed, obstacles open.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .model import Robot, World


@dataclass(frozen=True, eq=False)
class FreeSpace:
    """Free boxes lo, hi (n, 3) m of the robot centre, adjacency edges (m, 2) with the shared face areas (m,)
    m^2, and the robot and margin they were built for."""

    lo: np.ndarray
    hi: np.ndarray
    edges: np.ndarray
    areas: np.ndarray
    half_extents: tuple[float, float, float]
    margin: float

    @property
    def n_boxes(self) -> int:
        """Number of free boxes."""
        return len(self.lo)

    def locate(self, points) -> np.ndarray:
        """Index of a free box containing each point (closed boxes), or -1: (k,)."""
        P = np.atleast_2d(np.asarray(points, float))
        inside = np.all((P[:, None, :] >= self.lo[None] - 1e-12) & (P[:, None, :] <= self.hi[None] + 1e-12),
                        axis=2)
        found = inside.any(axis=1)
        return np.where(found, inside.argmax(axis=1), -1)

    def components(self) -> np.ndarray:
        """Connected-component label of every box (n,)."""
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components

        n = self.n_boxes
        if n == 0:
            return np.zeros(0, int)
        e = self.edges
        g = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n)) if len(e) else coo_matrix((n, n))
        return connected_components(g, directed=False)[1]

    def connected(self, a, b) -> bool:
        """True when the robot centre can move from point a to point b inside the free space (m)."""
        ia, ib = self.locate([a, b])
        if ia < 0 or ib < 0:
            return False
        lab = self.components()
        return bool(lab[ia] == lab[ib])


def _overlapping(lo, hi, olo, ohi):
    return np.flatnonzero(np.all((olo < hi) & (ohi > lo), axis=1))


def _decompose(flo, fhi, olo, ohi) -> tuple[np.ndarray, np.ndarray]:
    """Free leaves of the region [flo, fhi] among open obstacles (olo, ohi)."""
    out_lo, out_hi = [], []
    stack = [(flo, fhi, _overlapping(flo, fhi, olo, ohi))]
    while stack:
        lo, hi, idx = stack.pop()
        if len(idx) == 0:
            out_lo.append(lo)
            out_hi.append(hi)
            continue
        a, b = olo[idx], ohi[idx]
        if np.any(np.all((a <= lo) & (b >= hi), axis=1)):
            continue  # inside one obstacle
        best = None
        for axis in range(3):
            faces = np.concatenate([a[:, axis], b[:, axis]])
            faces = faces[(faces > lo[axis]) & (faces < hi[axis])]
            if len(faces) and (best is None or len(faces) > best[1]):
                best = (axis, len(faces), faces)
        if best is None:  # cannot happen: an overlapping obstacle that does not contain the region has a face in it
            raise AssertionError("free-space decomposition: no split plane")
        axis, _, faces = best
        plane = float(np.sort(faces)[len(faces) // 2])
        l_hi, r_lo = hi.copy(), lo.copy()
        l_hi[axis] = plane
        r_lo[axis] = plane
        for s_lo, s_hi in ((lo, l_hi), (r_lo, hi)):
            sub = idx[np.all((olo[idx] < s_hi) & (ohi[idx] > s_lo), axis=1)]
            stack.append((s_lo, s_hi, sub))
    return np.array(out_lo).reshape(-1, 3), np.array(out_hi).reshape(-1, 3)


def _merge(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Merge boxes that share a whole face (same extent on the other two axes), axis by axis, until stable."""
    changed = True
    while changed and len(lo) > 1:
        changed = False
        for axis in range(3):
            o = [k for k in range(3) if k != axis]
            key = np.column_stack([lo[:, o], hi[:, o]])
            order = np.lexsort((lo[:, axis], *key.T[::-1]))
            lo, hi, key = lo[order], hi[order], key[order]
            keep_lo, keep_hi = [lo[0].copy()], [hi[0].copy()]
            for i in range(1, len(lo)):
                if np.array_equal(key[i], key[i - 1]) and lo[i, axis] == keep_hi[-1][axis]:
                    keep_hi[-1][axis] = hi[i, axis]
                    changed = True
                else:
                    keep_lo.append(lo[i].copy())
                    keep_hi.append(hi[i].copy())
            lo, hi = np.array(keep_lo), np.array(keep_hi)
    return lo, hi


def _adjacency(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairs of boxes sharing a face of positive area, and that area (m^2)."""
    pairs, areas = [], []
    for axis in range(3):
        o = [k for k in range(3) if k != axis]
        by_hi: dict[float, list[int]] = {}
        for i, v in enumerate(hi[:, axis]):
            by_hi.setdefault(float(v), []).append(i)
        for j, v in enumerate(lo[:, axis]):
            for i in by_hi.get(float(v), ()):
                w = np.minimum(hi[i, o], hi[j, o]) - np.maximum(lo[i, o], lo[j, o])
                if np.all(w > 0):
                    pairs.append((i, j))
                    areas.append(float(w[0] * w[1]))
    return np.array(pairs, int).reshape(-1, 2), np.array(areas, float)


@lru_cache(maxsize=16)
def _cached(flo: bytes, fhi: bytes, olo: bytes, ohi: bytes, n: int, half: tuple, margin: float) -> FreeSpace:
    flo_, fhi_ = np.frombuffer(flo), np.frombuffer(fhi)
    olo_, ohi_ = np.frombuffer(olo).reshape(n, 3), np.frombuffer(ohi).reshape(n, 3)
    if np.any(flo_ > fhi_):
        z = np.zeros((0, 3))
        return FreeSpace(z, z, np.zeros((0, 2), int), np.zeros(0), half, margin)
    lo, hi = _decompose(flo_.copy(), fhi_.copy(), olo_, ohi_)
    lo, hi = _merge(lo, hi) if len(lo) else (lo, hi)
    edges, areas = _adjacency(lo, hi)
    for a in (lo, hi, edges, areas):
        a.setflags(write=False)
    return FreeSpace(lo, hi, edges, areas, half, margin)


def free_space(world: World, robot: Robot, relax: float = 0.0) -> FreeSpace:
    """The free space of the robot centre in world as free boxes and their adjacency (cached per world, robot
    and margin); relax (m): obstacles and bounds grown by that much less (PINCH_TOL: closed contact)."""
    infl = robot.inflation - float(relax)
    flo, fhi = world.bounds_lo + infl, world.bounds_hi - infl
    olo = np.ascontiguousarray(world.lo - infl, float)
    ohi = np.ascontiguousarray(world.hi + infl, float)
    return _cached(flo.astype(float).tobytes(), fhi.astype(float).tobytes(), olo.tobytes(), ohi.tobytes(),
                   len(olo), tuple(float(v) for v in robot.half_extents), float(robot.margin) - float(relax))


@dataclass(frozen=True)
class Reachability:
    """Whether start and goal (m) are connected for the robot at its margin (m); if not, the largest margin
    (m) at which they are (None when not even the bare box connects them): the narrowest passage between
    them admits the robot box grown by that margin and no more."""

    connected: bool
    margin: float
    boxes: int
    connecting_margin: float | None = None
    pinch: bool = False  # connected only through closed contact: a passage exactly as wide as the grown robot

    def describe(self) -> str:
        """One line for `maps check` and plan notes."""
        if self.connected and self.pinch:
            return (f"start and goal connect only through a passage exactly as wide as the grown robot (touching "
                    f"on both sides, allowed: closed contact, to {PINCH_TOL:g} m; {self.boxes} free boxes of "
                    "positive width do not connect them); a sampling planner finds such a passage with "
                    "probability 0")
        if self.connected:
            return f"free space: {self.boxes} boxes; start and goal are connected"
        return (f"the free space ({self.boxes} boxes) does not connect start and goal at margin {self.margin:g} m; "
                + (f"they connect with a margin up to {self.connecting_margin:.4f} m"
                   if self.connecting_margin is not None else "not even the bare box (margin 0) gets through"))


# Touching is allowed (closed contact), so a passage exactly as wide as the grown robot is a passage; its free
# set has no volume, so no box of the decomposition holds it. It is found as the limit from below: start and
# goal are connected in the closed free space at margin m iff they are at m - PINCH_TOL (the nested compact
# free sets' intersection is the closed free space at m), exact up to PINCH_TOL m.
PINCH_TOL = 1e-9


def reachability(world: World, robot: Robot, start, goal, tol: float = 1e-4) -> Reachability:
    """Exact connectivity of start and goal in the free space (closed contact: a passage exactly as wide as the
    grown robot connects, `pinch`); when they are not connected, bisection on the margin (each step an exact
    decomposition) finds the largest margin that connects them, to tol m."""
    fs = free_space(world, robot)
    if fs.connected(start, goal):
        return Reachability(True, robot.margin, fs.n_boxes)
    if free_space(world, robot, relax=PINCH_TOL).connected(start, goal):
        return Reachability(True, robot.margin, fs.n_boxes, robot.margin, pinch=True)

    def ok(m: float) -> bool:
        return free_space(world, Robot(robot.half_extents, m)).connected(start, goal)

    if not ok(0.0):
        return Reachability(False, robot.margin, fs.n_boxes)
    a, b = 0.0, float(robot.margin)
    while b - a > tol:
        mid = (a + b) / 2
        a, b = (mid, b) if ok(mid) else (a, mid)
    return Reachability(False, robot.margin, fs.n_boxes, a)
