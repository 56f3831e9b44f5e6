"""Cost terms of the trajectory QP: named records, each contributing a quadratic form, in a registry open to
modules from outside the package (like Drake's AddQuadraticCost / AddL2NormCost on a MathematicalProgram).

A piece i of duration T_i has Bernstein control points c_i (n+1, per axis, local coordinates) on normalised
time s in [0, 1]. A term's `form(degree)` returns its parts, each a `Quadratic(factor L, power p)`, and the
term contributes

    sum_i sum_parts T_i^p || L c_i ||^2      (per axis, summed over the three)

to the objective, times its weight. Durations enter only through the powers: any integral over time of a
quadratic form in the time derivatives of the trajectory is of this kind, since d^k/dt^k = T^-k d^k/ds^k and
dt = T ds (the k-th derivative's squared integral is T^(1-2k) c' H_k c; a cross term of derivatives j and k is
T^(1-j-k) c' M c). Kept so, the QP's structure stays constant (L) and only the row weights depend on T, as
constants times powers of T: the conic model's gradient and curvature in log T stay exact (conic.py).

The built-in terms are velocity, acceleration, jerk, snap and crackle (the integral of the squared k-th
derivative, k = 1..5: what `trajectory.qp.minimize` names). `trajectory.qp.costs` combines terms with weights
({jerk = 1.0, snap = 0.1}: the objective jerk + 0.1 snap). A new term is one module and one registration:

    from quadplan.trajectory.costs import CostTerm, derivative_integral, register_cost

    def jerk_and_snap(degree):
        return (derivative_integral(degree, 3), derivative_integral(degree, 4))

    register_cost(CostTerm("jerk_snap", jerk_and_snap, min_degree=4, summary="jerk + snap"))

(named in $QUADPLAN_PLUGINS or an entry point so that every process knows it: quadplan/plugins.py).
"""

from __future__ import annotations

import dataclasses
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..plugins import NAME_PATTERN, load_plugins, registered_from
from .bernstein import cost_factor, cost_matrix

MAX_DEGREE = 20  # QPSettings.degree's range
PSD_TOL = 1e-10  # from_matrix: eigenvalues below -PSD_TOL x the largest refuse the matrix


@dataclass(frozen=True, eq=False)
class Quadratic:
    """One part of a cost term on one piece: T^power || factor @ c ||^2 = T^power c' matrix c, with c the piece's
    control points along one axis (n+1,). factor (rows, n+1); matrix (n+1, n+1) = factor' factor (given for the
    built-in terms: the symmetrised D' G D the direct KKT back end has always used); order: the derivative whose
    squared integral this is (None: another form), so that a trajectory's cost is integrated the way it always
    was (optimise.trajectory_cost)."""

    factor: np.ndarray
    power: float
    matrix: np.ndarray | None = None
    order: int | None = None

    def __post_init__(self):
        L = np.asarray(self.factor, float)
        if L.ndim != 2 or not np.all(np.isfinite(L)):
            raise ConfigError(f"Quadratic: factor must be a finite (rows, n+1) matrix, got shape {L.shape}")
        p = self.power
        if isinstance(p, bool) or not isinstance(p, int | float) or not np.isfinite(p):
            raise ConfigError(f"Quadratic: power {p!r}: a finite number (the exponent of the piece's duration)")
        M = L.T @ L if self.matrix is None else np.asarray(self.matrix, float)
        if M.shape != (L.shape[1], L.shape[1]):
            raise ConfigError(f"Quadratic: matrix is {M.shape}, the factor's columns {L.shape[1]}")
        object.__setattr__(self, "factor", L)
        object.__setattr__(self, "matrix", M)
        object.__setattr__(self, "power", float(p))


def derivative_integral(degree: int, k: int) -> Quadratic:
    """The integral over a piece of the squared k-th time derivative: T^(1-2k) c' H_k c (bernstein.py)."""
    return Quadratic(cost_factor(degree, k), 1.0 - 2 * k, cost_matrix(degree, k), k)


