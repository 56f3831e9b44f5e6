"""Sweep configs (TOML): maps x robot x queries x planners (with parameter grids) x runs, and per planning run
the trajectory grid (degree x minimised derivative x continuity x solver x corridor) and flights (vehicle x
controller). Validated up front; expand() gives the list of RunSpecs, each with a stable key for --resume."""

from __future__ import annotations

import glob
import hashlib
import itertools
import json
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from annotated_types import Ge, Le

from ..errors import ConfigError, QuadplanError
from ..planning.registry import parse_planner
from ..schema import NonNegativeFloat, NonNegativeInt, PositiveVec3, Str, Strict, Validated, load, no_extra
from ..tomlfile import read_toml
from ..trajectory.allocation import DEFAULT_TIME_WEIGHT
from ..trajectory.optimise import TrajectorySettings, check_settings
from ..trajectory.solvers import DEFAULT_SOLVER
from .child import variant_settings

_TOP = {"sweep", "planners", "trajectory", "flight"}
_TRAJ = {"orders", "minimize", "continuity", "solvers", "corridor", "vmax", "amax", "time_allocation",
         "time_weight", "skip_incompatible"}
_FLIGHT = {"vehicles", "controllers"}


@no_extra
@dataclass(frozen=True)
class RandomQueries(Validated):
    """queries = { random = N, seed = S }: N valid start/goal pairs drawn with seed S."""

    random: Annotated[int, Strict, Ge(1), Le(100_000)]
    seed: NonNegativeInt = 0


@no_extra
@dataclass(frozen=True)
class SweepSection(Validated):
    """The [sweep] table: maps (files or globs, relative to the sweep file), robot box size (m) and margin
    (m), queries ("map": each map's own, or random ones), runs per cell, the first seed, the planning budget
    (time_limit s and/or iterations), the stages, and each run's own timeout (s; default 3 x the time limit
    + 120 s)."""

    maps: tuple[Str, ...] | Str = ()
    name: Str | None = None
    robot: PositiveVec3 = (0.10, 0.10, 0.05)
    margin: NonNegativeFloat = 0.25
    queries: Literal["map"] | RandomQueries = "map"
    runs: Annotated[int, Strict, Ge(1), Le(100_000)] = 1
    seed: Annotated[int, Strict, Ge(1), Le(2**31 - 1)] = 1
    time_limit: Annotated[float, Strict, Ge(1e-3), Le(86_400)] | None = 1.0
    iterations: Annotated[int, Strict, Ge(1), Le(10**9)] | None = None
    stages: tuple[Literal["plan", "trajectory", "flight"], ...] = ("plan",)
    run_timeout: Annotated[float, Strict, Ge(1.0), Le(7 * 86_400)] | None = None


@dataclass(frozen=True)
class TrajVariant:
    """One trajectory configuration of the grid."""

    degree: int
    minimize: str
    continuity: int | None
    solver: str
    corridor: str
    time_allocation: str | None = None
    time_weight: float | None = DEFAULT_TIME_WEIGHT

    def label(self) -> str:
        """Short name."""
        c = "" if self.continuity is None else f" C{self.continuity}"
        a = "" if self.time_allocation is None else f" {self.time_allocation}"
        a += "" if self.time_allocation is None or self.time_weight is None else f" w{self.time_weight:g}"
        return f"deg{self.degree} {self.minimize}{c} {self.solver} {self.corridor}{a}"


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
    flights: tuple[tuple[str, str], ...] = ()
    vmax: float = 2.0
    amax: float = 2.0
    timeout: float = 120.0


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
                 f"  flights per trajectory ({len(f)}): " + ", ".join(f"{a}/{b}" for a, b in f),
                 f"  stages: {', '.join(self.runs[0].stages) if self.runs else '-'}"]
        lines += [f"  left out (skip_incompatible): {k}" for k in self.skipped]
        return "\n".join(lines)


def _check_keys(d: dict, allowed: set, where: str, source: str) -> None:
    unknown = set(d) - allowed
    if unknown:
        raise ConfigError(f"{source}: unknown key(s) {sorted(unknown)} in {where}; known: {sorted(allowed)}")


def _list(v):
    return v if isinstance(v, list) else [v]


def _planner_grid(entry, source: str) -> list[str]:
    if isinstance(entry, str):
        return [parse_planner(entry).label()]
    if not isinstance(entry, dict) or "name" not in entry:
        raise ConfigError(f"{source}: each [[planners]] needs a 'name'")
    _check_keys(entry, {"name", "grid", "params"}, f"planner {entry.get('name')}", source)
    base = dict(entry.get("params", {}))
    grid = entry.get("grid", {})
    keys = sorted(grid)
    out = []
    for combo in itertools.product(*(_list(grid[k]) for k in keys)) if keys else [()]:
        params = {**base, **dict(zip(keys, combo, strict=True))}
        out.append(parse_planner(entry["name"], params).label())
    return out


def random_queries(world, robot, n: int, seed: int, min_fraction: float = 0.3) -> list[tuple]:
    """n valid start/goal pairs drawn uniformly in free space, at least min_fraction of the diagonal apart."""
    from ..world.geometry import make_checker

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


