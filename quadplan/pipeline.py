"""The pipeline: one function per stage and run(scenario). The CLI and the benchmark harness both call it.

    world file -> World -> plan -> PlanResult -> optimise (corridor + QP) -> TrajectoryResult -> fly -> FlightResult

A stage that fails stops the run with its status recorded; the earlier stages' results are kept.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from annotated_types import Ge, Le

from .errors import ConfigError, QuadplanError
from .flight import FlightResult, FlightSettings, fly, load_gains, load_vehicle
from .flight.controllers import check_gains, default_gains, loop_divisors
from .planning import PlanResult, path_length, plan
from .planning.plan import check_capabilities
from .planning.settings import PlanningSettings
from .planning.simplify import shortcut
from .schema import Bool, Str, Strict, Validated, Vec3, check_arg, dump, finite, load, no_extra, setting
from .status import FlightStatus, TrajectoryStatus
from .tomlfile import read_toml
from .trajectory import TrajectoryResult, TrajectorySettings, optimise
from .trajectory.optimise import check_settings
from .trajectory.solvers import ModelCache
from .world import CheckedQuery, Query, Robot, World, check_query, load_world, make_checker
from .world.shipped import shipped_or_path

STAGES = ("plan", "trajectory", "flight")


@no_extra
@dataclass(frozen=True)
class QuerySettings(Validated):
    """A start and a goal (m) replacing the map's own (both or neither), and the goal tolerance (m)."""

    start: Vec3 | None = setting(None, unit="m", manual=True, help="start position (overrides the map's)",
                                 sweep="[sweep] queries")
    goal: Vec3 | None = setting(None, unit="m", manual=True, help="goal position (overrides the map's)",
                                sweep="[sweep] queries")
    goal_tolerance: Annotated[float, Strict, finite, Ge(0), Le(1000)] = setting(
        0.0, unit="m", help="how close to the goal counts as reached")

    def __post_init__(self):
        super().__post_init__()
        if (self.start is None) != (self.goal is None):
            raise ConfigError("give both start and goal, or neither (then the map's own are used)")


@no_extra
@dataclass(frozen=True)
class Scenario(Validated):
    """Everything one run needs, in sections named as the TOML tables: world (a map file; in a TOML file,
    relative to it), clip (clip boxes to the bounds), robot, query, planning, trajectory, flight, and the
    stages to run. Every field is validated by quadplan.schema.load; check_scenario() adds what needs the
    registries (vehicle files, gains against the controller)."""

    world: Str = setting(flag=None, help="the map file (the CLI's MAP; in a TOML file, relative to it)",
                         sweep="[sweep] maps")
    clip: Bool = setting(False, help="clip boxes that stick out of the boundary", sweep="the map files")
    robot: Robot = Robot()
    query: QuerySettings = QuerySettings()
    planning: PlanningSettings = PlanningSettings()
    trajectory: TrajectorySettings = TrajectorySettings()
    flight: FlightSettings = FlightSettings()
    stages: tuple[Literal[STAGES], ...] = setting(STAGES, flag=None, help="the stages to run (the CLI: its command)",
                                                  sweep="[sweep] stages")

    def __post_init__(self):
        super().__post_init__()
        if not self.stages or self.stages != STAGES[:len(self.stages)]:
            raise ConfigError(f"stages {list(self.stages)}: use {list(STAGES[:1])}, {list(STAGES[:2])} or "
                              f"{list(STAGES)} (each stage needs the ones before it)")


def scenario_query(s: Scenario, world: World) -> Query | None:
    """The scenario's start/goal (or the map's own) with the scenario's goal tolerance."""
    q = s.query
    if q.start is not None:
        return Query(q.start, q.goal, q.goal_tolerance)
    if world.query is None:
        return None
    return Query(world.query.start, world.query.goal, q.goal_tolerance)


