"""The minimum-derivative QP, assembled once per structure and independent of any solver.

Unknowns: the Bernstein control points of every piece, X (N (n+1), 3), one column per axis (the axes only
share the matrices). With piece durations T_i, waypoints w, corridor boxes and limits as *parameters*:

    minimise   sum_i  w_i || L c_i ||^2               w_i = T_i^(1-2r) / max_j T_j^(1-2r),  L^T L = H_r
    subject to A_C X + diag(a) A_L X + diag(b) A_R X = B          (ends, waypoints, C^k continuity)
               lo <= G X <= hi                                    (corridor, boundary, per-axis v/a limits)
               || K_k X ||_2 <= t_k                               (Euclidean v/a limits: second-order cones)

Continuity of the j-th derivative at joint i is E1_j c_i / T_i^j = E0_j c_{i+1} / T_{i+1}^j, written with
rho = T_i / T_{i+1} as a E1_j c_i - b E0_j c_{i+1} = 0, a = 1/max(1, rho^j), b = rho^j a (rows stay O(1)).
QPStructure holds what does not depend on the numbers (the constant sparse matrices); qp_numbers() fills
in the parameter values for one instance. Back ends (solvers.py) take both.

Local coordinates: every piece is posed relative to its own origin o_i (the midpoint of its waypoints), c_i = o_i + d_i,
so the unknowns d are of the size of a piece whatever the map's coordinates (a city 400 m across conditions like
a room). Differences of control points (continuity of derivatives >= 1, the cost, the limits) do not see o_i;
positions do: QPNumbers holds B - A O, lo - G O, hi - G O and the origin O to add back.

Limits: the j-th derivative's control points of piece i are D_j c_i / T_i^j (D_j = n!/(n-j)! x j-th forward
differences), so speed <= vmax for every t when || (D_1 c_i)_q || <= vmax T_i for every control point q (the
Bernstein hull: the curve lies in the convex hull of its control points, and a ball is convex), and acceleration
<= amax when || (D_2 c_i)_q || <= amax T_i^2. limits = "norm" poses these as cones (sufficient for the Euclidean
norm at every t); "axis" as per-axis bounds (|v_x|, |v_y|, |v_z| <= vmax each).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated, Literal

import numpy as np
from annotated_types import Ge, Le

from .._lazy import lazy_module
from ..errors import ConfigError
from ..schema import NonNegativeInt, Parsed, PositiveFloat, Str, Strict, Validated, no_extra, setting
from .bernstein import basis, derivative_at_ends, difference_matrix, falling, subdivision_matrix
from .costs import DERIVATIVES, Quadratic, cost_names, cost_term, parse_costs, show_costs

sp = lazy_module("scipy.sparse")  # imported when first used (a `plan` imports this module, never runs it)

PRESETS_NAMES = ("default", "report", "fast")  # the named formulations of preset() below
CORRIDOR_MODES = ("bernstein", "decomposition", "sampled", "none")  # decomposition: Bernstein containment in
# the exact free-space decomposition's boxes (corridor.py) instead of boxes grown around each segment
WAYPOINT_MODES = ("fixed", "free")
LIMIT_MODES = ("norm", "axis")


def _derivative(value):
    """'snap' -> 4 (any name of DERIVATIVES); numbers pass through."""
    if isinstance(value, str):
        if value not in DERIVATIVES:
            raise ConfigError(f"minimize {value!r}: use one of {', '.join(DERIVATIVES)} (or 1..5)")
        return DERIVATIVES[value]
    return value


def derivative_name(r: int) -> str | int:
    """4 -> 'snap' (the name the user writes; a number without one stays a number)."""
    return next((k for k, v in DERIVATIVES.items() if v == r), r)


@no_extra
@dataclass(frozen=True)
class QPSettings(Validated):
    """The formulation. degree n, minimised derivative r, continuity order k at interior waypoints, end
    derivatives set to zero (None: velocity, acceleration, and jerk where the degree allows), waypoint mode,
    corridor mode, samples per piece for sampled constraints, and optional limits in the QP (m/s, m/s^2) on
    the derivative control points: Euclidean-norm cones (limits "norm") or per-axis bounds ("axis"), on the
    control points of limit_parts equal sub-intervals of each piece (de Casteljau; 1: the piece's own)."""

    degree: Annotated[int, Strict, Ge(1), Le(20)] = setting(
        7, help="polynomial degree", flag="--order", sweep="[trajectory] orders", column="degree", label="deg{}")
    minimize: Annotated[int, Parsed(_derivative), Strict, Ge(1), Le(5)] = setting(
        4, help="derivative to minimise (a name or 1..5)", sweep="[trajectory] minimize", column="minimize",
        show=derivative_name, names=lambda: tuple(DERIVATIVES))
    costs: Annotated[tuple[tuple[Str, PositiveFloat], ...], Parsed(parse_costs)] = setting(
        (), help="the objective as a weighted sum of cost terms, {jerk = 1.0, snap = 0.1} or 'jerk=1,snap=0.1' "
        "(any registered term: trajectory.costs.register_cost); it replaces minimize (none: minimize alone)",
        show=show_costs, names=cost_names)
    continuity: NonNegativeInt | None = setting(
        None, help="continuity order at interior waypoints (none: the most the degree allows)",
        sweep="[trajectory] continuity", column="continuity", label="C{}")
    waypoints: Literal[WAYPOINT_MODES] | None = setting(
        None, help="waypoints fixed, or free inside the corridor's overlaps; none: free for the optimised and "
        "min-time allocations (corridor and limits in the QP), fixed for the scaled one and back ends without "
        "inequalities (a QP structure alone: fixed)")
    corridor: Literal[CORRIDOR_MODES] = setting(
        "bernstein", help="corridor: bernstein (boxes grown around each segment), decomposition (the exact "
        "free-space boxes the path passes through), sampled, none", sweep="[trajectory] corridor", column="corridor")
    samples: Annotated[int, Strict, Ge(2), Le(1000)] = setting(
        25, help="samples per piece of the sampled constraints (corridor 'sampled' or 'none': the boundary)")
    end_derivatives: NonNegativeInt | None = setting(
        None, help="derivatives set to zero at each end (none: velocity, acceleration, and jerk where the degree "
        "allows)")
    vmax: PositiveFloat | None = setting(None, unit="m/s", flag=None,
                                         help="speed limit inside the QP (--qp-limits sets it to --vmax)")
    amax: PositiveFloat | None = setting(None, unit="m/s^2", flag=None,
                                         help="acceleration limit inside the QP (--qp-limits sets it to --amax)")
    limits: Literal[LIMIT_MODES] = setting(
        "norm", help="how the QP poses the limits: norm (cones on the Euclidean norm), axis (per-axis bounds)")
    limit_parts: Annotated[int, Strict, Ge(1), Le(8)] = setting(
        2, help="enforce the v/a limits on the control points of this many sub-intervals of each piece (de "
        "Casteljau): a tighter hull, more cones (the default 2: maps 1-4 fly faster than with 1 for 1.3-1.6 x "
        "the CPU per solve)")
    preset: Literal[PRESETS_NAMES] = setting(
        "default", help="formulation preset; 'report' is the founding report's (degree 7, snap, C3, sampled bounds); "
        "'fast' the cheapest good trajectory (degree 5, C2, the allocation stopped after 4 solves)")

    def __post_init__(self):
        super().__post_init__()
        if self.continuity is None:  # C4 for degree >= 7, fewer below (degree 5 with C4 has no freedom left)
            object.__setattr__(self, "continuity", default_continuity(self.degree))
        n, r, k = self.degree, self.minimize, self.continuity  # each in range (schema); here: how they relate
        if self.costs and r != 4:
            raise ConfigError(f"minimize = {derivative_name(r)} and costs = {show_costs(self.costs)!r}: give the "
                              "objective once (costs replaces minimize: add the term to costs)")
        if r > n and not self.costs:
            raise ConfigError(f"cannot minimise derivative {r} of a degree-{n} polynomial (it is zero); "
                              f"use --order >= {r}")
        for name, _ in self.costs:
            d = cost_term(name).min_degree
            if d > n:
                raise ConfigError(f"cost term {name} needs degree >= {d} (it is zero below); use --order >= {d}")
        if k > n - 1:
            raise ConfigError(f"continuity C{k} needs degree >= {k + 1}; got --order {n}")
        e = self.ends
        if 2 * (e + 1) > n + 1:
            raise ConfigError(f"degree {n} cannot take {e} zero end derivatives at both ends; lower them")
        if self.amax is not None and n < 2:
            raise ConfigError(f"an acceleration limit needs degree >= 2; got --order {n}")

    @property
    def objective(self) -> tuple[tuple[str, float], ...]:
        """The cost terms and their weights: costs, or minimize's derivative alone (weight 1)."""
        return self.costs or ((derivative_name(self.minimize), 1.0),)

    def cost_parts(self) -> tuple[tuple[Quadratic, float], ...]:
        """Every (Quadratic part, its term's weight) of the objective at this degree, parts without rows left
        out (a term that is zero at this degree)."""
        return tuple((q, w) for name, w in self.objective for q in cost_term(name).parts(self.degree)
                     if q.factor.shape[0])

    @property
    def has_limits(self) -> bool:
        """True when speed or acceleration limits are part of the QP."""
        return self.vmax is not None or self.amax is not None

    @property
    def ends(self) -> int:
        """Number of derivatives fixed to zero at each end (rest to rest)."""
        if self.end_derivatives is not None:
            return self.end_derivatives
        return 3 if self.degree >= 7 else 2


def default_continuity(degree: int) -> int:
    """C4 for degree >= 7, degree - 3 below (C2 for a quintic: C4 would leave it no freedom), at least C1."""
    return max(1, min(4, degree - 3))


PRESETS = {
    "default": {},
    "report": {"degree": 7, "minimize": 4, "continuity": 3, "waypoints": "fixed", "corridor": "none",
               "samples": 25, "end_derivatives": 2, "preset": "report"},
    # the cheap end of the Pareto front (issue 38 item 4): quintic pieces (C2, zero velocity and acceleration at
    # the ends; 6 control points a piece, 9 cones a sub-interval against 13), and the time allocation stopped
    # after FAST_RESOLVES solves (TrajectorySettings.resolve_budget; --max-resolves overrides it): map3 21.2 s
    # (1.36 x its bound) at 0.14 CPU s, where the default flies 19.8 s at 0.6 s
    "fast": {"degree": 5, "preset": "fast"},
}
FAST_RESOLVES = 4  # the 'fast' preset's budget of allocation solves (the start-cost solve included)


def preset_fields(value):
    """A [trajectory.qp] table with an optional `preset` key -> the preset's fields under the table's own
    (the loader then validates them as QPSettings); instances pass through."""
    if not isinstance(value, dict):
        return value
    name = value.get("preset", "default")
    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r}; use one of {', '.join(PRESETS)}")
    fields = dict(PRESETS[name])
    if "degree" in value and "continuity" not in value and name != "default":
        fields.pop("continuity", None)  # the report's C3 belongs to its degree 7
    return {**fields, **value}


