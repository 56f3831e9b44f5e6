"""One settings schema: the frozen dataclasses the stages take ARE the schema.

Every settings dataclass (Scenario and its sections: Robot, Query, PlanningSettings, TrajectorySettings with
QPSettings, FlightSettings) declares its fields with the constrained types below (units in its docstring), so a
field's type, range and default are written once, where the stage reads it. `load(kind, mapping, source)` is
the one loader: a TOML table, the CLI's flags, a sweep variant or the benchmark child's JSON all become a
`kind` through it (pydantic validates the plain dataclasses), and anything else is refused with one line
naming the source, the key path, the value and what is allowed. `dump(obj)` is the inverse (run.json echoes
the scenario it ran).

Each field also carries its record (`setting(default, help=..., unit=..., flag=..., sweep=..., column=...)`):
`records(cls)` yields them, and the CLI's options, the sweep's axes, the database's setting columns and
`settings_reference()` are generated from them, so adding a setting is adding one field.

This module imports only annotated_types; pydantic is imported when something is loaded.
"""

from __future__ import annotations

import dataclasses
import math
from functools import cache
from typing import Annotated, Any, TypeVar

from annotated_types import Ge, Gt, Le, Lt, Predicate

from ._lazy import lazy
from .errors import ConfigError

T = TypeVar("T")


class _Strict:
    """Annotated metadata: no lax coercion for this scalar (a TOML string is not a number, True is not 1).
    Read by pydantic through its core-schema hook, so defining it costs no pydantic import."""

    def __get_pydantic_core_schema__(self, source, handler):
        schema = handler(source)
        if schema.get("type") in ("float", "int", "bool", "str"):
            schema["strict"] = True
        return schema

    def __repr__(self) -> str:
        return "Strict"


Strict = _Strict()


class Parsed:
    """Annotated metadata: `parse(value)` runs before the field's own validation, so a user's spelling (a
    planner 'RRTstar:range=2', a derivative 'snap', a back end's name) becomes the typed value, and the
    registry that owns the name refuses what it does not know (its ConfigError becomes the field's error)."""

    def __init__(self, parse):
        self.parse = parse

    def __get_pydantic_core_schema__(self, source, handler):
        core_schema = lazy.pydantic_core_schema

        def run(value):
            try:
                return self.parse(value)
            except ConfigError as e:
                raise ValueError(str(e)) from None

        return core_schema.no_info_before_validator_function(run, handler(source))

    def __repr__(self) -> str:
        return f"Parsed({getattr(self.parse, '__name__', self.parse)!r})"
finite = Predicate(math.isfinite)

Float = Annotated[float, Strict, finite]  # any finite number
PositiveFloat = Annotated[float, Strict, finite, Gt(0)]
NonNegativeFloat = Annotated[float, Strict, finite, Ge(0)]
PositiveInt = Annotated[int, Strict, Ge(1)]
NonNegativeInt = Annotated[int, Strict, Ge(0)]
Bool = Annotated[bool, Strict]
Str = Annotated[str, Strict]
Vec3 = tuple[Float, Float, Float]
PositiveVec3 = tuple[PositiveFloat, PositiveFloat, PositiveFloat]


def between(lo: float, hi: float) -> tuple:
    """Metadata for a closed range lo..hi."""
    return (Ge(lo), Le(hi))


class Validated:
    """Base of every settings dataclass: its fields are checked against their annotations when the object is
    built, so `FlightSettings(dt=-1.0)` raises ConfigError at once, as `load` would, and a range is written
    only in the annotation. Values are converted as `load` converts them (a list to a tuple, a planner's
    spelling to its PlannerSpec). A field left at its default is not re-checked (the defaults are checked once,
    in the tests), so building default settings needs no pydantic import. A subclass with its own
    `__post_init__` (checks across fields) calls `super().__post_init__()` first."""

    def __post_init__(self):
        check_fields(self)


@cache
def _defaults(cls) -> dict:
    """{name: default} of the dataclass cls's init fields (_REQUIRED where there is none)."""
    out = {}
    for f in dataclasses.fields(cls):
        if f.init:
            out[f.name] = (f.default if f.default is not dataclasses.MISSING else
                           f.default_factory() if f.default_factory is not dataclasses.MISSING else _REQUIRED)
    return out


@cache
def _hints(cls) -> dict:
    """{name: the field's annotation, extras included} of the dataclass cls."""
    import typing

    return typing.get_type_hints(cls, include_extras=True)


