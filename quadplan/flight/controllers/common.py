"""What the controllers share: the packed gains and controller-state layouts the compiled loop reads, the
gains-file readers (every key named with its file), the attitude target and the mixer kernels."""

from __future__ import annotations

import math

import numba
import numpy as np

from ..._kernel_cache import register as _register_kernel_cache
from ...errors import FlightError
from ..dynamics import MIX
from ..vehicle import P_QUAD, P_WMAX

_register_kernel_cache()  # compiled kernels go to the user cache, keyed by content (see _kernel_cache)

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

RATE_DEFAULTS = {"position": 100.0, "attitude": 250.0, "rate": 1000.0}  # Hz
HEADER = {"name", "vehicle", "vehicles", "rates"}  # top-level keys every gains file may have


def _is_number(v) -> bool:
    return not isinstance(v, bool) and isinstance(v, int | float) and math.isfinite(v)


def section(d: dict, name: str, keys: set[str], path, controller: str) -> dict:
    """The table [name] of a gains file, every key of it one of `keys` (a misspelt gain is refused, not
    ignored)."""
    if name not in d:
        raise FlightError(f"{path}: missing section [{name}] ({controller} gains)")
    t = d[name]
    if not isinstance(t, dict):
        raise FlightError(f"{path}: [{name}] must be a table of gains, got {t!r}")
    unknown = sorted(set(t) - keys)
    if unknown:
        raise FlightError(f"{path}: [{name}] {', '.join(unknown)}: not a {controller} gain; [{name}] takes "
                          f"{', '.join(sorted(keys))}")
    return t


def only_sections(d: dict, sections: tuple[str, ...], path, controller: str) -> None:
    """Refuse a top-level key or table that the controller does not read."""
    unknown = sorted(set(d) - HEADER - set(sections))
    if unknown:
        raise FlightError(f"{path}: {', '.join(unknown)}: not read by {controller}, whose gains file has "
                          f"{', '.join(f'[{s}]' for s in sections)}, [rates], name and vehicle(s)")


def vec(d: dict, key: str, path, n=3) -> tuple[float, ...]:
    """A gain of n finite numbers (one number stands for all n)."""
    try:
        v = d[key]
    except KeyError:
        raise FlightError(f"{path}: missing gain {key!r}") from None
    items = v if isinstance(v, list) else [v] * n
    if len(items) != n or not all(_is_number(x) for x in items):
        raise FlightError(f"{path}: gain {key!r} = {v!r}: must be {n} finite numbers (or one)")
    return tuple(float(x) for x in items)


def scalar(d: dict, key: str, default: float, path) -> float:
    """An optional numeric gain (a string, a boolean or a non-finite value is refused)."""
    v = d.get(key, default)
    if not _is_number(v):
        raise FlightError(f"{path}: {key} = {v!r}: must be a finite number")
    return float(v)


def rates(table, loops: tuple[str, ...], controller: str, path) -> dict[str, float]:
    """[rates] (Hz) of the controller's own loops (`loops`), each in (0, 100000]; missing ones default."""
    if not isinstance(table, dict):
        raise FlightError(f"{path}: [rates] must be a table of loop rates in Hz")
    unknown = set(table) - set(loops)
    if unknown:
        raise FlightError(f"{path}: [rates] {sorted(unknown)}: {controller} has the loop(s) {', '.join(loops)} "
                          "(se3 computes force and moments in one loop at `position`)")
    out = {}
    for key in loops:
        v = table.get(key, RATE_DEFAULTS[key])
        if isinstance(v, bool) or not isinstance(v, int | float) or not (math.isfinite(v) and 0 < v <= 100_000):
            raise FlightError(f"{path}: [rates] {key} = {v!r}: must be a number of Hz in (0, 100000]")
        out[key] = float(v)
    return out


def declared_vehicles(d: dict, path) -> tuple[str, ...]:
    """The vehicles a gains file says it was tuned for (`vehicle = "x"` or `vehicles = [...]`); () = any."""
    v = d.get("vehicles", d.get("vehicle"))
    if v is None:
        return ()
    items = [v] if isinstance(v, str) else v
    if not isinstance(items, list) or not items or not all(isinstance(x, str) and x for x in items):
        raise FlightError(f"{path}: vehicle(s) = {v!r}: a vehicle name or a list of them")
    if "vehicle" in d and "vehicles" in d:
        raise FlightError(f"{path}: give `vehicle` or `vehicles`, not both")
    return tuple(items)


@numba.njit(cache=True)
def clip(v, lo, hi):
    return min(max(v, lo), hi)


@numba.njit(cache=True)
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


@numba.njit(cache=True)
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
