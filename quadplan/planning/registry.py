"""Planner registry: every planner OMPL 2.0.1 binds in ompl.geometric, plus the report's RRT*, by name.

A planner is written ``NAME`` or ``NAME:key=value,key=value`` (CLI and config files alike). Keys are the
snake_case names of the planner's typed setters (``range``, ``goal_bias``, ``rewire_factor``,
``samples_per_batch``, ...): the 2.0.1 bindings' ``params()`` is broken, so the table is read from the
setters, with their defaults from the matching getters.
"""

from __future__ import annotations

import re
from dataclasses import astuple, dataclass, field
from functools import cache

from .._lazy import lazy
from ..errors import ConfigError
from ..plugins import load_plugins
from .contract import PlannerInfo, PlannerOutput, PlanTask

OMPL_PLANNERS = ("RRT", "RRTConnect", "RRTstar", "InformedRRTstar", "SORRTstar", "AORRTC", "BITstar", "FMT",
                 "BFMT", "PRM", "PRMstar", "KPIECE1", "BKPIECE1", "LBKPIECE1")
REPORT_RRTSTAR = "report-rrtstar"
BOXES = "boxes"  # the exact free-space decomposition's shortest paths (boxes.py)
BOXES_DEFAULTS = {"rounds": 3}
# setters that are not tunable parameters, or have no effect in 2.0.1 (BIT* warns that they do nothing)
_SKIP = {"ProblemDefinition", "Name", "ProjectionEvaluator", "DefaultConnectionStrategy", "IntermediateStates",
         "DelayRewiringUntilInitialSolution", "StrictQueueOrdering", "PlannerInputStates"}
REPORT_DEFAULTS = {"step_size": 1.0, "goal_bias": 0.1, "radius": 2.5, "goal_radius": 1.0}
# where samples come from (planning/samplers.py); 'boxes' only where the planner's samples can be replaced:
# OMPL 2.0.1's Python bindings let a Python sampler in through SpaceInformation's valid-state sampler, which
# only PRM and PRM* draw from (every other planner uses the state space's own sampler, whose allocator hook,
# StateSpace.setStateSamplerAllocator, is not bound), and the report's RRT* is our own code
SAMPLERS = ("uniform", "boxes")
BOX_SAMPLING = ("PRM", "PRMstar", REPORT_RRTSTAR)


def _snake(name: str) -> str:
    return re.sub(r"(?<=[a-z0-9])([A-Z])", r"_\1", name).lower()


@dataclass(frozen=True)
class Param:
    """One planner parameter: key (snake_case), OMPL setter name ('' when it is ours, not OMPL's), type,
    default and, for a text parameter, its choices and the values this planner cannot honour (value, why)."""

    key: str
    setter: str
    type: type
    default: object
    choices: tuple[str, ...] = ()
    unavailable: tuple[tuple[str, str], ...] = ()


@dataclass(frozen=True)
class PlannerSpec:
    """A planner name and its parameter overrides, as given by the user."""

    name: str
    params: dict = field(default_factory=dict)

    def label(self) -> str:
        """NAME or NAME:k=v,... (stable order)."""
        if not self.params:
            return self.name
        return self.name + ":" + ",".join(f"{k}={v}" for k, v in sorted(self.params.items()))


def _solve_ompl(task: PlanTask) -> PlannerOutput:
    from .ompl_plan import solve_task

    return solve_task(task)


def _solve_report(task: PlanTask) -> PlannerOutput:
    from .report_rrtstar import solve_task

    return solve_task(task)


def _solve_boxes(task: PlanTask) -> PlannerOutput:
    from .boxes import solve_task

    return solve_task(task)


def _ompl_params(name: str):
    return lambda: _ompl_tables((name,))[name]


_THREADED_WHY = ("grows its roadmap in a second thread and stops on a time limit only (a Python termination "
                 "condition would deadlock it)")
THREADED = ("PRM", "PRMstar")


def _builtin() -> dict[str, PlannerInfo]:
    out = {}
    for name in OMPL_PLANNERS:
        params = (lambda: {"range": Param("range", "setRange", float, 0.0)}) if name == "AORRTC" else \
            _ompl_params(name)  # 2.0.1: destroying an AORRTC that was never set up segfaults: its one setter
        out[name] = PlannerInfo(name, _solve_ompl, params, iterations=name not in THREADED,
                                iterations_why=_THREADED_WHY if name in THREADED else "",
                                box_sampling=name in BOX_SAMPLING, native=True, family="OMPL")
    out[REPORT_RRTSTAR] = PlannerInfo(
        REPORT_RRTSTAR, _solve_report, {k: Param(k, "", float, v) for k, v in REPORT_DEFAULTS.items()},
        spaces=("r3",), objectives=("length",), goal_tolerance=False, box_sampling=True,
        summary="the founding report's RRT* (numpy), for comparison")
    out[BOXES] = PlannerInfo(
        BOXES, _solve_boxes, {k: Param(k, "", int, v) for k, v in BOXES_DEFAULTS.items()}, spaces=("r3",),
        objectives=("length",), iterations=False, iterations_why="is exact and needs no iteration budget",
        goal_tolerance=False, deterministic=True,
        summary="shortest paths through the exact free-space decomposition")
    return out


