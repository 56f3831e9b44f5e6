"""Defects the fourth hostile-input audit (benchmarks/hostile.py) found, each as the command a user typed: the
exit status, the one line it prints, and the files it leaves (strict JSON, nothing written on a refusal).

Cases run `quadplan.cli.main` in this process, so a traceback fails the test."""

from __future__ import annotations

import json

import pytest

from quadplan.cli import main

WALL = "boundary 0 0 0 10 10 5\nblock 4 0 0 5 7 5\nstart 1 1 1\ngoal 9 1 1\n"
CLOSED = WALL + "block 4 0 0 5 10 5\n"  # the wall now spans the world: start and goal are apart


def _strict(text: str):
    def bad(constant):
        raise ValueError(f"{constant} is not JSON")

    return json.loads(text, parse_constant=bad)


def _one_error_line(err: str) -> str:
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("quadplan: error: "), err
    return lines[0]


def test_an_infeasible_plan_writes_strict_json(tmp_path, capsys):
    """plan.json of an infeasible plan (its length and cost are NaN inside) is strict JSON: null, never NaN."""
    (tmp_path / "w.txt").write_text(CLOSED)
    rc = main(["plan", str(tmp_path / "w.txt"), "--planner", "boxes", "--time", "5", "--out", str(tmp_path / "o")])
    assert rc == 1
    data = _strict((tmp_path / "o" / "plan.json").read_text())
    assert data["status"] == "infeasible"
    assert data["cost"] is None  # NaN inside: no path, no cost
    assert "FAILED" in capsys.readouterr().out


def test_json_summary_of_an_infeasible_plan_is_strict(tmp_path, capsys):
    (tmp_path / "w.txt").write_text(CLOSED)
    rc = main(["plan", str(tmp_path / "w.txt"), "--planner", "boxes", "--time", "5", "--json"])
    assert rc == 1
    out = capsys.readouterr().out
    data = _strict(out[: out.rindex("}") + 1])
    assert data["status"] == "infeasible"


SWEEP = '[sweep]\nname = "h"\nmaps = ["w.txt"]\nruns = 1\ntime_limit = 0.5\nstages = ["plan"]\n'


