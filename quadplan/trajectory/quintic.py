"""The founding report's quintic-per-segment baseline (monomial basis, solved segment by segment)."""

from __future__ import annotations

import numpy as np

from .polynomial import Trajectory


def waypoint_velocities(waypoints: np.ndarray, durations: np.ndarray) -> np.ndarray:
    """Velocities (N+1, 3) m/s at the waypoints: zero at both ends, central differences inside."""
    w = np.asarray(waypoints, float)
    T = np.asarray(durations, float)
    v = np.zeros_like(w)
    if len(w) > 2:
        v[1:-1] = (w[2:] - w[:-2]) / (T[:-1] + T[1:])[:, None]
    return v


def quintic_trajectory(waypoints: np.ndarray, durations: np.ndarray) -> Trajectory:
    """One quintic per segment matching position, velocity (central differences) and zero acceleration at
    both of its ends; jerk jumps at the waypoints (as in the report)."""
    w = np.asarray(waypoints, float)
    T = np.asarray(durations, float)
    v = waypoint_velocities(w, T)
    N = len(T)
    coeffs = np.zeros((N, 6, 3))
    # on s in [0, 1]: q(0) = p0, q'(0) = v0 T, q''(0) = a0 T^2 (= 0), q(1) = p1, q'(1) = v1 T, q''(1) = 0
    M = np.array([[1, 0, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0], [0, 0, 2, 0, 0, 0],
                  [1, 1, 1, 1, 1, 1], [0, 1, 2, 3, 4, 5], [0, 0, 2, 6, 12, 20]], dtype=float)
    Minv = np.linalg.inv(M)
    for i in range(N):
        rhs = np.stack([w[i], v[i] * T[i], np.zeros(3), w[i + 1], v[i + 1] * T[i], np.zeros(3)])
        coeffs[i] = Minv @ rhs
    return Trajectory(T, coeffs, "monomial")
