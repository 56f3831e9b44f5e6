"""Planner registry: every planner OMPL 2.0.1 binds in ompl.geometric, the report's RRT* and boxes, by name. Each
planner defines its own record(s) (contract.PlannerInfo: ompl_planners.PLANNERS, report_rrtstar_planner.PLANNER,
boxes_planner.PLANNER) in a module that imports no compiled kernel, its solve named by its entry point
('quadplan.planning.boxes:solve_task', imported when the planner first plans: PlannerInfo.solver), so reading
the registry (`quadplan planners`) costs no numba; this module imports the records, and no planner imports it.

A planner is written ``NAME`` or ``NAME:key=value,key=value`` (CLI and config files alike). Keys are the
snake_case names of the planner's typed setters (``range``, ``goal_bias``, ``rewire_factor``,
``samples_per_batch``, ...): the 2.0.1 bindings' ``params()`` is broken, so the table is read from the
setters, with their defaults from the matching getters.
"""

from __future__ import annotations

import dataclasses
import sys
from functools import cache

from ..errors import ConfigError
from ..plugins import load_plugins, registered_from
from . import boxes_planner, ompl_planners, report_rrtstar_planner
from .contract import OMPL_CLASSES, Param, PlannerInfo, PlannerSpec, snake

OMPL_PLANNERS = OMPL_CLASSES
SAMPLERS = ("uniform", "boxes")  # where samples come from (planning/samplers.py)


def _builtin() -> dict[str, PlannerInfo]:
    """The planners quadplan ships, each its own module's record."""
    return {p.name: p for p in (*ompl_planners.PLANNERS, report_rrtstar_planner.PLANNER, boxes_planner.PLANNER)}


_PLANNERS: dict[str, PlannerInfo] = _builtin()
_BUILTIN = frozenset(_PLANNERS)


def register_planner(info: PlannerInfo, replace: bool = False) -> PlannerInfo:
    """Add a planner to the registry (by its name, from any package): it is then planned with by plan(),
    listed by `quadplan planners`, taken by the CLI's --planner and by sweeps. replace: allow a name already
    registered (otherwise ConfigError)."""
    if not isinstance(info, PlannerInfo):
        raise ConfigError(f"register_planner takes a PlannerInfo, got {type(info).__name__}")
    if info.name in _PLANNERS and not replace:
        raise ConfigError(f"a planner named {info.name!r} is registered already (replace=True to replace it)")
    if info.name in _BUILTIN:
        raise ConfigError(f"{info.name} is built in and cannot be replaced; register the variant under a name of its "
                          "own")
    if not info.module:
        info = dataclasses.replace(info, **registered_from(sys._getframe(1)))
    before = _PLANNERS.get(info.name)
    _PLANNERS[info.name] = info
    planner_params.cache_clear()
    try:
        planner_params(info.name)  # its table is read now: a bad one is refused here, not in a listing
    except ConfigError:
        _PLANNERS.pop(info.name)
        if before is not None:
            _PLANNERS[info.name] = before
        planner_params.cache_clear()
        raise
    return info


def _check_table(name: str, table) -> dict[str, Param]:
    """A planner's parameter table: every key mapped to a contract.Param of that key (else one ConfigError)."""
    table = dict(table)
    bad = [k for k, p in table.items() if not isinstance(p, Param) or p.key != k]
    if bad:
        raise ConfigError(f"planner {name}: its params table maps {bad[0]!r} to {table[bad[0]]!r}; map each key to "
                          "a contract.Param of that key")
    return table


def unregister_planner(name: str) -> None:
    """Remove a planner added by register_planner (the built-in ones stay)."""
    if name in _BUILTIN:
        raise ConfigError(f"{name} is built in and cannot be removed")
    _PLANNERS.pop(name, None)
    planner_params.cache_clear()


def planner_info(name: str) -> PlannerInfo:
    """The registered record of a planner (its user spelling is resolved first)."""
    return _PLANNERS[resolve_planner(name)]


def planner_names() -> tuple[str, ...]:
    """Every registered planner name (the plugins' included)."""
    load_plugins()
    return tuple(_PLANNERS)


@cache
def planner_params(name: str) -> dict[str, Param]:
    """The settable parameters of a planner with their defaults (OMPL's read from its setters and getters),
    and `sampler` for every planner that draws random samples."""
    info = _PLANNERS[name]
    table = _check_table(name, info.params() if callable(info.params) else info.params)
    if info.deterministic:
        return table
    if info.box_sampling:
        sampler = Param("sampler", "", str, "uniform", SAMPLERS)
    else:
        why = (f"{name} draws its samples from the state space's own sampler, which OMPL 2.0.1's Python bindings "
               "cannot replace (StateSpace.setStateSamplerAllocator is not bound)" if info.ompl_class else
               f"{name} does not take its samples from the free-space boxes")
        can = [n for n, i in _PLANNERS.items() if i.box_sampling]
        sampler = Param("sampler", "", str, "uniform", ("uniform",),
                        (("boxes", f"{why}; sampler=boxes works with {', '.join(can)}, or plan with the boxes "
                                   "planner"),))
    return {**table, "sampler": sampler}


