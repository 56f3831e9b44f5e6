"""The `quadplan` command. Every QuadplanError becomes one line on stderr and exit status 2."""

from __future__ import annotations

import argparse
import difflib
import importlib
import os
import re
import sys
from pathlib import Path

from .. import __version__
from ..errors import QuadplanError
from ..outputs import check_out
from ..world.shipped import copy_examples
from .args import (
    DeferredParser,
    SchemaHelpFormatter,
    add_fly_options,
    add_plan_options,
    add_traj_options,
    add_world_options,
    join_negative_vectors,
    materialise,
    out_dir,
)

DESCRIPTION = ("Plan (OMPL), optimise (minimum-snap QP) and fly (quadrotor simulation) through 3-D worlds of boxes, "
               "and benchmark planners, orders and solvers. Start with `quadplan run map1 --out out/run1`; "
               "`quadplan COMMAND --help` for a command's options. Exit status: 0 success, 1 a stage ran and "
               "failed, 2 bad input (nothing run).")


class _Parser(DeferredParser):
    """argparse with the toolkit's error style (one line on stderr naming the option, exit status 2) and help
    texts that end with each scenario option's default and choices, read from the schema (args.py); the settings
    options are generated from the settings records when a command parses (args.DeferredParser)."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", SchemaHelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        m = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)", message)
        if m:  # a misspelt command: name the nearest (argparse before 3.12 does not)
            names = re.findall(r"[\w-]+", m.group(2))
            close = difflib.get_close_matches(m.group(1), names, n=1, cutoff=0.6)
            if close:
                message += f"; did you mean {close[0]!r}?"
        m = re.search(r"unrecognized arguments: (--[\w-]+)", message)
        if m:  # a misspelt option: the nearest option of the command given (never one it rejects), or its commands
            message += self._option_hint(m.group(1).split("=")[0])
        sys.stderr.write(f"quadplan: error: {message} (see `{self.prog} --help`)\n")
        sys.exit(2)

    def parse_known_args(self, args=None, namespace=None):
        namespace, extras = super().parse_known_args(args, namespace)
        self.__dict__["_command"] = getattr(namespace, "command", None)  # which command's options a hint names
        return namespace, extras

    def _option_hint(self, given: str) -> str:
        """'; did you mean X?' with X the nearest option of the command given or, when closer, another command's
        said with the commands that take it (`traj --no-file` was sent to run's --no-files as if traj took it);
        an option of other commands only is said to be theirs."""
        mine, others = [o for a in self._actions for o in a.option_strings if o.startswith("--")], {}
        for sub in self._subparsers._group_actions if self._subparsers else []:
            for name, parser in getattr(sub, "choices", {}).items():
                if isinstance(parser, DeferredParser):
                    parser._materialise()
                for o in (o for a in _all_actions(parser) for o in a.option_strings if o.startswith("--")):
                    if name == self.__dict__.get("_command"):
                        mine.append(o)
                    else:
                        others.setdefault(o, []).append(name)
        if given in others and given not in mine:  # a real option, of other commands than the one given
            return f"; {given} is an option of `quadplan {'`, `quadplan '.join(others[given])}` only"
        own, elsewhere = (_nearest(given, set(names) - {given}) for names in (mine, set(others) - set(mine)))
        if own[0] and own[1] >= elsewhere[1]:
            return f"; did you mean {own[0]!r}?"
        if elsewhere[0]:  # closer than any of this command's: said with the commands that take it
            takers = "`, `quadplan ".join(others[elsewhere[0]])
            return f"; did you mean {elsewhere[0]!r} (an option of `quadplan {takers}`)?"
        return ""


def _nearest(given: str, names) -> tuple[str | None, float]:
    """The name nearest to `given` (difflib's ratio, at least 0.6) and its ratio, or (None, 0)."""
    close = difflib.get_close_matches(given, sorted(names), n=1, cutoff=0.6)
    return (close[0], difflib.SequenceMatcher(None, given, close[0]).ratio()) if close else (None, 0.0)


def _all_actions(parser: argparse.ArgumentParser) -> list:
    """A parser's actions and those of its subcommands (`maps check`'s options count as the maps command's)."""
    actions = list(parser._actions)
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for sub in a.choices.values():
                if isinstance(sub, DeferredParser):
                    sub._materialise()
                actions += _all_actions(sub)
    return actions


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the `quadplan` command."""
    parser = _Parser(prog="quadplan", description=DESCRIPTION)
    parser.add_argument("--version", action="version", version=f"quadplan {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    maps = sub.add_parser("maps", help="list, check and convert world files")
    msub = maps.add_subparsers(dest="maps_command", required=True)
    p = msub.add_parser("list", help="the maps shipped in maps/")
    p.set_defaults(handler="maps:_cmd_maps_list")
    p = msub.add_parser("check", help="bounds, boxes, occupancy, start/goal validity and whether the free space "
                                      "connects them (exit 1 if not) for world files")
    p.add_argument("files", nargs="+", help="world files (.txt/.json) or shipped maps by name (map1, city)")
    add_world_options(p)
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(handler="maps:_cmd_maps_check")
    p = msub.add_parser("convert", help="convert text <-> JSON by the output's extension")
    p.add_argument("input", help="the world file to read (.txt or .json)")
    p.add_argument("output", help="the file to write; its extension (.txt or .json) picks the format")
    p.add_argument("--clip", action="store_true", help="clip boxes that stick out of the boundary")
    p.set_defaults(handler="maps:_cmd_maps_convert")

    register_commands(sub)
    return parser


def register_commands(sub) -> None:
    """Add the listing, stage and benchmark subcommands to the `quadplan` parser."""
    p = sub.add_parser("planners", help="list the planners, their capabilities and parameters")
    p.add_argument("--json", action="store_true", help="print the registry as JSON")
    p.set_defaults(handler="listing:_cmd_planners")
    p = sub.add_parser("plan", help="plan a path with OMPL (or report-rrtstar)")
    p.add_argument("map", help="world file (.txt or .json)")
    add_plan_options(p)
    p.set_defaults(handler="stages:_cmd_plan")
    p = sub.add_parser("solvers", help="list the trajectory QP back ends and what each can honour")
    p.add_argument("--json", action="store_true", help="print the registry as JSON")
    p.set_defaults(handler="listing:_cmd_solvers")
    p = sub.add_parser("controllers", help="list the flight controllers, their loops and default gains")
    p.add_argument("--json", action="store_true", help="print the listing as JSON")
    p.set_defaults(handler="listing:_cmd_controllers")
    p = sub.add_parser("traj", help="plan, then optimise a minimum-snap (or other) trajectory")
    p.add_argument("map", help="world file (.txt or .json)")
    add_plan_options(p)
    add_traj_options(p)
    p.set_defaults(handler="stages:_cmd_traj")
    p = sub.add_parser("fly", help="plan, optimise and fly a trajectory in the quadrotor simulator")
    p.add_argument("map", help="world file (.txt or .json)")
    add_plan_options(p)
    add_traj_options(p)
    add_fly_options(p)
    p.set_defaults(handler="stages:_cmd_fly")
    p = sub.add_parser("run", help="the whole pipeline on a map or a scenario TOML, with files and figures")
    p.add_argument("map", help="world file (.txt/.json) or scenario (.toml)")
    add_plan_options(p)
    add_traj_options(p)
    add_fly_options(p)
    p.add_argument("--video", action="store_true", help="also render the flight animation (MP4, else GIF)")
    p.add_argument("--html", action="store_true",
                   help="also write run.html: the run in interactive 3-D, one self-contained file (needs plotly)")
    p.add_argument("--speed", type=float, default=4.0,
                   help="animation speed-up, 1 = real time (default 4: a 20 s flight is a 5 s clip)")
    p.add_argument("--follow", type=float, help="animation: a follow camera of this size in m (default: whole map)")
    p.add_argument("--body-scale", type=float,
                   help="animation: draw the quadrotor this many times its real size (default: visible at map scale)")
    p.add_argument("--format", default="png", choices=["png", "svg", "pdf"], help="figure format")
    p.add_argument("--no-files", action="store_true",
                   help="write nothing, print the summary only (without it and without --out, the run's files go "
                        "to out/<map>-<date>-<time>)")
    p.set_defaults(handler="stages:_cmd_run")
    p = sub.add_parser("demo", help="the four assignment maps end to end, with a summary table")
    p.add_argument("--out", type=out_dir, default=Path("out/demo"), help="output directory (default: out/demo)")
    p.add_argument("--maps", default="map1,map2,map3,map4",
                   help="shipped maps by name, comma-separated (default: map1,map2,map3,map4)")
    p.add_argument("--seed", type=int, default=1, help="OMPL's seed (> 0; default 1)")
    p.add_argument("--iterations", type=int, default=3000,
                   help="RRT*'s iteration budget (default 3000): with the seed, the same numbers on every run and "
                        "machine")
    p.add_argument("--no-video", action="store_true", help="skip the MP4s")
    p.add_argument("--quiet", action="store_true", help="print nothing")
    p.set_defaults(handler="demo:_cmd_demo")
    p = sub.add_parser("bench", help="run a sweep (TOML) into an SQLite database Planner Arena opens")
    p.add_argument("config", help="the sweep file (TOML; `quadplan examples DIR` copies the ready ones)")
    p.add_argument("--db", type=Path, default=Path("out/bench.db"),
                   help="the SQLite database the runs go to (Planner Arena opens it; default: out/bench.db)")
    p.add_argument("--workers", type=int, help="parallel runs (default: the number of cores)")
    p.add_argument("--scheduler", help="Dask: 'local' (a LocalCluster) or tcp://HOST:PORT")
    p.add_argument("--resume", action="store_true", help="skip the runs already stored")
    p.add_argument("--retry-failed", action="store_true",
                   help="with --resume: run the crashed and timed-out runs again (their rows are replaced)")
    p.add_argument("--dry-run", action="store_true", help="print the expanded grid and its size")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    p.set_defaults(handler="bench:_cmd_bench")
    p = sub.add_parser("report", help="HTML and Markdown comparison report of a benchmark database")
    p.add_argument("db", type=Path, help="a database `quadplan bench` wrote")
    p.add_argument("--out", type=out_dir, default=Path("out/report"),
                   help="where report.html, report.md and the figures go (default: out/report)")
    p.add_argument("--baseline",
                   help="planner the others are compared with (default: report-rrtstar, where the database has it)")
    p.set_defaults(handler="bench:_cmd_report")
    p = sub.add_parser("export", help="export a benchmark database (OMPL log, tidy CSV or Parquet)")
    p.add_argument("db", type=Path, help="a database `quadplan bench` wrote")
    p.add_argument("--format", default="csv", choices=["ompl-log", "csv", "parquet"],
                   help="ompl-log (what ompl_benchmark_statistics reads), csv or parquet (the tidy tables of "
                        "quadplan.results); default: csv")
    p.add_argument("--out", type=out_dir, default=Path("out/export"), help="output directory (default: out/export)")
    p.set_defaults(handler="bench:_cmd_export")
    p = sub.add_parser("examples", help="copy the example sweeps and notebooks to a directory (they run from there)")
    p.add_argument("dir", type=out_dir, help="where: DIR/sweeps/*.toml and DIR/notebooks/*.ipynb")
    p.add_argument("--force", action="store_true", help="replace files of the same names")
    p.set_defaults(handler="main:_cmd_examples")
    p = sub.add_parser("completion", help="print a shell completion script: eval \"$(quadplan completion bash)\"")
    p.add_argument("shell", choices=["bash", "zsh", "tcsh"], help="the shell the script is for")
    p.set_defaults(handler="main:_cmd_completion")


def _cmd_examples(args) -> int:
    check_out(args.dir)
    files = copy_examples(args.dir, force=args.force)
    sweeps = [f for f in files if f.suffix == ".toml"]
    print(f"copied {len(sweeps)} sweeps and {len(files) - len(sweeps)} notebooks to {args.dir}; e.g.\n"
          f"  quadplan bench {args.dir / 'sweeps' / 'small.toml'} --db {args.dir / 'small.db'}\n"
          f"  jupyter lab {args.dir / 'notebooks'}")
    return 0


def _cmd_completion(args) -> int:
    """The completion script for the shell, generated from this very parser by shtab (every subcommand and
    option; a file argument completes file names)."""
    import shtab

    parser = build_parser()
    materialise(parser)  # every command's settings options, which its parser adds when it first parses
    print(shtab.complete(parser, shell=args.shell, root_prefix="quadplan"))
    return 0


def handler(args: argparse.Namespace):
    """The function of the command parsed: its `handler` default names it as 'module:function' of quadplan.cli,
    imported only now, so that a command pays for the modules it runs and nothing else (`--help` and the
    listings import no stage)."""
    module, _, name = args.handler.partition(":")
    return getattr(importlib.import_module(f"{__package__}.{module}"), name)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `quadplan` console script."""
    parser = build_parser()
    args = parser.parse_args(join_negative_vectors(sys.argv[1:] if argv is None else list(argv)))
    try:
        return int(handler(args)(args) or 0)
    except QuadplanError as e:
        print(f"quadplan: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as e:  # Ctrl-C, or a sweep's SIGINT/SIGTERM handler (its name in args)
        print("quadplan: interrupted" + (f" ({e.args[0]})" if e.args else ""), file=sys.stderr)
        return 143 if e.args and e.args[0] == "SIGTERM" else 130
    except BrokenPipeError:  # `quadplan planners | head`: the reader left; stop quietly (Python's recipe)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


def entry() -> None:
    """The console script: main(), then leave without the interpreter's teardown (~0.25 s of finalising OMPL,
    numba and the module graph after every file is closed and both streams are flushed)."""
    rc = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(rc)


if __name__ == "__main__":
    entry()
