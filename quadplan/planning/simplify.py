"""Path post-processing: drop redundant waypoints while staying collision-free with the margin."""

from __future__ import annotations

import numpy as np

from ..world.geometry import ExactChecker


def shortcut(path: np.ndarray, checker: ExactChecker, deadline: float | None = None) -> np.ndarray:
    """Greedy visibility pass: from each kept waypoint jump to the farthest later one it sees (exact check).

    path: (n, 3) m, valid segment by segment. Returns a sub-sequence of its points (first and last kept),
    every consecutive pair of which is a valid straight motion; never longer than the input. deadline
    (time.perf_counter() s): past it, the rest of the path is kept as it is (a time limit bounds the pass).
    """
    import time

    path = np.asarray(path, float)
    if len(path) <= 2:
        return path.copy()
    keep = [0]
    i = 0
    n = len(path)
    while i < n - 1:
        if deadline is not None and time.perf_counter() > deadline:
            keep.extend(range(i + 1, n))  # out of time: the remaining segments are valid as they are
            break
        j = n - 1
        while j > i + 1 and not checker.segment_valid(path[i], path[j]):
            j -= 1
        keep.append(j)
        i = j
    out = path[keep]
    # drop exactly collinear interior points that remain (zero-length or straight-through corners)
    if len(out) > 2:
        d1 = out[1:-1] - out[:-2]
        d2 = out[2:] - out[1:-1]
        cross = np.linalg.norm(np.cross(d1, d2), axis=1)
        straight = (cross <= 1e-12 * np.maximum(1.0, np.linalg.norm(d1, axis=1) * np.linalg.norm(d2, axis=1))) & (
            np.einsum("ij,ij->i", d1, d2) >= 0)
        out = np.concatenate([out[:1], out[1:-1][~straight], out[-1:]])
    return out
