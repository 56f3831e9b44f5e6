"""The bad-input audit, one representative case per kind: every one is refused with exit 2 and one stderr line
that names the file / key / option and the value, no traceback, and nothing written.

Cases run `quadplan.cli.main` in this process (a traceback would fail the test), each with a fresh --out that
must not exist afterwards."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from conftest import MAPS

from quadplan.cli import main

MAP1 = str(MAPS / "map1.txt")

# ---- the scenario file: every section's numbers, names and keys --------------------------------------------
NUMERIC = {  # section.key -> a valid value (the bad ones are derived)
    "robot.margin": 0.25, "query.goal_tolerance": 0.0,
    "planning.time_limit": 1.0, "planning.iterations": 100, "planning.seed": 3,
    "trajectory.vmax": 2.0, "trajectory.amax": 2.0, "trajectory.time_weight": 50.0,
    "trajectory.max_resolves": 40, "trajectory.solver_time": 1.0, "trajectory.corridor_grow": 2.0,
    "trajectory.check_samples": 1000, "trajectory.max_piece": 3.0, "trajectory.min_time_ratio": 0.2,
    "trajectory.limit_refine": 4, "trajectory.max_pieces": 64,
    "trajectory.qp.degree": 7, "trajectory.qp.continuity": 3, "trajectory.qp.samples": 25,
    "trajectory.qp.end_derivatives": 2, "trajectory.qp.vmax": 2.0, "trajectory.qp.amax": 2.0,
    "flight.dt": 0.001, "flight.hover_time": 5.0, "flight.goal_position": 0.05, "flight.goal_speed": 0.05,
    "flight.goal_rate": 0.1, "flight.max_speed": 30.0, "flight.max_rate": 60.0,
}
BAD_NUMBERS = {"a string": '"1.5"', "NaN": "nan", "inf": "inf", "negative": "-1", "a boolean": "true",
               "a list": "[1, 2]", "huge": "1e300"}
ENUMS = ["planning.space", "planning.objective", "trajectory.time_allocation", "trajectory.qp.corridor",
         "trajectory.qp.waypoints", "trajectory.qp.limits", "trajectory.qp.preset", "trajectory.qp.minimize",
         "trajectory.solver", "flight.controller", "planning.planner"]
NUMBERS_ALLOWED = ("trajectory.qp.minimize",)  # 1..5 is a derivative order as well as a name
SECTIONS = ["robot", "query", "planning", "trajectory", "trajectory.qp", "flight"]


def _toml(key: str, value: str) -> str:
    *section, name = key.split(".")
    head = f"[{'.'.join(section)}]\n" if section else ""
    return f'world = "{MAP1}"\n{head}{name} = {value}\n'


def _scenario_cases():
    for key in NUMERIC:
        for what, value in BAD_NUMBERS.items():
            if what == "huge" and key in ("planning.seed", "planning.iterations", "trajectory.max_resolves",
                                          "trajectory.max_pieces"):
                value = "99999999999999999999"
            if what == "negative" and key == "query.goal_tolerance":
                value = "-0.5"
            # a huge float is a fine speed limit or hover time; a huge float where a whole number goes is not
            if what == "huge" and key in ("trajectory.vmax", "trajectory.amax", "trajectory.time_weight",
                                          "trajectory.qp.vmax", "trajectory.qp.amax", "trajectory.corridor_grow",
                                          "trajectory.max_piece", "trajectory.solver_time",
                                          "flight.goal_position", "flight.goal_speed", "flight.goal_rate",
                                          "flight.max_speed", "flight.max_rate"):
                continue
            yield pytest.param(_toml(key, value), key.split(".")[-1], id=f"scenario {key} {what}")
    for key in ENUMS:
        yield pytest.param(_toml(key, '"no-such-thing"'), key.split(".")[-1], id=f"scenario {key} unknown name")
        if key not in NUMBERS_ALLOWED:
            yield pytest.param(_toml(key, "3"), key.split(".")[-1], id=f"scenario {key} a number")
    for section in SECTIONS:
        yield pytest.param(_toml(f"{section}.colour", "1"), "colour", id=f"scenario [{section}] unknown key")
        yield pytest.param(f'world = "{MAP1}"\n{section.split(".")[0]} = 3\n', section.split(".")[0],
                           id=f"scenario [{section}] not a table")
    yield pytest.param(f'world = "{MAP1}"\nstages = ["flight"]\n', "stages", id="scenario stages not a prefix")
    yield pytest.param(f'world = "{MAP1}"\nstages = "plan"\n', "stages", id="scenario stages a string")
    yield pytest.param('clip = true\n', "world", id="scenario world missing")
    yield pytest.param('world = 3\n', "world", id="scenario world a number")
    yield pytest.param(f'world = "{MAP1}"\n[query]\nstart = [1, 2, 3]\n', "start and goal",
                       id="scenario start without goal")
    yield pytest.param(f'world = "{MAP1}"\n[query]\nstart = [1, 2]\ngoal = [1, 2, 3]\n', "start",
                       id="scenario start two numbers")
    yield pytest.param(f'world = "{MAP1}"\n[robot]\nhalf_extents = [0.1, "a", 0.1]\n', "half_extents",
                       id="scenario robot size a string")
    yield pytest.param(f'world = "{MAP1}"\n[planning]\nplanner = "RRTstar:range=-1"\n', "range",
                       id="scenario planner parameter negative")
    yield pytest.param(f'world = "{MAP1}"\n[planning]\nplanner = {{ name = "RRTstar", foo = 1 }}\n', "planner",
                       id="scenario planner table with an unknown key")
    yield pytest.param(f'world = "{MAP1}"\n[planning]\ntime_limit = 1\n[planning.x]\ny = 1\n', "x",
                       id="scenario planning sub-table")
    yield pytest.param(f'world = "{MAP1}"\n[flight]\nvehicle = "drone-x"\n', "drone-x",
                       id="scenario unknown vehicle")
    yield pytest.param(f'world = "{MAP1}"\n[flight]\ngains = "nope"\n', "nope", id="scenario unknown gains")
    yield pytest.param(f'world = "{MAP1}"\n[flight]\ncontroller = "se3"\ngains = "tello-gains"\n', "se3",
                       id="scenario px4 gains for se3")
    yield pytest.param(f'world = "{MAP1}"\n[trajectory]\nsolver = "kkt"\n', "kkt", id="scenario kkt corridor")
    yield pytest.param(f'world = "{MAP1}"\n[trajectory]\nsolver = "quintic"\n', "quintic",
                       id="scenario quintic corridor")
    yield pytest.param(f'world = "{MAP1}"\n[trajectory]\nrefine_times = true\n', "refine",
                       id="scenario refine without scaled")
    yield pytest.param(f'world = "{MAP1}"\n[trajectory.qp]\ndegree = 3\n', "degree",
                       id="scenario degree below the minimised derivative")
    yield pytest.param(f'world = "{MAP1}"\n[planning]\ntime_limit = 1\nplanner = "PRMstar"\niterations = 5\n',
                       "PRMstar", id="scenario PRM iterations")
    yield pytest.param(f'world = "{MAP1}"\n[planning\n', "invalid TOML", id="scenario broken TOML")
    yield pytest.param(f'world = "{MAP1}"\n[robot]\nhalf_extents = [0.01, 0.01, 0.01]\n', "smaller than",
                       id="scenario robot smaller than the vehicle")


@pytest.mark.parametrize("body, needle", list(_scenario_cases()))
def test_scenario_file(tmp_path, capsys, body, needle):
    f = tmp_path / "bad.toml"
    f.write_text(body)
    _refused(tmp_path, capsys, ["run", str(f)], [str(f), needle])


# ---- command-line options ---------------------------------------------------------------------------------
FLAG_CASES = [
    (["--margin", "-1"], "--margin"), (["--margin", "nan"], "--margin"), (["--margin", "x"], "--margin"),
    (["--time", "0"], "--time"), (["--time", "inf"], "--time"), (["--time", "-2"], "--time"),
    (["--iterations", "0"], "--iterations"), (["--iterations", "1.5"], "--iterations"),
    (["--seed", "0"], "--seed"), (["--seed", "-4"], "--seed"), (["--vmax", "0"], "--vmax"),
    (["--vmax", "inf"], "--vmax"), (["--amax", "nan"], "--amax"), (["--dt", "1e-9"], "--dt"),
    (["--dt", "1"], "--dt"), (["--rate", "1e9"], "--rate"), (["--rate", "0"], "--rate"),
    (["--time-weight", "-1"], "--time-weight"), (["--max-resolves", "1"], "--max-resolves"),
    (["--solver-time", "0"], "--solver-time"), (["--order", "0"], "--order"), (["--order", "99"], "--order"),
    (["--continuity", "-1"], "--continuity"), (["--goal-tolerance", "-1"], "--goal-tolerance"),
    (["--minimize", "crackl"], "crackl"), (["--solver", "gurobi"], "gurobi"), (["--planner", "RRT*"], "RRT*"),
    (["--planner", "RRTstar:range"], "key=value"), (["--planner", "RRTstar:goal_bias=x"], "goal_bias"),
    (["--controller", "lqr"], "--controller"), (["--vehicle", "nope"], "nope"), (["--gains", "nope"], "nope"),
    (["--robot", "0.1,0.1"], "--robot"), (["--robot", "0,0.1,0.1"], "--robot"), (["--start", "1,2"], "--start"),
    (["--start", "1,2,3"], "both --start and --goal"), (["--start", "a,b,c", "--goal", "1,1,1"], "--start"),
    (["--start", "-50,2,1", "--goal", "1,1,1"], "outside the bounds"), (["--space", "r4"], "--space"),
    (["--objective", "fast"], "--objective"), (["--corridor", "tube"], "--corridor"),
    (["--time-allocation", "fast"], "--time-allocation"), (["--solver", "kkt"], "kkt"),
    (["--refine-times"], "refine"), (["--query", "/nonexistent/q.txt"], "q.txt"), (["--format", "gif"], "--format"),
    # issue 21, second round: a key given twice, a setting the back end cannot honour, meaningless limits
    (["--planner", "RRTstar:range=2,range=3"], "given twice"), (["--planner", "PRM:max_nearest_neighbors=3,"
                                                                 "max_nearest_neighbors=4"], "given twice"),
    (["--solver", "quintic", "--corridor", "none", "--order", "9"], "degree 5"),
    (["--amax", "1e-12"], "--amax"), (["--vmax", "1e-9"], "--vmax"), (["--vmax", "1e6"], "--vmax"),
    (["--amax", "5000"], "--amax"), (["--seed", "99999999999"], "--seed"),
    (["--solver-time", "1e9"], "--solver-time"), (["--time-weight", "1e300"], "--time-weight"),
    (["--corridor", "none", "--waypoints", "free"], "free waypoints"), (["--planner", "RRTstar:goal_bias=2"],
                                                                        "goal_bias=2"),
    (["--planner", "KPIECE1:border_fraction=1.5"], "border_fraction"), (["--time-weight", "9",
                                                                         "--time-allocation", "scaled"],
                                                                        "--time-weight"),
]


def test_out_dash_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    _refused(tmp_path, capsys, ["plan", MAP1, "--out", "-"], ["--out -"], out=False)
    assert not (tmp_path / "-").exists()


@pytest.mark.parametrize("flags, needle", FLAG_CASES, ids=[" ".join(f) for f, _ in FLAG_CASES])
def test_run_option(tmp_path, capsys, flags, needle):
    _refused(tmp_path, capsys, ["run", MAP1, *flags], [needle])


# ---- world files ------------------------------------------------------------------------------------------
WORLD_CASES = [
    # coordinates beyond what float64 resolves to the exact checks' 1e-9 m (a 1e308 boundary overflowed to inf
    # and the grid build died: SIGSEGV in maps check / plan)
    ("w.txt", "boundary -1e308 -1e308 -1e308 1e308 1e308 1e308\n", "w.txt:1"),
    ("w.txt", "boundary 0 0 0 10 10 10\nblock 1 1 1 2e9 2 2\n", "w.txt:2"),
    ("w.json", '{"bounds": {"extents": [0, 1e8, 0, 10, 0, 10]}, "blocks": []}', "1e+07"),
    ("w.json", '{"bounds": {"extents": [0, 10, 0, 10, 0, 10]}, "blocks": [{"extents": [1, 2, 1, 2, 1, -5e300]}]}',
     "w.json"),
    ("w.txt", "boundary 0 0 0 10 10\n", "w.txt:1"), ("w.txt", "boundary 0 0 0 10 10 x\n", "w.txt:1"),
    ("w.txt", "boundary 0 0 0 -1 10 10\n", "w.txt:1"), ("w.txt", "block 0 0 0 1 1 1\n", "boundary"),
    ("w.txt", "boundary 0 0 0 10 10 10\nblock 1 1 1 0 2 2\n", "w.txt:2"),
    ("w.txt", "boundary 0 0 0 10 10 10\nblock 1 1 1 2 2 2 300 0 0\n", "w.txt:2"),
    ("w.txt", "boundary 0 0 0 10 10 10\nteleport 1 2 3\n", "w.txt:2"),
    ("w.txt", "boundary 0 0 0 10 10 10\nblock 1 1 1 2 2 nan\n", "w.txt:2"),
    ("w.txt", "boundary 0 0 0 10 10 10\nstart 1 1\n", "w.txt:2"),
    ("w.json", "{", "w.json"), ("w.json", "[]", "top level"), ("w.json", '{"blocks": []}', "bounds"),
    ("w.json", '{"bounds": {"extents": [0, 10, 0, 10, 0]}, "blocks": []}', "extents"),
    ("w.json", '{"bounds": {"extents": [0, 10, 0, 10, 0, "10"]}, "blocks": []}', "extents"),
    ("w.json", '{"bounds": {"extents": [0, 10, 0, 10, 0, 10]}, "blocks": [{"extents": [1, 2]}]}', "blocks[0]"),
    ("w.json", '{"bounds": {"extents": [0, 10, 0, 10, 0, 10]}, "blocks": [], "colour": 1}', "unknown key"),
    ("w.json", '{"bounds": {"extents": [0, 1' + "0" * 40 + ', 0, 10, 0, 10]}, "blocks": []}', "digits"),
    ("w.json", "[" * 50_000 + "]" * 50_000, "nested too deeply"),
    # unknown keys inside a block or the bounds (a misspelt "colour" gave grey)
    ("w.json", '{"bounds": {"extents": [0, 10, 0, 10, 0, 10]}, "blocks": [{"extents": [1, 2, 1, 2, 1, 2], '
               '"colour": [1, 0, 0]}]}', "did you mean 'color'"),
    ("w.json", '{"bounds": {"extents": [0, 10, 0, 10, 0, 10]}, "blocks": [{"extents": [1, 2, 1, 2, 1, 2], '
               '"extent": [1, 2, 1, 2, 1, 2]}]}', "blocks[0]: unknown key"),
    ("w.json", '{"bounds": {"extents": [0, 10, 0, 10, 0, 10], "margin": 1}, "blocks": []}', "bounds: unknown key"),
]


@pytest.mark.parametrize("name, text, needle", WORLD_CASES, ids=[f"{n} {t[:30]!r}" for n, t, _ in WORLD_CASES])
def test_world_file(tmp_path, capsys, name, text, needle):
    f = tmp_path / name
    f.write_text(text)
    _refused(tmp_path, capsys, ["plan", str(f)], [needle])


@pytest.mark.parametrize("kind", ["missing", "directory", "not UTF-8"])
def test_world_path(tmp_path, capsys, kind):
    f = tmp_path / "w.txt"
    if kind == "directory":
        f.mkdir()
    elif kind == "not UTF-8":
        f.write_bytes(b"boundary 0 0 0 10 10 10\n\xff\xfe block\n")
    _refused(tmp_path, capsys, ["plan", str(f)], [str(f)])


# ---- vehicle and gains files ------------------------------------------------------------------------------
VEHICLE = ('name = "v"\nmass = 0.08\ninertia = [1e-4, 1e-4, 2e-4]\narm = 0.06\nthrust_model = "quadratic"\n'
           'kf = 1e-7\nkm_over_kf = 0.01\nrotor_speed_max = 2500\nmotor_time_constant = 0.02\n')
VEHICLE_CASES = [("mass", '"0.08"'), ("mass", "nan"), ("mass", "-1"), ("inertia", "[1e-4, 1e-4]"),
                 ("arm", "0"), ("kf", "inf"), ("thrust_model", '"cubic"'), ("rotor_speed_max", "true"),
                 ("size", '[0.1, "x", 0.1]'), ("colour", '"red"'),
                 # physical bounds (issue 21): mass 1e-300 divided by zero after planning and optimising,
                 # rotor_speed_max 1e200 overflowed, kf 1e300 flew 'successfully'
                 ("mass", "1e-300"), ("mass", "5e3"), ("rotor_speed_max", "1e200"), ("kf", "1e300"),
                 ("inertia", "[1e-4, 1e-4, 1e9]"), ("arm", "100.0"), ("motor_time_constant", "1e6"),
                 ("km_over_kf", "5.0"), ("linear_drag", "-1")]


def test_a_vehicle_that_cannot_hover_or_is_a_rocket(tmp_path, capsys):
    """Each value in range, together meaningless: thrust-to-weight outside 1.05..100, named with the file."""
    for kf, word in (("1e-3", "thrust-to-weight"), ("1e-12", "thrust-to-weight")):
        f = tmp_path / "v.toml"
        lines = [ln for ln in VEHICLE.splitlines() if not ln.startswith("kf ")]
        f.write_text("\n".join(lines + [f"kf = {kf}"]) + "\n")
        _refused(tmp_path, capsys, ["run", MAP1, "--vehicle", str(f)], [str(f), word])


@pytest.mark.parametrize("key, value", VEHICLE_CASES, ids=[f"vehicle {k} = {v}" for k, v in VEHICLE_CASES])
def test_vehicle_file(tmp_path, capsys, key, value):
    f = tmp_path / "v.toml"
    lines = [ln for ln in VEHICLE.splitlines() if not ln.startswith(key + " ")]
    f.write_text("\n".join(lines + [f"{key} = {value}"]) + "\n")
    _refused(tmp_path, capsys, ["run", MAP1, "--vehicle", str(f)], [str(f), key])


GAINS = (MAPS.parent / "quadplan" / "flight" / "presets" / "tello-gains.toml").read_text()
GAINS_CASES = [("position = 100", "position = 0", "position"), ("rate = 1000", "rate = \"fast\"", "rate"),
               ("position = 100", "position = 300", "position"), ("[rates]", "[rates]\nspin = 5", "spin"),
               ("[position]", "[positon]", "position"), ("rate = 1000", "rate = 700", "not the simulation rate")]


@pytest.mark.parametrize("old, new, needle", GAINS_CASES, ids=[f"gains {n}" for _, n, _ in GAINS_CASES])
def test_gains_file(tmp_path, capsys, old, new, needle):
    f = tmp_path / "g.toml"
    assert old in GAINS
    f.write_text(GAINS.replace(old, new, 1))
    _refused(tmp_path, capsys, ["run", MAP1, "--gains", str(f)], [needle])


# ---- sweep files ------------------------------------------------------------------------------------------
SWEEP_CASES = [
    ("[sweep]\nmaps = []\n", "maps"), ("[sweep]\nmaps = ['nope/*.txt']\n", "matches no file"),
    ("[sweep]\nruns = -1\n", "runs"), ("[sweep]\nruns = 0\n", "runs"), ("[sweep]\nruns = 1.7\n", "runs"),
    ("[sweep]\ntime_limit = 0\n", "time_limit"), ("[sweep]\ntime_limit = -1\n", "time_limit"),
    ("[sweep]\niterations = -5\n", "iterations"), ("[sweep]\nrun_timeout = -1\n", "run_timeout"),
    ("[sweep]\nseed = 0\n", "seed"), ("[sweep]\nmargin = 'wide'\n", "margin"), ("[sweep]\nrobot = [1, 2]\n", "robot"),
    ("[sweep]\nqueries = 'all'\n", "queries"), ("[sweep]\nqueries = { random = 0 }\n", "random"),
    ("[sweep]\nstages = ['trajectory']\n", "stages"), ("[sweep]\ntime_limt = 1\n", "time_limt"),
    ("[trajectory]\nvmax = -1\n", "vmax"), ("[trajectory]\nsolvers = ['gurobi']\n", "gurobi"),
    ("[trajectory]\norders = ['seven']\n", "degree"), ("[trajectory]\nminimize = ['snapp']\n", "snapp"),
    ("[trajectory]\ntime_weight = ['x']\n", "time_weight"), ("[trajectory]\ncorridor = ['tube']\n", "corridor"),
    ("[flight]\ncontrollers = ['lqr']\n", "lqr"), ("[flight]\nvehicles = ['nope']\n", "nope"),
    ("planners = ['RRT*']\n", "RRT*"), ("planners = [{ name = 'RRTstar', grid = { rnge = [1] } }]\n", "rnge"),
    ("planners = ['PRMstar']\n[sweep]\niterations = 10\n", "PRMstar"), ("[swep]\n", "swep"),
]


@pytest.mark.parametrize("body, needle", SWEEP_CASES, ids=[b.replace("\n", " ")[:50] for b, _ in SWEEP_CASES])
def test_sweep_file(tmp_path, capsys, body, needle):
    f = tmp_path / "s.toml"
    base = {"sweep": f"maps = ['{MAP1}']\ntime_limit = 0.2\nstages = ['plan', 'trajectory', 'flight']\n"}
    text = body
    if body.startswith("[sweep]"):
        key = body.split("\n")[1].split("=")[0].strip()
        kept = "\n".join(ln for ln in base["sweep"].splitlines() if not ln.startswith(key))
        text = "[sweep]\n" + kept + "\n" + "\n".join(body.splitlines()[1:]) + "\n"
    elif not body.startswith("planners"):
        text = "[sweep]\n" + base["sweep"] + body
    else:
        lines = body.splitlines()
        top = [ln for ln in lines if not ln.startswith("[") and "=" in ln and lines.index(ln) == 0]
        rest = lines[len(top):]
        sweep_extra = "\n".join(ln for ln in rest if not ln.startswith("[sweep]"))
        text = "\n".join(top) + "\n[sweep]\n" + base["sweep"] + sweep_extra + "\n"
    f.write_text(text)
    db = tmp_path / "out" / "s.db"
    _refused(tmp_path, capsys, ["bench", str(f), "--db", str(db), "--quiet"], [needle], out=False)
    assert not db.exists()


# ---- inputs that are not regular files: FIFOs would block, devices never end ------------------------------
def _special(tmp_path: Path, kind: str) -> Path:
    import os

    if kind == "fifo":
        p = tmp_path / "special.in"
        os.mkfifo(p)
        return p
    link = tmp_path / "special.in"
    link.symlink_to({"zero": "/dev/zero", "null": "/dev/null", "dir": str(tmp_path)}[kind])
    return link


SPECIAL_READERS = {  # argv with {f} for the special file; what the message calls it
    "world": (["maps", "check", "{f}"], "world file"),
    "plan world": (["plan", "{f}", "--time", "0.2"], "world file"),
    "scenario": (["run", "{f}"], "scenario file"),
    "sweep": (["bench", "{f}", "--quiet"], "sweep"),
    "query": (["plan", MAP1, "--query", "{f}", "--time", "0.2"], "start/goal file"),
    "path": (["traj", MAP1, "--path", "{f}"], "path CSV"),
    "trajectory": (["fly", MAP1, "--trajectory", "{f}"], "trajectory.json"),
}


@pytest.mark.parametrize("kind", ["fifo", "zero", "null"])
@pytest.mark.parametrize("reader", sorted(SPECIAL_READERS))
def test_an_input_that_is_not_a_regular_file(tmp_path, capsys, reader, kind):
    argv, what = SPECIAL_READERS[reader]
    f = _special(tmp_path, kind)
    out = reader not in ("world", "sweep")
    args = [a.replace("{f}", str(f)) for a in argv]
    if reader == "sweep":
        args += ["--db", str(tmp_path / "out" / "s.db")]
    _refused(tmp_path, capsys, args, [str(f), "regular file" if kind != "dir" else "directory"], out=out)


# ---- the database -----------------------------------------------------------------------------------------
def test_a_corrupted_database(tmp_path, capsys):
    db = tmp_path / "c.db"
    db.write_bytes(b"this is not sqlite" * 100)
    f = tmp_path / "s.toml"
    f.write_text(f"[sweep]\nmaps = ['{MAP1}']\ntime_limit = 0.2\n")
    _refused(tmp_path, capsys, ["bench", str(f), "--db", str(db), "--quiet"], [str(db)], out=False)
    assert db.read_bytes() == b"this is not sqlite" * 100  # nothing already stored is touched


def _database(tmp_path: Path, kind: str) -> Path:
    """A database file of one hostile kind (issue 21: foreign, foreign with its own runs table, another
    application id, newer schema, corrupt page, text)."""
    import os
    import sqlite3

    db = tmp_path / f"{kind.replace(' ', '_')}.db"
    if kind == "text":
        db.write_text("hello, not a database\n")
        return db
    if kind in ("newer schema", "corrupt page"):
        from quadplan.bench.store import connect

        connect(db).close()
        c = sqlite3.connect(db)
        c.execute("PRAGMA journal_mode=DELETE")
        if kind == "newer schema":
            c.execute("UPDATE quadplan_meta SET value = '99' WHERE key = 'schema_version'")
        else:
            c.execute("CREATE TABLE filler (x)")
            c.executemany("INSERT INTO filler VALUES (?)", [("x" * 400,) for _ in range(100)])
        c.commit()
        c.close()
        if kind == "corrupt page":
            b = bytearray(db.read_bytes())
            page = int.from_bytes(b[16:18], "big")
            b[3 * page: 3 * page + 256] = os.urandom(256)
            db.write_bytes(bytes(b))
        return db
    c = sqlite3.connect(db)
    if kind == "application id":
        c.execute("PRAGMA application_id = 1234")
        c.execute("CREATE TABLE notes (x)")
    elif kind == "foreign runs table":
        c.execute("CREATE TABLE runs (id INTEGER PRIMARY KEY, who TEXT)")
    else:  # foreign
        c.execute("CREATE TABLE users (name TEXT)")
    c.commit()
    c.close()
    return db


DB_KINDS = {"text": "not an SQLite database", "foreign": "another application's", "foreign runs table":
            "another application's", "application id": "application id", "newer schema": "newer quadplan",
            "corrupt page": "corrupt"}


@pytest.mark.parametrize("kind", sorted(DB_KINDS))
@pytest.mark.parametrize("command", ["bench", "report", "export"])
def test_a_database_that_is_not_ours_is_refused_before_any_write(tmp_path, capsys, command, kind):
    """Refused with exit 2 and one line naming the file and why; the file is byte-for-byte unchanged and no
    --out is made (report/export used to create it first)."""
    db = _database(tmp_path, kind)
    before = db.read_bytes()
    if command == "bench":
        f = tmp_path / "s.toml"
        f.write_text(f"[sweep]\nmaps = ['{MAP1}']\ntime_limit = 0.2\n")
        _refused(tmp_path, capsys, ["bench", str(f), "--db", str(db), "--quiet"], [str(db), DB_KINDS[kind]],
                 out=False)
    elif command == "report":
        _refused(tmp_path, capsys, ["report", str(db)], [str(db), DB_KINDS[kind]])
    else:
        _refused(tmp_path, capsys, ["export", str(db), "--format", "csv"], [str(db), DB_KINDS[kind]])
    assert db.read_bytes() == before


def test_a_new_database_is_stamped_and_read_back():
    import sqlite3
    import tempfile

    from quadplan.bench.store import APPLICATION_ID, SCHEMA_VERSION, check_database, connect

    with tempfile.TemporaryDirectory() as d:
        db = Path(d) / "new.db"
        connect(db).close()
        c = sqlite3.connect(db)
        assert c.execute("PRAGMA application_id").fetchone()[0] == APPLICATION_ID
        assert c.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
        c.close()
        check_database(db, create=False)  # ours: taken
        connect(db).close()  # and opened again


def test_an_output_that_is_a_file(tmp_path, capsys):
    f = tmp_path / "taken"
    f.write_text("keep me")
    assert main(["run", MAP1, "--out", str(f)]) == 2
    assert "is a file" in capsys.readouterr().err and f.read_text() == "keep me"


def _refused(tmp_path: Path, capsys, argv: list[str], needles: list[str], out: bool = True) -> None:
    outdir = tmp_path / "out"
    args = argv + (["--out", str(outdir)] if out else [])
    try:
        rc = main(args)
    except SystemExit as e:  # argparse's own refusals
        rc = e.code
    err = capsys.readouterr().err.strip()
    lines = err.splitlines()
    assert rc == 2, f"exit {rc}: {err}"
    assert len(lines) == 1 and lines[0].startswith("quadplan: error:"), err
    assert "Traceback" not in err
    for n in needles:
        assert n in lines[0], f"{n!r} not named in: {lines[0]}"
    if out:
        assert not outdir.exists(), "something was written before the refusal"


def test_the_audit_is_large_enough():
    n = (len(list(_scenario_cases())) + len(FLAG_CASES) + len(WORLD_CASES) + 3 + len(VEHICLE_CASES)
         + len(GAINS_CASES) + len(SWEEP_CASES) + 2)
    assert n >= 150 and math.isfinite(n)


@pytest.mark.parametrize("lo, hi, needle", [
    ([[float("nan"), 0, 0]], [[1, 1, 1]], "not a finite number"), ([[0.5, 0, 0]], [[0.2, 1, 1]], "min >= max"),
    ([[0, 0, 0]], [[1, 1, 3e7]], "beyond"), ([[0, 0, 0]], [[1, 1, float("inf")]], "not a finite number")])
def test_the_python_world_constructor_checks_its_numbers(lo, hi, needle):
    """The Python API refuses what the readers refuse, with the project's own one-line error."""
    import numpy as np

    from quadplan import World
    from quadplan.errors import QuadplanError

    with pytest.raises(QuadplanError, match=needle) as e:
        World([0, 0, 0], [10, 10, 10], np.array(lo, float), np.array(hi, float), np.zeros((1, 3)))
    assert "\n" not in str(e.value)


