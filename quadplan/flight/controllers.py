"""Controllers by name, compiled with numba: `px4-pid` (the founding report's PX4-style cascade) and `se3`
(Lee, Leok and McClamroch's geometric controller). Gains come from TOML files (presets/ or a path).

px4-pid, per control tick:
  position PID (pos rate)  : v_sp = v_ff + PID(p_ref - p), clipped to +-out_max per axis
  velocity PID (pos rate)  : a_sp = a_ff + PID(v_sp - v), clipped, integrators with anti-windup
  thrust vector            : F = m (a_sp + g z), tilt limited; collective thrust = F . body z
  attitude P (att rate)    : rate_sp = 2 sign(qe.w) qe.xyz * kp, qe = q^-1 q_des (yaw 0), clipped to max_rate
  rate PID (rate rate)     : normalised torque = PID(rate error) ("normalized", the course's), or
                             J * PID + w x J w divided by the torque unit ("acceleration"); clipped to max_act
  mixer                    : u_i = T + MX_i tx + MY_i ty + MZ_i tz, clipped to [0, 1]
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np

from .._kernel_cache import register as _register_kernel_cache
from ..errors import FlightError
from .dynamics import MIX, quat_to_rot
from .vehicle import P_A, P_FMAX, P_G, P_J, P_KM, P_MASS, P_QUAD, P_WMAX, _read_toml, preset_path

_register_kernel_cache()  # compiled kernels go to the user cache, keyed by content (see _kernel_cache)

CONTROLLERS = ("px4-pid", "se3")
DEFAULT_GAINS = {("px4-pid", "tello"): "tello-gains", ("px4-pid", "course-starter"): "report-gains",
                 ("se3", "tello"): "se3-tello", ("se3", "course-starter"): "se3-tello"}

# gains array layout
G_PKP, G_PKI, G_PKD, G_POUT = 0, 3, 6, 9
G_VKP, G_VKI, G_VKD, G_VOUT = 10, 13, 16, 19
G_AKP, G_AMAX, G_TILT = 20, 23, 24
G_RKP, G_RKI, G_RKD, G_RMAX, G_RMODE = 25, 28, 31, 34, 35
G_SE3 = 36  # kx(3) kv(3) kr(3) kw(3)
N_GAINS = 48
# controller state layout
C_PI, C_PE, C_VI, C_VE, C_RI, C_WP, C_FIRST, C_RSP, C_T, C_TAU, C_ASP = 0, 3, 6, 9, 12, 15, 18, 19, 22, 23, 26
N_STATE = 29


@dataclass(frozen=True)
class Gains:
    """Controller gains read from TOML; `array` is what the compiled loop reads; rates in Hz."""

    name: str
    controller: str
    array: np.ndarray = field(repr=False)
    rate_position: float = 100.0
    rate_attitude: float = 250.0
    rate_rate: float = 1000.0
    vehicle: str | None = None


def _is_number(v) -> bool:
    return not isinstance(v, bool) and isinstance(v, int | float) and math.isfinite(v)


def _vec(d: dict, key: str, path, n=3):
    try:
        v = d[key]
    except KeyError:
        raise FlightError(f"{path}: missing gain {key!r}") from None
    items = v if isinstance(v, list) else [v] * n
    if len(items) != n or not all(_is_number(x) for x in items):
        raise FlightError(f"{path}: gain {key!r} = {v!r}: must be {n} finite numbers (or one)")
    return np.array(items, dtype=float)


def _scalar(d: dict, key: str, default: float, path) -> float:
    """An optional numeric gain (a string, a boolean or a non-finite value is refused)."""
    v = d.get(key, default)
    if not _is_number(v):
        raise FlightError(f"{path}: {key} = {v!r}: must be a finite number")
    return float(v)


def load_gains(name_or_path: str, controller: str = "px4-pid") -> Gains:
    """Read a gains file; px4-pid needs [position] [velocity] [attitude] [rate], se3 needs [se3]."""
    if controller not in CONTROLLERS:
        raise FlightError(f"unknown controller {controller!r}; known controllers: {', '.join(CONTROLLERS)}")
    path = preset_path(name_or_path, "gains")
    d = _read_toml(path)
    g = np.zeros(N_GAINS)
    if controller == "px4-pid":
        for sec in ("position", "velocity", "attitude", "rate"):
            if sec not in d:
                raise FlightError(f"{path}: missing section [{sec}] (px4-pid gains)")
            if not isinstance(d[sec], dict):
                raise FlightError(f"{path}: [{sec}] must be a table of gains, got {d[sec]!r}")
        p, v, a, r = d["position"], d["velocity"], d["attitude"], d["rate"]
        g[G_PKP:G_PKP + 3], g[G_PKI:G_PKI + 3], g[G_PKD:G_PKD + 3] = (_vec(p, k, path) for k in ("kp", "ki", "kd"))
        g[G_POUT] = _scalar(p, "out_max", 10.0, path)
        g[G_VKP:G_VKP + 3], g[G_VKI:G_VKI + 3], g[G_VKD:G_VKD + 3] = (_vec(v, k, path) for k in ("kp", "ki", "kd"))
        g[G_VOUT] = _scalar(v, "out_max", 5.0, path)
        g[G_AKP:G_AKP + 3] = _vec(a, "kp", path)
        g[G_AMAX] = _scalar(a, "max_rate", 3.0, path)
        g[G_TILT] = math.radians(_scalar(a, "tilt_max_deg", 45.0, path))
        g[G_RKP:G_RKP + 3], g[G_RKI:G_RKI + 3], g[G_RKD:G_RKD + 3] = (_vec(r, k, path) for k in ("kp", "ki", "kd"))
        g[G_RMAX] = _scalar(r, "max_act", 1.0, path)
        mode = r.get("output", "normalized")
        if mode not in ("normalized", "acceleration"):
            raise FlightError(f"{path}: [rate] output must be 'normalized' or 'acceleration', got {mode!r}")
        g[G_RMODE] = 1.0 if mode == "acceleration" else 0.0
    else:
        if "se3" not in d:
            raise FlightError(f"{path}: missing section [se3] (se3 gains)")
        if not isinstance(d["se3"], dict):
            raise FlightError(f"{path}: [se3] must be a table of gains, got {d['se3']!r}")
        s = d["se3"]
        for j, k in enumerate(("kx", "kv", "kr", "kw")):
            g[G_SE3 + 3 * j:G_SE3 + 3 * j + 3] = _vec(s, k, path)
    rates = _rates(d.get("rates", {}), controller, path)
    return Gains(str(d.get("name", path.stem)), controller, g, *rates, d.get("vehicle"))


LOOPS = {"px4-pid": ("position", "attitude", "rate"), "se3": ("position",)}  # each controller's loop rates


def _rates(table: dict, controller: str, path) -> tuple[float, float, float]:
    """[rates] (Hz) of the controller's own loops, checked: px4-pid has position <= attitude <= rate loops;
    se3 computes force and moments in one loop, so it takes `position` only (its one loop's rate)."""
    if not isinstance(table, dict):
        raise FlightError(f"{path}: [rates] must be a table of loop rates in Hz")
    loops = LOOPS[controller]
    unknown = set(table) - set(loops)
    if unknown:
        raise FlightError(f"{path}: [rates] {sorted(unknown)}: {controller} has the loop(s) {', '.join(loops)} "
                          "(se3 computes force and moments in one loop at `position`)")
    out = []
    for key, default in zip(("position", "attitude", "rate"), (100.0, 250.0, 1000.0), strict=True):
        v = table.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int | float) or not (math.isfinite(v) and 0 < v <= 100_000):
            raise FlightError(f"{path}: [rates] {key} = {v!r}: must be a number of Hz in (0, 100000]")
        out.append(float(v))
    if controller == "px4-pid" and not out[0] <= out[1] <= out[2]:
        raise FlightError(f"{path}: [rates] position {out[0]:g} <= attitude {out[1]:g} <= rate {out[2]:g} Hz "
                          "must hold (an outer loop cannot run faster than the one inside it)")
    if controller == "se3":
        out[1] = out[2] = out[0]
    return out[0], out[1], out[2]