def load_sweep(path: str | Path) -> SweepConfig:
    """Read, validate and expand a sweep TOML (map paths are relative to the file, else to the current
    directory)."""
    from ..world import Robot, check_query, load_world

    path = Path(path)
    source = str(path)
    d = read_toml(path, "sweep file")
    _check_keys(d, _TOP, "the top level", source)
    sw = load(SweepSection, d.get("sweep", {}), f"{source} [sweep]")
    maps = []
    for pattern in _list(list(sw.maps) if isinstance(sw.maps, tuple) else sw.maps):
        hits = sorted(glob.glob(str(path.parent / pattern))) or sorted(glob.glob(pattern))
        if not hits:
            raise ConfigError(f"{source}: maps entry {pattern!r} matches no file")
        maps += hits
    if not maps:
        raise ConfigError(f"{source}: [sweep] maps is empty; list map files or globs")
    robot = Robot(tuple(v / 2 for v in sw.robot), sw.margin)
    planners = [lbl for e in d.get("planners", ["RRTstar"]) for lbl in _planner_grid(e, source)]
    time_limit, iterations = sw.time_limit, sw.iterations
    if time_limit is None and iterations is None:
        raise ConfigError(f"{source}: give [sweep] time_limit and/or iterations")
    from ..planning.plan import check_capabilities

    for label in planners:  # what a planner cannot honour is refused here, not in a run
        try:
            check_capabilities(parse_planner(label), iterations=iterations, space="r3", objective="length",
                               goal_tolerance=0.0)
        except ConfigError as e:
            raise ConfigError(f"{source}: planner {label}: {e}") from None
    stages = sw.stages
    if stages != tuple(s for s in ("plan", "trajectory", "flight") if s in stages) or "plan" not in stages:
        raise ConfigError(f"{source}: [sweep] stages: 'plan', then optionally 'trajectory', then 'flight'; "
                          f"got {list(stages)}")
    tr = d.get("trajectory", {})
    _check_keys(tr, _TRAJ, "[trajectory]", source)
    variants, skipped = [], []
    skip_incompatible = tr.get("skip_incompatible", False)
    if not isinstance(skip_incompatible, bool):
        raise ConfigError(f"{source}: [trajectory] skip_incompatible = {skip_incompatible!r}: true or false")
    if "trajectory" in stages:
        grid = itertools.product(_list(tr.get("orders", [7])), _list(tr.get("minimize", ["snap"])),
                                 _list(tr.get("continuity", [None])), _list(tr.get("solvers", [DEFAULT_SOLVER])),
                                 _list(tr.get("corridor", ["bernstein"])), _list(tr.get("time_allocation", [None])),
                                 _list(tr.get("time_weight", [DEFAULT_TIME_WEIGHT])))
        for deg, mn, cont, sv, cor, alloc, tw in grid:
            # the scaled allocation has no time weight: one variant for it, whatever the weights listed
            tw = None if alloc == "scaled" else tw
            v = TrajVariant(deg, mn, cont, sv, cor, alloc, tw)
            if v in variants:
                continue
            # what the trajectory stage would refuse, refused here (before any run), by the same loader
            ts = load(TrajectorySettings, variant_settings(asdict(v), tr.get("vmax", 2.0), tr.get("amax", 2.0)),
                      f"{source} [trajectory]")
            try:
                check_settings(ts)
            except QuadplanError as e:
                if skip_incompatible:  # said in the file: such combinations are left out, and listed
                    skipped.append(f"{v.label()}: {e}")
                    continue
                raise ConfigError(f"{source}: [trajectory] {v.label()}: {e} (or set [trajectory] "
                                  "skip_incompatible = true to leave such combinations out)") from None
            variants.append(replace(v, degree=ts.qp.degree, minimize=mn if isinstance(mn, str) else str(mn),
                                    time_weight=None if tw is None else ts.time_weight))
    limits = (ts.vmax, ts.amax) if variants else (2.0, 2.0)
    fl = d.get("flight", {})
    _check_keys(fl, _FLIGHT, "[flight]", source)
    flights = []
    if "flight" in stages:
        if "trajectory" not in stages:
            raise ConfigError(f"{source}: the flight stage needs the trajectory stage")
        from ..flight import FlightSettings
        from ..pipeline import Scenario, check_scenario

        for veh, ctl in itertools.product(_list(fl.get("vehicles", ["tello"])), _list(fl.get("controllers",
                                                                                             ["px4-pid"]))):
            f = load(FlightSettings, {"vehicle": veh, "controller": ctl}, f"{source} [flight]")
            check_scenario(Scenario(world=maps[0], flight=f, stages=("plan", "trajectory", "flight")))
            flights.append((veh, ctl))
    queries, n_runs, seed0 = sw.queries, sw.runs, sw.seed
    timeout = sw.run_timeout or 3 * (time_limit or 10) + 120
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
            from ..world import Query

            check_query(world, robot, Query(s, g))  # bad start/goal fails here, not in a worker
            for planner in planners:
                for run in range(n_runs):
                    seed = seed0 + run
                    ident = dict(map=str(Path(m).resolve()), h=robot.half_extents, m=robot.margin, s=s, g=g,
                                 planner=planner, t=time_limit, i=iterations, seed=seed, run=run, stages=stages,
                                 traj=[asdict(v) for v in variants], fl=flights)
                    key = hashlib.sha1(json.dumps(ident, sort_keys=True).encode()).hexdigest()[:16]
                    runs.append(RunSpec(key, m, robot.half_extents, robot.margin, qi, s, g, planner, time_limit,
                                        iterations, seed, run, stages, tuple(variants), tuple(flights),
                                        limits[0], limits[1], timeout))
    return SweepConfig(sw.name or path.stem, source, runs, skipped)
