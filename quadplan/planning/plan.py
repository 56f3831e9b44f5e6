"""plan(): one planning run from a world, robot and query to a PlanResult."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .._lazy import lazy
from ..errors import ConfigError
from ..schema import check_arg
from ..status import PlanStatus
from ..world import decompose
from ..world.freespace import DecompositionTimeout, free_space, reachability
from ..world.geometry import load_kernels, make_checker, point_clearance
from ..world.model import Query, Robot, World
from ..world.obb import ObbChecker
from ..world.query import CheckedQuery, check_query, rotation_room
from .contract import PlannerOutput, PlanTask
from .isolate import NativeCrash, call_isolated, crash_note
from .registry import PlannerSpec, parse_planner, planner_info, planner_params
from .result import PlanResult, path_length
from .samplers import box_sampling
from .settings import DEFAULT_PLANNING, PlanningSettings
from .simplify import shortcut


def check_capabilities(planner: str | PlannerSpec, *, iterations, space: str, objective: str,
                       goal_tolerance: float) -> None:
    """Refuse, before any work, a setting the planner cannot honour (instead of ignoring it), read from its
    registry record (contract.PlannerInfo). planner: a name or a parsed PlannerSpec (whose parameters are
    checked too)."""
    spec = planner if isinstance(planner, PlannerSpec) else parse_planner(planner)
    name, info = spec.name, planner_info(spec.name)
    if spec.params.get("sampler") == "boxes" and space != "r3":
        raise ConfigError(f"{name}: sampler=boxes draws from the free-space boxes of the axis-aligned robot, "
                          "which are exact over r3 only; drop sampler=boxes or plan over r3")
    if iterations is not None and not info.iterations:
        why = f" ({info.iterations_why})" if info.iterations_why else ""
        raise ConfigError(f"{name} cannot honour an iteration budget{why}; drop --iterations (give --time)")
    if space not in info.spaces:
        raise ConfigError(f"{name} plans over {' or '.join(info.spaces)} only; drop --space {space}")
    if objective not in info.objectives:
        what = "path length" if info.objectives == ("length",) else " or ".join(info.objectives)
        raise ConfigError(f"{name} minimises {what} only; drop objective {objective!r}")
    if goal_tolerance and not info.goal_tolerance:
        raise ConfigError(f"{name} reaches the goal exactly; a goal tolerance ({goal_tolerance} m) needs a "
                          "planner that takes one (an OMPL planner)")


def _join(*parts: np.ndarray) -> np.ndarray:
    pts = [np.asarray(p, float).reshape(-1, 3) for p in parts if len(p)]
    out = np.concatenate(pts) if pts else np.zeros((0, 3))
    if len(out) > 1:  # drop repeated points where the pieces meet
        keep = np.concatenate([[True], np.any(np.diff(out, axis=0) != 0, axis=1)])
        out = out[keep]
    return out


def _join_posed(head: np.ndarray, raw: np.ndarray, orient: np.ndarray, tail: np.ndarray):
    """_join for a path with orientations (n, 4): escape-leg points take the nearest planned attitude, and a
    point dropped as a repeat drops its orientation with it."""
    parts = [np.hstack([np.asarray(p, float).reshape(-1, 3), np.tile(q, (len(p), 1))])
             for p, q in ((head, orient[:1]), (tail, orient[-1:])) if len(p)]
    posed = [np.hstack([np.asarray(raw, float).reshape(-1, 3), orient])]
    rows = np.concatenate(([parts[0]] if len(head) else []) + posed + ([parts[-1]] if len(tail) else []))
    keep = np.concatenate([[True], np.any(np.diff(rows[:, :3], axis=0) != 0, axis=1)])
    rows = rows[keep]
    return rows[:, :3], rows[:, 3:]


def _reach(world: World, robot: Robot, cq: CheckedQuery, name: str, settings: dict, seed, deadline=None):
    """The exact reachability verdict, and a PlanResult with status 'infeasible' when the free space does not
    connect start and goal (else None). deadline: when the decomposition is cut off there, (None, None)."""
    import time

    t0 = time.perf_counter()
    try:
        r = reachability(world, robot, cq.start.position, cq.goal.position, deadline=deadline)
    except DecompositionTimeout:
        return None, None
    if r.connected:
        return r, None
    size = " x ".join(f"{2 * h:g}" for h in robot.half_extents)
    why = f"infeasible: for the {size} m box with margin {robot.margin:g} m, {r.describe()}"
    return r, _empty_result("infeasible", name, settings, seed, cq, time.perf_counter() - t0, (why,))


def _empty_result(status: str, name: str, settings: dict, seed, cq: CheckedQuery, seconds: float, notes: tuple):
    """A PlanResult without a path (infeasible, or a timeout before any planner ran)."""
    empty = np.zeros((0, 3))
    return PlanResult(status=status, planner=name, settings=settings, space="r3", path=empty, raw_path=empty,
                      time=seconds, iterations=0, cost=float("nan"), cost_history=np.zeros((0, 2)),
                      state_checks=0, edge_checks=0, seed=seed, seeded=False, notes=notes,
                      start_escape=cq.start.escape, goal_escape=cq.goal.escape[::-1], wall_time=seconds,
                      check_time=seconds)


# the share of a time limit the exact infeasibility check may take before a sampling planner starts (the boxes
# planner needs the decomposition itself, so it may take the whole limit)
CHECK_SHARE = 0.5


def load_planning(ompl: bool = True) -> None:
    """Import and load what a plan needs (OMPL's modules, the decomposition's graph code and compiled kernels,
    the compiled collision kernels) so that the first plan of a process is not charged for it, and a fork
    (an isolated solve, a sweep's warm zygote) inherits them; fast after the first call (modules and loaded
    kernels are kept). Loading the decomposition's kernels from numba's cache costs 30-60 ms per process: a
    fork that loaded them itself spent a 0.05 s time limit before its planner started. ompl=False: not OMPL's
    modules (a planner that is not native never reads them: ~0.05 s of a boxes plan's command)."""
    if ompl:
        lazy.ompl_base, lazy.ompl_geometric, lazy.ompl_util  # noqa: B018  (imported now, not at the first OMPL plan)

    load_kernels()  # the collision kernels (the query check uses them before the checker is built)
    decompose.load()  # the exact free-space check's split, adjacency and search kernels


def plan(world: World, robot: Robot = Robot(), query: Query | CheckedQuery | None = None,
         settings: PlanningSettings | str | PlannerSpec = DEFAULT_PLANNING, *, simplify: bool = True,
         isolate: bool = False, **fields) -> PlanResult:
    """Plan a collision-free path for the robot box (plus margin) from the query's start to its goal. Over r3 the
    exact free-space decomposition (quadplan.world.freespace) is asked first: when it does not connect start and
    goal the result is 'infeasible' at once, with the largest margin that would connect them; no planner runs.

    settings: the PlanningSettings (planner, time_limit s and/or iterations, seed > 0, space, objective, tree),
    or a planner name with those fields as keywords: `plan(world, robot, query, "RRTstar", time_limit=2.0)` is
    `plan(world, robot, query, PlanningSettings(planner="RRTstar", time_limit=2.0))`; keywords given with a
    PlanningSettings replace its fields. Either way the settings are checked when built (schema.Validated).
    A seed with an iteration bound makes runs reproducible, in one process or many. simplify: shortcut the
    path. isolate: run a native planner's solve in a forked child (planning/isolate.py), so a planner that
    crashes gives status 'crash' instead of killing this process (the CLI does). Returns a PlanResult whose
    path (n, 3) m starts and ends at the original start/goal, escape segments included.
    """
    import time

    check_arg(world, World, "plan(world)", "load_world('maps/map1.txt')")
    check_arg(robot, Robot, "plan(robot=...)", "Robot(margin=0.25)")
    check_arg(query, (Query, CheckedQuery, type(None)), "plan(query=...)", "Query((1, 1, 1), (9, 1, 1)); None: the "
              "world's own")
    if not isinstance(settings, PlanningSettings):
        settings = PlanningSettings(planner=settings, **fields)
    elif fields:
        settings = replace(settings, **fields)
    solve = planner_info(settings.planner.name).solver()  # its module imported now (once), not in a fork
    load_planning(ompl=planner_info(settings.planner.name).native)  # once per process, not charged to the limit
    t_call = time.perf_counter()  # a time limit bounds the whole call (less loading compiled kernels, below)
    st = settings
    spec, space = st.planner, st.space
    info = planner_info(spec.name)
    q = query.query if isinstance(query, CheckedQuery) else query
    check_capabilities(spec, iterations=st.iterations, space=space, objective=st.objective,
                       goal_tolerance=q.goal_tolerance if q is not None else 0.0)
    cq0 = query if isinstance(query, CheckedQuery) else check_query(world, robot, query)
    checker = make_checker(world, robot)
    cq, turn_notes = _se3_ends(cq0, robot, checker) if space == "se3" else (cq0, ())
    params = {**{k: p.default for k, p in planner_params(spec.name).items()}, **spec.params}
    check = _ExactCheck(0.0, None, "")
    if space == "r3":  # exact for the axis-aligned box: no sampling planner can prove this
        check, early = _exact_check(world, robot, cq, st, info, params, t_call)
        if early is not None:
            return early
    t_kernels = time.perf_counter()
    _load_kernels(world, robot, checker, cq, space, st.objective)
    # the time limit counts from the call: the query check, the exact infeasibility check above (also reported
    # as its own time), the planner's set-up, solve and simplification; not loading the compiled kernels
    t_begin = time.perf_counter()
    t_call += t_begin - t_kernels
    deadline = None if st.time_limit is None else t_call + float(st.time_limit)
    box_draws = _box_draws(world, robot) if params.get("sampler") == "boxes" else None
    task = PlanTask(world=world, robot=robot, checker=checker, start=cq.start.position, goal=cq.goal.position,
                    name=spec.name, params=params, space=space, objective=st.objective,
                    goal_tolerance=cq.query.goal_tolerance, time_limit=st.time_limit, deadline=deadline,
                    iterations=st.iterations, seed=st.seed, want_tree=st.tree, simplify=simplify,
                    box_draws=box_draws, reach=check.reach, check_time=check.seconds,
                    exits_after=isolate and info.native, info=info)
    out = _solve(solve, task, t_begin)
    notes = tuple(e.describe() for e in (cq0.start, cq0.goal) if e.repaired) + turn_notes + out.notes + \
        _run_notes(out, st, info, check, box_draws)
    head, tail = cq.start.escape, cq.goal.escape[::-1]
    raw, path, orient, cost, tail, more = _finish_path(out, task, head, tail, checker, simplify, deadline)
    return PlanResult(
        status=out.status, planner=spec.name, settings=params, space=space, path=path, raw_path=raw,
        time=out.time, iterations=out.iterations, cost=cost if np.isfinite(cost) else float("nan"),
        cost_history=out.history, state_checks=out.state_checks, edge_checks=out.edge_checks, seed=st.seed,
        seeded=out.seeded, simplify_time=out.simplify_time, orientations=orient, tree_vertices=out.tree_vertices,
        tree_edges=out.tree_edges, notes=notes + more, start_escape=head, goal_escape=tail,
        wall_time=time.perf_counter() - t_call, check_time=check.seconds,
    )


def _se3_ends(cq: CheckedQuery, robot: Robot, checker) -> tuple[CheckedQuery, tuple[str, ...]]:
    """Over se3: the planner's ends moved on to where the grown box can turn (world.query.rotation_room), and a
    note for each end that moved."""
    ends = [rotation_room(e, robot, checker) for e in (cq.start, cq.goal)]
    notes = tuple(
        f"se3: the {e.name}'s leg continues at the axis-aligned attitude to ({e.position[0]:.3f}, "
        f"{e.position[1]:.3f}, {e.position[2]:.3f}), where the grown box can turn (on the margin's surface "
        "only turns about the face's normal fit)" for e, e0 in zip(ends, (cq.start, cq.goal), strict=True)
        if e is not e0)
    return CheckedQuery(cq.query, ends[0], ends[1]), notes


@dataclass(frozen=True)
class _ExactCheck:
    """The r3 exact reachability check's outcome: seconds it took, its verdict (freespace.Reachability, None
    when not made or cut off), and the note when the time limit cut it off ('' if not)."""

    seconds: float
    reach: object
    cut: str


def _exact_check(world: World, robot: Robot, cq: CheckedQuery, st: PlanningSettings, info, params: dict,
                 t_call: float) -> tuple[_ExactCheck, PlanResult | None]:
    """The exact free-space decomposition's verdict before any planner runs (r3), within CHECK_SHARE of the time
    limit (all of it for a planner that plans on the decomposition). Returns the check and, when the plan ends
    here ('infeasible', or 'timeout' for a planner that needs the decomposition), its PlanResult."""
    import time

    spec, time_limit = st.planner, st.time_limit
    t0 = time.perf_counter()
    needs = info.needs_decomposition or params.get("sampler") == "boxes"  # the decomposition is the planner's
    check_deadline = None if time_limit is None else t_call + float(time_limit) * (1.0 if needs else CHECK_SHARE)
    reach, infeasible = _reach(world, robot, cq, spec.name, params, st.seed, check_deadline)
    seconds = time.perf_counter() - t0
    if infeasible is not None:
        return _ExactCheck(seconds, reach, ""), infeasible
    if reach is not None:
        return _ExactCheck(seconds, reach, ""), None
    cut = f"the exact free-space decomposition ({len(world.lo)} obstacles) did not finish in {seconds:.2f} s"
    if needs:
        who = spec.name if info.needs_decomposition else "sampler=boxes"
        return _ExactCheck(seconds, None, cut), _empty_result(
            "timeout", spec.name, params, st.seed, cq, time.perf_counter() - t_call,
            (f"timeout: {cut}, the {time_limit:g} s time limit; {who} plans on it: give more time (--time)",))
    cut += (f" ({CHECK_SHARE:.0%} of the {time_limit:g} s limit): {spec.name} planned without the infeasibility "
            "check (a failure then proves nothing)")
    return _ExactCheck(seconds, None, cut), None


def _load_kernels(world: World, robot: Robot, checker, cq: CheckedQuery, space: str, objective: str) -> None:
    """Load (or compile) the numba kernels the solve uses, so that the time this takes (once per process) is not
    charged to the time limit (and an isolated solve's fork inherits them loaded)."""
    start, goal = cq.start.position, cq.goal.position
    checker.point_valid(start)
    checker.segment_valid(start, goal)
    if space == "se3":  # the oriented-box kernels too (so an isolated solve's fork inherits them loaded)

        obb, identity = ObbChecker(world, robot), (1.0, 0.0, 0.0, 0.0)
        obb.pose_valid(start, identity)
        obb.motion_valid(start, identity, start, identity)
    if objective == "length+clearance":
        point_clearance(*map(float, start), checker.F, checker.I)


def _box_draws(world: World, robot: Robot):
    """sampler=boxes: the draw tables of the decomposition (made and cached by the exact check)."""

    draws = box_sampling(free_space(world, robot))
    if draws is None:
        raise ConfigError("sampler=boxes: the free space has no volume to draw from; use sampler=uniform")
    return draws


def _run_notes(out: PlannerOutput, st: PlanningSettings, info, check: _ExactCheck, box_draws) -> tuple[str, ...]:
    """The notes on how the plan ran: a cut-off exact check, a pinch, the box sampler's draws, what a seed does."""
    name = st.planner.name
    notes = (check.cut,) if check.cut else ()
    if check.reach is not None and check.reach.pinch:
        notes += (check.reach.describe(),)
    if box_draws is not None:
        notes += (f"sampler=boxes: {out.samples} samples drawn from {len(box_draws.lo)} free boxes",)
    if st.seed is not None and info.deterministic:
        notes += (f"{name} is deterministic and draws no random numbers: the same world and query give the "
                  "same path with any seed (the seed is recorded, it changes nothing)",)
    elif st.seed is not None and st.iterations is None and out.status != PlanStatus.CRASH:
        notes += (f"seeded, but bounded by time only: how far {name} gets in {st.time_limit:g} s depends on the "
                  "machine's speed and load; give an iteration budget (--iterations) for the same result on every "
                  "run and machine",)
    return notes


def _finish_path(out: PlannerOutput, task: PlanTask, head, tail, checker, simplify: bool, deadline):
    """The solve's path made the plan's: shortcut (an exact r3 answer), an approximate one cut to its free prefix
    (its cost then its length), and the escape legs joined on (an approximate one ends where the planner got to).
    Returns raw, path, orientations, cost, the goal's leg as joined and the notes it adds."""
    raw, path, orient, cost = out.raw, out.simplified, out.orientations, out.cost
    start, goal = task.start, task.goal
    notes: tuple[str, ...] = ()
    if out.status == PlanStatus.EXACT and simplify and task.space == "r3":
        # a deterministic planner's shortcut runs to its end (at most n^2 / 2 exact checks): cut by the clock, the
        # same plan would give different paths under different loads
        path = shortcut(path, checker, None if task.info is not None and task.info.deterministic else deadline)
    if out.status == PlanStatus.APPROXIMATE:
        raw, path, orient, cut = _free_prefix(raw, path, orient, checker, task.space, start)
        # the part reached is from the start to the prefix's end: its cost is its length (OMPL's was the whole
        # answer's: AORRTC's goal-tree vertex had cost 0.0)
        cost = path_length(raw) if task.objective == "length" and len(raw) else float("nan")
        end = path[-1] if len(path) else np.asarray(start, float)
        notes += (f"approximate: the path stops at ({end[0]:.3f}, {end[1]:.3f}, {end[2]:.3f}), "
                  f"{float(np.linalg.norm(np.asarray(goal, float) - end)):.3f} m from the goal{cut}",)
    if out.status in PlanStatus.SOLUTION_PRESENT:
        # an approximate path ends where the planner got to: no segment from there to the goal (it would cut
        # through whatever the planner could not get past)
        if out.status != PlanStatus.EXACT:
            tail = tail[:0]
        if orient is not None:  # the escape legs fly at the planner's first / last attitude
            raw, orient = _join_posed(head, raw, orient, tail)
        else:
            raw = _join(head, raw, tail)
        path = _join(head, path, tail)
    return raw, path, orient, cost, tail, notes


def _free_prefix(raw, path, orient, checker, space: str, start):
    """An approximate result's collision-free prefix from the start (the exact segment checker, R3; SE3's poses
    are checked by its own motion validator during planning): the points up to the first segment that is not
    free, in both the raw and the simplified path (AORRTC's approximate answer on a two-wall world was the
    straight start-goal segment, 398 mm inside both walls). A path that does not begin at the start (AORRTC's
    answer can be a vertex of its goal tree, not joined to the start: the escape leg's join then drew a
    segment from the start to it, through the wall) is not reached at all: nothing of it is kept. Returns raw,
    path, orientations and a note on the cut ('' if none)."""
    cut = ""
    start = np.asarray(start, float)
    P0 = np.asarray(raw, float).reshape(-1, 3)
    if len(P0) and not np.array_equal(P0[0], start):
        only = start[None, :]  # the start, at the attitude the planner starts from (identity)
        return only, only, None if orient is None else np.array([[1.0, 0.0, 0.0, 0.0]]), (
            f"; the planner's best path begins at ({P0[0][0]:.3f}, {P0[0][1]:.3f}, {P0[0][2]:.3f}), not at the "
            "start (a vertex its search did not join to the start), so nothing of it is kept")
    if space != "r3":
        return raw, path, orient, cut
    keep = {}
    for name, P in (("raw", raw), ("path", path)):
        P = np.asarray(P, float).reshape(-1, 3)
        if len(P) == 0:
            keep[name] = P
            continue
        if not checker.point_valid(P[0]):
            keep[name] = P[:0]
            cut = cut or "; its first point is not free, so nothing of it is kept"
            continue
        ok = checker.segments_valid(P[:-1], P[1:]) if len(P) > 1 else np.ones(0, bool)
        bad = np.flatnonzero(~ok)
        if len(bad):
            k = int(bad[0])
            keep[name] = P[: k + 1]
            if name == "path":
                cut = (f"; cut at segment {k + 1} of {len(P) - 1}, which is not collision-free (only the free "
                       "prefix is kept)")
        else:
            keep[name] = P
    return keep["raw"], keep["path"], orient, cut


def _solve(solve, task: PlanTask, t_begin: float) -> PlannerOutput:
    """The planner's solve function (in a fork when the task says it exits after: a native crash is status
    'crash')."""
    import time

    if not task.exits_after:
        out = solve(task)
    else:
        try:  # the child leaves without destroying what it built (up to 0.3 s for KPIECE's structures)
            out = call_isolated(solve, task)
        except NativeCrash as e:
            return PlannerOutput("crash", time=time.perf_counter() - t_begin,
                                 notes=(crash_note(task.name, e.signal_name),))
    if not isinstance(out, PlannerOutput):
        raise ConfigError(f"planner {task.name}: its solve returned {type(out).__name__}, not a PlannerOutput")
    return out


__all__ = ["plan", "path_length"]
