"""Parts added from outside the package, each one module and one registration call written to tmp_path by the
test: a controller (register_controller), a planner variant (ompl_planner + register_planner), an objective
(register_objective); a part registered in-process reaches a sweep's runs; a bad record is refused in one line."""

from __future__ import annotations

import importlib
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import MAPS

from quadplan.errors import ConfigError

GEO = '''
"""A controller from outside quadplan: Lee, Leok and McClamroch's law (quadplan's se3_control) with its gains
read from G[0:12] and its position gain kx scaled by SCALE."""
from dataclasses import dataclass

import numpy as np

from quadplan.flight.controllers import register_controller, se3_control
from quadplan.flight.controllers.common import G_SE3, N_GAINS
from quadplan.flight.controllers.schema import SE3Rates, SE3Table
from quadplan.schema import Validated, no_extra

SCALE = 1.00  # of the position gain kx


@no_extra
@dataclass(frozen=True)
class GeoFile(Validated):
    geo: SE3Table
    rates: SE3Rates = SE3Rates()


def step(k, x, ref, G, C, P, dt, div, R, qd):
    if k % div[0] == 0:
        g = np.zeros(N_GAINS)
        g[G_SE3:G_SE3 + 12] = G[0:12]
        g[G_SE3:G_SE3 + 3] *= SCALE
        se3_control(x, ref, g, C, P, R, qd)


register_controller("geo", step, GeoFile, summary="Lee et al. with its gains at G[0:12]", replace=True)
'''

GAINS = {"kx": [6.0, 6.0, 8.0], "kv": [4.0, 4.0, 5.0], "kr": [300.0, 300.0, 60.0], "kw": [30.0, 30.0, 12.0]}


def _same_flight(a, b) -> bool:
    return a.states.shape == b.states.shape and np.allclose(a.states, b.states, rtol=0, atol=1e-9)


def _gains_file(path: Path, table: str, scale: float) -> Path:
    g = {**GAINS, "kx": [scale * v for v in GAINS["kx"]]}
    body = "\n".join(f"{k} = [{', '.join(repr(v) for v in vs)}]" for k, vs in g.items())
    path.write_text(f'name = "{path.stem}"\n\n[{table}]\n{body}\n\n[rates]\nposition = 500\n')
    return path


@pytest.fixture(scope="module")
def map1_trajectory():
    from quadplan import Robot, load_world, plan
    from quadplan.trajectory import optimise

    w = load_world(MAPS / "map1.txt")
    p = plan(w, Robot(), planner="boxes")  # deterministic: the same path on every machine
    return w, optimise(p.path, w, Robot(), head=len(p.start_escape) - 1, tail=len(p.goal_escape) - 1).trajectory


FLY = '''
import json, sys
sys.path.insert(0, sys.argv[1])
import geo_controller  # registers "geo"
from quadplan.flight import fly
from quadplan.trajectory.polynomial import Trajectory
f = fly(Trajectory.load(sys.argv[2]), "tello", "geo", sys.argv[3])
print(json.dumps({"rmse": f.metrics.rmse, "end": f.states[-1].tolist()}))
'''


def test_a_controller_registered_from_outside_flies_and_an_edit_of_it_flies_the_edit(tmp_path, monkeypatch,
                                                                                      map1_trajectory):
    """register_controller from a module written here: it flies exactly as the built-in se3 with the same gains
    (the same law; an independent reference), and after an edit of its source (kx scaled by 0.3, the file's
    size and modification time kept, so a stamp of those would miss it) it flies the edited law, in this
    process and in fresh ones that share the compiled-kernel cache (no stale kernel)."""
    from quadplan.flight import fly
    from quadplan.flight.controllers import controller, unregister_controller

    world, traj = map1_trajectory
    src = tmp_path / "geo_controller.py"
    src.write_text(GEO)
    monkeypatch.syspath_prepend(str(tmp_path))
    ref = {s: fly(traj, "tello", "se3", str(_gains_file(tmp_path / f"se3-{s}.toml", "se3", s))) for s in (1.0, 0.3)}
    assert abs(ref[1.0].metrics.rmse - ref[0.3].metrics.rmse) > 1e-3  # the edit changes the flight
    gains = str(_gains_file(tmp_path / "geo-gains.toml", "geo", 1.0))
    sys.modules.pop("geo_controller", None)
    mod = importlib.import_module("geo_controller")
    try:
        assert controller("geo").loops == ("position",) and controller("geo").module == "geo_controller"
        f = fly(traj, "tello", "geo", gains)
        assert f.status == "goal reached"
        assert _same_flight(f, ref[1.0])  # the law, to rounding
        traj_file = tmp_path / "traj.json"
        traj.save(traj_file)
        run = [sys.executable, "-c", FLY, str(tmp_path), str(traj_file), gains]
        before = json.loads(subprocess.run(run, capture_output=True, text=True, check=True).stdout.splitlines()[-1])
        assert abs(before["rmse"] - ref[1.0].metrics.rmse) < 1e-12
        stat = src.stat()
        edited = GEO.replace("SCALE = 1.00", "SCALE = 0.30")
        assert len(edited) == len(GEO)
        src.write_text(edited)
        os.utime(src, ns=(stat.st_atime_ns, stat.st_mtime_ns))  # the same size and time: only the content moved
        importlib.reload(mod)
        g = fly(traj, "tello", "geo", gains)
        assert _same_flight(g, ref[0.3])  # the edited law, not the compiled one before it
        after = json.loads(subprocess.run(run, capture_output=True, text=True, check=True).stdout.splitlines()[-1])
        assert abs(after["rmse"] - ref[0.3].metrics.rmse) < 1e-12 and abs(after["rmse"] - before["rmse"]) > 1e-3
    finally:
        unregister_controller("geo")