_PLANNERS: dict[str, PlannerInfo] = _builtin()


def register_planner(info: PlannerInfo, replace: bool = False) -> PlannerInfo:
    """Add a planner to the registry (by its name, from any package): it is then planned with by plan(),
    listed by `quadplan planners`, taken by the CLI's --planner and by sweeps. replace: allow a name already
    registered (otherwise ConfigError)."""
    if not isinstance(info, PlannerInfo):
        raise ConfigError(f"register_planner takes a PlannerInfo, got {type(info).__name__}")
    if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_.+-]*", info.name):
        raise ConfigError(f"planner name {info.name!r}: letters, digits and _ . + - only, starting with a letter")
    if info.name in _PLANNERS and not replace:
        raise ConfigError(f"a planner named {info.name!r} is registered already (replace=True to replace it)")
    _PLANNERS[info.name] = info
    planner_params.cache_clear()
    return info


def unregister_planner(name: str) -> None:
    """Remove a planner added by register_planner (the built-in ones stay)."""
    if name in _builtin():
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
    table = dict(info.params() if callable(info.params) else info.params)
    if info.deterministic:
        return table
    if info.box_sampling:
        sampler = Param("sampler", "", str, "uniform", SAMPLERS)
    else:
        why = (f"{name} draws its samples from the state space's own sampler, which OMPL 2.0.1's Python bindings "
               "cannot replace (StateSpace.setStateSamplerAllocator is not bound)" if info.family == "OMPL" else
               f"{name} does not take its samples from the free-space boxes")
        can = [n for n, i in _PLANNERS.items() if i.box_sampling]
        sampler = Param("sampler", "", str, "uniform", ("uniform",),
                        (("boxes", f"{why}; sampler=boxes works with {', '.join(can)}, or plan with the boxes "
                                   "planner"),))
    return {**table, "sampler": sampler}


def _ompl_tables(names: tuple[str, ...]) -> dict[str, dict[str, Param]]:
    """Parameter tables of OMPL planners, read in a forked child where fork exists.

    Building an OMPL planner creates an RNG, and OMPL's seed takes effect only before the first RNG of a
    process: reading the defaults here would make every later seed in this process a no-op. A child reads
    them instead (one fork for all names, ~10 ms), so parsing a planner never costs the caller its seed.
    Tables are kept for the process (a memo, like functools.cache)."""
    missing = tuple(n for n in dict.fromkeys(names) if n not in _TABLES)
    if missing:
        _TABLES.update(_read_tables(missing))
    return {n: _TABLES[n] for n in names}


_TABLES: dict[str, dict[str, Param]] = {}


def _read_tables(names: tuple[str, ...]) -> dict[str, dict[str, Param]]:
    from .isolate import NativeCrash, call_isolated

    try:
        raw = call_isolated(_table_rows, names)  # in a fork where there is one (see _ompl_tables)
    except NativeCrash:
        return {n: _read_ompl_params(n) for n in names}  # the child failed: read here (costs the seed)
    return {n: {p[0]: Param(*p) for p in rows} for n, rows in raw.items()}


def _table_rows(names: tuple[str, ...]) -> dict[str, list[tuple]]:
    return {n: [astuple(p) for p in _read_ompl_params(n).values()] for n in names}


def _read_ompl_params(name: str) -> dict[str, Param]:
    ob = lazy.ompl_base
    og = lazy.ompl_geometric

    space = ob.RealVectorStateSpace(3)
    b = ob.RealVectorBounds(3)
    b.setLow(0.0)
    b.setHigh(1.0)
    space.setBounds(b)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(_always_valid)
    si.setup()
    planner = getattr(og, name)(si)
    out = {}
    for attr in sorted(dir(planner)):
        if not attr.startswith("set") or attr[3:] in _SKIP:
            continue
        getter = getattr(planner, "get" + attr[3:], None)
        if getter is None:
            continue
        try:
            default = getter()
        except TypeError:
            continue
        if not isinstance(default, (bool, int, float)):
            continue
        key = _snake(attr[3:])
        out[key] = Param(key, attr, type(default), default)
    del planner, si, space
    return out


def _always_valid(_state) -> bool:
    return True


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
        key = _snake(k) if k not in table else k
        if key in seen:
            raise ConfigError(f"planner option {key!r} is given twice in {text!r} (as {seen[key]!r} and {k!r}); "
                              "give it once")
        seen[key] = k
    for k, v in raw.items():
        key = _snake(k) if k not in table else k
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
    _ompl_tables(tuple(n for n, i in _PLANNERS.items() if i.family == "OMPL" and n != "AORRTC"))  # one fork
    # a parameter with a single choice is not a choice: a planner that can only draw uniform samples does not
    # list `sampler` (it still refuses sampler=boxes with the reason, Param.unavailable)
    return [(n, [(p.key, "|".join(p.choices) if len(p.choices) > 1 else p.type.__name__, p.default)
                 for p in planner_params(n).values() if len(p.choices) != 1]) for n in planner_names()]
