"""Trajectories against independent references: the golden degree-9 segment, numerical integration of the
cost, kkt vs clarabel, dense containment, and every back end at the same optimum."""

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import ASSIGNMENT, BOUNDED, MAPS
from hypothesis import given
from hypothesis import settings as hsettings
from hypothesis import strategies as hst
from scipy.integrate import quad

from quadplan.errors import ConfigError
from quadplan.planning import plan
from quadplan.trajectory import (
    ModelCache,
    QPSettings,
    Trajectory,
    TrajectorySettings,
    build_structure,
    optimise,
    preset,
    qp_numbers,
    quintic_trajectory,
    solve_qp,
    solver_names,
    trajectory_cost,
)
from quadplan.trajectory.bernstein import cost_matrix
from quadplan.trajectory.optimise import trajectory_bound
from quadplan.world import Robot, World, load_world


def golden(t):
    s = t / 5.0
    return 5 * (126 * s**5 - 420 * s**6 + 540 * s**7 - 315 * s**8 + 70 * s**9)


def single_segment(solver):
    qs = QPSettings(degree=9, minimize=4, continuity=4, corridor="none", end_derivatives=4)
    st = build_structure(qs, 1, with_inequalities=solver != "kkt")
    wp = np.array([[0.0, 0, 0], [5.0, 0, 0]])
    big = np.full((1, 3), 100.0)
    num = qp_numbers(st, np.array([5.0]), wp, -big, big, np.full(3, -100.0), np.full(3, 100.0))
    out = solve_qp(solver, st, num, ModelCache())
    return Trajectory([5.0], out.X.reshape(1, 10, 3), origin=num.piece_origin)


@pytest.mark.parametrize("solver", ["kkt", "clarabel", "clarabel-direct"])
def test_golden_single_segment(solver):
    traj = single_segment(solver)
    t = np.linspace(0, 5, 2001)
    np.testing.assert_allclose(traj.evaluate(t)[:, 0], golden(t), atol=1e-7)
    np.testing.assert_allclose(traj.evaluate(t)[:, 1:], 0, atol=1e-9)
    # its snap integral, by numerical integration of the closed form's fourth derivative
    c = np.polynomial.Polynomial([0, 0, 0, 0, 0, 126, -420, 540, -315, 70]) * 5
    snap = c.deriv(4)  # in s; d/dt = (1/5) d/ds
    ref = quad(lambda t: (snap(t / 5) / 5**4) ** 2, 0, 5, epsabs=1e-12)[0]
    assert trajectory_cost(traj, 4) == pytest.approx(ref, rel=1e-7)


def test_cost_matrix_against_numerical_integration():
    rng = np.random.default_rng(0)
    for n, r in [(5, 2), (7, 3), (7, 4), (9, 4)]:
        T = rng.uniform(0.3, 4.0, 3)
        traj = Trajectory(T, rng.normal(size=(3, n + 1, 3)))
        ref = 0.0
        for i, (a, b) in enumerate(zip(traj.breaks[:-1], traj.breaks[1:], strict=True)):
            for ax in range(3):
                f = lambda t, ax=ax, b=b, tr=traj, r=r: tr.evaluate([min(t, b - 1e-12)], r)[0, ax] ** 2  # noqa: E731
                ref += quad(f, a, b, epsabs=1e-10, limit=200)[0]
            del i
        assert trajectory_cost(traj, r) == pytest.approx(ref, rel=1e-6)
        # and Q is the r-th derivative's, not a lower one: a polynomial of degree r-1 costs nothing
        assert np.allclose(cost_matrix(n, r) @ np.arange(n + 1) ** 0, 0, atol=1e-6)


def test_monomial_and_bernstein_agree():
    rng = np.random.default_rng(1)
    traj = quintic_trajectory(rng.uniform(0, 5, size=(5, 3)), rng.uniform(0.5, 2, 4))
    bern = Trajectory(traj.durations, traj.control_points(), "bernstein")
    t = np.linspace(0, traj.duration, 777)
    for k in range(4):
        np.testing.assert_allclose(bern.evaluate(t, k), traj.evaluate(t, k), atol=1e-9)


