"""The stage commands of the CLI (planners, solvers, plan, traj, fly, run, demo, bench, report, export): each
builds its Scenario from the options (cli_args.scenario_from_args, validated by the schema), runs the
pipeline's stages, writes through each stage's I/O module and prints one summary. Nothing else lives here."""

from __future__ import annotations

from pathlib import Path

from .cli_args import add_fly_options, add_plan_options, add_traj_options, check_rate, scenario_from_args
from .errors import ConfigError


def _cmd_planners(args) -> int:
    from .planning import describe_planners

    for name, params in describe_planners():
        print(name)
        for key, typ, default in params:
            print(f"    {key:38s} {typ:6s} default {default}")
    return 0


def _cmd_solvers(args) -> int:
    from .trajectory import solver_names

    print("\n".join(solver_names()))
    return 0


def _cmd_controllers(args) -> int:
    from .flight.controllers import CONTROLLERS, DEFAULT_GAINS, LOOPS, load_gains

    for c in CONTROLLERS:
        print(c)
        print(f"    loops ([rates] keys, Hz)                {', '.join(LOOPS[c])}")
        for (ctl, veh), gains in DEFAULT_GAINS.items():
            if ctl == c:
                g = load_gains(gains, c)
                rates = ", ".join(f"{k} {v:g}" for k, v in zip(LOOPS[c], (g.rate_position, g.rate_attitude,
                                                                            g.rate_rate), strict=False))
                print(f"    default gains on {veh:22s} {gains} ({rates} Hz)")
    return 0


def _print_summary(args, text: str, data: dict) -> None:
    import json

    if args.quiet:
        return
    if args.json:
        print(json.dumps(data, indent=2, default=float))
    else:
        print(text)


def _inputs(args, stages: tuple[str, ...], tree: bool = True):
    """Scenario, world and checked query of a stage command (all refused before any work)."""
    from .pipeline import scenario_query
    from .world import check_query, load_world

    s = scenario_from_args(args, stages, tree)
    world = load_world(s.world, clip=s.clip)
    return s, world, check_query(world, s.robot, scenario_query(s, world))


def _planned(s, world, cq, args):
    """A plan for the later stages (written under --out); refused if it did not reach the goal."""
    from .pipeline import plan_stage
    from .planning.files import write_plan

    pr = plan_stage(s, world, cq)
    if args.out:
        write_plan(pr, args.out, {"map": world.source})
    if not pr.solved:
        raise ConfigError(f"planning failed ({pr.status}); give the planner more --time or another --planner")
    return pr


def _cmd_plan(args) -> int:
    from .pipeline import plan_stage
    from .planning.files import write_plan

    s, world, cq = _inputs(args, ("plan",), tree=args.tree)
    res = plan_stage(s, world, cq)
    if not args.quiet and not args.json:
        for note in res.notes:
            print(f"note: {note}")
    text = (f"{res.planner} on {world.source}: {res.status}, length {res.length:.3f} m "
            f"({len(res.path)} waypoints; raw {res.raw_length:.3f} m), {res.time:.3f} s, "
            f"{res.iterations} iterations, {res.state_checks} state / {res.edge_checks} edge checks")
    if args.out:
        files = write_plan(res, args.out, {"map": world.source})
        text += f"\nwrote {', '.join(str(f) for f in files)}"
    if not res.solved:
        text += f"\nFAILED: {res.status}" + (" (the path ends where the planner got to, short of the goal)"
                                              if res.status == "approximate solution" else "")
    _print_summary(args, text, res.summary())
    return 0 if res.solved else 1


def _trajectory(s, world, cq, args):
    """The trajectory stage on --path FILE or on a fresh plan."""
    from .trajectory import optimise

    if args.path:
        from .planning.files import read_path_csv

        return optimise(read_path_csv(args.path), world, s.robot, s.trajectory)
    pr = _planned(s, world, cq, args)
    from .pipeline import trajectory_stage

    return trajectory_stage(s, world, pr)


def _cmd_traj(args) -> int:
    from .pipeline import trajectory_failure
    from .trajectory.files import write_traj

    rate = check_rate(args.rate)
    s, world, cq = _inputs(args, ("plan", "trajectory"), tree=args.tree)
    res = _trajectory(s, world, cq, args)
    text = (f"{s.trajectory.solver} on {world.source}: {res.status}, {res.corridor.n_boxes} pieces, "
            + (f"duration {res.trajectory.duration:.2f} s, cost {res.cost:.4g}, max violation "
               f"{res.max_violation_mm:.3g} mm, max speed {res.max_speed:.3f} m/s, max acc "
               f"{res.max_acceleration:.3f} m/s^2, solver {1e3 * res.solve_time:.1f} ms, modelling "
               f"{1e3 * res.model_time:.1f} ms" if res.ok else "no trajectory"))
    for a in res.attempts:
        text += f"\n  {a}"
    failure = trajectory_failure(res)
    if failure:
        text += f"\nFAILED: {failure}"
    if args.out:
        files = write_traj(res, args.out, rate)
        text += f"\nwrote {', '.join(str(f) for f in files)}"
    _print_summary(args, text, res.summary())
    return 1 if failure else 0


