"""Time allocation (issue 13) against independent references: finite differences of the QP's optimal cost,
dense checks of the corridor (10^4 samples per piece), the limits (10 kHz) and continuity, a translated copy of
the same instance, and the first build's scaled allocation on the same fixed path."""

import json
import sqlite3

import numpy as np
import pytest
from conftest import BOUNDED, MAPS

from quadplan.errors import ConfigError
from quadplan.schema import load
from quadplan.trajectory import ModelCache, QPSettings, Trajectory, TrajectorySettings, optimise, qp_numbers
from quadplan.trajectory.allocation import path_trapezoid_times
from quadplan.trajectory.conic import ConicModel
from quadplan.trajectory.optimise import corridor_for_path
from quadplan.trajectory.qp import FAST_RESOLVES, preset
from quadplan.trajectory.solvers import solve_qp
from quadplan.trajectory.timing import trapezoid_times
from quadplan.world import Robot, World

VMAX = AMAX = 2.0


def zigzag_world():
    """Two walls across a 12 m hall: the path has to wind around them (a fixed, hand-made instance)."""
    lo = np.array([[3.0, -1.0, 0.0], [7.0, 1.5, 0.0]])
    hi = np.array([[3.5, 4.0, 3.0], [7.5, 6.0, 3.0]])
    return World([0, -1, 0], [11, 6, 3], lo, hi, np.zeros((2, 3)))


PATH = np.array([[1.0, 1.0, 1.5], [2.5, 4.7, 1.5], [4.5, 4.7, 1.5], [6.5, 0.8, 1.5], [8.5, 0.8, 1.5],
                 [10.0, 3.0, 1.5]])


def dense_check(res, world):
    traj, cor = res.trajectory, res.corridor
    s = np.linspace(0, 1, 10_000)
    for i in range(traj.n_segments):
        P = traj.evaluate(traj.breaks[i] + s * traj.durations[i])
        assert np.all(P >= cor.lo[i] - 1e-9) and np.all(P <= cor.hi[i] + 1e-9), i
    t = np.arange(0.0, traj.duration, 1e-4)
    v = np.linalg.norm(traj.evaluate(t, 1), axis=1).max()
    a = np.linalg.norm(traj.evaluate(t, 2), axis=1).max()
    assert v <= VMAX * 1.001 and a <= AMAX * 1.001
    assert res.continuity.max() < 1e-8
    assert not res.collides
    return v, a


def test_optimised_allocation_is_faster_than_scaled_and_keeps_every_constraint():
    w = zigzag_world()
    scaled = optimise(PATH, w, Robot(), TrajectorySettings(time_allocation="scaled"))
    opt = optimise(PATH, w, Robot(), TrajectorySettings())
    assert scaled.ok and opt.ok and opt.allocation == "optimised"
    dense_check(scaled, w)
    v, a = dense_check(opt, w)
    fly_opt, fly_scaled = opt.trajectory.duration, scaled.trajectory.duration  # flight times (s), not wall time
    assert fly_opt < 0.8 * fly_scaled
    # near the limits: the speed limit binds somewhere (the scaled allocation meets only its worst instant)
    assert v > 0.99 * VMAX
    # min-time drives the weight up: no slower than the weighted optimum
    mt = optimise(PATH, w, Robot(), TrajectorySettings(time_allocation="min-time"))
    dense_check(mt, w)
    fly_mt = mt.trajectory.duration
    assert fly_mt <= fly_opt * 1.01


def test_time_weight_trades_cost_for_time():
    w = zigzag_world()
    slow = optimise(PATH, w, Robot(), TrajectorySettings(time_weight=0.5))
    fast = optimise(PATH, w, Robot(), TrajectorySettings(time_weight=500.0))
    fly_slow, fly_fast = slow.trajectory.duration, fast.trajectory.duration  # flight times (s)
    assert fly_slow > fly_fast
    assert slow.cost < fast.cost


