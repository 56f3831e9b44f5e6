"""optimise(): path -> corridor -> time allocation -> QP (any back end) -> scaled trajectory + metrics."""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Annotated, Literal

import numpy as np
from annotated_types import Ge, Gt, Le

from ..errors import ConfigError, TrajectoryError
from ..schema import Bool, Parsed, PositiveFloat, Strict, Validated, check_arg, dump, finite, load, no_extra, setting
from ..status import SolverStatus, TrajectoryStatus
from ..world.freespace import free_space
from ..world.geometry import ExactChecker, make_checker
from ..world.model import Robot, World
from .allocation import ALLOCATIONS, DEFAULT_TIME_WEIGHT, Allocation, optimise_durations, path_trapezoid_times
from .bernstein import difference_matrix, gram
from .bound import DEFAULT_NODES, DurationBound, duration_bound
from .certificate import Certificate, certify
from .conic import conic_model
from .corridor import Corridor, boundary_corridor, build_corridor, decomposition_corridor
from .costs import cost_term
from .polynomial import Trajectory
from .qp import FAST_RESOLVES, QPSettings, piece_weights, preset_fields, qp_numbers, scale_cost, standard_form
from .quintic import quintic_trajectory
from .solvers import (
    BACKENDS,
    DEFAULT_SOLVER,
    ModelCache,
    check_capabilities,
    check_solver,
    solve_qp,
    solver_names,
)
from .sparse_lu import sparse_lu
from .timing import dense_times, limits_ratio, piece_ratios, scale_to_limits, slow_down_to_limits, trapezoid_times

# physical ranges of a multirotor's limits: below 1 cm/s (1 cm/s^2) a map's trajectory lasts weeks (--amax 1e-12
# gave a 160-day trajectory, then a 15 GiB flight log); above 1 km/s (100 g) no vehicle flies
SpeedLimit = Annotated[float, Strict, finite, Ge(0.01), Le(1000.0)]  # m/s
AccelerationLimit = Annotated[float, Strict, finite, Ge(0.01), Le(1000.0)]  # m/s^2


@no_extra
@dataclass(frozen=True)
class TrajectorySettings(Validated):
    """Everything the trajectory stage needs: the QP formulation, the back end, the limits (m/s, m/s^2), the
    time allocation and its weight, corridor growth (m), and the rate used for dense checks (samples per piece).

    time_allocation: 'optimised' (minimise cost / J0 + time_weight x duration / T0 over the piece durations, limits
    as hard constraints in the QP; allocation.py), 'min-time' (the same with the weight driven up until the limits
    bind, within 1.5 x the solves of the default's stage), or 'scaled' (trapezoid times per piece, then one
    uniform scaling that meets the tighter limit; the first build's method). None: 'optimised' for a QP back end
    with inequalities, 'scaled' for kkt and quintic.
    refine_times ('scaled' only): one more solve with each piece's duration times its own limit ratio (so every
    piece, not only the worst, sets the scaling), kept only when it flies faster. solver_time: a wall-time limit (s)
    for each back-end solve, where the back end has one. max_resolves: a guard on the allocation's QP solves, its
    start-cost solve included (None: 150, 300 for 'min-time', FAST_RESOLVES with the 'fast' preset); the loop
    stops on its own convergence test first, and the final solve with the chosen back end comes after it (one
    more, up to three when it has to retry).
    limit_refine: when > 1, once the allocation has converged, the pieces whose limits bind (a control point within
    10 % of a limit) get them on this many sub-intervals (de Casteljau: a tighter hull, more cones) and the
    allocation goes on from there, up to two rounds; the final solve keeps those pieces' sub-intervals (1: off).
    max_piece: the longest corridor piece (m); max_pieces: on a path longer than max_pieces x max_piece the pieces
    may grow to its length / max_pieces (the shipped city, 583.7 m: 9.1 m pieces, 79 of them instead of 209,
    certified at weights 200, 500 and 2,000 and 0.2-0.3 % shorter; its allocation 3-4 x faster); None: max_piece on
    every path. bound_nodes: the SOCP solves the certified lower bound on the duration may use (bound.py: branch and
    bound over the free boxes; 0: no bound)."""

    qp: Annotated[QPSettings, Parsed(preset_fields)] = QPSettings()
    solver: Annotated[str, Parsed(check_solver), Strict] = setting(
        DEFAULT_SOLVER, help="QP back end (see `quadplan solvers`)", sweep="[trajectory] solvers", column="solver",
        names=solver_names)
    vmax: SpeedLimit = setting(2.0, help="speed limit", unit="m/s", sweep="[trajectory] vmax", sweep_list=False)
    amax: AccelerationLimit = setting(2.0, help="acceleration limit", unit="m/s^2", sweep="[trajectory] amax",
                                      sweep_list=False)
    time_allocation: Literal[ALLOCATIONS] | None = setting(
        None, help="optimised (durations minimise cost + weight x time, limits as cones in the QP), min-time (the "
        "weight driven up until the limits bind), scaled (trapezoid times, one uniform scaling: the first build's "
        "method); none: the back end's own", sweep="[trajectory] time_allocation", column="time_allocation")
    time_weight: Annotated[float, Strict, finite, Gt(0), Le(1e6)] = setting(  # min-time goes beyond
        DEFAULT_TIME_WEIGHT, help="price of time against the derivative cost, dimensionless",
        sweep="[trajectory] time_weight", column="time_weight", label="w{:g}")
    max_resolves: Annotated[int, Strict, Ge(2), Le(10_000)] | None = setting(
        None, help="a guard on the allocation's QP solves (none: 150, or 300 for min-time, 4 with --preset fast; it "
        "stops on convergence first)")
    solver_time: Annotated[float, Strict, finite, Gt(0), Le(86400.0)] | None = setting(
        None, unit="s", help="wall-time limit per back-end solve")
    refine_times: Bool = setting(
        False, help="scaled allocation: one more solve with each piece's time from its own limits, kept when it "
                    "flies faster")
    scale_to_limits: Bool = setting(
        True, help="scaled allocation: scale the trajectory uniformly until it meets the tighter limit")
    corridor_grow: PositiveFloat = setting(2.0, unit="m", help="how far corridor boxes grow around each segment")
    check_samples: Annotated[int, Strict, Ge(10), Le(1_000_000)] = setting(
        1000, help="dense samples per piece of the containment and collision checks")
    recover: Bool = setting(True, help="retry a failed QP with relaxed formulations (the attempts are logged)")
    max_piece: Annotated[float, Strict, finite, Ge(0.01)] = setting(  # shorter pieces are no trajectory
        3.0, unit="m", help="longest corridor piece (shorter pieces: closer to time-optimal, more to solve)")
    max_pieces: Annotated[int, Strict, Ge(1), Le(1_000_000)] | None = setting(
        64, help="on a path longer than this many --max-piece lengths, pieces grow to its length / this (a long "
        "trajectory's allocation stays bounded; none: --max-piece on every path)")
    min_time_ratio: Annotated[float, Strict, Gt(0), Le(1)] = setting(
        0.2, help="no piece's initial duration is below this fraction of the longest's")
    limit_refine: Annotated[int, Strict, Ge(1), Le(8)] = setting(
        1, help="optimised / min-time allocation: once converged, put the limits of the pieces where they bind on "
        "this many sub-intervals and go on (2..8; closer to time-optimal, 2-4 x the CPU)")
    bound_nodes: Annotated[int, Strict, Ge(0), Le(1_000_000)] = setting(
        DEFAULT_NODES, help="SOCP solves the certified lower bound on the duration may use (branch and bound over "
        "the free boxes; 0: no bound)")

    @property
    def resolve_budget(self) -> int:
        """The allocation's budget of QP solves (max_resolves, or its default for the allocation)."""
        if self.max_resolves is not None:
            return self.max_resolves
        if self.qp.preset == "fast":
            return FAST_RESOLVES
        return 300 if self.allocation == "min-time" else 150

    @property
    def allocation(self) -> str:
        """The time allocation that runs (time_allocation, or the back end's default when None)."""
        if self.time_allocation is not None:
            return self.time_allocation
        return BACKENDS[self.solver].allocation


