"""Exact collision model against independent references: brute-force numpy, dense sampling, analytic distance."""

import numpy as np
import pytest
from conftest import MAPS
from hypothesis import given, settings
from hypothesis import strategies as st

from quadplan.world import FclScene, Robot, World, load_world, make_checker
from quadplan.world.generate import city, forest


def reference_points_free(P, world, robot):
    """Brute force: inside free bounds (closed) and outside every grown box (open)."""
    g = robot.inflation
    inb = np.all((P >= world.bounds_lo + g) & (P <= world.bounds_hi - g), axis=1)
    hit = np.zeros(len(P), bool)
    for lo, hi in zip(world.lo - g, world.hi + g, strict=True):
        hit |= np.all((P > lo) & (P < hi), axis=1)
    return inb & ~hit


def random_world(rng, n=20):
    lo = rng.uniform(0, 9, size=(n, 3))
    hi = lo + rng.uniform(0.05, 2.0, size=(n, 3))
    return World([0, 0, 0], [10, 10, 10], lo, hi, np.zeros((n, 3)))


def test_points_match_brute_force():
    rng = np.random.default_rng(0)
    for n in (0, 1, 20, 300):
        w = random_world(rng, n)
        robot = Robot()
        c = make_checker(w, robot)
        P = rng.uniform(-0.5, 10.5, size=(20000, 3))
        np.testing.assert_array_equal(c.points_valid(P), reference_points_free(P, w, robot))


def test_segments_match_dense_sampling():
    """10^4 random segments; the exact test may only disagree with sampling where a sample step can miss."""
    rng = np.random.default_rng(1)
    w = random_world(rng, 20)
    robot = Robot()
    c = make_checker(w, robot)
    A = rng.uniform(0, 10, size=(10000, 3))
    B = A + rng.normal(0, 1.5, size=(10000, 3))
    exact = c.segments_valid(A, B)
    n_samples = 2001
    s = np.linspace(0, 1, n_samples)
    disagreements = 0
    for i in range(len(A)):
        P = A[i] + s[:, None] * (B[i] - A[i])
        sampled = bool(np.all(reference_points_free(P, w, robot)))
        if sampled != exact[i]:
            # only allowed: exact says collision, sampling stepped over a sliver thinner than its step
            assert sampled and not exact[i]
            step = np.linalg.norm(B[i] - A[i]) / (n_samples - 1)
            finer = A[i] + np.linspace(0, 1, 200001)[:, None] * (B[i] - A[i])
            assert not np.all(reference_points_free(finer, w, robot)), f"segment {i}: step {step}"
            disagreements += 1
    assert disagreements < 50
    assert 1000 < exact.sum() < 9000  # both outcomes well represented


def test_long_segments_cross_many_grid_cells():
    """The grid traversal must not skip cells: compare with the brute-force kernel on a large map."""
    from quadplan.world.geometry import segment_free_brute

    w = city(n_side=12)
    c = make_checker(w, Robot())
    rng = np.random.default_rng(2)
    A = rng.uniform(w.bounds_lo, w.bounds_hi, size=(5000, 3))
    B = rng.uniform(w.bounds_lo, w.bounds_hi, size=(5000, 3))
    # axis-aligned and diagonal segments along the streets, too
    A[:1000, 2] = B[:1000, 2] = 8.0
    B[:500, 1] = A[:500, 1]
    got = c.segments_valid(A, B)
    ref = np.array([segment_free_brute(*a, *b, c.F, c.I) for a, b in zip(A, B, strict=True)])
    np.testing.assert_array_equal(got, ref)
    assert ref.sum() > 50


def test_thin_wall_is_not_tunnelled():
    w = World([0, 0, 0], [10, 10, 10], [[5.0, 0, 0]], [[5.001, 10, 10]], [[1, 0, 0]])
    c = make_checker(w, Robot((0.0, 0.0, 0.0), 0.0))
    assert not c.segment_valid([1, 5, 5], [9, 5, 5])
    assert c.point_valid([1, 5, 5]) and c.point_valid([9, 5, 5])


def test_grazing_a_face_is_free_entering_is_not():
    w = World([0, 0, 0], [10, 10, 10], [[2, 0, 0]], [[4, 5, 10]], np.zeros((1, 3)))
    r = Robot((0.05, 0.05, 0.05), 0.25)  # grown box: x 1.7 - 4.3, y up to 5.3
    c = make_checker(w, r)
    assert c.segment_valid([1.7, 0.5, 5], [1.7, 9, 5])  # slides along the grown face x = 1.7
    assert not c.segment_valid([1.7 + 1e-9, 0.5, 5], [1.7 + 1e-9, 9, 5])
    assert c.segment_valid([0.5, 5.3, 5], [9, 5.3, 5])  # along the top face y = 5.3
    assert c.segment_valid([1.0, 6.0, 5], [1.7, 5.3, 5])  # ends exactly on the grown edge
    assert not c.segment_valid([1.0, 6.0, 5], [1.8, 5.2, 5])


