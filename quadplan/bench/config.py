"""Sweep configs (TOML): maps x robot x queries x planners (with parameter grids) x runs, and per planning run
the trajectory grid (degree x minimised derivative x continuity x solver x corridor) and flights (vehicle x
controller). Validated up front; expand() gives the list of RunSpecs, each with a stable key for --resume."""

from __future__ import annotations

import glob
import hashlib
import itertools
import json
import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from annotated_types import Ge, Le

from ..errors import ConfigError, QuadplanError
from ..flight import FlightSettings
from ..flight.controllers import controller
from ..pipeline import Scenario, check_scenario, merge
from ..planning.plan import check_capabilities
from ..planning.registry import parse_planner, planner_info
from ..planning.settings import Iterations, Seed, TimeLimit
from ..plugins import PLUGINS_ENV
from ..schema import NonNegativeInt, PositiveVec3, Str, Strict, Validated, load, no_extra, setting
from ..tomlfile import read_toml
from ..trajectory.optimise import TrajectorySettings, check_settings
from ..trajectory.solvers import BACKENDS
from ..world import Query, Robot, check_query, load_world
from ..world.geometry import make_checker
from ..world.model import Margin
from .variant import (
    TrajVariant,
    axis_name,
    flatten,
    flight_axis_records,
    grid_label,
    nest,
    variant_records,
    variant_scalars,
    variant_settings,
)

_TOP = {"sweep", "planners", "trajectory", "flight", "grid"}


def traj_table_keys() -> set[str]:
    """The [trajectory] table's keys: the own axes of the trajectory settings records, and skip_incompatible."""
    return {axis_name(r) for r in (*variant_records(), *variant_scalars())} | {"skip_incompatible"}


def flight_table_keys() -> set[str]:
    """The [flight] table's keys: the own axes of the flight settings records."""
    return {axis_name(r) for r in flight_axis_records()}


@no_extra
@dataclass(frozen=True)
class RandomQueries(Validated):
    """queries = { random = N, seed = S }: N valid start/goal pairs drawn with seed S."""

    random: Annotated[int, Strict, Ge(1), Le(100_000)] = setting(help="how many start/goal pairs to draw")
    seed: NonNegativeInt = setting(0, help="the seed they are drawn with")


@no_extra
@dataclass(frozen=True)
class SweepSection(Validated):
    """The [sweep] table: maps (files or globs, relative to the sweep file), robot box size (m) and margin
    (m), queries ("map": each map's own, or random ones), runs per cell, the first seed, the planning budget
    (time_limit s and/or iterations), the stages, and each run's own timeout (s; default 3 x the time limit
    + 120 s)."""

    maps: tuple[Str, ...] | Str = setting((), help="map files or globs (relative to the sweep file) or shipped "
                                                   "maps' names")
    name: Str | None = setting(None, help="the sweep's name (none: the file's name without .toml)")
    robot: PositiveVec3 = setting((0.10, 0.10, 0.05), unit="m", help="the robot box's full size")
    margin: Margin = setting(0.25, unit="m", help="safety margin")
    queries: Literal["map"] | RandomQueries = setting(
        "map", help="'map': each map's own start and goal; { random = N, seed = S }: N drawn pairs")
    runs: Annotated[int, Strict, Ge(1), Le(100_000)] = setting(1, help="runs per map, query and planner (seeds "
                                                                       "seed, seed + 1, ...)")
    seed: Seed = setting(1, help="the first run's seed")
    time_limit: TimeLimit | None = setting(1.0, unit="s", help="planning time limit of each run")
    iterations: Iterations | None = setting(None, help="planning iteration limit of each run")
    stages: tuple[Literal["plan", "trajectory", "flight"], ...] = setting(
        ("plan",), help="the stages each run goes through")
    run_timeout: Annotated[float, Strict, Ge(1.0), Le(7 * 86_400)] | None = setting(
        None, unit="s", help="each run's own timeout (none: 3 x the time limit, or 30 s, + 120 s)")


