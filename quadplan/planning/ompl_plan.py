"""OMPL glue: state spaces (r3, se3), validity and motion validators, objectives, and one solve. The OMPL
planners' records and parameter tables are in ompl_planners.py, which imports no compiled kernel (the registry
reads them without this module; a record names solve_task here by its entry point), and are importable here too.

OMPL 2.0.1 binding facts this follows (../shared/notes/ompl-and-fcl.md): plain callables as validity
checkers; a Python MotionValidator overriding the two-argument checkMotion (and counting its own calls);
parameters through typed setters; cost over time recorded from a PlannerTerminationCondition; no OMPL
object kept past the function (so no 'nanobind: leaked' noise at exit); RNG.setSeed reseeds OMPL's seed
generator even after the first sample (it logs "Random number generation already started" and reseeds all the
same), so every RNG a solve creates afterwards (the planner's, its samplers', the simplifier's) follows the
seed: measured, the same path and cost in a fresh process and after other plans in the same one, for RRT,
RRTConnect, RRT*, Informed RRT*, SORRT*, AORRTC, BIT*, FMT*, KPIECE1 and BKPIECE1 (tests/test_planning.py).

The se3 goal is orientation-free at the end of a solve: a goal region subclassed in Python gets only distanceGoal,
sampleGoal and maxSampleCount called from C++ (isSatisfied is OMPL's own), and RRT* counts a region vertex's cost
to come only, so a region reached from afar stops it optimising (map4 44 -> 48-51 m, the city 581 -> 594-624 m).
Instead the solve keeps the exact goal pose, and when it ends without reaching it the planner's graph is searched
(se3_goal_leg) for the vertex with the least length to come + distance whose straight motion to the goal pose is
valid (map2: the goal 8 m down a 1 m gap, where rotations barely fit, is seen from the gap's mouth).
"""

from __future__ import annotations

import gc
import math
import time
from dataclasses import dataclass

import numpy as np

from .._lazy import lazy
from ..errors import PlanningError
from ..status import plan_status_from_ompl
from ..world.geometry import ExactChecker, make_checker, point_clearance, point_free, segment_free
from ..world.model import Robot
from ..world.obb import ObbChecker
from .contract import (
    OBJECTIVES,
    SPACES,
    PlannerInfo,
    PlannerOutput,
    PlannerSpec,
    PlanTask,
    cut_budget_note,
)
from .ompl_planners import (  # noqa: F401  (the records and tables live there, importable here as before)
    _BY_CLASS,
    PLANNERS,
    THREADED_WHY,
    ompl_planner,
    ompl_table,
    ompl_tables,
)
from .samplers import BoxSampling, ompl_box_sampler_allocator

_ABANDONED: list = []  # OMPL objects of solves with teardown=False (only ever filled in a child about to exit)
SIMPLIFY_RESERVE = 0.05  # s of a time limit kept for OMPL's path simplifier (at most 10 % of the limit)
SE3_LEG_CHECKS = 2000  # vertices tried for the se3 goal leg (se3_goal_leg), best first
SE3_LEG_RESERVE = 0.05  # s of a time limit kept for the se3 goal leg (at most 10 % of the limit)


class _Counters:
    __slots__ = ("states", "edges", "samples", "error")

    def __init__(self):
        self.states = 0
        self.edges = 0
        self.samples = 0
        self.error: str | None = None


def _r3_state_checker(F, I, counters: _Counters):
    def valid(s) -> bool:
        counters.states += 1
        try:
            return point_free(s[0], s[1], s[2], F, I)
        except BaseException as e:  # surfaced as a PlanningError after the solve
            counters.error = counters.error or f"{type(e).__name__}: {e}"  # no traceback: it would pin OMPL objects
            return False

    return valid


def _make_r3_motion_validator(ob, si, F, I, counters: _Counters):
    class ExactMotionValidator(ob.MotionValidator):
        """Exact straight-line check (slab test), so no thin wall is stepped over."""

        def checkMotion(self, a, b):  # noqa: N802 (OMPL's name)
            counters.edges += 1
            try:
                return segment_free(a[0], a[1], a[2], b[0], b[1], b[2], F, I)
            except BaseException as e:
                counters.error = counters.error or f"{type(e).__name__}: {e}"  # no traceback: it would pin OMPL objects
                return False

    return ExactMotionValidator(si)


def _se3_pose(s):
    r = s.rotation()
    return (s.getX(), s.getY(), s.getZ()), (r.w, r.x, r.y, r.z)


