"""Planning: every planner, independent dense path checks, thin walls, seeds, repaired starts, errors."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import ASSIGNMENT, BOUNDED, MAPS, SEEDED, dense_path_free

from quadplan.errors import ConfigError, PlanningError
from quadplan.planning import parse_planner, plan, planner_names
from quadplan.world import FclScene, Query, Robot, World, load_world
from quadplan.world.fcl_scene import quat_slerp


@pytest.mark.parametrize("name", planner_names())
def test_every_planner_solves_map1_collision_free(name):
    w = load_world(MAPS / "map1.txt")
    r = Robot()
    res = plan(w, r, planner=name, time_limit=1.5, tree=True)
    assert res.status == "exact solution", res.status
    for p in (res.path, res.raw_path):
        ok, bad = dense_path_free(p, w, r)
        assert ok, bad[:3]
    np.testing.assert_array_equal(res.path[0], w.query.start)
    np.testing.assert_array_equal(res.path[-1], w.query.goal)
    assert res.length <= res.raw_length + 1e-9
    assert res.length >= np.linalg.norm(w.query.goal - w.query.start)
    if name == "BITstar":  # its planner data leaks in the 2.0.1 bindings: no tree, and a note says so
        assert res.tree_vertices is None and any("no tree" in n for n in res.notes)
    elif name != "AORRTC":  # AORRTC's getPlannerData returns an empty graph in OMPL 2.0.1
        assert len(res.tree_vertices) >= 2 and len(res.tree_edges) >= 1
    if name != "boxes":  # boxes checks no edge: its segments lie in free boxes by construction
        assert res.edge_checks > 0


@pytest.mark.parametrize("name", ASSIGNMENT)
def test_rrtstar_solves_every_assignment_map_in_one_second(name):
    w = load_world(MAPS / f"{name}.txt")
    r = Robot()
    res = plan(w, r, planner="RRTstar", **BOUNDED)
    assert res.solved
    assert dense_path_free(res.margin_part(), w, r)[0]
    # cost over time is recorded and never increases
    h = res.cost_history
    assert len(h) >= 1 and np.all(np.diff(h[:, 1]) <= 1e-9) and np.all(np.diff(h[:, 0]) >= 0)


@pytest.mark.parametrize("name", ASSIGNMENT)
def test_report_rrtstar_solves_every_assignment_map(name):
    w = load_world(MAPS / f"{name}.txt")
    r = Robot()
    res = plan(w, r, planner="report-rrtstar", time_limit=None, iterations=6000, seed=3)  # speed-independent
    assert res.solved
    assert dense_path_free(res.margin_part(res.raw_path), w, r)[0]


def thin_wall_world():
    # a 1 mm wall across the map with one 1 m x 1 m hole far from the straight line
    x0, x1 = 5.0, 5.001
    lo = [[x0, 0, 0], [x0, 2, 0], [x0, 1, 0], [x0, 1, 2]]
    hi = [[x1, 1, 4], [x1, 10, 4], [x1, 2, 1], [x1, 2, 4]]
    return World([0, 0, 0], [10, 10, 4], lo, hi, np.zeros((4, 3)), "thin", Query([1, 8, 2], [9, 8, 2]))


@pytest.mark.parametrize("name", ["RRTstar", "RRTConnect", "report-rrtstar"])
def test_thin_wall_is_not_tunnelled(name):
    w = thin_wall_world()
    r = Robot((0.05, 0.05, 0.025), 0.1)
    res = plan(w, r, planner=name, time_limit=2.0, seed=2)
    assert res.solved
    ok, bad = dense_path_free(res.raw_path, w, r, step=0.0002)
    assert ok, bad[:3]
    # the only way through is the hole at y 1-2, z 1-2
    crossing = [i for i in range(len(res.path) - 1) if (res.path[i, 0] - 5) * (res.path[i + 1, 0] - 5) < 0]
    assert crossing, "the path must cross the wall plane x = 5"
    for i in crossing:
        a, b = res.path[i], res.path[i + 1]
        t = (5.0 - a[0]) / (b[0] - a[0])
        y, z = a[1:] + t * (b[1:] - a[1:])
        assert (1.0 <= y <= 2.0) and (1.0 <= z <= 2.0), (y, z)


def _cli_plan(tmp_path, tag, seed, planner="RRTstar"):
    out = tmp_path / tag
    subprocess.run([sys.executable, "-m", "quadplan.cli", "plan", str(MAPS / "map1.txt"), "--planner", planner,
                    "--seed", str(seed), "--iterations", "1500", "--time", "30", "--out", str(out), "--quiet"],
                   check=True, capture_output=True)
    return np.loadtxt(out / "raw_path.csv", delimiter=",", skiprows=1), json.loads((out / "plan.json").read_text())


def test_seed_with_iteration_limit_reproduces_in_fresh_processes(tmp_path):
    a, ja = _cli_plan(tmp_path, "a", 11)
    b, _ = _cli_plan(tmp_path, "b", 11)
    c, _ = _cli_plan(tmp_path, "c", 12)
    assert ja["seeded"] and ja["seed"] == 11 and ja["iterations"] == 1500
    np.testing.assert_array_equal(a, b)
    assert a.shape != c.shape or not np.array_equal(a, c)


def test_report_rrtstar_seed_reproduces_in_process():
    w = load_world(MAPS / "map4.txt")
    a = plan(w, planner="report-rrtstar", iterations=800, time_limit=None, seed=5)
    b = plan(w, planner="report-rrtstar", iterations=800, time_limit=None, seed=5)
    np.testing.assert_array_equal(a.raw_path, b.raw_path)


def test_no_nanobind_leak_noise_at_exit(tmp_path):
    p = subprocess.run([sys.executable, "-m", "quadplan.cli", "plan", str(MAPS / "map2.txt"), *SEEDED,
                        "--tree", "--out", str(tmp_path)], capture_output=True, text=True)
    assert p.returncode == 0
    assert "leaked" not in p.stderr and "leaked" not in p.stdout


@pytest.mark.parametrize("name", ["map2", "map3"])
def test_repaired_starts_are_prepended(name):
    w = load_world(MAPS / f"{name}.txt")
    r = Robot()
    res = plan(w, r, **BOUNDED)
    assert res.solved and res.notes
    np.testing.assert_array_equal(res.path[0], w.query.start)
    np.testing.assert_array_equal(res.path[-1], w.query.goal)
    # the escape legs are flown by the bare robot; the rest keeps the full margin
    bare = Robot(r.half_extents, 0.0)
    from quadplan.world import make_checker

    bare_c = make_checker(w, bare, bounds_shrink=0.0)
    assert bare_c.path_valid(res.path)
    k = 3 if name == "map3" else 2  # escape points at the start: map3 climbs then steps in x
    assert len(res.start_escape) == k and len(res.goal_escape) == 2
    assert dense_path_free(res.margin_part(), w, r)[0]


def test_se3_path_poses_are_free():
    w = World([0, 0, 0], [6, 6, 3], [[2.5, 0, 0]], [[3.5, 4, 3]], np.zeros((1, 3)), "wall",
              Query([1, 1, 1.5], [5, 1, 1.5]))
    r = Robot((0.2, 0.05, 0.05), 0.05)
    res = plan(w, r, space="se3", simplify=False, **BOUNDED)  # seeded and iteration-bounded: any load
    assert res.solved and res.orientations is not None
    scene = FclScene(w, r)
    for i in range(len(res.raw_path) - 1):
        for s in np.linspace(0, 1, 200):
            p = res.raw_path[i] + s * (res.raw_path[i + 1] - res.raw_path[i])
            assert scene.pose_valid(p, quat_slerp(res.orientations[i], res.orientations[i + 1], s))


def test_bad_planner_names_and_parameters():
    with pytest.raises(ConfigError,
                       match=r"unknown planner 'RRTStr'; did you mean 'RRTstar'\? known planners: RRT, RRTConnect"):
        parse_planner("RRTStr")
    with pytest.raises(ConfigError, match="no parameter 'rnge'; valid keys: .*range"):
        parse_planner("RRTstar:rnge=1")
    with pytest.raises(ConfigError, match="goal_bias='x' is not a number"):
        parse_planner("RRTstar:goal_bias=x")
    with pytest.raises(ConfigError, match="write key=value"):
        parse_planner("RRTstar:range")
    with pytest.raises(ConfigError, match="is not a boolean"):
        parse_planner("RRTstar:tree_pruning=maybe")
    spec = parse_planner("geometric_rrtstar:range=2,goal_bias=0.2")
    assert spec.name == "RRTstar" and spec.params == {"range": 2.0, "goal_bias": 0.2}


def test_planner_settings_are_applied_and_recorded():
    w = load_world(MAPS / "map4.txt")
    res = plan(w, planner="RRTstar:range=3", iterations=3000, time_limit=None)
    assert res.settings["range"] == 3.0 and res.settings["rewire_factor"] == 1.1
    # with range 3 m no raw edge is longer than 3 m
    assert res.solved
    assert np.max(np.linalg.norm(np.diff(res.raw_path, axis=0), axis=1)) <= 3.0 + 1e-9


def test_checker_exception_becomes_clear_error(monkeypatch):
    import quadplan.planning.ompl_plan as op

    def boom(*a):
        raise ZeroDivisionError("bad box")

    monkeypatch.setattr(op, "segment_free", boom)
    with pytest.raises(PlanningError, match="the validity checker raised ZeroDivisionError: bad box"):
        plan(load_world(MAPS / "map1.txt"), time_limit=0.5)


def test_cli_plan_writes_files(tmp_path):
    from quadplan.cli import main

    assert main(["plan", str(MAPS / "map4.txt"), *SEEDED, "--tree", "--out", str(tmp_path), "--quiet"]) == 0
    data = json.loads((tmp_path / "plan.json").read_text())
    for key in ("status", "cost", "length", "time", "iterations", "state_checks", "edge_checks", "seed",
                "settings"):
        assert key in data
    assert (tmp_path / "tree.csv").read_text().startswith("x0,y0,z0,x1,y1,z1")
    path = np.loadtxt(tmp_path / "path.csv", delimiter=",", skiprows=1)
    assert path.shape[1] == 3 and len(path) >= 2


def _segfault(*args, **kwargs):
    import os
    import signal

    os.kill(os.getpid(), signal.SIGSEGV)


def test_a_planner_crash_is_a_status_not_the_end_of_the_cli(monkeypatch, tmp_path, capsys):
    """The CLI runs OMPL's native solve in a fork: a solve that dies of SIGSEGV gives status 'crash', plan.json
    and exit 1, in plan and run alike (the injected crash stands in for OMPL 2.0.1's AORRTC on the city)."""
    import importlib
    import json

    ompl_plan = importlib.import_module("quadplan.planning.ompl_plan")
    from quadplan.cli import main

    monkeypatch.setattr(ompl_plan, "solve_ompl", _segfault)  # what every OMPL planner's solve calls
    out = tmp_path / "p"
    assert main(["plan", str(MAPS / "map1.txt"), "--planner", "RRTConnect", "--time", "0.5", "--out", str(out)]) == 1
    d = json.loads((out / "plan.json").read_text())
    assert d["status"] == "crash" and not d["solved"]
    assert "SIGSEGV" in d["notes"][-1] and "this process went on" in d["notes"][-1]
    assert "FAILED: crash" in capsys.readouterr().out
    run = tmp_path / "r"
    assert main(["run", str(MAPS / "map1.txt"), "--planner", "RRTConnect", "--time", "0.5", "--out", str(run)]) == 1
    r = json.loads((run / "run.json").read_text())
    assert r["ok"] is False and r["failed_stage"] == "plan"


def test_the_api_keeps_crashes_out_of_the_caller_when_asked(monkeypatch):
    import importlib

    ompl_plan = importlib.import_module("quadplan.planning.ompl_plan")

    monkeypatch.setattr(ompl_plan, "solve_ompl", _segfault)
    p = plan(load_world(MAPS / "map1.txt"), Robot(), planner="RRT", time_limit=0.5, isolate=True)
    assert p.status == "crash" and len(p.path) == 0 and not p.solved


def test_aorrtc_on_the_city_never_kills_the_cli(tmp_path):
    """The real case: OMPL 2.0.1's AORRTC segfaults on the shipped city; the command reports it and exits 1
    (or 0 should a run get through), never with a signal."""
    exe = str(Path(sys.executable).parent / "quadplan")
    r = subprocess.run([exe, "plan", str(MAPS / "city.json"), "--planner", "AORRTC", "--time", "1", "--seed", "1",
                        "--out", str(tmp_path / "a")], capture_output=True, text=True)
    assert r.returncode in (0, 1), r.stderr[-2000:]
    assert (tmp_path / "a" / "plan.json").exists()
    if r.returncode == 1:
        assert "crash" in r.stdout or "FAILED" in r.stdout


def test_seeded_boxes_says_it_is_deterministic():
    p = plan(load_world(MAPS / "map1.txt"), Robot(), planner="boxes", seed=5)
    assert p.solved
    assert any("deterministic" in n for n in p.notes)
    assert not any("RNG was already in use" in n for n in p.notes)


def test_planners_lists_only_what_a_planner_can_take(capsys):
    from quadplan.cli import main

    assert main(["planners"]) == 0
    out = capsys.readouterr().out
    listing, current = {}, None
    for line in out.split("\n\n")[0].splitlines():
        if line and not line.startswith(" "):
            current = line.strip()
            listing[current] = []
        elif current and line.strip():
            listing[current].append(line.split()[0])
    assert len(listing) == len(planner_names())
    box_sampling = {"PRM", "PRMstar", "report-rrtstar"}  # the planners OMPL 2.0.1's bindings let a sampler into
    for name, keys in listing.items():
        assert ("sampler" in keys) == (name in box_sampling), name


@pytest.mark.parametrize("planner", ["RRTConnect", "RRTstar", "KPIECE1", "BITstar"])
def test_a_seed_holds_in_one_process_after_other_plans(planner):
    """OMPL 2.0.1 reseeds its seed generator on every RNG.setSeed, even after sampling has started: a seeded,
    iteration-bounded plan gives the same path after unseeded plans in the same process as in a fresh one."""
    w = load_world(MAPS / "map3.txt")
    plan(w, Robot(), planner="RRT", time_limit=None, iterations=200)  # the RNG is in use now
    a = plan(w, Robot(), planner=planner, time_limit=None, iterations=800, seed=9)
    plan(w, Robot(), planner="RRTConnect", time_limit=None, iterations=300)
    b = plan(w, Robot(), planner=planner, time_limit=None, iterations=800, seed=9)
    exe = str(Path(sys.executable).parent / "quadplan")
    r = subprocess.run([exe, "plan", str(MAPS / "map3.txt"), "--planner", planner, "--iterations", "800", "--time",
                        "600", "--seed", "9", "--json"], capture_output=True, text=True)
    fresh = json.loads(r.stdout)
    assert a.seeded and b.seeded and np.array_equal(a.raw_path, b.raw_path)
    assert a.status == fresh["status"] and a.iterations == fresh["iterations"]
    assert a.cost == fresh["cost"] or (np.isnan(a.cost) and fresh["cost"] is None)  # strict JSON: NaN as null
    assert not any("no effect" in n for n in a.notes + b.notes)


def test_shortcut_stops_at_its_deadline_and_keeps_a_valid_path():
    import time

    from quadplan.planning.simplify import shortcut
    from quadplan.world import make_checker

    w = load_world(MAPS / "map1.txt")
    c = make_checker(w, Robot())
    p = plan(w, Robot(), planner="RRT", time_limit=None, iterations=3000, seed=2, simplify=False)
    assert p.solved
    raw = p.margin_part(p.raw_path)
    assert len(shortcut(raw, c)) < len(raw)
    late = shortcut(raw, c, deadline=time.perf_counter() - 1.0)  # out of time at once: the path as it is
    assert np.array_equal(late, raw) or len(late) == len(raw)
    assert all(c.segment_valid(a, b) for a, b in zip(late[:-1], late[1:], strict=True))


def test_a_plan_says_how_many_segments_are_escape_legs():
    """PlanResult.head / tail: the escape legs' segment counts that optimise() takes (map2's start and goal are
    repaired: one segment each; map1's are not; an approximate path has no goal leg: tail 0, not -1)."""
    w2 = load_world(MAPS / "map2.txt")
    p = plan(w2, Robot(), planner="boxes")
    assert (p.head, p.tail) == (len(p.start_escape) - 1, len(p.goal_escape) - 1) == (1, 1)
    assert np.array_equal(p.margin_part(), p.path[1:-1])
    p1 = plan(load_world(MAPS / "map1.txt"), Robot(), planner="boxes")
    assert (p1.head, p1.tail) == (0, 0)
    forest = load_world(MAPS / "forest.txt")
    pa = plan(forest, Robot(), planner="RRTstar", iterations=3000, time_limit=None, seed=1)
    assert pa.status == "approximate solution" and len(pa.goal_escape) == 0 and pa.tail == 0