@dataclass(frozen=True)
class RunSpec:
    """One isolated run: a planning run and everything downstream of it."""

    key: str
    map: str
    half_extents: tuple[float, float, float]
    margin: float
    query_index: int
    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    planner: str
    time_limit: float | None
    iterations: int | None
    seed: int
    run_index: int
    stages: tuple[str, ...]
    trajectories: tuple[TrajVariant, ...] = ()
    flights: tuple[tuple[str, str, str], ...] = ()  # (vehicle, controller, a [grid] point's flight keys as JSON)
    vmax: float = 2.0
    amax: float = 2.0
    timeout: float = 120.0
    grid: str = ""  # a [grid] point's planning, query and robot keys, as JSON (a partial Scenario)
    parts: tuple[tuple[str, str], ...] = ()  # (module, file) of parts registered outside quadplan: child imports them


@dataclass(frozen=True)
class SweepConfig:
    """A validated sweep."""

    name: str
    source: str
    runs: list[RunSpec] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)  # trajectory combinations left out (skip_incompatible)

    def describe(self) -> str:
        """The expanded grid and its size (for --dry-run)."""
        maps = sorted({r.map for r in self.runs})
        planners = sorted({r.planner for r in self.runs})
        t = self.runs[0].trajectories if self.runs else ()
        f = self.runs[0].flights if self.runs else ()
        lines = [f"sweep {self.name!r} from {self.source}: {len(self.runs)} planning runs",
                 f"  maps ({len(maps)}): " + ", ".join(Path(m).name for m in maps),
                 f"  planners ({len(planners)}): " + ", ".join(planners),
                 f"  queries per map: {len({(r.map, r.query_index) for r in self.runs}) // max(len(maps), 1)}, "
                 f"runs per cell: {len({r.run_index for r in self.runs})}",
                 f"  trajectory variants per run ({len(t)}): " + ", ".join(v.label() for v in t),
                 f"  flights per trajectory ({len(f)}): " + ", ".join(
                     f"{a}/{b}" + (f" {grid_label(c)}" if c else "") for a, b, c in f),
                 f"  grid points per planner ({len({r.grid for r in self.runs})}): "
                 + (", ".join(sorted({grid_label(r.grid) for r in self.runs if r.grid})) or "-"),
                 f"  stages: {', '.join(self.runs[0].stages) if self.runs else '-'}"]
        lines += [f"  left out (skip_incompatible): {k}" for k in self.skipped]
        return "\n".join(lines)


def _check_keys(d: dict, allowed: set, where: str, source: str) -> None:
    unknown = set(d) - allowed
    if unknown:
        raise ConfigError(f"{source}: unknown key(s) {sorted(unknown)} in {where}; known: {sorted(allowed)}")


def _list(v):
    return v if isinstance(v, list) else [v]


def _axis(v, what: str, source: str) -> list:
    """A sweep axis as a list: one value or a list of distinct values (an empty list gave no runs at exit 0; a
    value listed twice ran twice under one label)."""
    vals = _list(v)
    if not vals:
        raise ConfigError(f"{source}: {what} = []: an axis needs at least one value (leave the key out for its "
                          "default)")
    seen = []
    for x in vals:
        key = json.dumps(x, sort_keys=True, default=str)
        if key in seen:
            raise ConfigError(f"{source}: {what}: {x!r} is listed twice; list each value once (repeat runs with "
                              "[sweep] runs or seeds)")
        seen.append(key)
    return vals


def _planner_grid(entry, source: str) -> list[str]:
    if isinstance(entry, str):
        return [parse_planner(entry).label()]
    if not isinstance(entry, dict) or "name" not in entry:
        raise ConfigError(f"{source}: each [[planners]] needs a 'name'")
    _check_keys(entry, {"name", "grid", "params"}, f"planner {entry.get('name')}", source)
    for part in ("params", "grid"):  # tables of parameter = value (grid: = [values])
        if not isinstance(entry.get(part, {}), dict):
            raise ConfigError(f"{source}: planner {entry['name']}: '{part}' must be a table of parameter = "
                              f"{'value' if part == 'params' else '[values]'} (e.g. {part} = {{ range = "
                              f"{'2.0' if part == 'params' else '[1.0, 2.0]'} }}), not {entry[part]!r:.40}")
    base = dict(entry.get("params", {}))
    grid = entry.get("grid", {})
    keys = sorted(grid)
    out = []
    for combo in itertools.product(*(_axis(grid[k], f"planner {entry['name']} grid {k}", source) for k in keys)) \
            if keys else [()]:
        params = {**base, **dict(zip(keys, combo, strict=True))}
        out.append(parse_planner(entry["name"], params).label())
    return out


