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
