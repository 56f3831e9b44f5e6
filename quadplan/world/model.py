"""World, Robot and Query: the plain data every stage takes (SI units, metres, z up)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated

import numpy as np
from annotated_types import Ge, Le

from ..errors import QueryError, WorldFormatError
from ..schema import NonNegativeFloat, Strict, Validated, finite, no_extra, setting


def _frozen_array(a, shape_tail: tuple[int, ...] = (3,)) -> np.ndarray:
    arr = np.array(a, dtype=float).reshape((-1, *shape_tail)) if shape_tail else np.array(a, dtype=float)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Query:
    """A start and a goal position (m, shape (3,)) and the goal tolerance (m)."""

    start: np.ndarray
    goal: np.ndarray
    goal_tolerance: float = 0.0

    def __post_init__(self):
        for name in ("start", "goal"):
            try:
                v = np.array(getattr(self, name), dtype=float)
            except (TypeError, ValueError):
                raise QueryError(f"Query: {name}: not 3 numbers (got {getattr(self, name)!r})") from None
            if v.shape not in ((3,), (1, 3), (3, 1)) or not np.all(np.isfinite(v)):
                raise QueryError(f"Query: {name}: 3 finite x, y, z in m (got {v.tolist()})")
            object.__setattr__(self, name, _frozen_array(v, ()).reshape(3))
        tol = self.goal_tolerance
        if isinstance(tol, bool) or not isinstance(tol, (int, float, np.floating, np.integer)) \
                or not np.isfinite(tol) or tol < 0:
            raise QueryError(f"Query: goal_tolerance: a finite distance >= 0 m (got {tol!r})")
        object.__setattr__(self, "goal_tolerance", float(tol))


Margin = Annotated[float, Strict, finite, Ge(0), Le(1000)]  # m (a sweep's [sweep] margin takes the same type)


@no_extra
@dataclass(frozen=True)
class Robot(Validated):
    """The drone as an axis-aligned box: half extents (m, 3 values) and a safety margin (m).

    The default is the founding report's 100 x 100 x 50 mm box with a 0.25 m margin.
    """

    half_extents: tuple[NonNegativeFloat, NonNegativeFloat, NonNegativeFloat] = setting(
        (0.05, 0.05, 0.025), unit="m", flag="--robot", manual=True,
        help="half the robot box's size (--robot SX,SY,SZ takes the full size; a sweep's [sweep] robot too)")
    margin: Margin = setting(0.25, unit="m", help="safety margin")

    @property
    def inflation(self) -> np.ndarray:
        """Half extents plus margin per axis (m, shape (3,)): how far obstacles are grown."""
        return np.asarray(self.half_extents) + self.margin

    @property
    def size(self) -> tuple[float, float, float]:
        """Full box size (m)."""
        return tuple(2 * v for v in self.half_extents)

    def bare(self) -> Robot:
        """The same box with no margin."""
        return Robot(self.half_extents, 0.0)


MIN_SIZE = 1e-9  # m: the exact checks' resolution; a box (or the world) thinner than this is refused
MAX_COORDINATE = 1e7  # m (10,000 km): float64 still resolves 2 nm there, which the exact checks' 1e-9 m need


def check_geometry(bounds_lo, bounds_hi, lo, hi) -> str | None:
    """What is wrong with a world's numbers (None if nothing): finite, within +-MAX_COORDINATE m, every box and
    the bounds with min < max on each axis."""
    for name, a in (("bounds", np.concatenate([bounds_lo, bounds_hi])), ("box corners", np.concatenate(
            [np.ravel(lo), np.ravel(hi)]))):
        if a.size and not np.all(np.isfinite(a)):
            return f"{name}: a coordinate is not a finite number (NaN or inf)"
        if a.size and np.max(np.abs(a)) > MAX_COORDINATE:
            return (f"{name}: a coordinate of {np.max(np.abs(a)):g} m is beyond +-{MAX_COORDINATE:g} m, where float64 "
                    "no longer resolves the 1e-9 m the exact checks need; move the world to a local frame")
    if np.any(bounds_lo >= bounds_hi):
        k = int(np.argmax(bounds_lo >= bounds_hi))
        return f"bounds: {'xyz'[k]}min {bounds_lo[k]:g} >= {'xyz'[k]}max {bounds_hi[k]:g}"
    bad = np.flatnonzero(np.any(np.asarray(lo) >= np.asarray(hi), axis=1)) if len(lo) else []
    if len(bad):
        return f"box {int(bad[0])}: min >= max on an axis (lo {np.asarray(lo)[bad[0]]}, hi {np.asarray(hi)[bad[0]]})"
    # below the exact checks' resolution a box or the world is no geometry they can decide on (a 2e-16 m sliver,
    # a world of 5e-324 m)
    if np.any(bounds_hi - bounds_lo < MIN_SIZE):
        k = int(np.argmax(bounds_hi - bounds_lo < MIN_SIZE))
        return (f"bounds: {bounds_hi[k] - bounds_lo[k]:g} m along {'xyz'[k]}, below the {MIN_SIZE:g} m the exact "
                "checks resolve")
    thin = np.flatnonzero(np.any(np.asarray(hi) - np.asarray(lo) < MIN_SIZE, axis=1)) if len(lo) else []
    if len(thin):
        i = int(thin[0])
        return (f"box {i}: {float(np.min(np.asarray(hi)[i] - np.asarray(lo)[i])):g} m thick, below the {MIN_SIZE:g} m "
                "the exact checks resolve; give it a real thickness or drop it")
    return None


@dataclass(frozen=True, eq=False)
class World:
    """Axis-aligned box obstacles inside axis-aligned bounds.

    bounds_lo, bounds_hi: (3,) m. lo, hi: (n, 3) m, one row per box. colors: (n, 3) in 0..1.
    query: the start/goal the file carries, if any. warnings: notes from reading (boxes sticking out).
    """

    bounds_lo: np.ndarray
    bounds_hi: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    colors: np.ndarray
    source: str = "<memory>"
    query: Query | None = None
    warnings: tuple[str, ...] = field(default=())

    def __post_init__(self):
        object.__setattr__(self, "bounds_lo", _frozen_array(self.bounds_lo, ()).reshape(3))
        object.__setattr__(self, "bounds_hi", _frozen_array(self.bounds_hi, ()).reshape(3))
        lo, hi = _frozen_array(self.lo), _frozen_array(self.hi)
        colors = _frozen_array(self.colors) if len(lo) else _frozen_array(np.zeros((0, 3)))
        if lo.shape != hi.shape or colors.shape != lo.shape:
            from ..errors import ConfigError

            raise ConfigError(f"World: lo, hi and colors must all have shape (n, 3); got {lo.shape}, {hi.shape} and "
                              f"{colors.shape}")
        problem = check_geometry(self.bounds_lo, self.bounds_hi, lo, hi)
        if problem is not None:
            raise WorldFormatError(self.source, None, problem)
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)
        object.__setattr__(self, "colors", colors)
        object.__setattr__(self, "warnings", tuple(self.warnings))

    @property
    def n_boxes(self) -> int:
        """Number of obstacle boxes."""
        return len(self.lo)

    @property
    def extent(self) -> np.ndarray:
        """Size of the bounds per axis (m)."""
        return self.bounds_hi - self.bounds_lo

    def occupied_fraction(self) -> float:
        """Fraction of the bounds' volume covered by obstacles (overlaps counted once, boxes clipped)."""
        return occupied_volume(self) / float(np.prod(self.extent))

    def same_as(self, other: World) -> bool:
        """True when both worlds have the same bounds, boxes and query exactly, and colours to 1e-15."""
        q_same = (self.query is None and other.query is None) or (
            self.query is not None
            and other.query is not None
            and np.array_equal(self.query.start, other.query.start)
            and np.array_equal(self.query.goal, other.query.goal)
        )
        return (
            q_same
            and np.array_equal(self.bounds_lo, other.bounds_lo)
            and np.array_equal(self.bounds_hi, other.bounds_hi)
            and np.array_equal(self.lo, other.lo)
            and np.array_equal(self.hi, other.hi)
            and np.allclose(self.colors, other.colors, rtol=0, atol=1e-15)  # colours: to 1 ulp (0..255 text)
        )

    def clipped(self) -> World:
        """A copy with every box clipped to the bounds (boxes entirely outside are dropped)."""
        lo = np.maximum(self.lo, self.bounds_lo)
        hi = np.minimum(self.hi, self.bounds_hi)
        keep = np.all(hi > lo, axis=1)
        return World(self.bounds_lo, self.bounds_hi, lo[keep], hi[keep], self.colors[keep], self.source,
                     self.query, ())


def occupied_volume(world: World) -> float:
    """Volume (m^3) of the union of the boxes clipped to the bounds, exact (occupancy)."""
    return occupancy(world)[0]


def occupancy_method(world: World) -> str:
    """How occupied_volume is computed: 'exact' (from the free-space decomposition)."""
    return occupancy(world)[1]


def occupancy(world: World) -> tuple[float, str]:
    """(volume m^3, 'exact'): the bounds' volume less the free leaves' of the exact decomposition of the bounds
    among the boxes (world/decompose.py's split, no inflation): the leaves partition the free space, so the
    difference is the union's volume to round-off."""
    if world.n_boxes == 0:
        return 0.0, "exact"
    from .decompose import split

    lo, hi, _ = split(world.bounds_lo.astype(float), world.bounds_hi.astype(float),
                      np.ascontiguousarray(world.lo, float), np.ascontiguousarray(world.hi, float), np.inf)
    free = float(np.prod(hi - lo, axis=1).sum()) if len(lo) else 0.0
    return max(float(np.prod(world.extent)) - free, 0.0), "exact"
