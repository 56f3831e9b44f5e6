"""Where a sampling planner's samples come from: `sampler=uniform` (the planner's own) or `sampler=boxes`,
drawn from the exact free-space decomposition (quadplan.world.freespace) so that narrow passages are not
starved.

A boxes draw is a mixture: with probability UNIFORM_SHARE the box is chosen by volume (the boxes are
interior-disjoint and cover the free space exactly, so this half is uniform over the free space), otherwise by
volume^(1/3) (a box's typical edge length: a 10 cm-thick window box gets 1/10 of the weight of a 1 m cube,
not 1/1000); the point is then uniform in the chosen box. Every point drawn is free for the axis-aligned robot
box, by construction.

Which planners can use it is decided by OMPL 2.0.1's Python bindings (each planner record's box_sampling): a
Python sampler gets in only through SpaceInformation.setValidStateSamplerAllocator, which PRM and PRM* draw from.
The report's RRT* (our own code) draws from BoxSampling directly.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np

from ..world.freespace import FreeSpace

UNIFORM_SHARE = 0.5  # share of draws chosen by volume (uniform over the free space)


@dataclass(frozen=True, eq=False)
class BoxSampling:
    """The free boxes as flat lists for drawing one point at a time from Python: lo, hi (n, 3) m as tuples and
    two cumulative weight lists (by volume, by volume^(1/3))."""

    lo: tuple[tuple[float, float, float], ...]
    hi: tuple[tuple[float, float, float], ...]
    by_volume: tuple[float, ...]
    by_edge: tuple[float, ...]

    def draw(self, u_mix: float, u_box: float, u: tuple[float, float, float]) -> tuple[float, float, float]:
        """A point (m) from five uniforms on [0, 1): which weighting, which box, where in it."""
        cdf = self.by_volume if u_mix < UNIFORM_SHARE else self.by_edge
        k = min(bisect.bisect_right(cdf, u_box * cdf[-1]), len(cdf) - 1)
        lo, hi = self.lo[k], self.hi[k]
        return (lo[0] + u[0] * (hi[0] - lo[0]), lo[1] + u[1] * (hi[1] - lo[1]), lo[2] + u[2] * (hi[2] - lo[2]))

    def draw_many(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """n points (n, 3) m with a numpy generator (tests, figures)."""
        return np.array([self.draw(*rng.random(2), tuple(rng.random(3))) for _ in range(n)]).reshape(-1, 3)


def box_sampling(fs: FreeSpace) -> BoxSampling | None:
    """The draw tables of a decomposition; None when its free space has no volume (nothing to draw from)."""
    ext = np.maximum(fs.hi - fs.lo, 0.0)
    vol = np.prod(ext, axis=1)
    if not len(vol) or vol.sum() <= 0.0:
        return None
    return BoxSampling(lo=tuple(map(tuple, fs.lo.tolist())), hi=tuple(map(tuple, fs.hi.tolist())),
                       by_volume=tuple(np.cumsum(vol).tolist()), by_edge=tuple(np.cumsum(np.cbrt(vol)).tolist()))


def ompl_box_sampler_allocator(ob, ou, draws: BoxSampling, valid, counters):
    """An allocator for SpaceInformation.setValidStateSamplerAllocator: each sampler it makes draws states
    from `draws` with OMPL's RNG (so OMPL's seed governs it), checks them with `valid` (the same checker the
    planner uses; a drawn point is free by construction, this keeps the two honest), and delegates
    sampleNear to OMPL's uniform valid-state sampler. counters.samples counts draws."""

    class BoxValidStateSampler(ob.ValidStateSampler):
        def __init__(self, si):
            super().__init__(si)
            self._rng = ou.RNG()
            self._near = ob.UniformValidStateSampler(si)

        def sample(self, s) -> bool:
            r = self._rng
            for _ in range(10):
                counters.samples += 1
                x, y, z = draws.draw(r.uniform01(), r.uniform01(), (r.uniform01(), r.uniform01(), r.uniform01()))
                s[0], s[1], s[2] = x, y, z
                if valid(s):
                    return True
            return False

        def sampleNear(self, s, near, distance) -> bool:  # noqa: N802 (OMPL's name)
            return self._near.sampleNear(s, near, distance)

    def allocate(si):
        return BoxValidStateSampler(si)

    return allocate


__all__ = ["UNIFORM_SHARE", "BoxSampling", "box_sampling", "ompl_box_sampler_allocator"]
