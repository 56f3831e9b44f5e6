"""Where numba keeps quadplan's compiled kernels: the user's cache directory, keyed by content.

numba's own locators write next to the source (`__pycache__` inside the package, which fails in a read-only
site-packages) and stamp each entry with its file's mtime, so a fresh clone recompiles everything (~11 s) and
an edit of a kernel that another file inlines (simulate._run inlines the dynamics and controller kernels) is
not seen. This locator serves only quadplan's own files and instead:

* puts the cache in ``$QUADPLAN_CACHE_DIR/numba`` (default: the platform's user cache directory,
  ``~/.cache/quadplan/numba`` on Linux), never in the package;
* names the directory by a hash of every kernel source file of quadplan together with the numba and Python
  versions, and uses that hash as the entries' source stamp: any edit of any kernel file gives a new
  directory (nothing is ever deleted), and two checkouts with the same sources share one compilation.

``NUMBA_CACHE_DIR`` set by the user wins (numba's own locator then serves, as documented by numba).
Registering is idempotent and affects no function outside this package.
"""

from __future__ import annotations

import hashlib
import os
import sys
import tempfile
from functools import lru_cache
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
KERNEL_FILES = ("world/geometry.py", "world/obb.py", "world/decompose.py", "flight/dynamics.py",
                "flight/controllers/common.py", "flight/controllers/px4_pid.py", "flight/controllers/se3.py",
                "flight/vehicle.py", "flight/simulate.py")


def cache_root() -> Path:
    """The directory quadplan's numba kernels are cached in (QUADPLAN_CACHE_DIR, else the user cache)."""
    base = os.environ.get("QUADPLAN_CACHE_DIR")
    if not base:
        from platformdirs import user_cache_dir

        base = user_cache_dir("quadplan", appauthor=False)
    return Path(base) / "numba"


@lru_cache(maxsize=1)
def sources_hash() -> str:
    """sha256 over the kernel sources, numba's version and the interpreter's (16 hex digits)."""
    import numba

    h = hashlib.sha256(f"{numba.__version__} {sys.version}".encode())
    for rel in KERNEL_FILES:
        h.update(rel.encode())
        h.update((PACKAGE / rel).read_bytes())
    return h.hexdigest()[:16]


def register() -> None:
    """Put the locator first in numba's list (once); call before any @njit(cache=True) in this package."""
    from numba.core import caching

    if getattr(caching, "_quadplan_locator", None) is not None:
        return

    class QuadplanCacheLocator(caching._CacheLocator):
        def __init__(self, py_func, py_file, root: Path):
            self._lineno = py_func.__code__.co_firstlineno
            self._path = str(root / sources_hash())

        def get_cache_path(self):
            return self._path

        def get_source_stamp(self):
            return sources_hash()

        def get_disambiguator(self):
            return str(self._lineno)

        @classmethod
        def from_function(cls, py_func, py_file):
            if os.environ.get("NUMBA_CACHE_DIR"):
                return None
            try:
                Path(py_file).resolve().relative_to(PACKAGE)
            except (ValueError, OSError):
                return None
            uid = getattr(os, "getuid", lambda: 0)()
            for root in (cache_root(), Path(tempfile.gettempdir()) / f"quadplan-{uid}" / "numba"):
                self = cls(py_func, py_file, root)
                try:
                    self.ensure_cache_path()
                    return self
                except OSError:
                    continue
            return None

    caching._quadplan_locator = QuadplanCacheLocator
    impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl  # renamed in numba 0.62
    impl._locator_classes.insert(0, QuadplanCacheLocator)