def test_passing_between_two_boxes_with_exactly_the_room_needed():
    """Two walls 0.6 m apart, grown robot 0.6 m wide: only the exact centre line is free."""
    w = World([0, 0, 0], [10, 10, 10], [[4, 0, 0], [4, 5.6, 0]], [[5, 5.0, 10], [5, 10, 10]], np.zeros((2, 3)))
    c = make_checker(w, Robot((0.05, 0.05, 0.05), 0.25))
    assert c.segment_valid([1, 5.3, 5], [9, 5.3, 5])
    assert not c.segment_valid([1, 5.3 + 1e-9, 5], [9, 5.3 + 1e-9, 5])
    assert not c.segment_valid([1, 5.3 - 1e-9, 5], [9, 5.3 - 1e-9, 5])


def test_seam_between_face_sharing_boxes_is_solid_for_a_real_robot():
    w = World([0, 0, 0], [10, 10, 10], [[2, 0, 0], [2, 5, 0]], [[4, 5, 10], [4, 10, 10]], np.zeros((2, 3)))
    c = make_checker(w, Robot())
    assert not c.segment_valid([0.5, 5, 5], [9.5, 5, 5])


def test_boundary_rule():
    w = World([0, 0, 0], [10, 10, 10], np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)))
    r = Robot((0.05, 0.05, 0.025), 0.25)
    c = make_checker(w, r)
    assert c.point_valid([0.3, 0.3, 0.275]) and not c.point_valid([0.2999, 5, 5])
    assert c.point_valid([9.7, 9.7, 9.725]) and not c.point_valid([5, 5, 9.7251])
    assert not c.segment_valid([5, 5, 5], [5, 5, 9.9])


def box_distance(alo, ahi, blo, bhi):
    gap = np.maximum(0, np.maximum(blo - ahi, alo - bhi))
    return float(np.linalg.norm(gap))


def test_fcl_agrees_with_exact_on_random_queries():
    rng = np.random.default_rng(3)
    w = random_world(rng, 20)
    r = Robot()
    c = make_checker(w, r)
    scene = FclScene(w, r)
    P = rng.uniform(0, 10, size=(3000, 3))
    exact = c.points_valid(P)
    fcl_valid = np.array([scene.pose_valid(p) for p in P])
    # only floating-point ties at a face may differ
    mismatch = np.flatnonzero(exact != fcl_valid)
    assert len(mismatch) == 0, P[mismatch[:5]]


def test_clearance_matches_analytic_box_distance():
    rng = np.random.default_rng(4)
    w = random_world(rng, 15)
    r = Robot()
    scene = FclScene(w, r)
    h = np.asarray(r.half_extents)
    for p in rng.uniform(0, 10, size=(400, 3)):
        ref = min(box_distance(p - h, p + h, lo, hi) for lo, hi in zip(w.lo, w.hi, strict=True))
        got = scene.clearance(p)
        if ref > 0:
            assert got == pytest.approx(ref, abs=1e-6)
        else:
            assert got <= 1e-9


def test_rotated_box_validity_against_sampled_volume():
    """SE3: an oriented box is free exactly when no point of it enters an obstacle (dense interior samples)."""
    from quadplan.world.fcl_scene import quat_to_matrix

    rng = np.random.default_rng(5)
    w = random_world(rng, 10)
    r = Robot((0.3, 0.2, 0.1), 0.0)
    scene = FclScene(w, r)
    g = np.linspace(-1, 1, 9)
    corners = np.array(np.meshgrid(g, g, g)).reshape(3, -1).T * np.asarray(r.half_extents)
    counts = {"sampled collision": 0, "free": 0, "collision between samples": 0}
    fine = np.array(np.meshgrid(*[np.linspace(-1, 1, 41)] * 3)).reshape(3, -1).T * np.asarray(r.half_extents)
    for _ in range(400):
        p = rng.uniform(1, 9, 3)
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)

        def hit(c, p=p, q=q):
            pts = p + c @ quat_to_matrix(q).T
            return any(np.any(np.all((pts > lo) & (pts < hi), axis=1)) for lo, hi in zip(w.lo, w.hi, strict=True))

        valid = scene.pose_valid(p, q)
        if hit(corners):
            assert not valid  # a sample point inside an obstacle: FCL must say collision
            counts["sampled collision"] += 1
        elif valid:
            counts["free"] += 1
        else:  # FCL says collision where the 9^3 samples saw none: a 41^3 grid must see it, or it only touches
            assert hit(fine) or scene.clearance(p, q) > -1e-3, "FCL reports a collision no sample can find"
            counts["collision between samples"] += 1
    assert counts["sampled collision"] >= 15 and counts["free"] >= 100, counts  # both outcomes represented