def test_a_larger_weight_never_gives_a_longer_trajectory_and_min_time_is_the_shortest():
    """Issue 25: on map3 weight 10,000 gave 26.70 s, longer than 25.92 s at weight 50, and min-time stopped
    early (map1 14.03 s, 13.76 s at weight 10,000). Continuation from the smaller weight makes the durations
    non-increasing in the weight; min-time reaches the end of that curve."""
    w = zigzag_world()
    got = [optimise(PATH, w, Robot(), TrajectorySettings(time_weight=tw)) for tw in (5.0, 50.0, 500.0, 5000.0)]
    mt = optimise(PATH, w, Robot(), TrajectorySettings(time_allocation="min-time"))
    d = [r.trajectory.duration for r in got]
    assert all(r.ok and r.certified for r in [*got, mt])
    assert all(b <= a * (1 + 1e-9) for a, b in zip(d, d[1:], strict=False)), d
    assert mt.trajectory.duration <= min(d) * (1 + 1e-9)
    assert d[-1] < d[0]  # the weight does trade time
    for r in [*got, mt]:
        dense_check(r, w)


def test_the_budget_is_a_guard_that_says_how_far_from_converged():
    w = zigzag_world()
    r = optimise(PATH, w, Robot(), TrajectorySettings(max_resolves=6))
    note = next(a for a in r.attempts if a.startswith("time allocation"))
    assert "the budget), not converged" in note and "Newton decrement" in note and "projected gradient" in note
    r = optimise(PATH, w, Robot(), TrajectorySettings())
    note = next(a for a in r.attempts if a.startswith("time allocation"))
    assert "budget" not in note and r.resolves < 150


def test_a_near_zero_start_cost_cannot_switch_off_the_limits_price():
    """Degree 5 with a snap cost: a spline of zero snap fits a straight corridor (J0 ~ 1e-22), and the slack
    price, proportional to J0, vanished and let the slack stretch every piece (forest: 411.5 s against 28 s at
    degree 7). The normalising cost has a floor of the limits' own scale."""
    w = World([0, -2, 0], [20, 2, 3], np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)))
    path = np.array([[1.0, 0.0, 1.5], [7.0, 0.0, 1.5], [13.0, 0.0, 1.5], [19.0, 0.0, 1.5]])
    d7 = optimise(path, w, Robot(), TrajectorySettings(qp=QPSettings(degree=7)))
    d5 = optimise(path, w, Robot(), TrajectorySettings(qp=QPSettings(degree=5)))
    # without the floor: 334.6 s at degree 5 against 12.6 s at degree 7 here (degree 5 at C4 keeps one free
    # coefficient per piece, so it is somewhat slower: 14.8 s)
    assert d5.ok and d7.ok and d5.trajectory.duration <= 1.25 * d7.trajectory.duration
    assert d5.trajectory.duration <= 1.6 * 10.0  # the rest-to-rest bound L / vmax + vmax / amax = 9 + 1 s


def _instance(offset=(0.0, 0.0, 0.0), vmax=VMAX):
    """The zigzag path's corridor QP, optionally translated by offset (m): the corridor is built once and
    moved, so both copies are the same problem (a corridor rebuilt 400 m away may split differently)."""
    w = zigzag_world()
    off = np.asarray(offset, float)
    cor, _ = corridor_for_path(PATH, w, Robot())
    T = np.maximum(trapezoid_times(cor.waypoints, VMAX, AMAX), 0.5) * 1.6
    st = ModelCache().structure(QPSettings(vmax=vmax, amax=vmax), cor.n_boxes, free_joints=cor.free_joints)
    lo, hi = w.bounds_lo + off + 0.3, w.bounds_hi + off - 0.3

    def numbers(T):
        return qp_numbers(st, T, cor.waypoints + off, cor.lo + off, cor.hi + off, lo, hi)

    return st, numbers, T


@pytest.mark.parametrize("limits,slack", [(False, False), (True, False), (True, True)])
def test_cost_gradient_matches_finite_differences(limits, slack):
    """dJ*/dT from the duals (envelope theorem) against central differences of re-solved optima (the slack
    model prices the limits' cones, so it comes with limits only)."""
    st, numbers, T = _instance(vmax=VMAX if limits else None)
    num = numbers(T)
    model = ConicModel(st, num, slack=slack)
    pen = 50.0
    sol = model.solve(num, True, pen)
    assert sol.X is not None and sol.grad is not None
    fd = np.zeros_like(T)
    for i in range(len(T)):
        h = 1e-5 * T[i]
        up, dn = T.copy(), T.copy()
        up[i] += h
        dn[i] -= h
        fd[i] = (model.solve(numbers(up), False, pen).cost - model.solve(numbers(dn), False, pen).cost) / (2 * h)
    np.testing.assert_allclose(sol.grad, fd, rtol=1e-4, atol=1e-6 * np.abs(fd).max())


