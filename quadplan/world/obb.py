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

import numpy as np

from .._aot import kernel
from .model import Robot, World

_EPS = 1e-12


@kernel()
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


@kernel()
def _separated(t0, t1, t2, e, R, A, h):
    """True when one of the box's 3 axes or the 9 edge-edge axes separates the AABB (half e, centre offset -t)
    from the OBB (rotation R, |R| + eps = A, half h): Ericson's tests with the AABB's frame as the world frame
    (the 3 world axes are _pose_free's). On the box's face axes touching counts as separated (the closed contact
    the R3 checker allows: obstacles' open interiors are forbidden), with the exact |R|; the 9 edge-edge axes
    keep Ericson's epsilon (a near-parallel pair's axis is degenerate)."""
    # the 3 world axes are tested by the caller, in the R3 checker's arithmetic (p >= hi + reach)
    for j in range(3):  # the box's axes
        ra = e[0] * abs(R[0, j]) + e[1] * abs(R[1, j]) + e[2] * abs(R[2, j])
        if abs(t0 * R[0, j] + t1 * R[1, j] + t2 * R[2, j]) >= ra + h[j]:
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


@kernel("f8[:] f8[:] f8[:] f8[:,:] f8[:,:] f8 f8[:] f8[:] -> b1")
def pose_free(p, q, h, LO, HI, widest, blo, bhi):
    """The box of half extents h (3,) m at position p (3,) m, quaternion q (w, x, y, z), is inside the bounds
    (its bounding box) and overlaps no box [LO_k, HI_k] (sorted by LO[:, 0]; widest: the largest x-width)."""
    return _pose_free(p, q, h, LO, HI, widest, blo, bhi, np.empty((3, 3)), np.empty((3, 3)), np.empty(3),
                      np.empty(3))


@kernel()
def _pose_free(p, q, h, LO, HI, widest, blo, bhi, R, A, reach, e):
    """pose_free with its scratch arrays given (a motion check reuses them for every piece)."""
    quat_to_rot(q[0], q[1], q[2], q[3], R)
    for i in range(3):
        for j in range(3):
            A[i, j] = abs(R[i, j]) + _EPS
    for i in range(3):  # the bounding box inside the bounds, touching allowed (exact |R|)
        reach[i] = abs(R[i, 0]) * h[0] + abs(R[i, 1]) * h[1] + abs(R[i, 2]) * h[2]
        if p[i] < blo[i] + reach[i] or p[i] > bhi[i] - reach[i]:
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
        if p[0] >= HI[k, 0] + reach[0] or p[0] <= LO[k, 0] - reach[0] or p[1] >= HI[k, 1] + reach[1] or \
                p[1] <= LO[k, 1] - reach[1] or p[2] >= HI[k, 2] + reach[2] or p[2] <= LO[k, 2] - reach[2]:
            continue  # a world axis separates them, touching allowed (the R3 checker's p >= hi + inflation)
        for i in range(3):
            e[i] = 0.5 * (HI[k, i] - LO[k, i])
        t0 = p[0] - 0.5 * (LO[k, 0] + HI[k, 0])
        t1 = p[1] - 0.5 * (LO[k, 1] + HI[k, 1])
        t2 = p[2] - 0.5 * (LO[k, 2] + HI[k, 2])
        if not _separated(t0, t1, t2, e, R, A, h):
            return False
    return True


@kernel()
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


@kernel()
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
        b2 = min(b2, _gap2(p, reach, LO, HI, k))
    return math.sqrt(b2)


@kernel()
def _gap2(p, reach, LO, HI, k):
    """Squared distance (m^2) between the axis-aligned box p +- reach and obstacle k."""
    gx = max(LO[k, 0] - p[0] - reach[0], 0.0, p[0] - reach[0] - HI[k, 0])
    gy = max(LO[k, 1] - p[1] - reach[1], 0.0, p[1] - reach[1] - HI[k, 1])
    gz = max(LO[k, 2] - p[2] - reach[2], 0.0, p[2] - reach[2] - HI[k, 2])
    return gx * gx + gy * gy + gz * gz


@kernel()
def _gap_step(g, rate):
    """How long (in motion fraction s) a gap g (m, touching = 0 allowed) whose rate is at least `rate` (m per
    unit s) stays >= 0: -1 if it is already negative, inf if it never shrinks."""
    if g < 0.0:
        return -1.0
    if rate >= 0.0:
        return math.inf
    return g / -rate