def test_register_controller_refuses_a_bad_step_or_schema_in_one_line():
    from dataclasses import dataclass

    from quadplan.flight.controllers import register_controller
    from quadplan.schema import Validated

    @dataclass(frozen=True)
    class Empty(Validated):
        pass

    def wrong(k, x):  # not the step's arguments
        return None

    with pytest.raises(ConfigError, match=r"^controller bad: its step does not compile as step\(k, x") as e:
        register_controller("bad", wrong, Empty)
    assert "\n" not in str(e.value)
    with pytest.raises(ConfigError, match="gains_schema must be a quadplan.schema.Validated dataclass"):
        register_controller("bad", wrong, dict)
    with pytest.raises(ConfigError, match="registered already"):
        register_controller("se3", wrong, Empty)


VARIANT = '''
"""A planner variant from outside quadplan: OMPL's RRTConnect under a name of its own, with 0.5 m steps."""
from quadplan.planning.ompl_plan import ompl_planner
from quadplan.planning.registry import register_planner

register_planner(ompl_planner("RRTConnect-short", "RRTConnect", defaults={"range": 0.5},
                              summary="RRTConnect with steps of at most 0.5 m"), replace=True)
'''

OPEN_WORLD = "boundary 0 0 0 10 10 5\nblock 4 8 0 6 10 5 255 0 0\nstart 1 1 2\ngoal 9 2 2\n"


def _import(tmp_path, monkeypatch, name: str, text: str):
    (tmp_path / f"{name}.py").write_text(text)
    monkeypatch.syspath_prepend(str(tmp_path))
    sys.modules.pop(name, None)
    return importlib.import_module(name)


def test_a_planner_variant_registered_from_outside_plans_with_its_own_defaults(tmp_path, monkeypatch):
    """A variant is its own registry entry with the same OMPL class: its default range (0.5 m) bounds every raw
    segment (RRTConnect extends by at most its range: checked on the path itself), the class keeps its own."""
    from quadplan import Robot, plan
    from quadplan.planning.registry import config_name, planner_info, planner_params, unregister_planner
    from quadplan.world.formats import parse_text_world

    _import(tmp_path, monkeypatch, "variant_planner", VARIANT)
    try:
        info = planner_info("RRTConnect-short")
        assert info.ompl_class == "RRTConnect" and info.module == "variant_planner" and info.tree
        assert planner_params("RRTConnect-short")["range"].default == 0.5
        assert planner_params("RRTConnect")["range"].default == 0.0  # the class's own default (OMPL's: 0 = auto)
        assert config_name("RRTConnect-short") == "RRTConnect-short"
        world = parse_text_world(OPEN_WORLD, "open")
        budget = {"time_limit": None, "iterations": 5000, "seed": 2, "simplify": False}
        short = plan(world, Robot(), planner="RRTConnect-short", **budget)
        plain = plan(world, Robot(), planner="RRTConnect", **budget)
        assert short.solved and plain.solved and short.planner == "RRTConnect-short"
        steps = np.linalg.norm(np.diff(short.raw_path, axis=0), axis=1)
        assert steps.max() <= 0.5 + 1e-9 and len(steps) >= 8 / 0.5  # >= the straight 8.06 m in 0.5 m steps
        assert np.linalg.norm(np.diff(plain.raw_path, axis=0), axis=1).max() > 0.5  # OMPL's own range is longer
    finally:
        unregister_planner("RRTConnect-short")


