"""Certified answers (issue 25): every back end's answer is checked against the model it was handed; 'optimal'
only when the residuals hold and the objective is within 1e-6 of a dual bound. The reference optimum here is an
independent cvxpy model of the same instance (built in this file from the structure's matrices), not the
certificate's own Clarabel solve."""

from __future__ import annotations

import json
import subprocess
import sys
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from conftest import MAPS

from quadplan import Robot, load_world, plan
from quadplan.trajectory import Trajectory, TrajectorySettings, optimise
from quadplan.trajectory.certificate import GAP_TOL, certify
from quadplan.trajectory.optimise import corridor_for_path, corridor_numbers
from quadplan.trajectory.solvers import BACKENDS, ModelCache, solver_names


@lru_cache(maxsize=1)
def _map1():
    """map1's seeded, iteration-bounded RRT* path and piece durations the default allocation once gave, pinned
    in tests/data/map1_durations.json (so these tests keep one instance when the allocation changes; it has
    0.11 s pieces beside a 2.9 s one, a hard instance for the back ends)."""
    w = load_world(MAPS / "map1.txt")
    p = plan(w, Robot(), planner="RRTstar", iterations=3000, time_limit=60, seed=1)
    assert p.solved
    head, tail = len(p.start_escape) - 1, len(p.goal_escape) - 1
    ref = optimise(p.path, w, Robot(), head=head, tail=tail)
    assert ref.status == "optimal" and ref.certified
    T = np.array(json.loads((Path(__file__).parent / "data" / "map1_durations.json").read_text())["durations"])
    assert T.shape == ref.trajectory.durations.shape
    return w, p.path, head, tail, T


def _instance(settings: TrajectorySettings):
    w, path, head, tail, T = _map1()
    corridor, _ = corridor_for_path(path, w, Robot(), head, tail, settings.corridor_grow, settings.qp.corridor,
                                    settings.max_piece)
    st = ModelCache().structure(settings.qp, corridor.n_boxes, free_joints=corridor.free_joints)
    return st, corridor_numbers(st, corridor, T, w, Robot())


@lru_cache(maxsize=1)
def _independent_optimum() -> float:
    """The fixed-duration instance's optimum (SI), written here: a cvxpy + Clarabel solve of a model built from
    the structure's matrices gives the active set; the equality-constrained QP on it is solved exactly on the
    null space of the active rows (per axis: no cones), and the KKT conditions are checked (feasible, active
    multipliers of the bounding sign), so the value is exact to round-off, not to a solver's tolerance."""
    import cvxpy as cp
    import scipy.linalg as sl

    st, num = _instance(TrajectorySettings())
    A = st.A_C + np.diag(num.a) @ st.A_L.toarray() + np.diag(num.b) @ st.A_R.toarray()
    WL = np.sqrt(num.cost_scale) * num.sqrt_w[:, None] * st.L.toarray()
    G = st.G.toarray()
    X = cp.Variable((st.n_vars, 3))
    cons = [A @ X == num.B]
    for ax in range(3):
        up, dn = np.isfinite(num.hi[:, ax]), np.isfinite(num.lo[:, ax])
        cons += [G[up] @ X[:, ax] <= num.hi[up, ax], G[dn] @ X[:, ax] >= num.lo[dn, ax]]
    prob = cp.Problem(cp.Minimize(cp.sum_squares(WL @ X) / 50.0), cons)  # the optimum is ~57: order 1
    prob.solve(solver="CLARABEL")
    assert prob.status in ("optimal", "optimal_inaccurate")
    Q = WL.T @ WL
    total = 0.0
    for ax in range(3):
        g = G @ X.value[:, ax]
        up = np.isfinite(num.hi[:, ax]) & (num.hi[:, ax] - g < 1e-6)
        dn = np.isfinite(num.lo[:, ax]) & (g - num.lo[:, ax] < 1e-6)
        C = np.vstack([A, G[up], G[dn]])
        d = np.concatenate([num.B[:, ax], num.hi[up, ax], num.lo[dn, ax]])
        xp = np.linalg.lstsq(C, d, rcond=None)[0]
        Z = sl.null_space(C)
        Qs = Q / np.abs(Q).max()
        x = xp + Z @ np.linalg.solve(Z.T @ Qs @ Z, -Z.T @ Qs @ xp)
        assert np.abs(C @ x - d).max() < 1e-9
        gx = G @ x
        fin_up, fin_dn = np.isfinite(num.hi[:, ax]), np.isfinite(num.lo[:, ax])
        assert np.all(gx[fin_up] <= num.hi[fin_up, ax] + 1e-9) and np.all(gx[fin_dn] >= num.lo[fin_dn, ax] - 1e-9)
        mult = np.linalg.lstsq(C.T, -2 * Q @ x, rcond=None)[0][len(A):]
        assert np.all(mult[: up.sum()] >= -1e-8 * np.abs(mult).max(initial=1)) and \
            np.all(mult[up.sum():] <= 1e-8 * np.abs(mult).max(initial=1))
        total += float(x @ Q @ x)
    return total


