"""The certified lower bound on a trajectory's duration (trajectory/bound.py), against independent references:
the exact shortest path from every box chain enumerated and each posed in cvxpy, the closed-form rest-to-rest
time, and map1's known shortest path."""

from __future__ import annotations

import json
from dataclasses import replace

import cvxpy as cp
import numpy as np
import pytest
from conftest import MAPS
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import trapezoid

from quadplan import Robot, TrajectorySettings, load_world, plan
from quadplan.trajectory.bound import _with_boxes, length_bracket, rest_to_rest_time
from quadplan.trajectory.optimise import corridor_for_path, trajectory_bound
from quadplan.trajectory.qp import QPSettings
from quadplan.world import World, check_query
from quadplan.world.freespace import FreeSpace, free_space


def _exhaustive(fs, s, g, limit=150):
    """min over every simple chain of closed-touching free boxes from a box holding s to one holding g of the
    shortest polyline through the chain's intersections (cvxpy, its own formulation): the exact L; None when the
    chains are more than `limit`."""
    lo, hi = fs.lo, fs.hi
    n = len(lo)
    meet = np.all((lo[:, None] <= hi[None] + 1e-9) & (lo[None] <= hi[:, None] + 1e-9), axis=2)
    np.fill_diagonal(meet, False)
    holds = lambda p: [i for i in range(n) if np.all(lo[i] - 1e-6 <= p) and np.all(p <= hi[i] + 1e-6)]  # noqa: E731
    starts, goals = holds(s), set(holds(g))
    if set(starts) & goals:
        return float(np.linalg.norm(g - s))
    chains, stack = [], [[b] for b in starts]
    while stack:
        c = stack.pop()
        if c[-1] in goals:
            chains.append(c)
            continue
        for b in np.flatnonzero(meet[c[-1]]):
            if int(b) not in c:
                stack.append([*c, int(b)])
        if len(chains) + len(stack) > limit:
            return None
    best = np.inf
    for c in chains:
        x = cp.Variable((len(c) - 1, 3))
        cons = []
        for j in range(len(c) - 1):
            a, b = c[j], c[j + 1]
            cons += [x[j] >= np.maximum(lo[a], lo[b]) - 1e-9, x[j] <= np.minimum(hi[a], hi[b]) + 1e-9]
        pts = [s, *[x[j] for j in range(len(c) - 1)], g]
        prob = cp.Problem(cp.Minimize(sum(cp.norm(pts[j + 1] - pts[j]) for j in range(len(pts) - 1))), cons)
        prob.solve(solver="CLARABEL")
        best = min(best, prob.value)
    return best


def _random_world(seed: int, n: int) -> World:
    rng = np.random.default_rng(seed)
    lo = rng.uniform([0, 0, 0], [8, 8, 3], (n, 3))
    hi = lo + rng.uniform([0.5, 0.5, 0.5], [3, 3, 3], (n, 3))
    return World([0, 0, 0], [10, 10, 4], lo, np.minimum(hi, [10, 10, 4]), np.zeros((n, 3)))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10_000), st.integers(1, 4), st.integers(1, 400))
def test_the_bound_never_beats_the_exhaustive_shortest_path(seed, n, nodes):
    """Random small worlds and budgets: lower <= the exact L (every chain enumerated, each its own cvxpy
    problem) <= upper, and lower = L when the search closed the bracket."""
    w = _random_world(seed, n)
    robot = Robot(margin=0.1)
    fs = free_space(w, robot)
    rng = np.random.default_rng(seed + 1)
    pts = [p for p in rng.uniform(fs.lo.min(axis=0), fs.hi.max(axis=0), (60, 3)) if fs.locate(p)[0] >= 0]
    if len(pts) < 2 or fs.n_boxes > 10:
        return
    s, g = pts[0], pts[-1]
    exact = _exhaustive(fs, s, g)
    if exact is None:
        return
    br = length_bracket(fs, s, g, max_nodes=nodes)
    if not np.isfinite(exact):
        assert br.status == "unreachable"
        return
    assert br.lower <= exact + 1e-7 * (1 + exact) and exact <= br.upper + 1e-7 * (1 + exact), (br, exact)
    assert br.lower >= np.linalg.norm(g - s) - 1e-9  # never weaker than the straight line
    if br.exact:
        assert br.lower == pytest.approx(exact, rel=1e-6, abs=1e-7)


@pytest.mark.parametrize("L, want", [(10.0, 10 / 2 + 2 / 2), (2.0, 2.0), (0.5, 2 * np.sqrt(0.5 / 2)), (0.0, 0.0)])
def test_rest_to_rest_time_is_the_trapezoid(L, want):
    """vmax = amax = 2: cruise above L = vmax^2 / amax = 2 m (L / v + v / a), a triangle below (2 sqrt(L / a))."""
    assert rest_to_rest_time(L, 2.0, 2.0) == pytest.approx(want)
    # the trapezoid itself, integrated: accelerate to v, cruise, brake, covers exactly L in that time
    T = rest_to_rest_time(L, 2.0, 2.0)
    t = np.linspace(0, T, 200_001)
    v = np.minimum.reduce([2.0 * t, np.full_like(t, 2.0), 2.0 * (T - t)])
    assert trapezoid(v, t) == pytest.approx(L, abs=1e-6)