def _api_cases():
    import numpy as np

    from quadplan import Query, Robot, load_world, plan
    from quadplan.trajectory import optimise

    w = load_world(MAP1)
    line = np.array([[5.0, 5.0, 1.0], [6.0, 6.0, 1.0]])
    return {
        "Query goal_tolerance -1": (lambda: Query((1, 1, 1), (2, 2, 2), goal_tolerance=-1), "goal_tolerance"),
        "Query NaN start": (lambda: Query((float("nan"), 1, 1), (2, 2, 2)), "start"),
        "Query 2 numbers": (lambda: Query((1, 1), (2, 2, 2)), "start"),
        "Query tolerance text": (lambda: Query((1, 1, 1), (2, 2, 2), goal_tolerance="x"), "goal_tolerance"),
        "plan iterations 1.5": (lambda: plan(w, Robot(), planner="RRT", iterations=1.5), "iterations"),
        "plan time inf": (lambda: plan(w, Robot(), planner="RRT", time_limit=float("inf")), "time_limit"),
        "optimise head -5": (lambda: optimise(line, w, Robot(), head=-5), "head"),
        "optimise head 5": (lambda: optimise(line, w, Robot(), head=5), "exceed"),
        "optimise NaN point": (lambda: optimise(np.array([[5, 5, 1], [np.nan, 5, 1], [6, 6, 1.0]]), w), "point 1"),
        "optimise (2, 2)": (lambda: optimise(np.array([[5, 5], [6, 6.0]]), w), "shape"),
        "optimise text": (lambda: optimise([["a", "b", "c"], [1, 2, 3]], w), "not numbers"),
        "fly None": (lambda: __import__("quadplan").fly(None), "Trajectory"),
    }


