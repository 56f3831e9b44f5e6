"""An independent path check by dense sampling and brute force (no grid, no slab test): for verifying what a
planner returned, in tests and benchmarks."""

from __future__ import annotations

import numpy as np

from .model import Robot, World


def sampled_path_free(path, world: World, robot: Robot, step: float = 0.002, tol: float = 1e-9
                      ) -> tuple[bool, np.ndarray]:
    """Sample every segment of path (n, 3) every `step` m; each sample must be inside the bounds shrunk by the
    robot's half extents + margin and outside every grown box's interior (to `tol` m). Returns (ok, the
    offending samples (k, 3))."""
    path = np.asarray(path, float).reshape(-1, 3)
    g = robot.inflation
    pts = [path[:1]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / step)) + 1)
        pts.append(a + np.linspace(0, 1, n)[:, None] * (b - a))
    P = np.concatenate(pts)
    ok = np.all((P >= world.bounds_lo + g - tol) & (P <= world.bounds_hi - g + tol), axis=1)
    for lo, hi in zip(world.lo - g, world.hi + g, strict=True):
        ok &= ~np.all((P > lo + tol) & (P < hi - tol), axis=1)
    return bool(np.all(ok)), P[~ok]
