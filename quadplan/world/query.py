"""Checking a start/goal against a world and robot, and repairing one that is invalid only by the margin.

Rule: a start or goal is *repairable* when its centre lies inside the bounds and the bare robot box there
does not enter any obstacle; it is then moved to the nearest valid state (bounds shrunk by half extents
plus margin, obstacles grown by the same) that the bare robot can reach from it along a straight or an
axis-by-axis (L-shaped) path, and that escape path is reported so planners can prepend/append it.
Anything else is a QueryError.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ..errors import QueryError
from .geometry import ExactChecker, make_checker
from .model import Query, Robot, World


@dataclass(frozen=True, eq=False)
class Endpoint:
    """One end of a query after checking. escape: (k, 3) polyline from `original` to `position` (m)."""

    name: str
    original: np.ndarray
    position: np.ndarray
    escape: np.ndarray

    @property
    def moved(self) -> float:
        """Length of the escape path (m); 0 when the point was already valid."""
        return float(np.sum(np.linalg.norm(np.diff(self.escape, axis=0), axis=1))) if len(self.escape) > 1 else 0.0

    @property
    def repaired(self) -> bool:
        """True when the point had to be moved."""
        return len(self.escape) > 1

    def describe(self) -> str:
        """One line for the user."""
        o = ", ".join(f"{v:g}" for v in self.original)
        if not self.repaired:
            return f"{self.name} ({o}) valid"
        p = ", ".join(f"{v:.3f}" for v in self.position)
        return (f"{self.name} ({o}) repaired to ({p}): moved {self.moved:.3f} m along "
                f"{len(self.escape) - 1} segment(s) (it was inside the margin or the boundary rule)")


@dataclass(frozen=True, eq=False)
class CheckedQuery:
    """A query whose ends are valid for the robot (after repair)."""

    query: Query
    start: Endpoint
    goal: Endpoint


def _fmt(p) -> str:
    return "(" + ", ".join(f"{v:g}" for v in p) + ")"


def _inside_box(world: World, p, grow) -> int:
    inside = np.all((p > world.lo - grow) & (p < world.hi + grow), axis=1)
    idx = np.flatnonzero(inside)
    return int(idx[0]) if len(idx) else -1


def check_endpoint(name: str, p, world: World, robot: Robot, checker: ExactChecker | None = None,
                   bare: ExactChecker | None = None) -> Endpoint:
    """Validate (and if needed repair) one start or goal position (m)."""
    p = np.asarray(p, dtype=float).reshape(3)
    if not np.all(np.isfinite(p)):
        raise QueryError(f"{name} {_fmt(p)} is not a finite point")
    if np.any(p < world.bounds_lo) or np.any(p > world.bounds_hi):
        raise QueryError(f"{name} {_fmt(p)} is outside the bounds {_fmt(world.bounds_lo)} - "
                         f"{_fmt(world.bounds_hi)} of {world.source}; choose a point inside")
    k = _inside_box(world, p, np.asarray(robot.half_extents))
    if k >= 0:
        raise QueryError(f"{name} {_fmt(p)}: the robot box there overlaps obstacle {k} "
                         f"{_fmt(world.lo[k])} - {_fmt(world.hi[k])} of {world.source}; move it out")
    checker = checker or make_checker(world, robot)
    if checker.point_valid(p):
        return Endpoint(name, p, p, p[None, :])
    if checker.free_bounds_empty:
        raise QueryError(f"the robot plus margin ({robot.margin:g} m) does not fit inside the bounds of "
                         f"{world.source}; use a smaller --margin")
    bare = bare or make_checker(world, robot.bare(), bounds_shrink=0.0)
    for cand in _candidates(p, checker):
        escape = _escape(p, cand, bare)
        if escape is not None:
            return Endpoint(name, p, cand, escape)
    raise QueryError(f"{name} {_fmt(p)} is inside the {robot.margin:g} m safety margin and no nearby valid "
                     "point is reachable from it; move it or use a smaller --margin")


def _candidates(p: np.ndarray, checker: ExactChecker, depth: int = 4) -> list[np.ndarray]:
    """Valid points near p: p clamped into the free bounds, then pushed onto faces of the grown boxes."""
    flo, fhi = checker.free_lo, checker.free_hi
    ilo, ihi = checker.inflated_lo, checker.inflated_hi
    frontier = [np.clip(p, flo, fhi)]
    seen = {tuple(frontier[0])}
    found = []
    for _ in range(depth):
        nxt = []
        for c in frontier:
            if checker.point_valid(c):
                found.append(c)
                continue
            hits = np.flatnonzero(np.all((c > ilo) & (c < ihi), axis=1))
            for k in hits:
                for axis in range(3):
                    for face in (ilo[k, axis], ihi[k, axis]):
                        if not flo[axis] <= face <= fhi[axis]:
                            continue
                        c2 = c.copy()
                        c2[axis] = face
                        key = tuple(c2)
                        if key not in seen:
                            seen.add(key)
                            nxt.append(c2)
        frontier = nxt
    found.sort(key=lambda c: float(np.linalg.norm(c - p)))
    return found


def _escape(p: np.ndarray, target: np.ndarray, bare: ExactChecker) -> np.ndarray | None:
    """A straight or axis-by-axis polyline from p to target that the bare robot can fly, or None."""
    if bare.segment_valid(p, target):
        return np.array([p, target])
    for order in itertools.permutations(range(3)):
        pts = [p.copy()]
        for axis in order:
            if pts[-1][axis] != target[axis]:
                q = pts[-1].copy()
                q[axis] = target[axis]
                pts.append(q)
        poly = np.array(pts)
        if bare.path_valid(poly):
            return poly
    return None


def check_query(world: World, robot: Robot, query: Query | None = None) -> CheckedQuery:
    """Validate and repair both ends of the query (default: the world's own) for this robot."""
    from ..schema import check_arg

    check_arg(world, World, "check_query(world)", "load_world('maps/map1.txt')")
    check_arg(robot, Robot, "check_query(robot)", "Robot(margin=0.25)")
    check_arg(query, (Query, type(None)), "check_query(query)", "Query((1, 1, 1), (9, 1, 1)); None: the world's own")
    query = query if query is not None else world.query
    if query is None:
        raise QueryError(f"{world.source} has no start/goal; pass --start x,y,z --goal x,y,z")
    checker = make_checker(world, robot)
    bare = make_checker(world, robot.bare(), bounds_shrink=0.0)
    return CheckedQuery(query, check_endpoint("start", query.start, world, robot, checker, bare),
                        check_endpoint("goal", query.goal, world, robot, checker, bare))


def rotation_room(end: Endpoint, robot: Robot, checker: ExactChecker) -> Endpoint:
    """For SE3 planning: the endpoint moved, axis by axis, away from the faces it lies on or near, so that the
    grown box can turn there. At a point on the margin's surface (a repaired start or goal) any turn but about
    the face's normal leaves the free space, so a sampling planner meets it only from the few directions whose
    translation outruns the turn (how few: docs/notes/measurements.md). On each axis the point moves towards the
    middle of its free interval (the grown obstacles and the shrunk bounds along that axis) until it is
    |h + margin| - (h_i + margin) from both ends, the room every turn needs, or to the middle where the interval
    is narrower; each move is a straight leg at the axis-aligned attitude, checked exactly for the grown robot
    (so it keeps the full margin). Returns the endpoint with those legs added to its escape (towards the
    planner), or unchanged when it has that room."""
    grown = np.asarray(robot.inflation, float)
    need = float(np.linalg.norm(grown)) - grown
    p = np.array(end.position, float)
    legs = [p.copy()]
    ilo, ihi = checker.inflated_lo, checker.inflated_hi
    for axis in range(3):
        others = [k for k in range(3) if k != axis]
        across = np.all((ilo[:, others] < p[others]) & (ihi[:, others] > p[others]), axis=1)
        lo = max([float(checker.free_lo[axis])] + [float(h) for h in ihi[across, axis] if h <= p[axis]])
        hi = min([float(checker.free_hi[axis])] + [float(v) for v in ilo[across, axis] if v >= p[axis]])
        want = 0.5 * (lo + hi) if hi - lo < 2 * need[axis] else min(max(p[axis], lo + need[axis]), hi - need[axis])
        if want == p[axis]:
            continue
        q = p.copy()
        q[axis] = want
        if not (checker.point_valid(q) and checker.segment_valid(p, q)):  # cannot happen inside the interval
            continue
        p = q
        legs.append(p.copy())
    if len(legs) == 1:
        return end
    return Endpoint(end.name, end.original, p, np.vstack([end.escape, np.array(legs[1:])]))