@pytest.mark.parametrize("case", sorted(_api_cases()))
def test_the_python_api_refuses_with_the_projects_own_one_line_error(case):
    from quadplan.errors import QuadplanError

    call, needle = _api_cases()[case]
    with pytest.raises(QuadplanError, match=needle) as e:
        call()
    assert "\n" not in str(e.value)


def test_fly_refuses_a_start_that_is_not_three_finite_numbers():
    import numpy as np

    from quadplan import fly
    from quadplan.errors import QuadplanError
    from quadplan.trajectory import Trajectory

    traj = Trajectory(np.array([1.0]), np.zeros((1, 8, 3)))
    for start in ([float("nan")] * 3, [1, 2], "abc"):
        with pytest.raises(QuadplanError, match="start"):
            fly(traj, start=start)


# ---- outputs that must be refused before any work ----------------------------------------------------------
def _out_cases(tmp_path: Path) -> dict[str, str]:
    dangling = tmp_path / "dangling"
    dangling.symlink_to(tmp_path / "nowhere")
    a, b = tmp_path / "loop-a", tmp_path / "loop-b"
    a.symlink_to(b)
    b.symlink_to(a)
    return {"empty": ("", "empty"), "dangling link": (str(dangling), "does not exist"),
            "link loop": (str(a), "symbolic links"), "/proc": ("/proc/quadplan-out", "cannot create a file"),
            "300-byte name": (str(tmp_path / ("a" * 300)), "longer than 255 bytes")}


