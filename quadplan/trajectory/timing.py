"""Time allocation: trapezoidal profile per segment, optional refinement, and the final uniform scaling."""

from __future__ import annotations

import numpy as np

from .bernstein import basis
from .polynomial import Trajectory


def trapezoid_times(waypoints: np.ndarray, vmax: float, amax: float) -> np.ndarray:
    """Duration (s) of each segment flown rest to rest with a trapezoidal speed profile (v_max m/s,
    a_max m/s^2): L / v + v / a when the segment is long enough to cruise, else 2 sqrt(L / a)."""
    L = np.linalg.norm(np.diff(np.asarray(waypoints, float), axis=0), axis=1)
    cruise = L >= vmax**2 / amax
    T = np.where(cruise, L / vmax + vmax / amax, 2.0 * np.sqrt(np.maximum(L, 1e-12) / amax))
    return np.maximum(T, 1e-3)


def limits_ratio(traj: Trajectory, vmax: float, amax: float, samples_per_segment: int = 200) -> tuple[float, float,
                                                                                                       float]:
    """(max speed / vmax, max |acceleration| / amax, uniform time factor that makes the tighter one exact), over
    samples_per_segment evenly spaced points of every piece (both ends included: the times dense_times gives)."""
    v = float(np.max(_peaks(traj, 1, samples_per_segment)))
    a = float(np.max(_peaks(traj, 2, samples_per_segment)))
    factor = max(v / vmax, np.sqrt(a / amax))
    return v / vmax, a / amax, float(factor)


def piece_ratios(traj: Trajectory, vmax: float, amax: float, samples_per_segment: int = 200) -> np.ndarray:
    """Per piece (N,), the uniform time factor that makes its own tighter limit exact: the largest of
    |v| / vmax and sqrt(|a| / amax) over samples_per_segment points of its own polynomial (both ends included)."""
    return np.maximum(_peaks(traj, 1, samples_per_segment) / vmax, np.sqrt(_peaks(traj, 2, samples_per_segment) / amax))


def _peaks(traj: Trajectory, k: int, samples_per_segment: int, chunk: int = 2_000_000) -> np.ndarray:
    """Per piece (N,), the largest norm of the k-th time derivative over samples_per_segment evenly spaced points
    of its normalised time (both ends included). One basis matrix for every piece (the samples sit at the same s
    in each), the pieces in chunks of about `chunk` sample values: linear in the pieces, no per-sample basis or
    gather (the trajectory stage's dense limit checks on a 600-piece corridor: 0.08 s against 0.78 s through
    Trajectory.evaluate)."""
    s = np.linspace(0.0, 1.0, samples_per_segment)
    c = traj.segment_derivative(k)
    m = c.shape[1] - 1
    B = basis(m, s) if traj.basis == "bernstein" else s[:, None] ** np.arange(m + 1)
    step = max(1, chunk // (3 * len(s)))
    out = np.concatenate([np.linalg.norm(np.einsum("sj,njd->nsd", B, c[i: i + step]), axis=2).max(axis=1)
                          for i in range(0, len(c), step)]) if len(c) else np.zeros(0)
    return out / traj.durations ** k


def dense_times(traj: Trajectory, per_segment: int) -> np.ndarray:
    """per_segment evenly spaced times in every segment, both ends included (s)."""
    s = np.linspace(0.0, 1.0, per_segment)
    b = traj.breaks
    return (b[:-1, None] + s[None, :] * traj.durations[:, None]).reshape(-1)


def scale_to_limits(traj: Trajectory, vmax: float, amax: float) -> tuple[Trajectory, float]:
    """Uniformly rescale time so the tighter of the speed / acceleration limits is met exactly.

    A uniform scaling keeps the geometric curve (and so corridor containment) and, for a minimum-derivative
    trajectory, its optimality for the scaled durations. Returns the trajectory and the factor used.
    """
    _, _, f = limits_ratio(traj, vmax, amax)
    # refine on a denser grid around the result (the maximum lies between samples)
    out = traj.scaled(f)
    _, _, f2 = limits_ratio(out, vmax, amax, 1000)
    return out.scaled(f2), f * f2


def slow_down_to_limits(traj: Trajectory, vmax: float, amax: float, tol: float = 1e-4,
                        samples_per_segment: int = 1000) -> tuple[Trajectory, float]:
    """Uniformly slow the trajectory down (never speed it up) so that both limits hold to tol at dense
    samples. Returns the trajectory and the factor (1.0 when it already met them)."""
    _, _, f = limits_ratio(traj, vmax, amax, samples_per_segment)
    if f <= 1.0 + tol:
        return traj, 1.0
    return traj.scaled(f), f