def _se3_state_checker(scene: ObbChecker, counters: _Counters):
    def valid(s) -> bool:
        counters.states += 1
        try:
            p, q = _se3_pose(s)
            return scene.pose_valid(p, q)
        except BaseException as e:
            counters.error = counters.error or f"{type(e).__name__}: {e}"  # no traceback: it would pin OMPL objects
            return False

    return valid


def _make_se3_motion_validator(ob, si, scene: ObbChecker, counters: _Counters):
    class SweptMotionValidator(ob.MotionValidator):
        """Conservative swept check of a translating and rotating box (world.obb.motion_free, compiled; the
        same answers as FclScene.motion_valid)."""

        def checkMotion(self, a, b):  # noqa: N802
            counters.edges += 1
            try:
                pa, qa = _se3_pose(a)
                pb, qb = _se3_pose(b)
                return scene.motion_valid(pa, qa, pb, qb)
            except BaseException as e:
                counters.error = counters.error or f"{type(e).__name__}: {e}"  # no traceback: it would pin OMPL objects
                return False

    return SweptMotionValidator(si)


def _make_clearance_objective(ob, si, F, I, weight: float):
    class InverseClearance(ob.StateCostIntegralObjective):
        """Integral of 1 / (clearance + 0.1 m) along the path: pushes paths away from obstacles."""

        def __init__(self, si_):
            super().__init__(si_, True)

        def stateCost(self, s):  # noqa: N802
            return ob.Cost(1.0 / (point_clearance(s[0], s[1], s[2], F, I) + 0.1))

    multi = ob.MultiOptimizationObjective(si)
    multi.addObjective(ob.PathLengthOptimizationObjective(si), 1.0)
    multi.addObjective(InverseClearance(si), weight)
    return multi


def seed_ompl(seed: int) -> bool:
    """Seed OMPL's seed generator; every RNG created after this follows the seed (see the module docstring), so a
    solve started after it is reproducible whatever ran before in the process. Returns True."""
    ou = lazy.ompl_util

    if seed <= 0:
        raise PlanningError(f"seed {seed}: OMPL ignores 0 and needs a positive seed")
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)  # a late setSeed logs "already started" (and reseeds all the same)
    ou.RNG.setSeed(int(seed))
    ou.setLogLevel(level)
    return True  # (RNG.getSeed() keeps the first seed of the process: it does not tell)


def solve_task(task: PlanTask) -> PlannerOutput:
    """The registry's solve for every OMPL planner (contract.PlannerInfo.solve). Only the parameters that differ
    from the planner's own defaults are set (setting some of OMPL's read-back defaults changes behaviour:
    PRM's, set explicitly, stopped finding paths on map1)."""
    info = task.info if task.info is not None else _BY_CLASS[task.name]
    table = ompl_table(info.ompl_class)  # the class's own defaults (a variant's differ: they are set)
    given = {k: v for k, v in task.params.items() if k not in table or v != table[k].default}
    return solve_ompl(OmplRequest(task.checker, task.start, task.goal, PlannerSpec(task.name, given),
                                  time_limit=task.time_limit, iterations=task.iterations, seed=task.seed,
                                  space=task.space, objective=task.objective, goal_tolerance=task.goal_tolerance,
                                  want_tree=task.want_tree, simplify=task.simplify, box_draws=task.box_draws,
                                  deadline=task.deadline, teardown=not task.exits_after, info=info))