def random_queries(world, robot, n: int, seed: int, min_fraction: float = 0.3) -> list[tuple]:
    """n valid start/goal pairs drawn uniformly in free space, at least min_fraction of the diagonal apart."""
    c = make_checker(world, robot)
    rng = np.random.default_rng(seed)
    diag = float(np.linalg.norm(c.free_hi - c.free_lo))
    out = []
    for _ in range(200 * n):
        if len(out) == n:
            break
        a, b = rng.uniform(c.free_lo, c.free_hi, size=(2, 3))
        if c.point_valid(a) and c.point_valid(b) and np.linalg.norm(a - b) >= min_fraction * diag:
            out.append((tuple(map(float, a)), tuple(map(float, b))))
    if len(out) < n:
        raise ConfigError(f"{world.source}: found only {len(out)} of {n} random valid start/goal pairs")
    return out


# [grid]: any scenario key as an axis. Keys that have an axis of their own (their settings record's `sweep`) are
# refused (one way to say each).
def own_axes() -> dict[str, str]:
    """{scenario key: its own sweep axis} of every setting that has one (from the settings records)."""
    from ..schema import records

    return {r.key: r.sweep for r in records(Scenario) if r.own_axis}


MAX_RUNS = 1_000_000  # planning runs a sweep may expand to (each is a process); more is refused, with the count


def _ident(variant: dict) -> dict:
    """A trajectory variant as it enters a run's key: without an empty grid point (keys as before [grid])."""
    return {k: v for k, v in variant.items() if k != "settings" or v}


MAX_VARIANT_POINTS = 10_000  # [grid] points of the trajectory or the flight level (each is checked before any run)


def _grid_points(d: dict, source: str, stages: tuple[str, ...] = ("plan", "trajectory", "flight"),
                 fixed_runs: int = 1) -> tuple[list[dict], list[dict], list[dict]]:
    """The [grid] table as its points per level: run level (robot, query, planning), trajectory, flight; each a
    list of partial sections (nested dicts), the cartesian product of the axes of that level. Sized before it
    is expanded: fixed_runs (maps x queries x planners x runs) times the run level's points may be at most
    MAX_RUNS, each other level at most MAX_VARIANT_POINTS; a level whose stage the sweep does not run is
    refused (its keys changed nothing)."""
    grid = d.get("grid", {})
    if not isinstance(grid, dict):
        raise ConfigError(f"{source}: [grid] must be a table of dotted keys, e.g. \"robot.margin\" = [0.1, 0.2]")
    flat = flatten(grid)
    axes = {"run": {}, "trajectory": {}, "flight": {}}
    for key, values in flat.items():
        own = own_axes()
        if key in own:
            raise ConfigError(f"{source}: [grid] {key}: this setting has its own axis: use {own[key]}")
        section = key.split(".")[0]
        if section not in ("robot", "query", "planning", "trajectory", "flight"):
            raise ConfigError(f"{source}: [grid] {key}: not a scenario key (sections: robot, query, planning, "
                              "trajectory, flight; e.g. \"planning.space\" = [\"r3\", \"se3\"])")
        level = section if section in ("trajectory", "flight") else "run"
        if level != "run" and level not in stages:
            raise ConfigError(f"{source}: [grid] {key}: the sweep does not run the {level} stage ([sweep] stages "
                              f"{list(stages)}), so this axis would change nothing; add the stage or drop the key")
        if isinstance(values, list) and len(values) > MAX_RUNS:
            raise ConfigError(f"{source}: [grid] {key}: {len(values):,} values, more than a sweep may run")
        values = _axis(values, f"[grid] {key}", source)
        axes[level][key] = values
    size = {level: math.prod(len(v) for v in a.values()) for level, a in axes.items()}
    if fixed_runs * size["run"] > MAX_RUNS:
        raise ConfigError(f"{source}: the sweep expands to {fixed_runs * size['run']:,} planning runs ({fixed_runs:,} "
                          f"of maps x queries x planners x runs, times {size['run']:,} [grid] points), more than "
                          f"{MAX_RUNS:,}; split it or shrink an axis")
    for level in ("trajectory", "flight"):
        if size[level] > MAX_VARIANT_POINTS:
            raise ConfigError(f"{source}: [grid] has {size[level]:,} {level} points, more than "
                              f"{MAX_VARIANT_POINTS:,}; shrink an axis")

    def points(level):
        keys = sorted(axes[level])
        return [nest(dict(zip(keys, combo, strict=True))) for combo in itertools.product(*(axes[level][k]
                                                                                           for k in keys))]

    return points("run"), points("trajectory"), points("flight")