@cache
def _field_adapter(cls, name: str):
    """The pydantic TypeAdapter of the field's annotation."""
    return lazy.pydantic.TypeAdapter(_hints(cls)[name])


_MISS = object()  # _plain: not a plain case (pydantic decides)


def _bound_ok(m, value) -> bool:
    """value meets one annotated_types bound (an unknown kind of metadata: not plain)."""
    if type(m) is Ge:
        return bool(value >= m.ge)
    if type(m) is Gt:
        return bool(value > m.gt)
    if type(m) is Le:
        return bool(value <= m.le)
    if type(m) is Lt:
        return bool(value < m.lt)
    if type(m) is Predicate:
        return bool(m.func(value))
    return False


def _plain(hint, value):
    """value validated against the annotation hint without pydantic, in the plain cases the command line and
    most files give (an exact str, bool, int or float within its bounds, a Literal's value, a tuple of such, a
    dataclass instance, None where allowed, a Parsed value its parser accepts): the value as pydantic would
    return it, else _MISS (pydantic then decides, and words any error). Never accepts what pydantic refuses."""
    import types
    import typing

    origin, meta = typing.get_origin(hint), []
    if origin is Annotated:
        hint, meta = typing.get_args(hint)[0], [m for m in hint.__metadata__ if m is not Strict]
        origin = typing.get_origin(hint)
    parsed = [m for m in meta if isinstance(m, Parsed)]
    if parsed:
        if len(meta) != 1 or not dataclasses.is_dataclass(hint):
            return _MISS
        try:
            out = parsed[0].parse(value)
        except Exception:  # noqa: BLE001  (pydantic runs it again and words the error)
            return _MISS
        return out if type(out) is hint else _MISS
    if hint in (str, bool, int, float):
        return value if type(value) is hint and all(_bound_ok(m, value) for m in meta) else _MISS
    if meta:
        return _MISS
    if origin is typing.Literal:
        return value if any(type(value) is type(c) and value == c for c in typing.get_args(hint)) else _MISS
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(hint)
        if value is None:
            return None if type(None) in args else _MISS
        rest = [a for a in args if a is not type(None)]
        return _plain(rest[0], value) if len(rest) == 1 else _MISS
    if origin is tuple and type(value) in (list, tuple):
        args = typing.get_args(hint)
        items = ([args[0]] * len(value) if len(args) == 2 and args[1] is Ellipsis else
                 list(args) if len(args) == len(value) and Ellipsis not in args else None)
        if items is None:
            return _MISS
        out = tuple(_plain(h, v) for h, v in zip(items, value, strict=True))
        return _MISS if any(v is _MISS for v in out) else out
    if dataclasses.is_dataclass(hint) and isinstance(hint, type) and type(value) is hint:
        return value
    return _MISS


def _construct(kind, data):
    """load(kind, data) without pydantic where every value given is plain (_plain; a section a mapping of such):
    only what is given is checked, by the classes' own __init__ and checks; _MISS otherwise (an unknown key, a
    value pydantic must convert or refuse, a failing check: load then validates all of it with pydantic, which
    words the error)."""
    if not (isinstance(kind, type) and issubclass(kind, Validated) and dataclasses.is_dataclass(kind)
            and type(data) is dict):
        return _MISS
    hints, names = _hints(kind), _defaults(kind)
    kwargs = {}
    for key, value in data.items():
        if key not in names:
            return _MISS
        hint = hints[key]
        value = _construct(hint, value) if type(value) is dict else _plain(hint, value)
        if value is _MISS:
            return _MISS
        kwargs[key] = value
    try:
        return kind(**kwargs)
    except Exception:  # noqa: BLE001  (a section's own check: pydantic's path words it as it always has)
        return _MISS


_REQUIRED = object()
_PLAIN = (type(None), bool, int, float, str, tuple)


def _is_default(value, default) -> bool:
    if value is default:
        return True
    if default is _REQUIRED or type(value) is not type(default):
        return False
    if isinstance(default, _PLAIN) or hasattr(default, "__dataclass_fields__"):
        try:
            return bool(value == default)
        except (TypeError, ValueError):  # an array inside
            return False
    return False