def test_parts_registered_in_process_reach_a_sweeps_runs(tmp_path, monkeypatch):
    """The notebook way: a module imported here registers a planner variant and a controller (not a plugin of
    $QUADPLAN_PLUGINS); a sweep of them runs them in its workers (which import the module the records name),
    where every run used to be stored as 'crash' ('unknown planner')."""
    from quadplan.bench.sweep import bench
    from quadplan.flight.controllers import unregister_controller
    from quadplan.planning.registry import unregister_planner

    gains = _gains_file(tmp_path / "geo-gains.toml", "geo", 1.0)
    text = GEO.replace('summary="Lee', f'default_gains={{"tello": {str(gains)!r}}}, summary="Lee') + VARIANT
    monkeypatch.delenv("QUADPLAN_PLUGINS", raising=False)
    _import(tmp_path, monkeypatch, "notebook_parts", text)
    (tmp_path / "open.txt").write_text(OPEN_WORLD)
    sweep = tmp_path / "s.toml"
    sweep.write_text(f'[sweep]\nname = "parts"\nmaps = ["{tmp_path / "open.txt"}"]\nruns = 2\niterations = 5000\n'
                     'stages = ["plan", "trajectory", "flight"]\n\n[[planners]]\nname = "RRTConnect-short"\n\n'
                     '[flight]\nvehicles = ["tello"]\ncontrollers = ["geo"]\n')
    db = tmp_path / "p.db"
    monkeypatch.chdir(tmp_path)  # the workers do not find notebook_parts by name: they load it from its file
    try:
        counts = bench(sweep, db, workers=1, quiet=True)
    finally:
        unregister_planner("RRTConnect-short")
        unregister_controller("geo")
    assert counts["done"] == 2 and counts["failed"] == 0, counts
    import sqlite3

    conn = sqlite3.connect(db)
    rows = conn.execute("SELECT p.name, r.solved, r.solution_length, r.solution_segments FROM runs r JOIN "
                        "plannerConfigs p ON p.id = r.plannerid").fetchall()
    outcomes = conn.execute("SELECT outcome, error FROM quadplan_runs").fetchall()
    flights = conn.execute("SELECT controller, status, rmse FROM flights").fetchall()
    conn.close()
    assert outcomes == [("ok", None)] * 2
    assert [r[:2] for r in rows] == [("geometric_RRTConnect-short", 1)] * 2
    assert all(segments >= length / 0.5 - 1e-9 for _, _, length, segments in rows)  # its 0.5 m range held
    assert [f[:2] for f in flights] == [("geo", "goal reached")] * 2 and all(f[2] < 0.05 for f in flights)


def test_a_part_registered_where_no_worker_can_import_it_is_refused_before_any_run(tmp_path):
    from quadplan.bench.sweep import bench
    from quadplan.planning.registry import unregister_planner

    notebook = {"__name__": "__main__"}  # a notebook's cell or a script: no module a worker could import
    exec("from quadplan.planning.contract import PlannerInfo, PlannerOutput\n"  # noqa: S102
         "from quadplan.planning.registry import register_planner\n"
         "register_planner(PlannerInfo('cell-planner', lambda task: PlannerOutput('timeout'), deterministic=True,"
         " iterations=False, spaces=('r3',), objectives=('length',)))\n", notebook)
    (tmp_path / "open.txt").write_text(OPEN_WORLD)
    sweep = tmp_path / "s.toml"
    sweep.write_text(f'[sweep]\nmaps = ["{tmp_path / "open.txt"}"]\ntime_limit = 1\n\n[[planners]]\n'
                     'name = "cell-planner"\n')
    try:
        with pytest.raises(ConfigError, match=r"planner cell-planner was registered in a notebook or script "
                                              r"\(__main__\), which the sweep's worker processes cannot import"):
            bench(sweep, tmp_path / "p.db", workers=1, quiet=True)
    finally:
        unregister_planner("cell-planner")
    assert not (tmp_path / "p.db").exists()  # refused before the database was made


