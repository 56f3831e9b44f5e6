"""One orchestrator, one typed contract per part, settings checked when built (issue 20).

- every settings type refuses a bad value when it is constructed, as the loader does, and converts a user's
  spelling the same way;
- a planner registered from outside the package (a plugin module) is planned with by plan(), listed by
  `quadplan planners`, taken by `--planner` and by a sweep;
- pipeline.run is the one place that decides failure: the same failure gives the same exit code from plan,
  traj, fly and run (0 success, 1 the job ran and failed, 2 bad input before any work); given paths and
  trajectories are honoured by every command that takes them.
"""

from __future__ import annotations

import json
import os
import sqlite3
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from conftest import MAPS, SEEDED

from quadplan.errors import ConfigError
from quadplan.flight import FlightSettings
from quadplan.pipeline import QuerySettings, Scenario
from quadplan.planning.settings import PlanningSettings
from quadplan.schema import load
from quadplan.trajectory import TrajectorySettings
from quadplan.trajectory.qp import QPSettings
from quadplan.world import Robot

EXE = str(Path(sys.executable).parent / "quadplan")


@pytest.mark.parametrize("make, match", [
    (lambda: FlightSettings(dt=-1.0), r"FlightSettings: dt: .*greater than or equal to .*\(got -1.0\)"),
    (lambda: FlightSettings(controller="lqr"),
     r"FlightSettings: controller: unknown controller 'lqr'; known controllers: px4-pid, se3 \(got 'lqr'\)"),
    (lambda: PlanningSettings(space="r4"), r"PlanningSettings: space: .*'r3' or 'se3'"),
    (lambda: PlanningSettings(seed=-5), r"PlanningSettings: seed: .*greater than or equal to 1"),
    (lambda: PlanningSettings(planner="RRTstr"), r"did you mean 'RRTstar'"),
    (lambda: PlanningSettings(time_limit=None, iterations=None), "a time limit .* or an iteration limit"),
    (lambda: Robot((0.1, 0.1)), r"Robot: half_extents"),
    (lambda: Robot(margin=float("nan")), r"Robot: margin: must be a finite number"),
    (lambda: QPSettings(degree=0), r"QPSettings: degree: .*greater than or equal to 1"),
    (lambda: QPSettings(degree=5, minimize=6), r"QPSettings: minimize: .*less than or equal to 5"),
    (lambda: TrajectorySettings(vmax=-1.0), r"TrajectorySettings: vmax: .*greater than or equal to 0.01"),
    (lambda: TrajectorySettings(solver="gurobi"), r"unknown solver 'gurobi'"),
    (lambda: QuerySettings(goal_tolerance=-1.0), r"QuerySettings: goal_tolerance"),
    (lambda: Scenario(world="x.txt", stages=("flight",)), r"each stage needs the ones before it"),
])
def test_settings_refuse_bad_values_when_built(make, match):
    with pytest.raises(ConfigError, match=match):
        make()


def test_settings_convert_as_the_loader_does_and_defaults_are_valid():
    p = PlanningSettings(planner="RRTstar:range=2", seed=3, iterations=10)
    assert p.planner.name == "RRTstar" and p.planner.params == {"range": 2.0}
    assert p == load(PlanningSettings, {"planner": "RRTstar:range=2", "seed": 3, "iterations": 10})
    assert Robot(np.array([0.1, 0.2, 0.3]), 0).half_extents == (0.1, 0.2, 0.3)
    assert QPSettings(minimize="jerk").minimize == 3
    for kind in (PlanningSettings, FlightSettings, TrajectorySettings, QPSettings, Robot, QuerySettings):
        assert load(kind, {}) == kind()  # every default passes its own annotation


