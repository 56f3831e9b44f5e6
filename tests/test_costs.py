"""Cost terms from outside the package: a module written here registers a term (one module, one registration
call), map1 is planned with it, and the answer is checked against independent references: the integral of the
squared derivatives of the returned trajectory by scipy.integrate.quad, the certificate's objective, the same
objective spelled with the built-in terms, and optimality against the snap-only trajectory at the same
durations. minimize = snap alone stays what it was."""

import importlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import MAPS
from scipy.integrate import quad
from scipy.linalg import null_space

from quadplan.errors import ConfigError
from quadplan.planning import plan
from quadplan.schema import column_values, dump, load, records
from quadplan.trajectory import (
    ModelCache,
    QPSettings,
    TrajectorySettings,
    build_structure,
    optimise,
    qp_numbers,
    solve_qp,
    trajectory_cost,
)
from quadplan.trajectory.certificate import objective
from quadplan.trajectory.conic import ConicModel
from quadplan.trajectory.costs import CostTerm, Quadratic, cost_names, from_matrix, register_cost, unregister_cost
from quadplan.trajectory.qp import standard_form
from quadplan.world import Robot, load_world

# the whole extension: its own matrices (Gauss-Legendre quadrature of numpy's Bernstein polynomials, not
# quadplan's Gram matrices), one registration
PLUGIN = '''
"""The integral of the squared acceleration plus the squared velocity, as a cost term of quadplan's QP."""
from math import comb

import numpy as np

from quadplan.trajectory.qp import standard_form
from quadplan.trajectory.costs import CostTerm, from_matrix, register_cost


def gram_of_derivative(degree, k):
    """M (n+1, n+1): int_0^1 q^(k)(s) q^(k)(s) ds = c' M c for q = sum c_j B_j^n, by Gauss-Legendre quadrature."""
    s, w = np.polynomial.legendre.leggauss(degree + 2)
    s, w = (s + 1) / 2, w / 2
    P = np.polynomial.Polynomial
    basis = [comb(degree, j) * P([0, 1]) ** j * P([1, -1]) ** (degree - j) for j in range(degree + 1)]
    V = np.array([b.deriv(k)(s) for b in basis])  # (n+1, nodes)
    return (V * w) @ V.T


def acc_vel(degree):
    return (from_matrix(gram_of_derivative(degree, 2), -3.0),  # int |a|^2 dt = T^-3 c' M_2 c
            from_matrix(gram_of_derivative(degree, 1), -1.0))  # int |v|^2 dt = T^-1 c' M_1 c


register_cost(CostTerm("acc_vel", acc_vel, min_degree=1, summary="integral of |a|^2 + |v|^2"))
'''


@pytest.fixture(scope="module")
def plugin(tmp_path_factory):
    where = tmp_path_factory.mktemp("plugin")
    (where / "acc_vel_cost.py").write_text(PLUGIN)
    sys.path.insert(0, str(where))
    try:
        importlib.import_module("acc_vel_cost")
        yield where
    finally:
        sys.path.remove(str(where))
        sys.modules.pop("acc_vel_cost", None)
        unregister_cost("acc_vel")


@pytest.fixture(scope="module")
def map1():
    w = load_world(MAPS / "map1.txt")
    p = plan(w, Robot(), time_limit=None, iterations=3000, seed=3)
    assert p.solved
    return w, p


def run(map1, durations=None, **qp):
    w, p = map1
    return optimise(p.path, w, Robot(), TrajectorySettings(qp=QPSettings(**qp)), head=len(p.start_escape) - 1,
                    tail=len(p.goal_escape) - 1, durations=durations)


def integral(traj, orders_weights):
    """sum of weight x int |d^k x / dt^k|^2 dt over every piece and axis, by scipy.integrate.quad."""
    total = 0.0
    for a, b in zip(traj.breaks[:-1], traj.breaks[1:], strict=True):
        mid = (a + b) / 2  # evaluate inside the piece (a break belongs to the next one)
        h = (b - a) / 2
        for k, wt in orders_weights:
            f = lambda u, k=k, m=mid, h=h: float(np.sum(traj.evaluate([m + h * u], k)[0] ** 2))  # noqa: E731
            total += wt * h * quad(f, -1 + 1e-15, 1 - 1e-15, epsabs=0, epsrel=1e-12, limit=200)[0]
    return total


