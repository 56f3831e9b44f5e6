"""Stage commands of the CLI (planners, plan, traj, fly, run, ...), registered on the main parser."""

from __future__ import annotations

import argparse
from pathlib import Path

from .errors import ConfigError
from .trajectory.allocation import ALLOCATIONS, DEFAULT_TIME_WEIGHT
from .trajectory.solvers import DEFAULT_SOLVER


def add_plan_options(p: argparse.ArgumentParser) -> None:
    """Options of the planning stage (shared by plan, traj, fly and run)."""
    from .cli_args import add_world_options

    add_world_options(p)
    p.add_argument("--planner", default="RRTstar", help="NAME or NAME:key=value,... (see `quadplan planners`)")
    p.add_argument("--time", type=float, default=1.0, help="planning time limit in s (default 1)")
    p.add_argument("--iterations", type=int, help="planning iteration limit")
    p.add_argument("--seed", type=int, help="random seed (> 0); with --iterations the path is reproducible")
    p.add_argument("--space", default="r3", choices=["r3", "se3"], help="state space (default r3)")
    p.add_argument("--objective", default="length", choices=["length", "length+clearance"])
    p.add_argument("--tree", action="store_true", help="also write the planner's tree (tree.csv)")
    p.add_argument("--out", type=Path, help="output directory")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")


def load_stage_inputs(args):
    """World, robot and query from the common options."""
    from .cli_args import query_from_args, robot_from_args
    from .world import load_world

    world = load_world(args.map, clip=args.clip)
    robot = robot_from_args(args)
    return world, robot, query_from_args(args, world)


def run_plan_from_args(args, world, robot, query):
    """Plan with the CLI options."""
    from .planning import plan

    return plan(world, robot, query, args.planner, time_limit=args.time, iterations=args.iterations,
                seed=args.seed, space=args.space, objective=args.objective, tree=args.tree)


def _cmd_planners(args) -> int:
    from .planning import describe_planners

    for name, params in describe_planners():
        print(name)
        for key, typ, default in params:
            print(f"    {key:38s} {typ:6s} default {default}")
    return 0


def _print_summary(args, text: str, data: dict) -> None:
    import json

    if args.quiet:
        return
    if args.json:
        print(json.dumps(data, indent=2, default=float))
    else:
        print(text)


def _cmd_plan(args) -> int:
    from .planning.files import write_plan

    world, robot, query = load_stage_inputs(args)
    res = run_plan_from_args(args, world, robot, query)
    for note in res.notes:
        if not args.quiet and not args.json:
            print(f"note: {note}")
    text = (f"{res.planner} on {world.source}: {res.status}, length {res.length:.3f} m "
            f"({len(res.path)} waypoints; raw {res.raw_length:.3f} m), {res.time:.3f} s, "
            f"{res.iterations} iterations, {res.state_checks} state / {res.edge_checks} edge checks")
    if args.out:
        files = write_plan(res, args.out, {"map": world.source})
        text += f"\nwrote {', '.join(str(f) for f in files)}"
    _print_summary(args, text, res.summary())
    return 0 if res.status in ("exact solution", "approximate solution") else 1


