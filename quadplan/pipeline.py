"""The pipeline: one function per stage and run(scenario). The CLI and the benchmark harness both call it.

    world file -> World -> plan -> PlanResult -> optimise (corridor + QP) -> TrajectoryResult -> fly -> FlightResult

A stage that fails stops the run with its status recorded; the earlier stages' results are kept.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Annotated, Literal

from annotated_types import Ge, Le

from .errors import ConfigError, QuadplanError
from .flight import FlightResult, FlightSettings, fly
from .planning import PlanResult, plan
from .planning.settings import PlanningSettings
from .schema import Bool, Str, Strict, Validated, Vec3, dump, finite, no_extra
from .tomlfile import read_toml
from .trajectory import TrajectoryResult, TrajectorySettings, optimise
from .trajectory.optimise import check_settings
from .trajectory.solvers import ModelCache
from .world import CheckedQuery, Query, Robot, World, check_query, load_world

STAGES = ("plan", "trajectory", "flight")


@no_extra
@dataclass(frozen=True)
class QuerySettings(Validated):
    """A start and a goal (m) replacing the map's own (both or neither), and the goal tolerance (m)."""

    start: Vec3 | None = None
    goal: Vec3 | None = None
    goal_tolerance: Annotated[float, Strict, finite, Ge(0), Le(1000)] = 0.0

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

    world: Str
    clip: Bool = False
    robot: Robot = Robot()
    query: QuerySettings = QuerySettings()
    planning: PlanningSettings = PlanningSettings()
    trajectory: TrajectorySettings = TrajectorySettings()
    flight: FlightSettings = FlightSettings()
    stages: tuple[Literal[STAGES], ...] = STAGES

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
    from .planning.plan import check_capabilities

    p = s.planning
    check_capabilities(p.planner, iterations=p.iterations, space=p.space, objective=p.objective,
                       goal_tolerance=s.query.goal_tolerance)
    if "trajectory" in s.stages:
        check_settings(s.trajectory)
    if "flight" in s.stages:
        from .flight import load_gains, load_vehicle
        from .flight.controllers import DEFAULT_GAINS

        veh = load_vehicle(s.flight.vehicle)
        if any(2 * h < v - 1e-12 for h, v in zip(s.robot.half_extents, veh.size, strict=True)):
            raise ConfigError(f"the robot box planned for ({', '.join(f'{2 * h:g}' for h in s.robot.half_extents)} m) "
                              f"is smaller than vehicle {veh.name}'s body ({', '.join(f'{v:g}' for v in veh.size)} "
                              "m); plan with a robot at least that size")
        gains = s.flight.gains or DEFAULT_GAINS.get((s.flight.controller, veh.name))
        if gains is None:
            raise ConfigError(f"no default gains for {s.flight.controller} on {veh.name}; give flight.gains")
        from .flight.controllers import check_gains, loop_divisors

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
            "plan_time": p.time if p else None, "path_length": p.length if p else None,
            "traj_cost": t.cost if t and t.ok else None,
            "traj_duration": t.trajectory.duration if t and t.ok else None,
            "rmse": f.metrics["rmse"] if f else None, "max_error": f.metrics["max_error"] if f else None,
            "collided": f.metrics.get("collided") if f else None,
            "scenario": dump(self.scenario),
        }


def plan_stage(s: Scenario, world: World, cq: CheckedQuery, isolate: bool = False) -> PlanResult:
    """Plan with the scenario's planning settings (isolate: a native planner's crash is status 'crash')."""
    return plan(world, s.robot, cq, s.planning, isolate=isolate)


def trajectory_stage(s: Scenario, world: World, pr: PlanResult, cache: ModelCache | None = None
                     ) -> TrajectoryResult:
    """Optimise a trajectory through the plan's path (escape legs checked for the bare robot)."""
    return optimise(pr.path, world, s.robot, s.trajectory, head=len(pr.start_escape) - 1,
                    tail=len(pr.goal_escape) - 1, cache=cache)


def flight_stage(s: Scenario, world: World, tr: TrajectoryResult) -> FlightResult:
    """Fly the trajectory with the scenario's vehicle and controller."""
    return fly(tr.trajectory, settings=s.flight, world=world, robot=s.robot)


def trajectory_failure(tr: TrajectoryResult) -> str | None:
    """Why a trajectory is not a success (None if it is): none produced, or it leaves the free space."""
    if not tr.ok:
        return tr.status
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
    return None if fr.status == "goal reached" else fr.status


def run(scenario: Scenario, cache: ModelCache | None = None, isolate: bool = False) -> RunResult:
    """Run the scenario's stages in order; stop at the first that fails, keeping what came before. isolate:
    the planner's native solve runs in a fork, so its crash is the plan's status 'crash' (the CLI's choice)."""
    s = scenario
    check_scenario(s)  # a setting a stage cannot honour fails before any work
    world = load_world(s.world, clip=s.clip)
    cq = check_query(world, s.robot, scenario_query(s, world))
    res = RunResult(s, world, cq)
    if "plan" not in s.stages:
        return res
    try:
        pr = plan_stage(s, world, cq, isolate)
    except QuadplanError as e:
        return replace(res, failed_stage="plan", error=str(e))
    res = replace(res, plan=pr, notes=pr.notes)
    if not pr.solved:
        return replace(res, failed_stage="plan", error=f"planner: {pr.status}")
    if "trajectory" not in s.stages:
        return res
    try:
        tr = trajectory_stage(s, world, pr, cache)
    except QuadplanError as e:
        return replace(res, failed_stage="trajectory", error=str(e))
    res = replace(res, trajectory=tr)
    if not tr.ok:
        return replace(res, failed_stage="trajectory", error=tr.status)
    if tr.collides:
        return replace(res, failed_stage="trajectory", error=trajectory_failure(tr))
    if "flight" not in s.stages:
        return res
    try:
        fr = flight_stage(s, world, tr)
    except QuadplanError as e:
        return replace(res, failed_stage="flight", error=str(e))
    res = replace(res, flight=fr)
    if fr.status != "goal reached" or fr.metrics.get("collided"):
        return replace(res, failed_stage="flight", error=flight_failure(fr))
    return res


def load_scenario(path: str | Path, overrides: dict | None = None) -> Scenario:
    """A scenario from a TOML file whose tables are Scenario's sections ([robot], [query], [planning],
    [trajectory] with [trajectory.qp], [flight]; top-level world, clip, stages), deep-merged with overrides
    (the CLI's flags); the world path is relative to the file. Refused with the file and key on any error."""
    from .schema import load

    path = Path(path)
    d = read_toml(path, "scenario file")
    if isinstance(d.get("world"), str) and not Path(d["world"]).is_absolute():
        d["world"] = str((path.parent / d["world"]).resolve())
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
