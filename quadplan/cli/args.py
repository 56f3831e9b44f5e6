"""The command line's options and the one mapping from them to a Scenario (quadplan.schema validates it).

The options that set scenario fields are generated from the settings records (quadplan.schema.records: each
field's flag, type, help and unit, declared once on its dataclass); each defaults to None, so only what the user
typed overrides the scenario TOML or the schema's own defaults; flags() says which field each one sets. The
defaults and ranges quoted in the help texts are the records' (one place). Vectors (--robot, --start, --goal),
--query and --tree are written here by hand.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from ..errors import ConfigError, QuadplanError
from ..tomlfile import read_toml
from ..world.shipped import SHIPPED_MAPS as MAPS_DIR  # noqa: F401  (shipped with the package)
from ..world.shipped import shipped_or_path  # noqa: F401  (a world argument: a path or a shipped map)

VECTOR_OPTIONS = ("--start", "--goal", "--robot")
_NUMBER_LIST = re.compile(r"^-?[\d.]+(e[-+]?\d+)?([, ]+-?[\d.]+(e[-+]?\d+)?)*$", re.IGNORECASE)


class _NoneValue:
    """An option's value 'none': the setting's None (e.g. --time-allocation none: the back end's own)."""

    def __repr__(self) -> str:
        return "none"


NONE = _NoneValue()


def setting_records(*sections: str) -> tuple:
    """The settings records (quadplan.schema.records of Scenario) under the given top-level keys, in declaration
    order (all of them without sections)."""
    from ..pipeline import Scenario
    from ..schema import records

    return tuple(r for r in records(Scenario) if not sections or r.path[0] in sections)


def flags() -> dict[str, tuple[str, ...]]:
    """{option dest: the scenario key path it sets} of every option generated from a settings record."""
    return {r.dest: r.path for r in setting_records() if r.flag is not None and not r.manual}


def _record(path: tuple[str, ...]):
    return next(r for r in setting_records() if r.path == tuple(path))


def record_choices(rec) -> list:
    """The values a settings record allows by name: those of the registry that owns them (its names(): QP back
    ends, controllers, the minimised derivative's names), else its Literal's."""
    return list(rec.names()) if rec.names is not None else list(rec.choices)


def spelled(value) -> str:
    """A default as the user writes it: none, true, false, [a, b], or the value."""
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, tuple | list):
        return "[" + ", ".join(spelled(v) for v in value) + "]"
    return str(value)


def schema_note(path: tuple[str, ...]) -> str:
    """' (default D; one of a, b)' or ' (default D; lo..hi)' for the scenario key at path, read from its
    settings record (the dataclass's default, Literal choices and range) and the registries (back ends)."""
    rec = _record(path)
    choices = record_choices(rec)
    text = f"default {spelled(rec.default)}" + (f"; one of {', '.join(map(str, choices))}" if choices else
                                                f"; {rec.range}" if rec.range else "")
    return f" ({text})"


class SchemaHelpFormatter(argparse.HelpFormatter):
    """Help texts end with the schema's default (and choices) of every option that sets a scenario field, read
    when help is shown (the settings types are imported only then)."""

    def _get_help_string(self, action):
        text = action.help or ""
        path = getattr(action, "setting", None)  # set on the options made from settings records (no look-up here:
        if path is not None and action.option_strings:  # the top-level help imports no settings)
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

    for dest, path in flags().items():
        v = getattr(args, dest, None)
        if v is not None:
            put(path, None if v is NONE else v)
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
    rec = next((r for r in setting_records() if r.path == tuple(path)), None)
    return rec.flag if rec is not None and rec.flag else ".".join(map(str, path))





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


class DeferredParser(argparse.ArgumentParser):
    """An ArgumentParser whose settings options are added when it first parses or shows its help: reading the
    settings records imports the stages' modules, which a command that does not run them does not pay for."""

    def defer(self, add) -> None:
        """Call add() before the first parse or help."""
        self.__dict__.setdefault("_deferred", []).append(add)

    def _materialise(self) -> None:
        pending = self.__dict__.pop("_deferred", [])
        for add in pending:
            add()

    def parse_known_args(self, args=None, namespace=None):
        self._materialise()
        return super().parse_known_args(args, namespace)

    def format_help(self) -> str:
        self._materialise()
        return super().format_help()


