"""Safe flight corridors: one obstacle-free axis-aligned box per path segment (Btraj-style face growth).

Free space is the bounds shrunk by the robot's half extents + margin minus the open interiors of the obstacles
grown by the same (the exact checker's model), so a robot centre anywhere in a corridor box is valid.
A segment whose own bounding box is not free (a diagonal past a corner) is split until each piece's is.
Each box then grows face by face, in rounds of `step` m, until it meets an obstacle face, the free bounds or
the size limit (`max_grow` m beyond the segment on each side).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import TrajectoryError
from ..world.geometry import ExactChecker


@dataclass(frozen=True, eq=False)
class Corridor:
    """lo, hi (N, 3) m: one box per segment of `waypoints` (N+1, 3); consecutive boxes overlap.
    inserted (N+1,): waypoints the corridor added (splits), which the QP leaves free in the box overlap."""

    lo: np.ndarray
    hi: np.ndarray
    waypoints: np.ndarray
    inserted: np.ndarray | None = None

    def __post_init__(self):
        if self.inserted is None:
            object.__setattr__(self, "inserted", np.zeros(len(self.waypoints), bool))

    @property
    def free_joints(self) -> tuple[bool, ...]:
        """Interior joints the QP leaves free (inserted points)."""
        return tuple(bool(v) for v in self.inserted[1:-1])

    @property
    def n_boxes(self) -> int:
        """Number of boxes (= segments)."""
        return len(self.lo)

    def to_dict(self) -> dict:
        """JSON-ready form (corridor.json)."""
        return {"boxes": [{"lo": a.tolist(), "hi": b.tolist()} for a, b in zip(self.lo, self.hi, strict=True)],
                "waypoints": self.waypoints.tolist(), "inserted": self.inserted.tolist()}


def box_is_free(lo: np.ndarray, hi: np.ndarray, checker: ExactChecker) -> bool:
    """Exact: the closed box lies in the free bounds and meets no grown obstacle's open interior."""
    if np.any(lo < checker.free_lo) or np.any(hi > checker.free_hi) or np.any(lo > hi):
        return False
    ilo, ihi = checker.inflated_lo, checker.inflated_hi
    if len(ilo) == 0:
        return True
    return not bool(np.any(np.all((ilo < hi) & (ihi > lo), axis=1)))


def _split_until_free(a, b, checker, depth=0):
    """Split a valid segment at the planes of the grown obstacles its bounding box overlaps.

    Between two consecutive crossings the piece lies on one side of every such plane; since the segment
    never enters an obstacle's interior, on some axis the piece is then wholly outside that obstacle's slab,
    so the piece's bounding box misses it. Repeats for obstacles the smaller boxes still overlap.
    """
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    if box_is_free(lo, hi, checker):
        return [a, b]
    if depth > 8 or np.linalg.norm(b - a) < 1e-9:
        raise TrajectoryError("a path segment's neighbourhood is not free even after splitting; "
                              f"is the path valid for this robot and margin? segment {a} -> {b}")
    ilo, ihi = checker.inflated_lo, checker.inflated_hi
    hits = np.flatnonzero(np.all((ilo < hi) & (ihi > lo), axis=1))
    d = b - a
    ts = []
    for k in hits:
        for axis in range(3):
            if d[axis] != 0:
                for plane in (ilo[k, axis], ihi[k, axis]):
                    t = (plane - a[axis]) / d[axis]
                    if 1e-12 < t < 1 - 1e-12:
                        ts.append(t)
    for axis in range(3):  # the free bounds, too
        if d[axis] != 0:
            for plane in (checker.free_lo[axis], checker.free_hi[axis]):
                t = (plane - a[axis]) / d[axis]
                if 1e-12 < t < 1 - 1e-12:
                    ts.append(t)
    if not ts:
        raise TrajectoryError(f"path segment {a} -> {b} leaves free space; plan it with the same robot and margin")
    pts = [a] + [a + t * d for t in sorted(set(ts))] + [b]
    out = [a]
    for p, q in zip(pts[:-1], pts[1:], strict=True):
        out += _split_until_free(p, q, checker, depth + 1)[1:]
    return out


