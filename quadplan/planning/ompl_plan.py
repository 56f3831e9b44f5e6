"""OMPL glue: state spaces (r3, se3), validity and motion validators, objectives, and one solve.

OMPL 2.0.1 binding facts this follows (../shared/notes/ompl-and-fcl.md): plain callables as validity
checkers; a Python MotionValidator overriding the two-argument checkMotion (and counting its own calls);
parameters through typed setters; cost over time recorded from a PlannerTerminationCondition; no OMPL
object kept past the function (so no 'nanobind: leaked' noise at exit); RNG.setSeed reseeds OMPL's seed
generator even after the first sample (it logs "Random number generation already started" and reseeds all the
same), so every RNG a solve creates afterwards (the planner's, its samplers', the simplifier's) follows the
seed: measured, the same path and cost in a fresh process and after other plans in the same one, for RRT,
RRTConnect, RRT*, Informed RRT*, SORRT*, AORRTC, BIT*, FMT*, KPIECE1 and BKPIECE1 (tests/test_planning.py).
"""

from __future__ import annotations

import gc
import math
import time

import numpy as np

from .._lazy import lazy
from ..errors import PlanningError
from ..world.geometry import ExactChecker, point_clearance, point_free, segment_free
from ..world.obb import ObbChecker
from .contract import OBJECTIVES, SPACES, PlannerOutput, PlanTask, cut_budget_note
from .registry import THREADED, PlannerSpec, planner_params
from .samplers import BoxSampling, ompl_box_sampler_allocator

_ABANDONED: list = []  # OMPL objects of solves with teardown=False (only ever filled in a child about to exit)
SIMPLIFY_RESERVE = 0.05  # s of a time limit kept for OMPL's path simplifier (at most 10 % of the limit)
NO_TREE = ("BITstar",)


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
    table = planner_params(task.name)
    given = {k: v for k, v in task.params.items() if k in table and v != table[k].default}
    return solve_ompl(task.checker, task.start, task.goal, PlannerSpec(task.name, given),
                      time_limit=task.time_limit, iterations=task.iterations, seed=task.seed, space=task.space,
                      objective=task.objective, goal_tolerance=task.goal_tolerance, want_tree=task.want_tree,
                      simplify=task.simplify, box_draws=task.box_draws, deadline=task.deadline,
                      teardown=not task.exits_after)


def solve_ompl(*args, **kwargs) -> PlannerOutput:
    """Run one OMPL planner from start to goal (m); returns plain data (paths, counts, history, tree).

    Arguments as _solve_ompl. A failure is re-raised only after the failed call's frame (and every OMPL object
    in it) is gone, so a caught error leaves nothing alive for nanobind to report at exit.
    """
    message = None
    try:
        return _solve_ompl(*args, **kwargs)
    except PlanningError as e:
        message = str(e)
    gc.collect()
    raise PlanningError(message)


