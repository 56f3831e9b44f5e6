"""The compiled decomposition (quadplan/world/decompose.py) against the plain-Python reference it replaced
(tests/reference_freespace.py), box for box; its deadline; the exactness checks on worlds of 10^4 boxes (sampled
points judged by the exact checker); the time limit bounding the infeasibility check and the boxes planner."""

import sys
import time

import numpy as np
import pytest
import reference_freespace as ref
from conftest import MAPS
from hypothesis import given, settings
from hypothesis import strategies as st

from quadplan import Robot, load_world, plan
from quadplan.world import decompose, make_checker
from quadplan.world.freespace import DecompositionTimeout, clear_cache, free_space
from quadplan.world.generate import city, random_boxes


def grown(w, robot):
    infl = robot.inflation
    return (w.bounds_lo + infl, w.bounds_hi - infl, np.ascontiguousarray(w.lo - infl, float),
            np.ascontiguousarray(w.hi + infl, float))


def same_as_reference(w, robot):
    flo, fhi, olo, ohi = grown(w, robot)
    lo, hi, done = decompose.split(flo, fhi, olo, ohi, np.inf)
    rlo, rhi = ref.decompose(flo, fhi, olo, ohi)
    assert done and np.array_equal(lo, rlo) and np.array_equal(hi, rhi)
    mlo, mhi, done = decompose.merge(lo, hi)
    assert done
    rmlo, rmhi = ref.merge(rlo, rhi) if len(rlo) else (rlo, rhi)
    assert np.array_equal(mlo, rmlo) and np.array_equal(mhi, rmhi)
    e, a = decompose.adjacency(mlo, mhi)
    re, ra = ref.adjacency(rmlo, rmhi)
    assert np.array_equal(e, re) and np.allclose(a, ra, rtol=0, atol=0)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.integers(0, 40), st.floats(0.0, 0.4))
def test_kernels_match_the_python_reference_box_for_box(seed, n, margin):
    rng = np.random.default_rng(seed)
    lo = np.round(rng.uniform(0, 8, size=(n, 3)) * [1, 1, 0.5], 1)  # rounded: shared planes and touching faces
    hi = np.minimum(lo + np.round(rng.uniform(0.2, 3, size=(n, 3)), 1), [10, 10, 5])
    from quadplan.world import World

    same_as_reference(World([0, 0, 0], [10, 10, 5], lo, hi, np.zeros((n, 3))), Robot(margin=margin))


def test_kernels_match_the_reference_on_the_shipped_city_and_forest():
    for name in ("city.json", "forest.txt", "map1.txt"):
        same_as_reference(load_world(MAPS / name), Robot())


def test_a_deadline_cuts_the_decomposition_off_and_nothing_is_cached():
    w = city(20, 6.0, 4.0)
    clear_cache()
    with pytest.raises(DecompositionTimeout, match="cut off"):
        free_space(w, Robot(), deadline=time.perf_counter() - 1.0)
    fs = free_space(w, Robot())  # built in full, without a deadline
    assert fs.n_boxes > 1000 and free_space(w, Robot(), deadline=0.0) is fs  # a cached one whatever the deadline


@pytest.mark.parametrize("world", ["grid", "random"])
def test_ten_thousand_box_worlds_are_decomposed_exactly(world):
    w = city(100, 6.0, 4.0) if world == "grid" else random_boxes(10_000)
    robot = Robot()
    fs = free_space(w, robot)
    flo, fhi, olo, ohi = grown(w, robot)
    assert np.all(fs.lo >= flo) and np.all(fs.hi <= fhi) and np.all(fs.hi > fs.lo)
    # no box meets a grown obstacle's open interior: each box against the obstacles (sorted sweep over x)
    order = np.argsort(olo[:, 0])
    slo, shi = olo[order], ohi[order]
    first = np.searchsorted(slo[:, 0], fs.hi[:, 0], side="left")
    for k in range(0, fs.n_boxes, max(1, fs.n_boxes // 3000)):
        cand = slice(0, first[k])
        hit = np.all((slo[cand] < fs.hi[k]) & (shi[cand] > fs.lo[k]), axis=1)
        assert not hit.any()
    # every sampled free point is in a box, no sampled occupied point is
    rng = np.random.default_rng(3)
    P = rng.uniform(w.bounds_lo, w.bounds_hi, size=(20_000, 3))
    valid = make_checker(w, robot).points_valid(P)
    at = fs.locate(P)
    assert np.all(at[valid] >= 0) and np.all(at[~valid] < 0)
    # adjacent boxes share a face of the area recorded
    for (i, j), area in zip(fs.edges[::97], fs.areas[::97], strict=True):
        wdt = np.minimum(fs.hi[i], fs.hi[j]) - np.maximum(fs.lo[i], fs.lo[j])
        assert np.sum(wdt > 0) == 2 and np.sum(wdt == 0) == 1 and np.isclose(area, np.prod(wdt[wdt > 0]))


def test_the_boxes_planner_on_the_10k_grid_finds_a_free_path():
    w = city(100, 6.0, 4.0)
    p = plan(w, Robot(), planner="boxes", time_limit=600.0)
    assert p.status == "exact solution"
    chk = make_checker(w, Robot())
    assert chk.path_valid(p.path)
    assert p.length >= np.linalg.norm(w.query.goal - w.query.start) - 1e-9
    assert any("nearest the shortest route" in n for n in p.notes)  # 42k free boxes: the graph was pruned


def test_boxes_planner_times_out_when_the_decomposition_does_not_finish_in_its_limit():
    w = random_boxes(10_000)
    clear_cache()
    p = plan(w, Robot(), planner="boxes", time_limit=1e-3)  # 10^4 random boxes take ~1 s to decompose
    assert p.status == "timeout" and len(p.path) == 0
    assert "did not finish" in p.notes[0] and "--time" in p.notes[0]


def test_a_sampling_planner_plans_without_the_check_when_it_is_cut_off(monkeypatch):
    w = city(20, 6.0, 4.0)
    clear_cache()
    monkeypatch.setattr(sys.modules["quadplan.planning.plan"], "CHECK_SHARE", 0.0)  # its share: used up at once
    p = plan(w, Robot(), planner="RRTConnect", time_limit=30.0, iterations=20_000, seed=1)
    assert any("planned without the infeasibility check" in n for n in p.notes)
    assert p.status == "exact solution" and make_checker(w, Robot()).path_valid(p.path)
    assert p.check_time < 30.0