def _merge_splits(pts: list, checker: ExactChecker, max_piece: float | None) -> list:
    """Drop split points where the two pieces around one fit in one free bounding box (shortest pieces first).

    Splitting at every crossing plane leaves slivers (a diagonal past a corner crosses two planes close together),
    whose very short pieces the QP resolves poorly (docs/notes/measurements.md, "Trajectories"). Every merged
    piece still has a free bounding box, so containment is unchanged."""
    pts = list(pts)
    while len(pts) > 2:
        lengths = [float(np.linalg.norm(q - p)) for p, q in zip(pts[:-1], pts[1:], strict=True)]
        order = sorted(range(1, len(pts) - 1), key=lambda i: min(lengths[i - 1], lengths[i]))
        for i in order:
            a, b = pts[i - 1], pts[i + 1]
            if max_piece and np.linalg.norm(b - a) > max_piece:
                continue
            if box_is_free(np.minimum(a, b), np.maximum(a, b), checker):
                del pts[i]
                break
        else:
            break
    return pts


def _grow(lo, hi, checker: ExactChecker, limit_lo, limit_hi, step: float):
    """The box (lo, hi) grown by `step` per side in turn up to the caps (the free bounds and the limits) until an
    obstacle (inflated) or the cap stops each side. Only the obstacles that meet the cap's open interior can stop
    a side (the box never leaves the cap; one beyond it on an axis is neither ahead within reach nor across), so
    the others are dropped first, and with none left the box is the cap (on a 600-piece corridor in an empty
    world 5 ms against 0.7 s)."""
    lo, hi = lo.copy(), hi.copy()
    cap_lo = np.maximum(checker.free_lo, limit_lo)
    cap_hi = np.minimum(checker.free_hi, limit_hi)
    ilo, ihi = checker.inflated_lo, checker.inflated_hi
    if len(ilo):
        near = np.all((ilo < cap_hi) & (ihi > cap_lo), axis=1)
        ilo, ihi = ilo[near], ihi[near]
    if not len(ilo):
        return np.minimum(lo, cap_lo), np.maximum(hi, cap_hi)
    active = np.ones((3, 2), bool)
    while active.any():
        for axis in range(3):
            others = [k for k in range(3) if k != axis]
            # obstacles overlapping the box's cross-section (open overlap on the other two axes)
            across = np.all((ilo[:, others] < hi[others]) & (ihi[:, others] > lo[others]), axis=1) if len(ilo) \
                else np.zeros(0, bool)
            for side in (0, 1):
                if not active[axis, side]:
                    continue
                if side == 1:
                    target = min(hi[axis] + step, cap_hi[axis])
                    ahead = across & (ilo[:, axis] >= hi[axis]) if len(ilo) else across
                    if np.any(ahead):
                        target = min(target, float(ilo[ahead, axis].min()))
                    if target <= hi[axis]:
                        active[axis, side] = False
                    else:
                        hi[axis] = target
                else:
                    target = max(lo[axis] - step, cap_lo[axis])
                    ahead = across & (ihi[:, axis] <= lo[axis]) if len(ilo) else across
                    if np.any(ahead):
                        target = max(target, float(ihi[ahead, axis].max()))
                    if target >= lo[axis]:
                        active[axis, side] = False
                    else:
                        lo[axis] = target
    return lo, hi


