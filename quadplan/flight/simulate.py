"""Closed-loop flight: fly(trajectory, vehicle, controller) -> FlightResult with metrics.

The loop (RK4 at 1 kHz by default, controller loops at their own rates) runs compiled; the reference is
sampled from the trajectory beforehand, then holds the last point (hover). The flight stops when the goal
is reached (after the trajectory's end, within the tolerances), at the timeout, or on divergence (NaN,
speed or spin over a limit). Collisions are checked afterwards at every step, exactly: the rotated robot
box's bounding box against the world first, then python-fcl's oriented-box test where that one touches.
"""

from __future__ import annotations

import math
import time
import typing
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Annotated

import numpy as np
from annotated_types import Ge, Le

from .._aot import kernel
from ..errors import FlightError
from ..schema import Parsed, PositiveFloat, Str, Strict, Validated, check_arg, finite, no_extra, setting
from ..status import FlightStatus
from ..tables import write_csv
from ..trajectory.polynomial import Trajectory
from ..world.fcl_scene import FclScene
from ..world.geometry import box_distances_capped
from ..world.model import Robot, World
from .controllers import (
    N_STATE,
    Gains,
    check_gains,
    controller_names,
    default_gains,
    load_gains,
    loop_divisors,
    mix,
    resolve_controller,
)
from .controllers import controller as registered_controller
from .dynamics import NX, hover_state, rk4_step, scratch
from .vehicle import Vehicle, load_vehicle

STATUS = {0: FlightStatus.GOAL_REACHED, 1: FlightStatus.TIMEOUT, 2: FlightStatus.DIVERGED}  # the loop's codes
_COLLISION = ("collided", "left_bounds", "bounds_excursion", "first_collision_step", "min_clearance",
              "clearance_queries")


@dataclass(frozen=True)
class FlightMetrics(Mapping):
    """A flight's numbers (SI). rmse (m, over the trajectory's duration) and rmse_xyz per axis, max_error and
    final_error (m), time_to_goal (s, None unless the goal was reached), flight_time (s), saturation_time (s),
    sim_speed (simulated s per wall s), control_effort (integral of the squared collective-thrust deviation
    from hover, N^2 s); with a world: collided (the bare robot box touched an obstacle or left the bounds),
    left_bounds, bounds_excursion (m), first_collision_step, min_clearance (m, python-fcl's exact minimum),
    clearance_queries. Read as attributes or by key (a Mapping, as the dict it replaces); without a world the
    collision keys are absent (`"collided" in m` is False)."""

    status: str
    rmse: float
    rmse_xyz: tuple[float, float, float]
    max_error: float
    final_error: float
    time_to_goal: float | None
    flight_time: float
    saturation_time: float
    sim_speed: float
    control_effort: float
    collided: bool | None = None
    left_bounds: bool | None = None
    bounds_excursion: float | None = None
    first_collision_step: int | None = None
    min_clearance: float | None = None
    clearance_queries: int | None = None

    def _names(self) -> list[str]:
        return [f.name for f in fields(self) if f.name not in _COLLISION or self.collided is not None]

    def __getitem__(self, key: str):
        if key not in self._names():
            raise KeyError(key)
        return getattr(self, key)

    def __iter__(self):
        return iter(self._names())

    def __len__(self) -> int:
        return len(self._names())
MAX_FLIGHT_BYTES = 4 * 2**30  # a flight's samples may take at most this much memory