@dataclass(frozen=True, eq=False)
class OmplRequest:
    """One OMPL solve: from start to goal (3,) m for the robot of checker (an ExactChecker, whose free bounds
    bound the r3 state space; over se3 the world's bounds), planner spec (its parameters: those to set),
    time_limit (s) and/or iterations, seed (> 0 or None), space ('r3', 'se3'), objective ('length' or
    'length+clearance', weighted by clearance_weight), goal_tolerance (m), want_tree, simplify, log_level
    (OMPL's: debug, info, warn, error, none).

    validity: the checker whose compiled kernels decide state and motion validity (default: `checker`); a
    benchmark passes an empty world's to time the planner alone with the same call overhead. box_draws: the
    free-space decomposition's draw tables when spec says sampler=boxes (r3, PRM and PRM* only: samplers.py).

    deadline (time.perf_counter() s): when the time limit ends, counted from the caller's start (plan() starts
    it before checking the query and building the checker), default now + time_limit. The solve stops
    SIMPLIFY_RESERVE (and over se3 SE3_LEG_RESERVE) before it, and OMPL's simplifier gets what is left (a
    time-bounded simplify, not simplifyMax), so the whole planning stage ends within a few ms of the limit.

    teardown=False (a forked child that exits right after, planning/isolate.py): OMPL's objects are kept
    alive instead of destroyed, since freeing a large planner's structures can take 0.1-0.3 s."""

    checker: ExactChecker
    start: np.ndarray
    goal: np.ndarray
    spec: PlannerSpec
    time_limit: float | None
    iterations: int | None
    seed: int | None
    space: str = "r3"
    objective: str = "length"
    clearance_weight: float = 0.5
    goal_tolerance: float = 0.0
    want_tree: bool = False
    simplify: bool = True
    log_level: str = "warn"
    validity: ExactChecker | None = None
    deadline: float | None = None
    box_draws: BoxSampling | None = None
    teardown: bool = True
    info: PlannerInfo | None = None

    @property
    def planner(self) -> PlannerInfo:
        """The planner's record (its OMPL class, threads, tree): info, default the record of the class spec
        names."""
        return _BY_CLASS[self.spec.name] if self.info is None else self.info


def solve_ompl(*args, **kwargs) -> PlannerOutput:
    """Run one OMPL planner from start to goal (m); returns plain data (paths, counts, history, tree).

    Arguments: an OmplRequest, or its fields. A failure is re-raised only after the failed call's frame (and
    every OMPL object in it) is gone, so a caught error leaves nothing alive for nanobind to report at exit.
    """
    request = args[0] if len(args) == 1 and not kwargs and isinstance(args[0], OmplRequest) else \
        OmplRequest(*args, **kwargs)
    message = None
    try:
        return _solve_ompl(request)
    except PlanningError as e:
        message = str(e)
    gc.collect()
    raise PlanningError(message)


@dataclass(frozen=True)
class _Budget:
    """A solve's clock: t0 (time.perf_counter() s at the solve's start), deadline (None: no time limit), the
    reserve (s) kept before the deadline for simplification, and the limits the termination condition applies:
    limit_t (s from t0; over se3 it also keeps SE3_LEG_RESERVE for the goal leg) and limit_i (iterations)."""

    t0: float
    deadline: float | None
    reserve: float
    limit_t: float
    limit_i: float

    @classmethod
    def start(cls, req: OmplRequest) -> _Budget:
        t0 = time.perf_counter()
        tl = req.time_limit
        deadline = req.deadline if req.deadline is not None or tl is None else t0 + float(tl)
        reserve = 0.0 if tl is None or not req.simplify else min(SIMPLIFY_RESERVE, 0.1 * float(tl))
        leg = 0.0 if tl is None or req.space != "se3" else min(SE3_LEG_RESERVE, 0.1 * float(tl))
        limit_t = math.inf if tl is None else max(deadline - reserve - leg - t0, 0.0)
        return cls(t0, deadline, reserve, limit_t, math.inf if req.iterations is None else int(req.iterations))


def _space_information(ob, ou, req: OmplRequest, counters: _Counters):
    """The state space (r3 or se3) bounded, its SpaceInformation with the validity checker, the motion validator
    and (sampler=boxes) the box sampler, set up. Returns (space, bounds, si, motion validator, se3 scene or
    None); the caller keeps them all alive for the solve."""
    checker, space, world = req.checker, req.space, req.checker.world
    if space == "r3":
        sp = ob.RealVectorStateSpace(3)
    elif space == "se3":
        sp = ob.SE3StateSpace()
    else:
        raise PlanningError(f"unknown state space {space!r}; use one of {', '.join(SPACES)}")
    b = ob.RealVectorBounds(3)
    for k in range(3):
        lo, hi = float(checker.free_lo[k]), float(checker.free_hi[k])
        if space == "se3":  # a rotated box may reach further or less far: bound by the world itself
            lo, hi = float(world.bounds_lo[k]), float(world.bounds_hi[k])
        b.setLow(k, lo)
        b.setHigh(k, max(hi, lo))
    sp.setBounds(b)
    si = ob.SpaceInformation(sp)
    F, I = (req.validity or checker).F, (req.validity or checker).I
    scene = None
    if space == "r3":
        si.setStateValidityChecker(_r3_state_checker(F, I, counters))
        mv = _make_r3_motion_validator(ob, si, F, I, counters)
    else:
        scene = ObbChecker(world, checker.robot)  # compiled separating axes; python-fcl is the tests' reference
        scene.pose_valid(req.start, (1.0, 0.0, 0.0, 0.0))  # load the kernels before the clock matters
        scene.motion_valid(req.start, (1.0, 0.0, 0.0, 0.0), req.start, (1.0, 0.0, 0.0, 0.0))
        si.setStateValidityChecker(_se3_state_checker(scene, counters))
        mv = _make_se3_motion_validator(ob, si, scene, counters)
    si.setMotionValidator(mv)
    if req.spec.params.get("sampler", "uniform") == "boxes":
        if space != "r3" or req.box_draws is None:
            raise PlanningError("sampler=boxes needs the r3 space and the free-space decomposition's boxes")
        si.setValidStateSamplerAllocator(
            ompl_box_sampler_allocator(ob, ou, req.box_draws, _r3_state_checker(F, I, counters), counters))
    si.setup()
    return sp, b, si, mv, scene