def from_matrix(M, power: float) -> Quadratic:
    """A part given by its symmetric positive semi-definite matrix M (n+1, n+1) (AddQuadraticCost's Q), factored
    here (eigen-decomposition; eigenvalues within round-off of 0 dropped); ConfigError for any other matrix."""
    M = np.asarray(M, float)
    if M.ndim != 2 or M.shape[0] != M.shape[1] or not np.all(np.isfinite(M)):
        raise ConfigError(f"from_matrix: a finite square matrix, got shape {M.shape}")
    if not np.allclose(M, M.T, rtol=1e-12, atol=1e-12 * max(1.0, float(np.abs(M).max(initial=0.0)))):
        raise ConfigError("from_matrix: the matrix is not symmetric; pass (M + M') / 2")
    lam, V = np.linalg.eigh((M + M.T) / 2)
    top = max(float(lam.max(initial=0.0)), 1e-300)
    if lam.min(initial=0.0) < -PSD_TOL * top:
        raise ConfigError(f"from_matrix: eigenvalue {lam.min():.3g} < 0: a cost's matrix must be positive "
                          "semi-definite")
    keep = lam > PSD_TOL * top
    return Quadratic(np.sqrt(lam[keep])[:, None] * V[:, keep].T, power, M)


@dataclass(frozen=True, eq=False)
class CostTerm:
    """A named cost term: form(degree) -> its Quadratic parts (one or a tuple) for pieces of that degree;
    min_degree: the lowest degree at which it is not identically zero (QPSettings refuses a lower one); unit:
    its unit when it is one physical quantity ('m^2/s^7'; '' otherwise); summary: one line for listings. module
    and file: where it was registered (filled in by register_cost)."""

    name: str
    form: Callable
    min_degree: int = 1
    unit: str = ""
    summary: str = ""
    module: str = ""
    file: str = ""

    def parts(self, degree: int) -> tuple[Quadratic, ...]:
        """Its parts at this degree, checked: Quadratics whose factors have degree + 1 columns."""
        out = self.form(degree)
        out = (out,) if isinstance(out, Quadratic) else tuple(out)
        for q in out:
            if not isinstance(q, Quadratic):
                raise ConfigError(f"cost {self.name}: form({degree}) must return Quadratic parts, got "
                                  f"{type(q).__name__}")
            if q.factor.shape[1] != degree + 1:
                raise ConfigError(f"cost {self.name}: form({degree}) gave a factor of {q.factor.shape[1]} columns; "
                                  f"a degree-{degree} piece has {degree + 1} control points")
            moved = float(np.abs(q.factor.sum(axis=1)).max(initial=0.0))
            if moved > 1e-9 * max(1.0, float(np.abs(q.factor).max(initial=0.0))):
                raise ConfigError(f"cost {self.name}: form({degree}) sees the piece's position (its factor times a "
                                  "constant piece is not 0): the QP poses each piece relative to its own origin, "
                                  "so a term may weigh derivatives of order >= 1 only")
        return out


def _derivative_term(name: str, k: int) -> CostTerm:
    return CostTerm(name, lambda degree: derivative_integral(degree, k), min_degree=k,
                    unit=f"m^2/s^{2 * k - 1}" if k > 1 else "m^2/s",
                    summary=f"integral of the squared {name} (the {k}-th derivative of position)",
                    module=__name__, file=__file__)


DERIVATIVES = {"velocity": 1, "acceleration": 2, "jerk": 3, "snap": 4, "crackle": 5}
_BUILTIN = frozenset(DERIVATIVES)
REGISTRY: dict[str, CostTerm] = {name: _derivative_term(name, k) for name, k in DERIVATIVES.items()}


def register_cost(term: CostTerm, replace: bool = False) -> CostTerm:
    """Add a cost term (from any package): trajectory.qp.costs (--costs, scenario files, sweeps) then takes its
    name. Its form is called at min_degree and at degree 7 here, so a bad record is refused now, in one line
    (ConfigError). replace: allow a name registered already from outside (the built-in ones stay)."""
    if not isinstance(term, CostTerm):
        raise ConfigError(f"register_cost takes a CostTerm, got {type(term).__name__}")
    name = term.name
    if not isinstance(name, str) or not re.fullmatch(NAME_PATTERN, name):
        raise ConfigError(f"cost name {name!r}: letters, digits and _ . + - only, starting with a letter")
    if name in _BUILTIN or (name in REGISTRY and not replace):
        raise ConfigError(f"a cost term named {name!r} is registered already" +
                          ("" if name in _BUILTIN else " (replace=True to replace it)"))
    if not callable(term.form):
        raise ConfigError(f"cost {name}: form must be a function degree -> Quadratic parts, got "
                          f"{type(term.form).__name__}")
    d = term.min_degree
    if isinstance(d, bool) or not isinstance(d, int) or not 1 <= d <= MAX_DEGREE:
        raise ConfigError(f"cost {name}: min_degree {d!r}: an integer 1..{MAX_DEGREE}")
    for f in ("unit", "summary"):
        if not isinstance(getattr(term, f), str):
            raise ConfigError(f"cost {name}: {f}={getattr(term, f)!r} is not a str")
    for degree in sorted({d, max(d, 7)}):
        try:
            parts = term.parts(degree)
        except ConfigError:
            raise
        except Exception as e:  # noqa: BLE001  (a user's form failing is theirs to see, in one line)
            raise ConfigError(f"cost {name}: form({degree}) failed: {type(e).__name__}: {e}") from None
        if not parts:
            raise ConfigError(f"cost {name}: form({degree}) gave no parts")
    if not term.module:
        term = dataclasses.replace(term, **registered_from(sys._getframe(1)))
    REGISTRY[name] = term
    return term


