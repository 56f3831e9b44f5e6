"""One record per settings field (quadplan.schema.setting/records): the CLI's options, the sweep's axes, the
database columns and the report are generated from the records, so adding a setting is one field (the last test
adds one to a copy of the package and finds it everywhere)."""

from __future__ import annotations

import json
import os
import shutil
import sqlite3
import subprocess
import sys
from dataclasses import asdict, fields

from conftest import MAPS, ROOT

from quadplan.bench.store import connect, flight_columns, traj_columns
from quadplan.bench.variant import TrajVariant, variant_settings
from quadplan.cli.args import flags, scenario_from_args
from quadplan.cli.main import build_parser
from quadplan.flight import FlightSettings
from quadplan.pipeline import Scenario
from quadplan.reference import settings_rows
from quadplan.schema import load, records
from quadplan.trajectory import TrajectorySettings

# the 14 stage settings that had no CLI option before the records (issue 36), with a value to give each
NEW_FLAGS = {
    "trajectory.qp.samples": ("--samples", "30", 30), "trajectory.qp.end_derivatives": ("--end-derivatives", "2", 2),
    "trajectory.qp.limits": ("--limits", "axis", "axis"),
    "trajectory.scale_to_limits": ("--no-scale-to-limits", None, False),
    "trajectory.corridor_grow": ("--corridor-grow", "1.5", 1.5),
    "trajectory.check_samples": ("--check-samples", "200", 200), "trajectory.recover": ("--no-recover", None, False),
    "trajectory.min_time_ratio": ("--min-time-ratio", "0.3", 0.3), "flight.hover_time": ("--hover-time", "2", 2.0),
    "flight.goal_position": ("--goal-position", "0.1", 0.1), "flight.goal_speed": ("--goal-speed", "0.2", 0.2),
    "flight.goal_rate": ("--goal-rate", "0.3", 0.3), "flight.max_speed": ("--max-speed", "20", 20.0),
    "flight.max_rate": ("--max-rate", "40", 40.0),
}


def _get(obj, key: str):
    for k in key.split("."):
        obj = getattr(obj, k)
    return obj


def _scenario(*argv):
    args = build_parser().parse_args(["fly", str(MAPS / "map1.txt"), *argv])
    return scenario_from_args(args, None)


def test_every_stage_setting_has_an_option_and_it_sets_that_setting():
    """Every planning, trajectory and flight setting has a flag, save the two --qp-limits sets and --tree (which
    also chooses the files); each of the 14 new ones parses into its field."""
    missing = [r.key for r in records(Scenario) if r.path[0] in ("planning", "trajectory", "flight")
               and (r.flag is None or r.manual)]
    assert missing == ["planning.tree", "trajectory.qp.vmax", "trajectory.qp.amax"]
    argv = [a for flag, text, _ in NEW_FLAGS.values() for a in (flag, *([text] if text else []))]
    s = _scenario(*argv)
    for key, (_, _, want) in NEW_FLAGS.items():
        assert _get(s, key) == want, key
    assert _get(_scenario(), "trajectory.recover") is True  # options not given leave the defaults


def test_options_are_unique_and_the_old_spellings_still_work():
    dests = [r.dest for r in records(Scenario) if r.flag]
    assert len(dests) == len(set(dests))
    s = _scenario("--order", "5", "--minimize", "jerk", "--continuity", "2", "--time", "3", "--iterations", "50",
                  "--refine-times", "--time-allocation", "scaled", "--max-pieces", "none", "--margin", "0.2",
                  "--solver", "osqp", "--vehicle", "tello", "--dt", "0.0005", "--corridor", "none")
    t = s.trajectory
    assert (t.qp.degree, t.qp.minimize, t.qp.continuity, t.qp.corridor) == (5, 3, 2, "none")
    assert (t.refine_times, t.time_allocation, t.max_pieces, t.solver) == (True, "scaled", None, "osqp")
    assert (s.planning.time_limit, s.planning.iterations, s.robot.margin, s.flight.dt) == (3.0, 50, 0.2, 0.0005)
    # the dests the CLI had before the records, each setting the same key
    old = {"clip": ("clip",), "time": ("planning", "time_limit"), "order": ("trajectory", "qp", "degree"),
           "max_pieces": ("trajectory", "max_pieces"), "dt": ("flight", "dt"), "gains": ("flight", "gains")}
    assert all(flags()[k] == v for k, v in old.items())


