"""The documentation site: `mkdocs build --strict` succeeds (the docs extra; `make test` installs it), its
generated settings reference lists every field of every settings dataclass with what the field's record
says, its command-line reference every option of the parser; the README is a front page whose links resolve."""

from __future__ import annotations

import dataclasses
import html
import importlib.util
import os
import re
import subprocess
import sys

import pytest
from conftest import ROOT

from quadplan.bench.config import RandomQueries, SweepSection
from quadplan.flight import FlightSettings
from quadplan.pipeline import QuerySettings, Scenario
from quadplan.planning.settings import PlanningSettings
from quadplan.reference import cli_rows, settings_markdown, settings_rows
from quadplan.trajectory import TrajectorySettings
from quadplan.trajectory.qp import QPSettings
from quadplan.world import Robot

# every settings dataclass a user writes, and the TOML table its fields live in (written out here, not walked)
SECTIONS = [(Scenario, ""), (Robot, "robot"), (QuerySettings, "query"), (PlanningSettings, "planning"),
            (TrajectorySettings, "trajectory"), (QPSettings, "trajectory.qp"), (FlightSettings, "flight"),
            (SweepSection, "sweep"), (RandomQueries, "sweep.queries")]
NESTED = {("", "robot"), ("", "query"), ("", "planning"), ("", "trajectory"), ("", "flight"),
          ("trajectory", "qp")}  # fields that are sections of their own


def _expected_keys() -> list[str]:
    keys = []
    for cls, prefix in SECTIONS:
        for f in dataclasses.fields(cls):
            if f.init and (prefix, f.name) not in NESTED:
                keys.append(f"{prefix}.{f.name}" if prefix else f.name)
    return keys


def test_the_settings_rows_are_every_field_once():
    keys = [r.key for r in settings_rows()]
    assert sorted(keys) == sorted(_expected_keys())
    assert len(keys) == len(set(keys))


def test_settings_rows_say_what_the_annotations_and_flags_say():
    rows = {r.key: r for r in settings_rows()}
    dt = rows["flight.dt"]  # Annotated[float, Ge(1e-5), Le(0.05)] = 1e-3, --dt, a [grid] axis
    assert (dt.unit, dt.range, dt.default, dt.flag, dt.sweep) == ("s", "1e-05..0.05", "0.001", "--dt",
                                                                  "[grid] flight.dt")
    deg = rows["trajectory.qp.degree"]
    assert (deg.range, deg.default, deg.flag, deg.sweep) == ("1..20", "7", "--order", "[trajectory] orders")
    mn = rows["trajectory.qp.minimize"]
    assert mn.default == "snap" and "crackle" in mn.range
    assert rows["trajectory.vmax"].unit == "m/s" and rows["trajectory.amax"].unit == "m/s^2"
    assert rows["planning.time_limit"].unit == "s" and rows["planning.time_limit"].sweep == "[sweep] time_limit"
    assert rows["planning.planner"].default == "RRTstar"
    assert rows["robot.margin"].default == "0.25" and rows["robot.margin"].flag == "--margin"
    assert rows["world"].default == "required"
    assert rows["stages"].default == "[plan, trajectory, flight]"
    assert rows["sweep.runs"].range == "1..100,000" and rows["sweep.runs"].sweep == "[sweep] runs"
    solver = rows["trajectory.solver"].range
    assert solver.startswith("one of ") and "clarabel-direct" in solver
    # every field is explained, and every flag named is one the parser has
    assert [r.key for r in rows.values() if not r.help] == []
    options = {o for r in cli_rows() for o in r.names.split(", ")}
    assert {r.flag for r in rows.values() if r.flag} <= options


def test_the_settings_page_has_a_row_per_field():
    text = settings_markdown()
    for key in _expected_keys():
        assert re.search(rf"^\| `{re.escape(key)}` \|", text, re.M), key


def test_the_cli_rows_are_every_option_of_every_command():
    from quadplan.cli.main import build_parser

    parser = build_parser()
    stages = parser._subparsers._group_actions[0].choices
    got = {(r.command, o) for r in cli_rows() for o in r.names.split(", ")}
    for name in ("plan", "traj", "fly", "run", "bench", "report", "export"):
        for a in stages[name]._actions:
            for o in a.option_strings:
                if o not in ("-h", "--help"):
                    assert (f"quadplan {name}", o) in got, (name, o)


def test_the_readme_is_a_front_page_whose_links_resolve():
    text = (ROOT / "README.md").read_text()
    assert len(text) <= 15_000
    blocks = re.findall(r"^    make \w+", text, re.M)
    assert blocks[:2] == ["    make demo", "    make test"] and len(blocks) == 2
    links = re.findall(r"\]\(([^)#]+)\)", text)
    assert any(link.startswith("docs/") for link in links)
    for link in links:
        if not re.match(r"https?://", link):
            assert (ROOT / link).is_file(), link


def _docs_extra() -> bool:
    return all(importlib.util.find_spec(m) is not None for m in ("mkdocs", "material", "mkdocstrings_handlers"))


@pytest.mark.skipif(not _docs_extra(), reason="the docs extra is not installed (pip install -e '.[docs]')")
def test_the_site_builds_strictly_with_the_generated_references(tmp_path):
    site = tmp_path / "site"
    r = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)], cwd=ROOT,
                       capture_output=True, text=True, timeout=600, env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    page = html.unescape((site / "reference" / "settings" / "index.html").read_text())
    for key in _expected_keys():
        assert f"<code>{key}</code>" in page, key
    cli = html.unescape((site / "reference" / "cli" / "index.html").read_text())
    assert "<code>--time-allocation</code>" in cli and "<code>quadplan bench</code>" in cli
    api = (site / "api" / "world" / "index.html").read_text()
    assert "quadplan.world.freespace" in api and "free_space" in api  # mkdocstrings rendered the docstrings
    for page in ("tutorial", "design", "benchmarks", "notes/measurements"):
        assert (site / page / "index.html").is_file(), page
