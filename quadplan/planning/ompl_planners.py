"""The OMPL planners' records (contract.PlannerInfo) and their parameter tables, which importing the solve's
module (ompl_plan: state spaces, validators, compiled kernels) is not needed for: the registry imports this
module, and `quadplan planners` lists every OMPL planner without numba. Each record names its solve as the
entry point 'quadplan.planning.ompl_plan:solve_task', imported when the planner first plans.

A table is read from the class's typed setters and their getters (OMPL 2.0.1's ``params()`` is broken), in a
forked child (see _ompl_tables), once per process.
"""

from __future__ import annotations

from dataclasses import astuple, replace

from .._lazy import lazy
from ..errors import ConfigError
from .contract import OMPL_CLASSES, Param, PlannerInfo, snake
from .isolate import NativeCrash, call_isolated

SOLVE = "quadplan.planning.ompl_plan:solve_task"  # every OMPL planner's solve (contract.PlannerInfo.solve)

# setters that are not tunable parameters, or have no effect in 2.0.1 (BIT* warns that they do nothing)
_SKIP = {"ProblemDefinition", "Name", "ProjectionEvaluator", "DefaultConnectionStrategy", "IntermediateStates",
         "DelayRewiringUntilInitialSolution", "StrictQueueOrdering", "PlannerInputStates"}
# OMPL 2.0.1's Python bindings let a Python sampler in through SpaceInformation's valid-state sampler, which
# only PRM and PRM* draw from (every other planner uses the state space's own sampler, whose allocator hook,
# StateSpace.setStateSamplerAllocator, is not bound): samplers.py
_BOX_SAMPLING = ("PRM", "PRMstar")
_THREADED = ("PRM", "PRMstar")  # grow their roadmap in a second thread
_NO_TREE = ("BITstar",)  # reading its planner data pins OMPL objects until exit in the 2.0.1 bindings
THREADED_WHY = ("grows its roadmap in a second thread and stops on a time limit only (a Python termination "
                "condition would deadlock it)")


def ompl_table(ompl_class: str) -> dict[str, Param]:
    """The settable parameters of an OMPL planner class with OMPL's defaults (read from its setters and
    getters, in a fork: see _ompl_tables)."""
    if ompl_class == "AORRTC":  # 2.0.1: destroying an AORRTC that was never set up segfaults: its one setter
        return {"range": Param("range", "setRange", float, 0.0)}
    return ompl_tables((ompl_class,))[ompl_class]


def ompl_tables(classes) -> dict[str, dict[str, Param]]:
    """ompl_table of several classes, read in one fork."""
    classes = tuple(sorted(classes))
    tables = _ompl_tables(tuple(c for c in classes if c != "AORRTC"))
    return {c: tables[c] if c in tables else ompl_table(c) for c in classes}


def ompl_planner(name: str, ompl_class: str, defaults: dict | None = None, summary: str = "",
                 family: str = "OMPL") -> PlannerInfo:
    """The record of an OMPL planner class under a name of its own: a variant (name != ompl_class) may change
    the class's defaults (key -> value, keys of ompl_table(ompl_class)); its capabilities are the class's."""
    changed = dict(defaults or {})

    def params() -> dict[str, Param]:
        table = ompl_table(ompl_class)
        bad = sorted(set(changed) - set(table))
        if bad:
            raise ConfigError(f"planner {name}: {ompl_class} has no parameter {', '.join(map(repr, bad))}; valid "
                              f"keys: {', '.join(sorted(table))}")
        return {k: replace(p, default=p.type(changed[k])) if k in changed else p for k, p in table.items()}

    threaded = ompl_class in _THREADED
    return PlannerInfo(name, SOLVE, params, iterations=not threaded,
                       iterations_why=THREADED_WHY if threaded else "", box_sampling=ompl_class in _BOX_SAMPLING,
                       native=True, ompl_class=ompl_class, multithreaded=threaded, tree=ompl_class not in _NO_TREE,
                       family=family, summary=summary or f"OMPL's {ompl_class}")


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
    try:
        raw = call_isolated(_table_rows, names)  # in a fork where there is one (see _ompl_tables)
    except NativeCrash:
        return {n: _read_ompl_params(n) for n in names}  # the child failed: read here (costs the seed)
    return {n: {p[0]: Param(*p) for p in rows} for n, rows in raw.items()}


def _table_rows(names: tuple[str, ...]) -> dict[str, list[tuple]]:
    return {n: [astuple(p) for p in _read_ompl_params(n).values()] for n in names}


def _read_ompl_params(name: str) -> dict[str, Param]:
    ob, og = lazy.ompl_base, lazy.ompl_geometric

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
        key = snake(attr[3:])
        out[key] = Param(key, attr, type(default), default)
    del planner, si, space
    return out


def _always_valid(_state) -> bool:
    return True


PLANNERS = tuple(ompl_planner(c, c) for c in OMPL_CLASSES)  # every OMPL 2.0.1 planner, under its class's name
_BY_CLASS = {p.ompl_class: p for p in PLANNERS}


__all__ = ["PLANNERS", "SOLVE", "THREADED_WHY", "ompl_planner", "ompl_table", "ompl_tables"]