def preset(name: str, **overrides) -> QPSettings:
    """Named formulations: 'default' (degree 7, snap, C4, Bernstein corridor), 'report' (the founding
    report: degree 7, snap, C3, fixed waypoints, zero v and a at the ends, boundary at 25 samples) and 'fast'
    (degree 5, C2; with it the time allocation's budget is FAST_RESOLVES solves: TrajectorySettings).
    Settings derived from the degree (continuity) follow an overridden degree unless given too."""
    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r}; use one of {', '.join(PRESETS)}")
    fields = dict(PRESETS[name])
    if "degree" in overrides and "continuity" not in overrides and name != "default":
        fields.pop("continuity", None)  # the report's C3 belongs to its degree 7
    return QPSettings(**{**fields, **overrides})


@dataclass(frozen=True, eq=False)
class QPStructure:
    """Constant matrices for N pieces under one QPSettings. Row groups are recorded so numbers can be
    filled in without rebuilding anything."""

    settings: QPSettings
    n_pieces: int
    L: sp.csr_matrix  # (N (n+1-r), nx)
    cost_rows: np.ndarray  # piece of each cost row
    A_C: sp.csr_matrix
    A_L: sp.csr_matrix
    A_R: sp.csr_matrix
    eq_kind: np.ndarray  # 0 zero rhs, 1 waypoint (eq_ref = waypoint index), 2 continuity (eq_ref = joint, eq_ord)
    eq_ref: np.ndarray
    eq_ord: np.ndarray
    G: sp.csr_matrix
    in_kind: np.ndarray  # 0 corridor box of piece in_ref, 1 free bounds, 2 velocity of piece, 3 acceleration
    in_ref: np.ndarray
    K: sp.csr_matrix  # (n_cones, nx): cone k bounds || K_k X ||_2 (the three axes of one difference)
    cone_kind: np.ndarray  # 2 velocity, 3 acceleration
    cone_ref: np.ndarray  # piece of each cone
    extra: dict = field(default_factory=dict)
    # the objective's parts (QPSettings.cost_parts): per part its Quadratic and weight; per cost row its part,
    # the exponent of its piece's duration and its weight (row weight = weight T_i^power)
    cost_parts: tuple = ()
    cost_part: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    cost_power: np.ndarray = field(default_factory=lambda: np.zeros(0))
    cost_coef: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def n_cones(self) -> int:
        """Number of second-order cones (Euclidean-norm limits), each of dimension 4."""
        return self.K.shape[0]

    @property
    def n_vars(self) -> int:
        """Unknowns per axis."""
        return self.n_pieces * (self.settings.degree + 1)


