"""The compiled oriented-box checker (world/obb.py) against python-fcl, the reference."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import MAPS

from quadplan.world import FclScene, Robot, load_world
from quadplan.world.fcl_scene import quat_slerp
from quadplan.world.obb import ObbChecker


def _poses(w, rng, n, near_boxes=False):
    if near_boxes:
        k = rng.integers(0, w.n_boxes, n)
        P = np.clip(rng.uniform(w.lo[k] - 0.5, w.hi[k] + 0.5), w.bounds_lo, w.bounds_hi)
    else:
        P = rng.uniform(w.bounds_lo, w.bounds_hi, size=(n, 3))
    Q = rng.normal(size=(n, 4))
    return P, Q / np.linalg.norm(Q, axis=1, keepdims=True)


@pytest.mark.parametrize("name, near", [("map1.txt", False), ("forest.txt", True), ("city.json", True)])
def test_pose_validity_equals_python_fcl(name, near):
    w, r = load_world(MAPS / name), Robot()
    fcl, obb = FclScene(w, r), ObbChecker(w, r)
    P, Q = _poses(w, np.random.default_rng(7), 2000, near)
    got = np.array([obb.pose_valid(p, q) for p, q in zip(P, Q, strict=True)])
    ref = np.array([fcl.pose_valid(p, q) for p, q in zip(P, Q, strict=True)])
    assert np.array_equal(got, ref)
    assert 50 < got.sum() < 1950  # both answers represented


@pytest.mark.parametrize("name", ["map1.txt", "forest.txt"])
def test_free_motions_are_free_at_dense_poses(name):
    w, r = load_world(MAPS / name), Robot()
    fcl, obb = FclScene(w, r), ObbChecker(w, r)
    rng = np.random.default_rng(11)
    P, Q = _poses(w, rng, 300)
    P2 = np.clip(P + rng.normal(0, 1.0, size=P.shape), w.bounds_lo, w.bounds_hi)
    _, Q2 = _poses(w, rng, 300)
    ours = [obb.motion_valid(P[i], Q[i], P2[i], Q2[i]) for i in range(300)]
    ref = [fcl.motion_valid(P[i], Q[i], P2[i], Q2[i]) for i in range(300)]
    for i in np.flatnonzero(ours):  # a True is a guarantee: python-fcl finds no collision along the motion
        for s in np.linspace(0, 1, 300):
            assert fcl.pose_valid(P[i] + s * (P2[i] - P[i]), quat_slerp(Q[i], Q2[i], s)), f"motion {i} at {s}"
    assert sum(a == b for a, b in zip(ours, ref, strict=True)) >= 0.97 * 300  # and as tight as FCL's sweep
    assert sum(ours) >= 20


def test_se3_paths_are_verified_by_python_fcl(tmp_path):
    from quadplan import plan

    w, r = load_world(MAPS / "map1.txt"), Robot()
    p = plan(w, r, planner="RRTstar", space="se3", time_limit=None, iterations=1500, seed=3, tree=False)
    assert p.solved and p.orientations is not None and len(p.orientations) == len(p.raw_path)
    fcl = FclScene(w, r)
    bare = FclScene(w, Robot(r.half_extents, 0.0))  # the escape legs are flown by the bare robot
    k0, k1 = len(p.start_escape) - 1, len(p.raw_path) - len(p.goal_escape)
    for i in range(len(p.raw_path) - 1):
        scene = fcl if k0 <= i < k1 else bare
        for s in np.linspace(0, 1, 200):
            pos = p.raw_path[i] + s * (p.raw_path[i + 1] - p.raw_path[i])
            q = quat_slerp(p.orientations[i], p.orientations[i + 1], s)
            assert scene.pose_valid(pos, q), f"segment {i} at {s:.3f}"


SHIPPED = ["map1.txt", "map2.txt", "map3.txt", "map4.txt", "forest.txt", "window.txt", "two-windows.txt",
           "city.json"]


@pytest.mark.parametrize("name", SHIPPED)
def test_repaired_queries_touch_and_are_valid_in_se3_as_in_r3(name):
    """The R3 repair puts a start or goal exactly on a grown face or the shrunk bounds (touching is allowed);
    the oriented box at the identity attitude must be valid there too, and invalid a hair further in."""
    from quadplan.world import check_query, make_checker

    w, r = load_world(MAPS / name), Robot()
    cq = check_query(w, r, w.query)
    obb, exact, identity = ObbChecker(w, r), make_checker(w, r), (1.0, 0.0, 0.0, 0.0)
    fcl = FclScene(w, r)
    for end in (cq.start, cq.goal):
        p = np.asarray(end.position, float)
        assert exact.point_valid(p) and obb.pose_valid(p, identity)
        if end.repaired:  # the repaired point touches: a step of 1e-6 m back along the escape leg is invalid
            back = np.asarray(end.escape[-2], float) - p if len(end.escape) > 1 else None
            if back is not None and np.linalg.norm(back) > 0:
                inner = p + 1e-6 * back / np.linalg.norm(back)
                assert not exact.point_valid(inner)
                assert not obb.pose_valid(inner, identity)
                assert not fcl.pose_valid(inner, identity)


def _unit(q):
    q = np.asarray(q, float)
    return q / np.linalg.norm(q)


def test_motions_leave_and_reach_a_touching_pose_and_are_free_at_dense_poses():
    """map3's repaired start (0.3, 3, 4.175) sits on the grown top face of a block and on the shrunk x bound:
    moving up and away while turning, or sliding along the face, is certified in both directions (a True
    checked at 400 python-fcl poses; python-fcl calls exact face contact a collision, so its box is 1 nm
    smaller: touching allowed); turning on the spot or moving into the face is refused."""
    w, r = load_world(MAPS / "map3.txt"), Robot()
    obb, fcl = ObbChecker(w, r), FclScene(w, Robot(r.half_extents, r.margin - 1e-9))
    p0, q0 = np.array([0.3, 3.0, 4.175]), np.array([1.0, 0.0, 0.0, 0.0])
    q1 = _unit([0.98, 0.1, 0.1, 0.1])
    away = [(np.array([2.0, 3.0, 4.8]), q1), (np.array([2.0, 3.0, 4.175]), q0), (np.array([1.5, 2.0, 5.0]),
            _unit([0.95, 0.0, 0.0, 0.3]))]
    for p1, qq in away:
        assert obb.motion_valid(p0, q0, p1, qq) and obb.motion_valid(p1, qq, p0, q0)
        for s in np.linspace(0, 1, 400):
            assert fcl.pose_valid(p0 + s * (p1 - p0), quat_slerp(q0, qq, s)), s
    assert not obb.motion_valid(p0, q0, p0, _unit([0.9, 0.3, 0.0, 0.0]))  # a corner dips into the block
    assert not obb.motion_valid(p0, q0, np.array([2.0, 3.0, 4.0]), q0)  # down into the grown block


@pytest.mark.parametrize("name", ["map1.txt", "map2.txt", "map3.txt", "map4.txt", "forest.txt", "city.json"])
def test_se3_plans_from_every_shipped_maps_own_query(name):
    from quadplan import plan

    w, r = load_world(MAPS / name), Robot()
    p = plan(w, r, planner="RRTConnect", space="se3", time_limit=None, iterations=30000, seed=3, tree=False)
    assert p.status == "exact solution", p.notes
    fcl = FclScene(w, Robot(r.half_extents, r.margin - 1e-9))  # touching allowed (python-fcl: contact collides)
    k0, k1 = len(p.start_escape) - 1, len(p.raw_path) - len(p.goal_escape)  # the planned part, full margin
    for i in range(k0, k1):
        n = int(min(400, max(20, 50 * np.linalg.norm(p.raw_path[i + 1] - p.raw_path[i]))))
        for s in np.linspace(0, 1, n):
            pos = p.raw_path[i] + s * (p.raw_path[i + 1] - p.raw_path[i])
            assert fcl.pose_valid(pos, quat_slerp(p.orientations[i], p.orientations[i + 1], s)), (i, s)