def check_fields(obj) -> None:
    """Check (and convert) every field of the settings dataclass obj that is not at its default against its
    annotation; ConfigError 'Class: field: what is wrong (got value)' naming the first bad field."""
    cls = type(obj)
    changed = [n for n, d in _defaults(cls).items() if not _is_default(getattr(obj, n), d)]
    if not changed:
        return
    hints = _hints(cls)
    for name in changed:
        value = getattr(obj, name)
        new = _plain(hints[name], value)
        if new is not _MISS:
            if new is not value:
                object.__setattr__(obj, name, new)
            continue
        ValidationError = lazy.pydantic.ValidationError
        try:
            new = _field_adapter(cls, name).validate_python(value)
        except ValidationError as e:
            own = _own_error(e)
            if own is not None:
                raise ConfigError(f"{cls.__name__}.{name}: {own}") from None
            err = sorted(e.errors(include_url=False), key=lambda er: -len(er["loc"]))[0]
            raise ConfigError(f"{cls.__name__}: {_describe(cls, {**err, 'loc': (name, *err['loc'])})}") from None
        except (ConfigError, ValueError) as e:
            raise ConfigError(f"{cls.__name__}.{name}: {e}") from None
        if new is not value:
            object.__setattr__(obj, name, new)


def no_extra(cls: type[T]) -> type[T]:
    """Class decorator (above @dataclass): unknown keys are refused when `cls` is loaded (pydantic reads this
    plain dict), and from Python an unknown keyword, a missing field or too many positional values is the
    loader's ConfigError ('FlightSettings: dtt: unknown key; did you mean 'dt'?; known keys here: ...'), not
    a plain TypeError."""
    import functools
    import re

    cls.__pydantic_config__ = {"extra": "forbid"}
    init = cls.__init__

    @functools.wraps(init)
    def checked_init(self, *args, **kwargs):
        try:
            init(self, *args, **kwargs)
        except TypeError as e:
            text = str(e)
            keys = known_keys(cls)
            m = re.search(r"unexpected keyword argument '([^']*)'", text)
            if m:
                raise ConfigError(f"{cls.__name__}: {m.group(1)}: unknown key{_did_you_mean(m.group(1), keys)}; "
                                  f"known keys here: {', '.join(keys)}") from None
            if "__init__()" in text and ("positional argument" in text or "required" in text):
                raise ConfigError(f"{cls.__name__}: {text.split('__init__() ', 1)[1]}; its keys: "
                                  f"{', '.join(keys)}") from None
            raise

    cls.__init__ = checked_init
    return cls


def check_arg(value, kind: type, what: str, example: str) -> None:
    """ConfigError 'what: a Kind (e.g. example); got type value' unless value is a kind (a stage function's
    argument of the wrong type was an AttributeError deep inside)."""
    if not isinstance(value, kind):
        shown = repr(value)
        shown = shown if len(shown) <= 60 else shown[:57] + "..."
        kinds = kind if isinstance(kind, tuple) else (kind,)
        names = " or ".join("None" if k is type(None) else k.__name__ for k in kinds)
        raise ConfigError(f"{what}: a {names} (e.g. {example}); got {type(value).__name__} {shown}")


@cache
def _adapter(kind):
    TypeAdapter = lazy.pydantic.TypeAdapter

    return TypeAdapter(kind)


def _section(kind, path) -> type | None:
    """The dataclass reached by following the key path from kind (None past a non-dataclass field)."""
    import typing

    for key in path:
        if not dataclasses.is_dataclass(kind):
            return None
        hints = typing.get_type_hints(kind)
        if key not in hints:
            return None
        t = hints[key]
        args = [a for a in typing.get_args(t) if dataclasses.is_dataclass(a)]  # X | None
        kind = t if dataclasses.is_dataclass(t) else (args[0] if args else None)
    return kind if dataclasses.is_dataclass(kind) else None


def _did_you_mean(given, choices) -> str:
    """'; did you mean 'x'?' for the nearest of choices (difflib, case-insensitive), else ''."""
    import difflib

    if not isinstance(given, str) or not choices:
        return ""
    lower = {str(c).lower(): c for c in choices}
    close = difflib.get_close_matches(given.lower(), list(lower), n=1, cutoff=0.6)
    return f"; did you mean {lower[close[0]]!r}?" if close else ""


