"""`se3`: Lee, Leok and McClamroch's geometric controller (force and moments in one loop, then the same mixer),
compiled with numba; its gains type SE3Gains."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..._aot import kernel
from ...schema import load
from ...world.obb import quat_to_rot
from ..vehicle import P_A, P_FMAX, P_G, P_J, P_KM, P_MASS
from .common import (
    C_T,
    C_TAU,
    G_SE3,
    N_GAINS,
    attitude_target,
    clip,
)
from .schema import SE3File

NAME = "se3"
LOOPS = ("position",)  # one loop: force and moments together
SECTIONS = ("se3",)
DEFAULT_GAINS = {"tello": "se3-tello", "course-starter": "se3-tello"}
Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class SE3Gains:
    """se3's gains: kx (1/s^2) and kv (1/s) times the mass give the force, kr (1/s^2) and kw (1/s) times the
    inertia the moments; rate_position (Hz) is its one loop's rate."""

    name: str
    kx: Vec3
    kv: Vec3
    kr: Vec3
    kw: Vec3
    rate_position: float  # Hz (its default and range: schema.SE3File)
    vehicles: tuple[str, ...] = ()  # tuned for these vehicles (empty: any)
    controller: str = NAME

    @property
    def rates(self) -> dict[str, float]:
        """Loop rates (Hz) by [rates] key."""
        return {"position": self.rate_position}

    def packed(self) -> np.ndarray:
        """The array the compiled loop reads (common.G_SE3 onwards)."""
        g = np.zeros(N_GAINS)
        g[G_SE3:G_SE3 + 12] = (*self.kx, *self.kv, *self.kr, *self.kw)
        return g


def parse(d: dict, path: Path) -> SE3Gains:
    """SE3Gains from a gains file, loaded through its schema (controllers/schema.py: SE3File)."""
    f = load(SE3File, d, str(path))
    s = f.se3
    return SE3Gains(name=f.name or path.stem, kx=s.kx, kv=s.kv, kr=s.kr, kw=s.kw, rate_position=f.rates.position,
                    vehicles=f.tuned_for)


@kernel()
def se3_control(x, ref, G, C, P, R, qd):
    """Lee et al. geometric controller: collective thrust and normalised torques into C."""
    m, g = P[P_MASS], P[P_G]
    quat_to_rot(x[6], x[7], x[8], x[9], R)
    F = np.empty(3)
    for k in range(3):
        F[k] = m * (-G[G_SE3 + k] * (x[k] - ref[k]) - G[G_SE3 + 3 + k] * (x[3 + k] - ref[3 + k]) + ref[6 + k])
    F[2] += m * g
    thrust = F[0] * R[0, 2] + F[1] * R[1, 2] + F[2] * R[2, 2]
    C[C_T] = clip(thrust / (4.0 * P[P_FMAX]), 0.0, 1.0)
    attitude_target(F[0], F[1], F[2], qd)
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
        C[C_TAU + k] = clip(Mom[k] / unit[k], -1.0, 1.0)


def step(k, x, ref, G, C, P, dt, div, R, qd):
    """One simulation step k of se3 (controllers.STEP_SIGNATURE): force and moments on the steps its one loop's
    rate divides (div[0])."""
    if k % div[0] == 0:
        se3_control(x, ref, G, C, P, R, qd)