def _sweep_maps(sw: SweepSection, path: Path, source: str) -> list[str]:
    """The [sweep] maps entries as files: globs relative to the sweep file (else to the current directory), or a
    shipped map by name ('map1.txt', 'city': the example sweeps run from any directory)."""
    maps = []
    for pattern in _list(list(sw.maps) if isinstance(sw.maps, tuple) else sw.maps):
        hits = sorted(glob.glob(str(path.parent / pattern))) or sorted(glob.glob(pattern))
        if not hits:
            from ..world.shipped import shipped_or_path

            shipped = shipped_or_path(pattern)
            hits = [shipped] if Path(shipped).is_file() else []
        if not hits:
            raise ConfigError(f"{source}: maps entry {pattern!r} matches no file (nor a shipped map's name)")
        maps += hits
    if not maps:
        raise ConfigError(f"{source}: [sweep] maps is empty; list map files or globs")
    return maps


def _sweep_planners(d: dict, source: str) -> list[str]:
    """The [[planners]] as labels, each configuration once."""
    entries = d.get("planners", ["RRTstar"])
    if not isinstance(entries, list):
        raise ConfigError(f"{source}: planners must be a list of names or [[planners]] tables (e.g. planners = "
                          f"[\"RRTstar\", \"boxes\"]), not {entries!r:.40}")
    planners = [lbl for e in entries for lbl in _planner_grid(e, source)]
    twice = sorted({lbl for lbl in planners if planners.count(lbl) > 1})
    if twice:
        raise ConfigError(f"{source}: [[planners]]: {', '.join(twice)} is listed twice (the same configuration); "
                          "list each once (repeat runs with [sweep] runs or seeds)")
    if not planners:
        raise ConfigError(f"{source}: no planners; list at least one [[planners]] (or leave it out for RRTstar)")
    return planners


def _check_run_points(run_points, planners, maps, robot, sw: SweepSection, source: str) -> None:
    """What a planner cannot honour at a [grid] point is refused here, not in a run (the same loader)."""

    for point in run_points:
        where = f"{source} [grid] {grid_label(json.dumps(point))}" if point else source
        for label in planners:
            base = {"world": maps[0], "robot": {"half_extents": list(robot.half_extents), "margin": robot.margin},
                    "planning": {"planner": label, "time_limit": sw.time_limit, "iterations": sw.iterations},
                    "stages": ["plan"]}
            scen = load(Scenario, merge(base, point), where)
            try:
                check_capabilities(scen.planning.planner, iterations=sw.iterations, space=scen.planning.space,
                                   objective=scen.planning.objective, goal_tolerance=scen.query.goal_tolerance)
            except ConfigError as e:
                raise ConfigError(f"{where}: planner {label}: {e}") from None


