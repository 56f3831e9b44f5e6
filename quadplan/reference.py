"""The documentation's reference pages, generated from the code: the settings reference (every settings
field's record: its TOML key, CLI flag, sweep axis, unit, range, default and help) and the command-line
reference (every command and option of `quadplan`'s argparse parser).

`settings_rows()` and `cli_rows()` return the rows (frozen dataclasses), `settings_markdown()` and
`cli_markdown()` the pages; docs/hooks.py writes the pages into the site when mkdocs builds it (they are never
committed). Everything the reference reads comes through `sources()`.
"""

from __future__ import annotations

import argparse
import dataclasses
import textwrap
from dataclasses import dataclass

from .schema import SettingRecord, records


@dataclass(frozen=True)
class Sources:
    """What the reference is generated from: records, every settings record (quadplan.schema.records) with the
    kind of file that takes it ('scenario': a scenario TOML, the CLI and quadplan.run; 'sweep': a sweep's
    [sweep] table); parser, the `quadplan` argument parser."""

    records: tuple[tuple[SettingRecord, str], ...]
    parser: argparse.ArgumentParser


def sources() -> Sources:
    """The settings records of Scenario and of a sweep's [sweep] table, and the CLI's parser: the one place the
    reference reads them."""
    from .bench.config import RandomQueries, SweepSection
    from .cli.main import build_parser
    from .pipeline import Scenario

    recs = tuple((r, "scenario") for r in records(Scenario)) + \
        tuple((r, "sweep") for r in records(SweepSection, ("sweep",)) + records(RandomQueries, ("sweep", "queries")))
    return Sources(recs, build_parser())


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
    column: str = ""


STAGE_TABLES = {"trajectory": "trajectories", "flight": "flights"}  # a stage section's database table


def settings_rows(src: Sources | None = None) -> list[SettingRow]:
    """Every settings field, in declaration order, as its record says it."""
    from .cli.args import record_choices, spelled

    src = src or sources()
    columns = _stage_columns()
    rows = []
    for rec, file in src.records:
        choices = record_choices(rec)
        allowed = "; ".join(x for x in (rec.range, f"one of {', '.join(map(str, choices))}" if choices else "") if x)
        if rec.optional:
            allowed = f"{allowed}; or none" if allowed else "none allowed"
        rows.append(SettingRow(
            key=rec.key, section=rec.owner.__name__, file=file, type=_type_name(rec, choices), unit=rec.unit,
            range=allowed, default="required" if _required(rec) else spelled(rec.default),
            flag=(rec.flag or "") if file == "scenario" else "",
            sweep=f"[sweep] {rec.key.split('.', 1)[1]}" if file == "sweep" else rec.sweep, help=rec.help,
            column=columns.get(rec.key, "") if file == "scenario" else ""))
    return rows


def _stage_columns() -> dict[str, str]:
    """{Scenario key: 'table.column'} of the stage sections stored a row each (trajectories, flights), read from
    the records of each stage's own settings class."""
    from .flight import FlightSettings
    from .trajectory import TrajectorySettings

    out = {}
    for section, cls in (("trajectory", TrajectorySettings), ("flight", FlightSettings)):
        for r in records(cls, (section,)):
            if r.column:
                out[r.key] = f"{STAGE_TABLES[section]}.{r.column}"
    return out


def _required(rec: SettingRecord) -> bool:
    f = next(f for f in dataclasses.fields(rec.owner) if f.name == rec.name)
    return f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING


def _type_name(rec: SettingRecord, choices: list) -> str:
    name = "choice" if choices else {tuple: "list"}.get(rec.kind, getattr(rec.kind, "__name__", str(rec.kind)))
    return name + (" or none" if rec.optional else "")


def _cell(text: str) -> str:
    """Text for a Markdown table cell."""
    return text.replace("|", "\\|").replace("\n", " ") or " "


def settings_markdown(rows: list[SettingRow] | None = None, src: Sources | None = None) -> str:
    """The settings reference page: one table per file kind, one row per field."""
    rows = settings_rows(src) if rows is None else rows
    out = ["# Settings reference", "",
           "Every settings field, generated from its record (`quadplan.schema.setting`, read by "
           "`quadplan.reference`) when the site is built: the same records make the CLI's options, the sweep's "
           "axes and the database's columns. A scenario TOML nests its keys in tables (`trajectory.qp.degree` is "
           "`degree` in `[trajectory.qp]`); a flag given on the command line overrides the file; a sweep varies a "
           "key by the axis named here (`[grid]` takes a dotted key and a list of values).", ""]
    titles = {"scenario": ("Scenario files, the CLI and `quadplan.run`",
                           "The `Scenario` dataclass and its sections (`quadplan run scenario.toml`)."),
              "sweep": ("Sweep files", "The `[sweep]` table of a sweep TOML (`quadplan bench sweep.toml`).")}
    for file, (title, intro) in titles.items():
        out += [f"## {title}", "", intro, "",
                "| key | type | unit | range | default | flag | sweep | column | help |",
                "|---|---|---|---|---|---|---|---|---|"]
        for r in rows:
            if r.file == file:
                out.append("| " + " | ".join(_cell(x) for x in (
                    f"`{r.key}`", r.type, r.unit, r.range, f"`{r.default}`", f"`{r.flag}`" if r.flag else "",
                    f"`{r.sweep}`" if r.sweep.startswith("[") else r.sweep, f"`{r.column}`" if r.column else "",
                    r.help)) + " |")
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
    """(the command's name, its parser) for the parser and every subcommand under it, depth first (a
    DeferredParser's settings options added first)."""
    getattr(parser, "_materialise", lambda: None)()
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
    from .cli.args import flags, schema_note

    rows = []
    for prog, p in _commands(src.parser):
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction | argparse._HelpAction) or a.help == argparse.SUPPRESS:
                continue
            text = a.help or ""
            if a.option_strings and a.dest in flags():
                try:
                    text += schema_note(flags()[a.dest])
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


__all__ = ["OptionRow", "SettingRow", "Sources", "cli_markdown", "cli_rows", "settings_markdown",
           "settings_rows", "sources"]
