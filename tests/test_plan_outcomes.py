"""What a plan says it reached (issue 37): approximate paths, budgets, SE3 goals on the margin's surface."""

import numpy as np
import pytest
from conftest import dense_path_free

from quadplan.planning import plan
from quadplan.planning.contract import PlannerInfo, PlannerOutput
from quadplan.planning.registry import register_planner, unregister_planner
from quadplan.planning.result import path_length
from quadplan.world import Query, Robot, World

GROWN = Robot().inflation  # (0.3, 0.3, 0.275) m: the default robot's half extents plus its margin


def slot_world(slack: float = 0.0) -> World:
    """A wall at x 4.9-5.1 with one slot off the straight start-goal line, `slack` m wider than the grown robot
    (0: exactly as wide, a passage no sampling planner finds)."""
    wy, wz = 2 * GROWN[1] + slack, 2 * GROWN[2] + slack
    y0, z0 = 7.0 - wy / 2, 2.0 - wz / 2
    lo = [[4.9, 0, 0], [4.9, y0 + wy, 0], [4.9, y0, 0], [4.9, y0, z0 + wz]]
    hi = [[5.1, y0, 4], [5.1, 10, 4], [5.1, y0 + wy, z0], [5.1, y0 + wy, 4]]
    return World([0, 0, 0], [10, 10, 4], lo, hi, np.zeros((4, 3)), "slot", Query([1, 2, 1], [9, 8, 3]))


def _check_approximate(res, w, r):
    """An approximate result: its path begins at the start, is free (dense brute-force samples), its cost is its
    own (raw) length, and its note gives the true distance from where it stops to the goal."""
    assert res.status == "approximate solution"
    np.testing.assert_array_equal(res.path[0], w.query.start)
    assert dense_path_free(res.path, w, r)[0] and dense_path_free(res.raw_path, w, r)[0]
    assert res.cost == pytest.approx(path_length(res.raw_path), abs=1e-9)
    end = res.path[-1]
    gap = float(np.linalg.norm(end - w.query.goal))
    note = next(n for n in res.notes if n.startswith("approximate:"))
    assert f"({end[0]:.3f}, {end[1]:.3f}, {end[2]:.3f}), {gap:.3f} m from the goal" in note
    assert gap > 1.0  # the wall is between


@pytest.mark.parametrize("name", ["AORRTC", "RRTConnect", "RRTstar", "RRT", "KPIECE1"])
def test_approximate_path_on_an_unsolvable_slot_is_free_and_its_own_length(name):
    w, r = slot_world(0.0), Robot()
    res = plan(w, r, None, name, time_limit=60.0, iterations=2000, seed=2, tree=False)
    _check_approximate(res, w, r)


def _goal_vertex(task):
    """A planner whose best answer is a vertex of a search from the goal, not joined to the start (AORRTC's
    approximate answer on the issue's narrow slot: the goal tree's root, cost 0.0)."""
    return PlannerOutput("approximate solution", raw=np.asarray(task.goal, float)[None, :], iterations=1, cost=0.0)


def test_an_approximate_path_that_does_not_begin_at_the_start_is_not_reached():
    """Before: path.csv was start -> goal, straight through the wall, 'the path stops at (9, 8, 3), 0.000 m from
    the goal'. Now nothing of such an answer is kept: the path is the start alone, its length 0, and the note
    says how far the start is from the goal."""
    register_planner(PlannerInfo("goal-vertex", _goal_vertex, spaces=("r3",), objectives=("length",),
                                 goal_tolerance=False))
    try:
        w, r = slot_world(0.0), Robot()
        res = plan(w, r, None, "goal-vertex", time_limit=60.0)
    finally:
        unregister_planner("goal-vertex")
    _check_approximate(res, w, r)
    assert len(res.path) == 1 and res.cost == 0.0 and res.length == 0.0
    assert any("not at the start" in n for n in res.notes)


def _scenario(argv):
    from quadplan.cli.args import scenario_from_args
    from quadplan.cli.main import build_parser

    return scenario_from_args(build_parser().parse_args(argv), None)


def test_iterations_without_time_means_no_time_limit(tmp_path):
    """`plan map1 --iterations 2000` ran under the default 1 s limit too (1,003 iterations from a cold kernel
    cache); now the iteration budget is the only bound, --time with it keeps both, and a scenario file's own
    time_limit stays."""
    assert _scenario(["plan", "map1", "--iterations", "2000"]).planning.time_limit is None
    assert _scenario(["plan", "map1", "--iterations", "2000", "--time", "3"]).planning.time_limit == 3.0
    assert _scenario(["plan", "map1"]).planning.time_limit == 1.0
    toml = tmp_path / "s.toml"
    toml.write_text('world = "map1"\n[planning]\ntime_limit = 4.0\n')
    assert _scenario(["plan", str(toml), "--iterations", "50"]).planning.time_limit == 4.0
    toml.write_text('world = "map1"\n[planning]\nplanner = "RRT"\n')
    assert _scenario(["plan", str(toml), "--iterations", "50"]).planning.time_limit is None