@dataclass(frozen=True, eq=False)
class QPInstance:
    """The QP a trajectory's final solve solved, enough to solve it again: the settings it was posed with (the
    formulation with its limits, the corridor settings that rebuild its pieces from the path), its piece
    durations (N,) s, per piece the sub-intervals carrying the limits (None: the settings' own), and its key
    (instance_key). trajectory.json carries it, so `traj --durations trajectory.json` re-solves this instance."""

    settings: TrajectorySettings
    durations: np.ndarray
    limit_parts: tuple[int, ...] | None
    key: str

    def to_dict(self) -> dict:
        """JSON-ready form (trajectory.json's "instance")."""
        return {"key": self.key, "durations": [float(t) for t in self.durations],
                "limit_parts": None if self.limit_parts is None else list(self.limit_parts),
                "settings": dump(self.settings)}

    @classmethod
    def from_dict(cls, data, source: str) -> QPInstance:
        """Inverse of to_dict; a bad entry raises ConfigError naming the source."""
        if not isinstance(data, dict) or not {"key", "durations", "settings"} <= set(data):
            raise ConfigError(f"{source}: \"instance\" needs key, durations and settings (as traj writes it)")
        settings = load(TrajectorySettings, data["settings"], f"{source} instance settings")
        try:
            T = np.array(data["durations"], float).reshape(-1)
            parts = data.get("limit_parts")
            parts = None if parts is None else tuple(int(k) for k in parts)
        except (TypeError, ValueError) as e:
            raise ConfigError(f"{source}: instance durations / limit_parts: {e}") from None
        if parts is not None and len(parts) != len(T):
            raise ConfigError(f"{source}: instance limit_parts has {len(parts)} entries for {len(T)} durations")
        return cls(settings, T, parts, str(data["key"]))


@dataclass(frozen=True, eq=False)
class TrajectoryResult:
    """One trajectory optimisation. cost: integral of the squared r-th derivative (SI units); times in s;
    max_violation_mm: largest distance outside its corridor box over dense samples (mm); collides: a dense
    sample leaves free space; continuity: max jumps of derivatives 0..k at joints; attempts: recovery log;
    allocation: the time allocation that ran, resolves: QP solves it used, allocation_time: its wall time (s);
    duality_gap: the back end's relative gap (NaN where it reports none); limits: how the speed and
    acceleration limits were enforced (cones in the QP, per-axis bounds, or a uniform scaling); certificate: the
    final QP answer checked against its model (residuals, objective against a dual bound; certificate.py), which
    decides status 'optimal' or 'inaccurate' ('over limits': certified, but the curve exceeds vmax or amax at dense
    samples); solver_status: what the back end itself said; instance: the key of the final QP instance
    (formulation, corridor, waypoints, durations), equal for back ends solving the same one; qp_instance: that
    instance itself (QPInstance: what `traj --durations` re-solves)."""

    status: str
    trajectory: Trajectory | None
    corridor: Corridor
    solver: str
    settings: TrajectorySettings
    cost: float
    model_time: float
    solve_time: float
    iterations: int
    max_violation_mm: float
    collides: bool
    max_speed: float
    max_acceleration: float
    continuity: np.ndarray
    time_factor: float
    attempts: tuple[str, ...] = field(default=())
    allocation: str = "scaled"
    resolves: int = 1
    allocation_time: float = 0.0
    duality_gap: float = float("nan")
    limits: str = "uniform scaling"
    certificate: Certificate | None = None
    solver_status: str = ""
    instance: str = ""
    qp_instance: QPInstance | None = None
    bound: DurationBound | None = None

    @property
    def duration_lower_bound(self) -> float:
        """T_lb (s): no valid trajectory between these ends is shorter (bound.py; NaN without a bound)."""
        return self.bound.duration if self.bound is not None else float("nan")

    @property
    def duration_gap(self) -> float:
        """The trajectory's duration / T_lb (>= 1 for a valid trajectory; NaN without one or without a bound)."""
        if self.trajectory is None or self.bound is None or not self.bound.duration > 0:
            return float("nan")
        return self.trajectory.duration / self.bound.duration

    @property
    def ok(self) -> bool:
        """True when a trajectory was produced."""
        return self.trajectory is not None

    @property
    def certified(self) -> bool:
        """The final QP answer was checked optimal against the model (certificate.py); False for quintic (no QP)
        and for an answer that is not certified."""
        return self.certificate is not None and self.certificate.certified

    def summary(self) -> dict:
        """JSON-ready metrics (traj.json)."""
        s = self.settings
        return {
            "status": self.status, "solver": self.solver, "cost": self.cost, "model_time": self.model_time,
            "solve_time": self.solve_time, "iterations": self.iterations,
            "max_violation_mm": self.max_violation_mm, "collides": self.collides, "max_speed": self.max_speed,
            "max_acceleration": self.max_acceleration, "continuity_residuals": self.continuity.tolist(),
            "time_factor": self.time_factor, "attempts": list(self.attempts),
            "duration": self.trajectory.duration if self.trajectory else None,
            "segments": self.corridor.n_boxes, "allocation": self.allocation, "time_weight": s.time_weight,
            "resolves": self.resolves, "allocation_time": self.allocation_time,
            "time_per_resolve": self.allocation_time / max(self.resolves, 1), "duality_gap": self.duality_gap,
            "limits": self.limits, "solver_status": self.solver_status, "certified": self.certified,
            "instance": self.instance,
            "duration_gap": self.duration_gap if np.isfinite(self.duration_gap) else None,
            **(self.bound.summary() if self.bound is not None else {"duration_lower_bound": None}),
            "certificate": None if self.certificate is None else self.certificate.summary(),
            "settings": dump(s),  # every setting, as the scenario TOML spells it (schema.load reads it back)
        }


def cost_unit(r: int | QPSettings) -> str:
    """The unit of the integral over time of the squared r-th derivative of position: m^2/s^(2r-1); given
    QPSettings, its objective's (its terms' common unit; a sum of quantities of different units: 'SI, a weighted
    sum')."""
    if isinstance(r, QPSettings):
        units = {cost_term(name).unit for name, _ in r.objective}
        return units.pop() if len(units) == 1 and "" not in units else "SI, a weighted sum"
    return f"m^2/s^{2 * int(r) - 1}" if int(r) > 1 else "m^2/s"


