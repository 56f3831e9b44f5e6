"""What you configure is what runs: one schema (quadplan.schema) for the CLI, scenario TOML, sweeps and the
bench child; every setting takes effect or is refused before any work (each case reproduced from the issue)."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from conftest import BOUNDED, MAPS, SEEDED

from quadplan.errors import ConfigError, FlightError
from quadplan.pipeline import Scenario, load_scenario, run
from quadplan.planning import PlanningSettings
from quadplan.schema import dump, load

ROOT = MAPS.parent


def cli(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "quadplan.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd)


FULL = """
world = "{world}"
clip = false
stages = ["plan", "trajectory", "flight"]
[robot]
half_extents = [0.06, 0.05, 0.03]
margin = 0.2
[query]
start = [5.0, 17.5, 2.0]
goal = [8.0, 0.5, 2.0]
goal_tolerance = 0.05
[planning]
planner = "RRTstar:range=2"
time_limit = 60.0
iterations = 2000
seed = 7
space = "r3"
objective = "length"
tree = false
[trajectory]
solver = "clarabel-direct"
vmax = 1.5
amax = 1.8
time_allocation = "optimised"
time_weight = 40.0
max_resolves = 30
[trajectory.qp]
degree = 7
minimize = "snap"
continuity = 4
corridor = "bernstein"
[flight]
vehicle = "tello"
controller = "se3"
dt = 0.002
hover_time = 4.0
"""


def test_scenario_toml_with_every_section_runs_and_run_json_echoes_it(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(FULL.format(world=MAPS / "map1.txt"))
    out = tmp_path / "out"
    p = cli("run", f, "--out", out)
    assert p.returncode == 0, p.stderr
    echoed = json.loads((out / "run.json").read_text())["scenario"]
    assert echoed["robot"] == {"half_extents": [0.06, 0.05, 0.03], "margin": 0.2}
    assert echoed["query"] == {"start": [5.0, 17.5, 2.0], "goal": [8.0, 0.5, 2.0], "goal_tolerance": 0.05}
    assert echoed["planning"]["planner"] == {"name": "RRTstar", "params": {"range": 2.0}}
    assert echoed["planning"]["seed"] == 7 and echoed["planning"]["time_limit"] == 60.0
    assert echoed["planning"]["iterations"] == 2000  # seeded and bounded by iterations: the same on any machine
    assert echoed["trajectory"]["vmax"] == 1.5 and echoed["trajectory"]["max_resolves"] == 30
    assert echoed["trajectory"]["qp"]["minimize"] == 4 and echoed["flight"]["controller"] == "se3"
    assert echoed["flight"]["dt"] == 0.002
    plan = json.loads((out / "plan.json").read_text())
    assert plan["seeded"] is True and plan["settings"]["range"] == 2.0  # the seed and the range took effect
    traj = json.loads((out / "traj.json").read_text())
    assert traj["max_speed"] <= 1.5 + 1e-6 and traj["time_weight"] == 40.0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["controller"] == "se3"
    flight = np.loadtxt(out / "flight.csv", delimiter=",", skiprows=1, max_rows=3)
    assert flight[1, 0] == pytest.approx(0.002)  # dt took effect


def test_cli_flags_override_the_scenario_file(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(FULL.format(world=MAPS / "map1.txt"))
    s = load_scenario(f, {"planning": {"time_limit": 0.3}, "trajectory": {"vmax": 1.0}})
    assert s.planning.time_limit == 0.3 and s.trajectory.vmax == 1.0 and s.planning.seed == 7
    out = tmp_path / "o"
    p = cli("run", f, "--time", "0.3", "--vmax", "1.2", "--stages-are-not-an-option", "--out", out)
    assert p.returncode == 2  # an unknown flag is argparse's error
    p = cli("run", f, "--time", "30", "--iterations", "3000", "--vmax", "1.2", "--out", out)
    assert p.returncode == 0, p.stderr
    echoed = json.loads((out / "run.json").read_text())["scenario"]
    assert echoed["planning"]["time_limit"] == 30 and echoed["trajectory"]["vmax"] == 1.2


@pytest.mark.parametrize("body, key", [
    ('[robot]\nmass = 1\n', "robot.mass: unknown key; known keys here: half_extents, margin"),
    ('[planning]\ntime_limit = "1"\n', "planning.time_limit: Input should be a valid number"),
    ('[planning]\ntime_limit = inf\n', "planning.time_limit"),
    ('[planning]\niterations = -5\n', "planning.iterations"),
    ('[planning]\nplanner = "RRTstar:rnge=2"\n', "planning.planner: planner RRTstar has no parameter 'rnge'"),
    ('[trajectory]\nvmax = nan\n', "trajectory.vmax: must be a finite number"),
    ('[trajectory]\nsolver = "gurobi"\n', "trajectory.solver: unknown solver 'gurobi'"),
    ('[trajectory.qp]\nminimize = "crackl"\n', "trajectory.qp.minimize"),
    ('[flight]\ndt = 1e-9\n', "flight.dt"),
    ('[flight]\ncontroller = "lqr"\n', "flight.controller"),
    ('[flight]\nvehicle = "no-such-drone"\n', "no-such-drone"),
    ('stages = ["flight", "plan"]\n', "stages"),
    ('trajectory = 3\n', "trajectory"),
])
def test_bad_scenario_keys_are_refused_with_file_and_key(tmp_path, body, key):
    f = tmp_path / "bad.toml"
    f.write_text(f'world = "{MAPS / "map1.txt"}"\n' + body)
    out = tmp_path / "out"
    p = cli("run", f, "--out", out)
    assert p.returncode == 2, p.stdout + p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in p.stderr
    assert str(f) in lines[0] and key in lines[0], lines[0]
    assert not out.exists()  # refused before any work: nothing written


@pytest.mark.parametrize("flags, key", [
    (["--vmax", "inf"], "--vmax"), (["--dt", "1e-9"], "--dt"), (["--time", "inf"], "--time"),
    (["--margin", "-1"], "--margin"), (["--rate", "1e9"], "--rate"), (["--solver", "kkt"], "solver 'kkt'"),
    (["--controller", "lqr"], "--controller"), (["--seed", "0"], "--seed"), (["--order", "3"], "degree-3"),
])
def test_bad_flags_are_refused_before_any_work(tmp_path, flags, key):
    out = tmp_path / "out"
    p = cli("run", MAPS / "map1.txt", *flags, "--out", out)
    assert p.returncode == 2 and "Traceback" not in p.stderr and key in p.stderr, p.stderr
    assert not out.exists()


def test_kkt_with_a_corridor_is_refused_and_names_the_back_ends_that_can():
    p = cli("traj", MAPS / "map3.txt", "--solver", "kkt", "--time-allocation", "scaled")
    assert p.returncode == 2
    assert "solver 'kkt' cannot honour a corridor" in p.stderr and "clarabel-direct" in p.stderr


def test_negative_coordinates_after_start_and_goal(tmp_path):
    room = tmp_path / "room.txt"
    room.write_text("boundary -3 -3 0 3 3 2\nblock -0.5 -0.5 0 0.5 0.5 2\n")
    p = cli("plan", room, "--start", "-2,-2,1", "--goal", "-0.59,2.1,1", "--time", "600", "--iterations", "3000",
            "--seed", "2", "--out", tmp_path / "o")
    assert p.returncode == 0, p.stderr
    path = np.loadtxt(tmp_path / "o" / "path.csv", delimiter=",", skiprows=1)
    assert np.allclose(path[0], [-2, -2, 1]) and np.allclose(path[-1], [-0.59, 2.1, 1])


def test_seed_is_recorded_and_takes_effect_from_the_cli(tmp_path):
    runs = [cli("plan", MAPS / "map1.txt", "--seed", "3", "--iterations", "500", "--time", "30", "--json")
            for _ in range(2)]
    plans = [json.loads(r.stdout) for r in runs]
    assert all(p["seeded"] for p in plans) and plans[0]["cost"] == plans[1]["cost"]
    assert not any("seed had no effect" in r.stdout for r in runs)


def test_planner_settings_it_cannot_honour_are_refused():
    p = cli("plan", MAPS / "map1.txt", "--planner", "PRMstar", "--iterations", "100")
    assert p.returncode == 2 and "time limit only" in p.stderr
    p = cli("plan", MAPS / "map1.txt", "--planner", "report-rrtstar", "--objective", "length+clearance")
    assert p.returncode == 2 and "path length only" in p.stderr
    p = cli("plan", MAPS / "map1.txt", "--planner", "report-rrtstar", "--goal-tolerance", "0.2")
    assert p.returncode == 2 and "goal tolerance" in p.stderr


def test_goal_tolerance_takes_effect(tmp_path):
    s = Scenario(world=str(MAPS / "map1.txt"), planning=PlanningSettings(**BOUNDED), stages=("plan",))
    assert load(Scenario, {**dump(s), "query": {"goal_tolerance": 0.5}}).query.goal_tolerance == 0.5
    p = cli("plan", MAPS / "map1.txt", "--goal-tolerance", "0.4", *SEEDED, "--json")
    assert p.returncode == 0, p.stderr


def test_se3_planning_writes_its_files(tmp_path):
    """SE3 used to crash when the escape legs were joined (orientations one short)."""
    p = cli("plan", MAPS / "map1.txt", "--space", "se3", *SEEDED, "--out", tmp_path)
    assert p.returncode in (0, 1) and "Traceback" not in p.stderr, p.stderr
    raw = np.loadtxt(tmp_path / "raw_path.csv", delimiter=",", skiprows=1, ndmin=2)
    if len(raw):
        assert raw.shape[1] == 7 and np.allclose(np.linalg.norm(raw[:, 3:], axis=1), 1.0)


def test_rates_take_effect_and_are_checked(tmp_path):
    from quadplan.flight import FlightSettings, fly, load_gains
    from quadplan.trajectory.quintic import quintic_trajectory

    traj = quintic_trajectory(np.array([[1.0, 1, 1], [3.0, 2, 1.5]]), np.array([3.0]))
    base = (MAPS.parent / "quadplan" / "flight" / "presets" / "tello-gains.toml").read_text()
    slow = tmp_path / "slow.toml"
    slow.write_text(base.replace("rate = 1000", "rate = 500"))
    a = fly(traj, "tello", "px4-pid", "tello-gains")
    b = fly(traj, "tello", "px4-pid", str(slow))
    assert load_gains(str(slow)).rate_rate == 500.0
    assert not np.array_equal(a.states, b.states)  # the rate loop's rate changes the flight
    bad = tmp_path / "bad.toml"
    bad.write_text(base.replace("position = 100", "position = 0"))
    with pytest.raises(ConfigError, match=r"bad.toml: rates.position: Input should be greater than 0 \(got 0\)"):
        load_gains(str(bad))
    se3 = tmp_path / "se3.toml"
    se3.write_text((MAPS.parent / "quadplan/flight/presets/se3-tello.toml").read_text() + "attitude = 1000\n")
    with pytest.raises(ConfigError, match="rates.attitude: unknown key; known keys here: position"):
        load_gains(str(se3), "se3")
    with pytest.raises(FlightError, match="not the simulation rate"):
        fly(traj, "tello", "px4-pid", settings=FlightSettings(dt=0.003))
    with pytest.raises(ConfigError, match=r"se3: not read by px4-pid, whose gains file has \[position\]"):
        load_gains("se3-tello", "px4-pid")  # se3 gains handed to px4-pid


def test_flight_settings_carry_the_vehicle_and_controller():
    from quadplan.flight import FlightSettings, fly
    from quadplan.trajectory.quintic import quintic_trajectory

    traj = quintic_trajectory(np.array([[1.0, 1, 1], [2.0, 1, 1.2]]), np.array([2.0]))
    f = fly(traj, settings=FlightSettings(controller="se3"))
    assert f.controller == "se3" and f.gains == "se3-tello"


def test_the_schema_round_trips_and_refuses_what_it_does_not_know():
    s = Scenario(world=str(MAPS / "map1.txt"), planning=PlanningSettings(time_limit=0.3, seed=4))
    assert load(Scenario, dump(s)) == s
    assert load(Scenario, json.loads(json.dumps(dump(s)))) == s
    with pytest.raises(ConfigError, match="planning.seed"):
        load(Scenario, {**dump(s), "planning": {**dump(s)["planning"], "seed": True}})  # True is not a seed
    with pytest.raises(ConfigError, match="give a time limit"):
        replace(s.planning, time_limit=None)


def test_a_colliding_trajectory_fails_the_run(tmp_path):
    from quadplan.trajectory import QPSettings, TrajectorySettings

    s = Scenario(world=str(MAPS / "map3.txt"), planning=PlanningSettings(time_limit=None, iterations=3000, seed=2),
                 trajectory=TrajectorySettings(qp=QPSettings(corridor="none")))
    res = run(s)
    if res.trajectory is not None and res.trajectory.collides:  # corridor none leaves free space on map3
        assert not res.ok and res.failed_stage == "trajectory" and "leaves the free space" in res.error
        assert res.flight is None


def test_every_stage_command_writes_files_with_values(tmp_path):
    m = MAPS / "map4.txt"
    p = cli("traj", m, *SEEDED, "--out", tmp_path / "t")
    assert p.returncode == 0, p.stderr
    t = json.loads((tmp_path / "t" / "traj.json").read_text())
    assert t["status"] == "optimal" and t["max_violation_mm"] < 1.0 and (tmp_path / "t" / "samples.csv").exists()
    p = cli("fly", m, *SEEDED, "--controller", "se3", "--out", tmp_path / "f")
    assert p.returncode == 0, p.stderr
    assert json.loads((tmp_path / "f" / "metrics.json").read_text())["controller"] == "se3"
    p = cli("controllers")
    assert p.returncode == 0 and "px4-pid" in p.stdout and "se3" in p.stdout and "rate" in p.stdout
    assert "PX4Gains: [position] [velocity] [attitude] [rate]" in p.stdout and "SE3Gains: [se3]" in p.stdout


def test_a_robot_box_smaller_than_the_vehicle_is_refused():
    from quadplan.pipeline import check_scenario
    from quadplan.world import Robot

    s = Scenario(world=str(MAPS / "map1.txt"), robot=Robot((0.02, 0.02, 0.01), 0.25))
    with pytest.raises(ConfigError, match="smaller than vehicle tello's body"):
        check_scenario(s)
    check_scenario(replace(s, stages=("plan",)))  # no flight, no vehicle: planning a small box is fine


def test_listing_commands_and_demo_end_to_end(tmp_path):
    p = cli("planners")
    assert p.returncode == 0 and "RRTstar" in p.stdout and "range" in p.stdout and "boxes" in p.stdout
    p = cli("solvers")
    assert p.returncode == 0 and "clarabel-direct" in p.stdout.split() and "kkt" in p.stdout.split()
    p = cli("demo", "--maps", "map4", "--no-video", "--quiet", "--out", tmp_path)
    assert p.returncode == 0, p.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert [s["map"] for s in summary] == ["map4"] and summary[0]["ok"] and summary[0]["rmse"] < 0.05
    assert (tmp_path / "map4" / "tracking.png").stat().st_size > 10_000


def test_an_approximate_plan_fails_and_ends_where_the_planner_got_to(tmp_path):
    from quadplan.world import Robot, load_world, make_checker

    p = cli("plan", MAPS / "window.txt", "--planner", "RRT", "--iterations", "5", "--time", "30", "--seed", "1",
            "--out", tmp_path)
    plan = json.loads((tmp_path / "plan.json").read_text())
    assert plan["status"] == "approximate solution"  # seeded: RRT in 5 iterations never reaches the goal
    assert p.returncode == 1 and "FAILED: approximate solution" in p.stdout
    path = np.loadtxt(tmp_path / "path.csv", delimiter=",", skiprows=1, ndmin=2)
    w = load_world(MAPS / "window.txt")
    assert not np.allclose(path[-1], w.query.goal)  # no joining segment to the goal
    c = make_checker(w, Robot(Robot().half_extents, 0.0))  # the bare robot: nothing cuts through a wall
    assert all(c.segment_valid(a, b) for a, b in zip(path[:-1], path[1:], strict=True))


def test_each_controller_has_its_own_gains_type_and_refuses_what_it_does_not_read(tmp_path):
    from quadplan.flight.controllers import REGISTRY, PX4Gains, SE3Gains, check_gains, load_gains

    g, s = load_gains("tello-gains", "px4-pid"), load_gains("se3-tello", "se3")
    assert isinstance(g, PX4Gains) and isinstance(s, SE3Gains)
    assert g.velocity_kp == (6.0, 6.0, 6.0) and s.kx == (6.0, 6.0, 8.0) and s.rates == {"position": 500.0}
    assert set(REGISTRY) == {"px4-pid", "se3"} and REGISTRY["se3"].loops == ("position",)
    # the packed array the compiled loop reads holds exactly the typed fields (and nothing of the other's)
    from quadplan.flight.controllers.common import G_SE3, G_VKP

    assert tuple(g.packed()[G_VKP:G_VKP + 3]) == g.velocity_kp and not g.packed()[G_SE3:].any()
    assert tuple(s.packed()[G_SE3:G_SE3 + 3]) == s.kx and not s.packed()[:G_SE3].any()
    base = (MAPS.parent / "quadplan" / "flight" / "presets" / "tello-gains.toml").read_text()
    typo = tmp_path / "typo.toml"
    typo.write_text(base.replace("[velocity]\nkp", "[velocity]\nkq = 1.0\nkp", 1))
    with pytest.raises(ConfigError, match=r"typo.toml: velocity.kq: unknown key; known keys here: kp, ki, kd"):
        load_gains(str(typo))  # a misspelt gain used to be ignored
    extra = tmp_path / "extra.toml"
    extra.write_text(base + "\n[se3]\nkx = 1\n")
    with pytest.raises(ConfigError, match="se3: unknown key"):
        load_gains(str(extra))
    with pytest.raises(FlightError, match="are px4-pid gains; se3 takes SE3Gains"):
        check_gains(g, "se3", "tello")


def test_gains_tuned_for_another_vehicle_are_refused_before_any_work(tmp_path):
    from quadplan.flight.controllers import check_gains, load_gains

    g = load_gains("report-gains")  # vehicle = "course-starter"
    assert g.vehicles == ("course-starter",)
    with pytest.raises(FlightError, match="report-gains were tuned for course-starter, not tello"):
        check_gains(g, "px4-pid", "tello")
    check_gains(g, "px4-pid", "course-starter")
    anyv = tmp_path / "any.toml"  # no vehicle named: any vehicle
    anyv.write_text("\n".join(ln for ln in (MAPS.parent / "quadplan/flight/presets/report-gains.toml").read_text()
                              .splitlines() if not ln.startswith("vehicle")) + "\n")
    check_gains(load_gains(str(anyv)), "px4-pid", "tello")
    p = cli("run", MAPS / "map1.txt", "--gains", "report-gains", "--out", tmp_path / "o")
    assert p.returncode == 2 and "tuned for course-starter, not tello" in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and not (tmp_path / "o").exists()