PLUGIN = '''
"""A planner from outside quadplan: the straight segment when it is free (one registration, nothing else)."""
import numpy as np

from quadplan.planning.contract import PlannerInfo, PlannerOutput
from quadplan.planning.registry import Param, register_planner


def solve(task):
    a, b = task.start, task.goal
    if not task.checker.segment_valid(a, b):
        return PlannerOutput("timeout", iterations=1, notes=("the straight segment is blocked",))
    P = np.vstack([a, b])
    return PlannerOutput("exact solution", raw=P, iterations=1, cost=float(np.linalg.norm(b - a)), edge_checks=1)


register_planner(PlannerInfo("straight", solve, {"lift": Param("lift", "", float, 0.0)}, spaces=("r3",),
                             objectives=("length",), goal_tolerance=False, deterministic=True,
                             summary="the straight segment, or nothing"))
'''

OPEN_WORLD = "boundary 0 0 0 10 10 5\nblock 4 8 0 6 10 5 255 0 0\nstart 1 1 2\ngoal 9 2 2\n"


@pytest.fixture
def plugin_env(tmp_path):
    (tmp_path / "straight_plugin.py").write_text(PLUGIN)
    (tmp_path / "open.txt").write_text(OPEN_WORLD)
    path = os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")])
    return {**os.environ, "PYTHONPATH": path, "QUADPLAN_PLUGINS": "straight_plugin"}