def trajectory_cost(traj: Trajectory, r: int | QPSettings) -> float:
    """Exact integral over time of the squared r-th derivative, summed over axes (SI units); given QPSettings,
    its objective (every cost term, weighted: QPSettings.cost_parts at the trajectory's degree)."""
    if isinstance(r, QPSettings):
        parts = [(q, w) for name, w in r.objective for q in cost_term(name).parts(traj.degree)]
        return sum(w * (trajectory_cost(traj, q.order) if q.order is not None else _part_cost(traj, q))
                   for q, w in parts)
    n = traj.degree
    if r > n:
        return 0.0
    # through the r-th derivative's control points: differences first, so large positions do not cancel
    d = np.einsum("ij,njd->nid", difference_matrix(n, r), traj.control_points(local=True))
    per = np.einsum("nid,ij,njd->n", d, gram(n - r), d)
    return float(np.sum(per * traj.durations ** (1.0 - 2 * r)))


def _part_cost(traj: Trajectory, q) -> float:
    """sum_i T_i^power c_i' M c_i over pieces and axes of one Quadratic part (SI)."""
    c = traj.control_points(local=True)
    per = np.einsum("nid,ij,njd->n", c, q.matrix, c)
    return float(np.sum(per * traj.durations ** q.power))


def segment_checkers(world: World, robot: Robot) -> tuple[ExactChecker, ExactChecker]:
    """The margin checker and the bare one used on start/goal escape legs."""
    return make_checker(world, robot), make_checker(world, robot.bare(), bounds_shrink=0.0)


def corridor_for_path(path: np.ndarray, world: World, robot: Robot, head: int = 0, tail: int = 0,
                      grow: float = 2.0, mode: str = "bernstein", max_piece: float | None = 3.0,
                      max_pieces: int | None = None) -> tuple[Corridor, np.ndarray]:
    """Corridor for a path whose first `head` and last `tail` segments are escape legs (bare robot).

    Pieces are at most max_piece m long, or the path's length / max_pieces where that is longer (a long path's
    pieces grow with it, so the allocation's size stays bounded; None: max_piece always).

    mode 'none' (no corridor, the report's formulation): one piece per path segment, its 'box' the free
    bounds; 'decomposition': the free boxes of the exact decomposition the path passes through (the escape
    legs keep grown boxes for the bare robot). Returns the corridor and a boolean mask (N,) of relaxed (bare)
    pieces.
    """
    try:
        path = np.array(path, dtype=float)
    except (TypeError, ValueError):
        raise TrajectoryError("a path is an (n, 3) array of x, y, z in m; got something that is not numbers") \
            from None
    if path.ndim != 2 or path.shape[1] != 3:
        if path.size == 0:
            path = path.reshape(0, 3)
        else:
            raise TrajectoryError(f"a path is an (n, 3) array of x, y, z in m; got shape {path.shape}")
    if not np.all(np.isfinite(path)):
        bad = int(np.argmax(~np.all(np.isfinite(path), axis=1)))
        raise TrajectoryError(f"path point {bad} is not finite ({path[bad].tolist()})")
    for name, k in (("head", head), ("tail", tail)):
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 0:
            raise TrajectoryError(f"{name}: a number of escape-leg segments, a whole number >= 0 (got {k!r})")
    if len(path) >= 2 and head + tail > len(path) - 1:
        raise TrajectoryError(f"head {head} + tail {tail} escape-leg segments exceed the path's {len(path) - 1}")
    if len(path) < 2:
        why = (" (an empty path: did planning fail? check PlanResult.status, e.g. 'timeout' or 'infeasible', "
               "and its notes before optimising)" if len(path) == 0 else "")
        raise TrajectoryError(f"a trajectory needs a path of at least 2 points, got {len(path)}{why}")
    if max_piece and max_pieces:
        max_piece = max(max_piece, float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()) / max_pieces)
    full, bare = segment_checkers(world, robot)
    parts, mask = [], []
    n_seg = len(path) - 1
    pieces = [(0, head, bare), (head, n_seg - tail, full), (n_seg - tail, n_seg, bare)]
    for a, b, chk in pieces:
        if b <= a:
            continue
        if mode == "none":
            c = boundary_corridor(path[a: b + 1], chk)
        elif mode == "decomposition" and chk is full:
            fs = free_space(world, robot)
            c = decomposition_corridor(path[a: b + 1], fs.lo, fs.hi, max_piece=max_piece)
        else:  # grown boxes (and always for the bare robot's escape legs, which the decomposition does not see)
            c = build_corridor(path[a: b + 1], chk, max_grow=grow, max_piece=max_piece)
        parts.append(c)
        mask += [chk is bare] * c.n_boxes
    lo = np.concatenate([c.lo for c in parts])
    hi = np.concatenate([c.hi for c in parts])
    wp = np.concatenate([parts[0].waypoints] + [c.waypoints[1:] for c in parts[1:]])
    ins = np.concatenate([parts[0].inserted] + [c.inserted[1:] for c in parts[1:]])
    return Corridor(lo, hi, wp, ins), np.array(mask, bool)


def _metrics(traj: Trajectory, corridor: Corridor, relaxed: np.ndarray, world: World, robot: Robot,
             samples: int) -> tuple[float, bool]:
    s = np.linspace(0.0, 1.0, samples)
    t = (traj.breaks[:-1, None] + s[None, :] * traj.durations[:, None])
    P = traj.evaluate(t.reshape(-1)).reshape(traj.n_segments, samples, 3)
    viol = np.maximum(np.maximum(corridor.lo[:, None, :] - P, P - corridor.hi[:, None, :]), 0.0)
    max_mm = float(viol.max()) * 1000.0 if corridor is not None else 0.0
    # a sample counts as a collision only if it is more than 1 um inside an obstacle (solver round-off on a
    # corridor face that touches a grown obstacle is not a collision)
    tol = 1e-6
    full = make_checker(world, Robot(robot.half_extents, max(robot.margin - tol, 0.0)))
    bare = make_checker(world, Robot(robot.half_extents, 0.0), bounds_shrink=np.asarray(robot.half_extents) * 0 - tol)
    collides = False
    for k in range(traj.n_segments):
        chk = bare if relaxed[k] else full
        if not np.all(chk.points_valid(P[k])):
            collides = True
            break
    return max_mm, collides


def _split(corridor: Corridor, relaxed: np.ndarray, T: np.ndarray):
    """Halve every piece: midpoints become waypoints, boxes are duplicated, times halved."""
    wp = corridor.waypoints
    mid = (wp[:-1] + wp[1:]) / 2
    new_wp = np.empty((2 * len(wp) - 1, 3))
    new_wp[0::2], new_wp[1::2] = wp, mid
    ins = np.ones(len(new_wp), bool)
    ins[0::2] = corridor.inserted
    return (Corridor(np.repeat(corridor.lo, 2, axis=0), np.repeat(corridor.hi, 2, axis=0), new_wp, ins),
            np.repeat(relaxed, 2), np.repeat(T / 2, 2))


def corridor_numbers(st, corridor: Corridor, T: np.ndarray, world: World, robot: Robot, cost_scale=None):
    """The QP numbers of one corridor for durations T (s): its waypoints and boxes, the world's free bounds."""
    infl = robot.inflation
    return qp_numbers(st, T, corridor.waypoints, corridor.lo, corridor.hi, world.bounds_lo + infl,
                      world.bounds_hi - infl, cost_scale)


@dataclass(frozen=True, eq=False)
class _Solved:
    """One solve at fixed durations: the trajectory (None if the back end gave none), its status, iterations,
    solve and modelling time (s), the relative duality gap (NaN where the back end reports none), the
    certificate of its answer (None for quintic, which solves no QP) and what the back end itself said."""

    traj: Trajectory | None
    status: str
    iterations: int
    solve_time: float
    model_time: float
    gap: float = float("nan")
    certificate: Certificate | None = None
    solver_status: str = ""
    instance: str = ""
    durations: np.ndarray | None = None  # (N,) s: the QP's own
    limit_parts: tuple[int, ...] | None = None