@pytest.mark.parametrize("limits,slack,factor", [(False, False, 1.0), (True, True, 1.0), (True, True, 0.6)])
def test_cost_curvature_matches_finite_differences_of_the_gradient(limits, slack, factor):
    """d^2 J*/d(log T)^2 from the KKT sensitivity (ConicModel.curvature) against central differences of the
    duals' gradient at re-solved optima, in u = log T: corridor only, and the slack model with its limits
    inactive (x1) and binding with slack (x0.6: the speed and acceleration cones active)."""
    st, numbers, T = _instance(vmax=VMAX if limits else None)
    T = T * factor
    num = numbers(T)
    model = ConicModel(st, num, slack=slack)
    pen = 50.0
    sol = model.solve(num, True, pen)
    H = sol.curvature(smooth=0.0)  # the active set's own curvature (smooth > 0 spreads it over nearby limits)
    assert H is not None and H.shape == (len(T), len(T))
    if factor < 1:
        assert sol.slack.max() > 0.05  # the limits bind
    fd = np.zeros_like(H)
    h = 1e-4
    for k in range(len(T)):
        up, dn = T.copy(), T.copy()
        up[k] *= np.exp(h)
        dn[k] *= np.exp(-h)
        gu = up * model.solve(numbers(up), True, pen).grad
        gd = dn * model.solve(numbers(dn), True, pen).grad
        fd[:, k] = (gu - gd) / (2 * h)
    np.testing.assert_allclose(H, fd, rtol=1e-3, atol=1e-4 * np.abs(fd).max())


def test_local_coordinates_make_a_far_instance_solve_like_a_near_one():
    """The same problem 400 m away (a city's coordinates): same optimum to 1e-9, positions shifted exactly."""
    st0, n0, T = _instance()
    st1, n1, _ = _instance(offset=np.array([400.0, -350.0, 0.0]))
    a = solve_qp("clarabel-direct", st0, n0(T), ModelCache())
    b = solve_qp("clarabel-direct", st1, n1(T), ModelCache())
    ta = Trajectory(T, a.X.reshape(st0.n_pieces, 8, 3), origin=n0(T).piece_origin)
    tb = Trajectory(T, b.X.reshape(st1.n_pieces, 8, 3), origin=n1(T).piece_origin)
    from quadplan.trajectory import trajectory_cost

    assert trajectory_cost(tb, 4) == pytest.approx(trajectory_cost(ta, 4), rel=1e-8)
    t = np.linspace(0, ta.duration, 500)
    np.testing.assert_allclose(tb.evaluate(t) - [400.0, -350.0, 0.0], ta.evaluate(t), atol=1e-7)
    np.testing.assert_allclose(tb.evaluate(t, 4), ta.evaluate(t, 4), atol=1e-6)


@pytest.mark.parametrize("solver", ["clarabel", "ecos", "scs"])
def test_cone_back_ends_reach_clarabel_directs_optimum(solver):
    st, numbers, T = _instance()
    num = numbers(T)
    ref = solve_qp("clarabel-direct", st, num, ModelCache())
    out = solve_qp(solver, st, num, ModelCache())
    assert out.X is not None, out.status
    from quadplan.trajectory import trajectory_cost

    def cost(o):
        return trajectory_cost(Trajectory(T, o.X.reshape(st.n_pieces, 8, 3), origin=num.piece_origin), 4)

    assert cost(out) == pytest.approx(cost(ref), rel=1e-3 if solver == "scs" else 1e-6)


def test_qp_without_cones_is_refused_by_a_back_end_without_them():
    st, numbers, T = _instance()
    with pytest.raises(ConfigError, match="cannot honour"):
        solve_qp("osqp", st, numbers(T), ModelCache())


