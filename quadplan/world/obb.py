"""The oriented robot box against the world, compiled: SE3 planning's validity and motion checks.

pose: the separating-axis test (Ericson, Real-Time Collision Detection, 4.4.1: the 3 world axes, the 3 box
axes and their 9 cross products) of the robot box grown by the margin, at its attitude, against each
axis-aligned obstacle near it (obstacles sorted by x; only those whose x-extent overlaps the box's bounding
box are visited), and the bounds rule of FclScene (the box's axis-aligned bounding box inside the bounds).
motion: conservative advancement along a straight translation with slerped rotation (steps as long as the
room around the box; the exact grown-box test of FclScene.motion_valid where the room is small), so a True is
a guarantee. python-fcl (FclScene) stays the reference: tests compare the two on random poses and motions.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .._kernel_cache import register as _register_kernel_cache
from .model import Robot, World

_register_kernel_cache()

_EPS = 1e-12


@numba.njit(cache=True)
def quat_to_rot(qw, qx, qy, qz, R):
    """Rotation matrix (body -> world) of a unit quaternion (w, x, y, z) into R (3, 3); the flight dynamics
    and controllers use this kernel too."""
    R[0, 0] = 1 - 2 * (qy * qy + qz * qz)
    R[0, 1] = 2 * (qx * qy - qw * qz)
    R[0, 2] = 2 * (qx * qz + qw * qy)
    R[1, 0] = 2 * (qx * qy + qw * qz)
    R[1, 1] = 1 - 2 * (qx * qx + qz * qz)
    R[1, 2] = 2 * (qy * qz - qw * qx)
    R[2, 0] = 2 * (qx * qz - qw * qy)
    R[2, 1] = 2 * (qy * qz + qw * qx)
    R[2, 2] = 1 - 2 * (qx * qx + qy * qy)


@numba.njit(cache=True)
def _separated(t0, t1, t2, e, R, A, h):
    """True when an axis separates the AABB (half e, centre offset -t) from the OBB (rotation R, |R| = A,
    half h): Ericson's 15 tests with the AABB's frame as the world frame."""
    for i in range(3):  # world axes
        rb = A[i, 0] * h[0] + A[i, 1] * h[1] + A[i, 2] * h[2]
        ti = t0 if i == 0 else (t1 if i == 1 else t2)
        if abs(ti) > e[i] + rb:
            return True
    for j in range(3):  # the box's axes
        ra = e[0] * A[0, j] + e[1] * A[1, j] + e[2] * A[2, j]
        if abs(t0 * R[0, j] + t1 * R[1, j] + t2 * R[2, j]) > ra + h[j]:
            return True
    # world axis i x box axis j
    if abs(t2 * R[1, 0] - t1 * R[2, 0]) > e[1] * A[2, 0] + e[2] * A[1, 0] + h[1] * A[0, 2] + h[2] * A[0, 1]:
        return True
    if abs(t2 * R[1, 1] - t1 * R[2, 1]) > e[1] * A[2, 1] + e[2] * A[1, 1] + h[0] * A[0, 2] + h[2] * A[0, 0]:
        return True
    if abs(t2 * R[1, 2] - t1 * R[2, 2]) > e[1] * A[2, 2] + e[2] * A[1, 2] + h[0] * A[0, 1] + h[1] * A[0, 0]:
        return True
    if abs(t0 * R[2, 0] - t2 * R[0, 0]) > e[0] * A[2, 0] + e[2] * A[0, 0] + h[1] * A[1, 2] + h[2] * A[1, 1]:
        return True
    if abs(t0 * R[2, 1] - t2 * R[0, 1]) > e[0] * A[2, 1] + e[2] * A[0, 1] + h[0] * A[1, 2] + h[2] * A[1, 0]:
        return True
    if abs(t0 * R[2, 2] - t2 * R[0, 2]) > e[0] * A[2, 2] + e[2] * A[0, 2] + h[0] * A[1, 1] + h[1] * A[1, 0]:
        return True
    if abs(t1 * R[0, 0] - t0 * R[1, 0]) > e[0] * A[1, 0] + e[1] * A[0, 0] + h[1] * A[2, 2] + h[2] * A[2, 1]:
        return True
    if abs(t1 * R[0, 1] - t0 * R[1, 1]) > e[0] * A[1, 1] + e[1] * A[0, 1] + h[0] * A[2, 2] + h[2] * A[2, 0]:
        return True
    if abs(t1 * R[0, 2] - t0 * R[1, 2]) > e[0] * A[1, 2] + e[1] * A[0, 2] + h[0] * A[2, 1] + h[1] * A[2, 0]:
        return True
    return False


@numba.njit(cache=True)
def pose_free(p, q, h, LO, HI, widest, blo, bhi):
    """The box of half extents h (3,) m at position p (3,) m, quaternion q (w, x, y, z), is inside the bounds
    (its bounding box) and overlaps no box [LO_k, HI_k] (sorted by LO[:, 0]; widest: the largest x-width)."""
    return _pose_free(p, q, h, LO, HI, widest, blo, bhi, np.empty((3, 3)), np.empty((3, 3)), np.empty(3),
                      np.empty(3))


@numba.njit(cache=True)
def _pose_free(p, q, h, LO, HI, widest, blo, bhi, R, A, reach, e):
    """pose_free with its scratch arrays given (a motion check reuses them for every piece)."""
    quat_to_rot(q[0], q[1], q[2], q[3], R)
    for i in range(3):
        for j in range(3):
            A[i, j] = abs(R[i, j]) + _EPS
    for i in range(3):
        reach[i] = A[i, 0] * h[0] + A[i, 1] * h[1] + A[i, 2] * h[2]
        if p[i] - reach[i] < blo[i] or p[i] + reach[i] > bhi[i]:
            return False
    m = LO.shape[0]
    if m == 0:
        return True
    first = np.searchsorted(LO[:, 0], p[0] - reach[0] - widest)
    last = np.searchsorted(LO[:, 0], p[0] + reach[0], side="right")
    for k in range(first, last):
        if HI[k, 0] < p[0] - reach[0] or LO[k, 1] > p[1] + reach[1] or HI[k, 1] < p[1] - reach[1] or \
                LO[k, 2] > p[2] + reach[2] or HI[k, 2] < p[2] - reach[2]:
            continue  # the bounding boxes do not even overlap
        for i in range(3):
            e[i] = 0.5 * (HI[k, i] - LO[k, i])
        t0 = p[0] - 0.5 * (LO[k, 0] + HI[k, 0])
        t1 = p[1] - 0.5 * (LO[k, 1] + HI[k, 1])
        t2 = p[2] - 0.5 * (LO[k, 2] + HI[k, 2])
        if not _separated(t0, t1, t2, e, R, A, h):
            return False
    return True


@numba.njit(cache=True)
def _slerp(q0, q1, s, out):
    d = q0[0] * q1[0] + q0[1] * q1[1] + q0[2] * q1[2] + q0[3] * q1[3]
    sign = 1.0
    if d < 0:
        sign, d = -1.0, -d
    if d > 0.9995:
        n = 0.0
        for i in range(4):
            out[i] = q0[i] + s * (sign * q1[i] - q0[i])
            n += out[i] * out[i]
        n = math.sqrt(n)
        for i in range(4):
            out[i] /= n
        return
    th = math.acos(d)
    a, b = math.sin((1 - s) * th) / math.sin(th), math.sin(s * th) / math.sin(th)
    for i in range(4):
        out[i] = a * q0[i] + b * sign * q1[i]


@numba.njit(cache=True)
def _room(p, reach, LO, HI, widest, blo, bhi, cap):
    """min(cap, distance from the axis-aligned box p +- reach to the obstacles and to the bounds' faces)."""
    best = cap
    for i in range(3):
        best = min(best, p[i] - reach[i] - blo[i], bhi[i] - p[i] - reach[i])
    if best <= 0.0:
        return best
    first = np.searchsorted(LO[:, 0], p[0] - reach[0] - widest - best)
    last = np.searchsorted(LO[:, 0], p[0] + reach[0] + best, side="right")
    b2 = best * best
    for k in range(first, last):
        gx = max(LO[k, 0] - p[0] - reach[0], 0.0, p[0] - reach[0] - HI[k, 0])
        gy = max(LO[k, 1] - p[1] - reach[1], 0.0, p[1] - reach[1] - HI[k, 1])
        gz = max(LO[k, 2] - p[2] - reach[2], 0.0, p[2] - reach[2] - HI[k, 2])
        d = gx * gx + gy * gy + gz * gz
        if d < b2:
            b2 = d
    return math.sqrt(b2)


@numba.njit(cache=True)
def motion_free(p0, q0, p1, q1, h, LO, HI, widest, blo, bhi, tolerance):
    """A guaranteed-free check of the straight translation p0 -> p1 with rotation slerped q0 -> q1, by
    conservative advancement: no point of the box moves further than move = translation + circumscribed radius
    x angle (scaled by the fraction of the motion), so from a pose whose axis-aligned bounding box has room d
    to every obstacle and bound, the next d of motion is free; where the room is below `tolerance` the box
    grown by one tolerance step is checked exactly (separating axes), as FclScene.motion_valid does for every
    piece. The last pose is checked exactly."""
    rc = math.sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2])
    dot = abs(q0[0] * q1[0] + q0[1] * q1[1] + q0[2] * q1[2] + q0[3] * q1[3])
    angle = 2.0 * math.acos(min(1.0, dot))
    dist = math.sqrt((p1[0] - p0[0]) ** 2 + (p1[1] - p0[1]) ** 2 + (p1[2] - p0[2]) ** 2)
    move = dist + rc * angle
    q = np.empty(4)
    p = np.empty(3)
    hg = np.empty(3)
    R, A, reach, e = np.empty((3, 3)), np.empty((3, 3)), np.empty(3), np.empty(3)
    s = 0.0
    while True:
        _slerp(q0, q1, s, q)
        for k in range(3):
            p[k] = p0[k] + s * (p1[k] - p0[k])
        if s >= 1.0 or move == 0.0:
            return _pose_free(p, q, h, LO, HI, widest, blo, bhi, R, A, reach, e)
        quat_to_rot(q[0], q[1], q[2], q[3], R)
        for i in range(3):
            reach[i] = abs(R[i, 0]) * h[0] + abs(R[i, 1]) * h[1] + abs(R[i, 2]) * h[2]
        left = (1.0 - s) * move
        room = _room(p, reach, LO, HI, widest, blo, bhi, left)
        if room >= tolerance:
            step = room
        else:  # tight: the grown box must be free (exact), then one tolerance step
            step = min(tolerance, left)
            for k in range(3):
                hg[k] = h[k] + step
            if not _pose_free(p, q, hg, LO, HI, widest, blo, bhi, R, A, reach, e):
                return False
        s = min(1.0, s + step / move)


