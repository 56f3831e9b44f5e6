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

import time
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from .decompose import adjacency, components, locate, merge, split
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
        P = np.ascontiguousarray(np.atleast_2d(np.asarray(points, float)))
        return locate(P, self.lo, self.hi, 1e-12)

    def components(self) -> np.ndarray:
        """Connected-component label of every box (n,)."""
        e = np.asarray(self.edges, np.int64).reshape(-1, 2)
        return components(self.n_boxes, e[:, 0], e[:, 1])

    def connected(self, a, b) -> bool:
        """True when the robot centre can move from point a to point b inside the free space (m)."""
        ia, ib = self.locate([a, b])
        if ia < 0 or ib < 0:
            return False
        lab = self.components()
        return bool(lab[ia] == lab[ib])


class DecompositionTimeout(Exception):
    """The decomposition was cut off at its deadline (seconds spent, free leaves found so far)."""

    def __init__(self, seconds: float, leaves: int):
        super().__init__(f"the free-space decomposition was cut off after {seconds:.2f} s ({leaves} free leaves "
                         "found so far)")
        self.seconds, self.leaves = seconds, leaves


_CACHE: OrderedDict = OrderedDict()  # the last 16 decompositions, by world, robot and margin
_CACHE_SIZE = 16


def _build(flo, fhi, olo, ohi, half: tuple, margin: float, deadline: float) -> FreeSpace:
    if np.any(flo > fhi):
        z = np.zeros((0, 3))
        return FreeSpace(z, z, np.zeros((0, 2), int), np.zeros(0), half, margin)
    t0 = time.perf_counter()
    lo, hi, done = split(flo, fhi, olo, ohi, float(deadline))
    if not done:
        raise DecompositionTimeout(time.perf_counter() - t0, len(lo))
    lo, hi, done = merge(lo, hi, deadline) if len(lo) else (lo, hi, True)
    if not done or time.perf_counter() > deadline:
        raise DecompositionTimeout(time.perf_counter() - t0, len(lo))
    edges, areas = adjacency(lo, hi)
    for a in (lo, hi, edges, areas):
        a.setflags(write=False)
    return FreeSpace(lo, hi, edges, areas, half, margin)


def clear_cache() -> None:
    """Forget the cached decompositions (benchmarks time a cold one)."""
    _CACHE.clear()


def free_space(world: World, robot: Robot, relax: float = 0.0, deadline: float | None = None) -> FreeSpace:
    """The free space of the robot centre in world as free boxes and their adjacency (cached per world, robot
    and margin); relax (m): obstacles and bounds grown by that much less (PINCH_TOL: closed contact).
    deadline: a time.perf_counter() value; past it the decomposition stops and raises DecompositionTimeout
    (nothing is cached; a cached decomposition is returned whatever the deadline)."""
    infl = robot.inflation - float(relax)
    flo, fhi = world.bounds_lo + infl, world.bounds_hi - infl
    olo = np.ascontiguousarray(world.lo - infl, float)
    ohi = np.ascontiguousarray(world.hi + infl, float)
    half, margin = tuple(float(v) for v in robot.half_extents), float(robot.margin) - float(relax)
    key = (flo.astype(float).tobytes(), fhi.astype(float).tobytes(), olo.tobytes(), ohi.tobytes(), half, margin)
    hit = _CACHE.get(key)
    if hit is not None:
        _CACHE.move_to_end(key)
        return hit
    fs = _build(flo.astype(float), fhi.astype(float), olo, ohi, half, margin,
                np.inf if deadline is None else float(deadline))
    _CACHE[key] = fs
    while len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return fs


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
    margin_cut: bool = False  # the search for the connecting margin was cut off by the deadline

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
                   if self.connecting_margin is not None else
                   "the search for a margin that would connect them was cut off by the time limit"
                   if self.margin_cut else "not even the bare box (margin 0) gets through"))


# Touching is allowed (closed contact), so a passage exactly as wide as the grown robot is a passage; its free
# set has no volume, so no box of the decomposition holds it. It is found as the limit from below: start and
# goal are connected in the closed free space at margin m iff they are at m - PINCH_TOL (the nested compact
# free sets' intersection is the closed free space at m), exact up to PINCH_TOL m.
PINCH_TOL = 1e-9


def reachability(world: World, robot: Robot, start, goal, tol: float = 1e-4,
                 deadline: float | None = None) -> Reachability:
    """Exact connectivity of start and goal in the free space (closed contact: a passage exactly as wide as the
    grown robot connects, `pinch`); when they are not connected, bisection on the margin (each step an exact
    decomposition) finds the largest margin that connects them, to tol m. deadline (time.perf_counter()): the
    decompositions stop there: DecompositionTimeout before the verdict; a bisection cut off after it keeps the
    verdict and the margin interval it had reached (`margin_cut`)."""
    fs = free_space(world, robot, deadline=deadline)
    if fs.connected(start, goal):
        return Reachability(True, robot.margin, fs.n_boxes)
    if free_space(world, robot, relax=PINCH_TOL, deadline=deadline).connected(start, goal):
        return Reachability(True, robot.margin, fs.n_boxes, robot.margin, pinch=True)

    def ok(m: float) -> bool:
        return free_space(world, Robot(robot.half_extents, m), deadline=deadline).connected(start, goal)

    try:
        if not ok(0.0):
            return Reachability(False, robot.margin, fs.n_boxes)
        a, b = 0.0, float(robot.margin)
        while b - a > tol:
            mid = (a + b) / 2
            a, b = (mid, b) if ok(mid) else (a, mid)
    except DecompositionTimeout:  # the verdict stands (not connected); the margin search is left where it was
        return Reachability(False, robot.margin, fs.n_boxes, None, margin_cut=True)
    return Reachability(False, robot.margin, fs.n_boxes, a)
