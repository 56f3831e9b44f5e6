"""viz.background.FigurePool (issue 38): one worker imports matplotlib and draws the figure groups in parallel,
the first itself and each other one in a fork of itself, so matplotlib is imported once per run, not once per
drawer. The drawing is replaced by a stub here (forks inherit it), so these tests check the pool's mechanics:
which process drew what, the files' order, and that a drawer's error reaches the caller."""

from __future__ import annotations

import os

import pytest

from quadplan.viz import background

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="the pool forks")


def _stub_group(res, out, fmt, names):
    """Write one file per figure name holding the drawing process's pid and its parent's."""
    if "bad" in names:
        raise ValueError(f"cannot draw {names}")
    files = []
    for n in names:
        f = out / f"{n}.{fmt}"
        f.write_text(f"{os.getpid()} {os.getppid()}")
        files.append(f)
    return files


@pytest.fixture
def stubbed(monkeypatch):
    monkeypatch.setattr(background, "_save_group", _stub_group)
    monkeypatch.setattr(background, "_import_figures", lambda: None)
    return monkeypatch


def test_groups_drawn_by_one_worker_and_its_fork(stubbed, tmp_path):
    with background.FigurePool(workers=2) as pool:
        files = pool.submit(None, tmp_path, "png").result()
    names = [n for g in background.GROUPS for n in g]
    assert files == [tmp_path / f"{n}.png" for n in names]  # in group order
    pids = {f.stem: tuple(map(int, f.read_text().split())) for f in files}
    first, second = background.GROUPS
    worker = {pids[n][0] for n in first}
    assert len(worker) == 1 and worker != {os.getpid()}  # the first group: the worker itself
    assert {pids[n][1] for n in second} == worker  # the second: a fork of that worker
    assert {pids[n][0] for n in second}.isdisjoint(worker)


def test_one_drawer_draws_every_group_itself(stubbed, tmp_path):
    with background.FigurePool(workers=1) as pool:
        files = pool.submit(None, tmp_path, "png").result()
    assert len(files) == sum(len(g) for g in background.GROUPS)
    assert len({f.read_text() for f in files}) == 1  # one process, no fork


def test_an_error_in_a_forked_drawer_reaches_the_caller(stubbed, tmp_path):
    stubbed.setattr(background, "GROUPS", (("a",), ("bad",)))
    with background.FigurePool(workers=2) as pool:
        with pytest.raises(ValueError, match="cannot draw"):
            pool.submit(None, tmp_path, "png").result()
    assert (tmp_path / "a.png").is_file()  # the worker's own group was still drawn


def test_no_workers_draws_here(stubbed, tmp_path):
    calls = []
    stubbed.setattr(background, "save_run_figures", lambda res, out, fmt: calls.append(out) or [])
    with background.FigurePool(workers=0) as pool:
        assert pool.submit(None, tmp_path, "png").result() == []
    assert calls == [tmp_path]
