"""The QP of one QPStructure in Clarabel's own API, resident and re-loaded per instance, with sensitivities.

Unknowns per instance: the local control points d (3 axes x nx) and the factored cost rows y = W L d (3 x ny),
so the objective is ||y||^2 (P = 2 I on y, far better conditioned than d' L'W^2 L d). Constraints, in Clarabel's
form A x + s = b, s in K:

    zero cone     y - W L d = 0,  A_eq(T) d = B             (cost rows, ends, waypoints, continuity)
    nonnegative   G d <= hi,  -G d <= -lo                   (corridor boxes, free bounds, per-axis limits)
    SOC (dim 4)   (t_k, K_k d_x, K_k d_y, K_k d_z)          (Euclidean speed / acceleration limits)

With slack=True (the time allocation's model) every cone bound gets a relative slack of its piece,
t_k (1 + sigma_i), sigma >= 0, priced quadratically in the objective (penalty x sum sigma^2): the problem is
then feasible for every T and its optimal value is finite and smooth, so the outer loop never meets a wall of
infeasible durations. A T with sigma > 0 becomes feasible by scaling all durations by (1 + max sigma) (speeds
scale by 1/k, accelerations by 1/k^2, continuity is kept), which the allocation does at its end.

Every nonzero of A comes from one source: a constant, a cost row's sqrt weight, or a continuity row's a or b,
so loading an instance is one gather-multiply into the stored CSC values and `solver.update` (no new solver,
no new symbolic factorisation). The structure of A never changes within one model.

Sensitivity (envelope theorem): with x*, z* the primal and dual solutions, the optimal objective J*(T) has
    dJ*/dT_i = z*' (dA/dT_i x* - db/dT_i)
(the Lagrangian's partial derivative; Clarabel's Lagrangian is 1/2 x'Px + q'x + z'(Ax - b), z in K*).
The cost weights, the continuity scalings and the limit bounds are the only entries that depend on T.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from .._lazy import lazy_module
from ..status import ClarabelStatus, SolverStatus
from .qp import QPNumbers, QPStructure
from .sparse_lu import sparse_lu

sp = lazy_module("scipy.sparse")  # imported when first used (a `plan` imports this module, never runs it)

TOL = 1e-9
PROBE = 24  # the curvature's solves on a corridor of more pieces (ConicModel._reduced_hessian)
SMOOTH = 3.0  # the curvature's smoothing (ConicModel.curvature); re-solves of the allocation on maps 1-4 and the
# forest (boxes paths): 0 (the active set's own): 133 (map3 stopped at 24.8 s for 21.8); 1e-3: 142; 1e-1: 142;
# 1: 109 (the forest 1 % longer); 3: 113; 10: 108


@dataclass(frozen=True, eq=False)
class ConicSolution:
    """One solve: X (nx, 3) control points in local coordinates (add QPNumbers.origin) or None, status,
    iterations, times (s), the objective in SI units (the integral of the squared derivative), its gradient
    with respect to the durations (N,), and the relative duality gap; bound: the Lagrange dual objective
    -1/2 x'Px - b'z at the solver's x and z (SI; a lower bound on the optimum to within dual_residual,
    ||Px + A'z|| relative to max(1, ||A'z||)); slack: the limits' relative slack per piece (slack models), 0 when
    met; ratio: per piece, the largest of ||v control point|| / vmax and sqrt(||a control point|| / amax) (the time
    scaling that would make the piece's own limits just bind); piece_cost: the cost of each piece (SI)."""

    X: np.ndarray | None
    status: str
    iterations: int
    solve_time: float
    model_time: float
    cost: float
    grad: np.ndarray | None
    gap: float
    slack: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ratio: np.ndarray = field(default_factory=lambda: np.zeros(0))
    piece_cost: np.ndarray = field(default_factory=lambda: np.zeros(0))
    bound: float | None = None
    dual_residual: float = float("nan")
    kkt: tuple | None = field(default=None, repr=False)  # (model, num, x, z, s, data, P, scale): for curvature()
    power_cost: tuple = ()  # ((p, the cost of each piece's rows whose weight goes as T^p (N,) SI), ...)

    def curvature(self, smooth: float = SMOOTH) -> np.ndarray | None:
        """d^2 J* / d(log T)^2 (N, N) in SI cost units at this solution (the KKT sensitivity, ConicModel.curvature;
        smooth: its smoothing over limits about to bind, 0 for the active set's own), or None when it cannot be
        had (no gradient was asked for, or a singular KKT system)."""
        if self.kkt is None:
            return None
        return self.kkt[0].curvature(*self.kkt[1:], smooth=smooth)


class ConicModel:
    """A resident Clarabel solver for every instance of one structure (built on first use, kept in st.extra)."""

    def __init__(self, st: QPStructure, num: QPNumbers, time_limit: float | None = None, slack: bool = False,
                 tol: float = TOL, refine: bool = True, regularization: float | None = None,
                 equilibrate: bool = True):
        t0 = time.perf_counter()
        self.st = st
        nx, ny = st.n_vars, st.L.shape[0]
        self.nx, self.ny = nx, ny
        m_eq = st.A_C.shape[0]
        self.slack = bool(slack and st.n_cones)
        ns = st.n_pieces if self.slack else 0
        self.sig0 = 3 * (nx + ny)  # first slack variable
        # multiplier vector: [sqrt_w (ny), a (m_eq), b (m_eq), 1, cone bounds (n_cones)]
        self.off_a, self.off_b, self.one = ny, ny + m_eq, ny + 2 * m_eq
        self.off_t = self.one + 1
        # inequalities: keep the sides that are finite in this instance (the mask is part of the structure)
        self.up = np.isfinite(num.hi)
        self.dn = np.isfinite(num.lo)
        rows, cols, vals, src, n_nonneg = self._entries(ns)
        order = np.lexsort((rows, cols))
        self.rows, self.cols, self.vals, self.src = rows[order], cols[order], vals[order], src[order]
        if np.any((np.diff(self.cols) == 0) & (np.diff(self.rows) == 0)):
            raise AssertionError("conic model: an entry of A has two sources")
        n = 3 * (nx + ny) + ns
        self.n = n
        self.indptr = np.concatenate([[0], np.cumsum(np.bincount(self.cols, minlength=n))])
        import clarabel

        self.cones = [clarabel.ZeroConeT(self.n_zero)]
        if n_nonneg:
            self.cones.append(clarabel.NonnegativeConeT(n_nonneg))
        self.cones += [clarabel.SecondOrderConeT(4)] * st.n_cones
        ys = np.arange(3 * nx, n)  # y then sigma: P = diag(2 (y), 2 penalty / cost_scale (sigma))
        self.P = sp.csc_matrix((np.full(len(ys), 2.0), (ys, ys)), shape=(n, n))
        self.settings = _clarabel_settings(tol, refine, regularization, equilibrate, time_limit)
        self.refine = bool(refine)
        self.regularization = regularization
        self.retry = None  # the same model more regularised, for a solve that failed numerically
        self.robust = None  # regularised, without equilibration: for an answer Clarabel calls almost solved
        self.equilibrate = bool(equilibrate)
        self.args = (time_limit, slack, tol, refine)
        self.solver = None
        self.build_time = time.perf_counter() - t0

    def _entries(self, ns: int):
        """The entries of A in coordinates, each with its source in the multiplier vector (_data), in row blocks:
        the zero cone (cost rows, then equalities: sets n_zero and eq_row0), the nonnegative rows (finite
        inequality sides, sigma >= 0), the cones (sets cone_row0 and m). Returns rows, cols, vals, src and the
        number of nonnegative rows."""
        st, nx, ny = self.st, self.nx, self.ny
        rows, cols, vals, src = [], [], [], []
        row = 0

        def put(r, c, v, s):
            rows.append(np.asarray(r))
            cols.append(np.asarray(c))
            vals.append(np.asarray(v, float))
            src.append(np.broadcast_to(np.asarray(s), np.shape(r)).copy())

        Lc = st.L.tocoo()
        for ax in range(3):  # y - W L d = 0
            put(row + np.arange(ny), 3 * nx + ax * ny + np.arange(ny), np.ones(ny), self.one)
            put(row + Lc.row, ax * nx + Lc.col, -Lc.data, Lc.row)
            row += ny
        self.eq_row0 = row
        for ax in range(3):  # A_C + diag(a) A_L + diag(b) A_R
            for M, base in ((st.A_C.tocoo(), None), (st.A_L.tocoo(), self.off_a), (st.A_R.tocoo(), self.off_b)):
                put(row + M.row, ax * nx + M.col, M.data, self.one if base is None else base + M.row)
            row += st.A_C.shape[0]
        self.n_zero = row
        Gc = st.G.tocoo()
        n_nonneg = 0
        for ax in range(3):
            for side, mask in ((1.0, self.up[:, ax]), (-1.0, self.dn[:, ax])):
                keep = mask[Gc.row]
                idx = np.cumsum(mask) - 1  # new row of each kept G row
                put(row + idx[Gc.row[keep]], ax * nx + Gc.col[keep], side * Gc.data[keep], self.one)
                row += int(mask.sum())
                n_nonneg += int(mask.sum())
        if ns:  # sigma >= 0
            put(row + np.arange(ns), self.sig0 + np.arange(ns), -np.ones(ns), self.one)
            row += ns
            n_nonneg += ns
        # cones: rows (t, x, y, z) per cone; s = b - A x = (t_k, K_k d) means A = -K on the axis rows
        self.cone_row0 = row
        Kc = st.K.tocoo()
        for ax in range(3):
            put(row + 4 * Kc.row + 1 + ax, ax * nx + Kc.col, -Kc.data, self.one)
        if ns:  # t_k (1 + sigma_i): the entry on sigma_i is -t_k
            k = np.arange(st.n_cones)
            put(row + 4 * k, self.sig0 + st.cone_ref, -np.ones(st.n_cones), self.off_t + k)
        row += 4 * st.n_cones
        self.m = row
        return (np.concatenate(rows), np.concatenate(cols), np.concatenate(vals),
                np.concatenate(src).astype(int), n_nonneg)

    def matches(self, num: QPNumbers) -> bool:
        """True when num has the finite-bound pattern this model was built for."""
        return bool(np.array_equal(np.isfinite(num.hi), self.up) and np.array_equal(np.isfinite(num.lo), self.dn))

    def _data(self, num: QPNumbers) -> tuple[np.ndarray, np.ndarray]:
        mult = np.concatenate([num.sqrt_w, num.a, num.b, [1.0], num.cone_t])
        data = self.vals * mult[self.src]
        b = np.zeros(self.m)
        b[self.eq_row0: self.eq_row0 + 3 * len(num.a)] = num.B.T.reshape(-1)
        parts = []
        for ax in range(3):
            parts += [num.hi[self.up[:, ax], ax], -num.lo[self.dn[:, ax], ax]]
        ineq = np.concatenate(parts) if parts else np.zeros(0)
        start = self.eq_row0 + 3 * len(num.a)
        b[start: start + len(ineq)] = ineq
        b[self.cone_row0: self.m: 4] = num.cone_t
        return data, b

    def solve(self, num: QPNumbers, gradient: bool = False, penalty: float = 0.0,
              cost_ref: float | None = None) -> ConicSolution:
        """Load num into the resident solver and solve; with gradient, also dJ/dT (N,) in SI units.

        penalty: the price (SI cost units) of the squared relative slack of a piece's limits (slack models,
        > 0); the reported cost then includes penalty x sum(sigma^2), and `slack` holds sigma (N,).
        cost_ref: the cost (SI) the solver's objective is divided by, so that it is O(1) (tolerances are then
        relative to the cost that matters); default the instance's weight scale."""
        import clarabel

        t0 = time.perf_counter()
        data, b = self._data(num)
        scale = float(cost_ref) if cost_ref else num.cost_scale
        P = self.P.data.copy()
        P[: 3 * self.ny] = 2.0 * num.cost_scale / scale
        if self.slack:
            if not penalty > 0:
                raise ValueError("a slack model needs a penalty > 0")
            P[3 * self.ny:] = 2.0 * penalty / scale
        if self.solver is not None and not 0.1 <= scale / self._scale0 <= 10.0:
            # Clarabel keeps the equilibration of the data it was set up with through later updates; an
            # objective scaled very differently (a retry at another cost scale) gets a solver of its own (on
            # map1's fixed-duration instance a retry on the old equilibration stayed uncertified, gap 5e-4; a
            # fresh one certifies, gap 4e-10)
            self.solver = None
        if self.solver is None:
            self._scale0 = scale
            A = sp.csc_matrix((data, self.rows, self.indptr), shape=(self.m, self.n))
            Pm = sp.csc_matrix((P, self.P.indices, self.P.indptr), shape=self.P.shape)
            self.solver = clarabel.DefaultSolver(Pm, np.zeros(self.n), A, b, self.cones, self.settings)
        else:
            self.solver.update(A=data, b=b, P=P)
        model_time = time.perf_counter() - t0
        t1 = time.perf_counter()
        sol = self.solver.solve()
        solve_time = time.perf_counter() - t1
        status = str(sol.status)
        ok = status in ClarabelStatus.SOLUTION_PRESENT
        if not ok and self.regularization is None and status in ClarabelStatus.RETRYABLE:
            # many speed cones active at once (a straight run at v_max: every velocity control point on the
            # cone's rim) leave the KKT system nearly singular; static regularisation 1e-7 (Clarabel's default
            # 1e-8) gets through (maps/city.json); a final solve's retry is also not equilibrated (the
            # configuration an almost-solved answer goes to below: on the city the equilibrated retry stalled
            # almost solved and went on to it, 3.5 s for the final solve, 1.9 s straight to it)
            if self.retry is None:
                self.retry = ConicModel(self.st, num, *self.args, regularization=1e-7, equilibrate=bool(self.slack))
            out = self.retry.solve(num, gradient, penalty, cost_ref)
            return replace(out, solve_time=out.solve_time + solve_time, model_time=out.model_time + model_time)
        if not ok:
            return ConicSolution(None, _STATUS.get(status, status.lower()), int(sol.iterations), solve_time,
                                 model_time, float("nan"), None, float("nan"))
        out = self._solution(sol, num, data, b, P, scale, gradient, solve_time, model_time, status)
        if status == ClarabelStatus.ALMOST_SOLVED and not self.slack and self.equilibrate:
            # a long corridor (maps/city.json, 209 pieces): with Ruiz equilibration Clarabel stalls at 152
            # iterations, its dual residual 2.9e-6, not certifiable; regularised 1e-7 without equilibration it
            # gets there in 41 (gap 1.6e-9, dual residual 4e-11). The better of the two answers is kept.
            if self.robust is None:
                self.robust = ConicModel(self.st, num, *self.args, regularization=1e-7, equilibrate=False)
            other = self.robust.solve(num, gradient, penalty, cost_ref)
            spent = dict(solve_time=out.solve_time + other.solve_time, model_time=out.model_time + other.model_time)
            if other.X is not None and max(other.gap, other.dual_residual) < max(out.gap, out.dual_residual):
                return replace(other, **spent)
            return replace(out, **spent)
        return out

    def _solution(self, sol, num: QPNumbers, data, b, P, scale: float, gradient: bool, solve_time: float,
                  model_time: float, status: str) -> ConicSolution:
        """The ConicSolution of a solved instance: control points, cost, gradient, gap, dual bound, slack,
        limit ratios and piece costs (SI)."""
        x = np.asarray(sol.x)
        sigma = np.maximum(x[self.sig0:], 0.0) if self.slack else np.zeros(0)
        d = x[: 3 * self.nx].reshape(3, -1).T
        X = d
        obj, dual = float(sol.obj_val), float(sol.obj_val_dual)
        gap = abs(obj - dual) / max(1.0, abs(obj))
        # the dual bound computed here from x and z (not the solver's own report): -1/2 x'Px - b'z, and how far
        # the stationarity Px + A'z = 0 (q = 0) holds
        z = np.asarray(sol.z)
        A = sp.csc_matrix((data, self.rows, self.indptr), shape=(self.m, self.n))
        Px = sp.csc_matrix((P, self.P.indices, self.P.indptr), shape=self.P.shape) @ x
        Atz = A.T @ z
        bound = (-0.5 * float(x @ Px) - float(b @ z)) * scale
        dual_res = float(np.abs(Px + Atz).max()) / max(1.0, float(np.abs(Atz).max()))
        grad = self._gradient(num, x, np.asarray(sol.z)) * scale if gradient else None
        ratio = np.zeros(0)
        if self.st.n_cones:
            norms = np.linalg.norm(self.st.K @ d, axis=1) / num.cone_t
            norms = np.where(self.st.cone_kind == 3, np.sqrt(norms), norms)
            ratio = np.zeros(self.st.n_pieces)
            np.maximum.at(ratio, self.st.cone_ref, norms)
        y = x[3 * self.nx: 3 * (self.nx + self.ny)].reshape(3, -1)
        yy = np.sum(y**2, axis=0)
        piece_cost = np.bincount(self.st.cost_rows, weights=yy, minlength=self.st.n_pieces)
        powers = np.unique(self.st.cost_power)
        power_cost = ((float(powers[0]), piece_cost * num.cost_scale),) if len(powers) == 1 else tuple(
            (float(p), np.bincount(self.st.cost_rows[on], weights=yy[on], minlength=self.st.n_pieces)
             * num.cost_scale) for p in powers for on in [self.st.cost_power == p])
        kkt = (self, num, x, z, np.asarray(sol.s), data, P, scale) if gradient else None
        said = SolverStatus.OPTIMAL if status == ClarabelStatus.SOLVED else SolverStatus.OPTIMAL_INACCURATE
        return ConicSolution(X, said, int(sol.iterations),
                             solve_time, model_time, obj * scale, grad, gap, sigma, ratio,
                             piece_cost * num.cost_scale, bound, dual_res, kkt, power_cost)

    def _dependence(self, num: QPNumbers):
        """How the T-dependent numbers depend on u = log T: every one is a constant times exp(c' u) with at most
        two pieces in c. For the multipliers of A (the vector _data gathers): pieces (n_mult, 2) and
        coefficients (n_mult, 2); for the entries of b: rows, values, pieces and coefficients."""
        st = self.st
        T = num.durations
        n_mult = self.off_t + st.n_cones
        mp = np.zeros((n_mult, 2), int)
        mc = np.zeros((n_mult, 2))
        mp[: self.ny, 0] = st.cost_rows  # sqrt(c T^p / s)
        mc[: self.ny, 0] = 0.5 * st.cost_power
        cont = st.eq_kind == 2
        if np.any(cont):
            e = np.flatnonzero(cont)
            i, j = st.eq_ref[e], st.eq_ord[e].astype(float)
            big = (T[i] / T[i + 1]) ** j > 1
            # a = rho^-j where rho^j > 1, b = rho^j where rho^j <= 1 (else the constant 1); rho = T_i / T_{i+1}
            for off, on, sign in ((self.off_a, big, -1.0), (self.off_b, ~big, 1.0)):
                q = off + e[on]
                mp[q, 0], mp[q, 1] = i[on], i[on] + 1
                mc[q, 0], mc[q, 1] = sign * j[on], -sign * j[on]
        if st.n_cones:
            q = self.off_t + np.arange(st.n_cones)
            mp[q, 0] = st.cone_ref
            mc[q, 0] = np.where(st.cone_kind == 3, 2.0, 1.0)
        rows, vals, pieces, coef = [], [], [], []
        if st.n_cones:  # cone bounds t_k
            rows.append(self.cone_row0 + 4 * np.arange(st.n_cones))
            vals.append(num.cone_t)
            pieces.append(st.cone_ref)
            coef.append(np.where(st.cone_kind == 3, 2.0, 1.0))
        lim = np.isin(st.in_kind, (2, 3))
        if np.any(lim):  # per-axis limit rows: hi = bound(T), -lo = bound(T)
            pos = self.eq_row0 + 3 * len(num.a)
            bound = np.where(st.in_kind == 2, st.settings.vmax or 0.0,
                             (st.settings.amax or 0.0) * T[st.in_ref]) * T[st.in_ref]
            for ax in range(3):
                for mask in (self.up[:, ax], self.dn[:, ax]):
                    sel = lim[mask]
                    rows.append(pos + np.flatnonzero(sel))
                    vals.append(bound[mask][sel])
                    pieces.append(st.in_ref[mask][sel])
                    coef.append(np.where(st.in_kind[mask][sel] == 3, 2.0, 1.0))
                    pos += int(mask.sum())
        def cat(v, t):
            return np.concatenate(v).astype(t) if v else np.zeros(0, t)

        return mp, mc, (cat(rows, int), cat(vals, float), cat(pieces, int), cat(coef, float))

    def _curvature_pattern(self):
        """What curvature() needs of A's fixed pattern, computed once per model: A's entries (CSC order) by row
        block (zero, nonnegative, cones), and for the cone entries their cone k and row i within the cone."""
        if getattr(self, "_cpat", None) is None:
            lo, c0 = self.n_zero, self.cone_row0
            r = self.rows
            flat = r < c0
            cone = ~flat
            k = (r[cone] - c0) // 4
            self._cpat = (np.flatnonzero(flat), np.flatnonzero(cone), k, (r[cone] - c0) - 4 * k, lo, c0)
        return self._cpat

    def curvature(self, num: QPNumbers, x, z, s, data, P, scale: float, smooth: float = SMOOTH) -> np.ndarray | None:
        """The Hessian of the optimal value J*(u), u = log T (N, N), SI cost units, at a solution (x, z, s).

        J*(u) = l(w(u), u) with the Lagrangian l = 1/2 x'Px + z'(A(u) x - b(u)) and w = (x, z) solving the KKT
        conditions G(w, u) = 0: Px + A'z = 0, Ax + s - b = 0 and the complementarity of s and z, linearised as
        ds = -H dz (below). Then d^2 J*/du^2 = l_uu - R' K^-1 R with K = [[P, A'], [A, -H]] and
        R = dG/du = [dA'/du z; dA/du x - db/du]; every T-dependent number is a constant times exp(c'u)
        (_dependence), so the derivatives of A and b are exact. With smooth = 0 this is the active set's own
        curvature (checked against central differences of the duals' gradient in tests/test_allocation.py);
        smooth > 0 spreads it over the limits within reach (_complementarity). One sparse LU of K, N right-hand
        sides; every matrix is assembled from coordinate lists of A's fixed pattern (_curvature_pattern), so the
        cost is mostly the LU's (per call 6-27 % less than with sparse row blocks and products: 9.0 against
        11.5 ms on map2, 28.4 against 30.5 ms on map3's RRT* path, 33.2 against 35.1 ms on the forest)."""
        Luu, Rx, Rz = self._derivatives(num, x, z, data)
        h, Ar, Rr = self._complementarity(x, z, s, data, P, Rz, smooth)
        return self._reduced_hessian(Luu, Rx, h, Ar, Rr, P, scale)

    def _derivatives(self, num: QPNumbers, x, z, data):
        """The Lagrangian's second derivative l_uu (N, N) and R = dG/du: its rows on x, dA'/du z (n, N, sparse), and
        on z, dA/du x - db/du in coordinates (rows, pieces, values) of the model's rows."""
        N, n = self.st.n_pieces, self.n
        mp, mc, (br, bv, bp, bc) = self._dependence(num)
        e_src = self.src
        zx = z[self.rows] * data * x[self.cols]  # per entry of A: z_row A_e x_col
        # l_uu: sum over entries q c c' (A) and - z_row b_row c c' (b)
        on = np.flatnonzero(np.any(mc[e_src] != 0, axis=1))  # the entries of A that depend on T
        src, zxo = e_src[on], zx[on]
        idx, val = [], []
        for a_ in range(2):
            for b_ in range(2):
                idx.append(mp[src, a_] * N + mp[src, b_])
                val.append(zxo * mc[src, a_] * mc[src, b_])
        idx.append(bp * N + bp)
        val.append(-z[br] * bv * bc * bc)
        Luu = np.bincount(np.concatenate(idx), np.concatenate(val), minlength=N * N).reshape(N, N)
        xr, xc, xv = [], [], []  # Rx in coordinates (duplicates summed)
        zr, zc, zv = [], [], []
        rows_on, cols_on, dat_on = self.rows[on], self.cols[on], data[on]
        for a_ in range(2):
            c = mc[src, a_]
            nz = c != 0
            k = mp[src[nz], a_]
            xr.append(cols_on[nz])
            xc.append(k)
            xv.append(z[rows_on[nz]] * dat_on[nz] * c[nz])
            zr.append(rows_on[nz])
            zc.append(k)
            zv.append(dat_on[nz] * x[cols_on[nz]] * c[nz])
        zr.append(br)
        zc.append(bp)
        zv.append(-bv * bc)
        Rx = sp.csr_matrix((np.concatenate(xv), (np.concatenate(xr), np.concatenate(xc))), shape=(n, N))
        return Luu, Rx, (np.concatenate(zr), np.concatenate(zc), np.concatenate(zv))

    def _complementarity(self, x, z, s, data, P, Rz, smooth: float):
        """The linearised complementarity ds = -H dz, smoothed, in a rotated frame of the rows: H's diagonal h (m,)
        and the rows of A and of R_z turned into that frame (coordinates: rows, columns, values).

        Each complementary pair of eigenvalues (alpha of s, beta of z; one pair per nonnegative row, two per
        second-order cone in the Jordan frame of s) is moved to the point of the central path alpha beta = mu_bar
        with the same alpha - beta, and H has eigenvalues alpha / beta there (the frame's two directions) and
        sqrt(alpha1 alpha2 / (beta1 beta2)) on a cone's tangents (Nesterov-Todd's W^2 on that central path
        point). mu_bar = `smooth` x |the objective| / (the number of blocks): the curvature of J* smoothed over
        the limits that are about to bind or let go, which a step of a few per cent in T crosses (the exact
        active-set curvature, mu -> 0, is one-sided there: a limit that starts to bind puts a kink in J*'s
        curvature, and its Newton steps run into those; the numbers at SMOOTH)."""
        zr, zc, zv = Rz
        flat, cone, ck, ci, lo, c0 = self._curvature_pattern()
        nc = self.st.n_cones
        ys = self.P.indices  # P is diagonal: its entries sit at (ys, ys)
        mu = max(smooth, 1e-24) * abs(0.5 * float(np.sum(P * x[ys] ** 2))) / max(1, c0 - lo + nc)

        def central(a, b):  # the larger of the two from the root, the other as mu / it (no cancellation)
            d = a - b
            big = 0.5 * (np.abs(d) + np.sqrt(d * d + 4.0 * mu))
            small = mu / big
            return np.where(d >= 0, big, small), np.where(d >= 0, small, big)

        h = np.zeros(self.m)  # per row of the rotated system: 0 on the zero cone (kept, no diagonal)
        an, bn = central(s[lo:c0], z[lo:c0])
        h[lo:c0] = an / bn
        # each cone's rows turned into the Jordan frame of s: e1 = (1, u)/sqrt 2, e2 = (1, -u)/sqrt 2, t1, t2;
        # the rows of one cone have disjoint columns (sigma, x, y, z), so a rotated row's entries are Q's
        # entries times the original ones (coordinates, no sparse product)
        ar, ac, av = self.rows[flat], self.cols[flat], data[flat]
        rzf = zr < c0
        qr, qc, qv = [zr[rzf]], [zc[rzf]], [zv[rzf]]
        if nc:
            sc = s[c0:].reshape(-1, 4)
            zc4 = z[c0:].reshape(-1, 4)
            r1 = np.linalg.norm(sc[:, 1:], axis=1)
            u = np.where(r1[:, None] > 0, sc[:, 1:] / np.maximum(r1, 1e-300)[:, None], np.eye(3)[0])
            ref = np.eye(3)[np.argmin(np.abs(u), axis=1)]  # the axis u is least aligned with
            t1 = np.cross(u, ref)
            t1 /= np.linalg.norm(t1, axis=1)[:, None]
            t2 = np.cross(u, t1)
            Q = np.zeros((nc, 4, 4))
            Q[:, 0, 0] = Q[:, 1, 0] = 1.0 / np.sqrt(2.0)
            Q[:, 0, 1:], Q[:, 1, 1:] = u / np.sqrt(2.0), -u / np.sqrt(2.0)
            Q[:, 2, 1:], Q[:, 3, 1:] = t1, t2
            zu = np.sum(zc4[:, 1:] * u, axis=1)
            a1, b1 = central(sc[:, 0] + r1, zc4[:, 0] + zu)
            a2, b2 = central(sc[:, 0] - r1, zc4[:, 0] - zu)
            ht = a1 / b2  # = sqrt(h1 h2) on the central path (a1 b1 = a2 b2 = mu), without its 0 x infinity
            h[c0:] = np.column_stack([a1 / b1, a2 / b2, ht, ht]).ravel()
            j4 = np.arange(4)
            ar = np.concatenate([ar, (c0 + 4 * ck[:, None] + j4).ravel()])
            ac = np.concatenate([ac, np.repeat(self.cols[cone], 4)])
            av = np.concatenate([av, (Q[ck, :, ci] * data[cone][:, None]).ravel()])
            rzc = ~rzf
            kz = (zr[rzc] - c0) // 4
            iz = (zr[rzc] - c0) - 4 * kz
            qr.append((c0 + 4 * kz[:, None] + j4).ravel())
            qc.append(np.repeat(zc[rzc], 4))
            qv.append((Q[kz, :, iz] * zv[rzc][:, None]).ravel())
        return h, (ar, ac, av), (np.concatenate(qr), np.concatenate(qc), np.concatenate(qv))

    def _reduced_hessian(self, Luu, Rx, h, Ar, Rr, P, scale: float) -> np.ndarray | None:
        """l_uu - R' K^-1 R (N, N) x scale from the rotated rows (_complementarity): the rows that let go (h > 1:
        s beyond z) are eliminated, dz_I = (A_I dx - b_I) / h; the others stay in the system with -h on the
        diagonal (eliminating those would put 1/h ~ 1/mu_bar into it). None when K is singular.

        R's column of piece j touches only the rows of pieces j-1..j+1, and K^-1 couples pieces less the further
        apart they are, so with N > PROBE pieces the columns j = g, g + PROBE, g + 2 PROBE, ... share one solve
        (Curtis-Powell-Reid probing; PROBE solves whatever N) and H keeps the entries within PROBE // 2 - 1 pieces
        of its diagonal, the others 0: a banded model of the curvature, whose error is the coupling of pieces at
        least PROBE // 2 apart (the trust region takes steps on it; every iterate is still an exact solve). With
        N <= PROBE every column has its own solve and H is exact."""
        N, n = self.st.n_pieces, self.n
        ar, ac, av = Ar
        qr, qc, qv = Rr
        ys = self.P.indices
        keep = h <= 1.0
        newrow = np.cumsum(keep) - 1
        nE = int(keep.sum())
        oldI = np.flatnonzero(~keep)
        idxI = np.cumsum(~keep) - 1
        nI = len(oldI)
        inv_h = 1.0 / h[oldI]
        kA, kR = keep[ar], keep[qr]
        AI = sp.csr_matrix((av[~kA], (idxI[ar[~kA]], ac[~kA])), shape=(nI, n))
        RzI = sp.csr_matrix((qv[~kR], (idxI[qr[~kR]], qc[~kR])), shape=(nI, N))
        RzE = sp.csr_matrix((qv[kR], (newrow[qr[kR]], qc[kR])), shape=(nE, N))
        DAI = sp.diags(inv_h) @ AI
        DRI = sp.diags(inv_h) @ RzI
        S = (AI.T @ DAI).tocoo()  # A_I' D^-1 A_I (n, n)
        er, ec, ev = newrow[ar[kA]], ac[kA], av[kA]
        kr = np.concatenate([ys, S.row, n + er, ec, n + np.arange(nE)])
        kc = np.concatenate([ys, S.col, ec, n + er, n + np.arange(nE)])
        kv = np.concatenate([P, S.data, ev, ev, -h[keep]])
        K = sp.csc_matrix((kv, (kr, kc)), shape=(n + nE, n + nE))
        # with dz_I = D^-1 (A_I dx + R_I): H = l_uu + R_I' D^-1 R_I - F' K^-1 F, F = [R_x + A_I' D^-1 R_I; R_zE]
        F = sp.vstack([Rx + AI.T @ DRI, RzE], format="csr")
        groups = np.arange(N) % PROBE if N > PROBE else np.arange(N)
        G = sp.csr_matrix((np.ones(N), (np.arange(N), groups)), shape=(N, int(groups.max()) + 1))
        try:
            Y = sparse_lu(K).solve((F @ G).toarray())
        except RuntimeError:  # singular
            return None
        C = F.T @ Y  # (N, groups): column g sums the columns of F' K^-1 F in group g
        H = Luu + (RzI.T @ DRI).toarray()
        if N > PROBE:
            i, j = np.nonzero(np.abs(np.arange(N)[:, None] - np.arange(N)[None, :]) <= PROBE // 2 - 1)
            H[i, j] -= C[i, groups[j]]
        else:
            H -= C
        H = 0.5 * (H + H.T)
        return H * scale if np.all(np.isfinite(H)) else None

    def _gradient(self, num: QPNumbers, x: np.ndarray, z: np.ndarray) -> np.ndarray:
        """d(objective)/dT_i = z' (dA/dT_i x - db/dT_i) of the solver's (scaled) objective, with the weights'
        scale held at this instance's value; the caller multiplies by the objective's scale."""
        st = self.st
        T = num.durations
        N = st.n_pieces
        g = np.zeros(N)
        contrib = z[self.rows] * self.vals * x[self.cols]  # d(entry)/d(its multiplier) times z_row x_col
        ny = self.ny
        # cost rows: multiplier sqrt(c T_i^p / s) (a derivative r: p = 1-2r): d/dT_i = p/(2 T_i) * multiplier
        c = self.src < ny
        piece = st.cost_rows[self.src[c]]
        np.add.at(g, piece, contrib[c] * num.sqrt_w[self.src[c]] * st.cost_power[self.src[c]] / (2 * T[piece]))
        # continuity rows: a = 1/max(1, rho^j), b = rho^j a with rho = T_i / T_{i+1} of joint i
        for off, is_a in ((self.off_a, True), (self.off_b, False)):
            sel = (self.src >= off) & (self.src < off + len(num.a))
            if not np.any(sel):
                continue
            er = self.src[sel] - off
            cont = st.eq_kind[er] == 2
            er, val = er[cont], contrib[sel][cont]
            i, j = st.eq_ref[er], st.eq_ord[er]
            rho = T[i] / T[i + 1]
            rj = rho**j
            if is_a:  # a = 1 (rho^j <= 1) or rho^-j: da/drho = -j rho^(-j-1)
                dm = np.where(rj > 1, -j * rho ** (-j - 1.0), 0.0)
            else:  # b = rho^j (rho^j <= 1) or 1
                dm = np.where(rj > 1, 0.0, j * rho ** (j - 1.0))
            np.add.at(g, i, val * dm / T[i + 1])  # drho/dT_i = 1 / T_{i+1}
            np.add.at(g, i + 1, val * dm * (-T[i] / T[i + 1] ** 2))
        # cone bounds t_k: vmax T_i or amax T_i^2
        if st.n_cones:
            zt = z[self.cone_row0: self.m: 4]
            s = st.settings
            piece = st.cone_ref
            dt = np.where(st.cone_kind == 2, s.vmax or 0.0, 2 * (s.amax or 0.0) * T[piece])
            sig = x[self.sig0 + piece] if self.slack else 0.0
            np.add.at(g, piece, -zt * dt * (1.0 + sig))
        # per-axis limit rows: hi = +-bound(T); lower sides enter as -lo = bound(T)
        lim = np.isin(st.in_kind, (2, 3))
        if np.any(lim):
            start = self.eq_row0 + 3 * len(num.a)
            s = st.settings
            piece = st.in_ref
            dbound = np.where(st.in_kind == 2, s.vmax or 0.0, 2 * (s.amax or 0.0) * T[piece])
            pos = start
            for ax in range(3):
                for mask in (self.up[:, ax], self.dn[:, ax]):
                    zz = z[pos: pos + int(mask.sum())]
                    sel = lim[mask]
                    np.add.at(g, piece[mask][sel], -zz[sel] * dbound[mask][sel])
                    pos += int(mask.sum())
        return g


def _clarabel_settings(tol: float, refine: bool, regularization: float | None, equilibrate: bool,
                       time_limit: float | None):
    """Clarabel's settings for a resident model: quiet, no presolve (data updates stay allowed), gap tolerance
    tol, feasibility max(tol, 1e-8), iterative refinement on or off, optional static regularisation, Ruiz
    equilibration on or off, optional time limit (s)."""
    import clarabel

    s = clarabel.DefaultSettings()
    s.verbose = False
    s.presolve_enable = False  # keeps data updates allowed
    s.input_sparse_dropzeros = False
    s.tol_gap_abs = s.tol_gap_rel = tol
    # primal feasibility to 1e-8: continuity rows between a 0.05 s and a 2 s piece carry factors 1 and 5e-7,
    # and Clarabel's primal residual then stalls at a few 1e-9 (map4); the equalities are polished to
    # round-off afterwards and the corridor is checked densely
    s.tol_feas = max(tol, 1e-8)
    # iterative refinement of every KKT solve: half the solve time on these problems; the allocation's
    # loop (tol 1e-6) gets the same answers to 1e-8 without it
    s.iterative_refinement_enable = bool(refine)
    if regularization is not None:
        s.static_regularization_constant = float(regularization)
    s.equilibrate_enable = bool(equilibrate)
    if time_limit is not None:
        s.time_limit = float(time_limit)
    return s


_STATUS = {"PrimalInfeasible": "infeasible", "DualInfeasible": "unbounded", "AlmostPrimalInfeasible": "infeasible",
           "MaxIterations": "iteration limit", "MaxTime": "time limit", "NumericalError": "numerical error",
           "InsufficientProgress": "insufficient progress"}


def conic_model(st: QPStructure, num: QPNumbers, time_limit: float | None = None, slack: bool = False,
                tol: float = TOL, refine: bool = True) -> ConicModel:
    """The resident model of a structure for num's bound pattern (built on first use, kept with the structure)."""
    key = ("conic", time_limit, slack, tol, refine)
    model = st.extra.get(key)
    if model is None or not model.matches(num):
        model = st.extra[key] = ConicModel(st, num, time_limit, slack, tol, refine)
    return model