def materialise(parser: argparse.ArgumentParser) -> None:
    """Add the deferred settings options of the parser and of every subcommand under it (for what reads the
    whole parser at once: shell completion, the documentation's reference)."""
    if isinstance(parser, DeferredParser):
        parser._materialise()
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for sub in a.choices.values():
                materialise(sub)


def _later(p: argparse.ArgumentParser, add) -> None:
    if isinstance(p, DeferredParser):
        p.defer(add)
    else:
        add()


def _optional(kind):
    """An option's type for a setting that may be None: 'none' is its None."""
    def parse(text: str):
        return NONE if text.strip().lower() == "none" else kind(text)

    parse.__name__ = kind.__name__  # argparse names the type in its message ('invalid int value')
    return parse


def add_setting_options(p: argparse.ArgumentParser, *sections: str) -> None:
    """One option per settings record under the given top-level keys (its flag, type, help and unit from the
    record; the default and range said by the help formatter). Options default to None: only what the user
    typed overrides the scenario. A switch has its --no- form; a setting that may be None takes 'none'."""
    for r in setting_records(*sections):
        if r.flag is None or r.manual:
            continue
        text = r.help + (f", {r.unit}" if r.unit else "")
        if r.kind is bool:
            a = p.add_argument(r.flag, dest=r.dest, action=argparse.BooleanOptionalAction, default=None, help=text)
        else:
            kind = r.kind if r.kind in (int, float) else str
            a = p.add_argument(r.flag, dest=r.dest, type=_optional(kind) if r.optional else kind, help=text)
        a.setting = r.path  # the scenario key it sets (SchemaHelpFormatter adds its default and range)


def add_world_options(p: argparse.ArgumentParser) -> None:
    """Robot, margin and query options shared by every command that takes a map."""
    p.add_argument("--robot", metavar="SX,SY,SZ", help="robot box size in m (default 0.10,0.10,0.05)")
    p.add_argument("--start", metavar="X,Y,Z", help="start position in m (overrides the map's)")
    p.add_argument("--goal", metavar="X,Y,Z", help="goal position in m (overrides the map's)")
    p.add_argument("--query", metavar="FILE", help="a start/goal file ('start x y z' / 'goal x y z' lines)")
    _later(p, lambda: add_setting_options(p, "clip", "robot", "query"))


def add_plan_options(p: argparse.ArgumentParser) -> None:
    """Options of the planning stage (shared by plan, traj, fly and run)."""
    add_world_options(p)
    p.add_argument("--tree", action="store_true", help="also write the planner's tree (tree.csv)")
    p.add_argument("--out", type=out_dir, help="output directory")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    _later(p, lambda: add_setting_options(p, "planning"))


def add_traj_options(p: argparse.ArgumentParser) -> None:
    """Options of the trajectory stage."""
    p.add_argument("--path", type=Path, help="use this path.csv instead of planning")
    p.add_argument("--durations", type=Path,
                   help="solve the QP once at the piece durations of this trajectory.json (no allocation, no "
                        "scaling): every back end on one identical instance, its answer certified")
    p.add_argument("--qp-limits", action="store_true",
                   help="scaled allocation: also put the v/a limits into the QP (cones where the back end has them)")
    p.add_argument("--rate", type=float, default=100.0, help="samples.csv rate in Hz, 0.1..10000 (default 100)")
    _later(p, lambda: add_setting_options(p, "trajectory"))


def add_fly_options(p: argparse.ArgumentParser) -> None:
    """Options of the flight stage."""
    p.add_argument("--trajectory", type=Path, help="fly this trajectory.json instead of planning/optimising")
    _later(p, lambda: add_setting_options(p, "flight"))


def check_rate(rate: float) -> float:
    """The samples.csv rate (Hz), refused outside 0.1..10000 (a bad value would allocate without bound)."""
    if not (0.1 <= rate <= 10_000):
        raise ConfigError(f"--rate {rate}: must be within 0.1..10000 Hz")
    return rate