def check_scenario(s: Scenario) -> None:
    """What the settings' types cannot say, refused before any work: the trajectory back end against the
    formulation, the vehicle and gains files, the gains against the controller."""
    p = s.planning
    check_capabilities(p.planner, iterations=p.iterations, space=p.space, objective=p.objective,
                       goal_tolerance=s.query.goal_tolerance)
    if "trajectory" in s.stages:
        check_settings(s.trajectory)
    if "flight" in s.stages:
        veh = load_vehicle(s.flight.vehicle)
        if any(2 * h < v - 1e-12 for h, v in zip(s.robot.half_extents, veh.size, strict=True)):
            raise ConfigError(f"the robot box planned for ({', '.join(f'{2 * h:g}' for h in s.robot.half_extents)} m) "
                              f"is smaller than vehicle {veh.name}'s body ({', '.join(f'{v:g}' for v in veh.size)} "
                              "m); plan with a robot at least that size")
        gains = s.flight.gains if s.flight.gains is not None else default_gains(s.flight.controller, veh.name)
        if gains is None:
            raise ConfigError(f"no default gains for {s.flight.controller} on {veh.name}; give flight.gains")

        g = load_gains(gains, s.flight.controller)
        check_gains(g, s.flight.controller, veh.name)  # the type against the controller, the file's vehicles
        loop_divisors(g, s.flight.dt)  # the rates against the step


@dataclass(frozen=True, eq=False)
class RunResult:
    """Every stage's result (None where it did not run), which stage failed and why."""

    scenario: Scenario
    world: World
    query: CheckedQuery | None
    plan: PlanResult | None = None
    trajectory: TrajectoryResult | None = None
    flight: FlightResult | None = None
    failed_stage: str | None = None
    error: str | None = None
    notes: tuple[str, ...] = field(default=())
    given_length: float | None = None  # m: the length of a given path (what was optimised), when not planned

    @property
    def ok(self) -> bool:
        """Every requested stage succeeded."""
        return self.failed_stage is None

    def summary(self) -> dict:
        """One row of headline numbers."""
        p, t, f = self.plan, self.trajectory, self.flight
        return {
            "map": Path(self.scenario.world).stem, "ok": self.ok, "failed_stage": self.failed_stage,
            "error": self.error,
            "plan_time": p.time if p else None, "path_length": p.length if p else self.given_length,
            "traj_cost": t.cost if t and t.ok else None,
            "traj_duration": t.trajectory.duration if t and t.ok else None,
            "rmse": f.metrics["rmse"] if f else None, "max_error": f.metrics["max_error"] if f else None,
            "collided": f.metrics.get("collided") if f else None,
            "scenario": dump(self.scenario),
        }


def plan_stage(s: Scenario, world: World, cq: CheckedQuery, isolate: bool = False) -> PlanResult:
    """Plan with the scenario's planning settings (isolate: a native planner's crash is status 'crash')."""
    return plan(world, s.robot, cq, s.planning, isolate=isolate)


def trajectory_stage(s: Scenario, world: World, pr: PlanResult, cache: ModelCache | None = None,
                     durations=None) -> TrajectoryResult:
    """Optimise a trajectory through the plan's path (escape legs checked for the bare robot); durations: one
    solve at these piece durations (s) instead of an allocation."""
    return optimise(pr.path, world, s.robot, s.trajectory, head=pr.head, tail=pr.tail,
                    cache=cache, durations=durations)


def trajectory_failure(tr: TrajectoryResult) -> str | None:
    """Why a trajectory is not a success (None if it is): none produced, or it leaves the free space."""
    if not tr.ok:
        return tr.status
    if tr.status in TrajectoryStatus.UNCERTIFIED:
        why = tr.certificate.why() if tr.certificate is not None else next(
            (a for a in reversed(tr.attempts) if "not certified" in a), "not certified")
        return f"{tr.status}: {tr.solver}'s answer is not certified optimal ({why})"
    if tr.status == TrajectoryStatus.OVER_LIMITS:
        return (f"over limits: the trajectory exceeds the limits at dense samples (max speed {tr.max_speed:.4f} "
                f"m/s, vmax {tr.settings.vmax:g}; max acceleration {tr.max_acceleration:.4f} m/s^2, amax "
                f"{tr.settings.amax:g}); its QP has no limits that bind them (solve with --vmax/--amax in the QP, or "
                "without --durations)")
    if tr.collides:
        return (f"the trajectory ({tr.status}) leaves the free space (obstacles grown by the robot and margin) "
                f"at dense samples; it is up to {tr.max_violation_mm:.1f} mm outside its corridor")
    return None


