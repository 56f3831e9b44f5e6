"""The documentation's reference pages, generated from the code: the settings reference (every field of every
settings dataclass: its TOML key, CLI flag, sweep axis, unit, range, default and help) and the command-line
reference (every command and option of `quadplan`'s argparse parser).

`settings_rows()` and `cli_rows()` return the rows (frozen dataclasses), `settings_markdown()` and
`cli_markdown()` the pages; docs/hooks.py writes the pages into the site when mkdocs builds it (they are never
committed). Everything the reference reads comes through `sources()`, the one function to rewire when the
settings gain per-field records.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import re
import textwrap
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache

from annotated_types import Ge, Gt, Le, Lt

from .schema import Validated

UNITS = ("m/s^2", "m/s", "rad/s", "Hz", "m", "s")  # the units a field's help or comment may state, longest first


@dataclass(frozen=True)
class Section:
    """A settings dataclass and where its fields live: prefix is the TOML key path of its table (() for the
    top level of a scenario file), file what kind of file takes it ('scenario' or 'sweep')."""

    cls: type
    prefix: tuple[str, ...]
    file: str


@dataclass(frozen=True)
class Sources:
    """What the reference is generated from: the settings sections; flag(path), the CLI option that sets a
    scenario key path ('--order'; '' for none); axes, each dotted key's sweep spelling where it has an axis of
    its own ('[trajectory] orders'); grid_sections, the scenario sections a sweep's [grid] takes as dotted keys;
    parser, the `quadplan` argument parser; default(path), the default and choices of a scenario key as the
    CLI's help shows them; notes, {dotted key: (unit, help)} for the fields whose unit and meaning the code does
    not state beside them (neither a flag's help nor the dataclass's docstring says them)."""

    sections: tuple[Section, ...]
    flag: typing.Callable[[tuple[str, ...]], str]
    axes: Mapping[str, str]
    grid_sections: tuple[str, ...]
    parser: argparse.ArgumentParser
    default: typing.Callable[[tuple[str, ...]], tuple[str, list]]
    notes: Mapping[str, tuple[str, str]]


def sources() -> Sources:
    """The current code's tables (quadplan.schema's dataclasses, cli/args.FLAGS, bench/config's sweep axes):
    the one place the reference reads them."""
    from .bench.config import _OWN_AXIS, RandomQueries, SweepSection
    from .cli.args import _flag_label, schema_default
    from .cli.main import build_parser
    from .pipeline import Scenario

    def flag(path: tuple[str, ...]) -> str:
        label = _flag_label(path)
        return label if label.startswith("--") else ""

    sections = (*_scenario_sections(Scenario, ()),
                Section(SweepSection, ("sweep",), "sweep"), Section(RandomQueries, ("sweep", "queries"), "sweep"))
    return Sources(sections, flag, dict(_OWN_AXIS), ("robot", "query", "planning", "trajectory", "flight"),
                   build_parser(), schema_default, FIELD_NOTES)


# what the code says of these fields only where it uses them (trajectory/optimise.py, trajectory/qp.py,
# flight/simulate.py, bench/config.py), or, for half_extents, what its flag's help does not: their unit and
# meaning, until each field carries its own record
FIELD_NOTES = {
    "robot.half_extents": ("m", "half the robot box's size on each axis (--robot takes the full size)"),
    "trajectory.scale_to_limits": ("", "scaled allocation: slow the solved trajectory down uniformly until it meets "
                                       "vmax and amax (false: keep it as solved)"),
    "trajectory.corridor_grow": ("m", "how far a corridor box may grow beyond its segment on each side"),
    "trajectory.check_samples": ("", "samples per piece of the dense check of corridor violation and collision"),
    "trajectory.recover": ("", "when the QP is certified infeasible, solve again with the waypoints freed inside the "
                               "corridor overlaps, then with every segment split in two"),
    "trajectory.min_time_ratio": ("", "no piece's starting duration is below this fraction of the longest's"),
    "trajectory.qp.samples": ("", "samples per piece of the sampled corridor constraints (corridor 'sampled' or "
                                  "'none')"),
    "trajectory.qp.end_derivatives": ("", "derivatives set to zero at both ends (none: velocity, acceleration and "
                                          "jerk for degree >= 7, velocity and acceleration below)"),
    "trajectory.qp.vmax": ("m/s", "speed limit inside the QP on the velocity control points (none: none in the "
                                  "QP; the scaled allocation's --qp-limits sets it)"),
    "trajectory.qp.amax": ("m/s^2", "acceleration limit inside the QP on the acceleration control points (none: "
                                    "none in the QP; the scaled allocation's --qp-limits sets it)"),
    "trajectory.qp.limits": ("", "how the QP's limits bind: 'norm' (Euclidean-norm cones) or 'axis' (per-axis "
                                 "bounds)"),
    "flight.goal_position": ("m", "the goal is reached, after the trajectory's end, within this distance of it "
                                  "(and below goal_speed and goal_rate)"),
    "flight.goal_speed": ("m/s", "the speed below which the drone counts as stopped at the goal"),
    "flight.goal_rate": ("rad/s", "the body rate below which the drone counts as stopped at the goal"),
    "flight.max_speed": ("m/s", "a flight faster than this has diverged (the simulation stops)"),
    "flight.max_rate": ("rad/s", "a flight turning faster than this has diverged (the simulation stops)"),
    "sweep.name": ("", "the sweep's name (none: the file's name without .toml)"),
    "sweep.run_timeout": ("s", "each run's own timeout (none: 3 x the time limit, or 30 s, + 120 s)"),
}


def _scenario_sections(cls: type, prefix: tuple[str, ...]) -> list[Section]:
    """cls and every settings dataclass nested in it (a field whose default is one), depth first."""
    out = [Section(cls, prefix, "scenario")]
    for f in dataclasses.fields(cls):
        default = _field_default(f)
        if f.init and isinstance(default, Validated):
            out += _scenario_sections(type(default), (*prefix, f.name))
    return out


_MISSING = object()


def _field_default(f: dataclasses.Field):
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return _MISSING


@dataclass(frozen=True)
class SettingRow:
    """One settings field: key (the TOML key path, dotted), section (its dataclass), file ('scenario' or
    'sweep'), type, unit ('' when it has none), range (what values are allowed), default (as written in a
    file; 'required' when there is none), flag (the CLI option, '' when none), sweep (how a sweep varies it, ''
    when it cannot), help (what it means)."""

    key: str
    section: str
    file: str
    type: str
    unit: str
    range: str
    default: str
    flag: str
    sweep: str
    help: str


def settings_rows(src: Sources | None = None) -> list[SettingRow]:
    """Every field of every settings section (nested sections as their own fields), in declaration order."""
    src = src or sources()
    option_help = _option_help(src.parser)
    rows = []
    for sec in src.sections:
        hints = typing.get_type_hints(sec.cls, include_extras=True)
        comments = _field_comments(sec.cls)
        for f in dataclasses.fields(sec.cls):
            default = _field_default(f)
            if not f.init or isinstance(default, Validated):
                continue
            path = (*sec.prefix, f.name)
            key = ".".join(path)
            flag = src.flag(path) if sec.file == "scenario" else ""
            note_unit, note = src.notes.get(key, ("", ""))
            clause = _docstring_clause(sec.cls, f.name)
            help_text = note or option_help.get(flag, "") or clause or comments.get(f.name, "")
            shown, choices = _default_and_choices(src, sec, path, default)
            rows.append(SettingRow(
                key=key, section=sec.cls.__name__, file=sec.file, type=_type_name(hints[f.name]),
                unit=note_unit if key in src.notes else _unit(comments.get(f.name, ""),
                                                              _alias_comment(sec.cls, f.name), help_text, clause),
                range=_range(hints[f.name], choices), default=shown, flag=flag,
                sweep=_sweep(src, sec, key), help=help_text))
    return rows


def _default_and_choices(src: Sources, sec: Section, path, default) -> tuple[str, list]:
    if default is _MISSING:
        return "required", []
    if sec.file == "scenario":
        shown, choices = src.default(path)
        return (_spell(default) if isinstance(default, tuple) else shown), choices
    return _spell(default), []


def _spell(value) -> str:
    """A default as a TOML file writes it."""
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, tuple):
        return "[" + ", ".join(_spell(v) for v in value) + "]"
    return str(value)


def _sweep(src: Sources, sec: Section, key: str) -> str:
    if sec.file == "sweep":
        return "[sweep] " + key.split(".", 1)[1]
    if key in src.axes:
        own = src.axes[key]
        return own if own.startswith("[") else f"none ({own})"
    if key.split(".")[0] in src.grid_sections:
        return f'[grid] "{key}"'
    return ""


def _strip(t):
    """(the type inside Annotated, its metadata)."""
    if typing.get_origin(t) is typing.Annotated:
        return typing.get_args(t)[0], t.__metadata__
    return t, ()


def _parts(t) -> tuple[list, bool]:
    """The members of a union (X | None -> [X]) and whether None is one of them."""
    args = typing.get_args(t) if typing.get_origin(t) in (typing.Union, types.UnionType) else (t,)
    return [a for a in args if a is not type(None)], type(None) in args


def _type_name(t) -> str:
    members, optional = _parts(t)
    names = []
    for m in members:
        inner, _ = _strip(m)
        origin = typing.get_origin(inner)
        if origin is typing.Literal:
            names.append("choice")
        elif origin is tuple:
            args = typing.get_args(inner)
            if len(args) == 2 and args[1] is Ellipsis:
                names.append(f"list of {_type_name(args[0])}")
            else:
                names.append(f"{len(args)} x {_type_name(args[0])}")
        elif isinstance(inner, type):
            names.append({"PlannerSpec": "planner", "QPSettings": "table"}.get(inner.__name__, inner.__name__))
        else:
            names.append(str(inner))
    return " or ".join(names) + (" or none" if optional else "")


def _range(t, choices: list) -> str:
    """The allowed values: bounds from the annotated_types metadata, a Literal's or the registry's choices."""
    members, optional = _parts(t)
    out = []
    for m in members:
        inner, meta = _strip(m)
        if typing.get_origin(inner) is tuple:
            inner, meta = _strip(typing.get_args(inner)[0])
        if typing.get_origin(inner) is typing.Literal and not choices:
            choices = list(typing.get_args(inner))
        lo = next((f">= {_num(x.ge)}" for x in meta if isinstance(x, Ge)), None) or \
            next((f"> {_num(x.gt)}" for x in meta if isinstance(x, Gt)), None)
        hi = next((f"<= {_num(x.le)}" for x in meta if isinstance(x, Le)), None) or \
            next((f"< {_num(x.lt)}" for x in meta if isinstance(x, Lt)), None)
        bound = ", ".join(b for b in (lo, hi) if b)
        if bound:
            out.append(bound)
        elif any(getattr(x, "func", None) is not None for x in meta) and inner is float:
            out.append("finite")
    if choices:
        out.append("one of " + ", ".join(map(str, choices)))
    return "; ".join(out) + ("; or none" if optional and out else "none allowed" if optional else "")


def _num(x) -> str:
    """A bound as a reader writes it: 86,400, 1e-05, 0.01."""
    if float(x).is_integer() and abs(x) >= 1:
        return f"{int(x):,}"
    return f"{x:g}"


def _option_help(parser: argparse.ArgumentParser) -> dict[str, str]:
    """{option: its help text} over every command of the parser (the first command's text for a shared one)."""
    out: dict[str, str] = {}
    for _, p in _commands(parser):
        for a in p._actions:
            if a.help and a.help != argparse.SUPPRESS:
                for o in a.option_strings:
                    out.setdefault(o, a.help)
    return out


def _docstring_clause(cls: type, name: str) -> str:
    """What cls's docstring says of the field: the part of the list it names the field in, between the ',',
    ';' or ':' (or sentence ends) around the name outside brackets ('tree (keep the planner's graph for
    figures)'), '' when the docstring does not name it."""
    doc = " ".join((cls.__doc__ or "").split())
    m = re.search(rf"(?<![\w.`'-]){re.escape(name)}(?![\w`'-])", doc)
    if not m:
        return ""
    depth, start = 0, 0
    for i in range(m.start() - 1, -1, -1):
        c = doc[i]
        depth += c in ")]}"
        depth -= c in "([{"
        if depth < 0 or (depth == 0 and (c in ",;:" or (c == "." and doc[i + 1:i + 2] == " "))):
            start = i + 1
            break
    depth, end = 0, len(doc)
    for i in range(m.start(), len(doc)):
        c = doc[i]
        depth += c in "([{"
        depth -= c in ")]}"
        if depth < 0 or (depth == 0 and (c in ",;" or (c == "." and doc[i + 1:i + 2] in ("", " ")))):
            end = i
            break
    return re.sub(r"^(and|or) ", "", doc[start:end].strip())


@cache
def _field_comments(cls: type) -> dict[str, str]:
    """{field: the comment at the end of its line in cls's source}."""
    try:
        source = textwrap.dedent(inspect.getsource(cls))
    except (OSError, TypeError):
        return {}
    lines = source.splitlines()
    out = {}
    for node in ast.parse(source).body[0].body:
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            line = lines[node.end_lineno - 1]
            if "#" in line:
                out[node.target.id] = line.split("#", 1)[1].strip()
    return out


def _alias_comment(cls: type, name: str) -> str:
    """The comment at the end of the line defining the type alias the field's annotation names (e.g.
    `TimeLimit = ...  # s`, in whichever of the package's modules defines it), '' if it names none."""
    import sys

    try:
        source = textwrap.dedent(inspect.getsource(cls))
    except (OSError, TypeError):
        return ""
    node = next((n for n in ast.parse(source).body[0].body if isinstance(n, ast.AnnAssign) and
                 isinstance(n.target, ast.Name) and n.target.id == name), None)
    if node is None:
        return ""
    aliases = [n.id for n in ast.walk(node.annotation) if isinstance(n, ast.Name) and n.id[:1].isupper()]
    modules = sorted(m for m in sys.modules if m == "quadplan" or m.startswith("quadplan."))
    for alias in aliases:
        for module in modules:
            text = _module_alias_comments(module).get(alias)
            if text:
                return text
    return ""


@cache
def _module_alias_comments(module_name: str) -> dict[str, str]:
    """{NAME: comment} of the module's top-level `NAME = ...  # comment` lines."""
    import sys

    try:
        source = inspect.getsource(sys.modules[module_name])
    except (OSError, TypeError, KeyError):
        return {}
    lines = source.splitlines()
    out = {}
    for node in ast.parse(source).body:
        if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
            line = lines[node.end_lineno - 1]
            if "#" in line:
                out[node.targets[0].id] = line.split("#", 1)[1].strip()
    return out


def _unit(*texts: str) -> str:
    """The unit the first text that states one states: a comment that begins with it ('# m; ...') or a help
    text's 'in m/s' / '(s' / ', m'."""
    units = "|".join(re.escape(u) for u in UNITS)
    for text in texts:
        if not text:
            continue
        m = re.match(rf"({units})(?![\w/^])", text) or re.search(rf"(?:\bin |\(|, )({units})(?![\w/^])", text)
        if m:
            return m.group(1)
    return ""


def _cell(text: str) -> str:
    """Text for a Markdown table cell."""
    return text.replace("|", "\\|").replace("\n", " ") or " "


def settings_markdown(rows: list[SettingRow] | None = None, src: Sources | None = None) -> str:
    """The settings reference page: one table per file kind, one row per field."""
    rows = settings_rows(src) if rows is None else rows
    out = ["# Settings reference", "",
           "Every field of every settings dataclass, generated from the code when the site is built "
           "(`quadplan.reference`). A scenario TOML nests its keys in tables (`trajectory.qp.degree` is `degree` "
           "in `[trajectory.qp]`); a flag given on the command line overrides the file; a sweep varies a key by "
           "the axis named here (`[grid]` takes a dotted key and a list of values). A field's unit is the one its "
           "help or its code states.", ""]
    titles = {"scenario": ("Scenario files, the CLI and `quadplan.run`",
                           "The `Scenario` dataclass and its sections (`quadplan run scenario.toml`)."),
              "sweep": ("Sweep files", "The `[sweep]` table of a sweep TOML (`quadplan bench sweep.toml`).")}
    for file, (title, intro) in titles.items():
        out += [f"## {title}", "", intro, "",
                "| key | type | unit | range | default | flag | sweep | help |",
                "|---|---|---|---|---|---|---|---|"]
        for r in rows:
            if r.file == file:
                out.append("| " + " | ".join(_cell(x) for x in (
                    f"`{r.key}`", r.type, r.unit, r.range, f"`{r.default}`", f"`{r.flag}`" if r.flag else "",
                    f"`{r.sweep}`" if r.sweep.startswith("[") else r.sweep, r.help)) + " |")
        out.append("")
    return "\n".join(out)


@dataclass(frozen=True)
class OptionRow:
    """One option or argument of a command: command ('quadplan plan'), names ('--time' or 'map'), value (its
    metavar or choices, '' for a switch), help (with the schema's default where the option sets a setting)."""

    command: str
    names: str
    value: str
    help: str


def _commands(parser: argparse.ArgumentParser, prog: str = "quadplan") -> list[tuple[str, argparse.ArgumentParser]]:
    """(the command's name, its parser) for the parser and every subcommand under it, depth first."""
    out = [(prog, parser)]
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for name, sub in a.choices.items():
                out += _commands(sub, f"{prog} {name}")
    return out


def _command_help(parser: argparse.ArgumentParser) -> dict[str, str]:
    """{command: its one-line help}."""
    out = {}
    for prog, p in _commands(parser):
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                for choice in a._choices_actions:
                    out[f"{prog} {choice.dest}"] = choice.help or ""
    return out


def cli_rows(src: Sources | None = None) -> list[OptionRow]:
    """Every option and positional argument of every command, in the order the parser declares them."""
    src = src or sources()
    from .cli.args import FLAGS, schema_note

    rows = []
    for prog, p in _commands(src.parser):
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction | argparse._HelpAction) or a.help == argparse.SUPPRESS:
                continue
            text = a.help or ""
            if a.option_strings and a.dest in FLAGS:
                try:
                    text += schema_note(FLAGS[a.dest])
                except (KeyError, ImportError):
                    pass
            if a.nargs == 0:
                value = ""
            elif a.choices:
                value = "{" + ",".join(map(str, a.choices)) + "}"
            else:
                value = a.metavar or (a.dest.upper() if a.option_strings else a.dest)
            rows.append(OptionRow(prog, ", ".join(a.option_strings) or a.dest, str(value), text))
    return rows