def loop_divisors(g: Gains, dt: float) -> tuple[int, int, int]:
    """Steps of dt between runs of the position, attitude and rate loops; every rate must be 1/(k dt) for a
    whole k >= 1 (a rate the step cannot honour is refused, not rounded)."""
    out = []
    for name, rate in (("position", g.rate_position), ("attitude", g.rate_attitude), ("rate", g.rate_rate)):
        k = 1.0 / (rate * dt)
        if round(k) < 1 or abs(k - round(k)) > 1e-6 * k:
            raise FlightError(f"gains {g.name}: the {name} loop at {rate:g} Hz is not the simulation rate "
                              f"{1 / dt:g} Hz divided by a whole number; change [rates] {name} or --dt")
        out.append(int(round(k)))
    return out[0], out[1], out[2]


@numba.njit(cache=True)
def _clip(v, lo, hi):
    return min(max(v, lo), hi)


@numba.njit(cache=True)
def _attitude_target(F0, F1, F2, qd):
    """Desired attitude quaternion qd (w x y z) with body z along F and yaw 0."""
    n = math.sqrt(F0 * F0 + F1 * F1 + F2 * F2)
    b3 = np.array([F0 / n, F1 / n, F2 / n])
    c = np.array([1.0, 0.0, 0.0])
    b2 = np.cross(b3, c)
    b2 /= np.linalg.norm(b2)
    b1 = np.cross(b2, b3)
    # rotation matrix M = [b1 b2 b3] (columns; M[i, j] = b_j[i]) -> quaternion (Shepperd's method)
    m00, m01, m02 = b1[0], b2[0], b3[0]
    m10, m11, m12 = b1[1], b2[1], b3[1]
    m20, m21, m22 = b1[2], b2[2], b3[2]
    tr = m00 + m11 + m22
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        qd[0] = 0.25 * s
        qd[1] = (m21 - m12) / s
        qd[2] = (m02 - m20) / s
        qd[3] = (m10 - m01) / s
    elif m00 > m11 and m00 > m22:
        s = math.sqrt(1.0 + m00 - m11 - m22) * 2
        qd[0] = (m21 - m12) / s
        qd[1] = 0.25 * s
        qd[2] = (m01 + m10) / s
        qd[3] = (m02 + m20) / s
    elif m11 > m22:
        s = math.sqrt(1.0 + m11 - m00 - m22) * 2
        qd[0] = (m02 - m20) / s
        qd[1] = (m01 + m10) / s
        qd[2] = 0.25 * s
        qd[3] = (m12 + m21) / s
    else:
        s = math.sqrt(1.0 + m22 - m00 - m11) * 2
        qd[0] = (m10 - m01) / s
        qd[1] = (m02 + m20) / s
        qd[2] = (m12 + m21) / s
        qd[3] = 0.25 * s