def test_conservative_swept_rotation():
    """A rotating motion is only accepted if every interpolated pose (dense) is free."""
    w = World([0, 0, 0], [10, 10, 10], [[4.8, 4.0, 0]], [[5.2, 6.0, 10]], np.zeros((1, 3)))
    r = Robot((1.0, 0.05, 0.05), 0.0)  # a long bar
    scene = FclScene(w, r)
    from quadplan.world.fcl_scene import quat_slerp

    q0 = np.array([1.0, 0, 0, 0])
    q1 = np.array([np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])  # 90 degrees about z
    # rotating in place at (3.5, 5, 5): the bar (1 m half length) sweeps into the wall at x = 4.8? it reaches
    # x = 4.5 at most, so free; at (3.9, 5, 5) the start pose reaches 4.9 > 4.8: collides
    assert scene.motion_valid([3.5, 5, 5], q0, [3.5, 5, 5], q1)
    assert not scene.motion_valid([3.9, 5, 5], q1, [3.9, 5, 5], q0)
    for s in np.linspace(0, 1, 50):
        assert scene.pose_valid([3.5, 5, 5], quat_slerp(q0, q1, s))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0, 10), min_size=6, max_size=6), st.floats(0, 0.5))
def test_segment_symmetry_and_endpoints(coords, margin):
    """Property: a segment is valid iff its reverse is; a valid segment has valid endpoints."""
    w = load_world(MAPS / "map1.txt")
    c = make_checker(w, Robot(margin=margin))
    a = np.array(coords[:3]) + w.bounds_lo
    b = np.array(coords[3:]) * np.array([1, 2.5, 0.6]) + w.bounds_lo
    v = c.segment_valid(a, b)
    assert v == c.segment_valid(b, a)
    if v:
        assert c.point_valid(a) and c.point_valid(b)
        mid = (a + b) / 2
        assert c.point_valid(mid)


def test_forest_grid_matches_brute_force_points():
    w = forest()
    r = Robot()
    c = make_checker(w, r)
    P = np.random.default_rng(6).uniform(w.bounds_lo, w.bounds_hi, size=(20000, 3))
    np.testing.assert_array_equal(c.points_valid(P), reference_points_free(P, w, r))


def compressed_volume(lo, hi, bounds_lo, bounds_hi) -> float:
    """Exact volume of a union of boxes clipped to the bounds by coordinate compression (independent reference)."""
    lo, hi = np.maximum(lo, bounds_lo), np.minimum(hi, bounds_hi)
    keep = np.all(hi > lo, axis=1)
    lo, hi = lo[keep], hi[keep]
    xs, ys, zs = (np.unique(np.concatenate([lo[:, k], hi[:, k]])) for k in range(3))
    cx, cy, cz = ((v[:-1] + v[1:]) / 2 for v in (xs, ys, zs))
    occ = np.zeros((len(cx), len(cy), len(cz)), bool)
    for a, b in zip(lo, hi, strict=True):
        occ[np.ix_((cx > a[0]) & (cx < b[0]), (cy > a[1]) & (cy < b[1]), (cz > a[2]) & (cz < b[2]))] = True
    vol = np.diff(xs)[:, None, None] * np.diff(ys)[None, :, None] * np.diff(zs)[None, None, :]
    return float(vol[occ].sum())


def test_occupancy_is_exact_from_the_decomposition():
    """Issue 24: the occupied volume is the bounds' less the free leaves' (was a Monte Carlo estimate past 2e7
    compression cells, 3.5 min for 10^4 boxes): equal to coordinate compression on random worlds (boxes past the
    bounds, overlapping, touching) and to an independent Monte Carlo estimate on a 1,000-box world."""
    from quadplan.world import World
    from quadplan.world.model import occupancy

    for seed in range(5):
        rng = np.random.default_rng(seed)
        n = 60
        lo = np.round(rng.uniform(-1, 9, size=(n, 3)), 1)
        hi = lo + np.round(rng.uniform(0.1, 4, size=(n, 3)), 1)
        w = World([0, 0, 0], [10, 10, 10], lo, hi, np.zeros((n, 3)))
        vol, how = occupancy(w)
        assert how == "exact" and vol == pytest.approx(compressed_volume(lo, hi, w.bounds_lo, w.bounds_hi),
                                                       rel=1e-12, abs=1e-9)
    rng = np.random.default_rng(3)
    lo = rng.uniform(0, 95, size=(1000, 3))
    hi = lo + rng.uniform(0.5, 5, size=(1000, 3))
    w = World([0, 0, 0], [100, 100, 100], lo, hi, np.full((1000, 3), 0.5))
    vol, how = occupancy(w)
    assert how == "exact"
    p = np.random.default_rng(7).uniform(0, 100, size=(40_000, 3))
    inside = np.zeros(len(p), bool)
    for a, b in zip(lo, hi, strict=True):
        inside |= np.all((p > a) & (p < b), axis=1)
    f = inside.mean()
    assert abs(vol / 1e6 - f) < 4 * np.sqrt(f * (1 - f) / len(p))
    small = World([0, 0, 0], [10, 10, 10], np.array([[1.0, 1, 1], [2, 2, 2]]), np.array([[3.0, 3, 3], [4, 4, 4]]),
                  np.zeros((2, 3)))
    assert occupancy(small) == (pytest.approx(8 + 8 - 1), "exact")  # two 2 m cubes overlapping in a 1 m cube