def build_structure(settings: QPSettings, n_pieces: int, *, with_inequalities: bool = True,
                    free_joints: tuple[bool, ...] | None = None,
                    limit_parts: tuple[int, ...] | None = None) -> QPStructure:
    """Assemble the constant matrices for N pieces. free_joints (N-1,): interior joints whose position is free
    whatever the waypoint mode (points the corridor inserted, not the path's own waypoints). limit_parts (N,):
    per piece, the number of equal sub-intervals whose derivative control points carry the limits (None:
    settings.limit_parts on every piece; the allocation refines the pieces whose limits bind)."""
    s, N = settings, n_pieces
    free_joints = tuple(free_joints) if free_joints is not None else (False,) * max(N - 1, 0)
    limit = tuple(int(p) for p in limit_parts) if limit_parts is not None else (s.limit_parts,) * N
    if len(limit) != N or min(limit, default=1) < 1:
        raise ValueError(f"limit_parts: {len(limit)} values >= 1 for {N} pieces")
    parts = s.cost_parts()
    Lp = parts[0][0].factor if len(parts) == 1 else np.vstack([q.factor for q, _ in parts])
    part = np.concatenate([np.full(q.factor.shape[0], j) for j, (q, _) in enumerate(parts)])
    L = sp.block_diag([Lp] * N, format="csr")
    cost_rows = np.repeat(np.arange(N), Lp.shape[0])
    cost_part = np.tile(part, N)
    cost_power = np.array([q.power for q, _ in parts])[cost_part]
    cost_coef = np.array([w for _, w in parts])[cost_part]
    eq = _equality_rows(s, N, free_joints)
    if with_inequalities:
        G, in_kind, in_ref = _inequality_rows(s, N, limit)
        K, cone_kind, cone_ref = _limit_rows(s, limit, cones=True)
    else:
        G, K = sp.csr_matrix((0, N * (s.degree + 1))), sp.csr_matrix((0, N * (s.degree + 1)))
        in_kind = in_ref = cone_kind = cone_ref = np.zeros(0, int)
    return QPStructure(s, N, L, cost_rows, *eq, G, in_kind, in_ref, K, cone_kind, cone_ref,
                       {"free_joints": free_joints, "limit_parts": limit}, parts, cost_part, cost_power, cost_coef)


