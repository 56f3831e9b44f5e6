"""plan(): one planning run from a world, robot and query to a PlanResult."""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ..world.geometry import make_checker
from ..world.model import Query, Robot, World
from ..world.query import CheckedQuery, check_query
from .ompl_plan import OBJECTIVES, SPACES, THREADED, seed_ompl, solve_ompl
from .registry import BOXES, REPORT_RRTSTAR, PlannerSpec, parse_planner, planner_params
from .report_rrtstar import solve_report_rrtstar
from .result import PlanResult, path_length
from .simplify import shortcut


def check_capabilities(planner: str | PlannerSpec, *, iterations, space: str, objective: str,
                       goal_tolerance: float) -> None:
    """Refuse, before any work, a setting the planner cannot honour (instead of ignoring it). planner: a name
    or a parsed PlannerSpec (whose parameters are checked too)."""
    spec = planner if isinstance(planner, PlannerSpec) else parse_planner(planner)
    name = spec.name
    if spec.params.get("sampler") == "boxes" and space != "r3":
        raise ConfigError(f"{name}: sampler=boxes draws from the free-space boxes of the axis-aligned robot, "
                          "which are exact over r3 only; drop sampler=boxes or plan over r3")
    if name in THREADED and iterations is not None:
        raise ConfigError(f"{name} grows its roadmap in a second thread and stops on a time limit only; drop "
                          "--iterations (give --time)")
    if name in (REPORT_RRTSTAR, BOXES):
        if space != "r3":
            raise ConfigError(f"{name} plans over r3 only")
        if objective != "length":
            raise ConfigError(f"{name} minimises path length only; drop objective {objective!r}")
        if goal_tolerance:
            raise ConfigError(f"{name} reaches the goal exactly; a goal tolerance ({goal_tolerance} m) needs an "
                              "OMPL planner")
    if name == BOXES and iterations is not None:
        raise ConfigError("boxes is exact and needs no iteration budget; drop --iterations")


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


def _reach(world: World, robot: Robot, cq: CheckedQuery, name: str, settings: dict, seed):
    """The exact reachability verdict, and a PlanResult with status 'infeasible' when the free space does not
    connect start and goal (else None)."""
    import time

    from ..world.freespace import reachability

    t0 = time.perf_counter()
    r = reachability(world, robot, cq.start.position, cq.goal.position)
    if r.connected:
        return r, None
    size = " x ".join(f"{2 * h:g}" for h in robot.half_extents)
    why = f"infeasible: for the {size} m box with margin {robot.margin:g} m, {r.describe()}"
    empty = np.zeros((0, 3))
    return r, PlanResult(status="infeasible", planner=name, settings=settings, space="r3", path=empty,
                         raw_path=empty, time=time.perf_counter() - t0, iterations=0, cost=float("nan"),
                         cost_history=np.zeros((0, 2)), state_checks=0, edge_checks=0, seed=seed, seeded=False,
                         notes=(why,), start_escape=cq.start.escape, goal_escape=cq.goal.escape[::-1])


def _load_modules() -> None:
    """Import and load what a plan needs (OMPL's modules, the decomposition's graph code, the compiled collision
    kernels) so that the first plan of a process is not charged for it, and an isolated solve's fork inherits
    them (fast after the first call: modules and loaded kernels are kept)."""
    import scipy.sparse.csgraph  # noqa: F401
    from ompl import base, geometric, util  # noqa: F401

    from ..world.geometry import load_kernels

    load_kernels()  # the collision kernels (the query check uses them before the checker is built)


def _crashed(note: str, elapsed: float) -> dict:
    """The result dictionary of a solve that crashed (no path, no counts: the child took them with it)."""
    empty = np.zeros((0, 3))
    return {"status": "crash", "raw": empty, "simplified": empty, "orientations": None, "time": elapsed,
            "iterations": 0, "cost": float("nan"), "history": np.zeros((0, 2)), "state_checks": 0,
            "edge_checks": 0, "samples": 0, "seeded": False, "simplify_time": 0.0, "tree_vertices": None,
            "tree_edges": None, "notes": [note]}