def _state_maker(si, space: str):
    """to_state(p, q=None): a new state of si at p (3,) m, over se3 at quaternion q (w, x, y, z), default the
    axis-aligned attitude."""
    def to_state(p, q=None):
        s = si.allocState()
        if space == "r3":
            s[0], s[1], s[2] = float(p[0]), float(p[1]), float(p[2])
        else:
            s.setXYZ(float(p[0]), float(p[1]), float(p[2]))
            r = s.rotation()
            if q is None:
                r.setIdentity()
            else:
                r.w, r.x, r.y, r.z = (float(v) for v in q)
        return s

    return to_state


def _problem(ob, og, si, req: OmplRequest, to_state):
    """The problem definition (start, goal, tolerance, objective) and the planner with its parameters set, set
    up. Returns (pdef, objective, planner)."""
    pdef = ob.ProblemDefinition(si)
    pdef.setStartAndGoalStates(to_state(req.start), to_state(req.goal), max(req.goal_tolerance, 1e-6))
    if req.objective == "length":
        obj = ob.PathLengthOptimizationObjective(si)
    elif req.objective == "length+clearance":
        F, I = (req.validity or req.checker).F, (req.validity or req.checker).I
        obj = _make_clearance_objective(ob, si, F, I, req.clearance_weight)
    else:
        raise PlanningError(f"unknown objective {req.objective!r}; use one of {', '.join(OBJECTIVES)}")
    pdef.setOptimizationObjective(obj)
    planner = getattr(og, req.planner.ompl_class)(si)
    table = ompl_table(req.planner.ompl_class)
    for key, value in req.spec.params.items():
        if key in table and table[key].setter:  # not in the class's table: ours (sampler), not an OMPL setter
            getattr(planner, table[key].setter)(value)
    planner.setProblemDefinition(pdef)
    planner.setup()
    return pdef, obj, planner


def _termination(ob, planner, req: OmplRequest, budget: _Budget, counters: _Counters, history: list, state: dict):
    """The solve's termination condition: a Python one that counts iterations (state['it']), records the best
    cost over time into history and notes when the clock, not the budget, ended it (state['timed']); OMPL's
    timed one for the multithreaded planners."""
    has_best = hasattr(planner, "bestCost")

    def done() -> bool:
        state["it"] += 1
        t = time.perf_counter() - budget.t0
        if has_best:
            c = planner.bestCost().value()
            if c < state["best"]:
                state["best"] = c
                history.append((t, c))
        if t > budget.limit_t and state["it"] <= budget.limit_i:
            state["timed"] = True  # the time limit, not the iteration budget, ended the solve
        return state["it"] > budget.limit_i or t > budget.limit_t or counters.error is not None

    if req.planner.multithreaded:
        # A Python termination condition deadlocks these planners (their roadmap thread evaluates it while
        # the solving thread holds the GIL): they get OMPL's own timed condition, and no iteration bound.
        if req.time_limit is None:
            raise PlanningError(f"{req.spec.name} grows its roadmap in a second thread and only takes a time "
                                "limit; give --time")
        return ob.timedPlannerTerminationCondition(max(budget.limit_t, 1e-3))
    return ob.PlannerTerminationCondition(done)