class _Rows:
    """Sparse rows collected one at a time: entries (row, col, value) into three target matrices (C: constant,
    L: scaled by a, R: scaled by b), and per row its kind, reference and derivative order (QPStructure.eq_*)."""

    def __init__(self, nx: int):
        self.nx = nx
        self.entries = {"C": [], "L": [], "R": []}
        self.kind, self.ref, self.order = [], [], []

    def add(self, target: str, entries) -> None:
        """Entries (col, value) of the current row into one target matrix."""
        row = len(self.kind)
        self.entries[target] += [(row, col, val) for col, val in entries]

    def close(self, kind: int, ref: int, order: int) -> None:
        """End the current row with its kind, reference (waypoint or joint) and derivative order."""
        self.kind.append(kind)
        self.ref.append(ref)
        self.order.append(order)

    def matrix(self, target: str) -> sp.csr_matrix:
        """One target as a (rows, nx) CSR matrix."""
        entries = self.entries[target]
        if not entries:
            return sp.csr_matrix((len(self.kind), self.nx))
        r_, c_, v_ = zip(*entries, strict=True)
        return sp.csr_matrix((v_, (r_, c_)), shape=(len(self.kind), self.nx))


def _equality_rows(s: QPSettings, N: int, free_joints: tuple[bool, ...]):
    """The equality rows in order: start (position, zero derivatives), per interior joint its position (two fixed
    waypoint rows, or C0 for a free one) and C1..Ck continuity, then the end. Returns A_C, A_L, A_R, eq_kind,
    eq_ref, eq_ord (QPStructure)."""
    n, k = s.degree, s.continuity
    m = n + 1
    rows = _Rows(N * m)

    def var(i, j):
        return i * m + j

    def ends(piece: int, at_end: bool, waypoint: int) -> None:  # position, then zero derivatives 1..ends
        rows.add("C", [(var(piece, n if at_end else 0), 1.0)])
        rows.close(1, waypoint, 0)
        for j in range(1, s.ends + 1):
            e0, e1 = derivative_at_ends(n, j)
            q = range(n - j, m) if at_end else range(j + 1)  # Bernstein: the j-th derivative at s=0 uses c_0..c_j
            rows.add("C", [(var(piece, c), (e1 if at_end else e0)[c] / falling(n, j)) for c in q])
            rows.close(0, waypoint, j)

    ends(0, False, 0)
    for i in range(N - 1):  # interior joints between piece i and i+1
        if s.waypoints != "free" and not free_joints[i]:  # None (the back end's choice) is fixed here
            for piece, q in ((i, n), (i + 1, 0)):
                rows.add("C", [(var(piece, q), 1.0)])
                rows.close(1, i + 1, 0)
        else:  # free waypoint: C0 only, position free inside both boxes
            rows.add("C", [(var(i, n), 1.0), (var(i + 1, 0), -1.0)])
            rows.close(0, i + 1, 0)
        for j in range(1, k + 1):
            e0, e1 = derivative_at_ends(n, j)
            f = falling(n, j)
            rows.add("L", [(var(i, q), e1[q] / f) for q in range(n - j, m)])
            rows.add("R", [(var(i + 1, q), -e0[q] / f) for q in range(j + 1)])
            rows.close(2, i, j)
    ends(N - 1, True, N)
    return (rows.matrix("C"), rows.matrix("L"), rows.matrix("R"), np.array(rows.kind), np.array(rows.ref),
            np.array(rows.order))


