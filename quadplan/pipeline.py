"""The pipeline: one function per stage and run(scenario). The CLI and the benchmark harness both call it.

    world file -> World -> plan -> PlanResult -> optimise (corridor + QP) -> TrajectoryResult -> fly -> FlightResult

A stage that fails stops the run with its status recorded; the earlier stages' results are kept.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import tomllib

from .errors import ConfigError, QuadplanError
from .flight import FlightResult, FlightSettings, fly
from .planning import PlannerSpec, PlanResult, parse_planner, plan
from .trajectory import DERIVATIVES, TrajectoryResult, TrajectorySettings, optimise, preset
from .trajectory.allocation import DEFAULT_TIME_WEIGHT
from .trajectory.optimise import check_settings
from .trajectory.solvers import DEFAULT_SOLVER, ModelCache
from .world import CheckedQuery, Query, Robot, World, check_query, load_world

STAGES = ("plan", "trajectory", "flight")


@dataclass(frozen=True)
class Scenario:
    """Everything one run needs. world: a file path; start/goal override the file's (m)."""

    world: str
    robot: Robot = Robot()
    start: tuple[float, float, float] | None = None
    goal: tuple[float, float, float] | None = None
    planner: PlannerSpec = PlannerSpec("RRTstar")
    time_limit: float | None = 1.0
    iterations: int | None = None
    seed: int | None = None
    space: str = "r3"
    objective: str = "length"
    tree: bool = True
    trajectory: TrajectorySettings = TrajectorySettings()
    vehicle: str = "tello"
    controller: str = "px4-pid"
    gains: str | None = None
    flight: FlightSettings = FlightSettings()
    stages: tuple[str, ...] = STAGES
    clip: bool = False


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
        }


def plan_stage(s: Scenario, world: World, cq: CheckedQuery) -> PlanResult:
    """Plan with the scenario's planner settings."""
    return plan(world, s.robot, cq, s.planner, time_limit=s.time_limit, iterations=s.iterations, seed=s.seed,
                space=s.space, objective=s.objective, tree=s.tree)


def trajectory_stage(s: Scenario, world: World, pr: PlanResult, cache: ModelCache | None = None
                     ) -> TrajectoryResult:
    """Optimise a trajectory through the plan's path (escape legs checked for the bare robot)."""
    return optimise(pr.path, world, s.robot, s.trajectory, head=len(pr.start_escape) - 1,
                    tail=len(pr.goal_escape) - 1, cache=cache)


def flight_stage(s: Scenario, world: World, tr: TrajectoryResult) -> FlightResult:
    """Fly the trajectory with the scenario's vehicle and controller."""
    return fly(tr.trajectory, s.vehicle, s.controller, s.gains, s.flight, world=world, robot=s.robot)


def run(scenario: Scenario, cache: ModelCache | None = None) -> RunResult:
    """Run the scenario's stages in order; stop at the first that fails, keeping what came before."""
    s = scenario
    if "trajectory" in s.stages:
        check_settings(s.trajectory)  # a setting the trajectory stage cannot honour fails before planning
    world = load_world(s.world, clip=s.clip)
    query = Query(s.start, s.goal) if s.start is not None else None
    cq = check_query(world, s.robot, query)
    res = RunResult(s, world, cq)
    if "plan" not in s.stages:
        return res
    try:
        pr = plan_stage(s, world, cq)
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
    if "flight" not in s.stages:
        return res
    try:
        fr = flight_stage(s, world, tr)
    except QuadplanError as e:
        return replace(res, failed_stage="flight", error=str(e))
    res = replace(res, flight=fr)
    if fr.status != "goal reached":
        return replace(res, failed_stage="flight", error=fr.status)
    return res


_KNOWN = {f.name for f in fields(Scenario)} | {"margin", "robot_size", "minimize", "order", "continuity",
                                              "solver", "corridor", "waypoints", "vmax", "amax", "preset",
                                              "dt", "refine_times", "time_allocation", "time_weight",
                                              "max_resolves", "solver_time"}


def load_scenario(path: str | Path) -> Scenario:
    """A scenario from TOML: top-level keys named as Scenario's fields (plus the trajectory options of the
    CLI: order, minimize, continuity, solver, corridor, waypoints, vmax, amax, preset); the world path is
    relative to the file."""
    path = Path(path)
    try:
        d = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise ConfigError(f"{path}: cannot read the scenario ({e})") from None
    unknown = set(d) - _KNOWN
    if unknown:
        raise ConfigError(f"{path}: unknown key(s) {sorted(unknown)}; known: {sorted(_KNOWN)}")
    if "world" not in d:
        raise ConfigError(f"{path}: missing key 'world' (a map file)")
    world = str((path.parent / d["world"]).resolve()) if not Path(d["world"]).is_absolute() else d["world"]
    size = d.get("robot_size")
    robot = Robot(tuple(v / 2 for v in size) if size else Robot().half_extents, float(d.get("margin", 0.25)))
    over = {}
    for key, name in (("order", "degree"), ("continuity", "continuity"), ("corridor", "corridor"),
                      ("waypoints", "waypoints")):
        if key in d:
            over[name] = d[key]
    if "minimize" in d:
        if d["minimize"] not in DERIVATIVES:
            raise ConfigError(f"{path}: minimize {d['minimize']!r}: use one of {', '.join(DERIVATIVES)}")
        over["minimize"] = DERIVATIVES[d["minimize"]]
    ts = TrajectorySettings(qp=preset(d.get("preset", "default"), **over), solver=d.get("solver", DEFAULT_SOLVER),
                            vmax=float(d.get("vmax", 2.0)), amax=float(d.get("amax", 2.0)),
                            refine_times=bool(d.get("refine_times", False)),
                            time_allocation=d.get("time_allocation"),
                            time_weight=float(d.get("time_weight", DEFAULT_TIME_WEIGHT)),
                            max_resolves=None if d.get("max_resolves") is None else int(d["max_resolves"]),
                            solver_time=None if d.get("solver_time") is None else float(d["solver_time"]))
    kw = {k: d[k] for k in ("time_limit", "iterations", "seed", "space", "objective", "tree", "vehicle",
                            "controller", "gains", "clip") if k in d}
    if "stages" in d:
        bad = set(d["stages"]) - set(STAGES)
        if bad:
            raise ConfigError(f"{path}: unknown stage(s) {sorted(bad)}; use {', '.join(STAGES)}")
        kw["stages"] = tuple(d["stages"])
    for key in ("start", "goal"):
        if key in d:
            kw[key] = tuple(float(v) for v in d[key])
    return Scenario(world=world, robot=robot, planner=parse_planner(d.get("planner", "RRTstar")), trajectory=ts,
                    flight=FlightSettings(dt=float(d.get("dt", 1e-3))), **kw)