def _q(env, *args, cwd=None):
    """The CLI in a fresh directory (a `run` without --out writes out/<map>-<time> there, not in the checkout)."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        return subprocess.run([EXE, *map(str, args)], capture_output=True, text=True, env=env, cwd=cwd or tmp)


def test_a_planner_registered_from_outside_is_listed_planned_with_and_swept(plugin_env, tmp_path):
    listing = _q(plugin_env, "planners")
    assert listing.returncode == 0 and "\nstraight" in listing.stdout and "lift" in listing.stdout
    p = _q(plugin_env, "plan", tmp_path / "open.txt", "--planner", "straight:lift=1", "--json")
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert d["status"] == "exact solution" and d["planner"] == "straight"
    assert abs(d["length"] - np.hypot(8, 1)) < 1e-9  # the segment (1,1,2) -> (9,2,2), checked exactly
    blocked = _q(plugin_env, "plan", MAPS / "map1.txt", "--planner", "straight")  # a wall in the way
    assert blocked.returncode == 1 and "FAILED: timeout" in blocked.stdout
    se3 = _q(plugin_env, "plan", tmp_path / "open.txt", "--planner", "straight", "--space", "se3")
    assert se3.returncode == 2 and "straight plans over r3 only" in se3.stderr  # its capabilities, as data
    sweep = tmp_path / "s.toml"
    sweep.write_text(f'[sweep]\nname = "plug"\nmaps = ["{tmp_path / "open.txt"}"]\nruns = 2\n'
                     'time_limit = 5\niterations = 100\n\n[[planners]]\nname = "straight"\n\n'
                     '[[planners]]\nname = "RRTConnect"\n')
    db = tmp_path / "p.db"
    b = _q(plugin_env, "bench", sweep, "--db", db, "--workers", "1", "--quiet")
    assert b.returncode == 0, b.stderr
    conn = sqlite3.connect(db)
    got = conn.execute("SELECT p.name, COUNT(*), SUM(r.solved) FROM runs r JOIN plannerConfigs p "
                       "ON p.id = r.plannerid GROUP BY p.name").fetchall()
    conn.close()
    assert {name: (n, s) for name, n, s in got}["geometric_straight"] == (2, 2)


def test_a_plugin_that_fails_to_import_is_named(tmp_path):
    env = {**os.environ, "QUADPLAN_PLUGINS": "no_such_plugin_module"}
    r = _q(env, "planners")
    assert r.returncode == 2 and "plugin 'no_such_plugin_module'" in r.stderr and "Traceback" not in r.stderr


def test_register_planner_refuses_a_name_taken_and_not_a_record():
    from quadplan.planning.contract import PlannerInfo
    from quadplan.planning.registry import register_planner

    with pytest.raises(ConfigError, match="registered already"):
        register_planner(PlannerInfo("RRTstar", lambda task: None))
    with pytest.raises(ConfigError, match="takes a PlannerInfo"):
        register_planner({"name": "x"})
    from quadplan.planning.registry import planner_names, unregister_planner

    register_planner(PlannerInfo("test-nothing", lambda task: None))
    assert "test-nothing" in planner_names()
    unregister_planner("test-nothing")
    assert "test-nothing" not in planner_names()
    with pytest.raises(ConfigError, match="built in"):
        unregister_planner("RRTstar")


# --- one orchestrator: the same failure, the same exit code, from every command ---------------------------

def _scenario(tmp_path, body: str) -> Path:
    f = tmp_path / "s.toml"
    f.write_text(f'world = "{MAPS / "map1.txt"}"\n' + textwrap.dedent(body))
    return f


COMMANDS = ("plan", "traj", "fly", "run")
PLANNED = """
        [planning]
        planner = "RRTConnect"
        time_limit = 600
        iterations = 3000
        seed = 1
        """  # seeded and iteration-bounded: the same plan on any machine and load


@pytest.mark.parametrize("command", COMMANDS)
def test_a_planning_failure_exits_1_from_every_command(command, tmp_path):
    r = _q(None, command, MAPS / "window.txt", "--planner", "RRT", "--iterations", "5", "--time", "30",
           "--seed", "1", "--out", tmp_path / "o")
    assert r.returncode == 1, (r.stdout, r.stderr)
    assert "approximate solution" in r.stdout and "FAILED" in r.stdout and "Traceback" not in r.stderr
    assert json.loads((tmp_path / "o" / "plan.json").read_text())["status"] == "approximate solution"


@pytest.mark.parametrize("command", COMMANDS)
def test_an_infeasible_query_exits_1_without_advice_to_plan_longer(command, tmp_path):
    # the exact check proves it before any planner runs; the limit is a guard (at --time 1 its 0.5 s share ran
    # out on a loaded machine, the planner ran, and the failure advised more --time)
    r = _q(None, command, MAPS / "map1.txt", "--margin", "1.2", "--planner", "RRTConnect", "--time", "60",
           "--iterations", "2000", "--seed", "1")
    assert r.returncode == 1, (r.stdout, r.stderr)
    assert "infeasible" in r.stdout and "--time" not in r.stdout


@pytest.mark.parametrize("command", COMMANDS)
def test_bad_input_exits_2_before_any_work_from_every_command(command, tmp_path):
    out = tmp_path / "o"
    r = _q(None, command, MAPS / "map1.txt", "--planner", "RRTstr", "--out", out)
    assert r.returncode == 2 and "did you mean 'RRTstar'" in r.stderr and not out.exists()


@pytest.mark.parametrize("command", ("traj", "fly", "run"))
def test_a_trajectory_failure_exits_1(command, tmp_path):
    # the back end's own limit, 1 ns, runs out on any machine: the stage ran and produced no trajectory
    f = _scenario(tmp_path, PLANNED + """
        [trajectory]
        max_resolves = 2
        solver_time = 1e-9
        """)
    r = _q(None, command, f)
    assert r.returncode == 1, (r.stdout, r.stderr)
    assert "time limit" in r.stdout and "FAILED" in r.stdout and "Traceback" not in r.stderr


@pytest.mark.parametrize("command", ("fly", "run"))
def test_a_flight_failure_exits_1(command, tmp_path):
    f = _scenario(tmp_path, PLANNED + """
        [flight]
        hover_time = 0.0
        goal_position = 1e-9
        """)
    r = _q(None, command, f)
    assert r.returncode == 1, (r.stdout, r.stderr)
    assert "timeout" in r.stdout and "FAILED" in r.stdout


def test_given_paths_and_trajectories_are_honoured(tmp_path):
    """traj/run --path optimise the given path (a planner's own path.csv with its escape legs: map2's start
    and goal are repaired); fly/run --trajectory fly the given one; both at once are refused."""
    p = _q(None, "plan", MAPS / "map2.txt", *SEEDED, "--out", tmp_path / "p")
    assert p.returncode == 0, p.stderr
    path = tmp_path / "p" / "path.csv"
    t = _q(None, "traj", MAPS / "map2.txt", "--path", path, "--out", tmp_path / "t")
    assert t.returncode == 0, (t.stdout, t.stderr)
    assert "the path was given" in t.stdout and not (tmp_path / "t" / "plan.json").exists()
    r = _q(None, "run", MAPS / "map2.txt", "--path", path, "--out", tmp_path / "r")
    assert r.returncode == 0, (r.stdout, r.stderr)
    run = json.loads((tmp_path / "r" / "run.json").read_text())
    assert run["ok"] and run["plan_time"] is None and run["rmse"] < 0.05
    traj = tmp_path / "t" / "trajectory.json"
    g = _q(None, "run", MAPS / "map2.txt", "--trajectory", traj, "--out", tmp_path / "g")
    assert g.returncode == 0, (g.stdout, g.stderr)
    flown = json.loads((tmp_path / "g" / "run.json").read_text())
    assert flown["ok"] and flown["traj_cost"] is None and flown["rmse"] < 0.05
    both = _q(None, "fly", MAPS / "map2.txt", "--trajectory", traj, "--path", path)
    assert both.returncode == 2 and "give one" in both.stderr
    wrong = _q(None, "traj", MAPS / "map1.txt", "--path", path)  # map2's path on map1
    assert wrong.returncode == 2 and "the given path begins at" in wrong.stderr


def test_a_given_path_through_an_obstacle_is_refused_naming_the_segment(tmp_path):
    f = tmp_path / "path.csv"
    f.write_text("x,y,z\n1,1,2\n9,2,2\n")
    (tmp_path / "w.txt").write_text(OPEN_WORLD.replace("block 4 8 0 6 10 5", "block 4 0 0 6 10 5"))
    r = _q(None, "traj", tmp_path / "w.txt", "--path", f)
    assert r.returncode == 2 and "segment 1 of 1" in r.stderr and "not collision-free" in r.stderr


BACKEND_PLUGIN = '''
"""A QP back end from outside quadplan: the equality-only optimum by a dense least-squares KKT solve."""
import time

import numpy as np

from quadplan.trajectory.qp import standard_form
from quadplan.trajectory.solvers import Backend, SolveOutput, register_backend


def solve(st, num, cache, time_limit):
    t0 = time.perf_counter()
    P, A, _ = standard_form(st, num)
    m = A.shape[0]
    K = np.block([[P.toarray(), A.T.toarray()], [A.toarray(), np.zeros((m, m))]])
    rhs = np.vstack([np.zeros((st.n_vars, 3)), num.B])
    x = np.linalg.lstsq(K, rhs, rcond=None)[0][: st.n_vars]
    return SolveOutput(x, "optimal", 1, time.perf_counter() - t0, 0.0)


register_backend(Backend("dense-kkt", solve, inequalities=False, cones=False, time_limit=False,
                         note="numpy lstsq on the dense KKT matrix (a plugin)", allocation="scaled"))
'''


def test_a_back_end_registered_from_outside_is_listed_solved_with_and_swept(tmp_path):
    (tmp_path / "dense_kkt_plugin.py").write_text(BACKEND_PLUGIN)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")]),
           "QUADPLAN_PLUGINS": "dense_kkt_plugin"}
    listing = _q(env, "solvers")
    assert listing.returncode == 0 and "dense-kkt" in listing.stdout
    costs, codes = {}, set()
    for solver in ("dense-kkt", "kkt"):  # the same instance: one plan (seeded), the same corridor and times
        r = _q(env, "traj", MAPS / "map1.txt", "--solver", solver, "--corridor", "none", *SEEDED, "--json")
        assert "Traceback" not in r.stderr and r.returncode in (0, 1), r.stderr  # 1: no corridor, it cuts a corner
        d = json.loads(r.stdout)
        assert d["status"] == "optimal" and d["allocation"] == "scaled"
        costs[solver], codes = d["cost"], codes | {(r.returncode, d["collides"])}
    assert len(codes) == 1  # the same verdict from both
    assert abs(costs["dense-kkt"] - costs["kkt"]) <= 1e-6 * costs["kkt"]  # an independent solve of one QP
    sweep = tmp_path / "s.toml"
    sweep.write_text(f'[sweep]\nname = "be"\nmaps = ["{MAPS / "map1.txt"}"]\ntime_limit = 600\niterations = 3000\n'
                     'stages = ["plan", "trajectory"]\n\n[[planners]]\nname = "RRTConnect"\n\n[trajectory]\n'
                     'solvers = ["dense-kkt", "kkt"]\ncorridor = ["none"]\n')
    db = tmp_path / "b.db"
    b = _q(env, "bench", sweep, "--db", db, "--workers", "1", "--quiet")
    assert b.returncode == 0, b.stderr
    conn = sqlite3.connect(db)
    got = dict(conn.execute("SELECT solver, cost FROM trajectories").fetchall())
    # both certified (the exact KKT optimum of the equality-only instance) on one identical instance (one key)
    cert = conn.execute("SELECT certified, instance, rel_gap, solver_status FROM trajectories").fetchall()
    conn.close()
    assert set(got) == {"dense-kkt", "kkt"} and abs(got["dense-kkt"] - got["kkt"]) <= 1e-6 * got["kkt"]
    assert [c[0] for c in cert] == [1, 1] and len({c[1] for c in cert}) == 1 and all(c[2] <= 1e-6 for c in cert)
    assert {c[3] for c in cert} == {"optimal"}


def test_listings_print_their_registries_as_json():
    from quadplan.planning.registry import planner_info, planner_names
    from quadplan.trajectory.solvers import BACKENDS, solver_names

    planners = json.loads(_q(None, "planners", "--json").stdout)
    assert [p["name"] for p in planners] == list(planner_names())
    for p in planners:
        info = planner_info(p["name"])
        assert (tuple(p["spaces"]), p["iterations"], p["deterministic"]) == (info.spaces, info.iterations,
                                                                             info.deterministic)
    solvers = json.loads(_q(None, "solvers", "--json").stdout)
    assert [s["name"] for s in solvers] == list(solver_names())
    assert all((s["inequalities"], s["cones"]) == (BACKENDS[s["name"]].inequalities, BACKENDS[s["name"]].cones)
               for s in solvers)


GRID_SWEEP = """
[sweep]
name = "grid"
maps = ["{map}"]
time_limit = 600
iterations = 2000
stages = ["plan", "trajectory", "flight"]

