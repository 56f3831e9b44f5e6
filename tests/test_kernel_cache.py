"""numba's cache lives in the user cache directory, keyed by content, never in the package (_kernel_cache)."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import quadplan
from quadplan import _kernel_cache

PACKAGE = Path(quadplan.__file__).resolve().parent
SNIPPET = ("import numpy as np; from quadplan.world import load_world, Robot, make_checker; "
           "c = make_checker(load_world(r'{map}'), Robot()); print(c.point_valid(np.array([0.5, 0.5, 0.5])))")


def test_kernels_are_cached_under_quadplan_cache_dir_and_not_in_the_package(tmp_path):
    env = {**os.environ, "QUADPLAN_CACHE_DIR": str(tmp_path), "QUADPLAN_KERNELS": "jit"}  # numba's own, not _aot
    env.pop("NUMBA_CACHE_DIR", None)
    before = set(PACKAGE.rglob("*.nbi"))
    code = SNIPPET.format(map=PACKAGE.parent / "maps" / "map1.txt")
    subprocess.run([sys.executable, "-c", code], check=True, env=env, capture_output=True)
    entries = list((tmp_path / "numba" / _kernel_cache.sources_hash()).glob("geometry.point_free-*.nbi"))
    assert entries, "no cache index for the point kernel under QUADPLAN_CACHE_DIR"
    assert set(PACKAGE.rglob("*.nbi")) == before  # nothing written into the package
    again = subprocess.run([sys.executable, "-c", code], check=True, env=env, capture_output=True, text=True)
    assert again.stdout.strip() in ("True", "False")


def _copy(tmp_path) -> Path:
    """A copy of the package's sources (another checkout)."""
    import shutil

    copy = tmp_path / "quadplan"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__", "*.nb[ic]", "examples", "maps"))
    return copy


def test_the_cache_key_follows_the_kernel_sources(monkeypatch, tmp_path):
    key = _kernel_cache.sources_hash()
    copy = _copy(tmp_path)
    monkeypatch.setattr(_kernel_cache, "PACKAGE", copy)
    _kernel_cache.sources_hash.cache_clear()
    try:
        assert _kernel_cache.sources_hash() == key  # another checkout, same sources: the same compilation
        for rel, changes in (("flight/controllers/px4_pid.py", True),  # a kernel
                             ("flight/vehicle.py", True),  # no kernel, but kernels read its module's globals
                             ("bench/report.py", False)):  # no kernel reads it
            (copy / rel).write_text((PACKAGE / rel).read_text() + "\n# x\n")
            _kernel_cache.sources_hash.cache_clear()
            assert (_kernel_cache.sources_hash() != key) == changes, rel
            (copy / rel).write_text((PACKAGE / rel).read_text())
    finally:
        _kernel_cache.sources_hash.cache_clear()


def test_a_new_kernel_module_is_found_and_its_edit_is_compiled(tmp_path):
    """Issue 36: the key covers every module that compiles kernels, found, not listed: a kernel module added to
    a checkout (and a module only it imports) joins the key, and an edit of it is what runs after (a fresh
    interpreter on the copy, the same cache directory)."""
    copy = _copy(tmp_path / "src")
    (copy / "flight" / "gain.py").write_text("GAIN = 2.0\n")
    (copy / "flight" / "extra_kernel.py").write_text(
        "from numba import njit\n\nfrom .. import _kernel_cache\nfrom .gain import GAIN\n\n"
        "_kernel_cache.register()\n\n\n@njit(cache=True)\ndef scaled(x):\n    return GAIN * x\n")
    files = _kernel_cache.kernel_files(copy)
    assert "flight/extra_kernel.py" in files and "flight/gain.py" in files
    env = {**os.environ, "QUADPLAN_CACHE_DIR": str(tmp_path / "cache"), "PYTHONPATH": str(copy.parent)}
    env.pop("NUMBA_CACHE_DIR", None)
    code = "from quadplan.flight.extra_kernel import scaled; print(scaled(1.5))"

    def run():
        return subprocess.run([sys.executable, "-c", code], check=True, env=env, capture_output=True, text=True,
                              cwd=tmp_path).stdout.strip()

    assert run() == "3.0" and run() == "3.0"  # compiled, then loaded from the cache
    (copy / "flight" / "gain.py").write_text("GAIN = 5.0\n")  # a global the kernel froze at compile time
    assert run() == "7.5"  # a new key: compiled again, the edit runs


def _ast_imports(package: Path, f: Path) -> set[Path]:
    """The reference: the package modules f imports by module-level relative imports, read with ast."""
    here = f.relative_to(package).parts[:-1]
    out = set()
    for node in ast.parse(f.read_text(encoding="utf-8")).body:
        if isinstance(node, ast.ImportFrom) and node.level:
            base = list(here[: len(here) - node.level + 1]) + (node.module.split(".") if node.module else [])
            for parts in [base] + [base + [a.name] for a in node.names]:
                m = _kernel_cache._module_file(package, parts)
                if m is not None:
                    out.add(m)
    return out


def test_the_import_scan_finds_what_ast_finds(tmp_path):
    """_imports reads module-level relative imports with a regular expression (ast cost ~0.06 s per command):
    over every module of the package it finds exactly the modules ast finds, and a parenthesised, commented,
    aliased import is read as ast reads it, an indented one (not module level) not at all."""
    package = _kernel_cache.PACKAGE
    for f in sorted(package.rglob("*.py")):
        assert _kernel_cache._imports(package, f) == _ast_imports(package, f), f
    pkg = tmp_path / "pkg"
    for rel in ("__init__.py", "flight/__init__.py", "flight/vehicle.py", "flight/simulate.py",
                "flight/controllers/__init__.py", "world/__init__.py", "world/model.py", "world/geometry.py"):
        (pkg / rel).parent.mkdir(parents=True, exist_ok=True)
        (pkg / rel).write_text("")
    probe = pkg / "flight" / "probe.py"
    probe.write_text("from .vehicle import (Vehicle,  # a comment\n    load_vehicle as lv)\nfrom ..world import model, "
                     "geometry as g\nfrom . import controllers\n\n\ndef f():\n    from .simulate import fly\n")
    expected = {pkg / r for r in ("flight/vehicle.py", "world/__init__.py", "world/model.py", "world/geometry.py",
                                  "flight/__init__.py", "flight/controllers/__init__.py")}
    assert _kernel_cache._imports(pkg, probe) == _ast_imports(pkg, probe) == expected