def _goal_leg_path(ob, og, si, planner, scene: ObbChecker, req: OmplRequest, budget: _Budget, counters: _Counters,
                   to_state):
    """Over se3, after a solve that did not reach the goal pose: the planner's path to its vertex that sees the
    goal (se3_goal_leg) followed by the goal, as an OMPL path, and a note; (None, None) if no vertex does."""
    pos, quat, edges, starts = _planner_graph(ob, si, planner, "se3")
    robot = req.checker.robot
    core = make_checker(req.checker.world, Robot((float(np.min(robot.inflation)) / math.sqrt(3.0),) * 3, 0.0))
    deadline = budget.deadline
    chain, checks = se3_goal_leg(pos, quat, edges, starts, req.goal, scene.motion_valid, core.segment_valid,
                                 late=lambda: deadline is not None and time.perf_counter() > deadline - budget.reserve)
    counters.edges += checks
    if not chain:
        return None, None
    path = og.PathGeometric(si)
    for k in chain:
        path.append(to_state(pos[k], quat[k]))
    path.append(to_state(req.goal))
    v = pos[chain[-1]]
    return path, (f"se3: the goal reached by a straight motion (slerped attitude, checked) from the planner's "
                  f"vertex at ({v[0]:.3f}, {v[1]:.3f}, {v[2]:.3f}), {math.dist(v, req.goal):.3f} m away; the "
                  "planner had not reached the goal pose itself")


def _solution(og, si, path, obj, req: OmplRequest, budget: _Budget):
    """The found path's points, before and after OMPL's simplifier (which gets what is left of the time limit,
    or simplifies until nothing improves without one): raw (n, 3), simplified (k, 3), orientations of raw
    (n, 4) or None, cost (the objective's), simplify_time (s)."""
    raw, orient = _path_array(path, req.space)
    cost = float(path.cost(obj).value())
    if not req.simplify:
        return raw, raw, orient, cost, 0.0
    ts = time.perf_counter()
    ps = og.PathSimplifier(si)
    if budget.deadline is None:  # an iteration budget only: simplify until nothing improves
        ps.simplifyMax(path)
    else:  # what is left of the time limit, at least the reserve's share
        ps.simplify(path, max(budget.deadline - ts, 1e-3), False)
    simplified, _ = _path_array(path, req.space)
    return raw, simplified, orient, cost, time.perf_counter() - ts


def _solve_ompl(req: OmplRequest) -> PlannerOutput:
    """The OMPL run itself (see solve_ompl and OmplRequest)."""
    ob, og, ou = lazy.ompl_base, lazy.ompl_geometric, lazy.ompl_util
    ou.setLogLevel({"debug": ou.LOG_DEBUG, "info": ou.LOG_INFO, "warn": ou.LOG_WARN,
                    "error": ou.LOG_ERROR, "none": ou.LOG_NONE}[req.log_level])
    seeded = seed_ompl(req.seed) if req.seed is not None else False
    name = req.spec.name
    counters = _Counters()
    sp, b, si, mv, scene = _space_information(ob, ou, req, counters)
    to_state = _state_maker(si, req.space)
    pdef, obj, planner = _problem(ob, og, si, req, to_state)
    history: list[tuple[float, float]] = []
    state = {"it": 0, "best": math.inf, "timed": False}
    budget = _Budget.start(req)
    ptc = _termination(ob, planner, req, budget, counters, history, state)
    try:
        status = planner.solve(ptc)
    except Exception as e:
        raise PlanningError(f"{name} failed inside OMPL: {e}") from None
    if counters.error is not None:
        raise PlanningError(f"the validity checker raised {counters.error}")
    exact, approx = pdef.hasExactSolution(), pdef.hasApproximateSolution()
    notes = []
    leg_path = None
    if req.space == "se3" and not exact and req.planner.tree:
        leg_path, leg_note = _goal_leg_path(ob, og, si, planner, scene, req, budget, counters, to_state)
        if leg_path is not None:
            exact = True
            notes.append(leg_note)
    elapsed = time.perf_counter() - budget.t0
    raw = simplified = np.zeros((0, 3))
    orient, cost, simplify_time, path = None, math.inf, 0.0, None
    if exact or approx:
        path = pdef.getSolutionPath() if leg_path is None else leg_path
        raw, simplified, orient, cost, simplify_time = _solution(og, si, path, obj, req, budget)
        if hasattr(planner, "bestCost") and exact:
            history.append((elapsed, cost if leg_path is not None else float(planner.bestCost().value())))
    tree_v = tree_e = None
    if state["timed"] and req.iterations is not None:
        notes.append(cut_budget_note(name, req.time_limit, max(state["it"] - 1, 0), req.iterations))
    if req.want_tree and not req.planner.tree:
        notes.append(f"{name}: no tree; reading its planner data pins OMPL objects until exit in the 2.0.1 "
                     "bindings (nanobind then reports leaks)")
    elif req.want_tree:
        tree_v, _, tree_e, _ = _planner_graph(ob, si, planner, req.space)
    out = PlannerOutput(
        status=plan_status_from_ompl(str(status), exact, approx), raw=raw, simplified=simplified, orientations=orient,
        time=elapsed, iterations=max(state["it"] - 1, 0), cost=cost,
        history=np.array(history, dtype=float).reshape(-1, 2), state_checks=counters.states,
        edge_checks=counters.edges, samples=counters.samples, seeded=seeded, simplify_time=simplify_time,
        tree_vertices=tree_v, tree_edges=tree_e, notes=tuple(notes))
    if not req.teardown:  # the process ends with os._exit: nothing to free, and no time spent freeing it
        _ABANDONED.append((planner, pdef, obj, ptc, mv, si, sp, b, path))
        return out
    # drop every OMPL object before returning (no cycles, nothing alive at exit)
    planner = pdef = obj = ptc = mv = si = sp = b = leg_path = path = None
    gc.collect(1)  # the young generations hold this call's objects; a full pass costs ~50 ms in a big heap
    return out


