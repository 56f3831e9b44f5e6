"""The `quadplan maps` commands: output, conversion, and one-line errors with exit status 2."""

import json
import subprocess
import sys

import pytest
from conftest import MAPS

from quadplan.cli import main
from quadplan.world import load_world


def run(capsys, *argv):
    rc = main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_maps_list(capsys):
    rc, out, _ = run(capsys, "maps", "list")
    assert rc == 0
    for name in ("map1.txt", "map2.txt", "map3.txt", "map4.txt", "forest.txt", "window.txt", "city.json"):
        assert name in out


def test_every_shipped_map_passes_check(capsys):
    files = [str(p) for p in sorted(MAPS.glob("*.txt")) + sorted(MAPS.glob("*.json"))]
    rc, out, err = run(capsys, "maps", "check", *files, "--json")
    assert rc == 0, err
    reports = json.loads(out)
    assert len(reports) == len(files)
    for rep in reports:
        assert "start" in rep and "goal" in rep
    by = {r["file"].split("/")[-1]: r for r in reports}
    assert by["map3.txt"]["start"]["repaired"] and not by["map1.txt"]["start"]["repaired"]


def test_check_with_other_robot_and_margin(capsys):
    rc, out, _ = run(capsys, "maps", "check", str(MAPS / "map2.txt"), "--robot", "0.2,0.2,0.1", "--margin", "0.1")
    assert rc == 0
    assert "repaired to (0.200, 20.000, 2.000)" in out


def test_convert_json_text_json_identical(tmp_path, capsys):
    a, b = tmp_path / "c.txt", tmp_path / "c.json"
    assert run(capsys, "maps", "convert", str(MAPS / "city.json"), str(a))[0] == 0
    assert run(capsys, "maps", "convert", str(a), str(b))[0] == 0
    assert b.read_text() == (MAPS / "city.json").read_text()
    assert load_world(b).same_as(load_world(MAPS / "city.json"))


@pytest.mark.parametrize("text,needle", [
    ("boundary 0 0 0 10 10 10\nblock 1 1 1 2 2\n", "bad.txt:2: 'block' takes 6 numbers"),
    ("boundary 0 0 0 10 10 10\nblock 1 1 1 2 2 2 0 0 nan\n", "bad.txt:2:"),
    ("block 1 1 1 2 2 2\n", "bad.txt: no 'boundary"),
])
def test_bad_world_one_line_exit_2(tmp_path, capsys, text, needle):
    f = tmp_path / "bad.txt"
    f.write_text(text)
    rc, out, err = run(capsys, "maps", "check", str(f))
    assert rc == 2
    assert needle in err and err.count("\n") == 1 and "Traceback" not in err


def test_bad_query_and_options(capsys):
    m = str(MAPS / "map1.txt")
    rc, _, err = run(capsys, "maps", "check", m, "--start", "5,2.2,0.5", "--goal", "5,-3,3.5")
    assert rc == 2 and "overlaps obstacle 0" in err
    rc, _, err = run(capsys, "maps", "check", m, "--start", "5,2", "--goal", "5,-3,3.5")
    assert rc == 2 and "--start '5,2': expected three numbers" in err
    rc, _, err = run(capsys, "maps", "check", m, "--margin", "-1")
    assert rc == 2 and "--margin" in err


def test_convert_refuses_to_overwrite_input(tmp_path, capsys):
    f = tmp_path / "m.txt"
    f.write_text((MAPS / "map1.txt").read_text())
    before = f.read_text()
    rc, _, err = run(capsys, "maps", "convert", str(f), str(f))
    assert rc == 2 and "overwrite" in err and f.read_text() == before


def test_console_script_no_traceback(tmp_path):
    f = tmp_path / "empty.txt"
    f.write_text("")
    p = subprocess.run([sys.executable, "-m", "quadplan.cli", "maps", "check", str(f)], capture_output=True,
                       text=True)
    assert p.returncode == 2
    assert p.stderr.strip() == f"quadplan: error: {f}: the file is empty; a world needs at least a 'boundary' line"


def test_version_and_shipped_maps_by_name_from_any_directory(tmp_path):
    from pathlib import Path

    from quadplan import __version__

    def cli(*a):
        return subprocess.run([sys.executable, "-m", "quadplan.cli", *a], capture_output=True, text=True,
                              cwd=tmp_path)

    r = cli("--version")
    assert r.returncode == 0 and r.stdout.strip() == f"quadplan {__version__}"
    r = cli("maps", "check", "map1", "city.json", "--json")  # no maps/ here: the shipped ones, by name
    assert r.returncode == 0, r.stderr
    reps = json.loads(r.stdout)
    assert [Path(x["file"]).name for x in reps] == ["map1.txt", "city.json"] and reps[0]["boxes"] == 8
    r = cli("plan", "map4", "--time", "600", "--iterations", "500", "--seed", "1", "--json")
    assert r.returncode == 0 and json.loads(r.stdout)["solved"], r.stderr
    r = cli("maps", "check", "no-such-map")
    assert r.returncode == 2 and "no-such-map: no such file" in r.stderr