def _describe(kind, err: dict, label=None) -> str:
    loc = [p for p in err["loc"] if not (isinstance(p, str) and (p.startswith(("function-", "literal[")) or
                                                                  p[:1].isupper()))]  # union tags: not keys
    where = (label(tuple(loc)) if label and loc else ".".join(str(p) for p in loc)) or "the top level"
    msg = err["msg"].removeprefix("Value error, ")
    value = err.get("input")
    shown = "" if isinstance(value, dict) else f" (got {value!r})"
    if err["type"] == "unexpected_keyword_argument":
        section = _section(kind, loc[:-1])
        keys = list(known_keys(section)) if section else []
        known = ", ".join(keys) if keys else "?"
        msg, shown = "unknown key" + _did_you_mean(loc[-1] if loc else "", keys), f"; known keys here: {known}"
    elif err["type"] == "literal_error":  # a misspelt choice: name the nearest
        import re

        choices = re.findall(r"'([^']*)'", err["msg"])
        msg += _did_you_mean(value, choices)
    elif err["type"] in ("missing_argument", "missing") and loc and isinstance(loc[-1], int):  # a short tuple
        where = (label(tuple(loc[:-1])) if label else ".".join(str(p) for p in loc[:-1])) or "the top level"
        msg, shown = f"too few values (value {loc[-1] + 1} is missing)", ""
    elif err["type"] in ("missing_argument", "missing"):
        msg, shown = "missing (required)", ""
    elif err["type"] == "predicate_failed":
        msg = "must be a finite number"
    return f"{where}: {msg}{shown}"


def load(kind: type[T], data: Any, source: str = "<settings>", label=None) -> T:
    """Validate `data` (a mapping, nested like `kind`) into the frozen settings dataclass `kind`; ConfigError
    with one line 'source: key.path: what is wrong (got value)' otherwise (more errors are counted).
    label(path) -> str names a key path the user's way (the CLI: the option that sets it). Plain values (the
    command line's, most files') are checked without pydantic (_construct: the same result)."""
    fast = _construct(kind, data)
    if fast is not _MISS:
        return fast
    ValidationError = lazy.pydantic.ValidationError

    try:
        return _adapter(kind).validate_python(data)
    except ValidationError as e:
        own = _own_error(e)
        if own is not None:  # a section's own check (its __post_init__), said as it words it
            raise ConfigError(f"{source}: {own}") from None
        # the most specific first: of a union's branches, the one that got furthest into the value
        errs = sorted(e.errors(include_url=False), key=lambda err: -len(err["loc"]))
        more = f" (and {len(errs) - 1} more)" if len(errs) > 1 else ""
        raise ConfigError(f"{source}: {_describe(kind, errs[0], label)}{more}") from None
    except (ConfigError, ValueError) as e:  # a section's own check (a planner's parameters, a name)
        raise ConfigError(f"{source}: {e}") from None


def _own_error(e) -> ConfigError | None:
    """The ConfigError a settings class's own check raised inside pydantic's validation, if that is what failed
    (ConfigError is a ValueError, so pydantic wraps it as a value error of the enclosing location)."""
    for err in e.errors(include_url=False):
        cause = (err.get("ctx") or {}).get("error")
        if err["type"] == "value_error" and isinstance(cause, ConfigError):
            return cause
    return None


def dump(obj) -> dict:
    """The settings as plain JSON-able data (the inverse of load): pydantic's JSON-mode dump, made without
    pydantic when every value is plain (_plain_dump)."""
    out = _plain_dump(obj)
    return out if out is not _MISS else _adapter(type(obj)).dump_python(obj, mode="json")


def _plain_dump(value):
    """value as pydantic's JSON-mode dump gives it, for dataclasses of plain values (None, bool, int, str, a
    float: non-finite ones as None, tuples and lists as lists, dicts with str keys); _MISS for anything else."""
    t = type(value)
    if value is None or t in (bool, int, str):
        return value
    if t is float:
        return value if math.isfinite(value) else None
    if t in (list, tuple):
        out = [_plain_dump(v) for v in value]
    elif t is dict and all(type(k) is str for k in value):
        out = {k: _plain_dump(v) for k, v in value.items()}
        return _MISS if any(v is _MISS for v in out.values()) else out
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        out = {f.name: _plain_dump(getattr(value, f.name)) for f in dataclasses.fields(value)}
        return _MISS if any(v is _MISS for v in out.values()) else out
    else:
        return _MISS
    return _MISS if any(v is _MISS for v in out) else out


def known_keys(kind) -> list[str]:
    """The keys a section accepts (for messages)."""

    return [f.name for f in dataclasses.fields(kind) if f.init]