def flight_summary(res) -> str:
    """One line of flight metrics."""
    m = res.metrics
    return (f"{res.controller} on {res.vehicle} ({res.gains}): {res.status}, RMSE {100 * m['rmse']:.2f} cm, "
            f"max error {100 * m['max_error']:.2f} cm, flight {m['flight_time']:.2f} s, saturated "
            f"{m['saturation_time']:.2f} s, " + (f"collided {m['collided']}, min clearance {m['min_clearance']:.3f} m, "
                                                 if "collided" in m else "")
            + f"{m['sim_speed']:.0f} x real time")


def _cmd_fly(args) -> int:
    import sys

    from .flight import fly
    from .flight.files import write_flight
    from .pipeline import flight_failure, trajectory_failure
    from .trajectory import Trajectory
    from .trajectory.files import write_traj

    rate = check_rate(args.rate)
    s, world, cq = _inputs(args, ("plan", "trajectory", "flight"), tree=args.tree)
    if args.trajectory:
        traj = Trajectory.load(args.trajectory)
    else:
        tr = _trajectory(s, world, cq, args)
        if args.out:
            write_traj(tr, args.out, rate)
        if trajectory_failure(tr):
            print(f"FAILED: {trajectory_failure(tr)}", file=sys.stderr)
            return 1
        traj = tr.trajectory
    res = fly(traj, settings=s.flight, world=world, robot=s.robot)
    failure = flight_failure(res)
    text = flight_summary(res) + (f"\nFAILED: {failure}" if failure else "")
    if args.out:
        files = write_flight(res, args.out)
        text += f"\nwrote {', '.join(str(f) for f in files)}"
    _print_summary(args, text, res.metrics)
    return 1 if failure else 0


def run_summary_line(res) -> str:
    """One line per run for the terminal."""
    s = res.summary()
    parts = []
    if res.plan is not None:
        parts.append(f"plan {s['plan_time']:.2f} s, path {s['path_length']:.1f} m")
    if res.trajectory is not None and res.trajectory.ok:
        parts.append(f"trajectory {s['traj_duration']:.1f} s, cost {s['traj_cost']:.3g}")
    if res.flight is not None:
        parts.append(f"RMSE {100 * s['rmse']:.2f} cm, max {100 * s['max_error']:.2f} cm, collided {s['collided']}")
    if res.failed_stage:
        parts.append(f"FAILED at {res.failed_stage}: {res.error}")
    return f"{s['map']}: " + ", ".join(parts)


def _cmd_run(args) -> int:
    from .pipeline import run
    from .run_files import write_run
    from .viz.background import FigurePool

    rate = check_rate(args.rate)
    scen = scenario_from_args(args, None)  # the scenario's own stages; every option refused before any work
    with FigurePool(workers=2 if args.out else 0) as figures:  # forked now, they import while we plan
        res = run(scen)
        text = "\n".join([*(f"note: {n}" for n in res.notes), run_summary_line(res)])
        if args.out:
            files = write_run(res, args.out, rate, args.video, args.format, figures=figures)
            text += f"\nwrote {len(files)} files under {args.out}"
    _print_summary(args, text, res.summary())
    return 0 if res.ok else 1


def _cmd_demo(args) -> int:
    from rich.console import Console
    from rich.table import Table

    from .cli_args import MAPS_DIR
    from .pipeline import Scenario, run
    from .planning.settings import PlanningSettings
    from .run_files import write_run
    from .viz.background import FigurePool

    console = Console(quiet=args.quiet)
    rows = []
    with FigurePool() as figures:  # forked before the spinner's thread and OMPL start
        for name in args.maps.split(","):
            path = MAPS_DIR / f"{name}.txt"
            if not path.exists():
                path = MAPS_DIR / f"{name}.json"
            with console.status(f"{name}: plan -> trajectory -> flight"):
                res = run(Scenario(world=str(path), planning=PlanningSettings(seed=args.seed)))
                write_run(res, args.out / name, video=not args.no_video, figures=figures)
            console.print(run_summary_line(res))
            rows.append(res)
    table = Table(title=f"quadplan demo (files, figures and videos under {args.out})")
    for col in ("map", "plan s", "path m", "cost", "traj s", "RMSE cm", "max cm", "collided"):
        table.add_column(col, justify="right")
    for res in rows:
        s = res.summary()

        def f(v, fmt):
            return "-" if v is None else format(v, fmt)

        table.add_row(s["map"], f(s["plan_time"], ".2f"), f(s["path_length"], ".1f"), f(s["traj_cost"], ".3g"),
                      f(s["traj_duration"], ".1f"), f(s["rmse"] and 100 * s["rmse"], ".2f"),
                      f(s["max_error"] and 100 * s["max_error"], ".2f"), str(s["collided"]))
    console.print(table)
    import json

    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "summary.json").write_text(json.dumps([r.summary() for r in rows], indent=2, default=float) + "\n")
    return 0 if all(r.ok and not r.summary()["collided"] for r in rows) else 1