def empty_world():
    return World([-50, -50, -50], [50, 50, 50], np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)))


def test_kkt_equals_clarabel_where_corridor_inactive():
    rng = np.random.default_rng(2)
    path = np.cumsum(rng.normal(0, 2, size=(9, 3)), axis=0)
    w = empty_world()
    a = optimise(path, w, settings=TrajectorySettings(solver="kkt", scale_to_limits=False,
                                                      qp=QPSettings(corridor="none"), time_allocation="scaled"))
    b = optimise(path, w, settings=TrajectorySettings(solver="clarabel", scale_to_limits=False,
                                                      qp=QPSettings(corridor="none"), time_allocation="scaled"))
    t = np.linspace(0, a.trajectory.duration, 3000)
    np.testing.assert_allclose(a.trajectory.evaluate(t), b.trajectory.evaluate(t), atol=1e-6)
    assert a.cost == pytest.approx(b.cost, rel=1e-6)


@pytest.fixture(scope="module")
def planned():
    out = {}
    for name in ASSIGNMENT:
        w = load_world(MAPS / f"{name}.txt")
        p = plan(w, Robot(), time_limit=None, iterations=3000, seed=3)
        assert p.solved
        out[name] = (w, p)
    return out


def run(planned, name, **kw):
    w, p = planned[name]
    settings = TrajectorySettings(**kw)
    return optimise(p.path, w, Robot(), settings, head=len(p.start_escape) - 1, tail=len(p.goal_escape) - 1)


@pytest.mark.parametrize("name", ASSIGNMENT)
def test_default_trajectory_stays_in_corridor_and_limits(planned, name):
    res = run(planned, name)
    # Clarabel's AlmostSolved (reduced tolerances) is reported as such; the checks below hold either way
    assert res.ok and res.status in ("optimal", "optimal_inaccurate")
    assert res.allocation == "optimised" and res.limits.startswith("cones in the QP")
    traj, cor = res.trajectory, res.corridor
    s = np.linspace(0, 1, 10_000)
    for i in range(traj.n_segments):
        t = traj.breaks[i] + s * traj.durations[i]
        P = traj.evaluate(t)
        assert np.all(P >= cor.lo[i] - 1e-9) and np.all(P <= cor.hi[i] + 1e-9), i
    t = np.linspace(0, traj.duration, 200_000)
    assert np.linalg.norm(traj.evaluate(t, 1), axis=1).max() <= 2.0 * (1 + 1e-4)
    assert np.linalg.norm(traj.evaluate(t, 2), axis=1).max() <= 2.0 * (1 + 1e-4)
    # derivative k's jump at a joint to round-off: control points of a piece's size (<= 2 x max_piece m) with
    # relative error eps give d!/(d-k)! eps L / T^k (a 0.05 s piece: 1.6e-8 m/s^4 of snap at k = 4)
    d, L, tmin = 7, 2 * 3.0, float(traj.durations.min())
    fall = np.array([np.prod(np.arange(d - k + 1, d + 1)) for k in range(len(res.continuity))], float)
    assert np.all(res.continuity <= np.maximum(1e-8, 10 * np.finfo(float).eps * L * fall / tmin ** np.arange(
        len(res.continuity)))), (res.continuity, tmin)
    np.testing.assert_allclose(traj.evaluate([0.0])[0], planned[name][0].query.start, atol=1e-9)
    np.testing.assert_allclose(traj.evaluate([traj.duration])[0], planned[name][0].query.goal, atol=1e-9)
    np.testing.assert_allclose(traj.evaluate([0.0, traj.duration], 1), 0, atol=1e-9)
    assert not res.collides