def _traj_variants(tr: dict, stages, traj_points, source: str) -> tuple[list, list, tuple[float, float]]:
    """The [trajectory] table's variants (the product of its own axes, each with every [grid] trajectory point),
    the combinations left out (skip_incompatible), and the sweep's (vmax, amax). Each variant is loaded and
    checked as the trajectory stage would, before any run."""

    _check_keys(tr, traj_table_keys(), "[trajectory]", source)
    skip_incompatible = tr.get("skip_incompatible", False)
    if not isinstance(skip_incompatible, bool):
        raise ConfigError(f"{source}: [trajectory] skip_incompatible = {skip_incompatible!r}: true or false")
    scalars = {r.name: tr.get(axis_name(r), r.default) for r in variant_scalars()}
    axes = variant_records()
    variants, skipped, ts = [], [], None
    # a table whose stage the sweep leaves out is checked all the same (it was silently ignored, even when
    # invalid), and expands to nothing
    none = tuple(r.default for r in variant_scalars())  # (vmax, amax) of a sweep without trajectories
    if "trajectory" not in stages and not tr:
        return [], [], none
    for combo in itertools.product(*(_axis(tr.get(axis_name(r), [r.default]), f"[trajectory] {axis_name(r)}",
                                           source) for r in axes)):
        v = TrajVariant(**{r.column: val for r, val in zip(axes, combo, strict=True)})
        if v.time_allocation == "scaled":  # the scaled allocation has no time weight: one variant for it
            v = replace(v, time_weight=None)
        if v in variants:
            continue
        for tp in traj_points:
            vp = replace(v, settings=json.dumps(tp["trajectory"], sort_keys=True) if tp else "")
            # what the trajectory stage would refuse, refused here (before any run), by the same loader
            ts = load(TrajectorySettings, merge(variant_settings(asdict(vp), scalars["vmax"], scalars["amax"]),
                                                tp.get("trajectory", {})),
                      f"{source} [trajectory]" + (" [grid]" if tp else ""))
            try:
                check_settings(ts)
            except QuadplanError as e:
                if skip_incompatible:  # said in the file: such combinations are left out, and listed
                    skipped.append(f"{vp.label()}: {e}")
                    continue
                raise ConfigError(f"{source}: [trajectory] {vp.label()}: {e} (or set [trajectory] "
                                  "skip_incompatible = true to leave such combinations out)") from None
            mn = vp.minimize
            variants.append(replace(vp, degree=ts.qp.degree, minimize=mn if isinstance(mn, str) else str(mn),
                                    time_weight=None if vp.time_weight is None else ts.time_weight))
    if "trajectory" not in stages:
        return [], [], none
    return variants, skipped, ((ts.vmax, ts.amax) if variants else none)


def _flight_variants(fl: dict, stages, flight_points, maps, source: str) -> list[tuple[str, str, str]]:
    """The [flight] table's (vehicle, controller, [grid] flight keys as JSON), each checked as the flight
    stage would (vehicle files, gains against the controller), before any run."""

    _check_keys(fl, flight_table_keys(), "[flight]", source)
    flights = []
    if "flight" not in stages and not fl:
        return []
    if "flight" in stages and "trajectory" not in stages:
        raise ConfigError(f"{source}: the flight stage needs the trajectory stage")

    defaults = {r.name: r.default for r in flight_axis_records()}
    for veh, ctl in itertools.product(_axis(fl.get("vehicles", [defaults["vehicle"]]), "[flight] vehicles", source),
                                      _axis(fl.get("controllers", [defaults["controller"]]), "[flight] controllers",
                                            source)):
        for fp in flight_points:
            f = load(FlightSettings, merge({"vehicle": veh, "controller": ctl}, fp.get("flight", {})),
                     f"{source} [flight]" + (" [grid]" if fp else ""))
            try:
                check_scenario(Scenario(world=maps[0], flight=f, stages=("plan", "trajectory", "flight")))
            except QuadplanError as e:
                where = f" [grid] {grid_label(json.dumps(fp))}" if fp else ""
                raise ConfigError(f"{source}: [flight] {veh}/{ctl}{where}: {e}") from None
            flights.append((veh, ctl, json.dumps(fp["flight"], sort_keys=True) if fp else ""))
    return flights if "flight" in stages else []  # checked, not flown