def test_a_bad_value_is_refused_in_one_line_naming_the_option():
    r = subprocess.run([sys.executable, "-m", "quadplan.cli", "traj", "map1", "--check-samples", "3"],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "--check-samples" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr


def test_the_sweep_axes_and_variants_are_the_records():
    """TrajVariant's fields are the trajectory settings with a [trajectory] axis, under the columns they had;
    variant_settings is its inverse (the stored settings are the variant's)."""
    assert [f.name for f in fields(TrajVariant)] == ["degree", "minimize", "continuity", "corridor", "solver",
                                                     "time_allocation", "time_weight", "settings"]
    v = TrajVariant(degree=5, minimize="jerk", continuity=2, corridor="none", solver="osqp",
                    time_allocation="scaled", time_weight=None)
    ts = load(TrajectorySettings, variant_settings(asdict(v), 1.5, 1.8))
    assert (ts.qp.degree, ts.qp.minimize, ts.qp.continuity, ts.qp.corridor, ts.solver, ts.time_allocation) == \
        (5, 3, 2, "none", "osqp", "scaled")
    assert (ts.vmax, ts.amax, ts.time_weight) == (1.5, 1.8, TrajectorySettings().time_weight)
    assert v.label() == "deg5 jerk C2 none osqp scaled"


def test_columns_are_one_per_setting_and_an_old_database_gains_them(tmp_path):
    """The trajectories and flights tables have a column per setting of their stage (the old names kept), and a
    database written before them gains the new columns with its rows kept."""
    tcols = [n for n, _ in traj_columns()]
    assert len(tcols) == len(set(tcols)) and {"degree", "minimize", "solver", "qp_samples", "recover"} <= set(tcols)
    assert all(r.column in tcols for r in records(TrajectorySettings))
    fcols = [n for n, _ in flight_columns()]
    assert all(r.column in fcols for r in records(FlightSettings)) and "hover_time" in fcols
    db = tmp_path / "old.db"
    with connect(db):
        pass
    conn = sqlite3.connect(db)  # as an older quadplan left it: no qp_samples, no hover_time
    conn.execute("ALTER TABLE trajectories DROP COLUMN qp_samples")
    conn.execute("ALTER TABLE flights DROP COLUMN hover_time")
    conn.execute("INSERT INTO trajectories (runid, degree, status) VALUES (1, 7, 'optimal')")
    conn.commit()
    conn.close()
    with connect(db):
        pass
    conn = sqlite3.connect(db)
    have = {r[1] for r in conn.execute("PRAGMA table_info(trajectories)")}
    assert "qp_samples" in have and "hover_time" in {r[1] for r in conn.execute("PRAGMA table_info(flights)")}
    assert conn.execute("SELECT degree, status, qp_samples FROM trajectories").fetchall() == [(7, "optimal", None)]
    conn.close()


def test_the_settings_reference_has_every_field():
    ref = {r.key: r for r in settings_rows() if r.file == "scenario"}
    assert set(ref) == {r.key for r in records(Scenario)}
    assert all(e.help for e in ref.values())
    d = ref["trajectory.qp.degree"]
    assert (d.flag, d.sweep, d.range, d.default, d.column) == \
        ("--order", "[trajectory] orders", "1..20", "7", "trajectories.degree")
    assert ref["trajectory.qp.minimize"].default == "snap"
    assert ref["flight.hover_time"].unit == "s" and ref["flight.hover_time"].column == "flights.hover_time"
    assert ref["trajectory.qp.samples"].sweep == "[grid] trajectory.qp.samples"
    assert ref["planning.seed"].column == ""


NEW_FIELD = '''    knob: Annotated[int, Strict, Ge(1), Le(9)] = setting(3, help="a knob added by a test", unit="")
'''

SWEEP = """
[sweep]
maps = ["{map}"]
iterations = 400
seed = 1
stages = ["plan", "trajectory"]
[grid]
"trajectory.knob" = [2, 5]
"""


def test_a_new_setting_is_one_field(tmp_path):
    """One line added to TrajectorySettings (in a copy of the package) is an option in --help that parses into
    it, refused out of range with its name, a [grid] axis of a sweep, a column of the database and a key of the
    report's configurations."""
    pkg = tmp_path / "quadplan"
    shutil.copytree(ROOT / "quadplan", pkg, ignore=shutil.ignore_patterns("__pycache__"))
    src = pkg / "trajectory" / "optimise.py"
    text = src.read_text()
    anchor = "    bound_nodes: Annotated[int, Strict, Ge(0), Le(1_000_000)] = setting("
    assert text.count(anchor) == 1
    src.write_text(text.replace(anchor, NEW_FIELD + anchor))
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}

    def q(*args):
        return subprocess.run([sys.executable, "-m", "quadplan.cli", *map(str, args)], capture_output=True,
                              text=True, env=env, cwd=tmp_path)

    h = q("traj", "--help")
    assert h.returncode == 0 and "--knob KNOB" in h.stdout and "a knob added by a test (default 3; 1..9)" in \
        " ".join(h.stdout.split()), h.stdout
    bad = q("traj", "map1", "--knob", "12")
    assert bad.returncode == 2 and "--knob" in bad.stderr and "12" in bad.stderr, bad.stderr
    probe = subprocess.run([sys.executable, "-c", "import sys; from quadplan.cli.main import build_parser; "
                            "from quadplan.cli.args import scenario_from_args; "
                            "a = build_parser().parse_args(['traj', 'map1', '--knob', '7']); "
                            "print(scenario_from_args(a, None).trajectory.knob)"],
                           capture_output=True, text=True, env=env, cwd=tmp_path)
    assert probe.stdout.strip() == "7", probe.stderr
    f = tmp_path / "knob.toml"
    f.write_text(SWEEP.format(map=MAPS / "map1.txt"))
    db = tmp_path / "knob.db"
    b = q("bench", f, "--db", db, "--workers", "1", "--quiet")
    assert b.returncode == 0, b.stderr
    conn = sqlite3.connect(db)
    rows = conn.execute("SELECT knob, status, stage_settings FROM trajectories ORDER BY knob").fetchall()
    conn.close()
    assert [r[0] for r in rows] == [2, 5] and [json.loads(r[2])["knob"] for r in rows] == [2, 5]
    rep = q("report", db, "--out", tmp_path / "rep")
    assert rep.returncode == 0, rep.stderr
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "trajectory.knob=2" in md and "trajectory.knob=5" in md
