"""Figures drawn beside the work: a small pool of forked processes imports matplotlib while the pipeline runs
(on the other core) and draws one run's figures in parallel once its results exist, while the caller writes
the CSV and JSON files.

    figures = FigurePool()          # before the work: forks now, before OMPL or any thread is started
    res = run(scenario)             # meanwhile the workers import matplotlib (off the critical path)
    pending = figures.submit(res, out, "png")   # the RunResult is pickled to them
    ...write files...
    files = pending.result()

Where fork is unavailable the figures are drawn in this process, one after another (save_run_figures).
"""

from __future__ import annotations

import multiprocessing as mp
import os
from concurrent.futures import Future, ProcessPoolExecutor
from pathlib import Path

from .._lazy import lazy
from .figures import save_run_figures

# two groups of about equal drawing time (measured: tree + top-down + trajectory ~ profiles + tracking)
GROUPS = (("plan_tree_path", "top_down", "trajectory"), ("profiles", "tracking"))


def _import_figures() -> None:
    """Import matplotlib and draw a throw-away 2-D and 3-D figure: fonts, Agg and the 3-D toolkit loaded."""
    import io

    plt = lazy.pyplot

    fig = plt.figure(figsize=(2, 2))
    fig.add_subplot(121).plot([0, 1], [0, 1], label="x")
    fig.add_subplot(122, projection="3d").plot([0, 1], [0, 1], [0, 1])
    fig.legends.append(fig.axes[0].legend())
    fig.savefig(io.BytesIO(), format="png", dpi=50)
    plt.close(fig)


def _ready() -> int:
    return os.getpid()


def _save_group(res, out: Path, fmt: str, names: tuple[str, ...]) -> list[Path]:
    return save_run_figures(res, out, fmt, only=names)


class _Done:
    def __init__(self, files: list[Path]):
        self._files = files

    def result(self) -> list[Path]:
        return self._files


class _Gather:
    def __init__(self, futures: list[Future]):
        self._futures = futures

    def result(self) -> list[Path]:
        return [p for f in self._futures for p in f.result()]


class FigurePool:
    """Forked figure workers (one per group); submit(run_result, out, fmt) -> an object whose result() is the
    list of files written. Use as a context manager, or call close()."""

    def __init__(self, workers: int = len(GROUPS)) -> None:
        """workers = 0: no processes, submit() draws in this process."""
        self._ex = None
        if workers > 0 and hasattr(os, "fork"):
            self._ex = ProcessPoolExecutor(workers, mp_context=mp.get_context("fork"), initializer=_import_figures)
            for _ in range(workers):
                self._ex.submit(_ready)  # start them now, so the imports overlap the caller's work

    def submit(self, res, out: Path, fmt: str = "png"):
        """Draw every figure the run supports under out, in the workers (or here)."""
        if self._ex is None:
            return _Done(save_run_figures(res, out, fmt))
        out.mkdir(parents=True, exist_ok=True)
        return _Gather([self._ex.submit(_save_group, res, out, fmt, names) for names in GROUPS])

    def close(self) -> None:
        if self._ex is not None:
            self._ex.shutdown(wait=True, cancel_futures=True)

    def __enter__(self) -> FigurePool:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