# ---- one record per settings field: the CLI's options, sweep axes, database columns and the settings reference
# are generated from these (quadplan.schema.records), never kept beside them.

@dataclasses.dataclass(frozen=True)
class SettingInfo:
    """What a settings field says about itself besides its type, range and default (which its annotation and
    default say): help (one line), unit ('m/s', 's', '' for none), flag (the CLI option; '' derives
    '--field-name', None: no option), manual (the CLI writes that option itself: vectors, --tree), sweep (its own
    sweep axis, e.g. '[trajectory] orders'; None: a [grid] axis under its TOML key), sweep_list (that axis takes
    a list of values; False: one value per sweep), column (its database column; '' derives it from the key,
    None: none), show (value -> the user's spelling, e.g. 4 -> 'snap'), label (how a sweep variant's label
    shows it, a format with one {}), names (a function returning the values allowed by name, from the registry
that owns them: back ends, controllers; the CLI's help and the settings reference list them)."""

    help: str = ""
    unit: str = ""
    flag: str | None = ""
    manual: bool = False
    sweep: str | None = None
    sweep_list: bool = True
    column: str | None = ""
    show: Any = None
    label: str = "{}"
    names: Any = None


_INFO = "quadplan"  # the dataclasses.field metadata key of a SettingInfo


def setting(default: Any = dataclasses.MISSING, *, factory: Any = dataclasses.MISSING, **info) -> Any:
    """A settings field with its record: `degree: Annotated[int, Ge(1), Le(20)] = setting(7, help=..., flag=
    '--order', sweep='[trajectory] orders', column='degree')` (the keywords of SettingInfo)."""
    return dataclasses.field(default=default, default_factory=factory, metadata={_INFO: SettingInfo(**info)})


@dataclasses.dataclass(frozen=True)
class SettingRecord:
    """One settings field as every table sees it. key: the dotted TOML key under the class records() was given
    (with its prefix); rel: the key path inside that class; kind: the scalar the CLI parses (int, float, str,
    bool, or tuple for a vector); optional: None is allowed; choices: a Literal's values; range: its bounds in
    words ('1..20', '> 0', ''); default: the field's default as the user spells it; flag: the CLI option (None:
    none); sweep: its own sweep axis or '[grid] KEY'; column: the database column (stage sections' tables)."""

    key: str
    rel: tuple[str, ...]
    owner: type
    name: str
    kind: type
    optional: bool
    choices: tuple
    range: str
    default: Any
    help: str
    unit: str
    flag: str | None
    manual: bool
    sweep: str
    own_axis: bool
    sweep_list: bool
    column: str | None
    label: str
    show: Any = None
    names: Any = None

    @property
    def path(self) -> tuple[str, ...]:
        """The key as a tuple of its parts."""
        return tuple(self.key.split("."))

    @property
    def dest(self) -> str | None:
        """The argparse destination of its flag."""
        return None if self.flag is None else self.flag.lstrip("-").replace("-", "_")

    def spell(self, value: Any) -> Any:
        """A value as the user writes it (the field's show(), e.g. 4 -> 'snap'; others unchanged)."""
        return self.show(value) if self.show is not None and value is not None else value

    @property
    def sql_type(self) -> str:
        """The column's SQLite type."""
        return {int: "INTEGER", bool: "INTEGER", float: "REAL"}.get(self.kind, "TEXT")

    def column_value(self, value: Any) -> Any:
        """A value as its column stores it (spelled; a bool as 0/1; a vector as JSON)."""
        import json

        value = self.spell(value)
        if isinstance(value, bool):
            return int(value)
        if isinstance(value, tuple | list | dict):
            return json.dumps(value, default=str)
        return value


def _unwrap(hint) -> tuple[Any, bool, list]:
    """(the base type, None allowed, the Annotated metadata) of a field's annotation."""
    import types
    import typing

    optional, meta = False, []
    while True:
        origin = typing.get_origin(hint)
        if origin is typing.Annotated:
            meta += list(hint.__metadata__)
            hint = typing.get_args(hint)[0]
        elif origin in (typing.Union, types.UnionType):
            args = [a for a in typing.get_args(hint) if a is not type(None)]
            optional = optional or len(args) < len(typing.get_args(hint))
            if len(args) != 1:
                return hint, optional, meta
            hint = args[0]
        else:
            return hint, optional, meta