def test_a_term_registered_from_outside_is_planned_with_and_certified(plugin, map1):
    assert "acc_vel" in cost_names()
    res = run(map1, costs={"acc_vel": 1.0})
    assert res.ok and res.certificate is not None and res.certificate.certified, res.attempts
    ref = integral(res.trajectory, [(2, 1.0), (1, 1.0)])
    assert res.cost == pytest.approx(ref, rel=1e-6)
    # the certificate's objective is the model's (every part's rows): the same sum of terms
    assert res.certificate.objective == pytest.approx(ref, rel=1e-6)
    # the same objective spelled with the built-in terms (quadplan's own Gram matrices) is the same optimum
    same = run(map1, costs={"acceleration": 1.0, "velocity": 1.0})
    # the durations come from the allocation's iterative optimum, which stops at a relative fall of F of 1e-2
    # over 3 steps: near it the cost is flat (second order), and two spellings whose matrices differ in round-off
    # stop at iterates 1e-3 apart (1.1e-3 on one piece with Python 3.10's numpy/scipy), their costs 1e-5 apart
    # (5e-5 on 3.10): each piece is held to the allocation's own tolerance, the flight time to 1e-4 ...
    assert same.cost == pytest.approx(res.cost, rel=1e-4)
    np.testing.assert_allclose(same.trajectory.durations, res.trajectory.durations, rtol=1e-2)
    assert same.trajectory.duration == pytest.approx(res.trajectory.duration, rel=1e-4)  # 3e-6 apart on 3.10
    # ... while at the same durations the two are one QP: the same certified optimum
    at = run(map1, durations=res.qp_instance, costs={"acceleration": 1.0, "velocity": 1.0}, vmax=2.0, amax=2.0)
    assert at.certified and at.cost == pytest.approx(res.cost, rel=1e-6)


def test_a_weighted_sum_is_the_optimum_of_its_own_objective(map1):
    snap = run(map1)
    T = snap.trajectory.durations
    both = run(map1, durations=T, costs={"jerk": 1.0, "snap": 0.25})
    assert both.ok and both.certificate.certified, both.attempts
    ref = integral(both.trajectory, [(3, 1.0), (4, 0.25)])
    assert both.cost == pytest.approx(ref, rel=1e-6)
    assert both.certificate.objective == pytest.approx(ref, rel=1e-6)
    # at the same durations and corridor, each trajectory is the better one under its own objective
    snap_at = run(map1, durations=T)
    assert snap_at.ok
    joint = QPSettings(costs={"jerk": 1.0, "snap": 0.25})
    assert trajectory_cost(both.trajectory, joint) <= trajectory_cost(snap_at.trajectory, joint) * (1 + 1e-9)
    assert trajectory_cost(snap_at.trajectory, 4) <= trajectory_cost(both.trajectory, 4) * (1 + 1e-9)
    assert trajectory_cost(both.trajectory, joint) < 0.999 * trajectory_cost(snap_at.trajectory, joint)


def test_snap_alone_is_unchanged_however_it_is_spelled(map1):
    default = run(map1)
    for qp in ({"minimize": "snap"}, {"minimize": 4}, {"costs": {"snap": 1.0}}, {"costs": "snap"}):
        other = run(map1, **qp)
        np.testing.assert_array_equal(other.trajectory.coefficients, default.trajectory.coefficients)
        np.testing.assert_array_equal(other.trajectory.durations, default.trajectory.durations)
        assert other.cost == default.cost
    assert default.cost == pytest.approx(integral(default.trajectory, [(4, 1.0)]), rel=1e-6)


def _bad_form(degree):
    return np.eye(degree + 1)