def flight_failure(fr: FlightResult) -> str | None:
    """Why a flight is not a success (None if it is): it did not reach the goal, or it hit something."""
    m = fr.metrics
    if m.get("collided"):
        step = m.get("first_collision_step")
        where = f" at t = {fr.t[step]:.2f} s, position {tuple(round(float(v), 3) for v in fr.states[step, :3])}" \
            if step is not None else " (it left the map's bounds)"
        return f"the flight collided{where} ({fr.status})"
    return None if fr.status == FlightStatus.GOAL_REACHED else fr.status


def plan_failure(pr: PlanResult) -> str | None:
    """Why a plan is not a success (None if it is), in words that say what to change."""
    if pr.solved:
        return None
    why = {
        "approximate solution": "the path ends where the planner got to, short of the goal; give it more --time or "
                                "--iterations, or another --planner",
        "timeout": "no path within the planner's budget; give it more --time or --iterations, or another --planner",
        "infeasible": next((n.removeprefix("infeasible: ") for n in pr.notes if n.startswith("infeasible")),
                           "the free space does not connect start and goal"),
        "crash": "the planner's native code crashed (this process went on); try another --planner",
    }.get(pr.status)
    return f"{pr.status} ({why})" if why else pr.status


def given_path(world: World, robot: Robot, cq: CheckedQuery, path) -> tuple[np.ndarray, int, int]:
    """A path given to optimise instead of planning, checked before any work: (n, 3) finite m, from the
    query's start to its goal, collision-free for the robot with its margin, except for escape legs (when the
    start or goal was repaired, a planner's own path.csv begins/ends with the legs plan() adds, flown by the bare
    robot). Returns (path, head, tail): the legs' segment counts. ConfigError naming the segment otherwise."""
    P = np.asarray(path, float)
    if P.ndim != 2 or P.shape[1] != 3 or len(P) < 2 or not np.all(np.isfinite(P)) or np.any(np.abs(P) > 1e7):
        raise ConfigError(f"a given path is (n >= 2, 3) finite x,y,z in m within 1e7 m of 0; got shape {P.shape}, "
                          f"largest |value| {float(np.max(np.abs(P))) if P.size else 0:g}")

    def legs(escape, at_start):
        e = np.asarray(escape, float).reshape(-1, 3)
        k = len(e)
        part = P[:k] if at_start else P[len(P) - k:]
        return k - 1 if k > 1 and len(P) > k and np.allclose(part, e, rtol=0, atol=1e-6) else 0

    head, tail = legs(cq.start.escape, True), legs(cq.goal.escape[::-1], False)
    tol = 1e-6
    for name, point in (("start", cq.query.start), ("goal", cq.query.goal)):
        end = P[0] if name == "start" else P[-1]
        if np.linalg.norm(end - point) > tol:
            raise ConfigError(f"the given path {'begins' if name == 'start' else 'ends'} at "
                              f"{tuple(round(float(v), 6) for v in end)}, not at the {name} "
                              f"{tuple(round(float(v), 6) for v in point)}; give the query it was planned for")
    full, bare = make_checker(world, robot), make_checker(world, robot.bare(), bounds_shrink=0.0)
    n = len(P) - 1
    for i in range(n):
        checker = bare if i < head or i >= n - tail else full
        if not (checker.point_valid(P[i]) and checker.point_valid(P[i + 1]) and
                checker.segment_valid(P[i], P[i + 1])):
            who = "the bare robot (an escape leg)" if checker is bare else \
                f"the robot with its {robot.margin:g} m margin"
            raise ConfigError(f"the given path is not collision-free: segment {i + 1} of {n}, "
                              f"{tuple(round(float(v), 3) for v in P[i])} -> "
                              f"{tuple(round(float(v), 3) for v in P[i + 1])}, leaves the free space of {who}; "
                              "plan it with the same robot and margin")
    return P, head, tail