def _solve(corridor, relaxed, T, settings: TrajectorySettings, world, robot, cache, cost_scale=None,
           limit_parts=None) -> _Solved:
    """One solve at fixed durations T with settings.solver. cost_scale: the expected cost (SI), if known, so
    that the back end sees an objective of order 1 (qp_numbers); limit_parts (N,): per piece, the sub-intervals
    carrying the limits (None: the settings' own on every piece)."""
    qs = settings.qp
    backend = BACKENDS[settings.solver]
    if not backend.qp:  # the report's quintic per segment
        t0 = time.perf_counter()
        traj = quintic_trajectory(corridor.waypoints, T)
        return _Solved(traj, "closed form", 0, time.perf_counter() - t0, 0.0, solver_status="closed form",
                       instance=instance_key(corridor, T, settings), durations=np.asarray(T, float))
    # kkt is the classic unconstrained optimum through *every* waypoint: with no corridor to hold them, free
    # inserted joints would leave the problem (near) singular, so it fixes them all
    free = corridor.free_joints if backend.inequalities else (False,) * (corridor.n_boxes - 1)
    st = cache.structure(qs, corridor.n_boxes, with_inequalities=backend.inequalities, free_joints=free,
                         limit_parts=limit_parts if qs.has_limits else None)
    num = corridor_numbers(st, corridor, T, world, robot, cost_scale)
    out = solve_qp(settings.solver, st, num, cache, settings.solver_time)
    traj, cert, status = None, None, out.status
    if out.X is not None:
        X = polish_equalities(st, num, out.X)
        traj = Trajectory(T, X.reshape(corridor.n_boxes, qs.degree + 1, 3), "bernstein", num.piece_origin)
        # the answer checked against the model it was handed, whatever the back end said (certificate.py)
        cert = certify(st, num, X, out.bound)
        status = "optimal" if cert.certified else "inaccurate"
        if not cert.certified and settings.solver_time is not None and out.solve_time >= 0.9 * settings.solver_time:
            status = "time limit"  # it stopped at its limit with this answer (kept, not certified)
    elif str(status) in SolverStatus.LIMIT_REACHED:  # cvxpy's word for a back end's own limit
        status = "time limit" if settings.solver_time is not None and \
            out.solve_time >= 0.9 * settings.solver_time else "iteration limit"
    parts = st.extra.get("limit_parts")
    return _Solved(traj, status, out.iterations, out.solve_time, out.model_time, out.gap, cert, out.status,
                   instance_key(corridor, T, settings, parts), np.asarray(T, float),
                   None if parts is None else tuple(int(k) for k in parts))


def polish_equalities(st, num, X: np.ndarray) -> np.ndarray:
    """Project a solver's answer X (nx, 3, local coordinates) onto the equality constraints (least-norm
    correction), so waypoints and continuity hold to round-off whatever the solver's tolerance; the move is of
    the order of that tolerance."""
    import scipy.sparse as sp

    _, A, _ = standard_form(st, num)
    X0 = X
    n, m = A.shape[1], A.shape[0]
    # the least-norm move from the augmented system [I A'; A 0] (stable where A A' is not: continuity rows
    # between a 0.05 s and a 2 s piece carry factors 1 and 5e-7)
    K = sp.bmat([[sp.identity(n), A.T], [A, -1e-14 * sp.identity(m)]], format="csc")
    try:
        lu = sparse_lu(K)
    except RuntimeError:  # dependent rows: leave the answer as the solver gave it
        return X
    scale = max(1.0, float(np.abs(X0).max()))
    X = X0
    R = num.B - A @ X
    for _ in range(3):  # a few steps of iterative refinement
        dX = lu.solve(np.vstack([np.zeros((n, 3)), R]))[:n]
        # accept only a small move that does not raise the residual (near-dependent rows can make it garbage)
        if not np.all(np.isfinite(dX)) or np.abs(X + dX - X0).max() > 1e-6 * scale:
            break
        R2 = num.B - A @ (X + dX)
        if np.abs(R2).max() > np.abs(R).max():
            break
        X, R = X + dX, R2
    return X


def _retimed(traj: Trajectory, corridor: Corridor, relaxed, T: np.ndarray, settings: TrajectorySettings, world,
             robot, cache: ModelCache) -> _Solved:
    """The scaled allocation's --refine-times: one more solve of the same QP with each piece's duration (s)
    T_i x its own limit ratio in traj (piece_ratios: the time scaling that makes that piece's own limits just
    bind, clipped to [0.5, 2]), so that the uniform scaling after it is set by every piece, not by the worst one."""
    u = np.clip(piece_ratios(traj, settings.vmax, settings.amax), 0.5, 2.0)
    return _solve(corridor, relaxed, np.asarray(T, float) * u, settings, world, robot, cache)


def _flown(traj: Trajectory, settings: TrajectorySettings) -> float:
    """The duration (s) traj would fly after the scaled allocation's uniform scaling (itself without it)."""
    return traj.duration * (limits_ratio(traj, settings.vmax, settings.amax, 1000)[2] if settings.scale_to_limits
                            else 1.0)


def check_settings(settings: TrajectorySettings) -> str:
    """Refuse, before any work, what the back end or the allocation cannot honour; returns the allocation."""
    check_solver(settings.solver)  # the back end's own availability (its name was checked when built)
    mode = settings.allocation  # every range and choice was checked when the settings were built (schema)
    if mode == "scaled":  # settings of the optimised allocation that this one would silently ignore
        if settings.time_weight != DEFAULT_TIME_WEIGHT:
            whose = f" (the default of {settings.solver})" if settings.time_allocation is None else ""
            raise ConfigError(f"--time-weight {settings.time_weight:g} belongs to the optimised and min-time "
                              f"allocations; the 'scaled' one{whose} has no time weight: drop it or choose "
                              "--time-allocation optimised")
        if settings.max_resolves is not None:
            raise ConfigError(f"--max-resolves {settings.max_resolves} belongs to the optimised and min-time "
                              "allocations; the 'scaled' one makes one solve: drop it")
    if settings.limit_refine > 1:
        if mode == "scaled":
            raise ConfigError(f"--limit-refine {settings.limit_refine} refines the limits where the optimised or "
                              "min-time allocation finds them binding; the 'scaled' one has no such loop: drop it "
                              "or use --limit-parts")
        if settings.qp.limits != "norm":
            raise ConfigError("--limit-refine refines the Euclidean-norm cones (limits 'norm'); with per-axis "
                              "limits use --limit-parts")
        if settings.limit_refine <= settings.qp.limit_parts:
            raise ConfigError(f"--limit-refine {settings.limit_refine} is not finer than --limit-parts "
                              f"{settings.qp.limit_parts} (every piece already has that many sub-intervals): "
                              "raise it or drop it")
    if mode != "scaled":
        if settings.refine_times:
            raise ConfigError("--refine-times belongs to the 'scaled' time allocation (the optimised one already "
                              "chooses every duration); add --time-allocation scaled or drop it")
        if not BACKENDS[settings.solver].inequalities:
            raise ConfigError(f"time allocation {mode!r} keeps the corridor and the limits as constraints, which "
                              f"solver {settings.solver!r} cannot honour; use --time-allocation scaled or a back "
                              f"end with inequalities")
    qp = settings.qp
    limits_in_qp = qp.vmax is not None or qp.amax is not None
    if qp.corridor == "none" and qp.waypoints == "free":
        raise ConfigError("free waypoints move inside the corridor's overlaps; with --corridor none nothing holds "
                          "them to free space: give a corridor, or --waypoints fixed")
    if not BACKENDS[settings.solver].qp and qp.degree not in (5, QPSettings().degree):
        raise ConfigError(f"quintic (the report's quintic per segment) is degree 5 by definition; --order "
                          f"{qp.degree} cannot be honoured (drop --order, or use a QP back end)")
    if not BACKENDS[settings.solver].qp and (qp.corridor != "none" or qp.waypoints == "free" or limits_in_qp):
        raise ConfigError("quintic (the report's quintic per segment) solves no QP, so it keeps no corridor, free "
                          "waypoints or limits in a QP; use corridor 'none' (its corridor violation is still "
                          "measured)")
    check_capabilities(settings.solver, inequalities=qp.corridor != "none" or qp.waypoints == "free" or limits_in_qp,
                       cones=limits_in_qp and qp.limits == "norm", time_limit=settings.solver_time is not None)
    return mode