def _inequality_rows(s: QPSettings, N: int, parts: tuple[int, ...]):
    """The bounded rows lo <= G X <= hi: the corridor (every control point, or the boundary at s.samples points
    per piece for corridor 'none') and, with limits 'axis', the per-axis limit rows. Returns G, in_kind, in_ref."""
    n = s.degree
    m = n + 1
    nx = N * m
    if s.corridor in ("bernstein", "decomposition"):
        blocks = [sp.identity(nx, format="csr")]
        in_kind, in_ref = [0] * nx, list(np.repeat(np.arange(N), m))
    else:
        Bs = basis(n, np.linspace(0, 1, s.samples))
        blocks = [sp.block_diag([sp.csr_matrix(Bs)] * N, format="csr")]
        in_kind = [0] * (N * s.samples)  # mode none: the pieces' boxes are the free bounds
        in_ref = list(np.repeat(np.arange(N), s.samples))
    D, kind, ref = _limit_rows(s, parts, cones=False)
    if D.shape[0]:
        blocks.append(D)
        in_kind += list(kind)
        in_ref += list(ref)
    return sp.vstack(blocks, format="csr"), np.array(in_kind, dtype=int), np.array(in_ref, dtype=int)


def _limit_rows(s: QPSettings, parts: tuple[int, ...], cones: bool):
    """The speed (kind 2) and acceleration (kind 3) limit rows on the derivative control points of each piece's
    `parts` sub-intervals (de Casteljau: a tighter hull), if the limits are of this form (cones: limits 'norm';
    else 'axis'). Returns the rows' matrix, their kinds and their pieces."""
    N = len(parts)
    nx = N * (s.degree + 1)
    blocks, kind, ref = [], [], []
    if (s.limits != "axis") == cones:
        for lim_kind, lim, j in ((2, s.vmax, 1), (3, s.amax, 2)):
            if lim is None:
                continue
            D1 = difference_matrix(s.degree, j)
            Dm = {p: subdivision_matrix(s.degree - j, p) @ D1 if p > 1 else D1 for p in set(parts)}
            blocks.append(sp.block_diag([sp.csr_matrix(Dm[p]) for p in parts], format="csr"))
            rows = np.array([Dm[p].shape[0] for p in parts])
            kind += [lim_kind] * int(rows.sum())
            ref += list(np.repeat(np.arange(N), rows))
    M = sp.vstack(blocks, format="csr") if blocks else sp.csr_matrix((0, nx))
    return M, np.array(kind, dtype=int), np.array(ref, dtype=int)