def test_a_bad_planner_record_is_refused_in_one_line_and_breaks_no_listing(tmp_path):
    from quadplan.planning.contract import PlannerInfo

    def solve(task):
        return None

    for bad, says in ((dict(ompl_class="RRTstarr"), "ompl_class='RRTstarr' is not a planner OMPL 2.0.1 binds"),
                      (dict(spaces=("r4",)), "spaces=('r4',); a non-empty tuple of r3, se3"),
                      (dict(tree="yes"), "tree='yes' is not a bool"),
                      (dict(multithreaded=True), "a multithreaded planner stops on a time limit only")):
        with pytest.raises(ConfigError, match=r"^planner 'odd': " + re.escape(says)) as e:
            PlannerInfo("odd", solve, **bad)
        assert "\n" not in str(e.value)
    # family is a free label: 'OMPL' (as the docstring names it) used to make `quadplan planners` a traceback
    # and every `quadplan bench` fail at start-up; here one plugin says family="OMPL", another's record is bad
    (tmp_path / "labelled.py").write_text(
        "from quadplan.planning.contract import PlannerInfo, PlannerOutput\n"
        "from quadplan.planning.registry import register_planner\n"
        "register_planner(PlannerInfo('labelled', lambda task: PlannerOutput('timeout'), family='OMPL'))\n")
    (tmp_path / "broken.py").write_text(
        "from quadplan.planning.contract import PlannerInfo, PlannerOutput\n"
        "from quadplan.planning.registry import register_planner\n"
        "register_planner(PlannerInfo('broken', lambda task: PlannerOutput('timeout'), objectives=('time',)))\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")]),
           "QUADPLAN_PLUGINS": "labelled,broken"}
    exe = Path(sys.executable).with_name("quadplan")
    r = subprocess.run([str(exe), "planners"], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert r.returncode == 0 and "\nlabelled\n" in r.stdout and "\nbroken" not in r.stdout and "RRTstar" in r.stdout
    assert "Traceback" not in r.stderr and r.stderr.count("\n") == 1
    assert "plugin 'broken': planner 'broken': objectives=('time',)" in r.stderr


NAMED = '''
"""A planner whose record names its solve by entry point: the straight segment, when it is free."""
import numpy as np

from quadplan.planning.contract import PlannerInfo, PlannerOutput
from quadplan.planning.registry import register_planner


def solve(task):
    P = np.vstack([task.start, task.goal])
    if not task.checker.segment_valid(P[0], P[1]):
        return PlannerOutput("timeout")
    return PlannerOutput("exact solution", raw=P, cost=float(np.linalg.norm(P[1] - P[0])))


register_planner(PlannerInfo("named-straight", "named_planner:solve", spaces=("r3",), objectives=("length",),
                             iterations=False, goal_tolerance=False, deterministic=True, native=True), replace=True)
'''


def test_a_planner_names_its_solve_by_entry_point_imported_when_it_first_plans(tmp_path, monkeypatch):
    """A record's solve may be 'package.module:function' (setuptools' entry-point form), which solver() imports
    when the planner first plans, so a record's module imports none of the solve's (the built-in records do
    this: `quadplan planners` imports no numba, tests/test_imports.py). A name of the wrong form is refused when
    the record is made, one that does not resolve when it is first planned with, each in one line."""
    from quadplan import Robot, plan
    from quadplan.planning import boxes, ompl_plan, report_rrtstar
    from quadplan.planning.contract import PlannerInfo
    from quadplan.planning.registry import planner_info, unregister_planner
    from quadplan.world.formats import parse_text_world

    assert planner_info("RRTstar").solve == "quadplan.planning.ompl_plan:solve_task"
    assert planner_info("RRTstar").solver() is ompl_plan.solve_task
    assert planner_info("boxes").solver() is boxes.solve_task
    assert planner_info("report-rrtstar").solver() is report_rrtstar.solve_task
    for bad in ("solve_task", "quadplan.planning.boxes", "quadplan..boxes:solve", "quadplan.boxes:solve task",
                ":solve", "quadplan.boxes:", ""):
        with pytest.raises(ConfigError, match=r"^planner 'odd': solve=.*; name the function as "
                                              r"'package\.module:function'$"):
            PlannerInfo("odd", bad)
    for name, says in (("no_such_module_q:solve", "its module cannot be imported (ModuleNotFoundError"),
                       ("quadplan.planning.boxes:no_such_solve", "module quadplan.planning.boxes has no no_such_solve"),
                       ("quadplan.planning.boxes:DEFAULTS", "is a dict, not a function")):
        with pytest.raises(ConfigError, match=f"^planner 'odd': solve='{name}'") as e:
            PlannerInfo("odd", name).solver()
        assert says in str(e.value) and "\n" not in str(e.value)
    _import(tmp_path, monkeypatch, "named_planner", NAMED)
    try:
        world = parse_text_world(OPEN_WORLD, "open")
        for isolate in (False, True):  # in this process, and in a fork (call_isolated) with the resolved solve
            p = plan(world, Robot(), planner="named-straight", time_limit=60, isolate=isolate)
            assert p.solved and p.planner == "named-straight" and len(p.raw_path) == 2
    finally:
        unregister_planner("named-straight")
