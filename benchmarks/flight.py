"""Simulation speed: simulated seconds per wall second at 1 kHz with the full cascade, per controller, against
a baseline of the same model and controller stepped with scipy's solve_ivp every 1 ms (how the course
simulator and rotorpy integrate), in the same run. Then the whole fly() on map1's optimised trajectory beside
its compiled loop (the rest is the metrics: exact clearance by branch and bound against python-fcl at every
step as the baseline), and writing flight.csv with Arrow against numpy.savetxt.
Run: .venv/bin/python benchmarks/flight.py
"""

from __future__ import annotations

import time

import numpy as np
from scipy.integrate import solve_ivp

from quadplan.flight import fly, load_gains, load_vehicle
from quadplan.flight.controllers import N_STATE, mix, px4_attitude, px4_outer, px4_rate, se3_control
from quadplan.flight.dynamics import derivative_py, hover_state
from quadplan.flight.simulate import reference_samples
from quadplan.trajectory.quintic import quintic_trajectory


def test_trajectory():
    wp = np.array([[0, 0, 1.0], [4, 2, 2.0], [8, 0, 1.5], [4, -3, 1.0], [0, 0, 1.0]])
    return quintic_trajectory(wp, np.full(4, 4.0))


def baseline(traj, vehicle, controller, gains, seconds=1.0, dt=1e-3):
    """The same closed loop, with solve_ivp (RK45) over each 1 ms step instead of the compiled RK4."""
    g = load_gains(gains, controller)
    P = vehicle.packed()
    t, ref, _ = reference_samples(traj, dt, 0.0)
    x = hover_state(vehicle, ref[0, :3])
    C = np.zeros(N_STATE)
    R = np.empty((3, 3))
    qd = np.array([1.0, 0, 0, 0])
    rcmd = np.full(4, x[13])
    n = int(seconds / dt)
    t0 = time.perf_counter()
    for k in range(n):
        if controller == "px4-pid":
            if k % 10 == 0:
                px4_outer(x, ref[k], g.array, C, P, 10 * dt, R, qd)
            if k % 4 == 0:
                px4_attitude(x, g.array, C, qd)
            px4_rate(x, g.array, C, P, dt)
        else:
            se3_control(x, ref[k], g.array, C, P, R, qd)
        mix(C, P, rcmd)
        cmd = rcmd.copy()
        sol = solve_ivp(lambda _t, y, c=cmd: derivative_py(y, c, P), (0, dt), x, rtol=1e-6, atol=1e-9)
        x = sol.y[:, -1].copy()
        x[6:10] /= np.linalg.norm(x[6:10])
    return seconds / (time.perf_counter() - t0)


def main() -> None:
    traj = test_trajectory()
    veh = load_vehicle("tello")
    print(f"test trajectory: {traj.duration:.0f} s, 4 pieces; RK4 at 1 kHz; tello preset\n")
    print("| controller | quadplan (sim s / wall s) | solve_ivp baseline (sim s / wall s) | speed-up | RMSE (cm) |")
    print("|---|---:|---:|---:|---:|")
    for controller, gains in (("px4-pid", "tello-gains"), ("se3", "se3-tello")):
        fly(traj, veh, controller, gains)  # load the compiled code
        runs = [fly(traj, veh, controller, gains) for _ in range(3)]
        speed = max(r.metrics["sim_speed"] for r in runs)
        base = baseline(traj, veh, controller, gains)
        print(f"| {controller} | {speed:,.0f} x | {base:.2f} x | {speed / base:,.0f} | "
              f"{100 * runs[0].metrics['rmse']:.2f} |")
    whole_fly()


def whole_fly() -> None:
    import tempfile
    from pathlib import Path

    from quadplan import Robot, Scenario, run
    from quadplan.flight.simulate import collision_metrics
    from quadplan.world.fcl_scene import FclScene

    root = Path(__file__).resolve().parent.parent
    print("\n| map | flight (s) | steps | fly() wall (ms) | compiled loop (ms) | rest: metrics (ms) | exact clearance "
          "(ms, FCL queries) | dense FCL baseline (ms) | same minimum | flight.csv Arrow (ms) | numpy.savetxt (ms) |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|")
    for m in ("map1.txt", "map3.txt", "city.json"):
        res = run(Scenario(world=str(root / "maps" / m), seed=3, stages=("plan", "trajectory")))
        if not res.ok:
            continue
        tr, w = res.trajectory.trajectory, res.world
        fly(tr, "tello", "px4-pid", world=w, robot=Robot())
        t0 = time.perf_counter()
        f = fly(tr, "tello", "px4-pid", world=w, robot=Robot())
        whole = time.perf_counter() - t0
        t0 = time.perf_counter()
        cm = collision_metrics(f.states, w, Robot())
        bb = time.perf_counter() - t0
        scene = FclScene(w, Robot(Robot().half_extents, 0.0))
        t0 = time.perf_counter()
        dense = min(scene.clearance(s[:3], s[6:10]) for s in f.states)
        base = time.perf_counter() - t0
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            f.write_csv(Path(d) / "flight.csv")
            arrow = time.perf_counter() - t0
            data = np.hstack([f.t[:, None], f.states, f.reference, f.commands])
            t0 = time.perf_counter()
            np.savetxt(Path(d) / "b.csv", data, delimiter=",", fmt="%.8g")
            savetxt = time.perf_counter() - t0
        print(f"| {m} | {f.t[-1]:.1f} | {len(f.t)} | {1000 * whole:.0f} | {1000 * f.wall_time:.0f} | "
              f"{1000 * (whole - f.wall_time):.0f} | {1000 * bb:.1f} ({cm['clearance_queries']}) | {1000 * base:.0f} | "
              f"{cm['min_clearance'] == dense} | {1000 * arrow:.0f} | {1000 * savetxt:.0f} |")


if __name__ == "__main__":
    main()