def add_traj_options(p: argparse.ArgumentParser) -> None:
    """Options of the trajectory stage."""
    p.add_argument("--path", type=Path, help="use this path.csv instead of planning")
    p.add_argument("--preset", default="default", choices=["default", "report"],
                   help="formulation preset; 'report' is the founding report's (degree 7, snap, C3, sampled bounds)")
    p.add_argument("--order", type=int, help="polynomial degree (default 7)")
    p.add_argument("--minimize", help="derivative to minimise: velocity, acceleration, jerk, snap (default snap)")
    p.add_argument("--continuity", type=int, help="continuity order at interior waypoints (default 4)")
    p.add_argument("--solver", default=DEFAULT_SOLVER,
                   help=f"QP back end (default {DEFAULT_SOLVER}; see `quadplan solvers`)")
    p.add_argument("--corridor", choices=["bernstein", "decomposition", "sampled", "none"],
                   help="corridor: bernstein (boxes grown around each segment, default), decomposition (the exact "
                        "free-space boxes the path passes through), sampled, none")
    p.add_argument("--waypoints", choices=["fixed", "free"], help="waypoints fixed or free inside the corridor")
    p.add_argument("--vmax", type=float, default=2.0, help="speed limit in m/s (default 2)")
    p.add_argument("--amax", type=float, default=2.0, help="acceleration limit in m/s^2 (default 2)")
    p.add_argument("--time-allocation", choices=list(ALLOCATIONS),
                   help="optimised (default: durations minimise cost + weight x time, limits as cones in the QP), "
                        "min-time (the weight driven up until the limits bind), scaled (trapezoid times, one "
                        "uniform scaling: the first build's method)")
    p.add_argument("--time-weight", type=float, default=DEFAULT_TIME_WEIGHT,
                   help=f"price of time against the derivative cost, dimensionless (default {DEFAULT_TIME_WEIGHT:g})")
    p.add_argument("--max-resolves", type=int,
                   help="QP solves the allocation may use (default 40; 120 for min-time)")
    p.add_argument("--solver-time", type=float, help="wall-time limit per back-end solve in s")
    p.add_argument("--qp-limits", action="store_true",
                   help="scaled allocation: also put the v/a limits into the QP (cones where the back end has them)")
    p.add_argument("--refine-times", action="store_true",
                   help="scaled allocation: redistribute segment times to lower the cost")
    p.add_argument("--rate", type=float, default=100.0, help="samples.csv rate in Hz (default 100)")


def traj_settings_from_args(args):
    """TrajectorySettings from the CLI options."""
    from .trajectory import DERIVATIVES, TrajectorySettings, preset

    over = {}
    if args.order is not None:
        over["degree"] = args.order
    if args.minimize is not None:
        if args.minimize not in DERIVATIVES:
            raise ConfigError(f"--minimize {args.minimize!r}: use one of {', '.join(DERIVATIVES)}")
        over["minimize"] = DERIVATIVES[args.minimize]
    if args.continuity is not None:
        over["continuity"] = args.continuity
    if args.corridor is not None:
        over["corridor"] = args.corridor
    if args.waypoints is not None:
        over["waypoints"] = args.waypoints
    if args.qp_limits:
        over["vmax"], over["amax"] = args.vmax, args.amax
    if args.rate is not None and not args.rate > 0:
        raise ConfigError(f"--rate {args.rate}: must be > 0 Hz")
    qp = preset(args.preset, **over)
    from .trajectory.optimise import check_settings

    settings = TrajectorySettings(qp=qp, solver=args.solver, vmax=args.vmax, amax=args.amax,
                                  refine_times=args.refine_times, time_allocation=args.time_allocation,
                                  time_weight=args.time_weight, max_resolves=args.max_resolves,
                                  solver_time=args.solver_time)
    check_settings(settings)  # refused before any planning
    return settings


def write_traj(res, out: Path, rate: float) -> list[Path]:
    """trajectory.json, samples.csv, corridor.json and traj.json under out."""
    import json

    out.mkdir(parents=True, exist_ok=True)
    files = [out / "corridor.json", out / "traj.json"]
    files[0].write_text(json.dumps(res.corridor.to_dict()) + "\n")
    files[1].write_text(json.dumps(res.summary(), indent=2, default=float) + "\n")
    if res.trajectory is not None:
        res.trajectory.save(out / "trajectory.json")
        res.trajectory.write_samples_csv(out / "samples.csv", rate)
        files += [out / "trajectory.json", out / "samples.csv"]
    return files


def path_from_args(args, world, robot, query):
    """The path to optimise: --path FILE, or a fresh plan (written under --out); with its escape-leg counts."""
    from .planning.files import read_path_csv, write_plan

    if args.path:
        return read_path_csv(args.path), 0, 0
    pr = run_plan_from_args(args, world, robot, query)
    if not pr.solved:
        raise ConfigError(f"planning failed ({pr.status}); give the planner more --time or another --planner")
    if args.out:
        write_plan(pr, args.out, {"map": world.source})
    return pr.path, len(pr.start_escape) - 1, len(pr.goal_escape) - 1