def test_per_axis_limits_in_the_qp_hold_before_any_scaling():
    """--qp-limits with the scaled allocation: the QP's own answer meets |v_i| <= vmax per axis (the bounds
    were 7 x (speed) and 42 x (acceleration) too loose in the first build)."""
    w = zigzag_world()
    qs = QPSettings(vmax=VMAX, amax=AMAX, limits="axis")
    T = np.maximum(trapezoid_times(corridor_for_path(PATH, w, Robot())[0].waypoints, VMAX, AMAX), 0.5) * 2.0
    cor, _ = corridor_for_path(PATH, w, Robot())
    st = ModelCache().structure(qs, cor.n_boxes, free_joints=cor.free_joints)
    num = qp_numbers(st, T, cor.waypoints, cor.lo, cor.hi, w.bounds_lo + 0.3, w.bounds_hi - 0.3)
    out = solve_qp("clarabel-direct", st, num, ModelCache())
    assert out.X is not None, out.status
    tr = Trajectory(T, out.X.reshape(cor.n_boxes, 8, 3), origin=num.piece_origin)
    t = np.arange(0, tr.duration, 1e-3)
    assert np.abs(tr.evaluate(t, 1)).max() <= VMAX * (1 + 1e-6)
    assert np.abs(tr.evaluate(t, 2)).max() <= AMAX * (1 + 1e-6)
    # and they bind: the optimum without them is faster somewhere
    st2 = ModelCache().structure(QPSettings(), cor.n_boxes, free_joints=cor.free_joints)
    num2 = qp_numbers(st2, T / 2.5, cor.waypoints, cor.lo, cor.hi, w.bounds_lo + 0.3, w.bounds_hi - 0.3)
    free = solve_qp("clarabel-direct", st2, num2, ModelCache())
    tr2 = Trajectory(T / 2.5, free.X.reshape(cor.n_boxes, 8, 3), origin=num2.piece_origin)
    assert np.abs(tr2.evaluate(np.arange(0, tr2.duration, 1e-3), 1)).max() > VMAX


def test_degree_follows_for_continuity():
    """--order 5 gets C2 (C4 would leave a quintic no freedom), through every preset, unless given."""
    assert preset("default", degree=5).continuity == 2
    assert preset("report", degree=5).continuity == 2
    assert preset("report").continuity == 3
    assert preset("default", degree=5, continuity=1).continuity == 1
    assert QPSettings(degree=9).continuity == 4


def test_degree_5_flies_map3():
    from quadplan.planning import plan
    from quadplan.world import load_world

    w = load_world(MAPS / "map3.txt")
    p = plan(w, Robot(), **BOUNDED)
    res = optimise(p.path, w, Robot(), TrajectorySettings(qp=preset("default", degree=5)),
                   head=len(p.start_escape) - 1, tail=len(p.goal_escape) - 1)
    assert res.ok and res.settings.qp.continuity == 2 and not res.collides and res.max_violation_mm < 1e-6


def test_recovery_fires_only_on_certified_infeasibility():
    """An iteration limit is reported as it is: no reformulation (the first build's OSQP 'recovered' map3 by
    silently solving a different, free-waypoint problem). The back ends here are registered from outside, as a
    user's would be (one Backend record each)."""
    from quadplan.trajectory.solvers import Backend, SolveOutput, register_backend, unregister_backend

    calls = []

    def answering(status):
        def solve(st, num, cache, time_limit):
            calls.append(st.settings.waypoints)
            return SolveOutput(None, status, 0, 0.0, 0.0)

        return register_backend(Backend(f"test-{status.replace(' ', '-')}", solve, True, True, False,
                                        f"a test back end that always answers {status!r}"), replace=True)

    try:
        stalled = answering("iteration limit")
        res = optimise(PATH, zigzag_world(), Robot(), TrajectorySettings(solver=stalled.name,
                                                                         time_allocation="scaled"))
        assert not res.ok and res.status == "failed: iteration limit" and calls == ["fixed"]
        assert not any("retry" in a for a in res.attempts)
        calls.clear()
        infeasible = answering("infeasible")
        res = optimise(PATH, zigzag_world(), Robot(), TrajectorySettings(solver=infeasible.name,
                                                                         time_allocation="scaled"))
        assert calls == ["fixed", "free", "free"]  # free waypoints, then split; never a sampled corridor
        assert all("sampled" not in a for a in res.attempts)
    finally:
        unregister_backend("test-iteration-limit")
        unregister_backend("test-infeasible")