def build_corridor(path: np.ndarray, checker: ExactChecker, *, max_grow: float = 2.0, step: float = 0.25,
                   max_piece: float | None = 3.0) -> Corridor:
    """Corridor boxes around a valid path (n, 3) m.

    Segments are split where their bounding box is not free, and into pieces of at most max_piece m (long
    pieces next to short ones make the min-snap weights T^(1-2r) span many orders of magnitude). Every box is
    verified free exactly (box_is_free) and contains its segment; consecutive boxes overlap.
    """
    path = np.asarray(path, float).reshape(-1, 3)
    if len(path) < 2:
        raise TrajectoryError("a corridor needs a path of at least 2 points")
    pts = [path[0]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        if np.all(a == b):
            continue
        if not checker.segment_valid(a, b):
            raise TrajectoryError(f"path segment {a.round(3).tolist()} -> {b.round(3).tolist()} is not "
                                  "collision-free for this robot and margin; plan it with the same settings")
        k = max(1, int(np.ceil(np.linalg.norm(b - a) / max_piece))) if max_piece else 1
        # the last end is b itself: a + (b - a) x 1 is not always b, and a point that is not a path point is an
        # inserted (free) joint (on HEAD 0b52755 one path point of map1's and one of map4's RRT* paths were)
        ends = [a + (b - a) * (j / k) for j in range(k)] + [b]
        for p, q in zip(ends[:-1], ends[1:], strict=True):
            pts += _merge_splits(_split_until_free(p, q, checker), checker, max_piece)[1:]
    wp = np.array(pts)
    orig = {tuple(p) for p in path}
    ins = np.array([tuple(p) not in orig for p in wp])  # every point the splitting added
    los, his = [], []
    for a, b in zip(wp[:-1], wp[1:], strict=True):
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        lo, hi = _grow(lo, hi, checker, lo - max_grow, hi + max_grow, step)
        if not box_is_free(lo, hi, checker):  # cannot happen by construction: fail loudly if it does
            raise TrajectoryError(f"corridor box {lo} - {hi} is not free (internal error)")
        los.append(lo)
        his.append(hi)
    return Corridor(np.array(los), np.array(his), wp, ins)


def boundary_corridor(path: np.ndarray, checker: ExactChecker) -> Corridor:
    """One 'box' per path segment equal to the free bounds: for formulations with no corridor (the report's)."""
    path = np.asarray(path, float).reshape(-1, 3)
    keep = np.concatenate([[True], np.any(np.diff(path, axis=0) != 0, axis=1)])
    path = path[keep]
    n = len(path) - 1
    return Corridor(np.tile(checker.free_lo, (n, 1)), np.tile(checker.free_hi, (n, 1)), path)


def _segment_interval(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Parameter intervals [t0, t1] of the segment a + t (b - a), t in [0, 1], inside each closed box (k,):
    t0 > t1 where it misses the box (the slab method)."""
    d = b - a
    with np.errstate(divide="ignore", invalid="ignore"):
        ta = (lo - a) / d
        tb = (hi - a) / d
    t_lo = np.where(d == 0, np.where((a >= lo) & (a <= hi), -np.inf, np.inf), np.minimum(ta, tb))
    t_hi = np.where(d == 0, np.where((a >= lo) & (a <= hi), np.inf, -np.inf), np.maximum(ta, tb))
    return np.maximum(t_lo.max(axis=1), 0.0), np.minimum(t_hi.min(axis=1), 1.0)


def decomposition_corridor(path: np.ndarray, free_lo: np.ndarray, free_hi: np.ndarray,
                           max_piece: float | None = 3.0) -> Corridor:
    """Corridor boxes taken from the exact free-space decomposition (free_lo, free_hi (n, 3) m, see
    quadplan.world.freespace): each segment of a valid path is covered, greedily, by the free boxes it passes
    through (each next box is the one that carries the segment furthest), split where it changes box and into
    pieces of at most max_piece m. The boxes are free by construction and usually far larger than boxes grown
    around the segment; consecutive ones share at least the point where the piece changes box."""
    path = np.asarray(path, float).reshape(-1, 3)
    if len(path) < 2:
        raise TrajectoryError("a corridor needs a path of at least 2 points")
    pts, los, his = [path[0]], [], []
    for a, b in zip(path[:-1], path[1:], strict=True):
        if np.all(a == b):
            continue
        t0, t1 = _segment_interval(a, b, free_lo, free_hi)
        t = 0.0
        while t < 1.0 - 1e-12:
            cand = np.flatnonzero((t0 <= t + 1e-12) & (t1 > t + 1e-12))
            if len(cand) == 0:
                raise TrajectoryError(f"path segment {a.round(3).tolist()} -> {b.round(3).tolist()} leaves the free "
                                      "space; plan it with the same robot and margin")
            k = int(cand[np.argmax(t1[cand])])
            t_next = min(1.0, float(t1[k]))
            seg = (t_next - t) * np.linalg.norm(b - a)
            n = max(1, int(np.ceil(seg / max_piece))) if max_piece else 1
            for j in range(1, n + 1):
                pts.append(a + (b - a) * (t + (t_next - t) * j / n) if not (j == n and t_next >= 1.0) else b)
                los.append(free_lo[k])
                his.append(free_hi[k])
            t = t_next
    wp = np.array(pts)
    orig = {tuple(p) for p in path}
    ins = np.array([tuple(p) not in orig for p in wp])
    return Corridor(np.array(los), np.array(his), wp, ins)
