"""Certificates: a back end's answer checked against the model it was handed, independently of what it says.

For one QP instance (QPStructure + QPNumbers) and an answer X (nx, 3, local coordinates), `certify` computes

- the objective at X, sum over axes of ||W L x||^2 times the instance's cost scale (SI units: the integral of the
  squared r-th derivative, or the weighted sum of every cost term of trajectory.qp.costs: L stacks every term's
  rows, costs.py), from the model's own matrices;
- primal residuals: equalities max |A_eq X - B| (m), inequalities max(lo - G X, G X - hi, 0) (m; corridor faces,
  free bounds, per-axis limits), cones max(||K_k X|| - t_k, 0) / t_k (relative; Euclidean speed and acceleration
  limits);
- the optimum it is compared with: without cones (the problem separates per axis), the exact optimum, from an
  active set (the answer's own, else a reference Clarabel solve's) solved on the null space of the active rows
  and accepted only when it meets the KKT conditions to round-off (feasible, every active multiplier of the
  bounding sign); with cones, a lower bound: the Lagrange dual objective -1/2 x'Px - b'z of an interior-point
  solve (the back end's own Clarabel x and z, or a reference solve's), computed here, with that solve's dual
  residual ||P x + A'z|| (the bound holds to it). Measured on map1's fixed-duration instance: Clarabel's dual
  bound sat 2.1e-6 (relative) below the exact optimum, so the exact one is used wherever it can be;
- the relative gap |objective - optimum (or bound)| / max(|objective|, |optimum|).

An answer is certified when every residual is within its tolerance and the gap is below GAP_TOL (1e-6), or the
difference is below an absolute floor of ABS_FLOOR x the instance's cost scale (a cost that is itself ~0, such as
a zero-snap spline that fits its corridor). That scale is the larger of the solve's objective scale and the
instance's own, `cost_reference`: the cost of pieces whose r-th derivative is their box's diagonal / T^r (the
solve's scale alone is arbitrary there: map4 at degree 5 was solved at 0.008, its optimum ~1e-23 and Clarabel's
bound -4.5e-13, so a floor of 8e-15 left a zero-cost optimum uncertified). A back end's "optimal" becomes the
pipeline's "optimal" only then; otherwise the trajectory is "inaccurate", with these numbers (traj.json, the
database, the report).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .conic import ConicModel
from .qp import QPNumbers, QPStructure, piece_weights, standard_form

EQ_TOL = 1e-6  # m, relative to max(1, |B|): waypoints and continuity rows (polished to ~1e-12)
INEQ_TOL = 1e-6  # m: 1 um outside a corridor face or a bound
CONE_TOL = 1e-6  # relative to the cone's bound
GAP_TOL = 1e-6  # relative duality gap
DUAL_TOL = 1e-6  # the reference's dual residual, relative to max(1, |A'z|)
ABS_FLOOR = 1e-12  # absolute gap floor, in units of the instance's cost scale


@dataclass(frozen=True)
class Certificate:
    """What one answer was checked to: objective and bound (SI cost units; the exact optimum where reference
    starts with 'exact', else a dual lower bound), relative gap, primal residuals
    (equalities m, inequalities m, cones relative), the reference's dual residual (relative), whether it is
    certified, and how the bound was obtained (`reference`)."""

    objective: float
    bound: float
    gap: float
    eq_residual: float
    ineq_residual: float
    cone_residual: float
    dual_residual: float
    certified: bool
    reference: str

    @property
    def primal_residual(self) -> float:
        """The largest primal residual (equalities, inequalities in m; cones relative)."""
        return max(self.eq_residual, self.ineq_residual, self.cone_residual)

    def why(self) -> str:
        """One line: what failed (or that it holds), with the numbers."""
        parts = []
        if not self.gap <= GAP_TOL:
            what = "the exact optimum" if self.reference.startswith("exact") else "the dual bound"
            parts.append(f"objective {self.objective:.6g} is {self.gap:.2e} (relative) away from {what} "
                         f"{self.bound:.6g} (tolerance {GAP_TOL:g})")
        for name, v, tol in (("equality residual", self.eq_residual, EQ_TOL),
                             ("inequality violation", self.ineq_residual, INEQ_TOL),
                             ("cone violation", self.cone_residual, CONE_TOL),
                             ("reference dual residual", self.dual_residual, DUAL_TOL)):
            if not v <= tol:
                parts.append(f"{name} {v:.2e} (tolerance {tol:g})")
        if self.certified:
            return (f"certified: gap {self.gap:.1e}, primal residual {self.primal_residual:.1e} "
                    f"({self.reference})")
        return "not certified: " + "; ".join(parts or ["no bound"]) + f" ({self.reference})"

    def summary(self) -> dict:
        """JSON-ready (traj.json's "certificate")."""
        return {**asdict(self), "primal_residual": self.primal_residual}


def objective(st: QPStructure, num: QPNumbers, X: np.ndarray) -> float:
    """The instance's objective at X (nx, 3) local: cost_scale x sum over axes of ||W L x||^2 (SI)."""
    Y = num.sqrt_w[:, None] * (st.L @ X)
    return float(num.cost_scale * np.sum(Y * Y))


def residuals(st: QPStructure, num: QPNumbers, X: np.ndarray) -> tuple[float, float, float]:
    """Primal residuals of X (nx, 3) local: equalities (relative to max(1, |B|), m), inequalities (m), cones
    (relative)."""
    _, A, G = standard_form(st, num)
    eq = float(np.abs(A @ X - num.B).max(initial=0.0)) / max(1.0, float(np.abs(num.B).max(initial=0.0)))
    ineq = 0.0
    if G.shape[0]:
        GX = G @ X
        with np.errstate(invalid="ignore"):
            v = np.maximum(num.lo - GX, GX - num.hi)
        ineq = float(np.nanmax(np.maximum(v, 0.0), initial=0.0))
    cone = 0.0
    if st.n_cones:
        nrm = np.linalg.norm(st.K @ X, axis=1)
        cone = float(np.max(np.maximum(nrm - num.cone_t, 0.0) / np.maximum(num.cone_t, 1e-300), initial=0.0))
    return eq, ineq, cone


@dataclass(frozen=True)
class DualBound:
    """A lower bound on an instance's optimum (SI) and the dual residual it holds to (relative)."""

    bound: float
    dual_residual: float
    reference: str


def reference_bound(st: QPStructure, num: QPNumbers, cost_ref: float | None = None) -> DualBound | None:
    """The dual bound of a reference Clarabel solve of the same instance (None if the reference fails).
    cost_ref: the cost (SI) its objective is divided by (the candidate's objective: order 1 for the solver)."""
    model = ConicModel(st, num)
    sol = model.solve(num, cost_ref=cost_ref if cost_ref and cost_ref > 0 else None)
    if sol.X is None or sol.bound is None:
        return None
    return DualBound(sol.bound, sol.dual_residual, f"dual bound of a reference Clarabel solve, {sol.status}")


MAX_EXACT_VARS = 3000  # per axis: the exact KKT check is dense (an SVD of the active constraints)


def kkt_optimum(st: QPStructure, num: QPNumbers, X: np.ndarray, act_tol: float = 1e-7) -> np.ndarray | None:
    """The exact optimum of an instance without cones, from the active set of X (nx, 3): per axis (the problem
    separates), the rows of the corridor, bounds and per-axis limits within act_tol (m) of a side of X are taken
    as equalities with the waypoint and continuity rows, and the equality-constrained QP is solved exactly on the
    null space of those rows (dense SVD); the point is returned only if it meets the KKT conditions to
    round-off: every inequality holds (1e-9 m) and each active row's multiplier has the sign that makes it a
    bound (an upper side >= 0, a lower side <= 0). None when the active set is not the optimum's (or the instance
    has cones, or is too large)."""
    import scipy.linalg as sl

    if st.n_cones or st.n_vars > MAX_EXACT_VARS:
        return None
    _, A, G = standard_form(st, num)
    A, G = A.toarray(), G.toarray()
    WL = st.L.toarray() * num.sqrt_w[:, None]
    Q = WL.T @ WL
    Q = Q / max(float(np.abs(Q).max()), 1e-300)
    out = np.empty_like(X)
    for ax in range(3):
        lo, hi = num.lo[:, ax], num.hi[:, ax]
        g = G @ X[:, ax]
        with np.errstate(invalid="ignore"):
            up = np.isfinite(hi) & (hi - g <= act_tol)
            dn = np.isfinite(lo) & (g - lo <= act_tol) & ~up
        C = np.vstack([A, G[up], G[dn]])
        d = np.concatenate([num.B[:, ax], hi[up], lo[dn]])
        try:
            xp = np.linalg.lstsq(C, d, rcond=None)[0]
            Z = sl.null_space(C)
            z = np.linalg.solve(Z.T @ Q @ Z, -Z.T @ Q @ xp) if Z.shape[1] else np.zeros(0)
        except (np.linalg.LinAlgError, ValueError):
            return None
        x = xp + Z @ z
        if np.abs(C @ x - d).max(initial=0.0) > 1e-9 * max(1.0, float(np.abs(d).max(initial=0.0))):
            return None  # dependent active rows that cannot all hold
        gx = G @ x
        with np.errstate(invalid="ignore"):
            if np.any(np.isfinite(hi) & (gx - hi > 1e-9)) or np.any(np.isfinite(lo) & (lo - gx > 1e-9)):
                return None  # a row left out of the active set is violated
        mult = np.linalg.lstsq(C.T, -2.0 * Q @ x, rcond=None)[0]
        m_eq, n_up = A.shape[0], int(up.sum())
        mu_up, mu_dn = mult[m_eq: m_eq + n_up], mult[m_eq + n_up:]
        tol = 1e-8 * max(1.0, float(np.abs(mult).max(initial=0.0)))
        if np.any(mu_up < -tol) or np.any(mu_dn > tol):
            return None  # an active row pulls the wrong way: releasing it lowers the cost
        out[:, ax] = x
    return out


def cost_reference(st: QPStructure, num: QPNumbers) -> float:
    """The instance's own cost scale (SI): sum over pieces of diag_i^2 T_i^(1-2r), the cost of pieces whose r-th
    derivative is the diagonal of their corridor box (m) over T_i^r (a combination of terms: diag_i^2 times the
    piece's summed part weights, qp.piece_weights); 0 when the instance has no boxes."""
    box = st.in_kind == 0
    if not np.any(box):
        return 0.0
    size = np.linalg.norm(num.hi[box] - num.lo[box], axis=1)
    diag = np.zeros(st.n_pieces)
    np.maximum.at(diag, st.in_ref[box], np.where(np.isfinite(size), size, 0.0))
    return float(np.sum(diag ** 2 * piece_weights(st.cost_parts, num.durations)))


def certify(st: QPStructure, num: QPNumbers, X: np.ndarray, bound: DualBound | None = None) -> Certificate:
    """Check X (nx, 3, local coordinates) against the instance: its residuals, and its objective against the
    instance's optimum. Without cones the optimum is exact (kkt_optimum from X's own active set, else from a
    reference Clarabel solve's); with cones (or when neither active set is the optimum's), a dual bound: the
    given one (the back end's own Clarabel x, z) or a reference solve's."""
    f = objective(st, num, X)
    eq, ineq, cone = residuals(st, num, X)
    best, ref, dual_res = None, "", 0.0
    if not st.n_cones and st.n_vars <= MAX_EXACT_VARS:
        Xs = kkt_optimum(st, num, X)
        ref = "exact KKT optimum on the answer's active set"
        if Xs is None:
            sol = ConicModel(st, num).solve(num, cost_ref=f if f > 0 else None)
            Xs = None if sol.X is None else kkt_optimum(st, num, sol.X, act_tol=1e-6)
            ref = "exact KKT optimum on a reference Clarabel solve's active set"
            if Xs is None and sol.bound is not None and bound is None:
                bound = DualBound(sol.bound, sol.dual_residual, "dual bound of a reference Clarabel solve (its "
                                  "active set did not give an exact KKT point)")
        if Xs is not None:
            best = objective(st, num, Xs)
    if best is None:
        if bound is None:
            bound = reference_bound(st, num, f)
        if bound is None:
            return Certificate(f, float("nan"), float("nan"), eq, ineq, cone, float("nan"), False,
                               "no bound: the reference solve failed")
        best, ref, dual_res = bound.bound, bound.reference, bound.dual_residual
    diff = abs(f - best)
    denom = max(abs(f), abs(best))
    gap = diff / denom if denom > 0 else 0.0
    floor = ABS_FLOOR * max(num.cost_scale, cost_reference(st, num))
    if diff <= floor:
        gap = min(gap, diff / max(denom, floor / GAP_TOL))  # a cost that is ~0: the floor decides
    ok = gap <= GAP_TOL and eq <= EQ_TOL and ineq <= INEQ_TOL and cone <= CONE_TOL and dual_res <= DUAL_TOL
    return Certificate(f, best, gap, eq, ineq, cone, dual_res, bool(ok), ref)
