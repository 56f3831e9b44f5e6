"""Simulation speed: simulated seconds per wall second at 1 kHz with the full cascade, per controller, against
a baseline of the same model and controller stepped with scipy's solve_ivp every 1 ms (how the course
simulator and rotorpy integrate), in the same run.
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


if __name__ == "__main__":
    main()