@kernel()
def _face_step(p, reach, dp, spin, LO, HI, widest, blo, bhi, near):
    """A certified stretch of a motion along the world's axes: from the pose (centre p, bounding-box half
    widths reach), moving dp (3,) m and spinning so that half width i grows by at most spin[i] m per unit s,
    every bound's gap and, for every obstacle within `near` m of the bounding box (farther ones cannot be
    reached), its largest world-axis gap stays >= 0 for the returned s-interval (inf: the whole motion; <= 0:
    none, e.g. touching and closing). Touching is allowed, as by the pose test, so a motion can leave a face."""
    best = math.inf
    for i in range(3):
        best = min(best, _gap_step(p[i] - reach[i] - blo[i], dp[i] - spin[i]),
                   _gap_step(bhi[i] - p[i] - reach[i], -dp[i] - spin[i]))
    if best <= 0.0 or LO.shape[0] == 0:
        return best
    first = np.searchsorted(LO[:, 0], p[0] - reach[0] - widest - near)
    last = np.searchsorted(LO[:, 0], p[0] + reach[0] + near, side="right")
    n2 = near * near
    for k in range(first, last):
        if _gap2(p, reach, LO, HI, k) >= n2:
            continue
        t = -1.0
        for i in range(3):
            t = max(t, _gap_step(LO[k, i] - p[i] - reach[i], -dp[i] - spin[i]),
                    _gap_step(p[i] - reach[i] - HI[k, i], dp[i] - spin[i]))
        best = min(best, t)
        if best <= 0.0:
            return best
    return best


@kernel()
def _advance(p0, q0, p1, q1, h, LO, HI, widest, blo, bhi, tolerance):
    """A guaranteed-free check of the straight translation p0 -> p1 with rotation slerped q0 -> q1, by
    conservative advancement: no point of the box moves further than move = translation + circumscribed radius
    x angle (scaled by the fraction of the motion), so from a pose whose axis-aligned bounding box has room d
    to every obstacle and bound, the next d of motion is free; where the room is below `tolerance` the box
    grown by one tolerance step is checked exactly (separating axes), as FclScene.motion_valid does for every
    piece, unless world-axis gaps certify a longer stretch (_face_step: this is what lets a motion leave a
    touching pose). The last pose is checked exactly."""
    rc = math.sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2])
    dot = abs(q0[0] * q1[0] + q0[1] * q1[1] + q0[2] * q1[2] + q0[3] * q1[3])
    angle = 2.0 * math.acos(min(1.0, dot))
    dist = math.sqrt((p1[0] - p0[0]) ** 2 + (p1[1] - p0[1]) ** 2 + (p1[2] - p0[2]) ** 2)
    move = dist + rc * angle
    dp = np.empty(3)
    for k in range(3):
        dp[k] = p1[k] - p0[k]
    # the slerp turns about a fixed world axis u at angle per unit s, so the bounding box's half width on axis
    # i grows at most angle * |e_i x u| * |h| per unit s (sum_j h_j |r_j . (e_i x u)| <= |h| |e_i x u| by
    # Cauchy-Schwarz over the orthonormal columns r_j); 1 % over for the normalised lerp of nearly equal
    # attitudes (same great circle, speed within 0.1 %)
    spin = np.empty(3)
    # the world-frame rotation q1 q0^-1: its vector part is along u
    ux = -q1[0] * q0[1] + q1[1] * q0[0] - q1[2] * q0[3] + q1[3] * q0[2]
    uy = -q1[0] * q0[2] + q1[1] * q0[3] + q1[2] * q0[0] - q1[3] * q0[1]
    uz = -q1[0] * q0[3] - q1[1] * q0[2] + q1[2] * q0[1] + q1[3] * q0[0]
    un = math.sqrt(ux * ux + uy * uy + uz * uz)
    for k in range(3):
        uk = (ux if k == 0 else (uy if k == 1 else uz)) / un if un > 0.0 else 0.0
        spin[k] = 1.01 * angle * rc * math.sqrt(max(0.0, 1.0 - uk * uk)) if un > 0.0 else 1.01 * angle * rc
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
            s = min(1.0, s + room / move)
            continue
        # tight (touching included): a stretch certified by world-axis gaps, else the grown box must be free
        # (exact), then one tolerance step
        ds = _face_step(p, reach, dp, spin, LO, HI, widest, blo, bhi, left)
        if ds * move >= tolerance or ds >= 1.0 - s:
            s = min(1.0, s + ds)
            continue
        step = min(tolerance, left)
        for k in range(3):
            hg[k] = h[k] + step
        if not _pose_free(p, q, hg, LO, HI, widest, blo, bhi, R, A, reach, e):
            return False
        s = min(1.0, s + step / move)


@kernel("f8[:] f8[:] f8[:] f8[:] f8[:] f8[:,:] f8[:,:] f8 f8[:] f8[:] f8 -> b1")
def motion_free(p0, q0, p1, q1, h, LO, HI, widest, blo, bhi, tolerance):
    """The motion p0, q0 -> p1, q1 (straight translation, slerped rotation) is free (a guarantee): each half
    is advanced from its own end towards the middle pose (_advance), so a motion that leaves or arrives at a
    touching pose (a repaired start or goal on a face) is certified the same way in both directions."""
    qm = np.empty(4)
    pm = np.empty(3)
    _slerp(q0, q1, 0.5, qm)
    for k in range(3):
        pm[k] = 0.5 * (p0[k] + p1[k])
    return _advance(p0, q0, pm, qm, h, LO, HI, widest, blo, bhi, tolerance) and \
        _advance(p1, q1, pm, qm, h, LO, HI, widest, blo, bhi, tolerance)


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
