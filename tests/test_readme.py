"""The README's worked Python example runs as written (from a directory holding the shipped maps; the Slurm
recipe needs a Slurm cluster and is not run)."""

from __future__ import annotations

import os
import re
import subprocess
import sys

from conftest import MAPS, ROOT


def test_the_readme_python_example_runs(tmp_path):
    text = (ROOT / "README.md").read_text()
    blocks = [b for b in re.findall(r"```python\n(.*?)```", text, re.S) if "from quadplan import" in b]
    assert blocks, "the README has a Python example"
    (tmp_path / "maps").symlink_to(MAPS)
    env = {**os.environ, "MPLBACKEND": "Agg"}
    for code in blocks:
        r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, env=env)
        assert r.returncode == 0, r.stderr[-3000:]
    assert (tmp_path / "tree.png").stat().st_size > 10_000