def _num(v) -> str:
    """A bound as it is read: 1000000 -> '1,000,000', 1e-05 -> '1e-05'."""
    return f"{v:,}" if isinstance(v, int) else f"{v:g}"


def _kind_and_range(hint) -> tuple[type, tuple, str]:
    """(the CLI's scalar, the choices, the range in words) of an unwrapped annotation."""
    import typing

    base, _, meta = _unwrap(hint)
    if any(isinstance(m, Parsed) for m in meta):  # the user's spelling is parsed by its registry
        return str, (), ""
    if typing.get_origin(base) is typing.Literal:
        choices = tuple(a for arg in typing.get_args(base) for a in (arg if isinstance(arg, tuple) else (arg,)))
        return str, choices, "one of " + ", ".join(map(str, choices))
    if typing.get_origin(base) is tuple:
        inner = [_kind_and_range(a)[2] for a in typing.get_args(base) if a is not Ellipsis]
        return tuple, (), (f"each {inner[0]}" if inner and inner[0] and len(set(inner)) == 1 else "")
    lo = next((f">= {_num(m.ge)}" for m in meta if isinstance(m, Ge)), next((f"> {_num(m.gt)}" for m in meta
                                                                               if isinstance(m, Gt)), ""))
    hi = next((m.le for m in meta if isinstance(m, Le)), None)
    if lo.startswith(">=") and hi is not None:
        text = f"{lo[3:]}..{_num(hi)}"
    else:
        text = " and ".join(t for t in (lo, "" if hi is None else f"<= {_num(hi)}") if t)
    kind = base if base in (bool, int, float, str) else str
    return kind, (), text


def records(cls: type, prefix: tuple[str, ...] = ()) -> tuple[SettingRecord, ...]:
    """Every settings field of the dataclass cls (nested settings dataclasses walked into), in declaration
    order, as SettingRecords whose keys start with prefix ('trajectory' for TrajectorySettings inside a
    Scenario). The one source of the CLI's options, the sweep's axes, the database columns and the settings
    reference."""
    return _records(cls, tuple(prefix))


@cache
def _records(cls: type, prefix: tuple[str, ...], rel: tuple[str, ...] = ()) -> tuple[SettingRecord, ...]:
    import typing

    hints = typing.get_type_hints(cls, include_extras=True)
    out = []
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        default = (f.default if f.default is not dataclasses.MISSING else
                   f.default_factory() if f.default_factory is not dataclasses.MISSING else None)
        base = _unwrap(hints[f.name])[0]
        if _INFO not in f.metadata and dataclasses.is_dataclass(base) and dataclasses.is_dataclass(default):
            out += _records(type(default), prefix + (f.name,), rel + (f.name,))
            continue
        info = f.metadata.get(_INFO, SettingInfo())
        kind, choices, text = _kind_and_range(hints[f.name])
        key = ".".join(prefix + (f.name,))
        flag = ("--" + f.name.replace("_", "-")) if info.flag == "" else info.flag
        column = "_".join(rel + (f.name,)) if info.column == "" else info.column
        shown = info.show(default) if info.show is not None and default is not None else default
        out.append(SettingRecord(
            key=key, rel=rel + (f.name,), owner=cls, name=f.name, kind=kind, optional=_unwrap(hints[f.name])[1],
            choices=choices, range=text, default=shown, help=info.help, unit=info.unit, flag=flag,
            manual=info.manual, sweep=info.sweep or f"[grid] {key}", own_axis=info.sweep is not None,
            sweep_list=info.sweep_list, column=column, label=info.label, show=info.show,
            names=info.names))
    return tuple(out)


def nested(rec: SettingRecord, value: Any, into: dict | None = None) -> dict:
    """{a: {b: value}} for the record's key path a.b under the class it was read from (into: add to it)."""
    out = {} if into is None else into
    node = out
    for k in rec.rel[:-1]:
        node = node.setdefault(k, {})
    node[rec.rel[-1]] = value
    return out


def column_values(obj) -> dict:
    """{database column: value} of every field of the settings dataclass obj that has a column (its records'
    columns, values as they store them: spelled, bools as 0/1, vectors as JSON)."""
    out = {}
    for r in records(type(obj)):
        if r.column:
            value = obj
            for k in r.rel:
                value = getattr(value, k)
            out[r.column] = r.column_value(value)
    return out