@no_extra
@dataclass(frozen=True)
class FlightSettings(Validated):
    """The flight stage: vehicle (preset name or TOML file), controller (a registered one: `quadplan
    controllers`), gains (preset
    name or TOML file; None: the vehicle's default for the controller); dt (s) of the RK4 step (1e-5..0.05);
    hover_time: how long to hover after the trajectory at most (s); goal tolerances (m, m/s, rad/s);
    divergence limits (m/s, rad/s)."""

    vehicle: Str = setting("tello", help="vehicle preset name (tello, course-starter) or TOML file",
                           sweep="[flight] vehicles", column="vehicle")
    controller: Annotated[str, Parsed(resolve_controller)] = setting(
        "px4-pid", help="flight controller (`quadplan controllers`)", sweep="[flight] controllers",
        column="controller", names=controller_names)
    gains: Str | None = setting(None, help="gains preset name or TOML file (none: the vehicle's own for the "
                                "controller)")
    dt: Annotated[float, Strict, finite, Ge(1e-5), Le(0.05)] = setting(1e-3, unit="s", help="simulation step")
    hover_time: Annotated[float, Strict, finite, Ge(0), Le(600)] = setting(
        5.0, unit="s", help="how long to hover after the trajectory at most")
    goal_position: PositiveFloat = setting(0.05, unit="m", help="at rest at the goal: position tolerance")
    goal_speed: PositiveFloat = setting(0.05, unit="m/s", help="at rest at the goal: speed tolerance")
    goal_rate: PositiveFloat = setting(0.1, unit="rad/s", help="at rest at the goal: body-rate tolerance")
    max_speed: PositiveFloat = setting(30.0, unit="m/s", help="a faster flight has diverged (it stops)")
    max_rate: PositiveFloat = setting(60.0, unit="rad/s", help="a faster body rate has diverged (the flight stops)")


@dataclass(frozen=True, eq=False)
class FlightResult:
    """Time series t (n,), states (n, 17), reference (n, 9: p, v, a), rotor commands (n, 4) and metrics."""

    status: FlightStatus
    t: np.ndarray
    states: np.ndarray
    reference: np.ndarray
    commands: np.ndarray
    saturated: np.ndarray
    metrics: FlightMetrics | None = None
    vehicle: str = ""
    controller: str = ""
    gains: str = ""
    wall_time: float = 0.0

    def write_csv(self, path) -> None:
        """flight.csv: t, state (17), reference (9), rotor commands (4)."""
        names = (["t", "x", "y", "z", "vx", "vy", "vz", "qw", "qx", "qy", "qz", "wx", "wy", "wz",
                  "r1", "r2", "r3", "r4", "ref_x", "ref_y", "ref_z", "ref_vx", "ref_vy", "ref_vz", "ref_ax",
                  "ref_ay", "ref_az", "cmd1", "cmd2", "cmd3", "cmd4"])

        write_csv(path, names, np.hstack([self.t[:, None], self.states, self.reference, self.commands]))


@kernel()
def _run(x0, ref, P, G, step, dt, div, n_traj, goal, tol_p, tol_v, tol_w, vmax_div, wmax_div):
    n = ref.shape[0]
    states = np.empty((n, NX))
    cmds = np.empty((n, 4))
    sat = np.zeros(n, dtype=np.bool_)
    x = x0.copy()
    C = np.zeros(N_STATE)
    rcmd = np.full(4, x0[13])
    W, R = scratch()
    qd = np.array([1.0, 0.0, 0.0, 0.0])
    status = 1
    last = n - 1
    for k in range(n):
        states[k] = x
        step(k, x, ref[k], G, C, P, dt, div, R, qd)  # the controller's compiled step (controllers.STEP_SIGNATURE)
        sat[k] = mix(C, P, rcmd) == 1
        cmds[k] = rcmd
        # stop conditions
        sp = math.sqrt(x[3] ** 2 + x[4] ** 2 + x[5] ** 2)
        wn = math.sqrt(x[10] ** 2 + x[11] ** 2 + x[12] ** 2)
        if not (sp == sp) or sp > vmax_div or wn > wmax_div:
            status = 2
            last = k
            break
        if k >= n_traj:
            ep = math.sqrt((x[0] - goal[0]) ** 2 + (x[1] - goal[1]) ** 2 + (x[2] - goal[2]) ** 2)
            if ep < tol_p and sp < tol_v and wn < tol_w:
                status = 0
                last = k
                break
        rk4_step(x, rcmd, P, dt, W, R)
    return states[: last + 1], cmds[: last + 1], sat[: last + 1], status


