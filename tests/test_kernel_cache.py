"""numba's cache lives in the user cache directory, keyed by content, never in the package (_kernel_cache)."""

from __future__ import annotations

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
    env = {**os.environ, "QUADPLAN_CACHE_DIR": str(tmp_path)}
    env.pop("NUMBA_CACHE_DIR", None)
    before = set(PACKAGE.rglob("*.nbi"))
    code = SNIPPET.format(map=PACKAGE.parent / "maps" / "map1.txt")
    subprocess.run([sys.executable, "-c", code], check=True, env=env, capture_output=True)
    entries = list((tmp_path / "numba" / _kernel_cache.sources_hash()).glob("geometry.point_free-*.nbi"))
    assert entries, "no cache index for the point kernel under QUADPLAN_CACHE_DIR"
    assert set(PACKAGE.rglob("*.nbi")) == before  # nothing written into the package
    again = subprocess.run([sys.executable, "-c", code], check=True, env=env, capture_output=True, text=True)
    assert again.stdout.strip() in ("True", "False")


def test_the_cache_key_follows_the_kernel_sources(monkeypatch, tmp_path):
    key = _kernel_cache.sources_hash()
    copy = tmp_path / "quadplan"
    (copy / "world").mkdir(parents=True)
    (copy / "flight" / "controllers").mkdir(parents=True)
    for rel in _kernel_cache.KERNEL_FILES:
        (copy / rel).write_bytes((PACKAGE / rel).read_bytes())
    monkeypatch.setattr(_kernel_cache, "PACKAGE", copy)
    _kernel_cache.sources_hash.cache_clear()
    try:
        assert _kernel_cache.sources_hash() == key  # another checkout, same sources: the same compilation
        rel = "flight/controllers/px4_pid.py"
        (copy / rel).write_text((PACKAGE / rel).read_text() + "\n# x\n")
        _kernel_cache.sources_hash.cache_clear()
        assert _kernel_cache.sources_hash() != key  # an edited kernel file: a new cache directory
    finally:
        _kernel_cache.sources_hash.cache_clear()
