"""execute(): one RunSpec in its own interpreter, with a timeout. Used by every executor."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from dataclasses import asdict

from .config import RunSpec


def execute(spec: RunSpec) -> dict:
    """Run the spec in a child interpreter; a crash (signal, no result) or a hang (timeout) becomes a result
    with status 'crash' / 'timeout' so the sweep goes on. Returns {'key', 'result' or None, 'outcome', ...}."""
    payload = json.dumps(asdict(spec))
    t0 = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, "-m", "quadplan.bench.child"], input=payload, capture_output=True,
                           text=True, timeout=spec.timeout)
    except subprocess.TimeoutExpired:
        return {"key": spec.key, "outcome": "timeout", "result": None, "wall": time.perf_counter() - t0,
                "error": f"no result after {spec.timeout:g} s; the process was killed"}
    wall = time.perf_counter() - t0
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("{")]
    if p.returncode == 0 and lines:
        return {"key": spec.key, "outcome": "ok", "result": json.loads(lines[-1]), "wall": wall, "error": None}
    err = (p.stderr.strip().splitlines() or [""])[-1][:300]
    how = f"killed by signal {-p.returncode}" if p.returncode < 0 else f"exit status {p.returncode}"
    return {"key": spec.key, "outcome": "crash", "result": None, "wall": wall, "error": f"{how}: {err}"}
