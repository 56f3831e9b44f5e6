"""The command line's options and the one mapping from them to a Scenario (quadplan.schema validates it).

Every option that sets a scenario field defaults to None (or False for a switch), so only what the user typed
overrides the scenario TOML or the schema's own defaults; FLAGS below says which field each one sets. The
defaults quoted in the help texts are the dataclasses' (one place).
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from ..errors import ConfigError, QuadplanError
from ..tomlfile import read_toml
from ..world.shipped import SHIPPED_MAPS as MAPS_DIR  # noqa: F401  (shipped with the package)
from ..world.shipped import shipped_or_path  # noqa: F401  (a world argument: a path or a shipped map)

# option dest -> the scenario key it sets
FLAGS = {
    "clip": ("clip",), "margin": ("robot", "margin"), "goal_tolerance": ("query", "goal_tolerance"),
    "planner": ("planning", "planner"), "time": ("planning", "time_limit"),
    "iterations": ("planning", "iterations"), "seed": ("planning", "seed"), "space": ("planning", "space"),
    "objective": ("planning", "objective"),
    "preset": ("trajectory", "qp", "preset"), "order": ("trajectory", "qp", "degree"),
    "minimize": ("trajectory", "qp", "minimize"), "continuity": ("trajectory", "qp", "continuity"),
    "corridor": ("trajectory", "qp", "corridor"), "waypoints": ("trajectory", "qp", "waypoints"),
    "solver": ("trajectory", "solver"), "vmax": ("trajectory", "vmax"), "amax": ("trajectory", "amax"),
    "time_allocation": ("trajectory", "time_allocation"), "time_weight": ("trajectory", "time_weight"),
    "max_resolves": ("trajectory", "max_resolves"), "solver_time": ("trajectory", "solver_time"),
    "refine_times": ("trajectory", "refine_times"), "limit_parts": ("trajectory", "qp", "limit_parts"),
    "limit_refine": ("trajectory", "limit_refine"), "bound_nodes": ("trajectory", "bound_nodes"),
    "max_piece": ("trajectory", "max_piece"), "max_pieces": ("trajectory", "max_pieces"),
    "vehicle": ("flight", "vehicle"), "controller": ("flight", "controller"), "gains": ("flight", "gains"),
    "dt": ("flight", "dt"),
}
VECTOR_OPTIONS = ("--start", "--goal", "--robot")
_NUMBER_LIST = re.compile(r"^-?[\d.]+(e[-+]?\d+)?([, ]+-?[\d.]+(e[-+]?\d+)?)*$", re.IGNORECASE)



def schema_note(path: tuple[str, ...]) -> str:
    """' (default D; one of a, b)' for the scenario key at path, read from the settings dataclasses (their
    defaults and Literal choices) and the registries (planners, back ends): the one place they are written."""
    import dataclasses
    import typing

    from ..pipeline import Scenario

    kind, default = Scenario, None
    for key in path:
        f = kind.__dataclass_fields__[key]
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        hint = typing.get_type_hints(kind, include_extras=True)[key]
        kind = type(default) if dataclasses.is_dataclass(default) else None
    choices = []
    for t in [hint, *typing.get_args(hint)]:
        t = typing.get_args(t)[0] if typing.get_origin(t) is typing.Annotated else t
        if typing.get_origin(t) is typing.Literal:
            choices = [a for arg in typing.get_args(t) for a in (arg if isinstance(arg, tuple) else (arg,))]
    if path == ("planning", "planner"):
        default = default.label()
    if path == ("trajectory", "solver"):
        from ..trajectory.solvers import solver_names

        choices = list(solver_names())
    if path == ("trajectory", "qp", "minimize"):
        from ..trajectory.qp import DERIVATIVES

        default = next((k for k, v in DERIVATIVES.items() if v == default), default)
        choices = list(DERIVATIVES)
    shown = "none" if default is None else "true" if default is True else "false" if default is False else default
    text = f"default {shown}" + (f"; one of {', '.join(map(str, choices))}" if choices else "")
    return f" ({text})"


class SchemaHelpFormatter(argparse.HelpFormatter):
    """Help texts end with the schema's default (and choices) of every option that sets a scenario field, read
    when help is shown (the settings types are imported only then)."""

    def _get_help_string(self, action):
        text = action.help or ""
        path = FLAGS.get(action.dest)
        if path is not None and action.option_strings:
            try:
                text += schema_note(path)
            except (KeyError, ImportError):  # a field the schema does not have: say nothing rather than guess
                pass
        return text


def out_dir(text: str) -> Path:
    """--out's type: a directory name (an empty one, which Path turns into '.', is refused)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("'' is empty; give a directory name")
    return Path(text)

