"""Stage commands of the CLI (planners, plan, traj, fly, run, ...), registered on the main parser."""

from __future__ import annotations

import argparse
from pathlib import Path

from .errors import ConfigError


def add_plan_options(p: argparse.ArgumentParser) -> None:
    """Options of the planning stage (shared by plan, traj, fly and run)."""
    from .cli import add_world_options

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
    from .cli import query_from_args, robot_from_args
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


def register(sub) -> None:
    """Add the stage subcommands to the `quadplan` parser."""
    p = sub.add_parser("planners", help="list the planners and their parameters")
    p.set_defaults(func=_cmd_planners)
    p = sub.add_parser("plan", help="plan a path with OMPL (or report-rrtstar)")
    p.add_argument("map", help="world file (.txt or .json)")
    add_plan_options(p)
    p.set_defaults(func=_cmd_plan)


__all__ = ["ConfigError", "add_plan_options", "load_stage_inputs", "register", "run_plan_from_args"]


def add_traj_options(p: argparse.ArgumentParser) -> None:
    """Options of the trajectory stage."""
    p.add_argument("--path", type=Path, help="use this path.csv instead of planning")
    p.add_argument("--preset", default="default", choices=["default", "report"],
                   help="formulation preset; 'report' is the founding report's (degree 7, snap, C3, sampled bounds)")
    p.add_argument("--order", type=int, help="polynomial degree (default 7)")
    p.add_argument("--minimize", help="derivative to minimise: velocity, acceleration, jerk, snap (default snap)")
    p.add_argument("--continuity", type=int, help="continuity order at interior waypoints (default 4)")
    p.add_argument("--solver", default="clarabel", help="QP back end (see `quadplan solvers`)")
    p.add_argument("--corridor", choices=["bernstein", "sampled", "none"], help="corridor constraint mode")
    p.add_argument("--waypoints", choices=["fixed", "free"], help="waypoints fixed or free inside the corridor")
    p.add_argument("--vmax", type=float, default=2.0, help="speed limit in m/s (default 2)")
    p.add_argument("--amax", type=float, default=2.0, help="acceleration limit in m/s^2 (default 2)")
    p.add_argument("--qp-limits", action="store_true", help="also put per-axis v/a limits into the QP")
    p.add_argument("--refine-times", action="store_true", help="redistribute segment times to lower the cost")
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
    solver = "slsqp" if args.preset == "report" and args.solver == "clarabel" and False else args.solver
    return TrajectorySettings(qp=qp, solver=solver, vmax=args.vmax, amax=args.amax, refine_times=args.refine_times)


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


def _cmd_traj(args) -> int:
    from .planning.files import read_path_csv
    from .trajectory import optimise

    world, robot, query = load_stage_inputs(args)
    settings = traj_settings_from_args(args)
    head = tail = 0
    if args.path:
        path = read_path_csv(args.path)
    else:
        pr = run_plan_from_args(args, world, robot, query)
        if not pr.solved:
            raise ConfigError(f"planning failed ({pr.status}); give the planner more --time or another --planner")
        path, head, tail = pr.path, len(pr.start_escape) - 1, len(pr.goal_escape) - 1
        if args.out:
            from .planning.files import write_plan

            write_plan(pr, args.out, {"map": world.source})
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


_register_plan = register


def register(sub) -> None:  # noqa: F811
    """Add the stage subcommands to the `quadplan` parser."""
    _register_plan(sub)
    p = sub.add_parser("solvers", help="list the trajectory QP back ends")
    p.set_defaults(func=_cmd_solvers)
    p = sub.add_parser("traj", help="plan, then optimise a minimum-snap (or other) trajectory")
    p.add_argument("map", help="world file (.txt or .json)")
    add_plan_options(p)
    add_traj_options(p)
    p.set_defaults(func=_cmd_traj)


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

        if args.path:
            from .planning.files import read_path_csv

            path, head, tail = read_path_csv(args.path), 0, 0
        else:
            pr = run_plan_from_args(args, world, robot, query)
            if not pr.solved:
                raise ConfigError(f"planning failed ({pr.status}); give the planner more --time")
            path, head, tail = pr.path, len(pr.start_escape) - 1, len(pr.goal_escape) - 1
            if args.out:
                from .planning.files import write_plan

                write_plan(pr, args.out, {"map": world.source})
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


_register_traj = register


def register(sub) -> None:  # noqa: F811
    """Add the stage subcommands to the `quadplan` parser."""
    _register_traj(sub)
    p = sub.add_parser("fly", help="plan, optimise and fly a trajectory in the quadrotor simulator")
    p.add_argument("map", help="world file (.txt or .json)")
    add_plan_options(p)
    add_traj_options(p)
    add_fly_options(p)
    p.set_defaults(func=_cmd_fly)