@pytest.mark.parametrize("term, said", [
    ({"name": "x"}, "register_cost takes a CostTerm"),
    (CostTerm("bad name", lambda n: ()), "letters, digits"),
    (CostTerm("snap", lambda n: ()), "registered already"),
    (CostTerm("t1", 3), "form must be a function"),
    (CostTerm("t2", lambda n: (), min_degree=0), "min_degree 0"),
    (CostTerm("t3", _bad_form), "Quadratic parts"),
    (CostTerm("t4", lambda n: Quadratic(np.ones((1, n)), -1.0)), "control points"),
    (CostTerm("t5", lambda n: Quadratic(np.eye(n + 1), -1.0)), "sees the piece's position"),
    (CostTerm("t6", lambda n: 1 / 0), "ZeroDivisionError"),
    (CostTerm("t7", lambda n: ()), "gave no parts"),
])
def test_a_bad_record_is_refused_in_one_line(term, said):
    with pytest.raises(ConfigError, match=said) as e:
        register_cost(term)
    assert "\n" not in str(e.value)
    assert "t1" not in cost_names() and "t5" not in cost_names()


def test_from_matrix_refuses_what_is_not_positive_semi_definite():
    with pytest.raises(ConfigError, match="semi-definite"):
        from_matrix(np.diag([1.0, -1.0]), -1.0)
    with pytest.raises(ConfigError, match="not symmetric"):
        from_matrix(np.array([[1.0, 2.0], [0.0, 1.0]]), -1.0)
    q = from_matrix(np.array([[1.0, -1.0], [-1.0, 1.0]]), -1.0)
    np.testing.assert_allclose(q.factor.T @ q.factor, [[1.0, -1.0], [-1.0, 1.0]], atol=1e-14)


def test_the_costs_setting_comes_from_its_record_and_keeps_the_old_spellings():
    rec = {r.key: r for r in records(QPSettings, ("trajectory", "qp"))}["trajectory.qp.costs"]
    assert rec.flag == "--costs" and rec.column == "costs" and rec.sweep == "[grid] trajectory.qp.costs"
    qs = QPSettings(costs="snap=0.5,jerk=2")
    assert qs.costs == (("jerk", 2.0), ("snap", 0.5)) and qs.objective == qs.costs
    assert column_values(qs)["costs"] == "jerk=2,snap=0.5" and column_values(QPSettings())["costs"] == "none"
    assert load(QPSettings, dump(qs)) == qs  # run.json's echo reads back
    assert load(QPSettings, {"costs": {"jerk": 2, "snap": 0.5}}) == qs  # a TOML table
    assert QPSettings(costs="none").costs == () and QPSettings(costs="").costs == ()
    assert QPSettings(minimize="jerk").objective == (("jerk", 1.0),) and QPSettings().objective == (("snap", 1.0),)
    with pytest.raises(ConfigError, match="registered: velocity, acceleration, jerk, snap, crackle"):
        QPSettings(costs="jerkk=1")
    with pytest.raises(ConfigError, match="weight must be a finite number > 0"):
        QPSettings(costs={"jerk": 0.0})
    with pytest.raises(ConfigError, match="give the objective once"):
        QPSettings(minimize="jerk", costs="snap")
    with pytest.raises(ConfigError, match="needs degree >= 5"):
        QPSettings(degree=4, costs="crackle", continuity=1, end_derivatives=1)


