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
