"""The free-space decomposition as first written, in plain Python and numpy (one region at a time): the
reference that the compiled kernels of quadplan/world/decompose.py are checked against, box for box."""

import numpy as np


def overlapping(lo, hi, olo, ohi):
    return np.flatnonzero(np.all((olo < hi) & (ohi > lo), axis=1))


def decompose(flo, fhi, olo, ohi) -> tuple[np.ndarray, np.ndarray]:
    """Free leaves of the region [flo, fhi] among open obstacles (olo, ohi)."""
    out_lo, out_hi = [], []
    stack = [(flo, fhi, overlapping(flo, fhi, olo, ohi))]
    while stack:
        lo, hi, idx = stack.pop()
        if len(idx) == 0:
            out_lo.append(lo)
            out_hi.append(hi)
            continue
        a, b = olo[idx], ohi[idx]
        if np.any(np.all((a <= lo) & (b >= hi), axis=1)):
            continue  # inside one obstacle
        best = None
        for axis in range(3):
            faces = np.concatenate([a[:, axis], b[:, axis]])
            faces = faces[(faces > lo[axis]) & (faces < hi[axis])]
            if len(faces) and (best is None or len(faces) > best[1]):
                best = (axis, len(faces), faces)
        if best is None:  # cannot happen: an overlapping obstacle that does not contain the region has a face in it
            raise AssertionError("free-space decomposition: no split plane")
        axis, _, faces = best
        plane = float(np.sort(faces)[len(faces) // 2])
        l_hi, r_lo = hi.copy(), lo.copy()
        l_hi[axis] = plane
        r_lo[axis] = plane
        for s_lo, s_hi in ((lo, l_hi), (r_lo, hi)):
            sub = idx[np.all((olo[idx] < s_hi) & (ohi[idx] > s_lo), axis=1)]
            stack.append((s_lo, s_hi, sub))
    return np.array(out_lo).reshape(-1, 3), np.array(out_hi).reshape(-1, 3)


def merge(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Merge boxes that share a whole face (same extent on the other two axes), axis by axis, until stable."""
    changed = True
    while changed and len(lo) > 1:
        changed = False
        for axis in range(3):
            o = [k for k in range(3) if k != axis]
            key = np.column_stack([lo[:, o], hi[:, o]])
            order = np.lexsort((lo[:, axis], *key.T[::-1]))
            lo, hi, key = lo[order], hi[order], key[order]
            keep_lo, keep_hi = [lo[0].copy()], [hi[0].copy()]
            for i in range(1, len(lo)):
                if np.array_equal(key[i], key[i - 1]) and lo[i, axis] == keep_hi[-1][axis]:
                    keep_hi[-1][axis] = hi[i, axis]
                    changed = True
                else:
                    keep_lo.append(lo[i].copy())
                    keep_hi.append(hi[i].copy())
            lo, hi = np.array(keep_lo), np.array(keep_hi)
    return lo, hi


def adjacency(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairs of boxes sharing a face of positive area, and that area (m^2)."""
    pairs, areas = [], []
    for axis in range(3):
        o = [k for k in range(3) if k != axis]
        by_hi: dict[float, list[int]] = {}
        for i, v in enumerate(hi[:, axis]):
            by_hi.setdefault(float(v), []).append(i)
        for j, v in enumerate(lo[:, axis]):
            for i in by_hi.get(float(v), ()):
                w = np.minimum(hi[i, o], hi[j, o]) - np.maximum(lo[i, o], lo[j, o])
                if np.all(w > 0):
                    pairs.append((i, j))
                    areas.append(float(w[0] * w[1]))
    return np.array(pairs, int).reshape(-1, 2), np.array(areas, float)
