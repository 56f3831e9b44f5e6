"""`px4-pid`: the founding report's PX4-style cascade, compiled with numba; its gains type PX4Gains.

Per control tick:
  position PID (position rate): v_sp = v_ff + PID(p_ref - p), clipped to +-out_max per axis
  velocity PID (position rate): a_sp = a_ff + PID(v_sp - v), clipped, integrators with anti-windup
  thrust vector               : F = m (a_sp + g z), tilt limited; collective thrust = F . body z
  attitude P (attitude rate)  : rate_sp = 2 sign(qe.w) qe.xyz * kp, qe = q^-1 q_des (yaw 0), clipped to max_rate
  rate PID (rate rate)        : normalised torque = PID(rate error) ("normalized", the course's), or
                                J * PID + w x J w divided by the torque unit ("acceleration"); clipped to max_act
  mixer (common.mix)          : u_i = T + MX_i tx + MY_i ty + MZ_i tz, clipped to [0, 1]
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from ..._aot import kernel
from ...schema import load
from ...world.obb import quat_to_rot
from ..vehicle import P_A, P_FMAX, P_G, P_J, P_KM, P_MASS
from .common import (
    C_ASP,
    C_FIRST,
    C_PE,
    C_PI,
    C_RI,
    C_RSP,
    C_T,
    C_TAU,
    C_VE,
    C_VI,
    C_WP,
    G_AKP,
    G_AMAX,
    G_PKD,
    G_PKI,
    G_PKP,
    G_POUT,
    G_RKD,
    G_RKI,
    G_RKP,
    G_RMAX,
    G_RMODE,
    G_TILT,
    G_VKD,
    G_VKI,
    G_VKP,
    G_VOUT,
    N_GAINS,
    attitude_target,
    clip,
)
from .schema import PX4File

NAME = "px4-pid"
LOOPS = ("position", "attitude", "rate")  # its [rates] keys, outer to inner
SECTIONS = ("position", "velocity", "attitude", "rate")
DEFAULT_GAINS = {"tello": "tello-gains", "course-starter": "report-gains"}
Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class PX4Gains:
    """px4-pid's gains (SI: position gains in 1/s, velocity in 1/s^2, attitude kp in 1/s, rates in Hz, clips
    in m/s, m/s^2, rad/s, and the rate loop's output either normalised torque or angular acceleration)."""

    name: str
    position_kp: Vec3
    position_ki: Vec3
    position_kd: Vec3
    velocity_kp: Vec3
    velocity_ki: Vec3
    velocity_kd: Vec3
    attitude_kp: Vec3
    rate_kp: Vec3
    rate_ki: Vec3
    rate_kd: Vec3
    position_out_max: float  # m/s (every default and range: schema.PX4File)
    velocity_out_max: float  # m/s^2
    max_rate: float  # rad/s
    tilt_max_deg: float
    max_act: float
    output: Literal["normalized", "acceleration"]
    rate_position: float
    rate_attitude: float
    rate_rate: float
    vehicles: tuple[str, ...] = ()  # tuned for these vehicles (empty: any)
    controller: str = NAME

    @property
    def rates(self) -> dict[str, float]:
        """Loop rates (Hz) by [rates] key."""
        return {"position": self.rate_position, "attitude": self.rate_attitude, "rate": self.rate_rate}

    def packed(self) -> np.ndarray:
        """The array the compiled loop reads (common.G_* layout)."""
        g = np.zeros(N_GAINS)
        g[G_PKP:G_PKP + 3], g[G_PKI:G_PKI + 3], g[G_PKD:G_PKD + 3] = self.position_kp, self.position_ki, \
            self.position_kd
        g[G_POUT] = self.position_out_max
        g[G_VKP:G_VKP + 3], g[G_VKI:G_VKI + 3], g[G_VKD:G_VKD + 3] = self.velocity_kp, self.velocity_ki, \
            self.velocity_kd
        g[G_VOUT] = self.velocity_out_max
        g[G_AKP:G_AKP + 3] = self.attitude_kp
        g[G_AMAX] = self.max_rate
        g[G_TILT] = math.radians(self.tilt_max_deg)
        g[G_RKP:G_RKP + 3], g[G_RKI:G_RKI + 3], g[G_RKD:G_RKD + 3] = self.rate_kp, self.rate_ki, self.rate_kd
        g[G_RMAX] = self.max_act
        g[G_RMODE] = 1.0 if self.output == "acceleration" else 0.0
        return g