def test_map1_bound_is_its_exact_shortest_path():
    """map1 with the default robot and margin: L = 21.870 m (the exhaustive chains agree), T_lb = 11.935 s."""
    w = load_world(MAPS / "map1.txt")
    cq = check_query(w, Robot(), w.query)
    fs = free_space(w, Robot())
    s, g = cq.start.position, cq.goal.position
    br = length_bracket(fs, s, g)
    assert br.exact and br.lower == pytest.approx(21.870, abs=5e-4)
    assert br.lower == pytest.approx(_exhaustive(fs, s, g), rel=1e-7)
    assert rest_to_rest_time(br.lower, 2.0, 2.0) == pytest.approx(11.935, abs=5e-4)


@pytest.mark.parametrize("name", ["map1.txt", "map2.txt", "map3.txt", "map4.txt"])
def test_every_default_trajectory_carries_a_bound_it_does_not_beat(name, tmp_path):
    """The default `traj` (boxes planner's path) on every assignment map: traj.json carries the bound and the
    gap; the duration is not below the bound (a valid trajectory cannot be), and the bound's length is the
    exhaustive L: with the default's free waypoints, from the start to the goal over the free boxes and the
    escape legs' corridor boxes (maps 2 and 3 start or end inside the margin); with fixed waypoints, that of the
    repaired ends plus the escape legs."""
    from quadplan.cli import main

    rc = main(["traj", str(MAPS / name), "--planner", "boxes", "--time", "60", "--out", str(tmp_path), "--quiet"])
    assert rc == 0
    d = json.loads((tmp_path / "traj.json").read_text())
    assert d["length_bound_status"] == "exact" and d["duration"] >= d["duration_lower_bound"] > 0
    assert d["duration_gap"] == pytest.approx(d["duration"] / d["duration_lower_bound"])
    w = load_world(MAPS / name)
    cq = check_query(w, Robot(), w.query)
    fs = free_space(w, Robot())
    p = plan(w, Robot(), planner="boxes", time_limit=60.0)
    corridor, relaxed = corridor_for_path(p.path, w, Robot(), p.head, p.tail)
    legs = cq.start.moved + cq.goal.moved
    assert (legs > 0) == bool(relaxed.any()) == (name in ("map2.txt", "map3.txt"))
    union = replace(fs, lo=np.vstack([fs.lo, corridor.lo[relaxed]]), hi=np.vstack([fs.hi, corridor.hi[relaxed]]))
    exact = _exhaustive(union, p.path[0], p.path[-1], limit=2000)
    assert exact is not None and exact <= _exhaustive(fs, cq.start.position, cq.goal.position) + legs + 1e-9
    assert d["length_lower_bound"] == pytest.approx(exact, rel=1e-7)
    assert d["duration_lower_bound"] == pytest.approx(rest_to_rest_time(exact, 2.0, 2.0), rel=1e-7)
    # fixed waypoints: the trajectory passes through the repaired ends, so the legs add their own length
    fixed = trajectory_bound(w, Robot(), TrajectorySettings(qp=QPSettings(waypoints="fixed")), p.path, p.head,
                             p.tail)
    exact = _exhaustive(fs, cq.start.position, cq.goal.position)
    assert fixed.length.lower + fixed.legs == pytest.approx(exact + legs, rel=1e-7)
    assert fixed.duration == pytest.approx(rest_to_rest_time(exact + legs, 2.0, 2.0), rel=1e-7)


def test_extra_boxes_join_the_search_and_shorten_it_only_where_they_open_a_way():
    """duration_bound's extra boxes (free waypoints: the escape legs' corridor boxes), on an L of two boxes
    with closed forms: a box that opens no shorter way leaves L = 2 sqrt(8.5^2 + 0.5^2) (the polyline through the
    corner (9, 1)); one covering the diagonal makes it the straight segment, 9 sqrt(2)."""
    fs = FreeSpace(np.array([[0.0, 0, 0], [9, 0, 0]]), np.array([[10.0, 1, 1], [10, 10, 1]]), np.zeros((0, 2), int),
                   np.zeros(0), (0.0, 0.0, 0.0), 0.0)
    s, g = np.array([0.5, 0.5, 0.5]), np.array([9.5, 9.5, 0.5])
    corner = 2 * np.hypot(8.5, 0.5)
    assert length_bracket(fs, s, g).lower == pytest.approx(corner, rel=1e-7)
    useless = (np.array([[0.0, 0, 0]]), np.array([[5.0, 5, 1]]))  # meets the first box only, short of x = 9
    br = length_bracket(_with_boxes(fs, useless), s, g)
    assert br.exact and br.lower == pytest.approx(corner, rel=1e-7)
    diagonal = (np.array([[0.0, 0, 0]]), np.array([[10.0, 10, 1]]))
    br = length_bracket(_with_boxes(fs, diagonal), s, g)
    assert br.exact and br.lower == pytest.approx(9 * np.sqrt(2), rel=1e-7)