def test_an_iteration_budget_cut_by_the_time_limit_says_so():
    from quadplan.world import load_world
    from quadplan.world.shipped import SHIPPED_MAPS

    w = load_world(SHIPPED_MAPS / "map1.txt")
    for name in ("RRTstar", "report-rrtstar"):  # 10^9 iterations cannot fit in 1 ms on any machine
        res = plan(w, Robot(), None, name, time_limit=1e-3, iterations=10**9, seed=1, tree=False)
        assert res.iterations < 10**9
        assert any(n.startswith(f"the 0.001 s time limit stopped {name} after ") and "of its 1,000,000,000 "
                   "iterations" in n for n in res.notes), res.notes
    full = plan(w, Robot(), None, "RRTstar", time_limit=None, iterations=500, seed=1, tree=False)
    assert full.iterations == 500 and not any("time limit stopped" in n for n in full.notes)


def test_seeded_iteration_budget_gives_one_path_from_a_cold_or_a_warm_kernel_cache(tmp_path):
    """The issue's case through the CLI: a fresh, empty kernel cache (everything compiled in the run by numba's
    JIT, not the ahead-of-time build: quadplan._aot) and the warm one give the same path, bit for bit, and the
    whole budget."""
    import json
    import os
    import subprocess
    import sys

    runs = {}
    cold = {**os.environ, "QUADPLAN_CACHE_DIR": str(tmp_path / "cache"), "QUADPLAN_KERNELS": "jit"}
    for kind, env in (("cold", cold),
                      ("warm", os.environ)):
        out = tmp_path / kind
        p = subprocess.run([sys.executable, "-m", "quadplan.cli", "plan", "map1", "--iterations", "2000", "--seed",
                            "3", "--out", str(out), "--quiet"], env=env, capture_output=True, text=True, timeout=900)
        assert p.returncode == 0, p.stderr
        runs[kind] = ((out / "path.csv").read_text(), json.loads((out / "plan.json").read_text())["iterations"])
    assert runs["cold"] == runs["warm"] and runs["cold"][1] == 2000


def test_boxes_planner_gives_one_path_whatever_the_time_or_says_timeout():
    """The boxes planner's rounds were cut by the deadline at different points (470.59 m / 472.55 m on a large
    city, status exact either way); now a plan is the converged path or 'timeout'."""
    from quadplan.world import load_world
    from quadplan.world.shipped import SHIPPED_MAPS

    w = load_world(SHIPPED_MAPS / "city.json")
    ref = plan(w, Robot(), None, "boxes", time_limit=600.0, tree=False)
    assert ref.solved
    seen = set()
    for limit in (0.001, 0.01, 0.05, 0.1, 0.2, 0.4, 1.0):
        res = plan(w, Robot(), None, "boxes", time_limit=limit, tree=False)
        seen.add(res.status)
        if res.status == "timeout":
            assert len(res.path) == 0 and any(n.startswith("timeout") for n in res.notes)
        else:
            assert res.status == "exact solution"
            np.testing.assert_array_equal(res.path, ref.path)
    assert "timeout" in seen  # 1 ms cannot hold the decomposition's rounds


def _turns_fit(world, robot, p, angle=0.15):
    """The grown box at p fits turned by +-angle rad about each world axis (python-fcl, the independent
    reference: its boxes 1 nm smaller, as the suite's SE3 tests use it)."""
    from quadplan.world import FclScene

    scene = FclScene(world, robot)
    for axis in np.eye(3):
        for a in (angle, -angle):
            q = np.concatenate([[np.cos(a / 2)], np.sin(a / 2) * axis])
            if not scene.pose_valid(p, q):
                return False
    return True