def _solve_ompl(checker: ExactChecker, start: np.ndarray, goal: np.ndarray, spec: PlannerSpec, *,
               time_limit: float | None, iterations: int | None, seed: int | None, space: str = "r3",
               objective: str = "length", clearance_weight: float = 0.5, goal_tolerance: float = 0.0,
               want_tree: bool = False, simplify: bool = True, log_level: str = "warn",
               validity: ExactChecker | None = None, deadline: float | None = None,
               box_draws: BoxSampling | None = None, teardown: bool = True) -> PlannerOutput:
    """The OMPL run itself (see solve_ompl). validity: the checker whose compiled kernels decide state and
    motion validity (default: `checker`, which also gives the state space's bounds); a benchmark passes an
    empty world's to time the planner alone with the same call overhead. box_draws: the free-space
    decomposition's draw tables when spec says sampler=boxes (r3, PRM and PRM* only: samplers.py).

    deadline (time.perf_counter() s): when the time limit ends, counted from the caller's start (plan() starts
    it before checking the query and building the checker), default now + time_limit. The solve stops
    SIMPLIFY_RESERVE before it, and OMPL's simplifier gets what is left (a time-bounded simplify, not
    simplifyMax), so the whole planning stage ends within a few ms of the limit.

    teardown=False (a forked child that exits right after, planning/isolate.py): OMPL's objects are kept
    alive instead of destroyed, since freeing a large planner's structures can take 0.1-0.3 s."""
    ob = lazy.ompl_base
    og = lazy.ompl_geometric
    ou = lazy.ompl_util

    ou.setLogLevel({"debug": ou.LOG_DEBUG, "info": ou.LOG_INFO, "warn": ou.LOG_WARN,
                    "error": ou.LOG_ERROR, "none": ou.LOG_NONE}[log_level])
    seeded = seed_ompl(seed) if seed is not None else False
    world = checker.world
    counters = _Counters()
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
    F, I = (validity or checker).F, (validity or checker).I
    if space == "r3":
        si.setStateValidityChecker(_r3_state_checker(F, I, counters))
        mv = _make_r3_motion_validator(ob, si, F, I, counters)
    else:
        scene = ObbChecker(world, checker.robot)  # compiled separating axes; python-fcl is the tests' reference
        scene.pose_valid(start, (1.0, 0.0, 0.0, 0.0))  # load the kernels before the clock matters
        scene.motion_valid(start, (1.0, 0.0, 0.0, 0.0), start, (1.0, 0.0, 0.0, 0.0))
        si.setStateValidityChecker(_se3_state_checker(scene, counters))
        mv = _make_se3_motion_validator(ob, si, scene, counters)
    si.setMotionValidator(mv)
    if spec.params.get("sampler", "uniform") == "boxes":
        if space != "r3" or box_draws is None:
            raise PlanningError("sampler=boxes needs the r3 space and the free-space decomposition's boxes")
        si.setValidStateSamplerAllocator(
            ompl_box_sampler_allocator(ob, ou, box_draws, _r3_state_checker(F, I, counters), counters))
    si.setup()

    def to_state(p):
        s = si.allocState()
        if space == "r3":
            s[0], s[1], s[2] = float(p[0]), float(p[1]), float(p[2])
        else:
            s.setXYZ(float(p[0]), float(p[1]), float(p[2]))
            s.rotation().setIdentity()
        return s

    pdef = ob.ProblemDefinition(si)
    pdef.setStartAndGoalStates(to_state(start), to_state(goal), max(goal_tolerance, 1e-6))
    if objective == "length":
        obj = ob.PathLengthOptimizationObjective(si)
    elif objective == "length+clearance":
        obj = _make_clearance_objective(ob, si, F, I, clearance_weight)
    else:
        raise PlanningError(f"unknown objective {objective!r}; use one of {', '.join(OBJECTIVES)}")
    pdef.setOptimizationObjective(obj)
    planner = getattr(og, spec.name)(si)
    table = planner_params(spec.name)
    for key, value in spec.params.items():
        if table[key].setter:  # '' = ours (sampler), not an OMPL setter
            getattr(planner, table[key].setter)(value)
    planner.setProblemDefinition(pdef)
    planner.setup()
    has_best = hasattr(planner, "bestCost")
    history: list[tuple[float, float]] = []
    state = {"it": 0, "best": math.inf, "timed": False}
    t0 = time.perf_counter()
    if time_limit is not None and deadline is None:
        deadline = t0 + float(time_limit)
    reserve = 0.0 if time_limit is None or not simplify else min(SIMPLIFY_RESERVE, 0.1 * float(time_limit))
    limit_t = math.inf if time_limit is None else max(deadline - reserve - t0, 0.0)
    limit_i = math.inf if iterations is None else int(iterations)

    def done() -> bool:
        state["it"] += 1
        t = time.perf_counter() - t0
        if has_best:
            c = planner.bestCost().value()
            if c < state["best"]:
                state["best"] = c
                history.append((t, c))
        if t > limit_t and state["it"] <= limit_i:
            state["timed"] = True  # the time limit, not the iteration budget, ended the solve
        return state["it"] > limit_i or t > limit_t or counters.error is not None

    if spec.name in THREADED:
        # A Python termination condition deadlocks these planners (their roadmap thread evaluates it while
        # the solving thread holds the GIL): they get OMPL's own timed condition, and no iteration bound.
        if time_limit is None:
            raise PlanningError(f"{spec.name} grows its roadmap in a second thread and only takes a time "
                                "limit; give --time")
        ptc = ob.timedPlannerTerminationCondition(max(limit_t, 1e-3))
    else:
        ptc = ob.PlannerTerminationCondition(done)
    try:
        status = planner.solve(ptc)
    except Exception as e:
        raise PlanningError(f"{spec.name} failed inside OMPL: {e}") from None
    elapsed = time.perf_counter() - t0
    if counters.error is not None:
        raise PlanningError(f"the validity checker raised {counters.error}")
    status_text = str(status).lower()
    exact = pdef.hasExactSolution()
    approx = pdef.hasApproximateSolution()
    raw = simplified = np.zeros((0, 3))
    orient = None
    simplify_time = 0.0
    cost = math.inf
    if exact or approx:
        path = pdef.getSolutionPath()
        raw, orient = _path_array(path, space)
        cost = float(path.cost(obj).value())
        if simplify:
            ts = time.perf_counter()
            ps = og.PathSimplifier(si)
            if deadline is None:  # an iteration budget only: simplify until nothing improves
                ps.simplifyMax(path)
            else:  # what is left of the time limit, at least the reserve's share
                ps.simplify(path, max(deadline - ts, 1e-3), False)
            simplified, _ = _path_array(path, space)
            simplify_time = time.perf_counter() - ts
        else:
            simplified = raw
        if has_best and exact:
            history.append((elapsed, float(planner.bestCost().value())))
    if exact:
        status_text = "exact solution"
    elif approx:
        status_text = "approximate solution"
    elif "timeout" in status_text or "not found" in status_text or "unknown" in status_text:
        status_text = "timeout"
    tree_v = tree_e = None
    notes = []
    if state["timed"] and iterations is not None:
        notes.append(cut_budget_note(spec.name, time_limit, max(state["it"] - 1, 0), iterations))
    if want_tree and spec.name in NO_TREE:
        notes.append(f"{spec.name}: no tree; reading its planner data pins OMPL objects until exit in the 2.0.1 "
                     "bindings (nanobind then reports leaks)")
    elif want_tree:
        tree_v, tree_e = _tree(ob, si, planner, space)
    out = PlannerOutput(
        status=status_text, raw=raw, simplified=simplified, orientations=orient, time=elapsed,
        iterations=max(state["it"] - 1, 0), cost=cost, history=np.array(history, dtype=float).reshape(-1, 2),
        state_checks=counters.states, edge_checks=counters.edges, samples=counters.samples, seeded=seeded,
        simplify_time=simplify_time, tree_vertices=tree_v, tree_edges=tree_e, notes=tuple(notes))
    if not teardown:  # the process ends with os._exit: nothing to free, and no time spent freeing it
        _ABANDONED.append((planner, pdef, obj, ptc, mv, si, sp, b))
        return out
    # drop every OMPL object before returning (no cycles, nothing alive at exit)
    planner = pdef = obj = ptc = mv = si = sp = b = None
    gc.collect(1)  # the young generations hold this call's objects; a full pass costs ~50 ms in a big heap
    return out


def _tree(ob, si, planner, space: str) -> tuple[np.ndarray, np.ndarray]:
    """The planner's graph: vertices (v, 3) m and edges (e, 2) as vertex indices."""
    pd = ob.PlannerData(si)
    planner.getPlannerData(pd)
    nv = pd.numVertices()
    verts = np.empty((nv, 3))
    edges = []
    for i in range(nv):
        st = pd.getVertex(i).getState()
        verts[i] = (st[0], st[1], st[2]) if space == "r3" else (st.getX(), st.getY(), st.getZ())
        for j in pd.getEdges(i):
            edges.append((i, int(j)))
    return verts, np.array(edges, dtype=np.int64).reshape(-1, 2)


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