def plan(world: World, robot: Robot = Robot(), query: Query | CheckedQuery | None = None,
         planner: str | PlannerSpec = "RRTstar", *, time_limit: float | None = 1.0,
         iterations: int | None = None, seed: int | None = None, space: str = "r3",
         objective: str = "length", tree: bool = False, simplify: bool = True,
         isolate: bool = False) -> PlanResult:
    """Plan a collision-free path for the robot box (plus margin) from the query's start to its goal. Over r3 the
    exact free-space decomposition (quadplan.world.freespace) is asked first: when it does not connect start and
    goal the result is 'infeasible' at once, with the largest margin that would connect them; no planner runs.

    time_limit (s) and/or iterations bound the solve; seed (> 0) makes runs with an iteration bound
    reproducible, in one process or many (OMPL 2.0.1 reseeds on every call; ompl_plan.py). isolate: run an OMPL
    planner's native solve in a forked child (planning/isolate.py), so a planner that crashes gives status
    'crash' instead of killing this process (the CLI does). Returns a
    PlanResult whose path (n, 3) m starts and ends at the original start/goal, escape segments included.
    """
    import time

    _load_modules()  # once per process, not charged to the time limit
    t_call = time.perf_counter()  # a time limit bounds the whole call (less loading compiled kernels, below)
    if seed is not None and not isinstance(planner, PlannerSpec) and \
            not str(planner).startswith((REPORT_RRTSTAR, BOXES)):
        seed_ompl(seed)  # before anything touches OMPL's RNG (building a planner to read its defaults does)
    spec = parse_planner(planner)
    if space not in SPACES:
        raise ConfigError(f"unknown --space {space!r}; use one of {', '.join(SPACES)}")
    if objective not in OBJECTIVES:
        raise ConfigError(f"unknown objective {objective!r}; use one of {', '.join(OBJECTIVES)}")
    if time_limit is None and iterations is None:
        raise ConfigError("give a time limit (s) or an iteration limit, or both")
    if time_limit is not None and not time_limit > 0:
        raise ConfigError(f"time limit {time_limit}: must be > 0 s")
    if iterations is not None and iterations < 1:
        raise ConfigError(f"iterations {iterations}: must be >= 1")
    q = query.query if isinstance(query, CheckedQuery) else query
    check_capabilities(spec, iterations=iterations, space=space, objective=objective,
                       goal_tolerance=q.goal_tolerance if q is not None else 0.0)
    cq = query if isinstance(query, CheckedQuery) else check_query(world, robot, query)
    checker = make_checker(world, robot)
    start, goal = cq.start.position, cq.goal.position
    settings = {**{k: p.default for k, p in planner_params(spec.name).items()}, **spec.params}
    decomposition_time, reach = 0.0, None
    if space == "r3":  # exact for the axis-aligned box: no sampling planner can prove this
        t0 = time.perf_counter()
        reach, infeasible = _reach(world, robot, cq, spec.name, settings, seed)
        decomposition_time = time.perf_counter() - t0
        if infeasible is not None:
            return infeasible
    # load (or compile) the numba kernels now; the time this takes (once per process) is given back to the budget
    t_kernels = time.perf_counter()
    checker.point_valid(start)
    checker.segment_valid(start, goal)
    if space == "se3":  # the oriented-box kernels too (so an isolated solve's fork inherits them loaded)
        from ..world.obb import ObbChecker

        obb, identity = ObbChecker(world, robot), (1.0, 0.0, 0.0, 0.0)
        obb.pose_valid(start, identity)
        obb.motion_valid(start, identity, start, identity)
    if objective == "length+clearance":
        from ..world.geometry import point_clearance

        point_clearance(*map(float, start), checker.F, checker.I)
    # the time limit counts from the call: the query check, the exact infeasibility check above (also reported
    # as its own time), the planner's set-up, solve and simplification; not loading the compiled kernels
    t_begin = time.perf_counter()
    t_call += t_begin - t_kernels
    deadline = None if time_limit is None else t_call + float(time_limit)
    box_draws = None
    if settings.get("sampler") == "boxes":  # the decomposition was made (and cached) by the check above
        from ..world.freespace import free_space
        from .samplers import box_sampling

        box_draws = box_sampling(free_space(world, robot))
        if box_draws is None:
            raise ConfigError("sampler=boxes: the free space has no volume to draw from; use sampler=uniform")
    if spec.name == BOXES:
        if space != "r3":
            raise ConfigError("boxes plans over r3 only (the decomposition is for the axis-aligned box)")
        from ..world.freespace import free_space
        from .boxes import solve_boxes

        if reach is not None and reach.pinch:  # through the closed contact: boxes PINCH_TOL wider, then exact
            from .boxes import solve_boxes_through_pinch

            out = solve_boxes_through_pinch(world, robot, checker, start, goal, settings, want_tree=tree)
        else:
            out = solve_boxes(free_space(world, robot), start, goal, settings, want_tree=tree)
        out["time"] += decomposition_time  # the decomposition is this planner's work (made by the check above)
    elif spec.name == REPORT_RRTSTAR:
        if space != "r3":
            raise ConfigError("report-rrtstar plans over r3 only")
        left = None if deadline is None else max(deadline - time.perf_counter(), 1e-3)
        out = solve_report_rrtstar(checker, start, goal, settings, time_limit=left,
                                   iterations=iterations, seed=seed, want_tree=tree, box_draws=box_draws)
    else:
        kwargs = dict(time_limit=time_limit, iterations=iterations, seed=seed, space=space, objective=objective,
                      goal_tolerance=cq.query.goal_tolerance, want_tree=tree, simplify=simplify,
                      box_draws=box_draws, deadline=deadline)
        if isolate:
            from .isolate import NativeCrash, call_isolated, crash_note

            try:  # the child leaves without destroying OMPL's structures (up to 0.3 s for KPIECE's)
                out = call_isolated(solve_ompl, checker, start, goal, spec, teardown=False, **kwargs)
            except NativeCrash as e:
                out = _crashed(crash_note(spec.name, e.signal_name), time.perf_counter() - t_begin)
        else:
            out = solve_ompl(checker, start, goal, spec, **kwargs)
    head, tail = cq.start.escape, cq.goal.escape[::-1]
    notes = tuple(e.describe() for e in (cq.start, cq.goal) if e.repaired) + tuple(out.get("notes", ()))
    if reach is not None and reach.pinch:
        notes += (reach.describe(),)
    if box_draws is not None:
        notes += (f"sampler=boxes: {out.get('samples', 0)} samples drawn from {len(box_draws.lo)} free boxes",)
    if seed is not None and spec.name == BOXES:
        notes += ("boxes is deterministic and draws no random numbers: the same world and query give the same "
                  "path with any seed (the seed is recorded, it changes nothing)",)
    elif seed is not None and iterations is None and out["status"] != "crash":
        notes += (f"seeded, but bounded by time only: how far {spec.name} gets in {time_limit:g} s depends on the "
                  "machine's speed and load; give an iteration budget (--iterations) for the same result on every "
                  "run and machine",)
    raw = out["raw"]
    path = out["simplified"]
    if out["status"] == "exact solution" and simplify and space == "r3":
        path = shortcut(path, checker, deadline)
    orient = out["orientations"]
    if out["status"] in ("exact solution", "approximate solution"):
        # an approximate path ends where the planner got to: no segment from there to the goal (it would cut
        # through whatever the planner could not get past)
        if out["status"] != "exact solution":
            tail = tail[:0]
        if orient is not None:  # the escape legs fly at the planner's first / last attitude
            raw, orient = _join_posed(head, raw, orient, tail)
        else:
            raw = _join(head, raw, tail)
        path = _join(head, path, tail)
    return PlanResult(
        status=out["status"], planner=spec.name, settings=settings, space=space, path=path, raw_path=raw,
        time=out["time"], iterations=out["iterations"],
        cost=out["cost"] if np.isfinite(out["cost"]) else float("nan"), cost_history=out["history"],
        state_checks=out["state_checks"], edge_checks=out["edge_checks"], seed=seed, seeded=out["seeded"],
        simplify_time=out["simplify_time"], orientations=orient, tree_vertices=out["tree_vertices"],
        tree_edges=out["tree_edges"], notes=notes, start_escape=head, goal_escape=tail,
        wall_time=time.perf_counter() - t_call, check_time=decomposition_time,
    )


__all__ = ["plan", "path_length"]