def unregister_cost(name: str) -> None:
    """Remove a cost term added by register_cost (the built-in ones stay)."""
    if name in _BUILTIN:
        raise ConfigError(f"{name} is built in and cannot be removed")
    REGISTRY.pop(name, None)


def cost_names() -> tuple[str, ...]:
    """Every registered cost term (the plugins' included)."""
    load_plugins()
    return tuple(REGISTRY)


def cost_term(name: str) -> CostTerm:
    """The registered term of this name; ConfigError naming the registered ones otherwise."""
    if name not in REGISTRY:
        load_plugins()
    if name not in REGISTRY:
        import difflib

        close = difflib.get_close_matches(str(name), list(REGISTRY), n=1, cutoff=0.6)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ConfigError(f"cost term {name!r} is not registered{hint}; registered: {', '.join(REGISTRY)} "
                          "(register_cost adds one)")
    return REGISTRY[name]


def parse_costs(value) -> tuple[tuple[str, float], ...]:
    """The user's spelling of a combination of terms -> ((name, weight), ...) sorted by name: a table
    {jerk = 1.0, snap = 0.1}, the text 'jerk=1,snap=0.1' (a name alone has weight 1; '' or 'none' is no
    table: minimize alone), or pairs [[name, weight], ...] (as run.json echoes it). Weights are finite numbers > 0."""
    if isinstance(value, str) and value.strip().lower() == "none":
        return ()
    if isinstance(value, str):
        items = []
        for part in (p.strip() for p in value.split(",")):
            if not part:
                continue
            name, eq, w = part.partition("=")
            try:
                weight = float(w) if eq else 1.0
            except ValueError:
                raise ConfigError(f"{value!r}: weight {w!r} of {name.strip()} is not a number; write "
                                  "name=weight,... (e.g. jerk=1,snap=0.1)") from None
            items.append((name.strip(), weight))
    elif isinstance(value, dict):
        items = list(value.items())
    elif isinstance(value, list | tuple) and all(isinstance(p, list | tuple) and len(p) == 2 for p in value):
        items = [tuple(p) for p in value]
    else:
        raise ConfigError(f"{value!r}: a table of term names and weights ({{jerk = 1.0, snap = 0.1}}) or "
                          "'jerk=1,snap=0.1'")
    out = {}
    for name, w in items:
        if not isinstance(name, str):
            raise ConfigError(f"term name {name!r} is not text")
        cost_term(name)
        if isinstance(w, bool) or not isinstance(w, int | float) or not np.isfinite(w) or not w > 0:
            raise ConfigError(f"{name} = {w!r}: a weight must be a finite number > 0")
        if name in out:
            raise ConfigError(f"{name} is given twice; give each term once")
        out[name] = float(w)
    return tuple(sorted(out.items()))


def show_costs(value) -> str:
    """((name, weight), ...) -> 'jerk=1,snap=0.1' (what --costs takes; 'none' for none)."""
    if not value:
        return "none"
    return ",".join(f"{n}={w:g}" if float(f"{w:g}") == w else f"{n}={w!r}" for n, w in value)


__all__ = ["DERIVATIVES", "REGISTRY", "CostTerm", "Quadratic", "cost_names", "cost_term", "derivative_integral",
           "from_matrix", "parse_costs", "register_cost", "show_costs", "unregister_cost"]