def _recovery_steps(qs: QPSettings):
    """Reformulations tried in turn when (and only when) a formulation is certified infeasible."""
    steps = []
    if qs.waypoints == "fixed" and qs.corridor != "none":
        steps.append(("free the waypoints inside the corridor overlaps",
                      lambda c, m, t, s: (c, m, t, replace(s, qp=replace(s.qp, waypoints="free")))))
    steps.append(("split every segment in two", lambda c, m, t, s: (*_split(c, m, t), s)))
    return steps


# certified infeasibility only: cvxpy's "infeasible_inaccurate" (a back end that stopped near an infeasibility
# certificate without reaching its tolerance) is not one, so it does not start recovery; it is reported as it is
INFEASIBLE = ("infeasible", "primal infeasible")
ALLOCATION_TOL = 1e-6  # the allocation loop's solver tolerance (its gradients agree to ~1e-7 relative)
# min-time: past the default's weight, stages of x10 within 50 % more solves than its first stage took (issue
# 38: x10 stages until one gained < 0.01 % took 1.5-5.7 x the default's CPU for the last 0.1-1 % of duration)
MIN_TIME_SHARE = 0.5
MIN_TIME_STEP = 10.0
REFINE_RATIO = 0.9  # limit_refine: a piece whose largest limit ratio (control points / limit) is above this binds


def _allocate(corridor, relaxed, T0, settings: TrajectorySettings, world, robot, cache) -> Allocation:
    """The optimised durations for one corridor: the assembled QP with the limits as cones, re-solved (kept in
    the cache: another back end with the same formulation gets the same allocation without re-running it)."""
    key = (replace(settings, solver=DEFAULT_SOLVER), corridor.lo.tobytes(), corridor.hi.tobytes(),
           corridor.waypoints.tobytes(), np.asarray(T0, float).tobytes(), world.bounds_lo.tobytes(),
           world.bounds_hi.tobytes(), robot)
    hit = cache.allocations.get(key)
    if hit is None:
        cache.allocations[key] = _run_allocation(corridor, relaxed, T0, settings, world, robot, cache)
        return cache.allocations[key]
    # its re-solves and solver time are reported as they were when it ran (the back ends' own final solves are
    # what differs between them)
    return replace(hit, status=f"{hit.status} (reused: this formulation's allocation, computed once)")


def _run_allocation(corridor, relaxed, T0, settings: TrajectorySettings, world, robot, cache) -> Allocation:
    qs = replace(settings.qp, vmax=settings.vmax, amax=settings.amax)
    st = cache.structure(qs, corridor.n_boxes, free_joints=corridor.free_joints)

    def numbers(st, T, cost_scale=None):
        return corridor_numbers(st, corridor, T, world, robot, cost_scale)

    # J0, the scale of the cost: the corridor-only optimum at the start durations
    st0 = cache.structure(replace(qs, vmax=None, amax=None), corridor.n_boxes, free_joints=corridor.free_joints)
    num0 = numbers(st0, T0)
    first = conic_model(st0, num0, settings.solver_time, tol=ALLOCATION_TOL, refine=False).solve(num0)
    if first.X is None:
        return Allocation(T0, None, 1, first.solve_time, first.model_time, (), settings.time_weight, first.status)

    def solve(T, penalty):
        # the cost rows scaled by the largest weight (sqrt_w <= 1), the objective by 10 J0 (floored) so that it
        # is ~0.1: Clarabel's gap test is relative to max(1, |objective|), and divided by the largest weight (a
        # short piece's T^-7) the objective was ~1e-6, its gap test absolute, and F off by up to 16 %
        # (maps/city.json: F jumped 0.5 % between durations 1e-5 apart; the allocation stopped at 330.6 s, not
        # 301.4 s)
        num = numbers(st, T, float(np.max(piece_weights(st.cost_parts, T))))
        model = conic_model(st, num, settings.solver_time, slack=True, tol=ALLOCATION_TOL, refine=False)
        sol = model.solve(num, True, penalty, cost_ref=10.0 * max(first.cost, j_floor))
        if sol.X is None and sol.status in SolverStatus.RETRYABLE:
            # the other scaling (objective of order 1): slower, but it gets through where this one stalls
            again = model.solve(numbers(st, T, first.cost), True, penalty)
            sol = replace(again, solve_time=again.solve_time + sol.solve_time,
                          model_time=again.model_time + sol.model_time)
        return sol

    # a floor for the normalising cost, of the limits' own scale: N pieces of the mean duration tau at amax have
    # a cost of about N amax^2 tau^(5-2r) (a corridor that a zero-cost spline fits gives J0 ~ 1e-22; scale_cost)
    N, tau = len(T0), float(np.mean(T0))
    j_floor = 1e-2 * N * settings.amax ** 2 * scale_cost(st.cost_parts, tau)
    parts = np.full(corridor.n_boxes, qs.limit_parts)
    fine = settings.limit_refine

    def refine(sol):
        # the pieces whose limits bind (or nearly) get them on `fine` sub-intervals: a tighter hull there, and
        # the loop goes on with that structure (solve() reads st)
        nonlocal st
        bind = (sol.ratio >= REFINE_RATIO) & (parts < fine) if sol.ratio.size else np.zeros(len(parts), bool)
        if not bind.any():
            return False
        parts[bind] = fine
        st = cache.structure(qs, corridor.n_boxes, free_joints=corridor.free_joints, limit_parts=parts)
        return True

    alloc = optimise_durations(solve, T0, first.cost, time_weight=settings.time_weight,
                               min_time=settings.allocation == "min-time", max_resolves=settings.resolve_budget - 1,
                               t_floor=max(1e-2, 0.02 * float(np.max(T0))), j_floor=j_floor,
                               refine=refine if fine > 1 else None, min_time_share=MIN_TIME_SHARE,
                               stage_factor=MIN_TIME_STEP, start=_start(corridor, settings))
    return replace(alloc, resolves=alloc.resolves + 1, solve_time=alloc.solve_time + first.solve_time,
                   model_time=alloc.model_time + first.model_time, limit_parts=tuple(int(p) for p in parts))