@numba.njit(cache=True)
def px4_outer(x, ref, G, C, P, dt, R, qd):
    """Position and velocity loops: set C's acceleration set-point, collective thrust and attitude target."""
    first = C[C_FIRST] == 0.0
    for k in range(3):
        e = ref[k] - x[k]
        C[C_PI + k] += e * dt
        d = 0.0 if first else (e - C[C_PE + k]) / dt
        C[C_PE + k] = e
        vsp = ref[3 + k] + G[G_PKP + k] * e + G[G_PKI + k] * C[C_PI + k] + G[G_PKD + k] * d
        vsp = _clip(vsp, -G[G_POUT], G[G_POUT])
        ev = vsp - x[3 + k]
        dv = 0.0 if first else (ev - C[C_VE + k]) / dt
        C[C_VE + k] = ev
        ipart = G[G_VKI + k] * C[C_VI + k]
        asp = ref[6 + k] + G[G_VKP + k] * ev + ipart + G[G_VKD + k] * dv
        if abs(asp) < G[G_VOUT] or asp * ev < 0:  # anti-windup: integrate only while not pushing a clip
            C[C_VI + k] += ev * dt
        C[C_ASP + k] = _clip(asp, -G[G_VOUT], G[G_VOUT])
    C[C_FIRST] = 1.0
    m, g = P[P_MASS], P[P_G]
    F0, F1, F2 = m * C[C_ASP], m * C[C_ASP + 1], m * (C[C_ASP + 2] + g)
    F2 = max(F2, 0.05 * m * g)
    h = math.sqrt(F0 * F0 + F1 * F1)
    hmax = F2 * math.tan(G[G_TILT])
    if h > hmax:  # tilt limit: keep the vertical part, shorten the horizontal
        F0 *= hmax / h
        F1 *= hmax / h
    quat_to_rot(x[6], x[7], x[8], x[9], R)
    thrust = F0 * R[0, 2] + F1 * R[1, 2] + F2 * R[2, 2]
    C[C_T] = _clip(thrust / (4.0 * P[P_FMAX]), 0.0, 1.0)
    _attitude_target(F0, F1, F2, qd)


