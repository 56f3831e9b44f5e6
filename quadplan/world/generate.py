"""Seeded generators for the project's own stress maps (forest, narrow window, city)."""

from __future__ import annotations

import numpy as np

from .model import Query, Robot, World


def forest(n_trees: int = 220, size=(20.0, 20.0, 5.0), trunk: float = 0.3, seed: int = 7) -> World:
    """A dense forest: n_trees square trunks (trunk m wide, 4.5 m tall) at random, seeded positions."""
    rng = np.random.default_rng(seed)
    sx, sy, sz = size
    start, goal = np.array([0.8, 0.8, 1.5]), np.array([sx - 0.8, sy - 0.8, 2.5])
    lo, hi = [], []
    while len(lo) < n_trees:
        c = rng.uniform([0.5, 0.5], [sx - 0.5, sy - 0.5])
        if min(np.linalg.norm(c - start[:2]), np.linalg.norm(c - goal[:2])) < 1.5:
            continue
        lo.append([c[0] - trunk / 2, c[1] - trunk / 2, 0.0])
        hi.append([c[0] + trunk / 2, c[1] + trunk / 2, 4.5])
    lo, hi = np.round(lo, 3), np.round(hi, 3)
    colors = np.tile([0.35, 0.22, 0.1], (len(lo), 1))
    return World([0, 0, 0], [sx, sy, sz], lo, hi, colors, "forest", Query(start, goal))


def narrow_window(robot: Robot = Robot(), slack: float = 0.1) -> World:
    """A wall across the map with one window only `slack` m wider (and taller) than the grown robot."""
    g = np.asarray(robot.half_extents) + robot.margin
    w_y, w_z = 2 * g[1] + slack, 2 * g[2] + slack
    cy, cz = 5.0, 2.0
    y0, y1, z0, z1 = cy - w_y / 2, cy + w_y / 2, cz - w_z / 2, cz + w_z / 2
    x0, x1 = 4.9, 5.1
    lo = [[x0, 0, 0], [x0, y1, 0], [x0, y0, 0], [x0, y0, z1]]
    hi = [[x1, y0, 4], [x1, 10, 4], [x1, y1, z0], [x1, y1, 4]]
    colors = np.tile([0.6, 0.6, 0.65], (4, 1))
    return World([0, 0, 0], [10, 10, 4], np.round(lo, 4), np.round(hi, 4), colors, "window",
                 Query([1.0, 2.0, 1.0], [9.0, 8.0, 3.0]))


def two_windows(robot: Robot = Robot(), slack: float = 0.05, seed: int = 11) -> World:
    """A wall across the map with two windows, each only `slack` m wider (and taller) than the grown robot,
    at seeded places (issue 14's narrow-passage test)."""
    rng = np.random.default_rng(seed)
    g = np.asarray(robot.half_extents) + robot.margin
    w_y, w_z = 2 * g[1] + slack, 2 * g[2] + slack
    x0, x1 = 4.9, 5.1
    ys = sorted(rng.uniform(1.5, 8.5 - w_y, size=2) + [0.0, 0.0])
    if ys[1] - ys[0] < w_y + 1.0:
        ys[1] = min(ys[0] + w_y + 1.0, 9.5 - w_y)
    zs = rng.uniform(1.0, 3.0 - w_z, size=2)
    lo, hi = [], []
    edges = [0.0]
    for y0, z0 in zip(ys, zs, strict=True):  # wall pieces between and around the windows
        lo.append([x0, edges[-1], 0.0])
        hi.append([x1, y0, 4.0])
        lo += [[x0, y0, 0.0], [x0, y0, z0 + w_z]]
        hi += [[x1, y0 + w_y, z0], [x1, y0 + w_y, 4.0]]
        edges.append(y0 + w_y)
    lo.append([x0, edges[-1], 0.0])
    hi.append([x1, 10.0, 4.0])
    colors = np.tile([0.6, 0.6, 0.65], (len(lo), 1))
    return World([0, 0, 0], [10, 10, 4], np.round(lo, 4), np.round(hi, 4), colors, "two-windows",
                 Query([1.0, 2.0, 1.0], [9.0, 8.0, 3.0]))


def city(n_side: int = 34, block: float = 7.0, street: float = 5.0, seed: int = 3) -> World:
    """A large city: n_side^2 buildings (>= 1000 by default) on a street grid, seeded heights 5-50 m."""
    rng = np.random.default_rng(seed)
    pitch = block + street
    extent = n_side * pitch + street
    lo, hi, colors = [], [], []
    for i in range(n_side):
        for j in range(n_side):
            x0 = street + i * pitch + rng.uniform(0, 1.0)
            y0 = street + j * pitch + rng.uniform(0, 1.0)
            w, d = rng.uniform(block - 2.5, block - 1.0, size=2)
            h = float(rng.choice([rng.uniform(5, 15), rng.uniform(15, 50)], p=[0.7, 0.3]))
            lo.append([x0, y0, 0.0])
            hi.append([x0 + w, y0 + d, h])
            colors.append(np.clip([0.45 + h / 200, 0.45 + h / 200, 0.5 + h / 150], 0, 1))
    lo, hi = np.round(lo, 2), np.round(hi, 2)
    return World([0, 0, 0], [extent, extent, 60.0], lo, hi, np.round(colors, 3), "city",
                 Query([street / 2, street / 2, 8.0], [extent - street / 2, extent - street / 2, 12.0]))


def random_boxes(n: int = 10_000, size: float | None = None, seed: int = 5) -> World:
    """n axis-aligned boxes (sides 0.4-2.4 m) at seeded random positions in a cube of side `size` m (default: the
    side that gives a mean obstacle volume fraction of about 15 %), start and goal at opposite corners kept 2 m
    clear."""
    rng = np.random.default_rng(seed)
    side = float(size) if size is not None else float((n * 1.4 ** 3 / 0.15) ** (1 / 3))
    start, goal = np.full(3, 1.0), np.full(3, side - 1.0)
    c = rng.uniform(0.0, side, size=(n, 3))
    h = rng.uniform(0.2, 1.2, size=(n, 3))
    lo, hi = np.clip(c - h, 0.0, side), np.clip(c + h, 0.0, side)
    keep = np.all((hi - lo) > 1e-3, axis=1)
    for p in (start, goal):  # boxes within 2 m (Chebyshev) of start or goal are dropped
        keep &= np.any((lo > p + 2.0) | (hi < p - 2.0), axis=1)
    lo, hi = np.round(lo[keep], 3), np.round(hi[keep], 3)
    colors = np.tile([0.5, 0.5, 0.55], (len(lo), 1))
    return World([0, 0, 0], [side] * 3, lo, hi, colors, f"random-{n}", Query(start, goal))