def cli_markdown(rows: list[OptionRow] | None = None, src: Sources | None = None) -> str:
    """The command-line reference page: a section per command with its usage and a table of its options."""
    src = src or sources()
    rows = cli_rows(src) if rows is None else rows
    helps = _command_help(src.parser)
    out = ["# Command-line reference", "",
           "Every command and option of `quadplan`, generated from its argparse parser when the site is built "
           "(`quadplan.reference`). Exit status, every command: 0 success, 1 a stage ran and failed, 2 bad input "
           "(refused before any work). `quadplan COMMAND --help` prints the same.", ""]
    for prog, p in _commands(src.parser):
        level = "#" * min(2 + prog.count(" ") - 1, 4) if " " in prog else "##"
        out += [f"{level} `{prog}`", ""]
        if prog in helps and helps[prog]:
            out += [helps[prog][:1].upper() + helps[prog][1:] + ".", ""]
        elif p.description:
            out += [" ".join(p.description.split()), ""]
        usage = " ".join(p.format_usage().split()).removeprefix("usage: ")
        usage = textwrap.fill(usage, 100, subsequent_indent="    ", break_long_words=False, break_on_hyphens=False)
        out += ["```text", usage, "```", ""]
        mine = [r for r in rows if r.command == prog]
        if mine:
            out += ["| option | value | help |", "|---|---|---|"]
            out += [f"| `{_cell(r.names)}` | {_cell(f'`{r.value}`' if r.value else '')} | {_cell(r.help)} |"
                    for r in mine]
            out.append("")
    return "\n".join(out)


__all__ = ["OptionRow", "Section", "SettingRow", "Sources", "cli_markdown", "cli_rows", "settings_markdown",
           "settings_rows", "sources"]
