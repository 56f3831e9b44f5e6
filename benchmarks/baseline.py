"""Another revision's quadplan in this process, for before / after tables whose ratios hold whatever the load."""

from __future__ import annotations

import importlib
import io
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def load_baseline(rev: str):
    """The quadplan package of git revision rev, importable as `quadplan_base` (its imports are relative); a bad
    revision exits with git's one-line message."""
    tmp = Path(tempfile.mkdtemp(prefix="quadplan-base-"))
    got = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "quadplan"], capture_output=True)
    if got.returncode:
        sys.exit(f"baseline {rev!r}: {got.stderr.decode().strip()}")
    with tarfile.open(fileobj=io.BytesIO(got.stdout)) as tar:
        tar.extractall(tmp, filter="data")
    (tmp / "quadplan").rename(tmp / "quadplan_base")
    sys.path.insert(0, str(tmp))
    return importlib.import_module("quadplan_base")