def reference_samples(traj: Trajectory, dt: float, hover_time: float) -> tuple[np.ndarray, np.ndarray, int]:
    """Times (n,) s and reference (n, 9) (position, velocity, acceleration), trajectory then hover."""
    n_traj = int(math.floor(traj.duration / dt)) + 1
    n = n_traj + int(math.ceil(hover_time / dt))
    t = np.arange(n) * dt
    ref = np.zeros((n, 9))
    tt = np.minimum(t, traj.duration)
    ref[:, 0:3] = traj.evaluate(tt, 0)
    inside = t <= traj.duration
    ref[inside, 3:6] = traj.evaluate(tt[inside], 1)
    ref[inside, 6:9] = traj.evaluate(tt[inside], 2)
    return t, ref, n_traj


def fly(trajectory: Trajectory, vehicle: str | Vehicle | None = None, controller: str | None = None,
        gains: str | Gains | None = None, settings: FlightSettings = FlightSettings(), *,
        world: World | None = None, robot: Robot = Robot(), start=None) -> FlightResult:
    """Fly a trajectory from rest at its first point (or `start`, m): track, then hover at the end. vehicle,
    controller and gains given here take the place of the settings' own."""
    if not isinstance(trajectory, Trajectory):
        raise FlightError(f"fly takes a Trajectory (e.g. optimise(...).trajectory or Trajectory.load(path)); got "
                          f"{type(trajectory).__name__}")

    check_arg(settings, FlightSettings, "fly(settings=...)", "FlightSettings(dt=0.001)")
    if world is not None:
        check_arg(world, World, "fly(world=...)", "load_world('maps/map1.txt'), or None")
    check_arg(robot, Robot, "fly(robot=...)", "Robot(margin=0.25)")
    if start is not None:
        try:
            s0 = np.array(start, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise FlightError(f"start: 3 numbers x, y, z in m (got {start!r})") from None
        if s0.shape != (3,) or not np.all(np.isfinite(s0)):
            raise FlightError(f"start: 3 finite numbers x, y, z in m (got {s0.tolist()})")
    check_arg(vehicle, (str, Vehicle, type(None)), "fly(vehicle=...)", "'tello', a TOML file or a Vehicle")
    check_arg(controller, (str, type(None)), "fly(controller=...)", "'px4-pid' (quadplan controllers)")
    check_arg(gains, (str, *typing.get_args(Gains), type(None)), "fly(gains=...)", "'tello-gains', a TOML file or a "
              "gains object")
    names = {k: v for k, v in (("vehicle", vehicle), ("controller", controller), ("gains", gains))
             if isinstance(v, str)}
    if names:  # a name given here is checked as the settings' own would be (schema)
        settings = replace(settings, **names)
    vehicle = settings.vehicle if vehicle is None else vehicle
    controller = settings.controller
    gains = settings.gains if gains is None else gains
    veh = load_vehicle(vehicle) if isinstance(vehicle, str) else vehicle
    if gains is None:
        gains = default_gains(controller, veh.name)
        if gains is None:
            raise FlightError(f"no default gains for {controller} on {veh.name}; pass --gains FILE")
    g = load_gains(gains, controller) if isinstance(gains, str) else gains
    check_gains(g, controller, veh.name)
    div = np.array(loop_divisors(g, settings.dt), dtype=np.int64)
    steps = (trajectory.duration + settings.hover_time) / settings.dt
    need = steps * (NX + 9 + 4 + 1 + 1) * 8  # states, reference, commands, saturation flags, time (bytes)
    if need > MAX_FLIGHT_BYTES:
        raise FlightError(f"dt {settings.dt:g} s over a {trajectory.duration:.1f} s trajectory is {steps:.3g} steps "
                          f"and {need / 2**30:.1f} GiB of samples (limit {MAX_FLIGHT_BYTES / 2**30:.0f} GiB); "
                          "use a larger dt")
    t, ref, n_traj = reference_samples(trajectory, settings.dt, settings.hover_time)
    x0 = hover_state(veh, ref[0, :3] if start is None else np.asarray(start, float))
    P = veh.packed()
    step = registered_controller(controller).kernel()
    G = np.ascontiguousarray(g.packed(), dtype=float)
    _run(x0, ref[:2], P, G, step, settings.dt, div, 2, ref[1, :3], 0.0, 0.0, 0.0, 1e9, 1e9)  # load
    t0 = time.perf_counter()
    states, cmds, sat, status = _run(x0, ref, P, G, step, settings.dt, div, n_traj, ref[-1, :3],
                                     settings.goal_position, settings.goal_speed, settings.goal_rate,
                                     settings.max_speed, settings.max_rate)
    wall = time.perf_counter() - t0
    n = len(states)
    res = FlightResult(STATUS[int(status)], t[:n], states, ref[:n], cmds, sat, None, veh.name, controller,
                       g.name, wall)
    metrics = flight_metrics(res, n_traj, settings.dt, veh, world, robot)
    return FlightResult(res.status, res.t, res.states, res.reference, res.commands, res.saturated, metrics,
                        veh.name, controller, g.name, wall)


def flight_metrics(res: FlightResult, n_traj: int, dt: float, veh: Vehicle, world: World | None,
                   robot: Robot) -> FlightMetrics:
    """RMSE (m, overall and per axis, over the trajectory's duration), max and final error (m), time to goal
    (s), minimum clearance (m) and collision (robot box vs the world at every step), time saturated (s),
    control effort (integral of the squared collective-thrust deviation from hover, N^2 s)."""
    p = res.states[:, :3]
    err = p - res.reference[:, :3]
    m = min(n_traj, len(p))
    e = np.linalg.norm(err[:m], axis=1)
    thrust = veh.rotor_thrusts(res.states[:, 13:]).sum(axis=1)
    return FlightMetrics(
        status=res.status, rmse=float(np.sqrt(np.mean(e**2))),
        rmse_xyz=tuple(float(v) for v in np.sqrt(np.mean(err[:m] ** 2, axis=0))),
        max_error=float(e.max()), final_error=float(np.linalg.norm(err[-1])),
        time_to_goal=float(res.t[-1]) if res.status == FlightStatus.GOAL_REACHED else None,
        flight_time=float(res.t[-1]), saturation_time=float(res.saturated.sum() * dt),
        sim_speed=float(res.t[-1] / max(res.wall_time, 1e-9)),
        control_effort=float(np.sum((thrust - veh.mass * 9.81) ** 2) * dt),
        **(collision_metrics(res.states, world, robot) if world is not None else {}))


def collision_metrics(states: np.ndarray, world: World, robot: Robot) -> dict:
    """Exact collision of the bare robot box (at its attitude) at every step, and its exact minimum clearance.

    Each step's distance d_i (signed, python-fcl) is bracketed by compiled box distances: the robot box lies in
    its axis-aligned bounding box (half size |R| h), so d_i >= L_i = distance of that box; it contains the
    ball of radius min(h) about its centre, so d_i <= U_i = distance of the centre - min(h). FCL answers at
    the step of smallest U on a subsample first; then only steps whose L_i is below the best exact distance
    so far are given to FCL, in increasing L_i, stopping at the first L_i above it (branch and bound: the
    minimum is FCL's own, the work a few dozen queries). Every step with L_i <= 0 is checked for collision."""
    finite = np.all(np.isfinite(states[:, :10]), axis=1)
    if not np.all(finite):  # a diverged flight: the metrics of its finite part (the status says it diverged)
        states = states[: int(np.argmin(finite))] if finite[0] else states[:0]
    if len(states) == 0:
        return {"collided": False, "left_bounds": False, "bounds_excursion": 0.0, "first_collision_step": None,
                "min_clearance": math.nan, "clearance_queries": 0}
    q = states[:, 6:10]
    w, x, y, z = q.T
    R = np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
                  np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
                  np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], 1)
    h = np.asarray(robot.half_extents)
    reach = np.abs(R) @ h  # (n, 3): half size of each step's axis-aligned bounding box
    P = np.ascontiguousarray(states[:, :3])
    scene = FclScene(world, Robot(robot.half_extents, 0.0))
    exact = {}

    def d(i: int) -> float:
        if i not in exact:
            exact[i] = scene.clearance(states[i, :3], q[i])
        return exact[i]

    clear = math.inf
    if world.n_boxes:
        order = np.argsort(world.lo[:, 0], kind="stable")
        LO, HI = np.ascontiguousarray(world.lo[order]), np.ascontiguousarray(world.hi[order])
        sub = np.arange(0, len(P), max(1, len(P) // 2000))
        upper = box_distances_capped(P[sub], np.zeros((len(sub), 3)), LO, HI, np.inf) - h.min()
        j = int(sub[int(np.argmin(upper))])
        clear = d(j)  # an attained distance, <= the cap below
        cap = max(float(upper.min()), clear, 0.0) + 1e-9
        lower = box_distances_capped(P, np.ascontiguousarray(reach), LO, HI, cap)
        for i in np.argsort(lower, kind="stable"):
            if lower[i] >= clear:
                break
            clear = min(clear, d(int(i)))
        # a penetrating step (d < 0) has an overlapping bounding box (L = 0): all of them are evaluated here,
        # so the deepest penetration is among the exact values
        collided_steps = [int(i) for i in np.flatnonzero(lower <= 0.0) if d(int(i)) <= 0.0]
        clear = min(clear, *exact.values())
    else:
        collided_steps = []
    # leaving the map: the robot's centre further outside the bounds than its own half size (so the whole box
    # is out). map2's and map3's start and goal lie on the boundary: their box sticks half out by design and
    # tracking error there takes the centre a few cm outside, which is reported as bounds_excursion.
    out_axes = np.maximum(world.bounds_lo - states[:, :3], states[:, :3] - world.bounds_hi)
    inb = ~np.any(out_axes > h[None, :], axis=1)
    first = min(collided_steps) if collided_steps else None
    return {"collided": bool(collided_steps or not np.all(inb)), "left_bounds": bool(not np.all(inb)),
            "bounds_excursion": float(max(out_axes.max(axis=1).max(), 0.0)),
            "first_collision_step": first, "min_clearance": float(clear), "clearance_queries": len(exact)}


def warm_kernels() -> None:
    """Load (or compile, once per machine) every flight kernel for the types a flight passes: every registered
    controller's step, the loop, the collision metrics' box distances. The warm zygote calls this; a normal
    fly() needs no warming."""
    from ..world.geometry import box_distances_capped

    veh = load_vehicle("tello")
    P = veh.packed()
    x0 = hover_state(veh, np.zeros(3))
    ref = np.zeros((2, 9))
    for name in controller_names():
        preset = default_gains(name, veh.name)
        if preset is None:  # flown only with gains of its own: its step is compiled, the loop is the same
            registered_controller(name).kernel()
            continue
        g = load_gains(preset, name)
        div = np.ones(len(g.rates) or 1, dtype=np.int64)
        _run(x0, ref, P, np.ascontiguousarray(g.packed(), dtype=float), registered_controller(name).kernel(), 1e-3,
             div, 2, ref[1, :3], 0.0, 0.0, 0.0, 1e9, 1e9)
    box_distances_capped(np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3)), np.ones((1, 3)), 1.0)