def load_sweep(path: str | Path) -> SweepConfig:
    """Read, validate and expand a sweep TOML (map paths are relative to the file, else to the current
    directory)."""

    path = Path(path)
    source = str(path)
    d = read_toml(path, "sweep file")
    _check_keys(d, _TOP, "the top level", source)
    sw = load(SweepSection, d.get("sweep", {}), f"{source} [sweep]")
    maps = _sweep_maps(sw, path, source)
    robot = Robot(tuple(v / 2 for v in sw.robot), sw.margin)
    planners = _sweep_planners(d, source)
    time_limit, iterations = sw.time_limit, sw.iterations
    if time_limit is None and iterations is None:
        raise ConfigError(f"{source}: give [sweep] time_limit and/or iterations")
    stages = sw.stages
    n_queries = 1 if sw.queries == "map" else sw.queries.random
    run_points, traj_points, flight_points = _grid_points(d, source, stages,
                                                          len(maps) * n_queries * len(planners) * sw.runs)
    _check_run_points(run_points, planners, maps, robot, sw, source)
    if stages != tuple(s for s in ("plan", "trajectory", "flight") if s in stages) or "plan" not in stages:
        raise ConfigError(f"{source}: [sweep] stages: 'plan', then optionally 'trajectory', then 'flight'; "
                          f"got {list(stages)}")
    variants, skipped, limits = _traj_variants(d.get("trajectory", {}), stages, traj_points, source)
    flights = _flight_variants(d.get("flight", {}), stages, flight_points, maps, source)
    parts = part_modules(planners, [v.solver for v in variants], [c for _, c, *_ in flights], source)
    queries, n_runs, seed0 = sw.queries, sw.runs, sw.seed
    timeout = sw.run_timeout or 3 * (time_limit or 10) + 120
    total = len(maps) * n_queries * len(planners) * n_runs * len(run_points)
    if total > MAX_RUNS:
        raise ConfigError(f"{source}: the sweep expands to {total:,} planning runs ({len(maps)} maps x {n_queries} "
                          f"queries x {len(planners)} planners x {n_runs} runs x {len(run_points)} grid points), "
                          f"more than {MAX_RUNS:,}; split it or shrink an axis")
    runs = []
    for m in maps:
        world = load_world(m)
        if queries == "map":
            if world.query is None:
                raise ConfigError(f"{source}: {m} has no start/goal; use queries = {{ random = N, seed = S }}")
            qs = [(tuple(map(float, world.query.start)), tuple(map(float, world.query.goal)))]
        else:
            qs = random_queries(world, robot, queries.random, queries.seed)
        for qi, (s, g) in enumerate(qs):
            for point in run_points:
                rob = point.get("robot", {})
                r = Robot(tuple(rob.get("half_extents", robot.half_extents)), rob.get("margin", robot.margin))
                check_query(world, r, Query(s, g))  # bad start/goal fails here, not in a worker
                grid = json.dumps(point, sort_keys=True) if point else ""
                for planner in planners:
                    for run in range(n_runs):
                        seed = seed0 + run
                        ident = dict(map=str(Path(m).resolve()), h=r.half_extents, m=r.margin, s=s, g=g,
                                     planner=planner, t=time_limit, i=iterations, seed=seed, run=run,
                                     stages=stages, traj=[_ident(asdict(v)) for v in variants],
                                     fl=[f if f[2] else f[:2] for f in flights],  # keys as before [grid]
                                     **({"grid": point} if point else {}))
                        key = hashlib.sha1(json.dumps(ident, sort_keys=True).encode()).hexdigest()[:16]
                        runs.append(RunSpec(key, m, r.half_extents, r.margin, qi, s, g, planner, time_limit,
                                            iterations, seed, run, stages, tuple(variants), tuple(flights),
                                            limits[0], limits[1], timeout, grid, parts))
    return SweepConfig(sw.name or path.stem, source, runs, skipped)


def part_modules(planners, solvers, controllers, source: str) -> tuple[tuple[str, str], ...]:
    """(module, file) of every part a sweep uses that was registered outside quadplan (its record says where), for
    the workers to import before a run (child.import_parts); a part registered where no worker can import it (a
    notebook's or a script's __main__, a module without a file) is refused here, before any run."""
    records = [("planner", planner_info(parse_planner(p).name)) for p in planners]
    records += [("solver", BACKENDS[s]) for s in solvers if s in BACKENDS]
    records += [("controller", controller(c)) for c in controllers]
    out = {}
    for kind, r in records:
        if not r.module or r.module == "quadplan" or r.module.startswith("quadplan."):
            continue  # quadplan's own: every worker has it
        if r.module == "__main__" or not r.file or not Path(r.file).is_file():
            where = "a notebook or script (__main__)" if r.module == "__main__" else f"module {r.module} (no file)"
            raise ConfigError(f"{source}: {kind} {r.name} was registered in {where}, which the sweep's worker "
                              "processes cannot import; put its registration in a module (a .py file) and import "
                              f"that, or name the module in ${PLUGINS_ENV}")
        out[r.module] = str(Path(r.file).resolve())
    return tuple(sorted(out.items()))
