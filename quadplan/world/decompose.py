"""Compiled kernels (quadplan._aot) of the exact free-space decomposition (freespace.py): the k-d split, the
merge and the face adjacency, each near-linear in the number of boxes in practice; and the graph searches the
boxes planner and the reachability check run on them (a heap Dijkstra, connected components).

The split is the algorithm freespace.py documents, run on an explicit stack: a region's overlapping obstacles
are one segment of an index pool, the stack's segments lie in the pool in stack order, so a popped region's
segment is the pool's top and its two children overwrite it (memory: the depth-first frontier, not the tree).
Leaves come out in the order of the reference implementation (tests/reference_freespace.py), box for box.

`deadline` is a time.perf_counter() value (inf: none): the split runs in chunks of 2,048 regions (its state kept
in arrays between them) and looks at the clock between chunks, stopping when it has passed, returning what it
has with `done` False (the caller says the decomposition was cut off; a partial decomposition is never used as
an answer).
"""

from __future__ import annotations

import math
import time

import numpy as np

from .._aot import kernel


@kernel()
def _grow_f(a, n):
    b = np.empty((max(2 * a.shape[0], n), a.shape[1]))
    b[: a.shape[0]] = a
    return b


@kernel()
def _grow_i(a, n):
    b = np.empty(max(2 * a.shape[0], n), dtype=np.int64)
    b[: a.shape[0]] = a
    return b


@kernel("f8[:] f8[:] f8[:,:] f8[:,:] i8[:] -> i8")
def _overlapping(flo, fhi, olo, ohi, pool):
    """Write into pool the indices of the open boxes (olo, ohi) that overlap the region [flo, fhi]; their count."""
    c = 0
    for k in range(olo.shape[0]):
        if olo[k, 0] < fhi[0] and olo[k, 1] < fhi[1] and olo[k, 2] < fhi[2] and \
                ohi[k, 0] > flo[0] and ohi[k, 1] > flo[1] and ohi[k, 2] > flo[2]:
            pool[c] = k
            c += 1
    return c


@kernel()
def _covered(lo, hi, olo, ohi, pool, s0, cnt):
    """True when one of the region's obstacles pool[s0: s0 + cnt] holds the whole region [lo, hi]."""
    for q in range(cnt):
        k = pool[s0 + q]
        if olo[k, 0] <= lo[0] and olo[k, 1] <= lo[1] and olo[k, 2] <= lo[2] and \
                ohi[k, 0] >= hi[0] and ohi[k, 1] >= hi[1] and ohi[k, 2] >= hi[2]:
            return True
    return False


