"""Keep numba's on-disk cache honest across modules.

numba invalidates a cached function when *its own* file changes, not when a compiled function it calls from
another file does. simulate._run inlines the dynamics and controller kernels, so after an edit of
dynamics.py or controllers.py its cache would keep the old code. drop_stale() deletes simulate's cache
entries when either file is newer than them; it runs once when quadplan.flight is imported.
"""

from __future__ import annotations

from pathlib import Path

HERE = Path(__file__).resolve().parent
DEPENDENCIES = ("dynamics.py", "controllers.py", "vehicle.py")


def drop_stale(module: str = "simulate") -> int:
    """Delete cached compilations of `module` older than any file it inlines; returns how many."""
    cache = HERE / "__pycache__"
    if not cache.is_dir():
        return 0
    newest = max((HERE / d).stat().st_mtime for d in DEPENDENCIES)
    removed = 0
    for f in cache.glob(f"{module}.*.nb[ic]"):
        try:
            if f.stat().st_mtime < newest:
                f.unlink()
                removed += 1
        except OSError:
            pass
    return removed