MAX_GIVEN_SEGMENTS = 256  # a given path with more segments is thinned (one corridor piece per segment otherwise)


def thin_path(P: np.ndarray, checker, head: int = 0, tail: int = 0) -> np.ndarray:
    """A dense given path (n, 3) m thinned within the same free space: between the escape legs (head, tail
    segments, kept as they are), from each kept point the next kept one is found by a galloping then binary
    search for a later point the straight segment to which the exact checker (robot and margin) accepts, then
    planning.simplify.shortcut drops what is still redundant. O(n log n) exact segment checks; every segment
    of the result is checked; the ends and the legs are kept."""
    n = len(P) - 1
    lo, hi = head, n - tail  # the part with the margin: points lo..hi
    mid, i, keep = P[lo:hi + 1], 0, [0]
    last = len(mid) - 1
    while i < last:
        step, good = 1, i + 1  # i -> i + 1 is valid (the path was checked segment by segment)
        while good < last:
            j = min(i + 2 * step, last)
            if not checker.segment_valid(mid[i], mid[j]):
                break
            good, step = j, 2 * step
        bad = min(i + 2 * step, last) if good < last else last + 1
        while bad - good > 1:  # good sees, bad does not (or is past the end)
            m = (good + bad) // 2
            if checker.segment_valid(mid[i], mid[m]):
                good = m
            else:
                bad = m
        keep.append(good)
        i = good
    thinned = shortcut(mid[keep], checker)
    return np.concatenate([P[:lo], thinned, P[hi + 1:]])


