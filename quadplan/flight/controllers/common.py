"""What the controllers share: the packed gains and controller-state layouts the compiled loop reads, the
attitude target and the mixer kernels (the gains files' schema is controllers/schema.py)."""

from __future__ import annotations

import math

import numpy as np

from ..._aot import kernel
from ..dynamics import MIX
from ..vehicle import P_QUAD, P_WMAX

# packed gains layout (PX4Gains.packed / SE3Gains.packed write it, the kernels read it)
G_PKP, G_PKI, G_PKD, G_POUT = 0, 3, 6, 9
G_VKP, G_VKI, G_VKD, G_VOUT = 10, 13, 16, 19
G_AKP, G_AMAX, G_TILT = 20, 23, 24
G_RKP, G_RKI, G_RKD, G_RMAX, G_RMODE = 25, 28, 31, 34, 35
G_SE3 = 36  # kx(3) kv(3) kr(3) kw(3)
N_GAINS = 48
# controller state layout
C_PI, C_PE, C_VI, C_VE, C_RI, C_WP, C_FIRST, C_RSP, C_T, C_TAU, C_ASP = 0, 3, 6, 9, 12, 15, 18, 19, 22, 23, 26
N_STATE = 29

@kernel()
def clip(v, lo, hi):
    return min(max(v, lo), hi)


@kernel()
def attitude_target(F0, F1, F2, qd):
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


@kernel()
def mix(C, P, rcmd):
    """Mixer: per-rotor thrust fractions u in [0, 1] -> rotor-state commands; returns 1 if any clipped."""
    sat = 0
    for i in range(4):
        u = C[C_T] + MIX[i, 1] * C[C_TAU] + MIX[i, 2] * C[C_TAU + 1] + MIX[i, 3] * C[C_TAU + 2]
        if u <= 0.0 or u >= 1.0:
            sat = 1
        u = clip(u, 0.0, 1.0)
        rcmd[i] = P[P_WMAX] * math.sqrt(u) if P[P_QUAD] > 0.5 else u
    return sat