@kernel()
def _split_plane(lo, hi, olo, ohi, pool, s0, cnt, faces):
    """The region's split: the axis with the most obstacle faces strictly inside [lo, hi] and the median of
    those faces (in the reference's order: all lower faces, then all upper faces); faces is scratch space."""
    best_axis, best_n = -1, 0
    for axis in range(3):
        m = 0
        for q in range(cnt):
            k = pool[s0 + q]
            if lo[axis] < olo[k, axis] < hi[axis]:
                m += 1
            if lo[axis] < ohi[k, axis] < hi[axis]:
                m += 1
        if m > best_n:
            best_axis, best_n = axis, m
    if best_axis < 0:
        raise AssertionError("free-space decomposition: no split plane")
    axis = best_axis
    m = 0
    for q in range(cnt):
        v = olo[pool[s0 + q], axis]
        if lo[axis] < v < hi[axis]:
            faces[m] = v
            m += 1
    for q in range(cnt):
        v = ohi[pool[s0 + q], axis]
        if lo[axis] < v < hi[axis]:
            faces[m] = v
            m += 1
    return axis, np.sort(faces[:m])[m // 2]


@kernel()
def _partition(olo, ohi, pool, s0, cnt, axis, plane, tmp_l, tmp_r):
    """The region's obstacles that reach into its left child (below plane on axis) into tmp_l and those that
    reach into its right child into tmp_r; their counts."""
    nl = nr = 0
    for q in range(cnt):
        k = pool[s0 + q]
        if olo[k, axis] < plane:
            tmp_l[nl] = k
            nl += 1
        if ohi[k, axis] > plane:
            tmp_r[nr] = k
            nr += 1
    return nl, nr


SPLIT_CHUNK = 2048  # regions between two looks at the clock


def split(flo, fhi, olo, ohi, deadline):
    """Free leaves (lo, hi) (k, 3) m of the region [flo, fhi] among the open boxes (olo, ohi) (n, 3), and
    whether the split finished before `deadline` (perf_counter seconds; looked at every SPLIT_CHUNK regions)."""
    flo, fhi = np.ascontiguousarray(flo, float), np.ascontiguousarray(fhi, float)
    olo, ohi = np.ascontiguousarray(olo, float), np.ascontiguousarray(ohi, float)
    n = olo.shape[0]
    pool = np.empty(max(16, 4 * n), dtype=np.int64)
    scratch = (np.empty(max(1, n), dtype=np.int64), np.empty(max(1, n), dtype=np.int64), np.empty(2 * max(1, n)))
    st_lo, st_hi = np.empty((64, 3)), np.empty((64, 3))
    st_start, st_count = np.empty(64, dtype=np.int64), np.empty(64, dtype=np.int64)
    st_lo[0], st_hi[0], st_start[0] = flo, fhi, 0
    st_count[0] = _overlapping(flo, fhi, olo, ohi, pool)  # the root's overlapping obstacles
    state = (pool, st_lo, st_hi, st_start, st_count, np.empty((256, 3)), np.empty((256, 3)))
    ctr = np.array([1, 0], dtype=np.int64)  # stack top, leaves out
    budget = SPLIT_CHUNK - 1  # the clock is read before regions 2048, 4096, ... as it always was
    while True:
        state = _split_chunk(olo, ohi, *scratch, *state, ctr, budget)
        if ctr[0] == 0:
            done = True
            break
        if time.perf_counter() > deadline:
            done = False
            break
        budget = SPLIT_CHUNK
    n_out = int(ctr[1])
    return state[5][:n_out].copy(), state[6][:n_out].copy(), done


@kernel("f8[:,:] f8[:,:] i8[:] i8[:] f8[:] i8[:] f8[:,:] f8[:,:] i8[:] i8[:] f8[:,:] f8[:,:] i8[:] i8 -> "
        "i8[:] f8[:,:] f8[:,:] i8[:] i8[:] f8[:,:] f8[:,:]")
def _split_chunk(olo, ohi, tmp_l, tmp_r, faces, pool, st_lo, st_hi, st_start, st_count, out_lo, out_hi, ctr,
                 budget):
    """At most `budget` regions of split's loop from the state given (ctr: stack top, leaves out; updated); the
    state's arrays, grown where needed."""
    top, n_out = ctr[0], ctr[1]
    lo = np.empty(3)
    hi = np.empty(3)
    visited = 0
    while top > 0 and visited < budget:
        visited += 1
        top -= 1
        lo[:] = st_lo[top]
        hi[:] = st_hi[top]
        s0 = st_start[top]
        cnt = st_count[top]
        if cnt == 0:
            if n_out == out_lo.shape[0]:
                out_lo = _grow_f(out_lo, n_out + 1)
                out_hi = _grow_f(out_hi, n_out + 1)
            out_lo[n_out] = lo
            out_hi[n_out] = hi
            n_out += 1
            continue
        if _covered(lo, hi, olo, ohi, pool, s0, cnt):
            continue
        axis, plane = _split_plane(lo, hi, olo, ohi, pool, s0, cnt, faces)
        # left child [lo, hi with hi[axis] = plane], right child [lo with lo[axis] = plane, hi]
        nl, nr = _partition(olo, ohi, pool, s0, cnt, axis, plane, tmp_l, tmp_r)
        if s0 + nl + nr > pool.shape[0]:
            pool = _grow_i(pool, s0 + nl + nr)
        pool[s0: s0 + nl] = tmp_l[:nl]
        pool[s0 + nl: s0 + nl + nr] = tmp_r[:nr]
        if top + 2 > st_lo.shape[0]:
            st_lo = _grow_f(st_lo, top + 2)
            st_hi = _grow_f(st_hi, top + 2)
            st_start = _grow_i(st_start, top + 2)
            st_count = _grow_i(st_count, top + 2)
        # pushed left then right, as the reference does (so the right child is taken next)
        st_lo[top] = lo
        st_hi[top] = hi
        st_hi[top, axis] = plane
        st_start[top] = s0
        st_count[top] = nl
        st_lo[top + 1] = lo
        st_lo[top + 1, axis] = plane
        st_hi[top + 1] = hi
        st_start[top + 1] = s0 + nl
        st_count[top + 1] = nr
        top += 2
    ctr[0] = top
    ctr[1] = n_out
    return pool, st_lo, st_hi, st_start, st_count, out_lo, out_hi


def merge(lo: np.ndarray, hi: np.ndarray, deadline: float = np.inf) -> tuple[np.ndarray, np.ndarray, bool]:
    """Merge boxes that share a whole face (the same extent on the other two axes), axis by axis, until none
    is left (sort-based: one lexsort and one pass of runs per axis and round). Returns lo, hi and whether it
    finished before `deadline` (time.perf_counter(); looked at before each pass)."""
    lo, hi = np.array(lo, float), np.array(hi, float)
    changed = True
    while changed and len(lo) > 1:
        changed = False
        for axis in range(3):
            if time.perf_counter() > deadline:
                return lo, hi, False
            o = [k for k in range(3) if k != axis]
            order = np.lexsort((lo[:, axis], hi[:, o[1]], hi[:, o[0]], lo[:, o[1]], lo[:, o[0]]))
            lo, hi = lo[order], hi[order]
            same = np.all(lo[1:, o] == lo[:-1, o], axis=1) & np.all(hi[1:, o] == hi[:-1, o], axis=1) & \
                (lo[1:, axis] == hi[:-1, axis])
            if not same.any():
                continue
            changed = True
            first = np.flatnonzero(np.concatenate([[True], ~same]))
            last = np.concatenate([first[1:] - 1, [len(lo) - 1]])
            new_lo, new_hi = lo[first].copy(), hi[first].copy()
            new_hi[:, axis] = hi[last, axis]
            lo, hi = new_lo, new_hi
    return lo, hi, True


@kernel("f8[:,:] f8[:,:] i8 i8 i8 i8[:] i8[:] -> i8[:] i8[:] f8[:]")
def _touching(lo, hi, axis, o0, o1, by_hi, by_lo):
    """Pairs (i, j) with hi[i, axis] == lo[j, axis] whose faces overlap with positive area, and the areas.
    by_hi / by_lo: the box indices sorted by hi[:, axis] / lo[:, axis]."""
    n = lo.shape[0]
    cap = max(16, 4 * n)
    pi = np.empty(cap, dtype=np.int64)
    pj = np.empty(cap, dtype=np.int64)
    ar = np.empty(cap)
    m = 0
    a = b = 0
    while a < n and b < n:
        v = hi[by_hi[a], axis]
        u = lo[by_lo[b], axis]
        if v < u:
            a += 1
            continue
        if u < v:
            b += 1
            continue
        a1 = a
        while a1 < n and hi[by_hi[a1], axis] == v:
            a1 += 1
        b1 = b
        while b1 < n and lo[by_lo[b1], axis] == v:
            b1 += 1
        for p in range(a, a1):
            i = by_hi[p]
            for q in range(b, b1):
                j = by_lo[q]
                w0 = min(hi[i, o0], hi[j, o0]) - max(lo[i, o0], lo[j, o0])
                if w0 <= 0:
                    continue
                w1 = min(hi[i, o1], hi[j, o1]) - max(lo[i, o1], lo[j, o1])
                if w1 <= 0:
                    continue
                if m == cap:
                    pi = _grow_i(pi, m + 1)
                    pj = _grow_i(pj, m + 1)
                    ar2 = np.empty(pi.shape[0])
                    ar2[:m] = ar[:m]
                    ar = ar2
                    cap = pi.shape[0]
                pi[m] = i
                pj[m] = j
                ar[m] = w0 * w1
                m += 1
        a, b = a1, b1
    return pi[:m].copy(), pj[:m].copy(), ar[:m].copy()


def adjacency(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairs of boxes sharing a face of positive area (m, 2), and that area (m,) m^2: per axis, the boxes'
    upper and lower faces are swept in sorted order and matched where they lie on one plane. Ordered as the
    reference (tests/reference_freespace.py): by axis, then the upper box j, then the lower box i."""
    pairs, areas = [], []
    for axis in range(3):
        o0, o1 = [k for k in range(3) if k != axis]
        by_hi = np.argsort(hi[:, axis], kind="stable")
        by_lo = np.argsort(lo[:, axis], kind="stable")
        i, j, a = _touching(lo, hi, axis, o0, o1, by_hi, by_lo)
        order = np.lexsort((i, j))
        pairs.append(np.column_stack([i[order], j[order]]))
        areas.append(a[order])
    return np.concatenate(pairs).astype(int).reshape(-1, 2), np.concatenate(areas).astype(float)


@kernel("f8[:,:] f8[:,:] f8[:,:] f8 -> i8[:]")
def locate(P, lo, hi, eps):
    """Index of the first box (closed, eps m wider) holding each point of P (k, 3), or -1 (k,)."""
    out = np.full(P.shape[0], -1, dtype=np.int64)
    for p in range(P.shape[0]):
        x, y, z = P[p, 0], P[p, 1], P[p, 2]
        for k in range(lo.shape[0]):
            if lo[k, 0] - eps <= x <= hi[k, 0] + eps and lo[k, 1] - eps <= y <= hi[k, 1] + eps and \
                    lo[k, 2] - eps <= z <= hi[k, 2] + eps:
                out[p] = k
                break
    return out


@kernel("f8[:,:] f8[:,:] f8[:] f8[:] -> f8[:,:]")
def nearest_on_faces(flo, fhi, a, b):
    """The point of each face (box lo, hi (m, 3)) nearest the segment a-b (3,): (m, 3). dist(a + t (b - a),
    box) is convex in t, so a ternary search over t finds it (60 steps: (2/3)^60 ~ 3e-11 of the segment)."""
    m = flo.shape[0]
    out = np.empty((m, 3))
    d = b - a
    for f in range(m):
        lo_t, hi_t = 0.0, 1.0
        for _ in range(60):
            t1 = lo_t + (hi_t - lo_t) / 3
            t2 = hi_t - (hi_t - lo_t) / 3
            e1 = e2 = 0.0
            for ax in range(3):
                x1 = a[ax] + t1 * d[ax]
                x2 = a[ax] + t2 * d[ax]
                g1 = min(max(x1, flo[f, ax]), fhi[f, ax]) - x1
                g2 = min(max(x2, flo[f, ax]), fhi[f, ax]) - x2
                e1 += g1 * g1
                e2 += g2 * g2
            if e1 <= e2:
                hi_t = t2
            else:
                lo_t = t1
        t = (lo_t + hi_t) / 2
        for ax in range(3):
            out[f, ax] = min(max(a[ax] + t * d[ax], flo[f, ax]), fhi[f, ax])
    return out


@kernel("f8[:,:] i8[:] i8[:] i8 -> i8[:] i8[:] f8[:]")
def clique_edges(pts, pt_box0, pt_box1, n_boxes):
    """The point graph's edges: two points are joined when a box holds both (each point lies on a face of at
    most two boxes, pt_box0 and pt_box1, -1 for none). Every pair once (a pair on one face, so in both its
    boxes, is emitted from the first), weighted by its distance (m, floored at 1e-9: a sparse graph reads 0 as
    no edge). Returns rows, cols, weights."""
    n = pts.shape[0]
    counts = np.zeros(n_boxes + 1, dtype=np.int64)
    for p in range(n):
        counts[pt_box0[p] + 1] += 1
        if pt_box1[p] >= 0 and pt_box1[p] != pt_box0[p]:
            counts[pt_box1[p] + 1] += 1
    starts = np.cumsum(counts)
    members = np.empty(starts[n_boxes], dtype=np.int64)
    fill = starts[:n_boxes].copy()
    for p in range(n):
        members[fill[pt_box0[p]]] = p
        fill[pt_box0[p]] += 1
        if pt_box1[p] >= 0 and pt_box1[p] != pt_box0[p]:
            members[fill[pt_box1[p]]] = p
            fill[pt_box1[p]] += 1
    total = 0
    for k in range(n_boxes):
        c = starts[k + 1] - starts[k]
        total += c * (c - 1) // 2
    rows = np.empty(total, dtype=np.int64)
    cols = np.empty(total, dtype=np.int64)
    wts = np.empty(total)
    e = 0
    for k in range(n_boxes):
        for u in range(starts[k], starts[k + 1]):
            p = members[u]
            for v in range(starts[k], u):
                q = members[v]
                # the same two boxes: the pair is on one face; emit it from that face's first box only
                if pt_box0[p] == pt_box0[q] and pt_box1[p] == pt_box1[q] and pt_box1[p] >= 0 and \
                        pt_box1[p] != pt_box0[p] and k != pt_box0[p]:
                    continue
                dx = pts[p, 0] - pts[q, 0]
                dy = pts[p, 1] - pts[q, 1]
                dz = pts[p, 2] - pts[q, 2]
                rows[e] = p
                cols[e] = q
                wts[e] = math.sqrt(dx * dx + dy * dy + dz * dz) + 1e-9
                e += 1
    return rows[:e].copy(), cols[:e].copy(), wts[:e].copy()


@kernel("i8 i8[:] i8[:] f8[:] -> i8[:] i8[:] f8[:]")
def _undirected(n, rows, cols, wts):
    """The undirected graph of the edges rows[e] - cols[e] (weights wts) as adjacency lists: starts (n + 1,),
    neighbours and weights (each edge listed at both ends, in edge order)."""
    counts = np.zeros(n + 1, dtype=np.int64)
    for e in range(rows.shape[0]):
        counts[rows[e] + 1] += 1
        counts[cols[e] + 1] += 1
    starts = np.cumsum(counts)
    nbr = np.empty(starts[n], dtype=np.int64)
    w = np.empty(starts[n])
    fill = starts[:n].copy()
    for e in range(rows.shape[0]):
        a, b = rows[e], cols[e]
        nbr[fill[a]], w[fill[a]] = b, wts[e]
        fill[a] += 1
        nbr[fill[b]], w[fill[b]] = a, wts[e]
        fill[b] += 1
    return starts, nbr, w


@kernel()
def _sift_down(keys, vals, size, i):
    while True:
        c = 2 * i + 1
        if c >= size:
            return
        if c + 1 < size and keys[c + 1] < keys[c]:
            c += 1
        if keys[c] >= keys[i]:
            return
        keys[i], keys[c] = keys[c], keys[i]
        vals[i], vals[c] = vals[c], vals[i]
        i = c


@kernel()
def _sift_up(keys, vals, i):
    while i > 0:
        p = (i - 1) // 2
        if keys[p] <= keys[i]:
            return
        keys[i], keys[p] = keys[p], keys[i]
        vals[i], vals[p] = vals[p], vals[i]
        i = p


@kernel("i8 i8[:] i8[:] f8[:] i8 i8 -> f8[:] i8[:]")
def dijkstra(n, rows, cols, wts, source, target):
    """Shortest path lengths (inf: unreachable) from source over the undirected graph of n nodes with edges
    rows[e] - cols[e] of weights wts[e] > 0, and each node's predecessor on its path (-9999 for none, as
    scipy.sparse.csgraph.dijkstra); a binary heap with lazy deletion. target >= 0: stop once its path is final
    (the other nodes' values are then partial)."""
    starts, nbr, w = _undirected(n, rows, cols, wts)
    dist = np.full(n, np.inf)
    pred = np.full(n, -9999, dtype=np.int64)
    done = np.zeros(n, dtype=np.bool_)
    keys = np.empty(nbr.shape[0] + 1)
    vals = np.empty(nbr.shape[0] + 1, dtype=np.int64)
    dist[source] = 0.0
    keys[0], vals[0], size = 0.0, source, 1
    while size > 0:
        d, u = keys[0], vals[0]
        size -= 1
        keys[0], vals[0] = keys[size], vals[size]
        _sift_down(keys, vals, size, 0)
        if done[u]:
            continue
        done[u] = True
        if u == target:
            break
        for j in range(starts[u], starts[u + 1]):
            v = nbr[j]
            nd = d + w[j]
            if not done[v] and nd < dist[v]:
                dist[v] = nd
                pred[v] = u
                keys[size], vals[size] = nd, v
                _sift_up(keys, vals, size)
                size += 1
    return dist, pred


@kernel("i8 i8[:] i8[:] -> i8[:]")
def components(n, rows, cols):
    """The connected-component label of each of n nodes of the undirected graph of edges rows[e] - cols[e]:
    0, 1, ... in the order of each component's smallest node (union-find with path halving)."""
    parent = np.arange(n)
    for e in range(rows.shape[0]):
        a, b = rows[e], cols[e]
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        while parent[b] != b:
            parent[b] = parent[parent[b]]
            b = parent[b]
        if a != b:
            parent[max(a, b)] = min(a, b)
    label = np.empty(n, dtype=np.int64)
    m = 0
    for i in range(n):  # a root is its component's smallest node (roots are always the smaller of two)
        r = i
        while parent[r] != r:
            r = parent[r]
        if r == i:
            label[i] = m
            m += 1
        else:
            label[i] = label[r]
    return label


def load() -> None:
    """Load (or compile once per machine) the split and adjacency kernels."""
    z = np.zeros(3)
    u = np.ones(3)
    split(z, u, np.full((1, 3), 0.25), np.full((1, 3), 0.5), np.inf)
    adjacency(np.zeros((2, 3)), np.array([[1.0, 1, 1], [2, 1, 1]]))
    lo, hi, a, b = np.zeros((1, 3)), np.ones((1, 3)), np.zeros(3), np.ones(3)
    frozen = [x.copy() for x in (lo, hi, a, b)]
    for x in frozen:  # read-only as the planner passes them (a free space's boxes, a query's points): numba's
        x.setflags(write=False)  # JIT types read-only arrays apart
    locate(np.zeros((1, 3)), lo, hi, 1e-12)
    locate(np.zeros((1, 3)), frozen[0], frozen[1], 1e-12)
    nearest_on_faces(lo, hi, a, b)
    nearest_on_faces(lo, hi, frozen[2], frozen[3])
    clique_edges(np.zeros((2, 3)), np.zeros(2, np.int64), np.full(2, -1, np.int64), 1)
    dijkstra(2, np.zeros(1, np.int64), np.ones(1, np.int64), np.ones(1), 0, 1)
    components(2, np.zeros(1, np.int64), np.ones(1, np.int64))