def _coerce(value: str | float | int | bool, p: Param, planner: str):
    if p.type is str:
        text = str(value).strip().lower()
        why = dict(p.unavailable).get(text)
        if why:
            raise ConfigError(f"planner {planner}: {p.key}={text} cannot be honoured: {why}")
        if text not in p.choices:
            raise ConfigError(f"planner {planner}: {p.key}={value!r}; choose one of {', '.join(p.choices)}")
        return text
    if p.type is bool:
        if isinstance(value, bool):
            return value
        s = str(value).strip().lower()
        if s in ("1", "true", "yes", "on"):
            return True
        if s in ("0", "false", "no", "off"):
            return False
        raise ConfigError(f"planner {planner}: {p.key}={value!r} is not a boolean (use true or false)")
    try:
        v = p.type(float(value)) if p.type is int else float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"planner {planner}: {p.key}={value!r} is not a number") from None
    if p.type is int and float(value) != int(float(value)):
        raise ConfigError(f"planner {planner}: {p.key}={value!r} must be a whole number")
    if v != v or v in (float("inf"), float("-inf")) or v < 0:
        raise ConfigError(f"planner {planner}: {p.key}={value!r} must be a finite number >= 0")
    lo, hi, what = _RANGES.get(p.key, (0.0, float("inf"), ""))
    if not lo <= v <= hi:
        raise ConfigError(f"planner {planner}: {p.key}={value!r} is outside {lo:g}..{hi:g} ({what})")
    return v


# ranges OMPL states for these keys (its ParamSet range suggestions; ParamSet is not bound in OMPL 2.0.1's
# Python bindings, so they are written here): fractions and probabilities in 0..1, counts of at least 1
_FRACTION = (0.0, 1.0, "a fraction")
_COUNT = (1, float("inf"), "a count of at least 1")
_RANGES = {"goal_bias": (0.0, 1.0, "a probability"), "border_fraction": _FRACTION,
           "failed_expansion_cell_score_factor": _FRACTION, "min_valid_path_fraction": _FRACTION,
           "prune_threshold": _FRACTION, "prune_threshold_fraction": _FRACTION, "num_samples": _COUNT,
           "samples_per_batch": _COUNT, "batch_size": _COUNT, "num_sampling_attempts": _COUNT, "rounds": _COUNT}


def resolve_planner(name: str) -> str:
    """The registered name for a user's spelling (case-insensitive; 'geometric_' prefix allowed)."""
    key = name.strip()
    if key.startswith("geometric_"):
        key = key[len("geometric_"):]
    for n in planner_names():
        if n.lower() == key.lower():
            return n
    import difflib

    close = difflib.get_close_matches(key.lower(), [n.lower() for n in planner_names()], n=1, cutoff=0.6)
    hint = next((f"did you mean {n!r}? " for n in planner_names() if close and n.lower() == close[0]), "")
    raise ConfigError(f"unknown planner {name!r}; {hint}known planners: {', '.join(planner_names())}")


def parse_planner(text: str | PlannerSpec, extra: dict | None = None) -> PlannerSpec:
    """Parse 'NAME' or 'NAME:key=value,...' (and optional extra key/values) into a validated PlannerSpec."""
    if isinstance(text, PlannerSpec):
        name, raw = text.name, dict(text.params)
    else:
        name, _, rest = str(text).partition(":")
        raw = {}
        for item in filter(None, (s.strip() for s in rest.split(","))):
            k, eq, v = item.partition("=")
            if not eq or not k.strip():
                raise ConfigError(f"planner option {item!r} in {text!r}: write key=value")
            if k.strip() in raw:
                raise ConfigError(f"planner option {k.strip()!r} is given twice in {text!r} ({raw[k.strip()]} and "
                                  f"{v.strip()}); give it once")
            raw[k.strip()] = v.strip()
    raw.update(extra or {})
    name = resolve_planner(name)
    table = planner_params(name)
    params = {}
    seen: dict[str, str] = {}
    for k in raw:
        key = snake(k) if k not in table else k
        if key in seen:
            raise ConfigError(f"planner option {key!r} is given twice in {text!r} (as {seen[key]!r} and {k!r}); "
                              "give it once")
        seen[key] = k
    for k, v in raw.items():
        key = snake(k) if k not in table else k
        if key not in table:
            valid = ", ".join(sorted(table)) or "(none)"
            raise ConfigError(f"planner {name} has no parameter {k!r}; valid keys: {valid}")
        params[key] = _coerce(v, table[key], name)
    return PlannerSpec(name, params)


def config_name(planner: str | PlannerSpec) -> str:
    """A planner configuration's name, OMPL's way: the planner with its non-default parameters, so two
    configurations never share a name: 'RRTstar:range=1' -> 'RRTstar[range=1]', 'RRTstar:range=0' (the
    default) -> 'RRTstar'."""
    spec = parse_planner(planner)
    table = planner_params(spec.name)

    def text(v):
        return f"{v:g}" if isinstance(v, float) else str(v).lower() if isinstance(v, bool) else str(v)

    changed = [f"{k}={text(v)}" for k, v in sorted(spec.params.items()) if v != table[k].default]
    return spec.name + (f"[{','.join(changed)}]" if changed else "")


def describe_planners() -> list[tuple[str, list[tuple[str, str, object]]]]:
    """(name, [(key, type name, default)]) for every planner, for `quadplan planners`."""
    load_plugins()  # before the registry is read
    ompl_planners.ompl_tables({i.ompl_class for i in _PLANNERS.values() if i.ompl_class})  # one fork for all
    # a parameter with a single choice is not a choice: a planner that can only draw uniform samples does not
    # list `sampler` (it still refuses sampler=boxes with the reason, Param.unavailable)
    return [(n, [(p.key, "|".join(p.choices) if len(p.choices) > 1 else p.type.__name__, p.default)
                 for p in planner_params(n).values() if len(p.choices) != 1]) for n in planner_names()]
