"""optimise(): path -> corridor -> time allocation -> QP (any back end) -> scaled trajectory + metrics."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from ..errors import TrajectoryError
from ..world.geometry import ExactChecker, make_checker
from ..world.model import Robot, World
from .bernstein import difference_matrix, gram
from .corridor import Corridor, boundary_corridor, build_corridor
from .polynomial import Trajectory
from .qp import QPSettings, qp_numbers
from .quintic import quintic_trajectory
from .solvers import ModelCache, check_solver, solve_qp
from .timing import dense_times, limits_ratio, scale_to_limits, trapezoid_times


@dataclass(frozen=True)
class TrajectorySettings:
    """Everything the trajectory stage needs: the QP formulation, the back end, the limits (m/s, m/s^2),
    whether to put the limits into the QP too, time refinement, corridor growth (m), and the rate used for
    dense checks (samples per piece)."""

    qp: QPSettings = QPSettings()
    solver: str = "clarabel"
    vmax: float = 2.0
    amax: float = 2.0
    refine_times: bool = False
    scale_to_limits: bool = True
    corridor_grow: float = 2.0
    check_samples: int = 1000
    recover: bool = True
    max_piece: float = 3.0
    min_time_ratio: float = 0.2


@dataclass(frozen=True, eq=False)
class TrajectoryResult:
    """One trajectory optimisation. cost: integral of the squared r-th derivative (SI units); times in s;
    max_violation_mm: largest distance outside its corridor box over dense samples (mm); collides: a dense
    sample leaves free space; continuity: max jumps of derivatives 0..k at joints; attempts: recovery log."""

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

    @property
    def ok(self) -> bool:
        """True when a trajectory was produced."""
        return self.trajectory is not None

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
            "segments": self.corridor.n_boxes, "settings": {**asdict(s), "qp": asdict(s.qp)},
        }


def trajectory_cost(traj: Trajectory, r: int) -> float:
    """Exact integral over time of the squared r-th derivative, summed over axes (SI units)."""
    n = traj.degree
    if r > n:
        return 0.0
    # through the r-th derivative's control points: differences first, so large positions do not cancel
    d = np.einsum("ij,njd->nid", difference_matrix(n, r), traj.control_points())
    per = np.einsum("nid,ij,njd->n", d, gram(n - r), d)
    return float(np.sum(per * traj.durations ** (1.0 - 2 * r)))


def segment_checkers(world: World, robot: Robot) -> tuple[ExactChecker, ExactChecker]:
    """The margin checker and the bare one used on start/goal escape legs."""
    return make_checker(world, robot), make_checker(world, robot.bare(), bounds_shrink=0.0)


def corridor_for_path(path: np.ndarray, world: World, robot: Robot, head: int = 0, tail: int = 0,
                      grow: float = 2.0, mode: str = "bernstein", max_piece: float | None = 3.0
                      ) -> tuple[Corridor, np.ndarray]:
    """Corridor for a path whose first `head` and last `tail` segments are escape legs (bare robot).

    mode 'none' (no corridor, the report's formulation): one piece per path segment, its 'box' the free
    bounds. Returns the corridor and a boolean mask (N,) of relaxed (bare) pieces.
    """
    path = np.asarray(path, float).reshape(-1, 3)
    if len(path) < 2:
        raise TrajectoryError(f"a trajectory needs a path of at least 2 points, got {len(path)}")
    full, bare = segment_checkers(world, robot)
    parts, mask = [], []
    n_seg = len(path) - 1
    pieces = [(0, head, bare), (head, n_seg - tail, full), (n_seg - tail, n_seg, bare)]
    for a, b, chk in pieces:
        if b <= a:
            continue
        if mode == "none":
            c = boundary_corridor(path[a: b + 1], chk)
        else:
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


def _solve(corridor, relaxed, T, settings: TrajectorySettings, world, robot, cache):
    qs = settings.qp
    if settings.solver == "quintic":
        t0 = time.perf_counter()
        traj = quintic_trajectory(corridor.waypoints, T)
        return traj, "optimal", 0, time.perf_counter() - t0, 0.0
    free_lo, free_hi = world.bounds_lo + robot.inflation, world.bounds_hi - robot.inflation
    # kkt is the classic unconstrained optimum through *every* waypoint: with no corridor to hold them, free
    # inserted joints would leave the problem (near) singular, so it fixes them all
    free = (False,) * (corridor.n_boxes - 1) if settings.solver == "kkt" else corridor.free_joints
    st = cache.structure(qs, corridor.n_boxes, with_inequalities=settings.solver != "kkt", free_joints=free)
    num = qp_numbers(st, T, corridor.waypoints, corridor.lo, corridor.hi, free_lo, free_hi)
    out = solve_qp(settings.solver, st, num, cache)
    if out.X is None:
        return None, out.status, out.iterations, out.solve_time, out.model_time
    X = polish_equalities(st, num, out.X)
    traj = Trajectory(T, X.reshape(corridor.n_boxes, qs.degree + 1, 3), "bernstein")
    return traj, out.status, out.iterations, out.solve_time, out.model_time


def polish_equalities(st, num, X: np.ndarray) -> np.ndarray:
    """Project a solver's answer onto the equality constraints (least-norm correction), so waypoints and
    continuity hold to round-off whatever the solver's tolerance; the move is of the order of that tolerance."""
    import scipy.sparse.linalg as spla

    from .qp import standard_form

    _, A, _ = standard_form(st, num)
    R = num.B - A @ X
    AAt = (A @ A.T).tocsc()
    try:
        Y = spla.splu(AAt).solve(R)
    except RuntimeError:  # dependent rows: leave the answer as the solver gave it
        return X
    dX = A.T @ Y
    # accept only a small move that really lowers the residual (near-dependent rows can make it garbage)
    scale = max(1.0, float(np.abs(X).max()))
    if not np.all(np.isfinite(dX)) or np.abs(dX).max() > 1e-6 * scale:
        return X
    Xp = X + dX
    return Xp if np.abs(num.B - A @ Xp).max() < np.abs(R).max() else X


def refine_durations(corridor: Corridor, relaxed, T: np.ndarray, settings: TrajectorySettings, world, robot,
                     cache: ModelCache) -> np.ndarray:
    """Redistribute time among segments (total fixed) to lower the cost, with the closed-form kkt optimum
    as the inner solve (the final uniform scaling then sets the total)."""
    from scipy.optimize import minimize

    total = float(T.sum())
    inner = replace(settings, solver="kkt", qp=replace(settings.qp, waypoints="fixed"))
    r = settings.qp.minimize

    def J(z):
        Ti = np.exp(z) / np.exp(z).sum() * total
        traj, *_ = _solve(corridor, relaxed, Ti, inner, world, robot, cache)
        return np.inf if traj is None else trajectory_cost(traj, r)

    z0 = np.log(T / total)
    res = minimize(J, z0, method="L-BFGS-B", bounds=[(zi - 1.5, zi + 1.5) for zi in z0],
                   options={"maxiter": 30, "eps": 1e-4})
    z = res.x if np.isfinite(res.fun) and res.fun <= J(z0) else z0
    return np.exp(z) / np.exp(z).sum() * total


def optimise(path: np.ndarray, world: World, robot: Robot = Robot(),
             settings: TrajectorySettings = TrajectorySettings(), *, head: int = 0, tail: int = 0,
             cache: ModelCache | None = None) -> TrajectoryResult:
    """Minimum-derivative trajectory through a collision-free path (n, 3) m.

    head/tail: how many leading/trailing segments are start/goal escape legs (checked for the bare robot).
    cache: a ModelCache to reuse compiled QPs across calls (benchmarks, sweeps).
    """
    check_solver(settings.solver)
    if settings.vmax <= 0 or settings.amax <= 0:
        raise TrajectoryError(f"vmax {settings.vmax}, amax {settings.amax}: must be > 0")
    cache = cache or ModelCache()
    corridor, relaxed = corridor_for_path(path, world, robot, head, tail, settings.corridor_grow,
                                          settings.qp.corridor, settings.max_piece)
    T = trapezoid_times(corridor.waypoints, settings.vmax, settings.amax)
    # no piece gets less than min_time_ratio of the longest: the snap weights T^(1-2r) then span a few
    # orders of magnitude, not twenty (tiny corridor pieces at corners otherwise get ~0.05 s)
    T = np.maximum(T, settings.min_time_ratio * T.max())
    attempts = []
    if settings.refine_times and settings.solver != "quintic":
        T = refine_durations(corridor, relaxed, T, settings, world, robot, cache)
        attempts.append("refined segment times (total fixed) with the kkt optimum")
    current = settings
    traj, status, iters, solve_t, model_t = _solve(corridor, relaxed, T, current, world, robot, cache)
    total_solve, total_model = solve_t, model_t
    if traj is None and settings.recover:
        steps = []
        if current.qp.waypoints == "fixed" and current.qp.corridor != "none":
            steps.append(("free the waypoints inside the corridor overlaps",
                          lambda c, m, t, s: (c, m, t, replace(s, qp=replace(s.qp, waypoints="free")))))
        if current.qp.vmax is not None or current.qp.amax is not None:
            steps.append(("lengthen times x2", lambda c, m, t, s: (c, m, t * 2, s)))
        steps.append(("split every segment in two", lambda c, m, t, s: (*_split(c, m, t), s)))
        if current.qp.corridor == "bernstein":
            steps.append(("fall back to the sampled corridor (containment only at samples)",
                          lambda c, m, t, s: (c, m, t, replace(s, qp=replace(s.qp, corridor="sampled")))))
        for label, step in steps:
            attempts.append(f"{current.solver}: {status}; retry: {label}")
            corridor, relaxed, T, current = step(corridor, relaxed, T, current)
            traj, status, iters, solve_t, model_t = _solve(corridor, relaxed, T, current, world, robot, cache)
            total_solve += solve_t
            total_model += model_t
            if traj is not None:
                break
    if traj is None:
        attempts.append(f"{current.solver}: {status}")
        return TrajectoryResult("failed: " + status, None, corridor, settings.solver, current, float("nan"),
                                total_model, total_solve, iters, float("nan"), False, float("nan"), float("nan"),
                                np.zeros(0), 1.0, tuple(attempts))
    factor = 1.0
    if settings.scale_to_limits:
        traj, factor = scale_to_limits(traj, settings.vmax, settings.amax)
    vr, ar, _ = limits_ratio(traj, settings.vmax, settings.amax, 400)
    viol, collides = _metrics(traj, corridor, relaxed, world, robot, settings.check_samples)
    k = current.qp.continuity if settings.solver != "quintic" else 1
    result = TrajectoryResult(
        status=status, trajectory=traj, corridor=corridor,
        solver=settings.solver, settings=current, cost=trajectory_cost(traj, current.qp.minimize),
        model_time=total_model, solve_time=total_solve, iterations=iters, max_violation_mm=viol,
        collides=collides, max_speed=vr * settings.vmax, max_acceleration=ar * settings.amax,
        continuity=traj.continuity_residuals(k), time_factor=factor, attempts=tuple(attempts))
    return result


__all__ = ["TrajectoryResult", "TrajectorySettings", "corridor_for_path", "dense_times", "optimise",
           "trajectory_cost"]
