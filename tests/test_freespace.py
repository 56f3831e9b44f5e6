"""The exact free-space decomposition against brute force: dense sampling with the exact point checker, a
pairwise box check against every grown obstacle, faces of adjacent boxes, and closed-form window widths."""

import json
import subprocess
import sys

import numpy as np
from conftest import BOUNDED, MAPS
from hypothesis import given, settings
from hypothesis import strategies as st

from quadplan.planning import plan
from quadplan.world import Query, Robot, World, check_query, load_world, make_checker
from quadplan.world.freespace import free_space, reachability


def random_world(seed: int, n: int) -> World:
    rng = np.random.default_rng(seed)
    lo = rng.uniform(0, 8, size=(n, 3)) * [1, 1, 0.5]
    hi = lo + rng.uniform(0.2, 3, size=(n, 3))
    return World([0, 0, 0], [10, 10, 5], lo, np.minimum(hi, [10, 10, 5]), np.zeros((n, 3)))


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.integers(0, 25), st.floats(0.0, 0.4))
def test_boxes_cover_free_space_exactly(seed, n, margin):
    w = random_world(seed, n)
    robot = Robot(margin=margin)
    fs = free_space(w, robot)
    infl = robot.inflation
    flo, fhi = w.bounds_lo + infl, w.bounds_hi - infl
    olo, ohi = w.lo - infl, w.hi + infl
    # every box is free: inside the shrunk bounds and off every grown obstacle's open interior (brute force)
    assert np.all(fs.lo >= flo - 1e-12) and np.all(fs.hi <= fhi + 1e-12) and np.all(fs.hi > fs.lo)
    if n:
        hit = np.all((olo[None] < fs.hi[:, None]) & (ohi[None] > fs.lo[:, None]), axis=2)
        assert not hit.any()
    # boxes do not overlap one another (a partition of the free space)
    over = np.all((fs.lo[:, None] < fs.hi[None]) & (fs.hi[:, None] > fs.lo[None]), axis=2)
    np.fill_diagonal(over, False)
    assert not over.any()
    # every free point is in a box: dense random samples judged by the exact checker
    rng = np.random.default_rng(seed + 1)
    P = rng.uniform(w.bounds_lo, w.bounds_hi, size=(4000, 3))
    valid = make_checker(w, robot).points_valid(P)
    assert np.all(fs.locate(P[valid]) >= 0)
    # and no invalid point is (up to the boundary, which sampling does not hit)
    assert np.all(fs.locate(P[~valid]) < 0)


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 20))
def test_adjacent_boxes_share_a_face(seed, n):
    fs = free_space(random_world(seed, n), Robot())
    for (i, j), area in zip(fs.edges, fs.areas, strict=True):
        touch = np.isclose(fs.hi[i], fs.lo[j]) | np.isclose(fs.hi[j], fs.lo[i])
        w = np.minimum(fs.hi[i], fs.hi[j]) - np.maximum(fs.lo[i], fs.lo[j])
        assert touch.sum() >= 1 and np.sum(w > 0) == 2 and area > 0
        assert np.isclose(area, np.prod(w[w > 0]))


def wall_with_window(width: float) -> World:
    """A wall across y = 5 with a square window `width` m wide centred at x = 5, z = 2."""
    a, b = 5 - width / 2, 5 + width / 2
    lo = np.array([[0, 4.9, 0], [b, 4.9, 0], [a, 4.9, 0], [a, 4.9, 2 + width / 2]])
    hi = np.array([[a, 5.1, 4], [10, 5.1, 4], [b, 5.1, 2 - width / 2], [b, 5.1, 4]])
    return World([0, 0, 0], [10, 10, 4], lo, hi, np.zeros((4, 3)))


def test_window_connectivity_threshold_is_the_closed_form():
    """A window w m wide admits the box (half extent h) grown by m exactly when 2 (h + m) < w."""
    w = wall_with_window(0.7)
    a, b = [5, 2, 2], [5, 8, 2]
    h = 0.05  # the default robot's smallest half extent in x and its z half extent is 0.025
    r = reachability(w, Robot(margin=0.25), a, b)
    assert r.connected
    r = reachability(w, Robot(margin=0.31), a, b)
    # x is the binding axis: 2 (0.05 + m) = 0.7 at m = 0.30
    assert not r.connected and abs(r.connecting_margin - (0.7 / 2 - h)) < 2e-4


def test_plan_says_infeasible_without_running_a_planner():
    w = load_world(MAPS / "window.txt")
    res = plan(w, Robot(margin=0.35), time_limit=60.0)  # a guard: the exact check proves it, no planner runs
    assert res.status == "infeasible" and res.iterations == 0
    assert "connect with a margin up to 0.299" in res.notes[0]
    assert plan(w, Robot(margin=0.2), time_limit=1.0).status != "infeasible"