@pytest.mark.parametrize("case", ["empty", "dangling link", "link loop", "/proc", "300-byte name"])
@pytest.mark.parametrize("command", ["plan", "run"])
def test_an_output_directory_that_cannot_hold_results(tmp_path, capsys, case, command):
    out, needle = _out_cases(tmp_path)[case]
    before = sorted(p.name for p in tmp_path.iterdir())
    _refused(tmp_path, capsys, [command, MAP1, "--time", "0.2", "--out", out], [needle], out=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written


@pytest.mark.parametrize("target", ["/dev/full", "/dev/null", "fifo", "dir"])
def test_maps_convert_never_replaces_what_is_not_a_regular_file(tmp_path, capsys, target):
    import os
    import stat

    if target == "fifo":
        target = str(tmp_path / "f.txt")
        os.mkfifo(target)
    elif target == "dir":
        target = str(tmp_path)
    mode = os.stat(target).st_mode
    _refused(tmp_path, capsys, ["maps", "convert", MAP1, target], ["not a regular file"], out=False)
    assert os.stat(target).st_mode == mode and not stat.S_ISREG(mode)  # still the device, FIFO or directory


# ---- a write that fails after the work (a full disk) ------------------------------------------------------
def test_a_full_disk_while_writing_results_is_one_line_and_leaves_nothing(tmp_path, capsys, monkeypatch):
    """The disk fills while run.json is written: one line naming --out and the reason (was a raw OSError
    traceback), no staging folder or partial set left, an earlier run's files in --out kept."""
    import errno

    out = tmp_path / "out"
    out.mkdir()
    (out / "plan.json").write_text("earlier")
    real = Path.write_text

    def full(self, *a, **k):
        if self.name == "run.json":
            raise OSError(errno.ENOSPC, "No space left on device", str(self))
        return real(self, *a, **k)

    monkeypatch.setattr(Path, "write_text", full)
    rc = main(["run", MAP1, "--iterations", "300", "--seed", "1", "--time", "30", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "No space left on device" in err[0] and str(out) in err[0]
    assert sorted(p.name for p in out.iterdir()) == ["plan.json"] and (out / "plan.json").read_text() == "earlier"


def test_a_full_disk_mid_sweep_keeps_the_stored_runs(tmp_path, monkeypatch):
    """The database fills after two runs: one QuadplanError saying how many are kept and how to resume (was
    'cannot rollback - no transaction is active'); the two runs are there and the database passes its check."""
    import sqlite3

    from quadplan.bench import store, sweep
    from quadplan.errors import QuadplanError

    f = tmp_path / "s.toml"
    f.write_text(f"[sweep]\nmaps = ['{MAP1}']\niterations = 200\ntime_limit = 30\nruns = 5\n\n[[planners]]\n"
                 "name = 'RRTConnect'\n")
    real, calls = store.write_run, []

    def filling(conn, *a, **k):
        calls.append(1)
        if len(calls) > 2:
            raise sqlite3.OperationalError("database or disk is full")
        return real(conn, *a, **k)

    monkeypatch.setattr(sweep, "write_run", filling)
    db = tmp_path / "b.db"
    with pytest.raises(QuadplanError, match=r"the 2 runs of this session stored before it are kept.*--resume"):
        sweep.bench(f, db, workers=1, quiet=True)
    c = sqlite3.connect(db)
    assert c.execute("SELECT COUNT(*) FROM runs").fetchone() == (2,)
    assert c.execute("PRAGMA integrity_check").fetchone() == ("ok",)
    c.close()


# ---- issue 37: inputs we had not seen, third round ----------------------------------------------------------
OPEN = "boundary 0 0 0 20 20 5\nblock 9 0 0 10 12 5\nstart 1 1 2\ngoal 19 1 2\n"  # a wall the path goes round
SWEEP37 = ("[sweep]\nmaps = ['{m}']\nruns = {runs}\nseed = 1\n{budget}\nstages = ['plan']\n\n[[planners]]\n"
           "name = '{p}'\n")


def _sweep37(tmp_path: Path, runs: int = 1, planner: str = "boxes", budget: str = "time_limit = 30",
             extra: str = "") -> Path:
    f = tmp_path / "s37.toml"
    f.write_text(SWEEP37.format(m=MAP1, runs=runs, budget=budget, p=planner) + extra)
    return f


def _dense(points: int, jitter: float = 0.0):
    """A path round OPEN's wall, `points` points on three straight legs (optionally jittered by a seeded
    normal of sd `jitter` m, the ends kept)."""
    import numpy as np

    legs = np.array([(1, 1, 2), (1, 16, 2), (19, 16, 2), (19, 1, 2)], float)
    t = np.linspace(0, 1, points // 3, endpoint=False)[:, None]
    P = np.vstack([a * (1 - t) + b * t for a, b in zip(legs, legs[1:], strict=False)] + [legs[-1:]])
    if jitter:
        j = np.random.default_rng(points).normal(0, jitter, P.shape)
        j[0] = j[-1] = 0
        P = P + j
    return P


ISSUE37_CASES = {  # argv (with {tmp}, {map1}, {sweep}), the needles of the one line
    "--gains ''": (["fly", "{map1}", "--planner", "boxes", "--gains", ""], ["unknown gains ''"]),
    "--scheduler bogus": (["bench", "{sweep}", "--db", "{tmp}/b.db", "--scheduler", "bogus"], ["'bogus'"]),
    "--scheduler inproc://x": (["bench", "{sweep}", "--db", "{tmp}/b.db", "--scheduler", "inproc://x"], ["inproc://x"]),
    "--scheduler tcp://127.0.0.1:1": (["bench", "{sweep}", "--db", "{tmp}/b.db", "--scheduler", "tcp://127.0.0.1:1"],
                                      ["tcp://127.0.0.1:1", "no scheduler answers"]),
    "--scheduler port 99999": (["bench", "{sweep}", "--db", "{tmp}/b.db", "--scheduler", "tcp://127.0.0.1:99999"],
                               ["99999"]),
    "maps check --goal-tolerance -1": (["maps", "check", "{map1}", "--goal-tolerance", "-1"], ["--goal-tolerance"]),
    "maps check --goal-tolerance nan": (["maps", "check", "{map1}", "--goal-tolerance", "nan"], ["--goal-tolerance"]),
    "maps check --goal-tolerance inf": (["maps", "check", "{map1}", "--goal-tolerance", "inf"], ["--goal-tolerance"]),
    "maps convert to .yaml": (["maps", "convert", "{map1}", "{tmp}/o.yaml"], ["o.yaml", ".yaml"]),
    "--db under a regular file": (["bench", "{sweep}", "--db", "{tmp}/regular/x.db"], ["regular", "is a file"]),
    "--db 300-byte name": (["bench", "{sweep}", "--db", "{tmp}/" + "b" * 300 + ".db"], ["longer than 255 bytes"]),
    "map 300-byte name": (["plan", "{tmp}/" + "m" * 300 + ".txt"], ["File name too long"]),
    "examples under a regular file": (["examples", "{tmp}/regular/ex"], ["regular"]),
    "traj --no-files": (["traj", "{map1}", "--no-files"], ["--no-files is an option of `quadplan run` only"]),
    "--max-piece 1e-9": (["traj", "{map1}", "--planner", "boxes", "--max-piece", "1e-9"], ["--max-piece", "1e-09"]),
    "--robot ''": (["plan", "{map1}", "--robot", ""], ["--robot ''"]),
    "maps convert to a 300-byte name": (["maps", "convert", "{map1}", "{tmp}/" + "o" * 300 + ".json"],
                                        ["longer than 255 bytes"]),
}


@pytest.mark.parametrize("case", sorted(ISSUE37_CASES))
def test_issue37_inputs_are_refused_in_one_line_before_any_work(tmp_path, capsys, case):
    argv, needles = ISSUE37_CASES[case]
    (tmp_path / "regular").write_text("a file, not a folder")
    sweep = _sweep37(tmp_path)
    argv = [a.format(tmp=tmp_path, map1=MAP1, sweep=sweep) for a in argv]
    _refused(tmp_path, capsys, argv, needles, out=argv[0] in ("plan", "fly"))
    assert not (tmp_path / "b.db").exists()  # nothing made before the refusal
    if case == "traj --no-files":
        assert "did you mean '--no-files'" not in capsys.readouterr().err


@pytest.mark.parametrize("text, needles", [
    ("a = " + "[" * 20000 + "]" * 20000 + "\n", ["nested too deeply"]),
    (f'world = "{MAP1}"\n[planning]\nseed = ' + "9" * 5000 + "\n", ["4300 digits"]),
    (f'world = "{MAP1}"\n[planning]\nplanner = {{name = "RRTstar", params = [1, 2]}}\n', ["params", "[1, 2]"]),
    (f'world = "{MAP1}"\n[planning]\nplanner = {{name = 3}}\n', ["name", "3"]),
])
def test_issue37_toml_that_broke_the_parser_or_the_types(tmp_path, capsys, text, needles):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    _refused(tmp_path, capsys, ["run", str(f)], [str(f), *needles])


def test_a_toml_file_with_a_utf8_bom_is_read(tmp_path, capsys):
    f = tmp_path / "bom.toml"
    f.write_bytes(f'\ufeffworld = "{MAP1}"\nstages = ["plan"]\n[planning]\nplanner = "boxes"\n'.encode())
    assert main(["run", str(f), "--no-files"]) == 0
    assert "boxes" not in capsys.readouterr().err


@pytest.mark.parametrize("command", ["run", "bench"])
@pytest.mark.parametrize("kind", ["missing", "fifo"])
def test_a_toml_file_that_cannot_be_read_is_not_called_invalid_toml(tmp_path, capsys, command, kind):
    """`run nope.toml` said 'invalid TOML (an integer of more than 4300 digits: nope.toml: no such file)': the
    reader's own ConfigError (a ValueError) was caught as the integer limit's ValueError."""
    import os

    f = tmp_path / "s.toml"
    if kind == "fifo":
        os.mkfifo(f)
    needle = "no such file" if kind == "missing" else "FIFO"
    assert main([command, str(f)]) == 2
    line = capsys.readouterr().err.strip()
    assert len(line.splitlines()) == 1 and str(f) in line and needle in line, line
    assert "invalid TOML" not in line and "4300" not in line, line


@pytest.mark.parametrize("argv, said, unsaid", [
    (["traj", MAP1, "--no-file"], "did you mean '--no-files' (an option of `quadplan run`)?",
     "did you mean '--no-files'?"),
    (["plan", MAP1, "--contoller", "x"], "did you mean '--controller' (an option of `quadplan fly`, `quadplan run`)?",
     "did you mean '--controller'?"),
    (["fly", MAP1, "--contoller", "x"], "did you mean '--controller'?", "an option of"),
    (["plan", MAP1, "--no-json"], "did you mean '--json'?", "an option of"),
])
def test_a_misspelt_option_is_never_offered_as_the_commands_own_when_it_is_not(tmp_path, capsys, argv, said, unsaid):
    """`traj --no-file` was told "did you mean '--no-files'?", an option traj rejects too: the nearest option of
    the command given is offered as is; another command's only when closer, with the commands that take it."""
    _refused(tmp_path, capsys, argv, [said], out=False)
    with pytest.raises(SystemExit):
        main(argv)
    assert unsaid not in capsys.readouterr().err


def test_examples_on_a_full_disk_is_one_line_naming_the_directory(tmp_path, monkeypatch):
    """A full disk half-way through `quadplan examples DIR`: one line naming DIR and what to do there (it said
    'give another --out', an option examples does not have), nothing of the copy left."""
    import errno
    import os
    import shutil

    from quadplan.errors import OutputError
    from quadplan.world.shipped import copy_examples

    real, calls = shutil.copyfile, []

    def copy_until_full(src, dst, *a, **k):
        calls.append(src)
        if len(calls) > 3:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(dst))
        return real(src, dst, *a, **k)

    monkeypatch.setattr(shutil, "copyfile", copy_until_full)
    with pytest.raises(OutputError) as e:
        copy_examples(tmp_path / "ex")
    line = str(e.value)
    assert "\n" not in line and str(tmp_path / "ex") in line and "No space left on device" in line, line
    assert "another directory" in line and "--out" not in line, line
    assert not (tmp_path / "ex").exists()


def test_a_second_goal_line_is_refused_naming_both_lines(tmp_path, capsys):
    w = tmp_path / "w.txt"
    w.write_text("boundary 0 0 0 10 10 10\nstart 1 1 1\ngoal 9 9 9\ngoal 8 8 8\n")
    _refused(tmp_path, capsys, ["plan", str(w)], [f"{w}:4", "second 'goal'", "line 3"])


def test_sweep_grids_are_sized_before_they_are_expanded(tmp_path, capsys):
    """A 1,000 x 1,000 [grid] was expanded point by point (> 60 s, 1 GB); it is refused from the axes' lengths.
    A flight [grid] key of a sweep that does not fly changed nothing and is refused."""
    margins = ", ".join(f"{0.1 + 1e-6 * i:.7f}" for i in range(1000))
    tols = ", ".join(f"{1e-4 * i:.5f}" for i in range(1000))
    f = _sweep37(tmp_path, runs=100,
                 extra=f'\n[grid]\n"robot.margin" = [{margins}]\n"query.goal_tolerance" = [{tols}]\n')
    _refused(tmp_path, capsys, ["bench", str(f), "--dry-run"], ["100,000,000 planning runs", "1,000,000"], out=False)
    f = _sweep37(tmp_path, extra='\n[grid]\n"flight.dt" = [0.001, 0.002]\n')
    _refused(tmp_path, capsys, ["bench", str(f), "--dry-run"], ["flight.dt", "does not run the flight stage"],
             out=False)


def test_report_baseline_must_be_in_the_database(tmp_path, capsys):
    from quadplan.bench.sweep import bench

    db = tmp_path / "r.db"
    bench(_sweep37(tmp_path), db, workers=1, quiet=True)
    _refused(tmp_path, capsys, ["report", str(db), "--baseline", "nope"], ["'nope'", "boxes"])
    assert main(["report", str(db), "--out", str(tmp_path / "rep")]) == 0  # the default baseline is optional


def _trajectory_file(tmp_path: Path, change) -> Path:
    import json

    t = tmp_path / "t"
    assert main(["traj", MAP1, "--planner", "boxes", "--time", "30", "--out", str(t), "--quiet"]) == 0
    d = json.loads((t / "trajectory.json").read_text())
    change(d)
    f = tmp_path / "changed.json"
    f.write_text(json.dumps(d))
    return f


@pytest.mark.parametrize("what, needle", [("1e300", "1e+300"), ("nan", "= nan"), ("order 99", "order 99"),
                                          ("origin 1e300", "origin[0][2] = 1e+300")])
def test_fly_refuses_a_trajectory_file_with_absurd_numbers(tmp_path, capsys, what, needle):
    """An origin of 1e300 is named as the origin (it was named as its piece's coefficient, -0.45 or so)."""
    def change(d):
        if what == "order 99":
            d["order"] = 99
        elif what == "origin 1e300":
            d["origin"][0][2] = 1e300
        else:
            d["coefficients"][0][2][0] = float(what)

    f = _trajectory_file(tmp_path, change)
    capsys.readouterr()
    _refused(tmp_path, capsys, ["fly", MAP1, "--trajectory", str(f)], [str(f), needle])


def test_duplicate_boxes_are_merged(tmp_path, capsys):
    """One box listed 10,000 times is one box (maps check took 9.7 s and 1.67 GB for 3 free boxes)."""
    import numpy as np

    from quadplan import load_world

    w = tmp_path / "dup.txt"
    w.write_text("boundary 0 0 0 10 10 10\nstart 1 1 1\ngoal 9 9 9\n" + "block 4 4 0 6 6 10\n" * 10000
                 + "block 4 4 0 6 6 9\n")
    world = load_world(w)
    assert world.n_boxes == 2 and np.allclose(world.hi[:, 2], [10, 9])
    assert any("10000 blocks repeat" not in m and "9999 blocks repeat an earlier block" in m for m in world.warnings)
    assert main(["maps", "check", str(w)]) == 0
    assert main(["plan", str(w), "--planner", "boxes", "--time", "60", "--quiet"]) == 0


@pytest.mark.parametrize("points, jitter", [(1000, 0.0), (4000, 0.0), (20000, 0.05)])
def test_a_dense_given_path_is_thinned_within_the_same_free_space(tmp_path, capsys, points, jitter):
    """traj --path of 1,000-20,000 points (was > 120 s and 3 GB / a MemoryError / SIGABRT: one corridor piece per
    segment): thinned to a few points, every segment checked by an independent dense sampler, the trajectory
    inside its corridor."""
    import json

    import numpy as np
    from conftest import dense_path_free

    from quadplan import Robot, load_world
    from quadplan.pipeline import MAX_GIVEN_SEGMENTS, given_path, thin_path
    from quadplan.world import check_query, make_checker

    w = tmp_path / "open.txt"
    w.write_text(OPEN)
    P = _dense(points, jitter)
    f = tmp_path / "path.csv"
    np.savetxt(f, P, delimiter=",", header="x,y,z", comments="", fmt="%.17g")
    world, robot = load_world(w), Robot(margin=0.25)
    cq = check_query(world, robot, world.query)
    Q, head, tail = given_path(world, robot, cq, P)
    thin = thin_path(Q, make_checker(world, robot), head, tail)
    assert len(thin) - 1 <= MAX_GIVEN_SEGMENTS and np.array_equal(thin[0], P[0]) and np.array_equal(thin[-1], P[-1])
    assert dense_path_free(thin, world, robot)
    out = tmp_path / "out"
    assert main(["traj", str(w), "--path", str(f), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert f"the path was given ({points - points % 3 + 1} points)" in text and "thinned" in text
    assert json.loads((out / "traj.json").read_text())["max_violation_mm"] <= 1e-6


def test_run_path_reports_the_given_paths_length(tmp_path, capsys):
    import json

    import numpy as np

    assert main(["plan", MAP1, "--planner", "boxes", "--time", "60", "--out", str(tmp_path / "p"), "--quiet"]) == 0
    P = np.loadtxt(tmp_path / "p" / "path.csv", delimiter=",", skiprows=1)
    assert main(["run", MAP1, "--path", str(tmp_path / "p" / "path.csv"), "--out", str(tmp_path / "r")]) == 0
    run = json.loads((tmp_path / "r" / "run.json").read_text())
    assert run["path_length"] == pytest.approx(float(np.sum(np.linalg.norm(np.diff(P, axis=0), axis=1))), abs=1e-9)


@pytest.mark.parametrize("command", ["plan", "traj", "fly", "run"])
def test_quiet_still_says_why_an_exit_1_happened(tmp_path, capsys, command):
    import json

    w = tmp_path / "wall.txt"
    w.write_text("boundary 0 0 0 10 10 10\nblock 5 0 0 6 10 10\nstart 1 1 1\ngoal 9 9 9\n")
    out = tmp_path / "o"
    assert main([command, str(w), "--quiet", "--out", str(out)]) == 1
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert cap.out == "" and len(lines) == 1 and lines[0].startswith("quadplan: FAILED: infeasible")
    if command in ("fly", "run"):
        run = json.loads((out / "run.json").read_text())
        assert run["ok"] is False and run["failed_stage"] == "plan" and run["error"].startswith("infeasible")


def test_workers_are_capped_at_the_machines_cores(tmp_path, capsys):
    from quadplan.bench.executors import usable_cores
    from quadplan.bench.sweep import bench

    c = bench(_sweep37(tmp_path, runs=2), tmp_path / "w.db", workers=1000)
    assert c["done"] == 2
    assert f"--workers 1000: this machine runs {usable_cores()} at once" in capsys.readouterr().err


def test_a_locked_database_is_said_at_once(tmp_path, capsys, monkeypatch):
    import sqlite3

    from quadplan.bench import store

    db = tmp_path / "l.db"
    f = _sweep37(tmp_path)
    assert main(["bench", str(f), "--db", str(db), "--quiet"]) == 0
    monkeypatch.setattr(store, "LOCK_WAIT", 1.0)
    holder = sqlite3.connect(db, isolation_level=None)
    holder.execute("BEGIN EXCLUSIVE")
    try:
        rc = main(["bench", str(f), "--db", str(db), "--resume", "--quiet"])
    finally:
        holder.execute("ROLLBACK")
        holder.close()
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and err[0].startswith(f"note: {db} is locked by another process")
    assert err[-1].startswith("quadplan: error:") and "locked by another process" in err[-1]


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_a_sweep_started_in_the_background_stops_on_a_signal(tmp_path, sig):
    """`quadplan bench ... &` from a script starts with SIGINT ignored (Ctrl-C did nothing, SIGTERM killed it
    without a word and left claims): the sweep stops, drops its claims and prints how to resume."""
    import signal
    import sqlite3
    import subprocess
    import sys
    import time

    f = _sweep37(tmp_path, runs=400, planner="RRTConnect", budget="iterations = 100000\ntime_limit = 30")
    db = tmp_path / "s.db"
    p = subprocess.Popen([sys.executable, "-m", "quadplan.cli", "bench", str(f), "--db", str(db), "--workers", "2",
                          "--quiet"], stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:  # until a run is stored (the sweep is under way)
            time.sleep(0.5)
            try:
                c = sqlite3.connect(db)
                n = c.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
                c.close()
            except sqlite3.Error:
                n = 0
            if n:
                break
        assert p.poll() is None, "the sweep ended before it could be interrupted"
        p.send_signal(getattr(signal, sig))
        err = p.communicate(timeout=60)[1]  # a guard: it stops at once
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == (130 if sig == "SIGINT" else 143), err
    assert "--resume` finishes the sweep" in err and "Traceback" not in err
    c = sqlite3.connect(db)
    assert c.execute("SELECT COUNT(*) FROM quadplan_claims").fetchone()[0] == 0
    assert c.execute("SELECT COUNT(*) FROM runs").fetchone()[0] < 400
    c.close()


def test_the_api_raises_config_error_a_value_error_with_the_loaders_messages():
    from quadplan import FlightSettings, fly, load, run
    from quadplan.errors import ConfigError
    from quadplan.trajectory import Trajectory

    t = Trajectory([1.0], [[[0, 0, 0]] * 8], "bernstein", [[5, 5, 1]])
    from quadplan import load_scenario, load_world, plan

    for call, needle in ((lambda: fly(t, world="map1"), "fly(world=...): a World"),
                         (lambda: plan("map1"), "plan(world): a World"),
                         (lambda: load_world(3), "load_world: a world file's path"),
                         (lambda: load_scenario(None), "load_scenario: a scenario file's path"),
                         (lambda: run("maps/map1.txt"), "run(scenario): a Scenario"),
                         (lambda: FlightSettings(dtt=0.001), "dtt: unknown key; did you mean 'dt'?")):
        with pytest.raises(ConfigError, match=re_escape(needle)) as e:
            call()
        assert isinstance(e.value, ValueError) and "\n" not in str(e.value)
    with pytest.raises(ConfigError) as loaded:
        load(FlightSettings, {"dtt": 0.001})
    with pytest.raises(ConfigError) as built:
        FlightSettings(dtt=0.001)
    assert str(loaded.value).split(": ", 1)[1] == str(built.value).split(": ", 1)[1]  # the same words


def re_escape(text: str) -> str:
    import re

    return re.escape(text)