def _planner_graph(ob, si, planner, space: str):
    """The planner's graph: positions (v, 3) m, quaternions (v, 4) (w, x, y, z) over se3 (else None), edges
    (e, 2) as vertex indices, and the start vertices' indices."""
    pd = ob.PlannerData(si)
    planner.getPlannerData(pd)
    nv = pd.numVertices()
    pos = np.empty((nv, 3))
    quat = np.empty((nv, 4)) if space == "se3" else None
    edges = []
    for i in range(nv):
        st = pd.getVertex(i).getState()
        if space == "r3":
            pos[i] = (st[0], st[1], st[2])
        else:
            pos[i], quat[i] = _se3_pose(st)
        edges.extend((i, int(j)) for j in pd.getEdges(i))
    starts = [i for i in range(nv) if pd.isStartVertex(i)]
    return pos, quat, np.array(edges, dtype=np.int64).reshape(-1, 2), starts


def se3_goal_leg(pos: np.ndarray, quat: np.ndarray, edges: np.ndarray, starts: list[int], goal, motion_valid,
                 necessary=lambda p, g: True, late=lambda: False,
                 max_checks: int = SE3_LEG_CHECKS) -> tuple[list[int], int]:
    """The orientation-free goal over se3, applied to a planner's graph when its solve ended without reaching the
    goal pose: the graph's vertex v, joined to a start, with the least length to come (m, positions, along the
    graph) + |v - goal| whose straight motion (translation with slerped attitude) to the goal at the
    axis-aligned attitude motion_valid(p0, q0, p1, q1) accepts. Vertices are tried in that order, at most
    max_checks of them, and only while late() is False; necessary(p, goal), a cheap test every valid motion
    passes, skips the others. Returns the vertex chain from the start to v ([] if none) and the motion checks
    made."""
    n = len(pos)
    if n == 0 or not starts:
        return [], 0
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    i, j = edges[:, 0], edges[:, 1]
    w = np.linalg.norm(pos[i] - pos[j], axis=1) + 1e-12  # (a zero weight would read as no edge)
    g = coo_matrix((w, (i, j)), shape=(n, n)).tocsr()
    come, pred, _ = dijkstra(g, directed=False, indices=starts, return_predecessors=True, min_only=True)
    goal = np.asarray(goal, float)
    total = come + np.linalg.norm(pos - goal, axis=1)
    order = [int(k) for k in np.argsort(total, kind="stable") if np.isfinite(total[k])][:max_checks]
    identity = (1.0, 0.0, 0.0, 0.0)
    checks = 0
    for k in order:
        if late():
            break
        if not necessary(pos[k], goal):
            continue
        checks += 1
        if motion_valid(pos[k], quat[k], goal, identity):
            chain = [k]
            while pred[chain[-1]] >= 0:
                chain.append(int(pred[chain[-1]]))
            return chain[::-1], checks
    return [], checks


def _path_array(path, space: str):
    n = path.getStateCount()
    pts = np.empty((n, 3))
    orient = np.empty((n, 4)) if space == "se3" else None
    for i in range(n):
        s = path.getState(i)
        if space == "r3":
            pts[i] = (s[0], s[1], s[2])
        else:
            p, q = _se3_pose(s)
            pts[i] = p
            orient[i] = q
    return pts, orient