def test_cli_reports_infeasible_with_exit_1(tmp_path):
    def run(*a):
        return subprocess.run([sys.executable, "-m", "quadplan.cli", *a], capture_output=True, text=True)

    out = run("maps", "check", str(MAPS / "window.txt"), "--margin", "0.35", "--json")
    assert out.returncode == 1, out.stderr
    rep = json.loads(out.stdout)[0]
    assert rep["connected"] is False and abs(rep["connecting_margin"] - 0.3) < 2e-4
    out = run("maps", "check", str(MAPS / "window.txt"), "--json")
    assert out.returncode == 0 and json.loads(out.stdout)[0]["connected"] is True
    # the exact check proves it before any planner runs; --time is a guard (at the default 1 s the check's share
    # ran out on a loaded machine, RRT* ran and gave an approximate path)
    out = run("plan", str(MAPS / "window.txt"), "--margin", "0.35", "--out", str(tmp_path / "p"), "--time", "60",
              "--iterations", "2000", "--seed", "1")
    assert out.returncode == 1
    assert json.loads((tmp_path / "p" / "plan.json").read_text())["status"] == "infeasible"


def test_shipped_maps_are_connected_and_the_city_decomposes():
    for name in ("map1.txt", "map2.txt", "map3.txt", "map4.txt", "forest.txt", "window.txt", "city.json"):
        w = load_world(MAPS / name)
        cq = check_query(w, Robot(), w.query)  # map2/map3 start on the boundary: the repaired points
        r = reachability(w, Robot(), cq.start.position, cq.goal.position)
        assert r.connected, name
    assert free_space(load_world(MAPS / "city.json"), Robot()).n_boxes > 1000


def test_boxes_planner_finds_the_known_shortest_path():
    """Around a wall (grown by 0.3 m in x and y): start -> corner -> corner -> goal, in closed form."""
    w = World([0, 0, 0], [10, 10, 4], np.array([[4.0, 0.0, 0.0]]), np.array([[6.0, 8.0, 4.0]]), np.zeros((1, 3)))
    res = plan(w, Robot(), planner="boxes", query=Query([2, 2, 2], [8, 2, 2]), time_limit=60.0)  # a guard
    assert res.status == "exact solution"
    ref = 2 * np.hypot(3.7 - 2, 8.3 - 2) + (6.3 - 3.7)
    assert abs(res.length - ref) < 1e-4
    chk = make_checker(w, Robot())
    assert all(chk.segment_valid(a, b) for a, b in zip(res.path[:-1], res.path[1:], strict=True))
    # through a window, aligned: the straight line
    ww = wall_with_window(0.7)
    res = plan(ww, Robot(), planner="boxes", query=Query([5, 2, 2], [5, 8, 2]), time_limit=60.0)
    assert res.status == "exact solution" and abs(res.length - 6.0) < 1e-9


def test_boxes_planner_on_a_large_decomposition_gives_the_whole_graphs_path():
    """Past prune_at free boxes the face graph is built on the boxes near the best route first, then certified
    against (or grown by) the boxes left out: on a generated world of 2,771 free boxes with prune_at = 500 the
    path is the one the whole face graph gives (bit for bit), collision-free at dense samples, and the note
    says which boxes were searched and why the rest cannot hold a shorter path."""
    from quadplan.planning.boxes import detour_bound, solve_boxes
    from quadplan.planning.boxes_planner import DEFAULTS as BOXES_DEFAULTS
    from quadplan.world.generate import random_boxes

    w, r = random_boxes(300), Robot()
    fs = free_space(w, r)
    assert fs.n_boxes > 2000
    start, goal = np.asarray(w.query.start, float), np.asarray(w.query.goal, float)
    whole = solve_boxes(fs, start, goal, dict(BOXES_DEFAULTS), prune_at=10**9)
    part = solve_boxes(fs, start, goal, dict(BOXES_DEFAULTS), prune_at=500)
    assert whole.status == part.status == "exact solution"
    np.testing.assert_array_equal(part.raw, whole.raw)
    assert part.cost == whole.cost
    note = part.notes[-1]
    assert "the whole face graph gives the same path" in note and "grown 1 time" in note, note
    assert not whole.notes
    checker = make_checker(w, r)
    P = part.raw
    dense = np.concatenate([P[i] + np.linspace(0, 1, 200)[:, None] * (P[i + 1] - P[i]) for i in range(len(P) - 1)])
    assert all(checker.point_valid(p) for p in dense)
    # the bound against brute force: no point of a box is closer (start -> point -> goal) than it says
    rng = np.random.default_rng(0)
    bound = detour_bound(fs, start, goal)
    for k in rng.choice(fs.n_boxes, 50, replace=False):
        pts = fs.lo[k] + rng.random((500, 3)) * (fs.hi[k] - fs.lo[k])
        via = np.linalg.norm(pts - start, axis=1) + np.linalg.norm(pts - goal, axis=1)
        assert via.min() >= bound[k] - 1e-9