def _cmd_bench(args) -> int:
    from .bench.sweep import bench

    c = bench(args.config, args.db, workers=args.workers, scheduler=args.scheduler, resume=args.resume,
              quiet=args.quiet, dry_run=args.dry_run)
    if not args.dry_run and not args.quiet:
        print(f"{c['done']} runs stored in {args.db} ({c['skipped']} already there, {c['failed']} without a "
              f"solution or crashed) in {c['seconds']:.1f} s")
    return 0


def _cmd_report(args) -> int:
    from .bench.report import write_report

    files = write_report(args.db, args.out, baseline=args.baseline)
    print(f"wrote {', '.join(str(f) for f in files)}")
    return 0


def _cmd_export(args) -> int:
    from .bench.export import export

    files = export(args.db, args.format, args.out)
    print(f"wrote {', '.join(str(f) for f in files)}")
    return 0


def register(sub) -> None:
    """Add the stage subcommands to the `quadplan` parser."""
    p = sub.add_parser("planners", help="list the planners and their parameters")
    p.set_defaults(func=_cmd_planners)
    p = sub.add_parser("plan", help="plan a path with OMPL (or report-rrtstar)")
    p.add_argument("map", help="world file (.txt or .json)")
    add_plan_options(p)
    p.set_defaults(func=_cmd_plan)
    p = sub.add_parser("solvers", help="list the trajectory QP back ends")
    p.set_defaults(func=_cmd_solvers)
    p = sub.add_parser("controllers", help="list the flight controllers, their loops and default gains")
    p.set_defaults(func=_cmd_controllers)
    p = sub.add_parser("traj", help="plan, then optimise a minimum-snap (or other) trajectory")
    p.add_argument("map", help="world file (.txt or .json)")
    add_plan_options(p)
    add_traj_options(p)
    p.set_defaults(func=_cmd_traj)
    p = sub.add_parser("fly", help="plan, optimise and fly a trajectory in the quadrotor simulator")
    p.add_argument("map", help="world file (.txt or .json)")
    add_plan_options(p)
    add_traj_options(p)
    add_fly_options(p)
    p.set_defaults(func=_cmd_fly)
    p = sub.add_parser("run", help="the whole pipeline on a map or a scenario TOML, with files and figures")
    p.add_argument("map", help="world file (.txt/.json) or scenario (.toml)")
    add_plan_options(p)
    add_traj_options(p)
    add_fly_options(p)
    p.add_argument("--video", action="store_true", help="also render the flight animation (MP4, else GIF)")
    p.add_argument("--format", default="png", choices=["png", "svg", "pdf"], help="figure format")
    p.set_defaults(func=_cmd_run)
    p = sub.add_parser("demo", help="the four assignment maps end to end, with a summary table")
    p.add_argument("--out", type=Path, default=Path("out/demo"))
    p.add_argument("--maps", default="map1,map2,map3,map4")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--no-video", action="store_true")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_cmd_demo)
    p = sub.add_parser("bench", help="run a sweep (TOML) into an SQLite database Planner Arena opens")
    p.add_argument("config")
    p.add_argument("--db", type=Path, default=Path("out/bench.db"))
    p.add_argument("--workers", type=int, help="parallel runs (default: the number of cores)")
    p.add_argument("--scheduler", help="Dask: 'local' (a LocalCluster) or tcp://HOST:PORT")
    p.add_argument("--resume", action="store_true", help="skip the runs already stored")
    p.add_argument("--dry-run", action="store_true", help="print the expanded grid and its size")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_cmd_bench)
    p = sub.add_parser("report", help="HTML and Markdown comparison report of a benchmark database")
    p.add_argument("db", type=Path)
    p.add_argument("--out", type=Path, default=Path("out/report"))
    p.add_argument("--baseline", default="report-rrtstar", help="planner the others are compared with")
    p.set_defaults(func=_cmd_report)
    p = sub.add_parser("export", help="export a benchmark database (OMPL log, tidy CSV or Parquet)")
    p.add_argument("db", type=Path)
    p.add_argument("--format", default="csv", choices=["ompl-log", "csv", "parquet"])
    p.add_argument("--out", type=Path, default=Path("out/export"))
    p.set_defaults(func=_cmd_export)