def test_sampled_mode_leak_is_measured(planned):
    """The report's sampled constraints leak between samples: measured by dense sampling, not hidden."""
    leaks = []
    for name in ASSIGNMENT:
        res = run(planned, name, qp=QPSettings(corridor="sampled", samples=4))
        assert res.ok
        traj, cor = res.trajectory, res.corridor
        s = np.linspace(0, 1, 2000)
        worst = 0.0
        for i in range(traj.n_segments):
            P = traj.evaluate(traj.breaks[i] + s * traj.durations[i])
            worst = max(worst, float(np.max(np.maximum(cor.lo[i] - P, P - cor.hi[i]))))
        assert res.max_violation_mm == pytest.approx(max(worst, 0) * 1000, abs=0.05)
        leaks.append(res.max_violation_mm)
    assert max(leaks) > 0.0


@pytest.fixture(scope="module")
def map2_instances(planned):
    w, p = planned["map2"]
    # the QP without limits (the scaled allocation's), which every back end can pose
    return w, {"corridor": run(planned, "map2", scale_to_limits=False, time_allocation="scaled"),
               "report": run(planned, "map2", scale_to_limits=False, qp=preset("report"), time_allocation="scaled")}


BACK_ENDS = ("clarabel", "clarabel-direct", "osqp", "scs", "ecos", "piqp", "proxqp", "daqp", "highs", "slsqp")


CASES = [(s, q) for s in BACK_ENDS for q in ("corridor", "report") if not (s == "slsqp" and q == "corridor")]


def test_every_back_end_is_available():
    assert set(BACK_ENDS) <= set(solver_names())


@pytest.mark.parametrize("solver,qp", CASES)
def test_every_back_end_reaches_the_same_optimum(map2_instances, solver, qp):
    """The same QP instance to every back end; the cost matches clarabel's within the back end's tolerance.
    SLSQP (the report's method) is held to the report's own QP: on hard corridor boxes it stalls (see
    benchmarks/trajectory.py)."""
    w, refs = map2_instances
    ref = refs[qp]
    cor = ref.corridor
    st = build_structure(ref.settings.qp, cor.n_boxes, free_joints=cor.free_joints)
    from quadplan.world import make_checker

    c = make_checker(w, Robot())
    T = ref.trajectory.durations
    num = qp_numbers(st, T, cor.waypoints, cor.lo, cor.hi, c.free_lo, c.free_hi)
    out = solve_qp(solver, st, num, ModelCache())
    assert out.X is not None, out.status
    traj = Trajectory(T, out.X.reshape(cor.n_boxes, 8, 3))
    tol = {"scs": 1e-3, "osqp": 1e-4, "slsqp": 1e-4, "highs": 1e-5}.get(solver, 1e-6)
    assert trajectory_cost(traj, 4) == pytest.approx(ref.cost, rel=tol)


@pytest.mark.parametrize("name", ["map1", "map4"])
@pytest.mark.parametrize("degree", [5, 7, 9])
def test_degrees_run_on_map1_and_map4(planned, name, degree):
    res = run(planned, name, qp=QPSettings(degree=degree))
    assert res.ok and not res.collides and res.max_violation_mm < 1e-6


def test_report_preset_reproduces_the_report():
    qs = preset("report")
    assert (qs.degree, qs.minimize, qs.continuity, qs.waypoints, qs.corridor, qs.samples, qs.ends) == \
        (7, 4, 3, "fixed", "none", 25, 2)


def test_quintic_baseline_properties(planned):
    res = run(planned, "map1", solver="quintic", scale_to_limits=False, qp=QPSettings(corridor="none"))
    traj = res.trajectory
    np.testing.assert_allclose(traj.evaluate(traj.breaks), res.corridor.waypoints, atol=1e-9)
    assert res.continuity[1] < 1e-9  # velocity continuous
    jumps = traj.segment_values(3, 1.0)[:-1] - traj.segment_values(3, 0.0)[1:]
    assert np.abs(jumps).max() > 1e-3  # jerk jumps at the waypoints, as the report says