def parse(d: dict, path: Path) -> PX4Gains:
    """PX4Gains from a gains file, loaded through its schema (controllers/schema.py: PX4File), which holds every
    key's range and default once; a bad file is one ConfigError naming the file and the key."""
    f = load(PX4File, d, str(path))
    pos, vel, att, rate, hz = f.position, f.velocity, f.attitude, f.rate, f.rates
    return PX4Gains(
        name=f.name or path.stem, position_kp=pos.kp, position_ki=pos.ki, position_kd=pos.kd,
        velocity_kp=vel.kp, velocity_ki=vel.ki, velocity_kd=vel.kd, attitude_kp=att.kp, rate_kp=rate.kp,
        rate_ki=rate.ki, rate_kd=rate.kd, position_out_max=pos.out_max, velocity_out_max=vel.out_max,
        max_rate=att.max_rate, tilt_max_deg=att.tilt_max_deg, max_act=rate.max_act, output=rate.output,
        rate_position=hz.position, rate_attitude=hz.attitude, rate_rate=hz.rate, vehicles=f.tuned_for)


@kernel()
def px4_outer(x, ref, G, C, P, dt, R, qd):
    """Position and velocity loops: set C's acceleration set-point, collective thrust and attitude target."""
    first = C[C_FIRST] == 0.0
    for k in range(3):
        e = ref[k] - x[k]
        C[C_PI + k] += e * dt
        d = 0.0 if first else (e - C[C_PE + k]) / dt
        C[C_PE + k] = e
        vsp = ref[3 + k] + G[G_PKP + k] * e + G[G_PKI + k] * C[C_PI + k] + G[G_PKD + k] * d
        vsp = clip(vsp, -G[G_POUT], G[G_POUT])
        ev = vsp - x[3 + k]
        dv = 0.0 if first else (ev - C[C_VE + k]) / dt
        C[C_VE + k] = ev
        ipart = G[G_VKI + k] * C[C_VI + k]
        asp = ref[6 + k] + G[G_VKP + k] * ev + ipart + G[G_VKD + k] * dv
        if abs(asp) < G[G_VOUT] or asp * ev < 0:  # anti-windup: integrate only while not pushing a clip
            C[C_VI + k] += ev * dt
        C[C_ASP + k] = clip(asp, -G[G_VOUT], G[G_VOUT])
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
    C[C_T] = clip(thrust / (4.0 * P[P_FMAX]), 0.0, 1.0)
    attitude_target(F0, F1, F2, qd)


@kernel()
def px4_attitude(x, G, C, qd):
    """Attitude P loop: body-rate set-point from the quaternion error."""
    q0, q1, q2, q3 = x[6], -x[7], -x[8], -x[9]  # conjugate
    ew = q0 * qd[0] - q1 * qd[1] - q2 * qd[2] - q3 * qd[3]
    ex = q0 * qd[1] + q1 * qd[0] + q2 * qd[3] - q3 * qd[2]
    ey = q0 * qd[2] - q1 * qd[3] + q2 * qd[0] + q3 * qd[1]
    ez = q0 * qd[3] + q1 * qd[2] - q2 * qd[1] + q3 * qd[0]
    s = 1.0 if ew >= 0 else -1.0
    C[C_RSP] = clip(2 * s * ex * G[G_AKP], -G[G_AMAX], G[G_AMAX])
    C[C_RSP + 1] = clip(2 * s * ey * G[G_AKP + 1], -G[G_AMAX], G[G_AMAX])
    C[C_RSP + 2] = clip(2 * s * ez * G[G_AKP + 2], -G[G_AMAX], G[G_AMAX])


@kernel()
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
        C[C_TAU + k] = clip(out, -G[G_RMAX], G[G_RMAX])


def step(k, x, ref, G, C, P, dt, div, R, qd):
    """One simulation step k of px4-pid (controllers.STEP_SIGNATURE): the position, attitude and rate loops each
    on the steps their rate divides (div: steps of dt between runs, outer to inner)."""
    if k % div[0] == 0:
        px4_outer(x, ref, G, C, P, dt * div[0], R, qd)
    if k % div[1] == 0:
        px4_attitude(x, G, C, qd)
    if k % div[2] == 0:
        px4_rate(x, G, C, P, dt * div[2])