def test_settings_that_cannot_be_honoured_are_refused():
    w = zigzag_world()
    with pytest.raises(ConfigError, match="kkt"):
        optimise(PATH, w, Robot(), TrajectorySettings(solver="kkt", time_allocation="optimised"))
    with pytest.raises(ConfigError, match="refine-times"):
        optimise(PATH, w, Robot(), TrajectorySettings(refine_times=True))
    with pytest.raises(ConfigError, match="TrajectorySettings: time_weight: must be a finite"):  # when built
        optimise(PATH, w, Robot(), TrajectorySettings(time_weight=float("inf")))
    with pytest.raises(ConfigError, match="TrajectorySettings: time_allocation"):
        optimise(PATH, w, Robot(), TrajectorySettings(time_allocation="fastest"))
    with pytest.raises(ConfigError, match="time limit"):
        optimise(PATH, w, Robot(), TrajectorySettings(solver="ecos", solver_time=1.0))
    assert TrajectorySettings(solver="kkt").allocation == "scaled"
    assert TrajectorySettings(solver="quintic").allocation == "scaled"


def test_trajectory_json_keeps_origins_and_reads_files_without_them(tmp_path):
    res = optimise(PATH + 300.0, World([300, 299, 300], [311, 306, 303], zigzag_world().lo + 300,
                                       zigzag_world().hi + 300, np.zeros((2, 3))), Robot())
    f = tmp_path / "trajectory.json"
    res.trajectory.save(f)
    back = Trajectory.load(f)
    t = np.linspace(0, back.duration, 300)
    np.testing.assert_array_equal(back.evaluate(t), res.trajectory.evaluate(t))
    d = json.loads(f.read_text())
    assert len(d["origin"]) == res.trajectory.n_segments
    old = {k: v for k, v in d.items() if k != "origin"}
    old["coefficients"] = res.trajectory.control_points().tolist()  # a first-build file: global control points
    f.write_text(json.dumps(old))
    np.testing.assert_allclose(Trajectory.load(f).evaluate(t), res.trajectory.evaluate(t), atol=1e-9)


def test_sweep_grid_over_allocations(tmp_path):
    from quadplan.bench.config import load_sweep

    f = tmp_path / "s.toml"
    f.write_text(f'''
planners = ["RRTstar"]
[sweep]
maps = ["{MAPS / 'map1.txt'}"]
iterations = 300
stages = ["plan", "trajectory"]
[trajectory]
time_allocation = ["optimised", "scaled"]
time_weight = [5, 50]
''')
    cfg = load_sweep(f)
    labels = sorted(v.label() for v in cfg.runs[0].trajectories)
    # the scaled allocation has no weight: one variant, not two
    assert len(labels) == 3 and any(s.endswith("scaled") for s in labels) and any("optimised w50" in s for s in labels)
    f.write_text(f.read_text().replace('"scaled"]', '"scaled"]\nsolvers = ["kkt"]'))
    with pytest.raises(ConfigError, match="kkt"):
        load_sweep(f)


def test_old_database_gains_the_allocation_columns(tmp_path):
    from quadplan.bench.store import SCHEMA_VERSION, TRAJ_COLUMNS, connect

    db = tmp_path / "v1.db"
    conn = sqlite3.connect(db)
    conn.execute("CREATE TABLE trajectories (id INTEGER PRIMARY KEY AUTOINCREMENT, runid INTEGER, degree INTEGER)")
    conn.execute("INSERT INTO trajectories (runid, degree) VALUES (1, 7)")
    # every quadplan database since the first harness has quadplan_meta (what tells it from a foreign file)
    conn.execute("CREATE TABLE quadplan_meta (key TEXT PRIMARY KEY, value TEXT)")
    conn.execute("INSERT INTO quadplan_meta VALUES ('schema_version', '1')")
    conn.commit()
    conn.close()
    c = connect(db)
    cols = {r[1] for r in c.execute("PRAGMA table_info(trajectories)")}
    assert {n for n, _ in TRAJ_COLUMNS} <= cols
    assert c.execute("SELECT degree, time_allocation FROM trajectories").fetchall() == [(7, None)]
    version = c.execute("SELECT value FROM quadplan_meta WHERE key = 'schema_version'").fetchone()
    assert version == (str(SCHEMA_VERSION),)
    c.close()


