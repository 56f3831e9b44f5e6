"""python-fcl scene: the robot box at any position and orientation against the world's boxes.

Used for SE3 planning (oriented box validity), clearance (distance from the bare robot box to the nearest
obstacle, exact for boxes) and a conservative swept test for motions that rotate.
"""

from __future__ import annotations

import math

import numpy as np

from .._lazy import lazy
from .model import Robot, World


def quat_to_matrix(q) -> np.ndarray:
    """Unit quaternion (w, x, y, z) -> rotation matrix (3, 3)."""
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def quat_angle(q0, q1) -> float:
    """Rotation angle (rad) between two unit quaternions (w, x, y, z)."""
    d = abs(float(np.dot(q0, q1)))
    return 2.0 * math.acos(min(1.0, d))


def quat_slerp(q0, q1, s: float) -> np.ndarray:
    """Spherical interpolation between unit quaternions at fraction s in [0, 1]."""
    q0 = np.asarray(q0, float)
    q1 = np.asarray(q1, float)
    d = float(np.dot(q0, q1))
    if d < 0:
        q1, d = -q1, -d
    if d > 0.9995:
        q = q0 + s * (q1 - q0)
        return q / np.linalg.norm(q)
    th = math.acos(d)
    return (math.sin((1 - s) * th) * q0 + math.sin(s * th) * q1) / math.sin(th)


class FclScene:
    """A DynamicAABBTreeCollisionManager over the world's boxes and a robot box to query with."""

    def __init__(self, world: World, robot: Robot):
        fcl = self._fcl = lazy.fcl  # python-fcl, imported with the first scene

        self.world = world
        self.robot = robot
        self._objects = []
        for lo, hi in zip(world.lo, world.hi, strict=True):
            size = hi - lo
            tf = fcl.Transform(np.eye(3), (lo + hi) / 2)
            self._objects.append(fcl.CollisionObject(fcl.Box(*size), tf))
        self._manager = fcl.DynamicAABBTreeCollisionManager()
        self._manager.registerObjects(self._objects)
        self._manager.setup()
        self._req = fcl.CollisionRequest()
        h = np.asarray(robot.half_extents)
        self._grown_half = h + robot.margin
        self._grown = fcl.CollisionObject(fcl.Box(*(2 * self._grown_half)), fcl.Transform())
        self._bare = fcl.CollisionObject(fcl.Box(*(2 * h)), fcl.Transform())

    def _collides(self, obj) -> bool:
        fcl = self._fcl

        if not self._objects:
            return False
        data = fcl.CollisionData(request=self._req)
        self._manager.collide(obj, data, fcl.defaultCollisionCallback)
        return bool(data.result.is_collision)

    def _in_bounds(self, p, R, half) -> bool:
        reach = np.abs(R) @ half  # half size of the oriented box's axis-aligned bounding box
        return bool(np.all(p - reach >= self.world.bounds_lo) and np.all(p + reach <= self.world.bounds_hi))

    def pose_valid(self, p, q=(1.0, 0.0, 0.0, 0.0), extra: float = 0.0) -> bool:
        """The robot box grown by the margin (and `extra` m) at position p (m), quaternion q (w,x,y,z)."""
        fcl = self._fcl

        R = quat_to_matrix(q)
        half = self._grown_half + extra
        p = np.asarray(p, float)
        if not self._in_bounds(p, R, half):
            return False
        if extra:
            obj = fcl.CollisionObject(fcl.Box(*(2 * half)), fcl.Transform(R, p))
        else:
            obj = self._grown
            obj.setTransform(fcl.Transform(R, p))
        return not self._collides(obj)

    def clearance(self, p, q=(1.0, 0.0, 0.0, 0.0)) -> float:
        """Distance (m) from the bare robot box at (p, q) to the nearest obstacle; < 0 is penetration depth."""
        fcl = self._fcl

        if not self._objects:
            return math.inf
        self._bare.setTransform(fcl.Transform(quat_to_matrix(q), np.asarray(p, float)))
        req = fcl.DistanceRequest(enable_nearest_points=False, enable_signed_distance=True)
        data = fcl.DistanceData(request=req)
        self._manager.distance(self._bare, data, fcl.defaultDistanceCallback)
        return float(data.result.min_distance)

    def motion_valid(self, p0, q0, p1, q1, tolerance: float = 0.02) -> bool:
        """Conservative swept test for a straight translation with slerped rotation.

        The motion is cut into pieces; during a piece every point of the box stays within
        delta = |translation of the piece| + R_c x (rotation angle of the piece) of where it was at the
        piece's start (R_c: circumscribed radius of the grown box). Each piece is checked as the box grown by
        delta at its start pose, so a True answer is a guarantee; False may be a near miss within tolerance.
        """
        p0 = np.asarray(p0, float)
        p1 = np.asarray(p1, float)
        rc = float(np.linalg.norm(self._grown_half))
        move = float(np.linalg.norm(p1 - p0)) + rc * quat_angle(q0, q1)
        pieces = max(1, math.ceil(move / tolerance))
        delta = move / pieces
        for i in range(pieces + 1):
            s = i / pieces
            q = quat_slerp(q0, q1, s)
            p = p0 + s * (p1 - p0)
            if not self.pose_valid(p, q, extra=delta if i < pieces else 0.0):
                return False
        return True