def _cmd_traj(args) -> int:
    from .trajectory import optimise

    world, robot, query = load_stage_inputs(args)
    settings = traj_settings_from_args(args)
    path, head, tail = path_from_args(args, world, robot, query)
    res = optimise(path, world, robot, settings, head=head, tail=tail)
    text = (f"{settings.solver} on {world.source}: {res.status}, {res.corridor.n_boxes} pieces, "
            + (f"duration {res.trajectory.duration:.2f} s, cost {res.cost:.4g}, max violation "
               f"{res.max_violation_mm:.3g} mm, max speed {res.max_speed:.3f} m/s, max acc "
               f"{res.max_acceleration:.3f} m/s^2, solver {1e3 * res.solve_time:.1f} ms, modelling "
               f"{1e3 * res.model_time:.1f} ms" if res.ok else "no trajectory"))
    for a in res.attempts:
        text += f"\n  {a}"
    if args.out:
        files = write_traj(res, args.out, args.rate)
        text += f"\nwrote {', '.join(str(f) for f in files)}"
    _print_summary(args, text, res.summary())
    return 0 if res.ok else 1


def _cmd_solvers(args) -> int:
    from .trajectory import solver_names

    print("\n".join(solver_names()))
    return 0


def add_fly_options(p: argparse.ArgumentParser) -> None:
    """Options of the flight stage."""
    p.add_argument("--trajectory", type=Path, help="fly this trajectory.json instead of planning/optimising")
    p.add_argument("--vehicle", default="tello", help="vehicle preset name or TOML file (tello, course-starter)")
    p.add_argument("--controller", default="px4-pid", choices=["px4-pid", "se3"])
    p.add_argument("--gains", help="gains preset name or TOML file (default: the vehicle's)")
    p.add_argument("--dt", type=float, default=1e-3, help="simulation step in s (default 0.001)")


def flight_settings_from_args(args):
    """FlightSettings from the CLI options."""
    from .flight import FlightSettings

    if not args.dt > 0:
        raise ConfigError(f"--dt {args.dt}: must be > 0 s")
    return FlightSettings(dt=args.dt)


def write_flight(res, out: Path) -> list[Path]:
    """flight.csv and metrics.json under out."""
    import json

    out.mkdir(parents=True, exist_ok=True)
    res.write_csv(out / "flight.csv")
    meta = {**res.metrics, "vehicle": res.vehicle, "controller": res.controller, "gains": res.gains}
    (out / "metrics.json").write_text(json.dumps(meta, indent=2, default=float) + "\n")
    return [out / "flight.csv", out / "metrics.json"]


def flight_summary(res) -> str:
    """One line of flight metrics."""
    m = res.metrics
    return (f"{res.controller} on {res.vehicle} ({res.gains}): {res.status}, RMSE {100 * m['rmse']:.2f} cm, "
            f"max error {100 * m['max_error']:.2f} cm, flight {m['flight_time']:.2f} s, saturated "
            f"{m['saturation_time']:.2f} s, " + (f"collided {m['collided']}, min clearance {m['min_clearance']:.3f} m, "
                                                 if "collided" in m else "")
            + f"{m['sim_speed']:.0f} x real time")


def _cmd_fly(args) -> int:
    from .flight import fly
    from .trajectory import Trajectory

    world, robot, query = load_stage_inputs(args)
    if args.trajectory:
        traj = Trajectory.load(args.trajectory)
    else:
        from .trajectory import optimise

        path, head, tail = path_from_args(args, world, robot, query)
        tr = optimise(path, world, robot, traj_settings_from_args(args), head=head, tail=tail)
        if not tr.ok:
            raise ConfigError(f"trajectory optimisation failed ({tr.status}); see `quadplan traj`")
        traj = tr.trajectory
        if args.out:
            write_traj(tr, args.out, args.rate)
    res = fly(traj, args.vehicle, args.controller, args.gains, flight_settings_from_args(args), world=world,
              robot=robot)
    text = flight_summary(res)
    if args.out:
        files = write_flight(res, args.out)
        text += f"\nwrote {', '.join(str(f) for f in files)}"
    _print_summary(args, text, res.metrics)
    return 0 if res.status == "goal reached" and not res.metrics.get("collided") else 1