def test_boxes_planner_on_window_and_city():
    for name in ("window.txt", "city.json"):
        w = load_world(MAPS / name)
        res = plan(w, Robot(), planner="boxes", time_limit=60.0)  # a guard: the boxes planner is deterministic
        assert res.solved, name
        chk = make_checker(w, Robot())
        mp = res.margin_part()
        assert all(chk.segment_valid(a, b) for a, b in zip(mp[:-1], mp[1:], strict=True))
    assert plan(load_world(MAPS / "window.txt"), Robot(margin=0.35), planner="boxes",
                time_limit=60.0).status == "infeasible"


def test_decomposition_corridor_is_free_and_holds_the_trajectory():
    """corridor = 'decomposition': boxes taken from the free space, each free (brute force), the path's pieces
    inside their boxes, and the optimised trajectory inside them at dense samples."""
    from quadplan.trajectory import QPSettings, TrajectorySettings, optimise

    w = load_world(MAPS / "map1.txt")
    p = plan(w, Robot(), **BOUNDED)
    res = optimise(p.path, w, Robot(), TrajectorySettings(qp=QPSettings(corridor="decomposition")),
                   head=len(p.start_escape) - 1, tail=len(p.goal_escape) - 1)
    assert res.ok and not res.collides
    cor = res.corridor
    infl = Robot().inflation
    hit = np.all((w.lo[None] - infl < cor.hi[:, None]) & (w.hi[None] + infl > cor.lo[:, None]), axis=2)
    assert not hit.any()
    wp = cor.waypoints
    assert np.all(np.minimum(wp[:-1], wp[1:]) >= cor.lo - 1e-9) and np.all(np.maximum(wp[:-1], wp[1:]) <= cor.hi + 1e-9)
    traj = res.trajectory
    s = np.linspace(0, 1, 10_000)
    for i in range(traj.n_segments):
        P = traj.evaluate(traj.breaks[i] + s * traj.durations[i])
        assert np.all(P >= cor.lo[i] - 1e-9) and np.all(P <= cor.hi[i] + 1e-9), i


def test_boxes_city_path_is_within_2_percent_of_the_straight_line_and_rounds_never_lengthen_it():
    # the straight start-goal distance is a lower bound on any path; RRT*'s best 10 s path on the city is 578.6 m
    # (benchmarks/boxes.py), 0.3 % above it. Centre-weighted face graphs gave 591.4 m (2.5 % above the bound).
    w = load_world(MAPS / "city.json")
    res = plan(w, Robot(), planner="boxes:rounds=6", time_limit=60.0)  # a guard (a loaded machine: > 1 s)
    bound = float(np.linalg.norm(res.path[-1] - res.path[0]))
    assert res.solved and res.length <= 1.02 * bound
    costs = res.cost_history[:, 1]
    assert np.all(np.diff(costs) <= 1e-9)
    chk = make_checker(w, Robot())
    mp = res.margin_part()
    assert all(chk.segment_valid(a, b) for a, b in zip(mp[:-1], mp[1:], strict=True))


def test_a_pinch_exactly_as_wide_as_the_grown_robot_is_a_passage_everywhere(tmp_path):
    """Closed contact, one convention: the window is exactly 2 x (0.05 + 0.25) m wide in y, so the free set in it
    is a plane; the exact segment checker accepts the touching path through it, and so do maps check, plan's
    infeasibility verdict and the boxes planner (its path checked by dense brute-force sampling). 1 mm
    narrower, all say infeasible."""
    from conftest import DATA, dense_path_free

    from quadplan.world import make_checker

    src = DATA / "pinch" / "window-exact.txt"
    w, r = load_world(src), Robot()
    assert make_checker(w, r).segment_valid((1, 1.8, 1.5), (9, 1.8, 1.5))  # touching both sides
    reach = reachability(w, r, (1, 2, 1.5), (9, 2, 1.5))
    assert reach.connected and reach.pinch
    p = plan(w, r, planner="boxes")
    assert p.solved and dense_path_free(p.path, w, r)[0]
    assert abs(p.length - 8.0) < 0.05
    assert plan(w, r, planner="RRTConnect", time_limit=None, iterations=2000, seed=1).status != "infeasible"
    out = subprocess.run([sys.executable, "-m", "quadplan.cli", "maps", "check", str(src), "--json"],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    rep = json.loads(out.stdout)[0]
    assert rep["connected"] is True and rep["pinch"] is True
    narrow = tmp_path / "narrow.txt"
    narrow.write_text(src.read_text().replace("block 4 2.1 0 4.2 4 3", "block 4 2.099 0 4.2 4 3"))
    wn = load_world(narrow)
    assert not reachability(wn, r, (1, 2, 1.5), (9, 2, 1.5)).connected
    assert plan(wn, r, planner="boxes", time_limit=60.0).status == "infeasible"
