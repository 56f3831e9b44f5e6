"""Exact collision tests for the axis-aligned robot box against box obstacles (compiled: quadplan._aot; a
uniform-grid broadphase).

Model: the robot is an axis-aligned box of half extents h plus a margin m. Its centre p is valid when
 - p lies in the bounds shrunk by h + m (closed: touching the shrunk bounds is allowed), and
 - p lies outside the *open* interior of every obstacle grown by h + m per axis (Minkowski sum of two
   axis-aligned boxes: exact for the box robot; a Chebyshev-style margin). Touching a grown face is free,
   the same convention as python-fcl, so a path may graze a face but never enter an obstacle.
A straight segment is valid when its two ends are valid (the free bounds are convex) and it meets no
grown box's interior (slab test on open intervals: a segment that grazes a face, or passes exactly
between two boxes that share a face, is decided exactly).

Everything is packed into one float64 and one int64 array, so a compiled call passes two arrays (its dispatch
cost: docs/notes/measurements.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._aot import kernel
from .model import Robot, World

_F_HEADER = 12  # free lo (3), free hi (3), grid origin (3), cell size (3)
_I_HEADER = 5  # dims (3), n boxes, n cells


@kernel(inline="always")
def _open_box_hit(x, y, z, F, k, n):
    b = _F_HEADER + 3 * k
    t = _F_HEADER + 3 * n + 3 * k
    return F[b] < x < F[t] and F[b + 1] < y < F[t + 1] and F[b + 2] < z < F[t + 2]


@kernel("f8 f8 f8 f8[:] i8[:] -> b1")
def point_free(x, y, z, F, I):
    """True when a robot centred at (x, y, z) is valid (see module docstring)."""
    if not (F[0] <= x <= F[3] and F[1] <= y <= F[4] and F[2] <= z <= F[5]):
        return False
    n = I[3]
    ix = min(max(int((x - F[6]) / F[9]), 0), I[0] - 1)
    iy = min(max(int((y - F[7]) / F[10]), 0), I[1] - 1)
    iz = min(max(int((z - F[8]) / F[11]), 0), I[2] - 1)
    c = (ix * I[1] + iy) * I[2] + iz
    s0 = _I_HEADER + I[4] + 1
    for j in range(I[_I_HEADER + c], I[_I_HEADER + c + 1]):
        if _open_box_hit(x, y, z, F, I[s0 + j], n):
            return False
    return True


@kernel(inline="always")
def _segment_hits_box(ax, ay, az, dx, dy, dz, F, k, n):
    """Open-box slab test: True when the segment a + t d, t in [0, 1] (m), meets the open interior of the
    k-th of the n grown boxes packed in F. Unrolled per axis on purpose (docs/notes/measurements.md)."""
    b = _F_HEADER + 3 * k
    t = _F_HEADER + 3 * n + 3 * k
    lo_t = 0.0
    hi_t = 1.0
    # x
    if dx == 0.0:
        if not (F[b] < ax < F[t]):
            return False
    else:
        t1 = (F[b] - ax) / dx
        t2 = (F[t] - ax) / dx
        if t1 > t2:
            t1, t2 = t2, t1
        lo_t = max(lo_t, t1)
        hi_t = min(hi_t, t2)
        if lo_t >= hi_t:
            return False
    if dy == 0.0:
        if not (F[b + 1] < ay < F[t + 1]):
            return False
    else:
        t1 = (F[b + 1] - ay) / dy
        t2 = (F[t + 1] - ay) / dy
        if t1 > t2:
            t1, t2 = t2, t1
        lo_t = max(lo_t, t1)
        hi_t = min(hi_t, t2)
        if lo_t >= hi_t:
            return False
    if dz == 0.0:
        if not (F[b + 2] < az < F[t + 2]):
            return False
    else:
        t1 = (F[b + 2] - az) / dz
        t2 = (F[t + 2] - az) / dz
        if t1 > t2:
            t1, t2 = t2, t1
        lo_t = max(lo_t, t1)
        hi_t = min(hi_t, t2)
        if lo_t >= hi_t:
            return False
    return True


@kernel("f8 f8 f8 f8 f8 f8 f8[:] i8[:] -> b1")
def segment_free(ax, ay, az, bx, by, bz, F, I):
    """True when the robot translating straight from a to b stays valid (exact, no sampling)."""
    if not (F[0] <= ax <= F[3] and F[1] <= ay <= F[4] and F[2] <= az <= F[5]):
        return False
    if not (F[0] <= bx <= F[3] and F[1] <= by <= F[4] and F[2] <= bz <= F[5]):
        return False
    n = I[3]
    dx = bx - ax
    dy = by - ay
    dz = bz - az
    s0 = _I_HEADER + I[4] + 1
    nx, ny, nz = I[0], I[1], I[2]
    # Amanatides-Woo traversal of the grid cells the segment crosses.
    gx = (ax - F[6]) / F[9]
    gy = (ay - F[7]) / F[10]
    gz = (az - F[8]) / F[11]
    ix = min(max(int(gx), 0), nx - 1)
    iy = min(max(int(gy), 0), ny - 1)
    iz = min(max(int(gz), 0), nz - 1)
    ex = min(max(int((bx - F[6]) / F[9]), 0), nx - 1)
    ey = min(max(int((by - F[7]) / F[10]), 0), ny - 1)
    ez = min(max(int((bz - F[8]) / F[11]), 0), nz - 1)
    inf = 1e300
    if dx > 0:
        sx, tdx, tmx = 1, F[9] / dx, ((ix + 1) - gx) * F[9] / dx
    elif dx < 0:
        sx, tdx, tmx = -1, -F[9] / dx, (gx - ix) * F[9] / -dx
    else:
        sx, tdx, tmx = 0, inf, inf
    if dy > 0:
        sy, tdy, tmy = 1, F[10] / dy, ((iy + 1) - gy) * F[10] / dy
    elif dy < 0:
        sy, tdy, tmy = -1, -F[10] / dy, (gy - iy) * F[10] / -dy
    else:
        sy, tdy, tmy = 0, inf, inf
    if dz > 0:
        sz, tdz, tmz = 1, F[11] / dz, ((iz + 1) - gz) * F[11] / dz
    elif dz < 0:
        sz, tdz, tmz = -1, -F[11] / dz, (gz - iz) * F[11] / -dz
    else:
        sz, tdz, tmz = 0, inf, inf
    steps = abs(ex - ix) + abs(ey - iy) + abs(ez - iz) + 1
    for _ in range(steps):
        c = (ix * ny + iy) * nz + iz
        for j in range(I[_I_HEADER + c], I[_I_HEADER + c + 1]):
            if _segment_hits_box(ax, ay, az, dx, dy, dz, F, I[s0 + j], n):
                return False
        if ix == ex and iy == ey and iz == ez:
            break
        # step along the axis whose boundary comes first (never past the end cell on that axis)
        if tmx <= tmy and tmx <= tmz and ix != ex:
            ix += sx
            tmx += tdx
        elif tmy <= tmz and iy != ey:
            iy += sy
            tmy += tdy
        elif iz != ez:
            iz += sz
            tmz += tdz
        elif ix != ex:
            ix += sx
            tmx += tdx
        else:
            iy += sy
            tmy += tdy
    return True


@kernel("f8[:,:] f8[:] i8[:] -> b1[:]")
def points_free(P, F, I):
    """Vectorised point_free over P (n, 3)."""
    out = np.empty(P.shape[0], dtype=np.bool_)
    for i in range(P.shape[0]):
        out[i] = point_free(P[i, 0], P[i, 1], P[i, 2], F, I)
    return out


@kernel("f8[:,:] f8[:,:] f8[:] i8[:] -> b1[:]")
def segments_free(A, B, F, I):
    """Vectorised segment_free over A, B (n, 3)."""
    out = np.empty(A.shape[0], dtype=np.bool_)
    for i in range(A.shape[0]):
        out[i] = segment_free(A[i, 0], A[i, 1], A[i, 2], B[i, 0], B[i, 1], B[i, 2], F, I)
    return out


@kernel("f8 f8 f8 f8 f8 f8 f8[:] i8[:] -> b1")
def segment_free_brute(ax, ay, az, bx, by, bz, F, I):
    """The same as segment_free without the broadphase (every box tested); a benchmark baseline."""
    if not (F[0] <= ax <= F[3] and F[1] <= ay <= F[4] and F[2] <= az <= F[5]):
        return False
    if not (F[0] <= bx <= F[3] and F[1] <= by <= F[4] and F[2] <= bz <= F[5]):
        return False
    n = I[3]
    for k in range(n):
        if _segment_hits_box(ax, ay, az, bx - ax, by - ay, bz - az, F, k, n):
            return False
    return True


@kernel("f8 f8 f8 f8[:] i8[:] -> b1")
def point_free_brute(x, y, z, F, I):
    """The same as point_free without the broadphase; a benchmark baseline."""
    if not (F[0] <= x <= F[3] and F[1] <= y <= F[4] and F[2] <= z <= F[5]):
        return False
    n = I[3]
    for k in range(n):
        if _open_box_hit(x, y, z, F, k, n):
            return False
    return True


@dataclass(frozen=True, eq=False)
class ExactChecker:
    """Exact validity tests for one world and robot. F, I: packed arrays for the compiled kernels.

    inflated_lo/hi (n, 3): obstacles grown by the robot's half extents plus margin (m).
    free_lo/hi (3,): the bounds shrunk by the same amount; the robot centre must stay inside (m).
    """

    world: World
    robot: Robot
    inflated_lo: np.ndarray
    inflated_hi: np.ndarray
    free_lo: np.ndarray
    free_hi: np.ndarray
    F: np.ndarray
    I: np.ndarray

    def point_valid(self, p) -> bool:
        """One position (m, 3 values)."""
        return bool(point_free(float(p[0]), float(p[1]), float(p[2]), self.F, self.I))

    def segment_valid(self, a, b) -> bool:
        """One straight motion from a to b (m)."""
        return bool(segment_free(float(a[0]), float(a[1]), float(a[2]), float(b[0]), float(b[1]),
                                 float(b[2]), self.F, self.I))

    def points_valid(self, P) -> np.ndarray:
        """Positions (n, 3) m -> (n,) bool."""
        return points_free(np.ascontiguousarray(P, dtype=float).reshape(-1, 3), self.F, self.I)

    def segments_valid(self, A, B) -> np.ndarray:
        """Segments from A (n, 3) to B (n, 3) m -> (n,) bool."""
        A = np.ascontiguousarray(A, dtype=float).reshape(-1, 3)
        B = np.ascontiguousarray(B, dtype=float).reshape(-1, 3)
        return segments_free(A, B, self.F, self.I)

    def path_valid(self, path) -> bool:
        """Every segment of a polyline (n, 3) m is valid."""
        path = np.asarray(path, dtype=float).reshape(-1, 3)
        if len(path) == 1:
            return self.point_valid(path[0])
        return bool(np.all(self.segments_valid(path[:-1], path[1:])))

    @property
    def free_bounds_empty(self) -> bool:
        """True when the robot plus margin does not fit inside the bounds at all."""
        return bool(np.any(self.free_lo > self.free_hi))


@kernel("f8[:,:] f8[:,:] f8[:] f8[:] i8[:] f8 f8[:] -> i8[:] i8[:]")
def _bin_boxes(ilo, ihi, origin, size, dims, pad, ext):
    """The uniform grid's cell lists: starts (cells + 1,) and items, each cell's boxes in increasing order (a
    counting sort; a box entirely outside the bounds is listed nowhere)."""
    n = ilo.shape[0]
    ncell = dims[0] * dims[1] * dims[2]
    A = np.zeros((n, 3), dtype=np.int64)
    B = np.full((n, 3), -1, dtype=np.int64)
    counts = np.zeros(ncell + 1, dtype=np.int64)
    for k in range(n):
        out = False
        for ax in range(3):
            if ihi[k, ax] < origin[ax] or ilo[k, ax] > origin[ax] + ext[ax]:
                out = True
        if out:
            continue
        for ax in range(3):
            a = np.floor((ilo[k, ax] - pad - origin[ax]) / size[ax])
            b = np.floor((ihi[k, ax] + pad - origin[ax]) / size[ax])
            A[k, ax] = int(min(max(a, 0.0), dims[ax] - 1))
            B[k, ax] = int(min(max(b, 0.0), dims[ax] - 1))
        for i in range(A[k, 0], B[k, 0] + 1):
            for j in range(A[k, 1], B[k, 1] + 1):
                base = (i * dims[1] + j) * dims[2]
                for m in range(A[k, 2], B[k, 2] + 1):
                    counts[base + m + 1] += 1
    starts = np.cumsum(counts)
    items = np.empty(starts[ncell], dtype=np.int64)
    fill = starts[:ncell].copy()
    for k in range(n):
        for i in range(A[k, 0], B[k, 0] + 1):
            for j in range(A[k, 1], B[k, 1] + 1):
                base = (i * dims[1] + j) * dims[2]
                for m in range(A[k, 2], B[k, 2] + 1):
                    items[fill[base + m]] = k
                    fill[base + m] += 1
    return starts, items


def make_checker(world: World, robot: Robot, *, cells_per_box: float = 4.0, max_cells: int = 1 << 18,
                 bounds_shrink=None) -> ExactChecker:
    """Build the exact checker: inflate the boxes, shrink the bounds, bin boxes into a uniform grid.

    The grid has about cells_per_box x n cells over the bounds (at most max_cells); each grown box is
    listed in every cell it overlaps (padded by a hair so round-off at cell faces cannot drop a box).
    bounds_shrink (m, 3 values) overrides how far the bounds shrink (default: half extents + margin).
    """
    infl = robot.inflation
    shrink = infl if bounds_shrink is None else np.broadcast_to(np.asarray(bounds_shrink, float), (3,))
    ilo = world.lo - infl
    ihi = world.hi + infl
    flo = world.bounds_lo + shrink
    fhi = world.bounds_hi - shrink
    n = len(ilo)
    origin = world.bounds_lo.astype(float)
    ext = np.maximum(world.extent, 1e-9)
    target = min(max(1.0, cells_per_box * n), max_cells)
    cell = (float(np.prod(ext)) / target) ** (1 / 3)
    dims = np.maximum(1, np.minimum(np.ceil(ext / cell), 1 << 12)).astype(np.int64)
    while np.prod(dims) > max_cells:
        dims = np.maximum(1, dims // 2)
    size = ext / dims
    pad = 1e-9 * float(np.max(ext))
    starts, items = _bin_boxes(np.ascontiguousarray(ilo, float), np.ascontiguousarray(ihi, float), origin,
                               np.asarray(size, float), dims.astype(np.int64), pad, np.asarray(ext, float))
    I = np.concatenate([dims, [n, int(np.prod(dims))], starts, items]).astype(np.int64)
    F = np.concatenate([flo, fhi, origin, size, ilo.ravel(), ihi.ravel()]).astype(float)
    for arr in (F, I, ilo, ihi, flo, fhi):
        arr.setflags(write=False)
    return ExactChecker(world, robot, ilo, ihi, flo, fhi, F, I)


@kernel("f8 f8 f8 f8[:] i8[:] -> f8")
def point_clearance(x, y, z, F, I):
    """Euclidean distance (m) from a robot centre to the nearest grown obstacle: how far beyond the margin
    the robot box is from any obstacle (0 when touching or inside). inf in an empty world."""
    n = I[3]
    best = np.inf
    for k in range(n):
        b = _F_HEADER + 3 * k
        t = _F_HEADER + 3 * n + 3 * k
        gx = max(F[b] - x, 0.0, x - F[t])
        gy = max(F[b + 1] - y, 0.0, y - F[t + 1])
        gz = max(F[b + 2] - z, 0.0, z - F[t + 2])
        d = gx * gx + gy * gy + gz * gz
        if d < best:
            best = d
    return np.sqrt(best)


@kernel("f8[:,:] f8[:,:] f8[:,:] f8[:,:] f8 -> f8[:]")
def box_distances_capped(C, H, LO, HI, cap):
    """min(distance, cap) (m) from each box [C_i - H_i, C_i + H_i] (C, H (n, 3)) to the boxes [LO_k, HI_k]
    (m, 3), which must be sorted by LO[:, 0]; 0 where they touch or overlap. Only boxes whose x-extent comes
    within cap are visited (a sweep over x), so a long flight in a large world costs O(n (log m + boxes near
    it)) instead of O(n m); cap = inf visits all. Values >= cap mean "at least cap"."""
    n, m = C.shape[0], LO.shape[0]
    out = np.full(n, cap)
    if m == 0:
        return out
    widest = 0.0
    for k in range(m):
        widest = max(widest, HI[k, 0] - LO[k, 0])
    xs = LO[:, 0]
    for i in range(n):
        a, b = C[i, 0] - H[i, 0], C[i, 0] + H[i, 0]
        first = np.searchsorted(xs, a - cap - widest)
        last = np.searchsorted(xs, b + cap, side="right")
        best = cap * cap
        for k in range(first, last):
            gx = max(LO[k, 0] - b, 0.0, a - HI[k, 0])
            gy = max(LO[k, 1] - C[i, 1] - H[i, 1], 0.0, C[i, 1] - H[i, 1] - HI[k, 1])
            gz = max(LO[k, 2] - C[i, 2] - H[i, 2], 0.0, C[i, 2] - H[i, 2] - HI[k, 2])
            d = gx * gx + gy * gy + gz * gz
            if d < best:
                best = d
        out[i] = math.sqrt(best)
    return out


def load_kernels() -> None:
    """Load (or compile once per machine) the collision kernels for the types every check passes. Loading
    is mostly LLVM work in C, which releases the GIL: a caller can do it in a thread beside its imports."""
    F = np.zeros(_F_HEADER + 6)
    F[3:6] = 1.0
    F[9:12] = 1.0
    I = np.array([1, 1, 1, 0, 1, 0, 0], dtype=np.int64)
    F.setflags(write=False)  # as make_checker leaves them: read-only arrays are their own numba type
    I.setflags(write=False)
    p = np.full((1, 3), 0.5)
    _bin_boxes(np.zeros((1, 3)), np.ones((1, 3)), np.zeros(3), np.ones(3), np.ones(3, np.int64), 1e-9, np.ones(3))
    point_free(0.5, 0.5, 0.5, F, I)
    segment_free(0.5, 0.5, 0.5, 0.6, 0.6, 0.6, F, I)
    points_free(p, F, I)
    segments_free(p, p, F, I)