def test_settings_echo_in_traj_json(tmp_path):
    res = optimise(PATH, zigzag_world(), Robot(), TrajectorySettings(time_weight=7.0))
    s = res.summary()
    assert s["allocation"] == "optimised" and s["time_weight"] == 7.0 and s["resolves"] == res.resolves > 1
    assert s["limits"].startswith("cones") and s["duality_gap"] < 1e-6
    assert s["settings"]["qp"]["vmax"] == VMAX  # the QP that was solved carries the limits


def test_a_back_end_time_limit_is_a_status():
    """--solver-time reaches the back end; running out is a failed result saying so, not a hang."""
    res = optimise(PATH, zigzag_world(), Robot(), TrajectorySettings(solver="slsqp", solver_time=1e-4,
                                                                      recover=False, time_allocation="scaled"))
    assert not res.ok and res.status == "failed: time limit"
    # with the optimised allocation its own Clarabel solves run out first, and the status names them
    res = optimise(PATH, zigzag_world(), Robot(), TrajectorySettings(solver="slsqp", solver_time=1e-4,
                                                                      recover=False))
    assert not res.ok and res.status == "failed: the time allocation's Clarabel solve: time limit"
    res = optimise(PATH, zigzag_world(), Robot(), TrajectorySettings(solver="clarabel-direct", solver_time=1e-5,
                                                                      recover=False))
    assert not res.ok and "time limit" in res.status


def test_back_ends_of_one_formulation_share_one_allocation():
    """Issue 25: a sweep's solver axis solves every back end at the reference allocation's durations. The
    allocation (always on Clarabel) is kept in the ModelCache: a second back end reuses it and, certified, solves
    the identical final instance (the same instance key)."""
    w = zigzag_world()
    cache = ModelCache()
    a = optimise(PATH, w, Robot(), TrajectorySettings(), cache=cache)
    b = optimise(PATH, w, Robot(), TrajectorySettings(solver="clarabel"), cache=cache)
    assert a.certified and b.certified and a.instance == b.instance
    assert any("reused" in x for x in b.attempts) and not any("reused" in x for x in a.attempts)
    assert np.allclose(a.trajectory.durations, b.trajectory.durations)
    assert abs(a.certificate.objective - b.certificate.objective) <= 1e-6 * a.certificate.objective


def test_per_piece_limit_sub_intervals_are_the_uniform_rows_and_hold_the_curve_densely():
    """build_structure(limit_parts=...): a piece with k sub-intervals carries exactly the rows the uniform
    k-part structure gives it; each of its cones bounds the derivative curve (dense samples never exceed the
    refined control points' largest norm) and is no looser than the piece's own hull."""
    from quadplan.trajectory.bernstein import basis
    from quadplan.trajectory.qp import build_structure

    qs = QPSettings(vmax=VMAX, amax=AMAX, limit_parts=1)  # the piece's own hull (the default is 2 parts)
    N, parts = 3, (1, 4, 2)
    mixed = build_structure(qs, N, limit_parts=parts)
    assert build_structure(qs, N, limit_parts=(1, 1, 1)).K.shape == build_structure(qs, N).K.shape
    rng = np.random.default_rng(7)
    X = rng.normal(size=(mixed.n_vars, 3))
    n = qs.degree
    for i, k in enumerate(parts):
        uni = build_structure(replace_parts(qs, k), N)
        for kind, j in ((2, 1), (3, 2)):
            rows_m = (mixed.cone_ref == i) & (mixed.cone_kind == kind)
            rows_u = (uni.cone_ref == i) & (uni.cone_kind == kind)
            np.testing.assert_allclose((mixed.K[rows_m] @ X), (uni.K[rows_u] @ X), atol=1e-12)
            own = build_structure(qs, N)
            rows_o = (own.cone_ref == i) & (own.cone_kind == kind)
            hull = np.linalg.norm(mixed.K[rows_m] @ X, axis=1).max()
            # the j-th derivative of piece i in its unit parameter, by numerical differentiation of the curve
            u = np.linspace(0, 1, 20_001)
            D = basis(n, u) @ X[i * (n + 1):(i + 1) * (n + 1)]
            for _ in range(j):
                D = np.gradient(D, u, axis=0, edge_order=2)
            assert np.linalg.norm(D, axis=1).max() <= hull * (1 + 1e-5)
            assert hull <= np.linalg.norm(own.K[rows_o] @ X, axis=1).max() * (1 + 1e-12)