def test_json_round_trip_and_samples(tmp_path, planned):
    res = run(planned, "map2")
    f = tmp_path / "trajectory.json"
    res.trajectory.save(f)
    back = Trajectory.load(f)
    t = np.linspace(0, back.duration, 500)
    np.testing.assert_array_equal(back.evaluate(t), res.trajectory.evaluate(t))
    res.trajectory.write_samples_csv(tmp_path / "s.csv", 50)
    data = np.loadtxt(tmp_path / "s.csv", delimiter=",", skiprows=1)
    assert data.shape[1] == 16
    np.testing.assert_allclose(np.diff(data[:-1, 0]), 1 / 50)
    assert json.loads(f.read_text())["order"] == 7


def test_infeasible_is_reported_and_recovered():
    """Degree 5 with C4 through fixed waypoints has no freedom left: the QP is infeasible with hard boxes (the
    time allocation's first solve says so); recovery frees the waypoints, is logged, and the bound is the one of
    the formulation that ran. Before, the allocation's infeasibility started no recovery (the stage failed) and the
    test passed all the same."""
    w = load_world(MAPS / "map3.txt")
    p = plan(w, Robot(), **BOUNDED)
    res = optimise(p.path, w, Robot(), TrajectorySettings(qp=QPSettings(degree=5, continuity=4, waypoints="fixed")),
                   head=len(p.start_escape) - 1, tail=len(p.goal_escape) - 1)
    assert res.attempts and "infeasible" in res.attempts[0]
    assert res.settings.qp.waypoints == "free"  # the first recovery step
    # the bound is the one of what ran: free waypoints need not pass through the repaired ends
    head, tail = len(p.start_escape) - 1, len(p.goal_escape) - 1
    ran = trajectory_bound(w, Robot(), res.settings, p.path, head, tail)
    assert (res.bound.duration, res.bound.length.status) == (ran.duration, ran.length.status)
    assert res.bound.duration <= trajectory_bound(w, Robot(), TrajectorySettings(qp=QPSettings(waypoints="fixed")),
                                               p.path, head, tail).duration + 1e-9
    assert res.ok, res.status
    assert res.max_violation_mm < 1e-4  # 0.1 um: solver accuracy
    no = optimise(p.path, w, Robot(), TrajectorySettings(qp=QPSettings(degree=5, continuity=4, waypoints="fixed"),
                                                          recover=False),
                  head=len(p.start_escape) - 1, tail=len(p.goal_escape) - 1)
    assert not no.ok and no.status.startswith("failed")


def test_bad_settings():
    with pytest.raises(ConfigError, match="unknown solver 'cplex'; known solvers: clarabel"):
        optimise(np.array([[0, 0, 0], [1, 1, 1.0]]), empty_world(), settings=TrajectorySettings(solver="cplex"))
    with pytest.raises(ConfigError, match="C6 needs degree >= 7"):
        QPSettings(degree=5, continuity=6)
    with pytest.raises(ConfigError, match="cannot minimise derivative 4 of a degree-3"):
        QPSettings(degree=3, minimize=4)


def _time_limited_back_ends():
    from quadplan.trajectory.solvers import honours_time_limit, solver_names

    return [n for n in solver_names() if honours_time_limit(n)]


@pytest.mark.parametrize("solver", _time_limited_back_ends())
def test_every_back_end_that_claims_a_time_limit_takes_it_under_its_own_name(planned, solver):
    """The option is passed in each installed package's own name (a wrong one is a traceback after the work). On
    the default before issue 38 (weight 200, fixed waypoints, the limits on each piece's own hull): SLSQP takes
    its cones as general constraints, and twice as many ran past the 30 s on a loaded machine; OSQP (first order)
    stopped at its iteration limit on the limits' edge at weight 2,000 with fixed waypoints."""
    res = run(planned, "map4", solver=solver, solver_time=30.0, time_weight=200.0,
              qp=QPSettings(waypoints="fixed", limit_parts=1))
    assert res.ok, res.status


