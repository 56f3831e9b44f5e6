"""`quadplan demo`: the assignment maps end to end, their files, figures and videos, and a summary table."""

from __future__ import annotations

from ..outputs import check_out
from ..pipeline import Scenario, run
from ..planning.settings import PlanningSettings
from ..run_files import write_run
from ..viz.background import FigurePool
from .args import MAPS_DIR
from .stages import run_summary_line


def _cmd_demo(args) -> int:
    from rich.console import Console
    from rich.table import Table

    check_out(args.out)
    console = Console(quiet=args.quiet)
    rows = []
    with FigurePool() as figures:  # forked before the spinner's thread and OMPL start
        for name in args.maps.split(","):
            path = MAPS_DIR / f"{name}.txt"
            if not path.exists():
                path = MAPS_DIR / f"{name}.json"
            with console.status(f"{name}: plan -> trajectory -> flight"):
                # seeded and bounded by iterations, in a fresh fork each: the same numbers on every run and machine
                planning = PlanningSettings(seed=args.seed, iterations=args.iterations, time_limit=None)
                res = run(Scenario(world=str(path), planning=planning), isolate=True)
                write_run(res, args.out / name, video=not args.no_video, figures=figures)
            console.print(run_summary_line(res, timings=False))
            rows.append(res)
    table = Table(title=f"quadplan demo (files, figures and videos under {args.out}; RRT* seed {args.seed}, "
                        f"{args.iterations} iterations: reproducible; compute times are in summary.json)")
    for col in ("map", "iters", "path m", "cost (m²/s⁷)", "traj s", "RMSE cm", "max cm", "collided"):
        table.add_column(col, justify="right")
    for res in rows:
        s = res.summary()

        def f(v, fmt):
            return "-" if v is None else format(v, fmt)

        table.add_row(s["map"], f(res.plan and res.plan.iterations, "d"), f(s["path_length"], ".1f"),
                      f(s["traj_cost"], ".3g"),
                      f(s["traj_duration"], ".1f"), f(s["rmse"] and 100 * s["rmse"], ".2f"),
                      f(s["max_error"] and 100 * s["max_error"], ".2f"), str(s["collided"]))
    console.print(table)
    from ..outputs import json_text

    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "summary.json").write_text(json_text([r.summary() for r in rows]))
    return 0 if all(r.ok and not r.summary()["collided"] for r in rows) else 1