def _start(corridor: Corridor, settings: TrajectorySettings) -> np.ndarray | None:
    """Where the allocation's iterations begin: with the 'fast' preset (a few solves, so the start matters), the
    whole path's trapezoid (allocation.path_trapezoid_times; map3 21.2 s after 4 solves, 24.7 s from T0); else
    T0, the per-segment trapezoid (None). The default from the whole-path start used 2-4 fewer solves on maps
    1-4 (boxes paths) but its final solve on a seeded RRT* path of map4 was left uncertified (inaccurate)."""
    if settings.qp.preset != "fast":
        return None
    return path_trapezoid_times(corridor.waypoints, settings.vmax, settings.amax)


@dataclass(frozen=True, eq=False)
class _Optimised:
    """What _solve_optimised hands back: the final trajectory (or None) and how it was reached."""

    traj: Trajectory | None
    status: str
    iterations: int
    solve_time: float
    model_time: float
    gap: float
    alloc: Allocation
    alloc_wall: float
    limits: str
    settings: TrajectorySettings
    notes: tuple[str, ...] = ()
    certificate: Certificate | None = None
    solver_status: str = ""
    instance: str = ""
    solved: _Solved | None = None  # the final solve (None: the allocation's own answer was kept)

    @property
    def infeasible(self) -> bool:
        """The formulation is certified infeasible: by the allocation's first solve (its status then names the
        allocation, not the back end's word) or by the final solve."""
        return str(self.alloc.status if not self.alloc.ok else self.status).lower() in INFEASIBLE


def _solve_optimised(corridor, relaxed, T0, settings: TrajectorySettings, world, robot, cache) -> _Optimised:
    """Allocate, then the final solve with the chosen back end at those durations (with the limits in the QP
    where the back end has cones; a uniform slow-down where it has not)."""
    t0 = time.perf_counter()
    alloc = _allocate(corridor, relaxed, T0, settings, world, robot, cache)
    alloc_wall = time.perf_counter() - t0
    if not alloc.ok:  # named as the allocation's own solve (not the chosen back end's)
        return _Optimised(None, f"the time allocation's Clarabel solve: {alloc.status}", 0, alloc.solve_time,
                          alloc.model_time, float("nan"), alloc, alloc_wall, "", settings)
    T = alloc.durations
    qs = settings.qp
    if BACKENDS[settings.solver].cones or qs.limits == "axis":
        limits = "cones in the QP (Euclidean norm, Bernstein hull)" if qs.limits == "norm" else \
            "per-axis bounds in the QP"
        final = replace(settings, qp=replace(qs, vmax=settings.vmax, amax=settings.amax))
        fine = [k for k in (alloc.limit_parts or ()) if k != qs.limit_parts]
        if fine:
            limits = limits[:-1] + f"; {max(fine)} sub-intervals on {len(fine)} of {len(T)} pieces, where they bind)"
    else:  # the allocation had the cones; this back end cannot, so its answer is slowed down where it must be
        limits = f"uniform slow-down ({settings.solver} has no cones)"
        final = replace(settings, qp=replace(qs, vmax=None, amax=None))
    notes = []
    solve_t, model_t = alloc.solve_time, alloc.model_time
    # The durations are strictly feasible. Clarabel gets the objective scaled by the allocation's cost (of
    # order 1 it solves to 1e-9 where one scaled by the largest weight, a short piece's T^-7, stalls near 1e-6:
    # measured on map1 and map3), then by the weights' geometric mean; a stalled solve gets 1 % more time.
    if BACKENDS[settings.solver].scaled:
        gmean = float(np.exp(np.mean(np.log(piece_weights(qs.cost_parts(), T)))))
        tries = [(1.0, alloc.solution.cost), (1.0, gmean), (1.01, alloc.solution.cost)]
    else:
        tries = [(1.0, None), (1.01, None)]
    best = None
    for factor, scale in tries:
        out = _solve(corridor, relaxed, T * factor, final, world, robot, cache, scale, alloc.limit_parts)
        solve_t, model_t = solve_t + out.solve_time, model_t + out.model_time
        if out.traj is not None and best is None:
            best = out
        if out.status == TrajectoryStatus.OPTIMAL:
            best = out
            break
        notes.append(f"{settings.solver} at the allocated durations x{factor:g}"
                     f"{'' if scale is None else f', objective scale {scale:.3g}'}: {out.status}")
    got = best if best is not None else out
    traj, status, iters, gap, cert, said = got.traj, got.status, got.iterations, got.gap, got.certificate, \
        got.solver_status
    inst, solved = got.instance, got

    if traj is None and settings.solver == "clarabel-direct":
        # the allocation's own last answer: its control points with the durations scaled by (1 + slack)
        # (1 + backoff) meet every constraint (corridor and continuity unchanged, limits strictly)
        st = cache.structure(final.qp, corridor.n_boxes, free_joints=corridor.free_joints,
                             limit_parts=alloc.limit_parts)
        num = corridor_numbers(st, corridor, T, world, robot)
        X = polish_equalities(st, num, alloc.solution.X)
        traj = Trajectory(T, X.reshape(corridor.n_boxes, qs.degree + 1, 3), "bernstein", num.piece_origin)
        status, iters, gap = "inaccurate", alloc.solution.iterations, alloc.solution.gap
        cert, said, inst, solved = None, alloc.solution.status, "", None
        notes.append("kept the allocation's last solution (tolerance 1e-6, not certified), time-scaled to the "
                     "limits")
    return _Optimised(traj, status, iters, solve_t, model_t, gap, alloc, alloc_wall, limits, final, tuple(notes),
                      cert, said, inst, solved)


def optimise(path: np.ndarray, world: World, robot: Robot = Robot(),
             settings: TrajectorySettings = TrajectorySettings(), *, head: int = 0, tail: int = 0,
             cache: ModelCache | None = None, durations=None) -> TrajectoryResult:
    """Minimum-derivative trajectory through a collision-free path (n, 3) m.

    head/tail: how many leading/trailing segments are start/goal escape legs (checked for the bare robot).
    cache: a ModelCache to reuse compiled QPs across calls (benchmarks, sweeps).
    durations: (N,) s, one per corridor piece, or a QPInstance (another run's, from its trajectory.json): solve
    the settings' QP once at exactly these durations (and the instance's per-piece limit sub-intervals)
    (allocation 'given': no allocation, no recovery, no scaling; the limits are measured, and enforced only where
    the QP has them; a curve over them is 'over limits', never 'optimal'), so that back ends are compared on one
    identical instance.
    """
    check_arg(world, World, "optimise(path, world)", "load_world('maps/map1.txt')")
    check_arg(robot, Robot, "optimise(robot=...)", "Robot(margin=0.25)")
    check_arg(settings, TrajectorySettings, "optimise(settings=...)", "TrajectorySettings(vmax=2.0)")
    settings = resolve_waypoints(settings)
    res = _optimise(path, world, robot, settings, head, tail, cache, durations)
    if not settings.bound_nodes:
        return res
    # the bound of the formulation that ran: recovery may have freed the waypoints (a weaker bound, no longer
    # through the repaired ends)
    return replace(res, bound=trajectory_bound(world, robot, res.settings, path, head, tail))


