"""The stage commands of the CLI (planners, solvers, plan, traj, fly, run, demo, bench, report, export): each
builds its Scenario from the options (cli_args.scenario_from_args, validated by the schema), runs the
pipeline's stages, writes through each stage's I/O module and prints one summary. Nothing else lives here."""

from __future__ import annotations

from .cli_args import check_rate, scenario_from_args
from .errors import ConfigError
from .outputs import check_out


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

    check_out(getattr(args, "out", None))
    s = scenario_from_args(args, stages, tree)
    world = load_world(s.world, clip=s.clip)
    return s, world, check_query(world, s.robot, scenario_query(s, world))


def _planned(s, world, cq, args):
    """A plan for the later stages (written under --out); refused if it did not reach the goal."""
    from .pipeline import plan_stage
    from .planning.files import write_plan

    pr = plan_stage(s, world, cq, isolate=True)
    if args.out:
        write_plan(pr, args.out, {"map": world.source})
    if not pr.solved:
        raise ConfigError(f"planning failed ({pr.status}); give the planner more --time or another --planner")
    return pr


def _cmd_plan(args) -> int:
    from .pipeline import plan_stage
    from .planning.files import write_plan

    s, world, cq = _inputs(args, ("plan",), tree=args.tree)
    res = plan_stage(s, world, cq, isolate=True)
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


def run_summary_line(res, timings: bool = True) -> str:
    """One line per run for the terminal (timings=False: only what a seeded, iteration-bounded run repeats)."""
    s = res.summary()
    parts = []
    if res.plan is not None:
        parts.append((f"plan {s['plan_time']:.2f} s, " if timings else f"plan {res.plan.iterations} iterations, ")
                     + f"path {s['path_length']:.1f} m")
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
    check_out(args.out)
    for name in ("speed", "follow", "body_scale"):
        v = getattr(args, name)
        if v is not None and not (0 < v < 1e6):
            raise ConfigError(f"--{name.replace('_', '-')} {v}: must be a number > 0")
    if args.html:
        from importlib.util import find_spec

        if find_spec("plotly") is None:
            raise ConfigError("--html needs plotly: pip install 'quadplan[viz]' (or plotly)")
    scen = scenario_from_args(args, None)  # the scenario's own stages; every option refused before any work
    with FigurePool(workers=2 if args.out else 0) as figures:  # forked now, they import while we plan
        res = run(scen, isolate=True)
        text = "\n".join([*(f"note: {n}" for n in res.notes), run_summary_line(res)])
        if args.out:
            files = write_run(res, args.out, rate, args.video, args.format, figures=figures, speed=args.speed,
                              follow=args.follow, body_scale=args.body_scale, html=args.html)
            text += f"\nwrote {len(files)} files under {args.out}"
    _print_summary(args, text, res.summary())
    return 0 if res.ok else 1