def join_negative_vectors(argv: list[str]) -> list[str]:
    """`--goal -0.59,6.81,0` -> `--goal=-0.59,6.81,0`: argparse takes a value that starts with '-' and is not
    one plain number for an option, so a coordinate list with a leading minus needs joining."""
    out, i = [], 0
    while i < len(argv):
        a = argv[i]
        if a in VECTOR_OPTIONS and i + 1 < len(argv) and argv[i + 1].startswith("-") and \
                _NUMBER_LIST.match(argv[i + 1].strip()):
            out.append(f"{a}={argv[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out


def _vec3(text: str, what: str) -> tuple[float, float, float]:
    parts = [p for p in text.replace(" ", ",").split(",") if p]
    try:
        v = tuple(float(p) for p in parts)
    except ValueError:
        raise ConfigError(f"{what} {text!r}: expected three numbers like 1.0,2.0,3.0") from None
    if len(v) != 3:
        raise ConfigError(f"{what} {text!r}: expected three numbers like 1.0,2.0,3.0, got {len(v)}")
    return v


def robot_from_args(args):
    """Robot from --robot SX,SY,SZ (full size, m) and --margin M (m), validated by the schema."""
    from ..schema import load
    from ..world import Robot

    over = scenario_overrides(args).get("robot", {})
    return load(Robot, over, "command line", label=lambda path: _flag_label(("robot", *path)))


def query_from_args(args, world):
    """Query from --query FILE or --start/--goal (override the file's), else the world's own."""
    from ..pipeline import QuerySettings
    from ..schema import load
    from ..world import Query

    q = scenario_overrides(args).get("query", {})
    load(QuerySettings, q, "command line", label=lambda path: _flag_label(("query", *path)))  # its ranges
    if q.get("start") is not None:
        return Query(q["start"], q["goal"], q.get("goal_tolerance", 0.0))
    return world.query


def scenario_overrides(args) -> dict:
    """The scenario keys the user's options set, as a nested mapping (nothing for options not given)."""
    out: dict = {}

    def put(path, value):
        d = out
        for k in path[:-1]:
            d = d.setdefault(k, {})
        d[path[-1]] = value

    for dest, path in FLAGS.items():
        v = getattr(args, dest, None)
        if v is not None and v is not False:
            put(path, v)
    if getattr(args, "robot", None) is not None:
        size = _vec3(args.robot, "--robot")
        if min(size) <= 0:
            raise ConfigError(f"--robot {args.robot!r}: sizes must be > 0 m")
        put(("robot", "half_extents"), tuple(x / 2 for x in size))
    start, goal, qfile = getattr(args, "start", None), getattr(args, "goal", None), getattr(args, "query", None)
    if qfile:
        if start is not None or goal is not None:
            raise ConfigError("give --query FILE or --start/--goal, not both")
        from ..world import load_query

        q = load_query(qfile)
        start, goal = ",".join(map(str, q.start)), ",".join(map(str, q.goal))
    if (start is None) != (goal is None):
        raise ConfigError("give both --start and --goal, or neither (then the map's own are used)")
    if start is not None:
        put(("query", "start"), _vec3(start, "--start"))
        put(("query", "goal"), _vec3(goal, "--goal"))
    if getattr(args, "qp_limits", False):  # the scaled allocation with the limits also inside the QP
        from ..trajectory.optimise import TrajectorySettings

        d = TrajectorySettings()
        put(("trajectory", "qp", "vmax"), args.vmax if args.vmax is not None else d.vmax)
        put(("trajectory", "qp", "amax"), args.amax if args.amax is not None else d.amax)
    return out


def _flag_label(path: tuple) -> str:
    """A scenario key path as the option that sets it (for error messages)."""
    for dest, p in FLAGS.items():
        if tuple(p) == tuple(path):
            return "--" + dest.replace("_", "-")
    return {("robot", "half_extents"): "--robot", ("query", "start"): "--start",
            ("query", "goal"): "--goal"}.get(tuple(path), ".".join(map(str, path)))





def scenario_from_args(args, stages: tuple[str, ...] | None, tree: bool = True, base: dict | None = None):
    """The Scenario the options describe: a scenario TOML given as the map plus the options as overrides, or
    the map with the options; stages to run (None: the scenario's own); base: settings under the options (over
    the TOML's); validated (schema + check_scenario) before any work."""
    from ..pipeline import Scenario, check_scenario, load_scenario, merge
    from ..schema import load

    over = merge(base, scenario_overrides(args)) if base else scenario_overrides(args)
    if stages is not None:
        over["stages"] = list(stages)
    if not tree:
        over.setdefault("planning", {})["tree"] = False
    toml = str(args.map).endswith(".toml")
    planning = over.get("planning", {})
    if "iterations" in planning and "time_limit" not in planning and not (toml and _file_sets_time(args.map)):
        planning["time_limit"] = None  # --iterations without --time: the iteration budget alone (no 1 s default)
    if toml:
        return load_scenario(args.map, over)
    s = load(Scenario, {"world": shipped_or_path(args.map), **over}, "command line", label=_flag_label)
    check_scenario(s)
    return s


def _file_sets_time(path) -> bool:
    """The scenario TOML sets [planning] time_limit itself (a file that cannot be read says no: loading it
    refuses it with its own message)."""
    try:
        planning = read_toml(Path(path), "scenario file").get("planning")
    except QuadplanError:
        return False
    return isinstance(planning, dict) and "time_limit" in planning


def add_world_options(p: argparse.ArgumentParser) -> None:
    """Robot, margin and query options shared by every command that takes a map."""
    p.add_argument("--robot", metavar="SX,SY,SZ", help="robot box size in m (default 0.10,0.10,0.05)")
    p.add_argument("--margin", type=float, help="safety margin in m")
    p.add_argument("--start", metavar="X,Y,Z", help="start position in m (overrides the map's)")
    p.add_argument("--goal", metavar="X,Y,Z", help="goal position in m (overrides the map's)")
    p.add_argument("--query", metavar="FILE", help="a start/goal file ('start x y z' / 'goal x y z' lines)")
    p.add_argument("--goal-tolerance", type=float, help="how close to the goal counts as reached, m")
    p.add_argument("--clip", action="store_true", help="clip boxes that stick out of the boundary")


def add_plan_options(p: argparse.ArgumentParser) -> None:
    """Options of the planning stage (shared by plan, traj, fly and run)."""
    add_world_options(p)
    p.add_argument("--planner", help="NAME or NAME:key=value,... (see `quadplan planners`)")
    p.add_argument("--time", type=float, help="planning time limit in s (with --iterations, whichever ends first)")
    p.add_argument("--iterations", type=int,
                   help="planning iteration limit; without --time there is then no time limit (a scenario file's "
                        "own time_limit stays)")
    p.add_argument("--seed", type=int, help="random seed (> 0); with --iterations the path is reproducible")
    p.add_argument("--space", help="state space")
    p.add_argument("--objective", help="what the planner minimises")
    p.add_argument("--tree", action="store_true", help="also write the planner's tree (tree.csv)")
    p.add_argument("--out", type=out_dir, help="output directory")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")


def add_traj_options(p: argparse.ArgumentParser) -> None:
    """Options of the trajectory stage."""
    p.add_argument("--path", type=Path, help="use this path.csv instead of planning")
    p.add_argument("--durations", type=Path,
                   help="solve the QP once at the piece durations of this trajectory.json (no allocation, no "
                        "scaling): every back end on one identical instance, its answer certified")
    p.add_argument("--preset",
                   help="formulation preset; 'report' is the founding report's (degree 7, snap, C3, sampled bounds)")
    p.add_argument("--order", type=int, help="polynomial degree")
    p.add_argument("--minimize", help="derivative to minimise")
    p.add_argument("--continuity", type=int,
                   help="continuity order at interior waypoints (none: the most the degree allows)")
    p.add_argument("--solver", help="QP back end (see `quadplan solvers`)")
    p.add_argument("--corridor",
                   help="corridor: bernstein (boxes grown around each segment), decomposition (the exact "
                        "free-space boxes the path passes through), sampled, none")
    p.add_argument("--waypoints", help="waypoints fixed or free inside the corridor")
    p.add_argument("--max-piece", type=float,
                   help="longest corridor piece in m (shorter pieces: closer to time-optimal, more to solve)")
    p.add_argument("--max-pieces", type=int,
                   help="on a path longer than this many --max-piece lengths, pieces grow to its length / this "
                        "(default 64: a long trajectory's allocation stays bounded)")
    p.add_argument("--limit-parts", type=int,
                   help="enforce the v/a limits on the control points of this many sub-intervals of each piece "
                        "(de Casteljau, 1..8): a tighter hull, more cones")
    p.add_argument("--limit-refine", type=int,
                   help="optimised / min-time allocation: once converged, put the limits of the pieces where they "
                        "bind on this many sub-intervals and go on (2..8; closer to time-optimal, 2-4 x the CPU)")
    p.add_argument("--bound-nodes", type=int,
                   help="SOCP solves the certified lower bound on the duration may use (branch and bound over the "
                        "free boxes; 0: no bound)")
    p.add_argument("--vmax", type=float, help="speed limit in m/s")
    p.add_argument("--amax", type=float, help="acceleration limit in m/s^2")
    p.add_argument("--time-allocation",
                   help="optimised (durations minimise cost + weight x time, limits as cones in the QP), "
                        "min-time (the weight driven up until the limits bind), scaled (trapezoid times, one "
                        "uniform scaling: the first build's method); none: the back end's own")
    p.add_argument("--time-weight", type=float,
                   help="price of time against the derivative cost, dimensionless")
    p.add_argument("--max-resolves", type=int,
                   help="a guard on the allocation's QP solves (none: 150, or 300 for min-time; it stops on "
                        "convergence first)")
    p.add_argument("--solver-time", type=float, help="wall-time limit per back-end solve in s")
    p.add_argument("--qp-limits", action="store_true",
                   help="scaled allocation: also put the v/a limits into the QP (cones where the back end has them)")
    p.add_argument("--refine-times", action="store_true",
                   help="scaled allocation: redistribute segment times to lower the cost")
    p.add_argument("--rate", type=float, default=100.0, help="samples.csv rate in Hz, 0.1..10000 (default 100)")


def add_fly_options(p: argparse.ArgumentParser) -> None:
    """Options of the flight stage."""
    p.add_argument("--trajectory", type=Path, help="fly this trajectory.json instead of planning/optimising")
    p.add_argument("--vehicle", help="vehicle preset name (tello, course-starter) or TOML file")
    p.add_argument("--controller", help="flight controller (`quadplan controllers`)")
    p.add_argument("--gains", help="gains preset name or TOML file (none: the vehicle's own for the controller)")
    p.add_argument("--dt", type=float, help="simulation step in s, 1e-5..0.05")


def check_rate(rate: float) -> float:
    """The samples.csv rate (Hz), refused outside 0.1..10000 (a bad value would allocate without bound)."""
    if not (0.1 <= rate <= 10_000):
        raise ConfigError(f"--rate {rate}: must be within 0.1..10000 Hz")
    return rate
