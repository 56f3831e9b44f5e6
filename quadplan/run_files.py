"""Writing a whole run: every stage's files (each stage's own I/O module), run.json, the figures (drawn in
a forked worker and its forks while the files are written, viz.background) and optionally the flight animation."""

from __future__ import annotations

from pathlib import Path

from .errors import QuadplanError
from .flight import load_vehicle
from .flight.files import write_flight
from .outputs import final, json_text, staged
from .pipeline import RunResult
from .planning.files import write_plan
from .trajectory.files import write_traj
from .viz import animate_flight
from .viz.animation import default_body_scale
from .viz.background import FigurePool
from .viz.interactive import run_figure, save_html


def write_run(res: RunResult, out: Path, rate: float = 100.0, video: bool = False, fmt: str = "png",
              figures=None, speed: float = 4.0, follow: float | None = None,
              body_scale: float | None = None, html: bool = False) -> list[Path]:
    """Every stage's files, run.json, the figures and (optionally) the animation of one run under out.
    figures: a viz.background.FigurePool started before the run, else they are drawn in this process."""
    with staged(out) as tmp:  # every file of the run, or (after an error) none of them
        drawing = (figures or FigurePool(workers=0)).submit(res, tmp, fmt)
        try:
            files = _write_stages(res, tmp, rate, html)
        except BaseException:
            try:  # the figure drawers draw into tmp: let them finish before it is removed
                drawing.result()
            except Exception:  # noqa: BLE001  (the first error is the one to report)
                pass
            raise
        files += drawing.result()
        if video and res.flight is not None:
            # the body at the vehicle's size times body_scale (default: visible at the map's scale)
            try:
                arm = load_vehicle(res.flight.vehicle or "tello").arm
            except QuadplanError:  # a vehicle given as an object, not a name or file: a Tello's arm
                arm = 0.06
            scale = body_scale or (1.0 if follow else default_body_scale(res.world, arm))
            kw = dict(robot_scale=scale, speedup=speed, follow=follow)
            try:
                f, _ = animate_flight(res.world, res.flight, tmp / "flight.mp4", **kw)
            except (OSError, RuntimeError, FileNotFoundError):
                f, _ = animate_flight(res.world, res.flight, tmp / "flight.gif", **kw)
            files.append(f)
    return final(files, out)


def _run_json(res: RunResult, directory: Path) -> Path:
    (directory / "run.json").write_text(json_text(res.summary()))
    return directory / "run.json"


def write_run_json(res: RunResult, out: Path) -> list[Path]:
    """run.json alone under out (headline numbers, ok, failed_stage, error, the scenario): what `fly` writes
    beside the stages' own files, so a script reads why an exit 1 happened."""
    with staged(out) as tmp:
        _run_json(res, tmp)
    return final([out / "run.json"], out)


def _write_stages(res: RunResult, tmp: Path, rate: float, html: bool) -> list[Path]:
    """Each stage's files, run.json and (html) run.html under tmp."""
    files = []
    if res.plan is not None:
        files += write_plan(res.plan, tmp, {"map": res.world.source})
    if res.trajectory is not None:
        files += write_traj(res.trajectory, tmp, rate)
    if res.flight is not None:
        files += write_flight(res.flight, tmp)
    files.append(_run_json(res, tmp))
    if html:  # interactive 3-D, one self-contained file (the [viz] extra: plotly)

        files.append(save_html(run_figure(res), tmp / "run.html"))
    return files