@numba.njit(cache=True)
def px4_attitude(x, G, C, qd):
    """Attitude P loop: body-rate set-point from the quaternion error."""
    q0, q1, q2, q3 = x[6], -x[7], -x[8], -x[9]  # conjugate
    ew = q0 * qd[0] - q1 * qd[1] - q2 * qd[2] - q3 * qd[3]
    ex = q0 * qd[1] + q1 * qd[0] + q2 * qd[3] - q3 * qd[2]
    ey = q0 * qd[2] - q1 * qd[3] + q2 * qd[0] + q3 * qd[1]
    ez = q0 * qd[3] + q1 * qd[2] - q2 * qd[1] + q3 * qd[0]
    s = 1.0 if ew >= 0 else -1.0
    C[C_RSP] = _clip(2 * s * ex * G[G_AKP], -G[G_AMAX], G[G_AMAX])
    C[C_RSP + 1] = _clip(2 * s * ey * G[G_AKP + 1], -G[G_AMAX], G[G_AMAX])
    C[C_RSP + 2] = _clip(2 * s * ez * G[G_AKP + 2], -G[G_AMAX], G[G_AMAX])


@numba.njit(cache=True)
def px4_rate(x, G, C, P, dt):
    """Rate PID loop: normalised torques into C[C_TAU:C_TAU+3]."""
    a = P[P_A]
    unit = np.array([4 * a * P[P_FMAX], 4 * a * P[P_FMAX], 4 * P[P_KM] * P[P_FMAX]])
    w = np.array([x[10], x[11], x[12]])
    J = np.array([P[P_J], P[P_J + 1], P[P_J + 2]])
    gyro = np.cross(w, J * w)
    for k in range(3):
        e = C[C_RSP + k] - w[k]
        dw = (w[k] - C[C_WP + k]) / dt
        C[C_WP + k] = w[k]
        out = G[G_RKP + k] * e + G[G_RKI + k] * C[C_RI + k] - G[G_RKD + k] * dw
        if G[G_RMODE] > 0.5:
            out = (J[k] * out + gyro[k]) / unit[k]
        if abs(out) < G[G_RMAX] or out * e < 0:
            C[C_RI + k] += e * dt
        C[C_TAU + k] = _clip(out, -G[G_RMAX], G[G_RMAX])


@numba.njit(cache=True)
def se3_control(x, ref, G, C, P, R, qd):
    """Lee et al. geometric controller: collective thrust and normalised torques into C."""
    m, g = P[P_MASS], P[P_G]
    quat_to_rot(x[6], x[7], x[8], x[9], R)
    F = np.empty(3)
    for k in range(3):
        F[k] = m * (-G[G_SE3 + k] * (x[k] - ref[k]) - G[G_SE3 + 3 + k] * (x[3 + k] - ref[3 + k]) + ref[6 + k])
    F[2] += m * g
    thrust = F[0] * R[0, 2] + F[1] * R[1, 2] + F[2] * R[2, 2]
    C[C_T] = _clip(thrust / (4.0 * P[P_FMAX]), 0.0, 1.0)
    _attitude_target(F[0], F[1], F[2], qd)
    Rd = np.empty((3, 3))
    quat_to_rot(qd[0], qd[1], qd[2], qd[3], Rd)
    E = Rd.T @ R - R.T @ Rd
    eR = 0.5 * np.array([E[2, 1], E[0, 2], E[1, 0]])
    w = np.array([x[10], x[11], x[12]])
    J = np.array([P[P_J], P[P_J + 1], P[P_J + 2]])
    Mom = -G[G_SE3 + 6:G_SE3 + 9] * J * eR - G[G_SE3 + 9:G_SE3 + 12] * J * w + np.cross(w, J * w)
    a = P[P_A]
    unit = np.array([4 * a * P[P_FMAX], 4 * a * P[P_FMAX], 4 * P[P_KM] * P[P_FMAX]])
    for k in range(3):
        C[C_TAU + k] = _clip(Mom[k] / unit[k], -1.0, 1.0)


@numba.njit(cache=True)
def mix(C, P, rcmd):
    """Mixer: per-rotor thrust fractions u in [0, 1] -> rotor-state commands; returns 1 if any clipped."""
    sat = 0
    for i in range(4):
        u = C[C_T] + MIX[i, 1] * C[C_TAU] + MIX[i, 2] * C[C_TAU + 1] + MIX[i, 3] * C[C_TAU + 2]
        if u <= 0.0 or u >= 1.0:
            sat = 1
        u = _clip(u, 0.0, 1.0)
        rcmd[i] = P[P_WMAX] * math.sqrt(u) if P[P_QUAD] > 0.5 else u
    return sat