def test_a_plugin_term_reaches_the_cli_through_quadplan_plugins(plugin, tmp_path):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(plugin), os.environ.get("PYTHONPATH", "")]),
           "QUADPLAN_PLUGINS": "acc_vel_cost"}
    exe = str(Path(sys.executable).parent / "quadplan")
    r = subprocess.run([exe, "traj", str(MAPS / "map1.txt"), "--seed", "3",
                        "--iterations", "3000", "--costs", "acc_vel=1", "--out", str(tmp_path / "t")],
                       capture_output=True, text=True, env=env, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "optimal" in r.stdout and "SI, a weighted sum" in r.stdout


@pytest.mark.parametrize("solver", ["kkt", "clarabel-direct", "clarabel", "slsqp"])
def test_every_back_end_takes_the_sum_of_terms(plugin, solver):
    """jerk + 0.25 snap on 4 pieces with inactive bounds: each back end's answer against a dense KKT solve whose
    cost matrices come from the plugin's own quadrature (not quadplan's Gram matrices)."""
    gram_of_derivative = sys.modules["acc_vel_cost"].gram_of_derivative
    qs = QPSettings(corridor="none", costs={"jerk": 1.0, "snap": 0.25})
    N, n = 4, qs.degree
    st = build_structure(qs, N, with_inequalities=solver != "kkt")
    rng = np.random.default_rng(4)
    T = rng.uniform(0.5, 2.0, N)
    wp = np.cumsum(rng.normal(0, 2, size=(N + 1, 3)), axis=0)
    big = np.full((N, 3), 1e3)
    num = qp_numbers(st, T, wp, -big, big, np.full(3, -1e3), np.full(3, 1e3))
    out = solve_qp(solver, st, num, ModelCache())
    assert out.X is not None, out.status
    P = np.zeros((N * (n + 1),) * 2)
    for i in range(N):
        blk = slice(i * (n + 1), (i + 1) * (n + 1))
        P[blk, blk] = T[i] ** -5 * gram_of_derivative(n, 3) + 0.25 * T[i] ** -7 * gram_of_derivative(n, 4)
    _, A, _ = standard_form(st, num)
    A = A.toarray()
    xp = np.linalg.lstsq(A, num.B, rcond=None)[0]  # on the equalities' null space: x = xp + Z z
    Z = null_space(A)
    ref = xp + Z @ np.linalg.solve(Z.T @ P @ Z, -Z.T @ P @ xp)
    J = lambda X: float(np.einsum("id,ij,jd->", X, P, X))  # noqa: E731
    assert J(out.X) == pytest.approx(J(ref), rel=1e-6)
    assert objective(st, num, out.X) == pytest.approx(J(out.X), rel=1e-9)  # the model's objective: the sum
    np.testing.assert_allclose(out.X, ref, atol=1e-5 * float(np.abs(ref).max()))


def test_the_gradient_and_curvature_of_a_sum_of_terms_match_finite_differences():
    """The allocation's dJ*/dT and d^2J*/d(log T)^2 with two powers of T in the cost rows (jerk T^-5, snap T^-7)
    against central differences of re-solved optima (corridor boxes, no limits)."""
    qs = QPSettings(costs={"jerk": 1.0, "snap": 0.25})
    N = 4
    st = build_structure(qs, N)
    rng = np.random.default_rng(5)
    T0 = rng.uniform(0.8, 1.6, N)
    wp = np.cumsum(rng.normal(0, 1.5, size=(N + 1, 3)), axis=0)
    lo = np.minimum(wp[:-1], wp[1:]) - 0.2  # tight boxes around each segment: some faces bind
    hi = np.maximum(wp[:-1], wp[1:]) + 0.2

    def numbers(T):
        return qp_numbers(st, T, wp, lo, hi, np.full(3, -1e3), np.full(3, 1e3))

    model = ConicModel(st, numbers(T0))
    sol = model.solve(numbers(T0), True)
    assert sol.X is not None and sol.grad is not None
    assert sorted(p for p, _ in sol.power_cost) == [-7.0, -5.0]
    fd = np.zeros(N)
    for i in range(N):
        h = 1e-5 * T0[i]
        up, dn = T0.copy(), T0.copy()
        up[i] += h
        dn[i] -= h
        fd[i] = (model.solve(numbers(up)).cost - model.solve(numbers(dn)).cost) / (2 * h)
    np.testing.assert_allclose(sol.grad, fd, rtol=1e-4, atol=1e-6 * np.abs(fd).max())
    H = sol.curvature(smooth=0.0)
    fh = np.zeros((N, N))
    for k in range(N):
        up, dn = T0.copy(), T0.copy()
        up[k] *= np.exp(1e-4)
        dn[k] *= np.exp(-1e-4)
        fh[:, k] = (up * model.solve(numbers(up), True).grad - dn * model.solve(numbers(dn), True).grad) / 2e-4
    np.testing.assert_allclose(H, fh, rtol=1e-3, atol=1e-4 * np.abs(fh).max())
