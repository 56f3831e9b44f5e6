"""Where numba keeps quadplan's compiled kernels: the user's cache directory, keyed by content.

numba's own locators write next to the source (`__pycache__` inside the package, which fails in a read-only
site-packages) and stamp each entry with its file's mtime, so a fresh clone recompiles everything (~11 s) and
an edit of a kernel that another file inlines (simulate._run inlines the dynamics and controller kernels) is
not seen. This locator serves only quadplan's own files and instead:

* puts the cache in ``$QUADPLAN_CACHE_DIR/numba`` (default: the platform's user cache directory,
  ``~/.cache/quadplan/numba`` on Linux), never in the package;
* names the directory by a hash of every kernel source file of quadplan together with the numba and Python
  versions, and uses that hash as the entries' source stamp: any edit of any kernel file gives a new
  directory (nothing is ever deleted), and two checkouts with the same sources share one compilation. The
  kernel files are found, not listed: every module of the package with a numba decorator, and every package
  module those import at module level, transitively (numba freezes the globals a kernel reads, so an edited
  constant of an imported module must recompile it too).

A controller's step registered from outside the package (flight.controllers.register_controller marks its
function) is served too: its entries go in a directory named by that hash and a hash of the step's own file,
so an edit of either compiles it afresh.

``NUMBA_CACHE_DIR`` set by the user wins (numba's own locator then serves, as documented by numba).
Registering is idempotent and affects no function outside this package.
"""

from __future__ import annotations

import hashlib
import os
import re
import sys
import tempfile
from functools import lru_cache
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
_DECORATOR = re.compile(r"^\s*@(?:numba\.)?(?:njit|jit|vectorize|guvectorize|cfunc|stencil|kernel)\b", re.M)


def _module_file(package: Path, parts) -> Path | None:
    p = package.joinpath(*parts)
    if p.with_suffix(".py").is_file():
        return p.with_suffix(".py")
    return p / "__init__.py" if (p / "__init__.py").is_file() else None


# a module-level relative import: `from .x import a, b` at the start of a line (a statement inside a function, a
# class or an `if`/`try` block is indented), its names up to the end of the line or inside its parentheses
_FROM = re.compile(r"^from[ \t]+(\.+)([\w.]*)[ \t]+import[ \t]*(\([^)]*\)|[^\n]*)", re.M)


def _imports(package: Path, f: Path) -> set[Path]:
    """The package's own modules that f imports at module level (relative imports), read with a regular
    expression, not ast (parsing the 24 kernel sources cost ~0.06 s of every command's start). A line inside a
    string that looks like one adds a file to the key at worst: a needless recompile, never a stale kernel."""
    try:
        text = f.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        return set()
    here = f.relative_to(package).parts[:-1]
    out = set()
    for dots, module, names in _FROM.findall(text):
        level = len(dots)
        base = list(here[: len(here) - level + 1]) + (module.split(".") if module else [])
        names = re.sub(r"#[^\n]*", "", names).strip("()")
        for parts in [base] + [base + [n.split()[0]] for n in names.split(",") if n.split() and n.split()[0] != "*"]:
            m = _module_file(package, parts)
            if m is not None:
                out.add(m)
    return out


def kernel_files(package: Path | None = None) -> tuple[str, ...]:
    """The package's kernel sources (relative paths, sorted): the modules with a numba decorator and, through
    their module-level relative imports, every package module they read."""
    package = PACKAGE if package is None else package
    found = [f for f in sorted(package.rglob("*.py")) if _DECORATOR.search(f.read_text(encoding="utf-8"))]
    seen, todo = set(found), list(found)
    while todo:
        for g in _imports(package, todo.pop()):
            if g not in seen:
                seen.add(g)
                todo.append(g)
    return tuple(sorted(str(f.relative_to(package).as_posix()) for f in seen))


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
    for rel in kernel_files():
        h.update(rel.encode())
        h.update((PACKAGE / rel).read_bytes())
    return h.hexdigest()[:16]


def file_hash(path: str | Path) -> str:
    """sha256 of a file's bytes (16 hex digits): the stamp of a kernel file outside the package."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


def register() -> None:
    """Put the locator first in numba's list (once); call before any @njit(cache=True) in this package."""
    from numba.core import caching

    if getattr(caching, "_quadplan_locator", None) is not None:
        return

    class QuadplanCacheLocator(caching._CacheLocator):
        def __init__(self, py_func, py_file, root: Path, own: bool = True):
            self._lineno = py_func.__code__.co_firstlineno
            self._stamp = sources_hash() if own else f"{sources_hash()}-{file_hash(py_file)}"
            self._path = str(root / self._stamp)

        def get_cache_path(self):
            return self._path

        def get_source_stamp(self):
            return self._stamp

        def get_disambiguator(self):
            return str(self._lineno)

        @classmethod
        def from_function(cls, py_func, py_file):
            if os.environ.get("NUMBA_CACHE_DIR"):
                return None
            try:
                Path(py_file).resolve().relative_to(PACKAGE)
                own = True
            except (ValueError, OSError):
                own = False
            if not own and not (getattr(py_func, "_quadplan_kernel", False) and Path(py_file).is_file()):
                return None
            uid = getattr(os, "getuid", lambda: 0)()
            for root in (cache_root(), Path(tempfile.gettempdir()) / f"quadplan-{uid}" / "numba"):
                self = cls(py_func, py_file, root, own)
                try:
                    self.ensure_cache_path()
                    return self
                except OSError:
                    continue
            return None

    caching._quadplan_locator = QuadplanCacheLocator
    impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl  # renamed in numba 0.62
    impl._locator_classes.insert(0, QuadplanCacheLocator)