class ObbChecker:
    """SE3 validity for the robot box grown by its margin in a world: pose_valid(p, q), motion_valid(p0, q0,
    p1, q1) (positions m, quaternions w, x, y, z), compiled; the same answers as FclScene's."""

    def __init__(self, world: World, robot: Robot, tolerance: float = 0.02):
        order = np.argsort(world.lo[:, 0], kind="stable")
        self.LO = np.ascontiguousarray(world.lo[order], dtype=float)
        self.HI = np.ascontiguousarray(world.hi[order], dtype=float)
        self.widest = float((self.HI[:, 0] - self.LO[:, 0]).max()) if len(self.LO) else 0.0
        self.h = np.asarray(robot.half_extents, float) + robot.margin
        self.blo = np.asarray(world.bounds_lo, float)
        self.bhi = np.asarray(world.bounds_hi, float)
        self.tolerance = float(tolerance)

    def pose_valid(self, p, q) -> bool:
        return bool(pose_free(np.asarray(p, float), np.asarray(q, float), self.h, self.LO, self.HI, self.widest,
                              self.blo, self.bhi))

    def motion_valid(self, p0, q0, p1, q1) -> bool:
        return bool(motion_free(np.asarray(p0, float), np.asarray(q0, float), np.asarray(p1, float),
                                np.asarray(q1, float), self.h, self.LO, self.HI, self.widest, self.blo, self.bhi,
                                self.tolerance))