QP_BACKENDS = [n for n in solver_names() if BACKENDS[n].qp and BACKENDS[n].inequalities]


@pytest.mark.parametrize("solver", QP_BACKENDS)
def test_every_back_end_is_certified_or_says_inaccurate(solver):
    """map1's fixed-duration instance (the default allocation's durations, corridor only): a back end's answer
    is 'optimal' only within 1e-6 of the independent optimum; otherwise 'inaccurate' (or failed) with the
    numbers. Measured before the certificate: daqp +39 %, HiGHS +9 %, SLSQP +6 %, all said 'optimal'."""
    w, path, head, tail, T = _map1()
    res = optimise(path, w, Robot(), TrajectorySettings(solver=solver, time_allocation="scaled"), head=head,
                   tail=tail, durations=T)
    best = _independent_optimum()
    assert res.allocation == "given" and np.allclose(res.trajectory.durations if res.ok else T, T)
    if res.status in ("optimal", "over limits"):  # certified ('over limits': this QP has no limits to bind)
        assert res.certified
        assert abs(res.certificate.objective - best) <= 2 * GAP_TOL * best
    elif res.ok:
        assert res.status == "inaccurate" and not res.certified
        c = res.certificate
        # what it says is true: its objective is that far above the optimum, or a residual is out
        assert c.gap > GAP_TOL or c.primal_residual > 1e-6
        assert c.objective >= best * (1 - 1e-6) or c.primal_residual > 1e-6
        assert any("not certified" in a for a in res.attempts)
    else:
        assert res.status.startswith("failed")


def test_certificate_detects_a_suboptimal_and_an_infeasible_answer():
    st, num = _instance(TrajectorySettings())
    from quadplan.trajectory.conic import ConicModel

    sol = ConicModel(st, num).solve(num, cost_ref=_independent_optimum())
    good = certify(st, num, sol.X)
    assert good.certified and abs(good.objective - _independent_optimum()) <= 1e-6 * good.objective
    # a feasible but worse answer: halfway to a straight-line guess that meets the equalities
    from quadplan.trajectory.optimise import polish_equalities

    worse = polish_equalities(st, num, sol.X + 0.01 * np.sin(np.arange(st.n_vars))[:, None])
    c = certify(st, num, worse)
    assert not c.certified and c.objective > good.objective and c.gap > GAP_TOL
    # moved 1 mm through a corridor face: the inequality residual says so
    G = st.G.toarray()
    row = int(np.argmax(np.isfinite(num.hi[:, 0])))
    shift = np.zeros_like(sol.X)
    col = int(np.argmax(np.abs(G[row])))
    shift[col, 0] = (num.hi[row, 0] - G[row] @ sol.X[:, 0] + 1e-3) / G[row, col]
    bad = certify(st, num, sol.X + shift)
    assert not bad.certified and bad.ineq_residual >= 1e-3 - 1e-9