@dataclass(frozen=True, eq=False)
class QPNumbers:
    """Parameter values for one instance, in local coordinates: cost row weights (sqrt), continuity scalings
    a, b, right-hand side B (m_eq, 3), inequality bounds lo, hi (m_in, 3), cone bounds t (n_cones,), the cost
    scale to undo, the durations T (N,) s, and the origin O (nx, 3) m with X = O + (the back end's answer)."""

    sqrt_w: np.ndarray
    a: np.ndarray
    b: np.ndarray
    B: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    cost_scale: float
    cone_t: np.ndarray
    durations: np.ndarray
    origin: np.ndarray

    @property
    def piece_origin(self) -> np.ndarray:
        """The origin of each piece (N, 3) m: a back end's local X plus this is the global control points."""
        return self.origin[:: len(self.origin) // len(self.durations)]


def qp_numbers(st: QPStructure, durations: np.ndarray, waypoints: np.ndarray, box_lo: np.ndarray | None,
               box_hi: np.ndarray | None, free_lo: np.ndarray, free_hi: np.ndarray,
               cost_scale: float | None = None) -> QPNumbers:
    """Fill the parameters: durations (N,) s, waypoints (N+1, 3) m, boxes (N, 3) m, free bounds (3,) m.
    cost_scale (SI cost): what the objective is divided by; default the largest weight T_i^(1-2r) (what HiGHS and
    ProxQP need: with the geometric mean HiGHS ran over 120 s and ProxQP said infeasible on a map2 instance).
    Scaled so, the objective can be 1e-7 when one piece is short, and Clarabel at 1e-9 then stops short of the
    optimum (153 for 116 on a map1 instance); a caller that knows the cost's size passes it instead."""
    s = st.settings
    T = np.asarray(durations, float)
    if T.shape != (st.n_pieces,) or not np.all(np.isfinite(T)) or np.any(T <= 0):
        raise ConfigError(f"durations must be {st.n_pieces} finite values > 0 s")
    W = part_weights(st.cost_parts, T)
    w = W.sum(axis=1)
    scale = float(cost_scale) if cost_scale is not None and cost_scale > 0 else float(w.max())
    sqrt_w = np.sqrt(W / scale)[st.cost_rows, st.cost_part]
    m_eq = len(st.eq_kind)
    a = np.zeros(m_eq)
    b = np.zeros(m_eq)
    cont = st.eq_kind == 2
    if np.any(cont):
        i = st.eq_ref[cont]
        j = st.eq_ord[cont]
        rho = (T[i] / T[i + 1]) ** j
        a[cont] = 1.0 / np.maximum(1.0, rho)
        b[cont] = rho * a[cont]
    B = np.zeros((m_eq, 3))
    wp = st.eq_kind == 1
    B[wp] = np.asarray(waypoints, float)[st.eq_ref[wp]]
    m_in = len(st.in_kind)
    lo = np.full((m_in, 3), -np.inf)
    hi = np.full((m_in, 3), np.inf)
    for kind in (0, 1, 2, 3):
        sel = st.in_kind == kind
        if not np.any(sel):
            continue
        piece = st.in_ref[sel]
        if kind == 0:
            lo[sel], hi[sel] = box_lo[piece], box_hi[piece]
        elif kind == 1:
            lo[sel], hi[sel] = free_lo, free_hi
        else:
            v = limit_bound(st, kind, T[piece])[:, None]
            lo[sel], hi[sel] = -v, v
    cone_t = limit_bound(st, 2, T[st.cone_ref]) if st.n_cones else np.zeros(0)
    if st.n_cones:
        acc = st.cone_kind == 3
        cone_t[acc] = limit_bound(st, 3, T[st.cone_ref[acc]])
    # local coordinates: each piece relative to the midpoint of its own waypoints, so the unknowns are of the
    # size of the piece (a 5 cm piece next to a 2 m box keeps its digits; its derivatives scale as T^-k)
    wpa = np.asarray(waypoints, float)
    O = np.repeat((wpa[:-1] + wpa[1:]) / 2, s.degree + 1, axis=0)
    # positions move with the origin; derivative rows (orders >= 1: their coefficients sum to zero) do not, and
    # are kept exactly 0 (A O would leave ~1e-15 x the map's size there, which a 0.05 s piece turns into 1e-6
    # of snap)
    pos = st.eq_ord == 0
    A = (st.A_C + sp.diags(a) @ st.A_L + sp.diags(b) @ st.A_R).tocsr()[pos]
    B[pos] = B[pos] - A @ O
    if m_in:
        GO = st.G @ O
        lo, hi = lo - GO, hi - GO
    return QPNumbers(sqrt_w, a, b, B, lo, hi, scale, cone_t, T, O)


def part_weights(parts, T: np.ndarray) -> np.ndarray:
    """(N, parts): each part's weight on each piece, weight x T_i^power (SI: the part's cost is this times
    || L c_i ||^2); parts: QPStructure.cost_parts (QPSettings.cost_parts())."""
    T = np.asarray(T, float)
    return np.column_stack([w * T ** q.power for q, w in parts])


def piece_weights(parts, T: np.ndarray) -> np.ndarray:
    """(N,): the sum of the parts' weights on each piece (a single derivative r: T_i^(1-2r)), the cost's scale."""
    return part_weights(parts, T).sum(axis=1)


def scale_cost(parts, tau: float) -> float:
    """sum over parts of weight x tau^(power + 4) (a derivative r: tau^(5-2r)): the cost of a piece of duration
    tau whose acceleration is of unit size (m/s^2), the quantity each part measures then of size tau^-(k-2)."""
    return sum(w * float(tau) ** (q.power + 4.0) for q, w in parts)


def limit_bound(st: QPStructure, kind: int, T: np.ndarray) -> np.ndarray:
    """Bound on the s-derivative control points D_j c: vmax T (kind 2, j = 1) or amax T^2 (kind 3, j = 2), m."""
    s = st.settings
    return s.vmax * T if kind == 2 else s.amax * T**2


def standard_form(st: QPStructure, num: QPNumbers):
    """Per-axis matrices: P (nx, nx) for 1/2 x'Px, A_eq (m_eq, nx), and G (m_in, nx) with num's bounds."""
    W = sp.diags(num.sqrt_w)
    WL = W @ st.L
    P = 2.0 * (WL.T @ WL)
    A = st.A_C + sp.diags(num.a) @ st.A_L + sp.diags(num.b) @ st.A_R
    return P.tocsc(), A.tocsr(), st.G
