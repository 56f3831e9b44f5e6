"""QP back ends by name. Each takes the same QPStructure + QPNumbers and returns control points X (nx, 3).

- cvxpy back ends (clarabel, osqp, scs, ecos, piqp, proxqp, daqp, highs): the problem is built once per
  structure with cvxpy Parameters (DPP), so re-solving only loads numbers; no re-canonicalisation.
- clarabel-direct: the same matrices straight to Clarabel's own API (one resident solver per structure,
  re-loaded per instance; conic.py), which also gives the cost's gradient with respect to the durations.
- kkt: the equality-only optimum in closed form (one sparse LU of the KKT matrix, three right-hand sides).
- slsqp: SciPy SLSQP from the kkt solution, per axis (the founding report's method).

Every back end is one `Backend` record in one registry (BACKENDS; `register_backend` adds one from outside the
package): its name, `solve(st, num, cache, time_limit) -> SolveOutput` in the structure's local coordinates
(solve_qp adds the origin back), and what it can honour as data: inequalities (corridor, bounds), cones
(Euclidean-norm limits), a time limit (and how to ask the installed package whether it has one), the package
it needs. optimise() reads the record to refuse a formulation a back end cannot solve before anything runs.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .._lazy import lazy, lazy_module
from ..errors import ConfigError
from ..plugins import load_plugins
from ..status import SolverStatus
from .certificate import DualBound
from .conic import conic_model
from .qp import QPNumbers, QPStructure, build_structure, standard_form

sp = lazy_module("scipy.sparse")  # imported when first used (a `plan` imports this module, never runs it)

DEFAULT_SOLVER = "clarabel-direct"  # Clarabel's own API: no cvxpy import or canonicalisation on the default path


@dataclass
class SolveOutput:
    """X (nx, 3, local coordinates: add QPNumbers.origin) or None, status text, iterations, solver time and
    modelling time (s), the relative duality gap where the back end reports one (NaN otherwise), and a dual
    bound on the optimum where the back end gives its duals (certificate.DualBound; None: the certificate makes a
    reference solve)."""

    X: np.ndarray | None
    status: str
    iterations: int
    solve_time: float
    model_time: float
    gap: float = float("nan")
    bound: object = None


@dataclass(frozen=True)
class Backend:
    """One back end. solve(st: QPStructure, num: QPNumbers, cache: ModelCache, time_limit: float | None) ->
    SolveOutput (None for 'quintic', which is not a QP: optimise() runs the report's per-segment quintic).
    Capabilities: inequalities (corridor, bounds, per-axis limits), cones (Euclidean-norm limits), time_limit
    (a wall-time limit per solve; has_time_limit(): whether the installed package takes it, default True);
    package: the module it needs (None: always there); cvxpy: (cvxpy's solver name, options, time-limit option)
    for a back end reached through cvxpy; scaled: wants the objective scaled to order 1 (Clarabel does);
    allocation: the time allocation it runs by default ('scaled' where it has no inequalities); note: one line
    for `quadplan solvers`."""

    name: str
    solve: Callable | None
    inequalities: bool
    cones: bool
    time_limit: bool
    note: str
    package: str | None = None
    cvxpy: tuple | None = None
    has_time_limit: Callable[[], bool] | None = None
    scaled: bool = False
    allocation: str = "optimised"
    family: str = "quadplan"
    options: dict = field(default_factory=dict)
    module: str = ""  # where it was registered from (register_backend fills them; a sweep's workers import it)
    file: str = ""

    @property
    def qp(self) -> bool:
        """A QP back end (everything but the report's quintic)."""
        return self.solve is not None

    def available(self) -> bool:
        """Its package is installed (looked up without importing it: cvxpy costs about 1 s)."""
        from importlib.util import find_spec

        need = ([] if self.package is None else [self.package]) + (["cvxpy"] if self.cvxpy else [])
        return all(find_spec(m) is not None for m in need)

    def honours_time_limit(self) -> bool:
        """It takes a wall-time limit, as installed."""
        return self.time_limit and (self.has_time_limit is None or self.has_time_limit())


class CvxpyModel:
    """The QP posed once in cvxpy with Parameters for one structure; reused for every instance of it."""

    def __init__(self, st: QPStructure):
        cp = lazy.cvxpy

        t0 = time.perf_counter()
        nx = st.n_vars
        m_eq = st.A_C.shape[0]
        m_in = st.G.shape[0]
        self.X = cp.Variable((nx, 3))
        self.sqrt_w = cp.Parameter((st.L.shape[0], 3), nonneg=True)
        self.a = cp.Parameter((m_eq, 3))
        self.b = cp.Parameter((m_eq, 3))
        self.B = cp.Parameter((m_eq, 3))
        # factored cost: Y = W L X, minimise ||Y||^2 (P = 2 I on Y). Handing QP solvers P = L'W^2 L instead
        # makes OSQP, PIQP and HiGHS stall on the ill-conditioned Gram matrix.
        self.Y = cp.Variable((st.L.shape[0], 3))
        cost = cp.sum_squares(self.Y)
        eq = st.A_C @ self.X + cp.multiply(self.a, st.A_L @ self.X) + cp.multiply(self.b, st.A_R @ self.X)
        cons = [self.Y == cp.multiply(self.sqrt_w, st.L @ self.X), eq == self.B]
        self.lo = self.hi = None
        if m_in:
            self.lo = cp.Parameter((m_in, 3))
            self.hi = cp.Parameter((m_in, 3))
            GX = st.G @ self.X
            cons += [GX >= self.lo, GX <= self.hi]
        self.t = None
        if st.n_cones:
            self.t = cp.Parameter(st.n_cones, nonneg=True)
            cons.append(cp.norm(st.K @ self.X, 2, axis=1) <= self.t)
        self.problem = cp.Problem(cp.Minimize(cost), cons)
        assert self.problem.is_dcp(dpp=True)
        self.build_time = time.perf_counter() - t0

    def load(self, num: QPNumbers) -> None:
        """Set the parameter values of one instance."""
        self.sqrt_w.value = np.repeat(num.sqrt_w[:, None], 3, axis=1)
        self.a.value = np.repeat(num.a[:, None], 3, axis=1)
        self.b.value = np.repeat(num.b[:, None], 3, axis=1)
        self.B.value = num.B
        if self.lo is not None:
            # cvxpy parameters must be finite: unbounded sides become a huge bound
            self.lo.value = np.where(np.isfinite(num.lo), num.lo, -1e9)
            self.hi.value = np.where(np.isfinite(num.hi), num.hi, 1e9)
        if self.t is not None:
            self.t.value = num.cone_t

    def solve(self, backend: Backend, time_limit: float | None = None) -> SolveOutput:
        """Solve with a cvxpy back end (its record's cvxpy name, options and time-limit option); model_time is
        the wall time outside the solver itself."""
        cp = lazy.cvxpy

        cv_name, opts, time_option = backend.cvxpy
        if time_limit is not None and time_option is not None:
            opts = {**opts, time_option: float(time_limit)}
        t0 = time.perf_counter()
        try:
            self.problem.solve(solver=cv_name, warm_start=False, **opts)
            status = str(self.problem.status)
        except cp.error.SolverError as e:
            status = f"solver error: {str(e).splitlines()[0][:120]}"
        wall = time.perf_counter() - t0
        stats = self.problem.solver_stats
        st_time = stats.solve_time if stats is not None and stats.solve_time else None
        if st_time is None:  # PIQP and ProxQP report 0: their solve is the wall time less cvxpy's own work
            st_time = max(0.0, wall - float(getattr(self.problem, "compilation_time", 0.0) or 0.0))
        iters = stats.num_iters if stats is not None and stats.num_iters is not None else -1
        X = self.X.value if status in SolverStatus.SOLUTION_PRESENT else None
        return SolveOutput(None if X is None else np.array(X), status, int(iters), float(st_time),
                           max(0.0, wall - float(st_time)))


class ModelCache:
    """Compiled models keyed by (settings, N): hold one to re-solve many instances without re-modelling."""

    def __init__(self):
        self._structures: dict = {}
        self._cvxpy: dict = {}
        # time allocations by (formulation without the back end, corridor, start durations, world bounds):
        # the allocation runs on Clarabel whatever the chosen back end, so every back end of a sweep's solver
        # axis is solved at the same durations (one identical final instance) and the allocation runs once
        self.allocations: dict = {}

    def structure(self, settings, n: int, with_inequalities: bool = True, free_joints=None,
                  limit_parts=None) -> QPStructure:
        """The QPStructure for these settings, piece count, free joints and per-piece limit sub-intervals
        (build_structure; built on first use)."""
        free_joints = tuple(bool(f) for f in free_joints) if free_joints is not None else None
        if limit_parts is not None and all(int(p) == settings.limit_parts for p in limit_parts):
            limit_parts = None  # the uniform case: the same structure as the settings' own
        limit_parts = tuple(int(p) for p in limit_parts) if limit_parts is not None else None
        key = (settings, n, with_inequalities, free_joints, limit_parts)
        if key not in self._structures:
            self._structures[key] = build_structure(settings, n, with_inequalities=with_inequalities,
                                                    free_joints=free_joints, limit_parts=limit_parts)
        return self._structures[key]

    def cvxpy(self, st: QPStructure) -> CvxpyModel:
        """The cvxpy model of a structure (built on first use)."""
        key = (st.settings, st.n_pieces, st.G.shape[0], st.extra.get("free_joints"), st.extra.get("limit_parts"))
        if key not in self._cvxpy:
            self._cvxpy[key] = CvxpyModel(st)
        return self._cvxpy[key]


def check_solver(name: str) -> str:
    """Validate a back-end name (an unknown one lists the known ones, with the nearest spelling)."""
    import difflib

    names = solver_names()
    if name not in names:
        close = difflib.get_close_matches(str(name), names, n=1, cutoff=0.6)
        hint = f"did you mean {close[0]!r}? " if close else ""
        missing = " (installed: no; pip install 'quadplan[solvers]')" if name in BACKENDS else ""
        raise ConfigError(f"unknown solver {name!r}{missing}; {hint}known solvers: {', '.join(names)}")
    return name


def check_capabilities(name: str, *, inequalities: bool, cones: bool, time_limit: bool) -> Backend:
    """The back end, or a ConfigError naming what it cannot honour and the back ends that can (read from the
    records: no name tests)."""
    b = BACKENDS[check_solver(name)]
    have = set(solver_names())
    for need, attr, what in ((inequalities, "inequalities", "a corridor, free waypoints or limits in the QP (its "
                                                           "inequality constraints)"),
                             (cones, "cones", "Euclidean-norm limits (second-order cones)"),
                             (time_limit, "time_limit", "a solver time limit")):
        def honours(n, a=attr):
            return BACKENDS[n].honours_time_limit() if a == "time_limit" else getattr(BACKENDS[n], a)

        if need and not honours(name):
            can = [n for n in BACKENDS if n in have and BACKENDS[n].qp and honours(n)]
            # the note is about a time limit only: a back end whose record has one that its installed version lacks
            extra = " (the installed version has no time-limit option)" if attr == "time_limit" and b.time_limit \
                else ""
            raise ConfigError(f"solver {name!r} cannot honour {what}{extra}; use one of {', '.join(can)}")
    return b


def solve_qp(solver: str, st: QPStructure, num: QPNumbers, cache: ModelCache,
             time_limit: float | None = None) -> SolveOutput:
    """Solve one QP instance with the named back end (its record's solve); X (nx, 3) in the local coordinates
    of the numbers (m): num.origin + X are the global control points."""
    b = BACKENDS.get(solver)
    if b is None or not b.qp:
        raise ConfigError(f"unknown solver {solver!r}; known solvers: {', '.join(solver_names())}")
    if st.G.shape[0] and not b.inequalities or st.n_cones and not b.cones:
        raise ConfigError(f"solver {solver!r} cannot honour this QP's "
                          f"{'cones' if st.n_cones and not b.cones else 'inequalities'}")
    out = b.solve(st, num, cache, time_limit if b.time_limit else None)
    if not isinstance(out, SolveOutput):
        raise ConfigError(f"solver {solver!r}: its solve returned {type(out).__name__}, not a SolveOutput")
    return out


def _clarabel_direct(st: QPStructure, num: QPNumbers, time_limit: float | None = None) -> SolveOutput:
    """Clarabel's own API on the factored form (conic.py): the model is resident per structure."""
    t0 = time.perf_counter()
    model = conic_model(st, num, time_limit)
    build = time.perf_counter() - t0
    sol = model.solve(num)
    out = SolveOutput(sol.X, sol.status, sol.iterations, sol.solve_time, sol.model_time + build)
    out.gap = sol.gap
    if sol.bound is not None:
        out.bound = DualBound(sol.bound, sol.dual_residual, "dual bound of this Clarabel solve (its own x, z)")
    return out


class KKTTemplate:
    """The KKT matrix [[P, A'], [A, 0]] of one structure, assembled once: every nonzero comes from exactly one
    source (a piece's cost block, a constant row, or a continuity row), so an instance only multiplies the
    stored values by a gathered vector of (w_i, a_r, b_r, 1). The rows and columns are reordered by reverse
    Cuthill-McKee once, so each instance is one banded LU (LAPACK gbsv) instead of a general sparse one."""

    def __init__(self, st: QPStructure):
        from scipy.sparse.csgraph import reverse_cuthill_mckee

        s = st.settings
        m = s.degree + 1
        N, nx = st.n_pieces, st.n_vars
        nq = len(st.cost_parts)  # one cost block per piece and part (a single derivative: H_r)
        r_i, c_i = np.nonzero(np.ones((m, m)))
        rows, cols, vals, src = [], [], [], []  # src: index into the multiplier vector
        for i in range(N):
            for j, (q, _) in enumerate(st.cost_parts):
                H = 2.0 * q.matrix
                rows.append(i * m + r_i)
                cols.append(i * m + c_i)
                vals.append(H[r_i, c_i])
                src.append(np.full(len(r_i), i * nq + j))
        # the first cost row of each (piece, part): its sqrt weight is the part's on that piece
        self.first = np.flatnonzero(np.r_[True, np.diff(st.cost_rows * nq + st.cost_part) != 0])
        self.dup = nq > 1  # entries of several parts on one (row, column): summed
        m_eq = st.A_C.shape[0]
        off_a, off_b, one = N * nq, N * nq + m_eq, N * nq + 2 * m_eq
        self.n, self.nx = nx + m_eq, nx
        for M, base in ((st.A_C.tocoo(), None), (st.A_L.tocoo(), off_a), (st.A_R.tocoo(), off_b)):
            idx = np.full(M.nnz, one) if base is None else base + M.row
            for rr, cc in ((nx + M.row, M.col), (M.col, nx + M.row)):
                rows.append(rr)
                cols.append(cc)
                vals.append(M.data)
                src.append(idx)
        rows, cols = np.concatenate(rows), np.concatenate(cols)
        self.vals, self.src = np.concatenate(vals), np.concatenate(src)
        pattern = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(self.n, self.n))
        self.perm = np.asarray(reverse_cuthill_mckee(pattern, symmetric_mode=True))
        inv = np.empty(self.n, dtype=int)
        inv[self.perm] = np.arange(self.n)
        pr, pc = inv[rows], inv[cols]
        self.l = self.u = int(np.max(np.abs(pr - pc)))
        # banded storage for solve_banded: ab[u + i - j, j] = K[i, j]
        self.flat = (self.u + pr - pc) * self.n + pc

    def solve(self, num: QPNumbers, rhs_b: np.ndarray) -> np.ndarray:
        """x (nx, 3) solving K [x; lambda] = [0; B]."""
        from scipy.linalg import solve_banded

        w = num.sqrt_w[self.first] ** 2  # sqrt(w_iq) is repeated over the cost rows of part q of piece i
        mult = np.concatenate([w, num.a, num.b, [1.0]])
        data = self.vals * mult[self.src]
        size = (self.l + self.u + 1) * self.n
        if self.dup:  # several cost parts: their blocks add up
            ab = np.bincount(self.flat, data, minlength=size)
        else:
            ab = np.zeros(size)
            ab[self.flat] = data  # every (row, column) appears once
        rhs = np.vstack([np.zeros((self.nx, 3)), rhs_b])[self.perm]
        y = solve_banded((self.l, self.u), ab.reshape(self.l + self.u + 1, self.n), rhs, check_finite=False)
        out = np.empty_like(y)
        out[self.perm] = y
        return out[: self.nx]


def _kkt(st: QPStructure, num: QPNumbers) -> SolveOutput:
    from scipy.sparse.linalg import splu

    if st.settings.waypoints == "free":
        raise ConfigError("the kkt back end solves the equality-only problem: it needs --waypoints fixed")
    t0 = time.perf_counter()
    tpl = st.extra.get("kkt")
    if tpl is None:  # built once per structure, kept with it
        tpl = st.extra["kkt"] = KKTTemplate(st)
    model_time = time.perf_counter() - t0
    t1 = time.perf_counter()
    try:
        X = tpl.solve(num, num.B)
        ok = bool(np.all(np.isfinite(X)))
    except (np.linalg.LinAlgError, ValueError):
        ok = False
    if not ok:  # banded LU without enough pivoting room: fall back to a general sparse LU
        P, A, _ = standard_form(st, num)
        K = sp.bmat([[P, A.T], [A, None]], format="csc")
        try:
            X = splu(K).solve(np.vstack([np.zeros((st.n_vars, 3)), num.B]))[: st.n_vars]
        except RuntimeError as e:
            return SolveOutput(None, f"singular KKT system ({e}); the formulation leaves the optimum undefined",
                               0, time.perf_counter() - t1, model_time)
    solve_time = time.perf_counter() - t1
    status = SolverStatus.OPTIMAL if np.all(np.isfinite(X)) else SolverStatus.SINGULAR
    return SolveOutput(X if status == SolverStatus.OPTIMAL else None, status, 1, solve_time, model_time)


def _slsqp(st: QPStructure, num: QPNumbers, time_limit: float | None = None) -> SolveOutput:
    """SciPy SLSQP from the kkt optimum, per axis, on the equality constraints' null space: x = x0 + Z z with
    x0 the kkt solution, so z = 0 is the report's initial guess and only the inequalities remain."""
    from scipy.linalg import null_space
    from scipy.optimize import minimize

    t0 = time.perf_counter()
    _, A, G = standard_form(st, num)
    WL = (sp.diags(num.sqrt_w) @ st.L).toarray()
    Ad, Gd = A.toarray(), G.toarray()
    if st.settings.waypoints != "free":
        init = _kkt(st, num).X
    else:
        init = np.linalg.lstsq(Ad, num.B, rcond=None)[0]
    Z = null_space(Ad)
    WLZ, GZ = WL @ Z, Gd @ Z
    model_time = time.perf_counter() - t0
    t1 = time.perf_counter()
    X = np.zeros((st.n_vars, 3))
    iters, status = 0, "optimal"
    for ax in range(3):
        x0 = init[:, ax]
        r0, g0 = WL @ x0, Gd @ x0
        lo, hi = num.lo[:, ax], num.hi[:, ax]
        up, dn = np.isfinite(hi), np.isfinite(lo)
        cons = []
        if up.any() or dn.any():
            Gi = np.vstack([-GZ[up], GZ[dn]])
            hb = np.concatenate([hi[up] - g0[up], g0[dn] - lo[dn]])
            cons.append({"type": "ineq", "fun": lambda z, Gi=Gi, hb=hb: hb + Gi @ z, "jac": lambda z, Gi=Gi: Gi})

        def f(z, r0=r0):
            r = r0 + WLZ @ z
            return float(r @ r)

        def grad(z, r0=r0):
            return 2.0 * WLZ.T @ (r0 + WLZ @ z)

        def stop(*_):  # the time limit, checked every iteration
            if time_limit is not None and time.perf_counter() - t1 > time_limit:
                raise StopIteration

        try:
            res = minimize(f, np.zeros(Z.shape[1]), jac=grad, constraints=cons, method="SLSQP",
                           options={"maxiter": 1000, "ftol": 1e-12}, callback=stop)
        except StopIteration:  # SciPy < 1.16 lets the callback's StopIteration through instead of stopping
            return SolveOutput(None, "time limit", iters, time.perf_counter() - t1, model_time)
        if res.status == 99:  # the callback stopped it (SciPy >= 1.16)
            return SolveOutput(None, "time limit", iters + int(res.nit), time.perf_counter() - t1, model_time)
        X[:, ax] = x0 + Z @ res.x
        iters += int(res.nit)
        if not res.success:
            # exit 8 (positive directional derivative in the line search): stuck at round-off, keep it if feasible
            feasible = not cons or np.all(cons[0]["fun"](res.x) >= -1e-7)
            stuck = res.status == 8 and feasible and status == SolverStatus.OPTIMAL
            status = SolverStatus.OPTIMAL_INACCURATE if stuck else f"slsqp: {res.message}"
    ok = status in SolverStatus.SOLUTION_PRESENT
    return SolveOutput(X if ok else None, status, iters, time.perf_counter() - t1, model_time)


def _has_setting(module: str, make, name: str) -> bool:
    """Whether the installed package's settings object has the option (False when it is not installed)."""
    try:
        return hasattr(make(__import__(module)), name)
    except Exception:  # noqa: BLE001  (absent or broken package: the option cannot be honoured)
        return False


def _piqp_has_max_time() -> bool:
    # PIQP 0.7's settings have no max_time: cvxpy raised "Unrecognized solver setting 'max_time'" after the work
    return _has_setting("piqp", lambda m: m.SparseSolver().settings, "max_time")


def _cvxpy_backend(name, cv_name, opts, package, inequalities, cones, time_option, note, **kw) -> Backend:
    return Backend(name, _cvxpy_solve(name), inequalities, cones, time_option is not None, f"cvxpy -> {note}",
                   package=package, cvxpy=(cv_name, opts, time_option), family="cvxpy", **kw)


def _cvxpy_solve(name: str):
    def solve(st, num, cache, time_limit):
        t0 = time.perf_counter()
        model = cache.cvxpy(st)
        model.load(num)
        load_time = time.perf_counter() - t0
        out = model.solve(BACKENDS[name], time_limit)
        out.model_time += load_time
        return out

    return solve


def _builtin() -> dict[str, Backend]:
    cv = [
        ("clarabel", "CLARABEL", {"tol_gap_abs": 1e-9, "tol_gap_rel": 1e-9, "tol_feas": 1e-9}, "clarabel", True,
         True, "time_limit", "Clarabel (interior point, conic)", {"scaled": True}),
        ("osqp", "OSQP", {"eps_abs": 1e-6, "eps_rel": 1e-6, "polishing": True, "max_iter": 400000}, "osqp", True,
         False, "time_limit", "OSQP (ADMM)", {}),
        ("scs", "SCS", {"eps_abs": 1e-7, "eps_rel": 1e-7, "max_iters": 200000}, "scs", True, True,
         "time_limit_secs", "SCS (conic ADMM)", {}),
        ("ecos", "ECOS", {"abstol": 1e-9, "reltol": 1e-9, "feastol": 1e-9}, "ecos", True, True, None,
         "ECOS (interior point, conic)", {}),
        ("piqp", "PIQP", {"max_iter": 2000}, "piqp", True, False, "max_time", "PIQP (proximal interior point)",
         {"has_time_limit": _piqp_has_max_time}),
        ("proxqp", "PROXQP", {"eps_abs": 1e-9}, "proxsuite", True, False, None, "ProxQP (proximal ALM)", {}),
        ("daqp", "DAQP", {}, "daqp", True, False, None, "DAQP (dual active set)", {}),
        ("highs", "HIGHS", {}, "highspy", True, False, "time_limit", "HiGHS (active set)", {}),
    ]
    out = {n: _cvxpy_backend(n, c, o, p, i, k, t, note, **kw) for n, c, o, p, i, k, t, note, kw in cv}
    out["clarabel-direct"] = Backend("clarabel-direct", lambda st, num, cache, tl: _clarabel_direct(st, num, tl),
                                     True, True, True, "Clarabel's own API, resident solver, cost gradient",
                                     package="clarabel", scaled=True)
    out["kkt"] = Backend("kkt", lambda st, num, cache, tl: _kkt(st, num), False, False, False,
                         "closed form of the equality-only problem (no corridor, no limits)", allocation="scaled")
    out["slsqp"] = Backend("slsqp", lambda st, num, cache, tl: _slsqp(st, num, tl), True, False, True,
                           "SciPy SLSQP per axis from the kkt optimum (the report's method)")
    out["quintic"] = Backend("quintic", None, False, False, False,
                             "the report's quintic per segment (no QP, no corridor)", allocation="scaled")
    return out


def register_backend(backend: Backend, replace: bool = False) -> Backend:
    """Add a back end (from any package): it is then taken by TrajectorySettings.solver, `--solver`, sweeps'
    `solvers` and listed by `quadplan solvers`. Its solve gets the model (QPStructure, built once per formulation)
    and one instance's numbers (QPNumbers) and returns a SolveOutput in local coordinates. replace: allow a
    name already registered (otherwise ConfigError)."""
    if not isinstance(backend, Backend) or not callable(backend.solve):
        raise ConfigError("register_backend takes a Backend with a solve function")
    from ..plugins import check_record, registered_from

    check_record(backend, "back end")
    if backend.name in _builtin() or (backend.name in BACKENDS and not replace):
        raise ConfigError(f"a back end named {backend.name!r} is registered already" +
                          ("" if backend.name in _builtin() else " (replace=True to replace it)"))
    if not backend.module:
        backend = dataclasses.replace(backend, **registered_from(sys._getframe(1)))
    BACKENDS[backend.name] = backend
    return backend


def unregister_backend(name: str) -> None:
    """Remove a back end added by register_backend (the built-in ones stay)."""
    if name in _builtin():
        raise ConfigError(f"{name} is built in and cannot be removed")
    BACKENDS.pop(name, None)


BACKENDS: dict[str, Backend] = _builtin()


def honours_time_limit(name: str) -> bool:
    """Whether the back end, as installed, takes a wall-time limit."""
    return BACKENDS[name].honours_time_limit()


def solver_names() -> tuple[str, ...]:
    """Every back end whose package is installed (the plugins' included)."""
    load_plugins()
    return tuple(n for n, b in BACKENDS.items() if b.available())