def scenario_from_args(args):
    """A Scenario from `quadplan run` options (or the TOML file given as the map)."""
    from .pipeline import Scenario, load_scenario
    from .planning import parse_planner

    if str(args.map).endswith(".toml"):
        return load_scenario(args.map)
    from .cli_args import _vec3, robot_from_args

    if (args.start is None) != (args.goal is None):
        raise ConfigError("give both --start and --goal, or neither (then the map's own are used)")
    start = tuple(_vec3(args.start, "--start")) if args.start else None
    goal = tuple(_vec3(args.goal, "--goal")) if args.goal else None
    if args.query:
        from .world import load_query

        q = load_query(args.query)
        start, goal = tuple(q.start), tuple(q.goal)
    return Scenario(world=str(args.map), robot=robot_from_args(args), start=start, goal=goal,
                    planner=parse_planner(args.planner), time_limit=args.time, iterations=args.iterations,
                    seed=args.seed, space=args.space, objective=args.objective, tree=True,
                    trajectory=traj_settings_from_args(args), vehicle=args.vehicle, controller=args.controller,
                    gains=args.gains, flight=flight_settings_from_args(args), clip=args.clip)


def write_run(res, out: Path, rate: float = 100.0, video: bool = False, fmt: str = "png",
              figures=None) -> list[Path]:
    """Every stage's files, the figures and (optionally) the animation of one run under out. figures: a
    viz.background.FigurePool started before the run (the figures are drawn there while the files are
    written here), else they are drawn in this process."""
    import json

    from .planning.files import write_plan
    from .viz.background import FigurePool

    out.mkdir(parents=True, exist_ok=True)
    own = figures is None
    figures = FigurePool(workers=0) if own else figures
    drawing = figures.submit(res, out, fmt)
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

        try:
            f, _ = animate_flight(res.world, res.flight, out / "flight.mp4", robot_scale=max(
                1.0, float(max(res.world.extent)) / 40.0), half_extents=res.scenario.robot.half_extents)
        except (OSError, RuntimeError, FileNotFoundError):
            f, _ = animate_flight(res.world, res.flight, out / "flight.gif", robot_scale=max(
                1.0, float(max(res.world.extent)) / 40.0), half_extents=res.scenario.robot.half_extents)
        files.append(f)
    return files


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
    from .viz.background import FigurePool

    scen = scenario_from_args(args)
    with FigurePool(workers=2 if args.out else 0) as figures:  # forked now, they import while we plan
        res = run(scen)
        text = "\n".join([*(f"note: {n}" for n in res.notes), run_summary_line(res)])
        if args.out:
            files = write_run(res, args.out, args.rate, args.video, args.format, figures=figures)
            text += f"\nwrote {len(files)} files under {args.out}"
    _print_summary(args, text, res.summary())
    return 0 if res.ok else 1


def _cmd_demo(args) -> int:
    from rich.console import Console
    from rich.table import Table

    from .cli_args import MAPS_DIR
    from .pipeline import Scenario, run
    from .viz.background import FigurePool

    console = Console(quiet=args.quiet)
    rows = []
    with FigurePool() as figures:  # forked before the spinner's thread and OMPL start
        for name in args.maps.split(","):
            path = MAPS_DIR / f"{name}.txt"
            if not path.exists():
                path = MAPS_DIR / f"{name}.json"
            with console.status(f"{name}: plan -> trajectory -> flight"):
                res = run(Scenario(world=str(path), seed=args.seed))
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

