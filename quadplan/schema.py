"""One settings schema: the frozen dataclasses the stages take ARE the schema.

Every settings dataclass (Scenario and its sections: Robot, Query, PlanningSettings, TrajectorySettings with
QPSettings, FlightSettings) declares its fields with the constrained types below (units in its docstring), so a
field's type, range and default are written once, where the stage reads it. `load(kind, mapping, source)` is
the one loader: a TOML table, the CLI's flags, a sweep variant or the benchmark child's JSON all become a
`kind` through it (pydantic validates the plain dataclasses), and anything else is refused with one line
naming the source, the key path, the value and what is allowed. `dump(obj)` is the inverse (run.json echoes
the scenario it ran).

This module imports only annotated_types; pydantic is imported when something is loaded.
"""

from __future__ import annotations

import math
from functools import cache
from typing import Annotated, Any, TypeVar

from annotated_types import Ge, Gt, Le, Predicate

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
    import dataclasses

    out = {}
    for f in dataclasses.fields(cls):
        if f.init:
            out[f.name] = (f.default if f.default is not dataclasses.MISSING else
                           f.default_factory() if f.default_factory is not dataclasses.MISSING else _REQUIRED)
    return out


@cache
def _field_adapters(cls) -> dict:
    """{name: pydantic TypeAdapter of the field's annotation} of the dataclass cls."""
    import typing

    TypeAdapter = lazy.pydantic.TypeAdapter

    hints = typing.get_type_hints(cls, include_extras=True)
    return {name: TypeAdapter(hints[name]) for name in _defaults(cls)}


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
    ValidationError = lazy.pydantic.ValidationError

    adapters = _field_adapters(cls)
    for name in changed:
        value = getattr(obj, name)
        try:
            new = adapters[name].validate_python(value)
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
        raise ConfigError(f"{what}: a {kind.__name__} (e.g. {example}); got {type(value).__name__} {shown}")


@cache
def _adapter(kind):
    TypeAdapter = lazy.pydantic.TypeAdapter

    return TypeAdapter(kind)


def _section(kind, path) -> type | None:
    """The dataclass reached by following the key path from kind (None past a non-dataclass field)."""
    import dataclasses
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
    label(path) -> str names a key path the user's way (the CLI: the option that sets it)."""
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
    """The settings as plain JSON-able data (the inverse of load)."""
    return _adapter(type(obj)).dump_python(obj, mode="json")


def known_keys(kind) -> list[str]:
    """The keys a section accepts (for messages)."""
    import dataclasses

    return [f.name for f in dataclasses.fields(kind) if f.init]
