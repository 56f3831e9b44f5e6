from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
MAPS = ROOT / "maps"
SHARED = ROOT.parent / "shared"
ASSIGNMENT = ["map1", "map2", "map3", "map4"]


@pytest.fixture
def maps_dir():
    return MAPS


def shared_worlds():
    d = SHARED / "worlds"
    return sorted(d.glob("*.json")) + [d / "splat.txt", d / "p2b_real.txt"] if d.exists() else []


def dense_path_free(path, world, robot, step=0.002):
    """Independent check: sample every segment every `step` m and test each sample by brute force."""
    import numpy as np

    path = np.asarray(path, float)
    g = robot.inflation
    pts = [path[:1]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / step)) + 1)
        pts.append(a + np.linspace(0, 1, n)[:, None] * (b - a))
    P = np.concatenate(pts)
    inb = np.all((P >= world.bounds_lo + g - 1e-9) & (P <= world.bounds_hi - g + 1e-9), axis=1)
    hit = np.zeros(len(P), bool)
    for lo, hi in zip(world.lo - g, world.hi + g, strict=True):
        hit |= np.all((P > lo + 1e-9) & (P < hi - 1e-9), axis=1)
    return bool(np.all(inb & ~hit)), P[~(inb & ~hit)]
