"""Rigid-body quadrotor dynamics and fixed-step RK4, compiled with numba.

State x (17,): position p (3, m, world), velocity v (3, m/s, world), unit quaternion q (4, w x y z,
body -> world), body rates w (3, rad/s), rotor states r (4: rad/s for quadratic thrust, U for linear).
Rotor i sits at (X_i a, Y_i a) in the body frame (a = arm / sqrt 2) and spins with sign S_i:
    rotor 1 (-a, -a) +, rotor 2 (+a, +a) +, rotor 3 (-a, +a) -, rotor 4 (+a, -a) -
so the mixer u_i = T + MX_i tx + MY_i ty + MZ_i tz (the course's) gives tau = 4 f_max (a tx, a ty, km tz).
Forces: thrust f_i = kf r_i^2 (or f_max U_i) along body z, drag torque S_i (km/kf) f_i, gravity, optional
linear drag; gyroscopic term of the rotors; first-order motor lag towards the commanded rotor state.
"""

from __future__ import annotations

import numpy as np

from .._aot import kernel
from ..world.obb import quat_to_rot  # one kernel for body -> world rotations
from .vehicle import P_A, P_DRAG, P_FMAX, P_G, P_J, P_JR, P_K, P_KM, P_MASS, P_QUAD, P_TAU, P_WMAX

RX = np.array([-1.0, 1.0, -1.0, 1.0])
RY = np.array([-1.0, 1.0, 1.0, -1.0])
SPIN = np.array([1.0, 1.0, -1.0, -1.0])
MIX = np.array([[1.0, -1.0, 1.0, 1.0], [1.0, 1.0, -1.0, 1.0], [1.0, 1.0, 1.0, -1.0], [1.0, -1.0, -1.0, -1.0]])
NX = 17


@kernel()
def rotor_thrust(r, P):
    """Thrust (N) of one rotor in state r."""
    if P[P_QUAD] > 0.5:
        return P[P_K] * r * r
    return P[P_FMAX] * r


@kernel()
def derivative(x, rcmd, P, dx, R):
    """dx/dt (17,) for state x and commanded rotor states rcmd (4,)."""
    q0, q1, q2, q3 = x[6], x[7], x[8], x[9]
    wx, wy, wz = x[10], x[11], x[12]
    quat_to_rot(q0, q1, q2, q3, R)
    a = P[P_A]
    km = P[P_KM]
    ft = 0.0
    tx = 0.0
    ty = 0.0
    tz = 0.0
    hr = 0.0
    for i in range(4):
        f = rotor_thrust(x[13 + i], P)
        ft += f
        tx += RY[i] * a * f
        ty -= RX[i] * a * f
        tz += SPIN[i] * km * f
        hr += SPIN[i] * x[13 + i]
    m = P[P_MASS]
    for k in range(3):
        dx[k] = x[3 + k]
        dx[3 + k] = (R[k, 2] * ft - P[P_DRAG] * x[3 + k]) / m
    dx[5] -= P[P_G]
    # quaternion kinematics q_dot = 0.5 q (x) (0, w)
    dx[6] = 0.5 * (-q1 * wx - q2 * wy - q3 * wz)
    dx[7] = 0.5 * (q0 * wx + q2 * wz - q3 * wy)
    dx[8] = 0.5 * (q0 * wy - q1 * wz + q3 * wx)
    dx[9] = 0.5 * (q0 * wz + q1 * wy - q2 * wx)
    jx, jy, jz = P[P_J], P[P_J + 1], P[P_J + 2]
    jr = P[P_JR] * hr  # rotor angular momentum along body z (the rotors spin about -S_i z; sign folded in)
    # J w_dot = tau - w x (J w) - w x (0, 0, jr)
    dx[10] = (tx - (wy * jz * wz - wz * jy * wy) - wy * jr) / jx
    dx[11] = (ty - (wz * jx * wx - wx * jz * wz) + wx * jr) / jy
    dx[12] = (tz - (wx * jy * wy - wy * jx * wx)) / jz
    tau = P[P_TAU]
    for i in range(4):
        dx[13 + i] = (rcmd[i] - x[13 + i]) / tau if tau > 0 else 0.0


@kernel()
def rk4_step(x, rcmd, P, dt, W, R):
    """Advance x in place by one RK4 step of dt s with rotor commands held; renormalise the quaternion.
    W (5, 17) and R (3, 3) are scratch space (see scratch())."""
    k1, k2, k3, k4, tmp = W[0], W[1], W[2], W[3], W[4]
    if P[P_TAU] <= 0:  # no lag: the rotors take the command at once
        for i in range(4):
            x[13 + i] = rcmd[i]
    derivative(x, rcmd, P, k1, R)
    for j in range(NX):
        tmp[j] = x[j] + 0.5 * dt * k1[j]
    derivative(tmp, rcmd, P, k2, R)
    for j in range(NX):
        tmp[j] = x[j] + 0.5 * dt * k2[j]
    derivative(tmp, rcmd, P, k3, R)
    for j in range(NX):
        tmp[j] = x[j] + dt * k3[j]
    derivative(tmp, rcmd, P, k4, R)
    for j in range(NX):
        x[j] += dt / 6.0 * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j])
    n = np.sqrt(x[6] ** 2 + x[7] ** 2 + x[8] ** 2 + x[9] ** 2)
    for j in range(6, 10):
        x[j] /= n
    wmax = P[P_WMAX]
    for i in range(4):  # rotor-speed saturation
        x[13 + i] = min(max(x[13 + i], 0.0), wmax)


@kernel()
def scratch():
    """Scratch arrays for rk4_step: the four stages and a temporary state (5, 17), a rotation matrix."""
    return np.empty((5, NX)), np.empty((3, 3))


@kernel()
def simulate_open_loop(x0, commands, P, dt):
    """States (n+1, 17) from x0 under rotor commands (n, 4) held for dt each (for tests and baselines)."""
    n = commands.shape[0]
    out = np.empty((n + 1, NX))
    x = x0.copy()
    out[0] = x
    W, R = scratch()
    for k in range(n):
        rk4_step(x, commands[k], P, dt, W, R)
        out[k + 1] = x
    return out


def hover_state(vehicle, position) -> np.ndarray:
    """A state at rest at position (m), level, rotors at hover."""
    x = np.zeros(NX)
    x[:3] = position
    x[6] = 1.0
    x[13:] = vehicle.hover_rotor_state
    return x


def derivative_py(x, rcmd, P) -> np.ndarray:
    """dx/dt for one state (numpy in, numpy out): the same model for scipy's solve_ivp baseline."""
    dx = np.empty(NX)
    derivative(np.asarray(x, float), np.asarray(rcmd, float), P, dx, np.empty((3, 3)))
    return dx
