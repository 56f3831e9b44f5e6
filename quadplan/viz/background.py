"""Figures drawn beside the work: one forked process imports matplotlib while the pipeline runs (on the other
core) and, once a run's results exist, draws its figure groups in parallel (the first group itself, each other
one in a fork of itself, which inherits matplotlib loaded), while the caller writes the CSV and JSON files.
One import, not one per drawer: a second worker importing matplotlib cost ~0.55 s of CPU; a fork of the loaded
one costs a few ms.

    figures = FigurePool()          # before the work: forks now, before OMPL or any thread is started
    res = run(scenario)             # meanwhile the workers import matplotlib (off the critical path)
    pending = figures.submit(res, out, "png")   # the RunResult is pickled to them
    ...write files...
    files = pending.result()

Where fork is unavailable the figures are drawn in this process, one after another (save_run_figures).
"""

from __future__ import annotations

import gc
import multiprocessing as mp
import os
import pickle
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from .._lazy import lazy
from .figures import save_run_figures

# two groups of about equal drawing time (measured: tree + top-down + trajectory ~ profiles + tracking)
GROUPS = (("plan_tree_path", "top_down", "trajectory"), ("profiles", "tracking"))


def _import_figures() -> None:
    """Import matplotlib (pyplot, Agg, the 3-D toolkit) and open its default font: what every drawer needs,
    loaded once here and inherited by the forks. Nothing is drawn (a throw-away figure cost ~0.09 s of CPU
    for what the first real figure does anyway)."""
    gc.freeze()  # the heap inherited from the caller is never scanned here: no copy-on-write of its pages
    for name in ("pyplot", "mplot3d_art3d", "mpl_backend_agg"):
        getattr(lazy, name)
    font_manager = lazy.matplotlib.font_manager  # imported by pyplot
    font_manager.get_font(font_manager.findfont(font_manager.FontProperties()))


def _ready() -> int:
    return os.getpid()


def _save_group(res, out: Path, fmt: str, names: tuple[str, ...]) -> list[Path]:
    return save_run_figures(res, out, fmt, only=names)


def _fork_group(res, out: Path, fmt: str, names: tuple[str, ...]) -> tuple[int, int]:
    """Draw one group in a fork of this (matplotlib-loaded, single-threaded) worker: (pid, the pipe to read its
    pickled ('ok', files) or ('error', exception) from)."""
    rfd, wfd = os.pipe()
    pid = os.fork()
    if pid == 0:  # pragma: no cover (the child's coverage is not collected)
        os.close(rfd)
        code = 0
        try:
            try:
                payload = ("ok", _save_group(res, out, fmt, names))
            except Exception as e:  # noqa: BLE001  (re-raised by the worker)
                payload = ("error", e)
            try:
                data = pickle.dumps(payload)
            except Exception as e:  # noqa: BLE001  (an exception that does not pickle: its text)
                data = pickle.dumps(("error", RuntimeError(f"{type(payload[1]).__name__}: {e}")))
            view = memoryview(data)
            while view:
                view = view[os.write(wfd, view):]
        except BaseException:  # noqa: BLE001  (no result: the worker reports an exit without one)
            code = 3
        os._exit(code)
    os.close(wfd)
    return pid, rfd


def _join_group(pid: int, rfd: int, names: tuple[str, ...]) -> list[Path]:
    chunks = []
    try:
        while chunk := os.read(rfd, 1 << 16):
            chunks.append(chunk)
    finally:
        os.close(rfd)
        _, status = os.waitpid(pid, 0)
    if not chunks:
        raise RuntimeError(f"the figure drawer of {', '.join(names)} exited (status {status}) without a result")
    kind, value = pickle.loads(b"".join(chunks))
    if kind == "error":
        raise value
    return value


def _save_groups(res, out: Path, fmt: str, groups: tuple[tuple[str, ...], ...]) -> list[Path]:
    """In the worker: every group but the first drawn in a fork of it, the first here; the files in group
    order."""
    gc.freeze()  # matplotlib's objects are not scanned by the forks either
    forks = [(_fork_group(res, out, fmt, names), names) for names in groups[1:]]
    try:
        files = _save_group(res, out, fmt, groups[0])
    finally:
        rest = []
        errors = []
        for (pid, rfd), names in forks:  # every fork waited for, even after an error
            try:
                rest += _join_group(pid, rfd, names)
            except Exception as e:  # noqa: BLE001  (the first one is raised below)
                errors.append(e)
    if errors:
        raise errors[0]
    return files + rest


class _Done:
    def __init__(self, files: list[Path]):
        self._files = files

    def result(self) -> list[Path]:
        return self._files


class FigurePool:
    """A forked figure worker that draws up to `workers` groups at once (itself and forks of itself);
    submit(run_result, out, fmt) -> an object whose result() is the list of files written. Use as a context
    manager, or call close()."""

    def __init__(self, workers: int = len(GROUPS)) -> None:
        """workers = 0: no processes, submit() draws in this process; else one process imports matplotlib now
        and draws the GROUPS, `workers` of them in parallel."""
        self._ex = None
        self._groups = GROUPS
        if workers > 0 and hasattr(os, "fork"):
            size = -(-len(GROUPS) // workers)  # groups merged so that `workers` drawers cover them
            self._groups = tuple(sum(GROUPS[i:i + size], ()) for i in range(0, len(GROUPS), size))
            self._ex = ProcessPoolExecutor(1, mp_context=mp.get_context("fork"), initializer=_import_figures)
            self._ex.submit(_ready)  # start it now, so the import overlaps the caller's work

    def submit(self, res, out: Path, fmt: str = "png"):
        """Draw every figure the run supports under out, in the worker and its forks (or here)."""
        if self._ex is None:
            return _Done(save_run_figures(res, out, fmt))
        out.mkdir(parents=True, exist_ok=True)
        return self._ex.submit(_save_groups, res, out, fmt, self._groups)

    def close(self) -> None:
        if self._ex is not None:
            self._ex.shutdown(wait=True, cancel_futures=True)

    def __enter__(self) -> FigurePool:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