def replace_parts(qs, k):
    from dataclasses import replace

    return replace(qs, limit_parts=k)


def test_refined_limits_where_they_bind_shorten_the_trajectory_and_keep_every_constraint():
    """limit_refine: once converged, the binding pieces' limits go on 4 sub-intervals (a tighter hull) and the
    allocation goes on: never longer than without, limits still exact at 10 kHz, corridor and continuity
    dense-checked, the final solve certified, and the instance key tells the two formulations apart."""
    w = zigzag_world()
    one = QPSettings(limit_parts=1)  # the piece's own hull (the default puts the limits on 2 sub-intervals)
    base = optimise(PATH, w, Robot(), TrajectorySettings(qp=one))
    fine = optimise(PATH, w, Robot(), TrajectorySettings(limit_refine=4, qp=one))
    assert base.certified and fine.certified and fine.status == "optimal"
    dense_check(fine, w)
    # 10.23 s against 10.78 s here (the speed limit binds on every piece, and the piece's own hull of a turning
    # velocity curve lies outside the limit's ball where the curve does not)
    assert fine.trajectory.duration <= 0.98 * base.trajectory.duration
    note = next(a for a in fine.attempts if a.startswith("time allocation"))
    assert "limits refined where they bind" in note
    assert "sub-intervals on" in fine.limits and fine.instance != base.instance


@pytest.mark.parametrize("settings, says", [
    (dict(limit_refine=4, time_allocation="scaled"), "'scaled' one has no such loop"),
    (dict(limit_refine=2, qp=QPSettings(limit_parts=2)), "not finer than --limit-parts 2"),
    (dict(limit_refine=4, qp=QPSettings(limits="axis")), "per-axis limits use --limit-parts"),
])
def test_limit_refine_it_cannot_honour_is_refused_before_any_work(settings, says):
    with pytest.raises(ConfigError, match=says):
        optimise(PATH, zigzag_world(), Robot(), TrajectorySettings(**settings))


def _long_zigzag(legs=24):
    """A zigzag of `legs` 6 m legs in an empty hall: with 3 m pieces, about 2 legs' worth of pieces each."""
    x = np.arange(legs + 1) * np.sqrt(20.0)
    y = np.where(np.arange(legs + 1) % 2 == 0, 3.0, 7.0)
    path = np.column_stack([x + 3.0, y, np.full(legs + 1, 5.0)])
    w = World([0, 0, 0], [float(x[-1]) + 6.0, 10.0, 10.0], np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)))
    return path, w


@pytest.mark.parametrize("factor", [1.6, 1.0])
def test_probed_curvature_of_a_long_corridor_is_the_exact_one_on_its_band(monkeypatch, factor):
    """Past PROBE pieces the curvature shares solves between columns PROBE apart and keeps its band: against the
    exact curvature (every column its own solve) on a 53-piece corridor, limits slack (x1.6) and binding (x1)."""
    import quadplan.trajectory.conic as conic

    path, w = _long_zigzag()
    cor, _ = corridor_for_path(path, w, Robot(), max_piece=3.0)
    N = cor.n_boxes
    probe = conic.PROBE
    assert N > probe
    T = trapezoid_times(cor.waypoints, VMAX, AMAX) * factor
    st = ModelCache().structure(QPSettings(vmax=VMAX, amax=AMAX), N, free_joints=cor.free_joints)
    num = qp_numbers(st, T, cor.waypoints, cor.lo, cor.hi, w.bounds_lo + 0.3, w.bounds_hi - 0.3)
    sol = ConicModel(st, num, slack=True).solve(num, True, 50.0)
    probed = sol.curvature()
    monkeypatch.setattr(conic, "PROBE", 10**9)
    exact = sol.curvature()
    band = np.abs(np.arange(N)[:, None] - np.arange(N)[None, :]) <= probe // 2 - 1
    scale = np.abs(exact).max()
    assert np.abs(probed - exact)[band].max() <= 0.01 * scale
    assert np.all(probed[~band] == 0.0)
    np.testing.assert_array_equal(probed, probed.T)