def resolve_waypoints(settings: TrajectorySettings) -> TrajectorySettings:
    """The settings with their waypoint mode decided (QPSettings.waypoints None): free inside the corridor's
    overlaps for the optimised and min-time allocations with a back end that keeps the corridor (maps 1-4: 2-9 %
    shorter flights, the escape legs' corners most), fixed for the scaled allocation (free waypoints made it slower
    to fly on map1 and its --refine-times 5 x dearer on map3), for back ends without inequalities and without a
    corridor. An explicit mode is kept."""
    qp = settings.qp
    if qp.waypoints is not None:
        return settings
    free = settings.allocation != "scaled" and BACKENDS[settings.solver].inequalities and qp.corridor != "none"
    return replace(settings, qp=replace(qp, waypoints="free" if free else "fixed"))


def trajectory_bound(world: World, robot: Robot, settings: TrajectorySettings, path, head: int = 0,
                     tail: int = 0) -> DurationBound:
    """The certified lower bound on the duration of a trajectory from path[0] to path[-1] (bound.py). Fixed
    waypoints: the free part from path[head] to path[-1 - tail] (the repaired ends) in the free space, the escape
    legs' polylines added (the trajectory passes through their points). Free waypoints with escape legs: the
    whole path from path[0] to path[-1] in the free space together with the escape legs' corridor boxes (every
    piece lies in its box, certified, and the full robot's boxes lie in the free space, so the curve lies in that
    union; the free part no longer passes through path[head] and path[-1 - tail])."""
    settings = resolve_waypoints(settings)
    P = np.asarray(path, float)
    n = len(P) - 1
    rest = settings.qp.ends >= 1
    if (head or tail) and settings.qp.waypoints != "fixed":
        corridor, relaxed = corridor_for_path(P, world, robot, head, tail, settings.corridor_grow,
                                              settings.qp.corridor, settings.max_piece, settings.max_pieces)
        return duration_bound(world, robot, P[0], P[n], 0.0, settings.vmax, settings.amax, rest,
                              settings.bound_nodes, extra=(corridor.lo[relaxed], corridor.hi[relaxed]))
    legs = float(np.linalg.norm(np.diff(P[:head + 1], axis=0), axis=1).sum()
                 + np.linalg.norm(np.diff(P[n - tail:], axis=0), axis=1).sum())
    return duration_bound(world, robot, P[head], P[n - tail], legs, settings.vmax, settings.amax, rest,
                          settings.bound_nodes)


def _optimise(path, world: World, robot: Robot, settings: TrajectorySettings, head: int, tail: int,
              cache: ModelCache | None, durations) -> TrajectoryResult:
    """optimise() without the duration bound."""
    mode = check_settings(settings)
    if durations is not None and not BACKENDS[settings.solver].qp:
        raise ConfigError("given durations re-solve the QP at them; quintic solves no QP")
    cache = cache or ModelCache()
    corridor, relaxed = corridor_for_path(path, world, robot, head, tail, settings.corridor_grow,
                                          settings.qp.corridor, settings.max_piece, settings.max_pieces)
    if durations is not None:
        return _at_durations(corridor, relaxed, durations, settings, world, robot, cache)
    T = trapezoid_times(corridor.waypoints, settings.vmax, settings.amax)
    # no piece gets less than min_time_ratio of the longest: the snap weights T^(1-2r) then span a few
    # orders of magnitude, not twenty (tiny corridor pieces at corners otherwise get ~0.05 s)
    T = np.maximum(T, settings.min_time_ratio * T.max())
    attempts = []
    current = settings
    total_solve = total_model = alloc_wall = 0.0
    resolves = 0
    limits = "uniform scaling" if settings.scale_to_limits else "none"
    if mode == "scaled" and settings.qp.has_limits:
        limits = ("per-axis bounds in the QP" if settings.qp.limits == "axis" else "cones in the QP") + \
            (", then uniform scaling" if settings.scale_to_limits else "")
    formulations = [("", lambda c, m, t, s: (c, m, t, s))]
    if settings.recover and BACKENDS[settings.solver].qp:
        formulations += _recovery_steps(settings.qp)
    traj, status, iters, gap, cert, said, inst = None, "not run", 0, float("nan"), None, "", ""
    solved = None
    for k, (label, step) in enumerate(formulations):
        if k:
            attempts.append(f"{current.solver}: {status}; retry: {label}")
        corridor, relaxed, T, current = step(corridor, relaxed, T, current)
        if mode == "scaled":
            o = _solve(corridor, relaxed, T, current, world, robot, cache)
            traj, status, iters, solve_t, model_t, gap = o.traj, o.status, o.iterations, o.solve_time, \
                o.model_time, o.gap
            cert, said, inst, solved = o.certificate, o.solver_status, o.instance, o
            resolves += 1
            infeasible = str(status).lower() in INFEASIBLE
        else:
            o = _solve_optimised(corridor, relaxed, T, current, world, robot, cache)
            traj, status, iters, solve_t, model_t, gap, limits = (o.traj, o.status, o.iterations, o.solve_time,
                                                                  o.model_time, o.gap, o.limits)
            cert, said, inst, solved = o.certificate, o.solver_status, o.instance, o.solved
            infeasible = o.infeasible
            resolves += o.alloc.resolves + 1 + len(o.notes)
            alloc_wall += o.alloc_wall
            if o.alloc.ok:
                attempts.append(f"time allocation: {o.alloc.status}, {o.alloc.resolves} re-solves, "
                                f"slack left {o.alloc.slack:.1e}")
            attempts += o.notes
            if traj is not None:
                current = o.settings
        total_solve += solve_t
        total_model += model_t
        # only a certified infeasibility is a reason to change the formulation; an iteration or time limit,
        # a numerical failure or an inaccurate answer is reported as it is
        if traj is not None or not infeasible:
            break
    if traj is None:
        attempts.append(f"{current.solver}: {status}")
        return TrajectoryResult("failed: " + status, None, corridor, settings.solver, current, float("nan"),
                                total_model, total_solve, iters, float("nan"), False, float("nan"), float("nan"),
                                np.zeros(0), 1.0, tuple(attempts), mode, resolves, alloc_wall, gap, limits, cert,
                                said, inst)
    if mode == "scaled" and settings.refine_times and BACKENDS[settings.solver].qp:
        o = _retimed(traj, corridor, relaxed, solved.durations, current, world, robot, cache)
        total_solve, total_model, resolves = total_solve + o.solve_time, total_model + o.model_time, resolves + 1
        was, now = _flown(traj, settings), (_flown(o.traj, settings) if o.traj is not None else float("nan"))
        if o.status in (status, TrajectoryStatus.OPTIMAL) and now < was:
            attempts.append(f"refined times: each piece's from its own limits, {was:.3f} -> {now:.3f} s")
            traj, status, iters, gap, cert, said, inst, solved = o.traj, o.status, o.iterations, o.gap, \
                o.certificate, o.solver_status, o.instance, o
        else:
            attempts.append(f"refined times: not kept ({o.status}, {now:.3f} s against {was:.3f} s)")
    if cert is not None and not cert.certified:
        attempts.append(f"{current.solver} said {said}; {cert.why()}")
    factor = 1.0
    if mode == "scaled":
        if settings.scale_to_limits:
            traj, factor = scale_to_limits(traj, settings.vmax, settings.amax)
    else:  # the limits were constraints: slow down only where a back end without them overshot (or round-off)
        traj, factor = slow_down_to_limits(traj, settings.vmax, settings.amax)
        if factor > 1.0 + 1e-3 and "slow-down" not in limits:
            limits += f", then a uniform slow-down x{factor:.4f}"
    vr, ar, _ = limits_ratio(traj, settings.vmax, settings.amax, 400)
    status = _over_limits(status, vr, ar, settings, attempts)
    viol, collides = _metrics(traj, corridor, relaxed, world, robot, settings.check_samples)
    k = current.qp.continuity if BACKENDS[settings.solver].qp else 1
    result = TrajectoryResult(
        status=status, trajectory=traj, corridor=corridor,
        solver=settings.solver, settings=current, cost=trajectory_cost(traj, current.qp),
        model_time=total_model, solve_time=total_solve, iterations=iters, max_violation_mm=viol,
        collides=collides, max_speed=vr * settings.vmax, max_acceleration=ar * settings.amax,
        continuity=traj.continuity_residuals(k), time_factor=factor, attempts=tuple(attempts), allocation=mode,
        resolves=resolves, allocation_time=alloc_wall, duality_gap=gap, limits=limits, certificate=cert,
        solver_status=said, instance=inst, qp_instance=_record(solved, current))
    return result


