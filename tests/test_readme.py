"""The worked examples of the README and the documentation pages run as written (from a directory holding the
shipped maps; the Slurm recipe needs a Slurm cluster and is not run)."""

from __future__ import annotations

import os
import re
import subprocess
import sys

from conftest import MAPS, ROOT

# the README, then every page of the documentation (each page's commands in its order)
PAGES = ("README.md", *sorted(str(p.relative_to(ROOT)) for p in (ROOT / "docs").rglob("*.md")))


def _unique(items):
    """items in order, each once (the tutorial repeats the README's example)."""
    return list(dict.fromkeys(items))


def test_the_readme_python_example_runs(tmp_path):
    text = "\n".join((ROOT / page).read_text() for page in PAGES)
    blocks = _unique(b for b in re.findall(r"```python\n(.*?)```", text, re.S) if "from quadplan import" in b)
    assert blocks, "the README has a Python example"
    assert any("from quadplan import" in b for b in re.findall(r"```python\n(.*?)```",
                                                                (ROOT / "README.md").read_text(), re.S))
    (tmp_path / "maps").symlink_to(MAPS)
    env = {**os.environ, "MPLBACKEND": "Agg"}
    for code in blocks:
        r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, env=env)
        assert r.returncode == 0, r.stderr[-3000:]
    assert (tmp_path / "tree.png").stat().st_size > 10_000


def _readme_commands() -> list[str]:
    """Every `quadplan ...` line of the indented command blocks of the README and the documentation's pages,
    comments stripped, each once."""
    out = []
    for page in PAGES:
        for line in (ROOT / page).read_text().splitlines():
            if line.startswith("    quadplan "):
                out.append(line.strip().split("  #")[0].strip())
    return _unique(out)


def test_every_readme_command_runs_as_written(tmp_path):
    """The README's and the documentation's commands, run in order as a user would type them (from a directory
    holding the maps and the benchmarks folder), each exits 0; the one sweep that takes an hour runs as the small
    ready sweep instead (the only change), so its --resume, report and export lines run on a real database."""
    import shutil

    cmds = _readme_commands()
    assert len(cmds) >= 15 and any(c.startswith("quadplan bench") for c in cmds)
    (tmp_path / "maps").symlink_to(MAPS)
    (tmp_path / "benchmarks").symlink_to(ROOT / "benchmarks")
    exe = shutil.which("quadplan", path=os.path.dirname(sys.executable))
    env = {**os.environ, "MPLBACKEND": "Agg"}
    for cmd in cmds:
        args = cmd.split()[1:]
        args = [a.replace("planners-vs-maps.toml", "small.toml") for a in args]
        r = subprocess.run([exe, *args], cwd=tmp_path, capture_output=True, text=True, env=env, timeout=900)
        assert r.returncode == 0, f"{cmd}: exit {r.returncode}\n{r.stdout[-1500:]}\n{r.stderr[-1500:]}"
    assert (tmp_path / "out" / "report" / "report.html").is_file()
    assert (tmp_path / "out" / "run" / "run.json").is_file()
