"""The plan path's kernels ahead of time (quadplan._aot): the extension and numba's JIT give identical results on
random inputs, the graph searches match scipy's, the split resumes across chunks exactly, a plan through the
extension imports neither numba nor scipy, and a failed build falls back to numba."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadplan import _aot
from quadplan.planning.boxes import CSC
from quadplan.world import Robot, World, decompose, geometry, obb
from quadplan.world.freespace import clear_cache, free_space

ROOT = Path(__file__).resolve().parent.parent


def _extension():
    ext = _aot.extension()
    if ext is None:
        pytest.skip("the ahead-of-time build is unavailable here (numba's JIT serves): nothing to compare")
    return ext


@contextmanager
def kernels(mode: str):
    """Every kernel through the extension ('aot') or through numba ('jit') inside the block."""
    ext = _extension() if mode == "aot" else None
    saved = {k: k._impl for k in _aot._KERNELS.values()}
    try:
        for k in _aot._KERNELS.values():
            if k.spec is not None:
                k._impl = k.aot_function(ext) if mode == "aot" else k.jit_function()
        yield
    finally:
        for k, impl in saved.items():
            k._impl = impl


def both(f):
    """f() with the extension's kernels and with numba's."""
    out = []
    for mode in ("aot", "jit"):
        with kernels(mode):
            out.append(f())
    return out


def _equal(a, b) -> None:
    if isinstance(a, tuple):
        assert isinstance(b, tuple) and len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            _equal(x, y)
    else:
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
        assert np.asarray(a).dtype == np.asarray(b).dtype


def _world(seed: int, n: int) -> World:
    rng = np.random.default_rng(seed)
    lo = rng.uniform(0, 9, (n, 3)).round(1)  # on a 0.1 grid: shared faces and touching boxes happen
    hi = lo + rng.uniform(0.2, 3, (n, 3)).round(1)
    return World(np.zeros(3), np.full(3, 10.0), lo, hi, np.full((n, 3), 0.5))


def test_every_kernel_module_is_built_and_every_kernel_module_listed():
    """AOT_MODULES lists every module whose kernels carry a signature (a signed kernel outside it would run
    through numba alone)."""
    for k in _aot._KERNELS.values():
        if k.spec is not None:
            assert k.py_func.__module__ in _aot.AOT_MODULES, k.key
    for m in _aot.AOT_MODULES:
        assert any(k.py_func.__module__ == m and k.spec for k in _aot._KERNELS.values()), m


def test_a_kernel_pickles_by_name():
    import pickle

    assert pickle.loads(pickle.dumps(geometry.point_free)) is geometry.point_free


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31), n=st.integers(0, 25))
def test_collision_kernels_agree(seed, n):
    w = _world(seed, n)
    rng = np.random.default_rng(seed + 1)
    P, Q = rng.uniform(-0.5, 10.5, (200, 3)), rng.uniform(-0.5, 10.5, (200, 3))
    P[:20] = P[:20].round(1)  # on the faces' grid too

    def run():
        c = geometry.make_checker(w, Robot())
        pts = c.points_valid(P)
        segs = c.segments_valid(P, Q)
        pairs = list(zip(P[:30], Q[:30], strict=True))
        one = tuple(c.point_valid(p) for p in P[:30]) + tuple(c.segment_valid(a, b) for a, b in pairs)
        clear = np.array([geometry.point_clearance(*p, c.F, c.I) for p in P[:30]])
        brute = np.array([geometry.segment_free_brute(*a, *b, c.F, c.I) for a, b in pairs])
        order = np.argsort(w.lo[:, 0], kind="stable")
        dist = geometry.box_distances_capped(P, np.full((200, 3), 0.3), np.ascontiguousarray(w.lo[order]),
                                             np.ascontiguousarray(w.hi[order]), 2.0)
        return c.F, c.I, pts, segs, np.array(one), clear, brute, dist

    _equal(*both(run))


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31), n=st.integers(0, 25))
def test_decomposition_and_its_searches_agree(seed, n):
    w = _world(seed, n)
    rng = np.random.default_rng(seed + 2)
    a, b = rng.uniform(0.5, 9.5, 3), rng.uniform(0.5, 9.5, 3)

    def run():
        clear_cache()
        fs = free_space(w, Robot())
        lab = fs.components()
        where = fs.locate(rng_points)
        faces = decompose.nearest_on_faces(np.ascontiguousarray(fs.lo), np.ascontiguousarray(fs.hi), a, b)
        e = np.asarray(fs.edges, np.int64).reshape(-1, 2)  # the planner's face graph: a point on each face
        centres = (np.maximum(fs.lo[e[:, 0]], fs.lo[e[:, 1]]) + np.minimum(fs.hi[e[:, 0]], fs.hi[e[:, 1]])) / 2
        rows, cols, wts = decompose.clique_edges(np.ascontiguousarray(centres), e[:, 0].copy(), e[:, 1].copy(),
                                                 fs.n_boxes)
        w_ = np.asarray(fs.areas, float) + 1.0
        dist, pred = decompose.dijkstra(max(1, fs.n_boxes), e[:, 0], e[:, 1], w_, 0, -1)
        return fs.lo, fs.hi, fs.edges, fs.areas, lab, where, faces, rows, cols, wts, dist, pred

    rng_points = rng.uniform(0, 10, (50, 3))
    _equal(*both(run))
    clear_cache()


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**31), n=st.integers(0, 15))
def test_oriented_box_kernels_agree(seed, n):
    w = _world(seed, n)
    rng = np.random.default_rng(seed + 3)
    P, Q = rng.uniform(0, 10, (40, 3)), rng.uniform(0, 10, (40, 3))
    q = rng.normal(size=(40, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)

    def run():
        c = obb.ObbChecker(w, Robot())
        pose = [c.pose_valid(p, r) for p, r in zip(P, q, strict=True)]
        motion = [c.motion_valid(P[i], q[i], Q[i], q[(i + 1) % 40]) for i in range(40)]
        return np.array(pose), np.array(motion)

    _equal(*both(run))


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31), n=st.integers(1, 60), m=st.integers(0, 200))
def test_dijkstra_and_components_match_scipy(seed, n, m):
    """Random undirected graphs (each pair at most once, positive weights): the same distances and predecessors
    as scipy.sparse.csgraph.dijkstra, from every source, and the same partition as connected_components."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components, dijkstra

    rng = np.random.default_rng(seed)
    pairs = {tuple(sorted(p)) for p in rng.integers(0, n, (m, 2)) if p[0] != p[1]}
    e = np.array(sorted(pairs), np.int64).reshape(-1, 2)
    rng.shuffle(e)
    flip = rng.random(len(e)) < 0.5
    e[flip] = e[flip][:, ::-1]
    w = rng.uniform(0.1, 2.0, len(e))
    g = coo_matrix((w, (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
    ref_d, ref_p = dijkstra(g, directed=False, return_predecessors=True)
    for s in range(n):
        d, p = decompose.dijkstra(n, e[:, 0], e[:, 1], w, s, -1)
        np.testing.assert_allclose(d, ref_d[s], rtol=1e-12)
        assert np.array_equal(p, ref_p[s])
        t = int(rng.integers(0, n))
        d2, p2 = decompose.dijkstra(n, e[:, 0], e[:, 1], w, s, t)  # stopped at t: t's path is final
        assert d2[t] == d[t]
        k = t
        while k != s and p[k] >= 0:
            assert p2[k] == p[k]
            k = p[k]
    lab = decompose.components(n, e[:, 0], e[:, 1])
    ref = connected_components(g, directed=False)[1]
    assert np.array_equal(lab[:, None] == lab[None, :], ref[:, None] == ref[None, :])


def test_the_split_resumes_across_chunks_exactly(monkeypatch):
    """The split reads the clock between chunks of regions; chunks of 3 regions give the leaves of one chunk."""
    w = _world(7, 40)
    args = (np.zeros(3), np.full(3, 10.0), np.ascontiguousarray(w.lo), np.ascontiguousarray(w.hi), np.inf)
    whole = decompose.split(*args)
    monkeypatch.setattr(decompose, "SPLIT_CHUNK", 3)
    chunked = decompose.split(*args)
    assert whole[2] and chunked[2] and len(whole[0]) > 100
    _equal(whole, chunked)
    cut = decompose.split(*args[:4], 0.0)  # a deadline already passed: stopped after the first chunk
    assert not cut[2] and len(cut[0]) < len(whole[0])


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31), r=st.integers(1, 12), c=st.integers(1, 12), k=st.integers(0, 40))
def test_csc_is_scipys(seed, r, c, k):
    """The CSC matrix the boxes planner hands clarabel holds scipy.sparse.csc_matrix's arrays."""
    import scipy.sparse as sp

    rng = np.random.default_rng(seed)
    cells = rng.permutation(r * c)[: min(k, r * c)]
    rows, cols, vals = cells // c, cells % c, rng.normal(size=len(cells))
    ref = sp.csc_matrix((vals, (rows, cols)), shape=(r, c))
    ref.sort_indices()
    mine = CSC(rows, cols, vals, (r, c))
    assert mine.shape == ref.shape
    assert np.array_equal(mine.indptr, ref.indptr) and np.array_equal(mine.indices, ref.indices)
    assert np.array_equal(mine.data, ref.data)


_PROBE = """
import json, sys
from quadplan.cli.main import main
rc = main(sys.argv[1:])
print(json.dumps({"rc": rc, "modules": sorted(m.split('.')[0] for m in sys.modules)}))
"""


def _plan(tmp_path: Path, name: str, env: dict) -> tuple[set, str]:
    out = tmp_path / name
    p = subprocess.run([sys.executable, "-c", _PROBE, "plan", "map1", "--planner", "boxes", "--time", "60", "--out",
                        str(out), "--quiet"], capture_output=True, text=True, cwd=tmp_path, env=env, timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    last = json.loads(p.stdout.strip().splitlines()[-1])
    assert last["rc"] == 0
    return set(last["modules"]), (out / "path.csv").read_text()


def test_a_plan_through_the_extension_imports_neither_numba_nor_scipy_and_numba_gives_the_same(tmp_path):
    _extension()  # built now if it is missing (the subprocess then loads it)
    env = dict(os.environ)
    env.pop("QUADPLAN_KERNELS", None)
    mods, path = _plan(tmp_path, "aot", env)
    assert {"numba", "llvmlite", "scipy"} & mods == set()
    jit_mods, jit_path = _plan(tmp_path, "jit", {**os.environ, "QUADPLAN_KERNELS": "jit"})
    assert "numba" in jit_mods
    assert jit_path == path


def test_a_failed_build_falls_back_to_numba_once_noted(tmp_path):
    """A build that failed is recorded beside the extension's place; later processes go straight to numba (one
    small kernel compiled here, in a fresh cache) and say so in one line at INFO of the 'quadplan' logger."""
    cache = tmp_path / "cache"
    env = {**os.environ, "QUADPLAN_CACHE_DIR": str(cache)}
    env.pop("QUADPLAN_KERNELS", None)
    d = cache / "aot" / _aot.key()
    d.mkdir(parents=True)
    (d / "FAILED").write_text("CompilerError: no C compiler\n")
    code = ("import logging, sys; logging.basicConfig(level=logging.INFO, stream=sys.stdout, format='%(message)s');"
            "import numpy as np; from quadplan import _aot; from quadplan.world import decompose;"
            "print(decompose.locate(np.zeros((1, 3)), np.zeros((1, 3)), np.ones((1, 3)), 0.0)[0]);"
            "print(_aot.mode()); print('numba' in sys.modules)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    lines = p.stdout.strip().splitlines()
    assert lines[-3:] == ["0", "jit", "True"]
    notes = [ln for ln in lines if "ahead-of-time" in ln]
    assert len(notes) == 1 and "no C compiler" in notes[0]