def _record(solved: _Solved | None, settings: TrajectorySettings) -> QPInstance | None:
    """The QP instance of a final solve (None for quintic, which solves no QP, or when no solve gave it)."""
    if solved is None or not solved.instance or solved.durations is None or not BACKENDS[settings.solver].qp:
        return None
    return QPInstance(settings, solved.durations, solved.limit_parts, solved.instance)


def _over_limits(status: str, vr: float, ar: float, settings: TrajectorySettings, attempts: list) -> str:
    """'over limits' for a curve whose dense samples exceed vmax or amax (ratios vr, ar; a relative 1e-6 for
    round-off), which is never 'optimal', whatever its QP's certificate; else the status as it was."""
    if max(vr, ar) <= 1.0 + 1e-6:
        return status
    if status not in TrajectoryStatus.SUCCESS:  # already a failure: it keeps its own name, with the note
        attempts.append(f"{status} and over the limits at dense samples: speed {vr * settings.vmax:.4f} m/s, "
                        f"acceleration {ar * settings.amax:.4f} m/s^2")
        return status
    attempts.append(f"{status}, but over the limits at dense samples: speed {vr * settings.vmax:.4f} m/s "
                    f"(vmax {settings.vmax:g}), acceleration {ar * settings.amax:.4f} m/s^2 (amax {settings.amax:g})")
    return "over limits"


def _at_durations(corridor, relaxed, durations, settings: TrajectorySettings, world, robot, cache
                  ) -> TrajectoryResult:
    """One certified solve of the settings' QP at the given piece durations (s), or at a QPInstance's."""
    given = durations if isinstance(durations, QPInstance) else None
    parts = given.limit_parts if given is not None else None
    T = np.asarray(given.durations if given is not None else durations, float).reshape(-1)
    if len(T) != corridor.n_boxes or not np.all(np.isfinite(T)) or np.any(T <= 0):
        raise ConfigError(f"given durations: {len(T)} values for a corridor of {corridor.n_boxes} pieces (the "
                          "same path and corridor settings give the same pieces); each finite and > 0 s")
    if parts is not None and len(parts) != len(T):
        raise ConfigError(f"given limit sub-intervals: {len(parts)} for {len(T)} pieces")
    o = _solve(corridor, relaxed, T, settings, world, robot, cache, limit_parts=parts)
    if BACKENDS[settings.solver].scaled and o.certificate is not None and not o.certificate.certified \
            and o.certificate.objective > 0:
        # Clarabel wants the objective of order 1: again with it divided by the first answer's cost (the
        # allocation's final solve does the same with the cost it knows)
        again = _solve(corridor, relaxed, T, settings, world, robot, cache, o.certificate.objective, parts)
        o = replace(again, solve_time=again.solve_time + o.solve_time, model_time=again.model_time + o.model_time,
                    iterations=again.iterations + o.iterations)
    limits = ("cones in the QP" if settings.qp.limits == "norm" else "per-axis bounds in the QP") \
        if settings.qp.has_limits else "none (measured only)"
    attempts = [f"one solve at the given durations ({T.sum():.4f} s in all)"]
    if given is not None:
        attempts[0] = f"one solve of the given instance {given.key} ({T.sum():.4f} s in all)"
        if o.instance != given.key:
            attempts.append(f"this is not the given instance: key {o.instance} against its {given.key} (the path, "
                            "the corridor or the QP settings differ from the run's)")
    if o.certificate is not None and not o.certificate.certified:
        attempts.append(f"{settings.solver} said {o.solver_status}; {o.certificate.why()}")
    if o.traj is None:
        return TrajectoryResult("failed: " + o.status, None, corridor, settings.solver, settings, float("nan"),
                                o.model_time, o.solve_time, o.iterations, float("nan"), False, float("nan"),
                                float("nan"), np.zeros(0), 1.0, tuple(attempts), "given", 1, 0.0, o.gap, limits,
                                o.certificate, o.solver_status, o.instance)
    traj = o.traj
    vr, ar, _ = limits_ratio(traj, settings.vmax, settings.amax, 400)
    status = _over_limits(o.status, vr, ar, settings, attempts)
    viol, collides = _metrics(traj, corridor, relaxed, world, robot, settings.check_samples)
    return TrajectoryResult(
        status=status, trajectory=traj, corridor=corridor, solver=settings.solver, settings=settings,
        cost=trajectory_cost(traj, settings.qp), model_time=o.model_time, solve_time=o.solve_time,
        iterations=o.iterations, max_violation_mm=viol, collides=collides, max_speed=vr * settings.vmax,
        max_acceleration=ar * settings.amax, continuity=traj.continuity_residuals(settings.qp.continuity),
        time_factor=1.0, attempts=tuple(attempts), allocation="given", resolves=1, allocation_time=0.0,
        duality_gap=o.gap, limits=limits, certificate=o.certificate, solver_status=o.solver_status,
        instance=o.instance, qp_instance=_record(o, settings))


def instance_key(corridor: Corridor, T: np.ndarray, settings: TrajectorySettings, limit_parts=None) -> str:
    """A short key of one QP instance: formulation, corridor boxes, waypoints and durations (to 1e-9), so that
    rows solved on the same instance can be matched (the database's trajectories.instance). limit_parts (N,):
    per-piece limit sub-intervals where they differ from the settings' own (limit_refine)."""
    import hashlib

    qp = settings.qp
    own = limit_parts is None or not qp.has_limits or all(int(k) == qp.limit_parts for k in limit_parts)
    parts = [repr((qp.degree, qp.minimize, qp.continuity, qp.corridor, qp.waypoints, qp.limits, qp.vmax, qp.amax)
                  + ((qp.costs,) if qp.costs and qp.costs != QPSettings().objective else ())
                  + ((qp.limit_parts,) if qp.limit_parts != 1 else ())
                  + (() if own else (tuple(int(k) for k in limit_parts),))),
             np.round(corridor.lo, 9).tobytes(), np.round(corridor.hi, 9).tobytes(),
             np.round(corridor.waypoints, 9).tobytes(), np.round(np.asarray(T, float), 9).tobytes()]
    h = hashlib.sha1()
    for p in parts:
        h.update(p if isinstance(p, bytes) else p.encode())
    return h.hexdigest()[:16]


__all__ = ["TrajectoryResult", "TrajectorySettings", "corridor_for_path", "dense_times", "optimise",
           "trajectory_cost"]