@pytest.mark.parametrize("world_name", ["map2.txt", "map3.txt"])
def test_se3_ends_on_the_margin_surface_continue_to_where_the_box_can_turn(world_name, tmp_path):
    """map2's and map3's repaired ends lie on the margin's surface, where only turns about the face's normal fit;
    over SE3 the planner's ends are moved on (a leg at the axis-aligned attitude, free for the grown robot)
    to where turns fit; path.csv reads back bit for bit."""
    from quadplan.planning.files import read_path_csv, write_plan
    from quadplan.world import load_world, make_checker
    from quadplan.world.query import check_query
    from quadplan.world.shipped import SHIPPED_MAPS

    w, r = load_world(SHIPPED_MAPS / world_name), Robot()
    cq = check_query(w, r)
    assert not _turns_fit(w, r, cq.goal.position)  # the R3 repair leaves the goal on the surface
    res = plan(w, r, cq, "RRTConnect", space="se3", time_limit=60.0, iterations=20000, seed=1, tree=False)
    assert res.solved
    full = make_checker(w, r)
    for leg, e in ((res.start_escape, cq.start.escape), (res.goal_escape, cq.goal.escape[::-1])):
        assert len(leg) > len(e)  # the R3 escape, then the legs to room
    se3_start, se3_goal = res.start_escape[-1], res.goal_escape[0]
    assert _turns_fit(w, r, se3_start) and _turns_fit(w, r, se3_goal)
    k = len(cq.start.escape) - 1  # the R3 escape's segments (the bare robot's); the rest keeps the margin
    assert full.path_valid(res.start_escape[k:]) and full.path_valid(res.goal_escape[:len(res.goal_escape) - k])
    write_plan(res, tmp_path)
    back = read_path_csv(tmp_path / "path.csv")
    np.testing.assert_array_equal(back, res.path)


def test_se3_default_planner_reaches_a_goal_repaired_into_a_corner():
    """A goal repaired onto two faces (a bound's corner): RRT*, the default, over SE3 with its default settings,
    reached it in 7 of 10 seeds at 3,000 iterations with the goal on the surface, 10 of 10 now."""
    w = World([0, 0, 0], [10, 10, 5], [[4, 0, 0]], [[5, 7, 5]], np.zeros((1, 3)), "corner",
              Query([1, 2, 2], [10, 0, 0]))
    solved = [plan(w, Robot(), None, space="se3", time_limit=60.0, iterations=3000, seed=s, tree=False).solved
              for s in range(1, 11)]
    assert all(solved), solved


@pytest.mark.parametrize("world_name", ["map1.txt", "map2.txt", "map3.txt", "map4.txt", "city.json"])
def test_se3_default_planner_on_shipped_maps(world_name):
    """The default planner (RRT*) over SE3 with the default settings and each map's own query, bounded by
    6,000 iterations (about its 1 s default on an idle machine) instead of the clock: exact and free for the
    oriented box (python-fcl at dense samples of every segment, slerped attitude). map2 (its goal 8 m down a 1 m
    gap) was approximate at 6,000 to 58,833 iterations before the goal leg (ompl_plan.se3_goal_leg)."""
    from quadplan.world import FclScene, load_world
    from quadplan.world.fcl_scene import quat_slerp
    from quadplan.world.shipped import SHIPPED_MAPS

    w, r = load_world(SHIPPED_MAPS / world_name), Robot()
    res = plan(w, r, None, space="se3", time_limit=60.0, iterations=6000, seed=1, tree=False, simplify=False)
    assert res.solved, res.notes
    scene = FclScene(w, r)
    P, Q = res.raw_path, res.orientations
    lo, hi = res.head, len(P) - 1 - res.tail  # the escape legs are the bare robot's
    for i in range(lo, hi):
        n = max(2, int(np.linalg.norm(P[i + 1] - P[i]) / 0.05))
        for s in np.linspace(0, 1, n):
            assert scene.pose_valid(P[i] + s * (P[i + 1] - P[i]), quat_slerp(Q[i], Q[i + 1], s)), (i, s)


def test_se3_goal_leg_picks_the_least_total_valid_vertex():
    """se3_goal_leg against brute force on a random tree: of the vertices whose motion to the goal is accepted,
    the one with the least (length to come along the tree + distance to the goal), and its chain from the root."""
    from quadplan.planning.ompl_plan import se3_goal_leg

    rng = np.random.default_rng(5)
    n = 60
    pos = rng.uniform(0, 10, (n, 3))
    parent = np.array([-1] + [int(rng.integers(0, k)) for k in range(1, n)])
    edges = np.array([[parent[k], k] for k in range(1, n)])
    goal = np.array([10.0, 10.0, 10.0])
    accepted = set(rng.choice(n, 12, replace=False).tolist())
    come = np.zeros(n)
    for k in range(1, n):  # parents come first
        come[k] = come[parent[k]] + np.linalg.norm(pos[k] - pos[parent[k]])
    best = min(accepted, key=lambda k: come[k] + np.linalg.norm(pos[k] - goal))
    chain, checks = se3_goal_leg(pos, np.tile([1.0, 0, 0, 0], (n, 1)), edges, [0], goal,
                                 lambda p, q, g, qg: any(np.array_equal(p, pos[k]) for k in accepted))
    ref = [best]
    while parent[ref[-1]] >= 0:
        ref.append(int(parent[ref[-1]]))
    assert chain == ref[::-1] and checks >= 1
    assert se3_goal_leg(pos, np.tile([1.0, 0, 0, 0], (n, 1)), edges, [0], goal, lambda *a: False)[0] == []