def test_a_back_end_without_a_time_limit_is_refused_before_any_work(tmp_path):
    from quadplan.cli import main
    from quadplan.trajectory.solvers import BACKENDS, honours_time_limit, solver_names

    refused = [n for n in solver_names() if not honours_time_limit(n) and BACKENDS[n].inequalities]
    assert refused  # ecos, proxqp, daqp (and piqp where its version has no max_time)
    for name in refused:
        out = tmp_path / name
        assert main(["traj", str(MAPS / "map1.txt"), "--solver", name, "--solver-time", "10", "--out", str(out)]) == 2
        assert not out.exists()


def test_an_inaccurate_infeasibility_is_not_a_certificate():
    from quadplan.trajectory.optimise import INFEASIBLE

    assert "infeasible_inaccurate" not in INFEASIBLE and "infeasible" in INFEASIBLE


def test_subdivision_matrix_gives_each_sub_interval_s_control_points():
    """The stacked control points of the restrictions evaluate to the original curve on each sub-interval
    (evaluated through the Bernstein basis, an independent path), and their hull shrinks towards the curve."""
    from quadplan.trajectory.bernstein import basis, subdivision_matrix

    rng = np.random.default_rng(4)
    for m in (3, 5, 6):
        P = rng.normal(size=(m + 1, 3))
        for parts in (1, 2, 3, 5):
            Q = (subdivision_matrix(m, parts) @ P).reshape(parts, m + 1, 3)
            u = np.linspace(0, 1, 17)
            for i in range(parts):
                a, b = i / parts, (i + 1) / parts
                np.testing.assert_allclose(basis(m, u) @ Q[i], basis(m, a + (b - a) * u) @ P, atol=1e-12)
        P[0] = P[-1] = 0.0  # rest at both ends (as a velocity curve): the largest norm is inside
        curve = np.linalg.norm(basis(m, np.linspace(0, 1, 20_001)) @ P, axis=1).max()
        excess = [np.linalg.norm(subdivision_matrix(m, k) @ P, axis=1).max() - curve for k in (1, 2, 4, 8)]
        assert all(e >= -1e-12 for e in excess) and excess[3] < excess[0]


def test_limits_on_sub_intervals_are_held_and_loosen_the_fixed_duration_optimum(planned):
    """At fixed durations the sub-interval hulls are a superset of the piece's own (the same limits hold on a
    larger set of curves), so the certified optimum can only fall, and the limits still hold densely."""
    w, p = planned["map1"]
    base = run(planned, "map1", qp=QPSettings(limit_parts=1))
    T = base.trajectory.durations * 1.05  # off the 1-part limits' edge: an instance both hulls solve cleanly
    costs = []
    for parts in (1, 2):
        s = TrajectorySettings(qp=QPSettings(limit_parts=parts, vmax=2.0, amax=2.0))
        r = optimise(p.path, w, Robot(), s, head=len(p.start_escape) - 1, tail=len(p.goal_escape) - 1,
                     durations=T)
        assert r.certified and r.status == "optimal"
        t = np.linspace(0, r.trajectory.duration, 200_000)
        assert np.linalg.norm(r.trajectory.evaluate(t, 1), axis=1).max() <= 2.0 * (1 + 1e-6)
        assert np.linalg.norm(r.trajectory.evaluate(t, 2), axis=1).max() <= 2.0 * (1 + 1e-6)
        costs.append(r.cost)
    assert costs[1] <= costs[0] * (1 + 1e-6)