@pytest.mark.parametrize("text, words", [
    ("planners = 5\n" + SWEEP, ["planners must be a list", "not 5"]),
    (SWEEP + '[[planners]]\nname = "RRTstar"\nparams = [1, 2]\n', ["planner RRTstar", "'params' must be a table",
                                                                    "[1, 2]"]),
    (SWEEP + '[[planners]]\nname = "RRTstar"\ngrid = 3\n', ["planner RRTstar", "'grid' must be a table", "not 3"]),
])
def test_sweep_planners_of_the_wrong_shape_are_one_line(text, words, tmp_path, capsys):
    """planners = 5 and params = [1, 2] were TypeError tracebacks; now one line naming the file and the key, exit
    2, and no database."""
    (tmp_path / "w.txt").write_text(WALL)
    (tmp_path / "s.toml").write_text(text)
    db = tmp_path / "b.db"
    assert main(["bench", str(tmp_path / "s.toml"), "--db", str(db), "--dry-run"]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert "s.toml" in line and all(w in line for w in words), line
    assert not db.exists()


@pytest.mark.parametrize("header", ["a,b,c", "y,x,z", "1,1,1"])
def test_a_path_csv_without_its_header_is_refused(header, tmp_path, capsys):
    """A path.csv whose first line is not x,y,z lost its first row (taken as the header) or its axes silently;
    now refused at line 1, exit 2, nothing written."""
    (tmp_path / "w.txt").write_text(WALL)
    (tmp_path / "p.csv").write_text(f"{header}\n1,1,1\n3.7,7.3,1\n5.3,7.3,1\n9,1,1\n")
    out = tmp_path / "o"
    assert main(["traj", str(tmp_path / "w.txt"), "--path", str(tmp_path / "p.csv"), "--out", str(out)]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert "p.csv:1" in line and repr(header) in line and "x,y,z" in line
    assert not out.exists()


def test_raw_path_csv_with_orientations_reads_back(tmp_path):
    """raw_path.csv of an SE3 plan (x,y,z,qw,qx,qy,qz) still reads as its x,y,z."""
    from quadplan.planning.files import read_path_csv

    (tmp_path / "r.csv").write_text("x,y,z,qw,qx,qy,qz\n1,2,3,1,0,0,0\n4,5,6,1,0,0,0\n")
    assert read_path_csv(tmp_path / "r.csv").tolist() == [[1, 2, 3], [4, 5, 6]]


def _flown_files(tmp_path):
    """A real run's files: `quadplan traj` on the wall world with the boxes planner."""
    (tmp_path / "w.txt").write_text(WALL)
    assert main(["traj", str(tmp_path / "w.txt"), "--planner", "boxes", "--time", "5", "--quiet",
                 "--out", str(tmp_path / "run")]) == 0
    return json.loads((tmp_path / "run" / "trajectory.json").read_text())


@pytest.mark.parametrize("value, shown", [("1", '"1"'), (True, "true"), (None, "null")])
def test_a_trajectory_with_a_non_number_is_refused(value, shown, tmp_path, capsys):
    """A coefficient "1" or true in an edited trajectory.json was flown as 1.0 (numpy's conversion); now refused
    naming the entry, exit 2, nothing written."""
    data = _flown_files(tmp_path)
    data["coefficients"][2][3][1] = value
    (tmp_path / "t.json").write_text(json.dumps(data))
    capsys.readouterr()
    out = tmp_path / "o"
    assert main(["fly", str(tmp_path / "w.txt"), "--trajectory", str(tmp_path / "t.json"), "--out", str(out)]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert f"coefficients[2][3][1] = {shown}" in line and "t.json" in line
    assert not out.exists()


@pytest.mark.parametrize("text, words", [
    ("[" * 100_000 + "]" * 100_000, ["nested too deeply"]),
    ('{"order": 7' + "0" * 5000 + "}", ["invalid JSON", "4300"]),
    ("{", ["t.json:1: invalid JSON"]),
])
def test_a_trajectory_json_the_parser_cannot_take_is_one_line(text, words, tmp_path, capsys):
    """trajectory.json nested 100,000 deep or with a 5,000-digit integer was a RecursionError / ValueError
    traceback; now one line naming the file, exit 2, for fly --trajectory and traj --durations alike."""
    (tmp_path / "w.txt").write_text(WALL)
    (tmp_path / "t.json").write_text(text)
    for argv in (["fly", str(tmp_path / "w.txt"), "--trajectory", str(tmp_path / "t.json")],
                 ["traj", str(tmp_path / "w.txt"), "--planner", "boxes", "--durations", str(tmp_path / "t.json")]):
        assert main([*argv, "--out", str(tmp_path / "o")]) == 2
        line = _one_error_line(capsys.readouterr().err)
        assert "t.json" in line and all(w in line for w in words), line
        assert not (tmp_path / "o").exists()


def test_export_to_a_name_too_long_is_one_line(tmp_path, capsys):
    """export --out with a 300-character name was an ENAMETOOLONG traceback; now refused before the database is
    read."""
    name = str(tmp_path / ("x" * 300))
    assert main(["export", str(tmp_path / "nope.db"), "--out", name]) == 2
    assert "longer than 255 bytes" in _one_error_line(capsys.readouterr().err)


def _small_world():
    import numpy as np

    import quadplan as qp

    return qp.World(np.zeros(3), np.array([10.0, 10.0, 5.0]), np.array([[4.0, 0.0, 0.0]]),
                    np.array([[5.0, 7.0, 5.0]]), np.full((1, 3), 0.5))


@pytest.mark.parametrize("call, words", [
    (lambda qp, W: qp.plan(W, qp.Robot(), "q"), ["plan(query=...)", "str 'q'"]),
    (lambda qp, W: qp.plan(W, qp.Robot(), ((1, 1, 1), (9, 1, 1))), ["plan(query=...)", "tuple"]),
    (lambda qp, W: qp.check_query("map1", qp.Robot()), ["check_query(world)", "str 'map1'"]),
    (lambda qp, W: qp.save_world(5, "x.txt"), ["save_world(world)", "int 5"]),
    (lambda qp, W: qp.Trajectory.load(5), ["trajectory.json's path", "int 5"]),
    (lambda qp, W: __import__("quadplan.results").results.load(5), ["results.load(db)", "int 5"]),
    (lambda qp, W: qp.World(W.bounds_lo, W.bounds_hi, W.lo, W.hi[:0], W.colors), ["shape (n, 3)", "(1, 3), (0, 3)"]),
])
def test_api_calls_of_the_wrong_type_raise_config_errors(call, words):
    """These were AttributeErrors / TypeErrors / a plain ValueError from deep inside; now a ConfigError (a
    ValueError) naming the argument and what it got."""
    import quadplan as qp
    from quadplan.errors import ConfigError

    with pytest.raises(ConfigError) as e:
        call(qp, _small_world())
    assert all(w in str(e.value) for w in words), str(e.value)
    assert "\n" not in str(e.value)


@pytest.mark.parametrize("kw, words", [({"controller": 5}, ["fly(controller=...)", "int 5"]),
                                       ({"gains": 5}, ["fly(gains=...)", "int 5"]),
                                       ({"vehicle": 5.0}, ["fly(vehicle=...)", "float 5.0"])])
def test_fly_refuses_parts_of_the_wrong_type(kw, words):
    """fly(controller=5) flew the default controller without a word, fly(gains=5) was an AttributeError."""
    import numpy as np

    import quadplan as qp
    from quadplan.errors import ConfigError
    from quadplan.trajectory import Trajectory

    traj = Trajectory(np.array([1.0]), np.zeros((1, 8, 3)) + np.array([1.0, 1.0, 1.0]), "bernstein")
    with pytest.raises(ConfigError) as e:
        qp.fly(traj, **kw)
    assert all(w in str(e.value) for w in words), str(e.value)


def test_save_world_refuses_an_extension_it_does_not_write(tmp_path):
    """save_world(w, 'x.yaml') wrote the text format under a YAML name; maps convert refused it already."""
    import quadplan as qp
    from quadplan.errors import ConfigError

    with pytest.raises(ConfigError, match=r"x\.yaml: the extension picks the format: \.txt .* or \.json"):
        qp.save_world(_small_world(), tmp_path / "x.yaml")
    assert not (tmp_path / "x.yaml").exists()