[[planners]]
name = "RRTConnect"

[grid]
"planning.space" = ["r3", "se3"]
"trajectory.qp.waypoints" = ["fixed", "free"]
"trajectory.max_piece" = [3.0, 6.0]
"flight.dt" = [0.001, 0.0005]
"""


def test_any_scenario_key_sweeps(tmp_path):
    """[grid] axes over keys the sweep had no axis for (space, waypoint mode, max_piece, dt): planning keys give
    runs (each its own experiment), trajectory keys variants, flight keys flights; every row says its point."""
    from quadplan.results import load as load_results

    f = tmp_path / "g.toml"
    f.write_text(GRID_SWEEP.format(map=MAPS / "map1.txt"))
    db = tmp_path / "g.db"
    b = _q(None, "bench", f, "--db", db, "--workers", "2", "--quiet")
    assert b.returncode == 0, b.stderr
    res = load_results(db)
    runs = res.runs
    assert sorted(json.loads(g)["planning"]["space"] for g in runs["grid"]) == ["r3", "se3"]
    assert runs["experiment"].nunique() == 2 and runs["solved"].all()
    tr = res.trajectories
    assert len(tr) == 8 and tr.groupby("run_id")["settings"].nunique().eq(4).all()
    points = {(json.loads(s)["qp"]["waypoints"], json.loads(s)["max_piece"]) for s in tr["settings"]}
    assert points == {("fixed", 3.0), ("free", 3.0), ("fixed", 6.0), ("free", 6.0)}
    fl = res.flights
    assert len(fl) == 16 and set(fl["settings"].map(lambda s: json.loads(s)["dt"])) == {0.001, 0.0005}
    assert (fl["status"] == "goal reached").all()


@pytest.mark.parametrize("grid, message", [
    ('"planning.planner" = ["RRT"]', r"has its own axis: use \[\[planners\]\]"),
    ('"trajectory.solver" = ["kkt"]', r"has its own axis: use \[trajectory\] solvers"),
    ('"planning.spaces" = ["r3"]', r"planning.spaces: unknown key"),
    ('"fleet.dt" = [0.001]', "not a scenario key"),
    ('"planning.space" = []', "an axis needs at least one value"),
    ('"planning.space" = ["r4"]', r"\[grid\] planning.space=r4.*'r3' or 'se3'"),
    ('"flight.dt" = [0.002]', r"\[grid\] flight.dt=0.002: gains tello-gains: the rate loop"),
    ('"robot.margin" = [0.1, 0.2]\n"trajectory.check_samples" = [10, 11]\n"planning.objective" = ["length"]\n'
     '"query.goal_tolerance" = [0.0]', None),
])
def test_grid_axes_are_checked_by_the_scenario_loader(tmp_path, grid, message):
    from quadplan.bench.config import load_sweep

    f = tmp_path / "g.toml"
    f.write_text(f'[sweep]\nmaps = ["{MAPS / "map1.txt"}"]\nstages = ["plan", "trajectory", "flight"]\n'
                 f'[grid]\n{grid}\n')
    if message is None:
        cfg = load_sweep(f)
        assert len(cfg.runs) == 2 and {r.margin for r in cfg.runs} == {0.1, 0.2}
        assert len(cfg.runs[0].trajectories) == 2
        return
    with pytest.raises(ConfigError, match=message):
        load_sweep(f)


def test_a_sweep_too_large_is_refused_before_expanding(tmp_path):
    from quadplan.bench.config import load_sweep

    f = tmp_path / "big.toml"
    f.write_text(f'[sweep]\nmaps = ["{MAPS / "map1.txt"}"]\nruns = 100000\n[grid]\n'
                 '"robot.margin" = [0.1, 0.11, 0.12, 0.13, 0.14, 0.15, 0.16, 0.17, 0.18, 0.19, 0.2]\n')
    with pytest.raises(ConfigError, match=r"expands to 1,100,000 planning runs .* more than 1,000,000"):
        load_sweep(f)


def test_help_reads_defaults_and_choices_from_the_schema_and_typos_get_a_suggestion():
    h = _q(None, "fly", "--help").stdout
    for text in ("(default RRTstar)", "(default r3; one of r3, se3)", "(default px4-pid; one of px4-pid, se3)",
                 "(default 0.001; 1e-05..0.05)", "(default clarabel-direct; one of", "(default 5.0; 0..600)"):
        assert text in " ".join(h.split()), text
    top = _q(None, "--help").stdout
    assert "Exit status: 0 success, 1 a stage ran and failed, 2 bad input" in " ".join(top.split())
    assert "QuadplanError" not in top  # no developer docstring
    for typo, fix in (("runz", "run"), ("plann", "plan")):
        r = _q(None, typo, "map1")
        assert r.returncode == 2 and f"did you mean {fix!r}?" in r.stderr
    r = _q(None, "plan", "map1", "--space", "r4")
    assert r.returncode == 2 and "--space: Input should be 'r3' or 'se3' (got 'r4')" in r.stderr
    r = _q(None, "traj", "map1", "--solver", "clarable")
    assert r.returncode == 2 and "did you mean 'clarabel'?" in r.stderr


@pytest.mark.parametrize("old, new, message", [
    ("out_max = 8.0", "out_max = -1.0", r"position.out_max: Input should be greater than 0"),
    ("max_rate = 6.0", "max_rate = -6.0", r"attitude.max_rate: Input should be greater than 0"),
    ("kp = [1.5, 1.5, 2.0]", "kp = 1e300", r"position.kp.0: Input should be less than or equal to 1000000"),
    ("kp = [1.5, 1.5, 2.0]", 'kp = "fast"', r"position.kp"),
])
def test_gains_files_load_through_the_schema_with_physical_bounds(tmp_path, old, new, message):
    from quadplan.flight.controllers import load_gains

    base = (MAPS.parent / "quadplan" / "flight" / "presets" / "tello-gains.toml").read_text()
    assert old in base
    f = tmp_path / "g.toml"
    f.write_text(base.replace(old, new, 1))
    with pytest.raises(ConfigError, match=message):
        load_gains(str(f))


def test_flight_metrics_and_statuses_are_typed():
    """FlightResult.metrics is a FlightMetrics (attributes, and keys as the dict it replaced); the status a
    FlightStatus that compares and prints as its text; the collision keys are present only with a world."""
    from quadplan.flight import FlightMetrics, FlightStatus, fly
    from quadplan.trajectory.quintic import quintic_trajectory
    from quadplan.world import World

    traj = quintic_trajectory(np.array([[1.0, 1, 1], [3.0, 2, 1.5]]), np.array([3.0]))
    w = World([0, 0, 0], [5, 5, 3], [[4.0, 4.0, 0.0]], [[5.0, 5.0, 3.0]], np.zeros((1, 3)), "one box")
    f = fly(traj, "tello", "px4-pid", world=w, robot=Robot())
    m = f.metrics
    assert isinstance(m, FlightMetrics) and f.status is FlightStatus.GOAL_REACHED
    assert f.status == "goal reached" and f"{f.status}" == "goal reached" and json.dumps(f.status) == '"goal reached"'
    assert m["rmse"] == m.rmse and "collided" in m and m["collided"] is False and m.min_clearance > 0
    assert json.loads(json.dumps(dict(m)))["rmse_xyz"] == list(m.rmse_xyz)
    bare = fly(traj, "tello", "px4-pid").metrics  # no world: no collision keys
    assert "collided" not in bare and bare.get("collided") is None and len(bare) == len(m) - 6


def test_an_approximate_path_keeps_only_its_collision_free_prefix():
    """Issue 21: AORRTC's approximate answer on a two-wall world was the straight start-goal segment, 398 mm
    inside both walls, written to path.csv as 'where the planner got to'. Only the free prefix is kept (checked
    by the exact segment checker) and the note says where it stops and how far from the goal."""
    from quadplan import Robot, plan
    from quadplan.planning.contract import PlannerInfo, PlannerOutput
    from quadplan.planning.registry import register_planner, unregister_planner
    from quadplan.world import make_checker
    from quadplan.world.formats import parse_text_world

    world = parse_text_world("boundary 0 0 0 10 5 3\nblock 4 0 0 4.5 3.5 3 255 0 0\nstart 1 2 1.5\ngoal 9 2 1.5\n",
                             "two-walls")

    def solve(task):  # a free leg, then straight through the wall to the goal, called approximate
        mid = task.start + [2.0, 0.0, 0.0]
        return PlannerOutput("approximate solution", raw=np.vstack([task.start, mid, task.goal]), iterations=1)

    register_planner(PlannerInfo("test-through-wall", solve, spaces=("r3",), objectives=("length",),
                                 goal_tolerance=False, deterministic=True, summary="test"))
    try:
        p = plan(world, Robot(), planner="test-through-wall", simplify=False)
    finally:
        unregister_planner("test-through-wall")
    assert p.status == "approximate solution"
    chk = make_checker(world, Robot())
    assert len(p.path) == 2 and chk.path_valid(p.path) and chk.path_valid(p.raw_path)
    note = next(n for n in p.notes if n.startswith("approximate: the path stops at"))
    assert "(3.000, 2.000, 1.500)" in note and "6.000 m from the goal" in note and "cut at segment 2 of 2" in note


def test_run_keeps_its_files_by_default_and_says_where(tmp_path):
    """`run` without --out writes out/<map>-<date>-<time> and names it; --no-files writes nothing."""
    r = _q(None, "run", "map1", *SEEDED, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    made = list((tmp_path / "out").iterdir())
    assert len(made) == 1 and made[0].name.startswith("map1-") and (made[0] / "run.json").is_file()
    assert f"under out/{made[0].name}" in r.stdout
    r = _q(None, "run", "map1", *SEEDED, "--no-files", cwd=tmp_path)
    assert r.returncode == 0 and len(list((tmp_path / "out").iterdir())) == 1 and "wrote" not in r.stdout
    r = _q(None, "run", "map1", "--no-files", "--out", tmp_path / "x", cwd=tmp_path)
    assert r.returncode == 2 and "give one" in r.stderr


def test_shell_completion_completes_commands_and_options(tmp_path):
    """`quadplan completion bash` (shtab, from the parser itself): 'pl' completes to plan and planners, and
    `plan --pla` to --planner, in a real bash."""
    script = tmp_path / "qc.bash"
    r = _q(None, "completion", "bash")
    assert r.returncode == 0 and "_shtab_quadplan" in r.stdout
    script.write_text(r.stdout)
    probe = (f'source {script}; COMP_WORDS=(quadplan pl); COMP_CWORD=1; _shtab_quadplan quadplan pl quadplan; '
             'echo "${COMPREPLY[@]}"; COMP_WORDS=(quadplan plan --pla); COMP_CWORD=2; '
             '_shtab_quadplan quadplan --pla plan; echo "${COMPREPLY[@]}"')
    out = subprocess.run(["bash", "-c", probe], capture_output=True, text=True).stdout.splitlines()
    assert set(out[0].split()) == {"plan", "planners"} and out[1].split() == ["--planner"]
    assert _q(None, "completion", "zsh").returncode == 0


def test_examples_are_copied_out_and_run_from_there(tmp_path):
    """`quadplan examples DIR`: the sweeps and notebooks reach a user who installed the wheel; the sweeps name the
    maps by their shipped names, so they expand from any directory; a second copy is refused without --force."""
    r = _q(None, "examples", tmp_path / "ex")
    assert r.returncode == 0, r.stderr
    sweeps = sorted(p.name for p in (tmp_path / "ex" / "sweeps").iterdir())
    assert "small.toml" in sweeps and len(list((tmp_path / "ex" / "notebooks").glob("*.ipynb"))) == 5
    d = _q(None, "bench", tmp_path / "ex" / "sweeps" / "small.toml", "--db", tmp_path / "s.db", "--dry-run",
           cwd=tmp_path)
    assert d.returncode == 0 and "map1" in d.stdout, d.stderr
    again = _q(None, "examples", tmp_path / "ex")
    assert again.returncode == 2 and "--force" in again.stderr
    assert _q(None, "examples", tmp_path / "ex", "--force").returncode == 0


def test_did_you_mean_for_choices_keys_and_options(tmp_path):
    """Issue 23: a misspelt controller (a schema choice), scenario key and option name the nearest one."""
    r = _q(None, "fly", "map1", "--controller", "px4pid", "--time", "0.2")
    assert r.returncode == 2 and "did you mean 'px4-pid'?" in r.stderr
    f = tmp_path / "typo.toml"
    f.write_text('world = "map1"\n[planing]\ntime_limit = 1\n')
    r = _q(None, "run", f)
    assert r.returncode == 2 and "did you mean 'planning'?" in r.stderr
    r = _q(None, "run", "map1", "--vehicel", "tello")
    assert r.returncode == 2 and "did you mean '--vehicle'?" in r.stderr and len(r.stderr.splitlines()) == 1


def test_controllers_listing_as_json():
    from quadplan.flight.controllers import REGISTRY

    rows = json.loads(_q(None, "controllers", "--json").stdout)
    assert [r["name"] for r in rows] == list(REGISTRY)
    assert all(r["default_gains"] and all(g["rates_hz"] for g in r["default_gains"].values()) for r in rows)


def test_every_option_of_every_command_has_a_help_text():
    """Issue 23: bench/report/export options had none; walk the parser itself."""
    import argparse

    from quadplan.cli.main import build_parser

    def walk(parser, where):
        getattr(parser, "_materialise", lambda: None)()  # the settings options are added when a command parses
        for a in parser._actions:
            if isinstance(a, argparse._SubParsersAction):
                for name, sub in a.choices.items():
                    yield from walk(sub, f"{where} {name}")
            elif not isinstance(a, (argparse._HelpAction, argparse._VersionAction)):
                yield where, a

    missing = [f"{w}: {a.option_strings or a.dest}" for w, a in walk(build_parser(), "quadplan") if not a.help]
    assert not missing, missing
