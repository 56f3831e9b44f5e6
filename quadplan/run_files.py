"""Writing a whole run: every stage's files (each stage's own I/O module), run.json, the figures (drawn in
forked workers while the files are written, viz.background) and optionally the flight animation."""

from __future__ import annotations

import json
from pathlib import Path

from .pipeline import RunResult


def write_run(res: RunResult, out: Path, rate: float = 100.0, video: bool = False, fmt: str = "png",
              figures=None) -> list[Path]:
    """Every stage's files, run.json, the figures and (optionally) the animation of one run under out.
    figures: a viz.background.FigurePool started before the run, else they are drawn in this process."""
    from .flight.files import write_flight
    from .planning.files import write_plan
    from .trajectory.files import write_traj
    from .viz.background import FigurePool

    out.mkdir(parents=True, exist_ok=True)
    drawing = (figures or FigurePool(workers=0)).submit(res, out, fmt)
    files = []
    if res.plan is not None:
        files += write_plan(res.plan, out, {"map": res.world.source})
    if res.trajectory is not None:
        files += write_traj(res.trajectory, out, rate)
    if res.flight is not None:
        files += write_flight(res.flight, out)
    (out / "run.json").write_text(json.dumps(res.summary(), indent=2, default=float) + "\n")
    files.append(out / "run.json")
    files += drawing.result()
    if video and res.flight is not None:
        from .viz import animate_flight

        scale = max(1.0, float(max(res.world.extent)) / 40.0)
        try:
            f, _ = animate_flight(res.world, res.flight, out / "flight.mp4", robot_scale=scale,
                                  half_extents=res.scenario.robot.half_extents)
        except (OSError, RuntimeError, FileNotFoundError):
            f, _ = animate_flight(res.world, res.flight, out / "flight.gif", robot_scale=scale,
                                  half_extents=res.scenario.robot.half_extents)
        files.append(f)
    return files
