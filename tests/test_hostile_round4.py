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