def test_the_city_s_long_corridor_is_certified_at_its_allocated_durations():
    """Issue 24: the 209-piece city trajectory's final solve (Clarabel stalled at 152 iterations, dual residual
    2.9e-6, uncertified) is solved again regularised without equilibration and certified; here at the durations
    the default allocation gave (tests/data/city/durations.json), one solve. The corridor of 3 m pieces
    (max_pieces None): the default's 64-piece cap now gives the city 9.1 m pieces, and this keeps the hard
    instance."""
    w = load_world(MAPS / "city.json")
    p = plan(w, Robot(), planner="boxes", time_limit=600.0)
    T = json.loads((Path(__file__).parent / "data" / "city" / "durations.json").read_text())["durations"]
    r = optimise(p.path, w, Robot(), TrajectorySettings(max_pieces=None), head=len(p.start_escape) - 1,
                 tail=len(p.goal_escape) - 1, durations=T)
    assert r.corridor.n_boxes == len(T) > 200
    # certified; a QP without limits at these durations exceeds vmax here and there, which is its status
    # ('over limits'), never 'optimal' (issue 35)
    assert r.certified and r.certificate.gap < 1e-6
    assert r.status == ("optimal" if max(r.max_speed, r.max_acceleration) <= 2.0 * (1 + 1e-6) else "over limits")
    assert not r.collides and r.max_violation_mm <= 1e-6


def test_a_long_path_s_pieces_grow_with_it_and_a_short_one_s_do_not():
    """max_pieces: on a path longer than max_pieces x max_piece the pieces grow to its length / max_pieces (the
    allocation's size stays bounded); a path shorter than that is split as before, and None never grows them.
    Every corridor still contains its path (each piece's segment lies in its box, checked densely)."""
    from quadplan.trajectory import corridor_for_path

    w = World([0, 0, 0], [400, 40, 10], np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)))
    path = np.array([[2.0, 2, 2], [200, 30, 5], [390, 5, 8]])  # 388 m, no obstacles
    length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    fixed, _ = corridor_for_path(path, w, Robot(), max_piece=3.0, max_pieces=None)
    capped, _ = corridor_for_path(path, w, Robot(), max_piece=3.0, max_pieces=16)
    seg_len = np.linalg.norm(np.diff(path, axis=0), axis=1)
    assert fixed.n_boxes == int(np.sum(np.ceil(seg_len / 3.0)))
    seg = np.linalg.norm(np.diff(capped.waypoints, axis=0), axis=1)
    assert capped.n_boxes <= 16 + 1 and seg.max() <= length / 16 * (1 + 1e-9) and seg.min() > 3.0
    short = path[:2] * 0.05 + 1.0  # 10.0 m: below 16 x 3 m, so 3 m pieces whatever the cap
    a, _ = corridor_for_path(short, w, Robot(), max_piece=3.0, max_pieces=16)
    b, _ = corridor_for_path(short, w, Robot(), max_piece=3.0, max_pieces=None)
    np.testing.assert_array_equal(a.waypoints, b.waypoints)
    s = np.linspace(0, 1, 101)[:, None]
    for c in (fixed, capped):
        for i in range(c.n_boxes):
            P = c.waypoints[i] + s * (c.waypoints[i + 1] - c.waypoints[i])
            assert np.all(P >= c.lo[i] - 1e-12) and np.all(P <= c.hi[i] + 1e-12)


@hsettings(max_examples=60, deadline=None)
@given(hst.lists(hst.tuples(*[hst.floats(0.5, 9.5)] * 3), min_size=2, max_size=6, unique=True))
def test_every_path_point_stays_a_fixed_waypoint_of_the_corridor(points):
    """A path point is never an inserted (free) joint: the last end of a split segment is the path point itself
    (a + (b - a) x 1 is not always b; on 0b52755 one path point of map1's RRT* path, seed 1, and one of map4's
    were free joints of the QP)."""
    from quadplan.trajectory import corridor_for_path

    w = World([0, 0, 0], [10, 10, 10], np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)))
    P = np.array(points)
    c, _ = corridor_for_path(P, w, Robot(), max_piece=1.0)
    for q in P:
        i = int(np.argmin(np.linalg.norm(c.waypoints - q, axis=1)))
        assert np.array_equal(c.waypoints[i], q) and not c.inserted[i]
