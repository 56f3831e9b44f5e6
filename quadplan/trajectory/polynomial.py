"""Piecewise polynomial trajectories on normalised time per segment (Bernstein or monomial basis)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from math import comb
from pathlib import Path

import numpy as np

from ..errors import QuadplanError
from ..files_in import read_json
from ..tables import write_csv
from .bernstein import basis, difference_matrix

BASES = ("bernstein", "monomial")
MAX_COORDINATE = 1e7  # m: a trajectory file's positions (origin + coefficient) within this of 0 (a world is km at most)
MAX_DURATION = 1e6  # s: a trajectory file's whole duration at most (11.6 days)


def _monomial_derivative(a: np.ndarray, k: int) -> np.ndarray:
    """Coefficients (..., n+1-k, 3) of the k-th s-derivative of sum a_i s^i."""
    n = a.shape[-2] - 1
    if k > n:
        return np.zeros((*a.shape[:-2], 1, a.shape[-1]))
    f = np.array([np.prod(np.arange(i - k + 1, i + 1)) for i in range(k, n + 1)], dtype=float)
    return a[..., k:, :] * f[:, None]


@dataclass(frozen=True, eq=False)
class Trajectory:
    """durations (N,) s; coefficients (N, n+1, 3): Bernstein control points (m) or monomial coefficients of
    q(s) = sum a_i s^i on s = (t - t_i) / T_i in [0, 1], relative to each piece's origin (N, 3) m (zeros
    unless given). evaluate(t, k) gives the k-th time derivative.

    The origins keep the digits: a piece's snap is a fourth difference of its control points divided by T^4,
    so control points stored 30 m (or, in a city, 400 m) from the map's origin resolve the snap of a 0.1 s piece
    to ~1e-6 only; stored relative to the piece's own origin they resolve it to round-off."""

    durations: np.ndarray
    coefficients: np.ndarray
    basis: str = "bernstein"
    origin: np.ndarray | None = None

    def __post_init__(self):
        d = np.array(self.durations, dtype=float).reshape(-1)
        c = np.array(self.coefficients, dtype=float)
        if c.ndim != 3 or c.shape[0] != len(d) or c.shape[2] != 3:
            raise ValueError(f"coefficients must be (N, n+1, 3) with N = {len(d)}, got {c.shape}")
        o = np.zeros((len(d), 3)) if self.origin is None else np.array(self.origin, dtype=float)
        if o.shape != (len(d), 3) or not np.all(np.isfinite(o)):
            raise ValueError(f"origin must be (N, 3) finite with N = {len(d)}, got {o.shape}")
        o.setflags(write=False)
        object.__setattr__(self, "origin", o)
        if self.basis not in BASES:
            raise ValueError(f"basis must be one of {BASES}")
        if np.any(d <= 0) or not np.all(np.isfinite(d)):
            raise ValueError("durations must be finite and > 0")
        d.setflags(write=False)
        c.setflags(write=False)
        object.__setattr__(self, "durations", d)
        object.__setattr__(self, "coefficients", c)

    @property
    def degree(self) -> int:
        """Polynomial degree n."""
        return self.coefficients.shape[1] - 1

    @property
    def n_segments(self) -> int:
        """Number of pieces N."""
        return len(self.durations)

    @property
    def duration(self) -> float:
        """Total duration (s)."""
        return float(np.sum(self.durations))

    @property
    def breaks(self) -> np.ndarray:
        """Segment start times (N+1,) s, from 0 to the total duration."""
        return np.concatenate([[0.0], np.cumsum(self.durations)])

    def locate(self, t) -> tuple[np.ndarray, np.ndarray]:
        """Segment index and normalised time s for times t (clipped to [0, duration])."""
        t = np.clip(np.asarray(t, float).reshape(-1), 0.0, self.duration)
        b = self.breaks
        i = np.clip(np.searchsorted(b, t, side="right") - 1, 0, self.n_segments - 1)
        s = np.clip((t - b[i]) / self.durations[i], 0.0, 1.0)
        return i, s

    def segment_derivative(self, k: int) -> np.ndarray:
        """Coefficients of the k-th *s*-derivative per segment, in this trajectory's basis (N, n+1-k, 3)."""
        if self.basis == "bernstein":
            if k > self.degree:
                return np.zeros((self.n_segments, 1, 3))
            c = self.coefficients
            if k:  # differences of points relative to the piece's first one: no cancellation of an offset
                c = c - c[:, :1, :]
            return np.einsum("ij,njd->nid", difference_matrix(self.degree, k), c)
        return _monomial_derivative(self.coefficients, k)

    def evaluate(self, t, derivative: int = 0) -> np.ndarray:
        """Position (derivative 0) or its derivative-th time derivative at times t: (len(t), 3), SI units."""
        i, s = self.locate(t)
        c = self.segment_derivative(derivative)
        m = c.shape[1] - 1
        if self.basis == "bernstein":
            B = basis(m, s)
            val = np.einsum("tj,tjd->td", B, c[i])
        else:
            P = s[:, None] ** np.arange(m + 1)
            val = np.einsum("tj,tjd->td", P, c[i])
        if derivative == 0:
            return val + self.origin[i]
        return val / self.durations[i, None] ** derivative

    def segment_values(self, k: int, s: float) -> np.ndarray:
        """The k-th time derivative at normalised time s of every segment: (N, 3)."""
        i = np.arange(self.n_segments)
        c = self.segment_derivative(k)
        m = c.shape[1] - 1
        B = basis(m, np.full(self.n_segments, s)) if self.basis == "bernstein" else \
            np.full(self.n_segments, s)[:, None] ** np.arange(m + 1)
        val = np.einsum("tj,tjd->td", B, c[i])
        return val + self.origin if k == 0 else val / self.durations[:, None] ** k

    def continuity_residuals(self, up_to: int, relative: bool = True) -> np.ndarray:
        """Max jump of the 0..up_to-th time derivatives at interior waypoints: (up_to+1,). relative=True
        divides each by max(1, the largest magnitude of that derivative at the joints)."""
        if self.n_segments < 2:
            return np.zeros(up_to + 1)
        out = []
        for k in range(up_to + 1):
            left = self.segment_values(k, 1.0)[:-1]
            right = self.segment_values(k, 0.0)[1:]
            jump = float(np.max(np.abs(left - right)))
            scale = max(1.0, float(np.max(np.abs(left))), float(np.max(np.abs(right)))) if relative else 1.0
            out.append(jump / scale)
        return np.array(out)

    def control_points(self, local: bool = False) -> np.ndarray:
        """Bernstein control points (N, n+1, 3) m (converted from monomial if needed); local=True: relative to
        each piece's origin (exact for differences: derivatives and costs)."""
        if self.basis == "bernstein":
            c = np.array(self.coefficients)
        else:
            n = self.degree
            # monomial -> Bernstein: c_j = sum_{i<=j} C(j,i)/C(n,i) a_i
            T = np.array([[comb(j, i) / comb(n, i) if i <= j else 0.0 for i in range(n + 1)]
                          for j in range(n + 1)])
            c = np.einsum("ji,nid->njd", T, self.coefficients)
        return c if local else c + self.origin[:, None, :]

    def scaled(self, factor: float) -> Trajectory:
        """The same curve flown factor times slower (durations x factor; velocities / factor)."""
        return Trajectory(self.durations * factor, self.coefficients, self.basis, self.origin)

    def to_dict(self) -> dict:
        """JSON-ready form: position = origin[i] + the piece's polynomial."""
        return {"basis": self.basis, "order": self.degree, "durations": self.durations.tolist(),
                "origin": self.origin.tolist(), "coefficients": self.coefficients.tolist()}

    @classmethod
    def from_dict(cls, data: dict, source: str = "<dict>") -> Trajectory:
        """Inverse of to_dict (origin optional: zeros); bad content raises a QuadplanError naming the source."""
        if not isinstance(data, dict):
            raise QuadplanError(f"{source}: not a trajectory file (a JSON {type(data).__name__}, not an object with "
                                "keys durations, coefficients, basis, origin)")
        for key in ("durations", "coefficients", "origin"):  # numpy would read "1" and true as numbers
            bad = _not_a_number(data.get(key))
            if bad is not None:
                raise QuadplanError(f"{source}: {key}{bad[0]} = {json.dumps(bad[1])[:40]}: every value must be a "
                                    "number (as `quadplan traj` writes them)")
        try:
            origin = data.get("origin")
            traj = cls(np.array(data["durations"], float), np.array(data["coefficients"], float),
                       data.get("basis", "bernstein"), None if origin is None else np.array(origin, float))
        except (KeyError, TypeError, ValueError, AttributeError, OverflowError) as e:
            raise QuadplanError(f"{source}: not a trajectory file ({e}); expected keys durations, "
                                "coefficients, basis, origin") from None
        c = traj.coefficients
        if not np.all(np.isfinite(c)):
            i = np.argwhere(~np.isfinite(c))[0]
            raise QuadplanError(f"{source}: coefficients[{i[0]}][{i[1]}][{i[2]}] = {c[tuple(i)]}: every coefficient "
                                "must be a finite number (m)")
        big = np.abs(c) + np.abs(traj.origin)[:, None, :]
        if np.any(big > MAX_COORDINATE):
            i = np.unravel_index(int(np.argmax(big)), big.shape)
            # named by the larger part: an origin of 1e300 is not its piece's coefficient -0.45
            key, v = ((f"origin[{i[0]}][{i[2]}]", traj.origin[i[0], i[2]]) if abs(traj.origin[i[0], i[2]]) > abs(c[i])
                      else (f"coefficients[{i[0]}][{i[1]}][{i[2]}]", c[i]))
            raise QuadplanError(f"{source}: {key} = {v:g}: a position more than {MAX_COORDINATE:g} m from the "
                                "origin; give the origin and coefficients in m as written by `quadplan traj`")
        if float(np.sum(traj.durations)) > MAX_DURATION:
            raise QuadplanError(f"{source}: durations add up to {float(np.sum(traj.durations)):g} s, more than "
                                f"{MAX_DURATION:g} s")
        order = data.get("order")
        if order is not None and (isinstance(order, bool) or not isinstance(order, int) or order != traj.degree):
            raise QuadplanError(f"{source}: order {order!r} does not match the coefficients, which are of degree "
                                f"{traj.degree} ({c.shape[1]} per piece); fix order or the coefficients")
        return traj

    def save(self, path: Path) -> None:
        """Write trajectory.json."""
        Path(path).write_text(json.dumps(self.to_dict()) + "\n")

    @classmethod
    def load(cls, path: Path) -> Trajectory:
        """Read trajectory.json."""
        return cls.from_dict(read_json(path, "trajectory.json", QuadplanError), str(path))

    def sample(self, rate: float) -> tuple[np.ndarray, np.ndarray]:
        """Times (m,) at `rate` Hz (end included) and a table (m, 15): position, velocity, acceleration,
        jerk, snap."""
        if not rate > 0:
            raise QuadplanError(f"--rate {rate}: must be > 0 Hz")
        t = np.arange(0.0, self.duration, 1.0 / rate)
        t = np.append(t, self.duration)
        cols = [self.evaluate(t, k) for k in range(5)]
        return t, np.hstack(cols)

    def write_samples_csv(self, path: Path, rate: float) -> None:
        """samples.csv: t and position, velocity, acceleration, jerk, snap (m, s)."""
        t, table = self.sample(rate)
        names = ["t"] + [f"{q}_{a}" for q in ("x", "v", "a", "j", "s") for a in "xyz"]

        write_csv(path, names, np.hstack([t[:, None], table]))


def _not_a_number(value, where: str = ""):
    """(index, value) of the first leaf of nested lists that is not an int or float (a bool, a string, null in a
    list), or None."""
    if isinstance(value, list):
        for i, v in enumerate(value):
            bad = _not_a_number(v, f"{where}[{i}]")
            if bad is not None:
                return bad
        return None
    if value is None and not where:  # the key is absent: from_dict's own message
        return None
    return None if isinstance(value, (int, float)) and not isinstance(value, bool) else (where, value)