def test_traj_durations_compares_back_ends_on_one_instance(tmp_path):
    """`traj --durations trajectory.json` of a file with durations only (no instance: this command's settings, a
    QP without limits): one solve at those durations; the instance key is the same for every back end of one
    formulation; an uncertified answer exits 1 and says why, a certified one over the limits ('over limits')
    exits 1 too; traj.json carries the numbers."""
    w, path, head, tail, T = _map1()
    # the pinned durations (the default's free waypoints: an instance DAQP does not solve to the certificate's
    # tolerance)
    res = optimise(path, w, Robot(), head=head, tail=tail, durations=T)
    res.trajectory.save(tmp_path / "trajectory.json")
    from quadplan.planning.files import write_points_csv

    write_points_csv(tmp_path / "path.csv", path)
    keys = {}
    for solver, certified in (("clarabel-direct", True), ("daqp", False)):
        out = tmp_path / solver
        p = subprocess.run([sys.executable, "-m", "quadplan.cli", "traj", str(MAPS / "map1.txt"), "--path",
                            str(tmp_path / "path.csv"), "--durations", str(tmp_path / "trajectory.json"),
                            "--solver", solver, "--out", str(out)], capture_output=True, text=True, timeout=300)
        assert p.returncode == 1, p.stdout + p.stderr
        d = json.loads((out / "traj.json").read_text())
        assert d["allocation"] == "given" and d["certified"] == certified
        assert d["certificate"]["eq_residual"] <= 1e-6 and np.isfinite(d["certificate"]["bound"])
        keys[solver] = d["instance"]
        if certified:
            assert d["status"] == "over limits" and "FAILED: over limits" in p.stdout and d["max_speed"] > 2.0
        else:
            assert "FAILED: inaccurate" in p.stdout and "away from the exact optimum" in p.stdout
    assert keys["clarabel-direct"] == keys["daqp"]
    # a durations file for another corridor is refused before any work
    bad = tmp_path / "short.json"
    bad.write_text(json.dumps({"durations": [1.0, 2.0], "coefficients": [[[0, 0, 0]] * 8] * 2}))
    p = subprocess.run([sys.executable, "-m", "quadplan.cli", "traj", str(MAPS / "map1.txt"), "--path",
                        str(tmp_path / "path.csv"), "--durations", str(bad)], capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 2 and "2 values for a corridor of" in p.stderr and "Traceback" not in p.stderr


def test_time_limits_are_statuses_naming_the_solve_that_ran_out():
    """A back end stopped by --solver-time is 'time limit' (a failure), never an 'optimal_inaccurate' success;
    the allocation's own Clarabel solve running out is named as such (it was blamed on the chosen back end).
    Limits of 1-2 ms: SCS takes ~0.1 s and Clarabel's first allocation solve several ms on this instance."""
    from quadplan.pipeline import trajectory_failure

    w, path, head, tail, T = _map1()
    r = optimise(path, w, Robot(), TrajectorySettings(solver="scs", solver_time=0.002), head=head, tail=tail,
                 durations=T)
    assert r.status in ("time limit", "failed: time limit") and trajectory_failure(r).startswith("time limit")
    r = optimise(path, w, Robot(), TrajectorySettings(solver="osqp", solver_time=0.001), head=head, tail=tail)
    assert not r.ok and r.status == "failed: the time allocation's Clarabel solve: time limit"


def test_cost_reference_is_the_cost_of_box_sized_derivatives():
    """cost_reference = sum_i diag_i^2 T_i^(1-2r), written out for the instance's own boxes and durations."""
    from quadplan.trajectory.certificate import cost_reference

    st, num = _instance(TrajectorySettings())
    w, path, head, tail, T = _map1()
    corridor, _ = corridor_for_path(path, w, Robot(), head, tail)
    diag = np.linalg.norm(corridor.hi - corridor.lo, axis=1)
    assert cost_reference(st, num) == pytest.approx(float(np.sum(diag ** 2 * T ** (1 - 2 * 4))), rel=1e-12)


def test_a_zero_cost_optimum_is_certified_by_the_absolute_floor():
    """map4 (RRT* seed 1) at degree 5 with a snap cost: a zero-snap spline fits (optimum ~1e-23), Clarabel's
    bound is -4.5e-13, and the solve's own objective scale (0.008) made the floor 8e-15: every answer was
    "inaccurate" (exit 1). The floor now has the instance's own scale too; the certificate still needs the
    difference to be within it (a worse answer fails, as test_certificate_detects_... checks)."""
    from quadplan.trajectory import QPSettings

    w = load_world(MAPS / "map4.txt")
    p = plan(w, Robot(), planner="RRTstar", iterations=3000, time_limit=60, seed=1)
    assert p.solved
    d5 = optimise(p.path, w, Robot(), TrajectorySettings(qp=QPSettings(degree=5)), head=p.head, tail=p.tail)
    d7 = optimise(p.path, w, Robot(), TrajectorySettings(), head=p.head, tail=p.tail)
    assert d5.status == "optimal" and d5.certified and d7.certified
    c = d5.certificate
    assert abs(c.objective - c.bound) < 1e-9 and c.gap <= GAP_TOL
    assert d5.trajectory.duration <= 1.1 * d7.trajectory.duration  # the degree-5 target


@pytest.mark.parametrize("solver", solver_names())
def test_traj_durations_re_solves_the_runs_own_instance(tmp_path, solver, capsys):
    """Issue 35: `traj --durations trajectory.json` of the default run's own file is that run's QP (its corridor,
    cones, limit sub-intervals, objective): the same instance key, and the cost within 1e-6 for a certified
    answer; a back end that cannot pose that instance (no cones, no QP) is refused before any work (exit 2),
    never handed a weaker one; an uncertified answer exits 1."""
    from quadplan.cli import main
    from quadplan.trajectory.files import write_traj

    run, path_csv = _default_run()
    write_traj(run, tmp_path / "run")
    (tmp_path / "path.csv").write_text(path_csv)
    rc = main(["traj", str(MAPS / "map1.txt"), "--path", str(tmp_path / "path.csv"), "--durations",
               str(tmp_path / "run" / "trajectory.json"), "--solver", solver, "--out", str(tmp_path / "again")])
    out, err = capsys.readouterr()
    b = BACKENDS[solver]
    if not (b.qp and b.inequalities and b.cones):
        assert rc == 2 and err.count("\n") == 1 and solver in err and "Traceback" not in err, err
        assert not (tmp_path / "again").exists()
        return
    d = json.loads((tmp_path / "again" / "traj.json").read_text())
    assert d["allocation"] == "given" and d["instance"] == run.instance, (d["instance"], run.instance)
    assert d["max_speed"] <= 2.0 * (1 + 1e-6) and d["max_acceleration"] <= 2.0 * (1 + 1e-6)
    if d["certified"]:
        assert rc == 0 and d["status"] == "optimal" and d["cost"] == pytest.approx(run.cost, rel=1e-6)
    else:
        assert rc == 1 and "FAILED" in out


@lru_cache(maxsize=1)
def _default_run():
    """The default trajectory of map1's path as path.csv gives it back (the run that wrote trajectory.json), and
    that file's text."""
    import tempfile

    from quadplan.planning.files import read_path_csv, write_points_csv

    w, path, head, tail, _ = _map1()
    with tempfile.TemporaryDirectory() as d:
        write_points_csv(Path(d) / "path.csv", path)
        text = (Path(d) / "path.csv").read_text()
        path = read_path_csv(Path(d) / "path.csv")
    return optimise(path, w, Robot(), head=head, tail=tail), text


def test_a_trajectory_over_the_limits_is_never_optimal(tmp_path, capsys):
    """A re-solve at given durations whose QP has no limits (a file without its instance: the durations only),
    and whose curve exceeds vmax at dense samples, is 'over limits' and exit 1, not 'optimal' with exit 0."""
    from quadplan.cli import main

    run, path_csv = _default_run()
    run.trajectory.save(tmp_path / "durations_only.json")  # no instance: this command's own settings
    (tmp_path / "path.csv").write_text(path_csv)
    rc = main(["traj", str(MAPS / "map1.txt"), "--path", str(tmp_path / "path.csv"), "--durations",
               str(tmp_path / "durations_only.json"), "--out", str(tmp_path / "o")])
    out, _ = capsys.readouterr()
    d = json.loads((tmp_path / "o" / "traj.json").read_text())
    t = Trajectory.load(tmp_path / "o" / "trajectory.json")
    s = np.linspace(0, t.duration, 20001)
    speed = np.linalg.norm(t.evaluate(s, 1), axis=1).max()  # dense samples, independent of the stage's check
    assert speed > 2.0 * (1 + 1e-6), speed
    assert rc == 1 and d["status"] == "over limits" and "over limits" in out