def run(scenario: Scenario, cache: ModelCache | None = None, isolate: bool = False, *, path=None,
        trajectory=None, world: World | None = None, durations=None) -> RunResult:
    """The one place that sequences the stages and decides what a failure is. Every input is checked before
    any work (a QuadplanError: the CLI's exit 2); then the scenario's stages run in order and the first that
    fails stops the run, its status kept with what came before (RunResult.failed_stage: the CLI's exit 1).

    path: (n, 3) m optimised instead of planning (given_path checks it), or a PlanResult made earlier;
    trajectory: a Trajectory flown instead of planning and optimising, or a TrajectoryResult made earlier.
    isolate: a native planner's solve runs in a fork, so its crash is the plan's status 'crash' (the CLI's
    choice). world: scenario.world already loaded (a sweep's child runs many variants on one). durations: piece
    durations (N,) s to solve the trajectory's QP at, once, instead of allocating them, or a run's QPInstance
    (one identical instance for every back end: `traj --durations trajectory.json`). The query is checked only
    where it is used: to plan, or to check a given path."""
    check_arg(scenario, Scenario, "run(scenario)", "load_scenario('run.toml') or Scenario(world='maps/map1.txt')")
    if cache is not None:
        check_arg(cache, ModelCache, "run(cache=...)", "ModelCache(), or None")
    if world is not None:
        check_arg(world, World, "run(world=...)", "load_world(scenario.world), or None")
    s = scenario
    if path is not None and trajectory is not None:
        raise ConfigError("give a path (to optimise) or a trajectory (to fly), not both")
    if path is not None and "trajectory" not in s.stages:
        raise ConfigError("a given path is optimised: run the trajectory stage (stages plan, trajectory)")
    if trajectory is not None and "flight" not in s.stages:
        raise ConfigError("a given trajectory is flown: run the flight stage")
    if durations is not None and (trajectory is not None or "trajectory" not in s.stages):
        raise ConfigError("given durations are for the trajectory stage's QP: optimise a path (planned or given), "
                          "not a given trajectory")
    check_scenario(s)  # a setting a stage cannot honour fails before any work
    world = load_world(s.world, clip=s.clip) if world is None else world
    earlier = isinstance(path, PlanResult) or isinstance(trajectory, TrajectoryResult)
    cq = None if earlier or trajectory is not None else check_query(world, s.robot, scenario_query(s, world))
    res = RunResult(s, world, cq)
    legs, skip = (0, 0), set()
    if isinstance(path, PlanResult):  # a plan made earlier (the benchmark child optimises one plan many ways)
        res, skip = replace(res, plan=path), {"plan"}
    elif path is not None:
        path, *legs = given_path(world, s.robot, cq, path)
        note, length = f"the path was given ({len(path)} points), not planned", path_length(path)
        if len(path) - 1 > MAX_GIVEN_SEGMENTS:
            path = thin_path(path, make_checker(world, s.robot), *legs)
            note += (f"; thinned within the same free space to {len(path)} points, {path_length(path):.3f} m of "
                     f"{length:.3f} m (each segment is a corridor piece: a path of more than {MAX_GIVEN_SEGMENTS} "
                     "segments is thinned)")
            length = path_length(path)
        res, skip = replace(res, notes=(note,), given_length=length), {"plan"}
    if isinstance(trajectory, TrajectoryResult):
        res, skip = replace(res, trajectory=trajectory), {"plan", "trajectory"}
    elif trajectory is not None:
        res, skip = replace(res, notes=(f"the trajectory was given ({trajectory.n_segments} pieces, "
                                        f"{trajectory.duration:.2f} s), not planned or optimised",)), \
            {"plan", "trajectory"}

    def optimise_stage(r):
        if r.plan is None:  # a given path
            return optimise(path, world, s.robot, s.trajectory, head=legs[0], tail=legs[1], cache=cache,
                            durations=durations)
        return trajectory_stage(s, world, r.plan, cache, durations)

    def flight_of(r):
        return fly(r.trajectory.trajectory if r.trajectory is not None else trajectory, settings=s.flight,
                   world=world, robot=s.robot)

    steps = (("plan", lambda r: plan_stage(s, world, cq, isolate), plan_failure),
             ("trajectory", optimise_stage, trajectory_failure),
             ("flight", flight_of, flight_failure))
    for stage, work, failure in steps:  # the field of RunResult that keeps a stage's result is its name
        if stage not in s.stages:
            break
        if stage in skip:
            continue
        try:
            out = work(res)
        except ConfigError:
            raise  # a setting found unusable once its stage could see it (given durations for another corridor)
        except QuadplanError as e:
            return replace(res, failed_stage=stage, error=str(e))
        res = replace(res, **{stage: out}, notes=res.notes + tuple(getattr(out, "notes", ())))
        why = failure(out)
        if why:
            return replace(res, failed_stage=stage, error=why)
    return res


def load_scenario(path: str | Path, overrides: dict | None = None) -> Scenario:
    """A scenario from a TOML file whose tables are Scenario's sections ([robot], [query], [planning],
    [trajectory] with [trajectory.qp], [flight]; top-level world, clip, stages), deep-merged with overrides
    (the CLI's flags); the world path is relative to the file. Refused with the file and key on any error."""
    import os

    if not isinstance(path, str | os.PathLike):
        raise ConfigError(f"load_scenario: a scenario file's path (e.g. 'run.toml'); got {type(path).__name__} "
                          f"{path!r:.60}")
    path = Path(path)
    d = read_toml(path, "scenario file")
    if isinstance(d.get("world"), str) and not Path(d["world"]).is_absolute():
        beside = (path.parent / d["world"]).resolve()
        try:
            there = beside.exists()
        except OSError:  # a name too long for the file system: the world reader says so
            there = True
        if not there:  # a shipped map by name ('map1', 'city.json'), as on the command line

            shipped = Path(shipped_or_path(d["world"]))
            beside = shipped if shipped.is_file() else beside
        d["world"] = str(beside)
    s = load(Scenario, merge(d, overrides or {}), str(path))
    try:
        check_scenario(s)
    except QuadplanError as e:
        raise ConfigError(f"{path}: {e}") from None
    return s


def merge(base: dict, over: dict) -> dict:
    """base with over's keys replacing its own, table by table."""
    out = dict(base)
    for k, v in over.items():
        out[k] = merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out