def test_refined_times_fly_no_slower_than_plain_scaled_and_keep_every_constraint():
    """--refine-times (scaled): one more solve with each piece's time from its own limits, kept only when it flies
    faster after the uniform scaling; on the zigzag it is kept, shorter, and every dense check holds."""
    w = zigzag_world()
    plain = optimise(PATH, w, Robot(), TrajectorySettings(time_allocation="scaled"))
    refined = optimise(PATH, w, Robot(), TrajectorySettings(time_allocation="scaled", refine_times=True))
    assert plain.status == refined.status == "optimal" and refined.resolves == plain.resolves + 1
    dense_check(refined, w)
    assert refined.trajectory.duration <= plain.trajectory.duration
    kept = [a for a in refined.attempts if a.startswith("refined times")]
    assert len(kept) == 1, refined.attempts
    if "not kept" not in kept[0]:
        assert refined.trajectory.duration < plain.trajectory.duration


def test_piece_ratios_of_straight_pieces_are_their_speeds_over_vmax():
    """piece_ratios against the closed form: a Bernstein piece with evenly spaced control points moves at constant
    speed L / T (no acceleration), so its ratio is L / (T vmax)."""
    from quadplan.trajectory.timing import piece_ratios

    T = np.array([2.0, 1.0, 4.0])
    L = np.array([2.0, 3.0, 1.0])
    starts = np.concatenate([[0.0], np.cumsum(L)[:-1]])
    X = np.zeros((3, 8, 3))
    for i in range(3):
        X[i, :, 0] = starts[i] + np.linspace(0.0, L[i], 8)
    traj = Trajectory(T, X, "bernstein")
    np.testing.assert_allclose(piece_ratios(traj, 2.0, 2.0), L / T / 2.0, rtol=1e-12)


def test_blocked_solves_are_one_solve():
    """sparse_lu's solve in blocks of right-hand sides against the residual of the system itself."""
    import scipy.sparse as sp

    from quadplan.trajectory.sparse_lu import sparse_lu

    rng = np.random.default_rng(3)
    n = 300
    K = sp.random(n, n, density=0.02, random_state=rng) + sp.identity(n) * 5.0
    B = rng.standard_normal((n, 37))
    X = sparse_lu(K, block=8).solve(B)
    np.testing.assert_allclose(K @ X, B, atol=1e-10)
    np.testing.assert_allclose(sparse_lu(K).solve(B[:, 0]), X[:, 0], atol=1e-12)


def test_the_allocation_starts_from_the_whole_path_trapezoid():
    """path_trapezoid_times: the rest-to-rest profile along the whole polyline, per piece, in closed form: 10 m
    at 2 m/s and 2 m/s^2 is 1 s up (1 m), 4 s of cruise and 1 s down (1 m), so pieces of 1, 4 and 5 m take 1, 2
    and 3 s; 1 m is a triangle, 2 sqrt(1 / 2) s, split evenly by its midpoint."""
    wp = np.array([[0.0, 0, 0], [1, 0, 0], [5, 0, 0], [10, 0, 0]])
    np.testing.assert_allclose(path_trapezoid_times(wp, 2.0, 2.0), [1.0, 2.0, 3.0], rtol=1e-12)
    wp = np.array([[0.0, 0, 0], [0.5, 0, 0], [1, 0, 0]])
    np.testing.assert_allclose(path_trapezoid_times(wp, 2.0, 2.0), [np.sqrt(0.5)] * 2, rtol=1e-7)


def test_the_fast_preset_is_quintic_and_stops_after_its_budget():
    """--preset fast: degree 5, C2, the allocation stopped after FAST_RESOLVES solves (its status says how far
    from converged), the final answer certified and dense-checked; --max-resolves still overrides the budget."""
    w = zigzag_world()
    s = load(TrajectorySettings, {"qp": {"preset": "fast"}}, "test")
    assert (s.qp.degree, s.qp.continuity, s.resolve_budget) == (5, 2, FAST_RESOLVES)
    r = optimise(PATH, w, Robot(), s)
    assert r.certified and r.status == "optimal" and r.trajectory.degree == 5
    assert r.resolves <= FAST_RESOLVES + 3  # the final solve, and its retries
    assert any("the budget), not converged" in a for a in r.attempts)
    dense_check(r, w)
    assert load(TrajectorySettings, {"qp": {"preset": "fast"}, "max_resolves": 40}, "test").resolve_budget == 40
