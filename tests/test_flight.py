"""Flight: dynamics against closed forms and numerical references; closed-loop tracking on every map."""

import numpy as np
import pytest
from conftest import ASSIGNMENT, BOUNDED, MAPS

from quadplan.errors import ConfigError, FlightError
from quadplan.flight import fly, load_gains, load_vehicle
from quadplan.flight.dynamics import NX, derivative_py, hover_state, simulate_open_loop
from quadplan.planning import plan
from quadplan.trajectory import Trajectory, optimise
from quadplan.trajectory.quintic import quintic_trajectory
from quadplan.world import Robot, load_world


@pytest.fixture(scope="module")
def tello():
    return load_vehicle("tello")


def test_hover_is_an_equilibrium(tello):
    x0 = hover_state(tello, [1.0, 2.0, 3.0])
    assert np.abs(derivative_py(x0, x0[13:], tello.packed())).max() < 1e-12
    xs = simulate_open_loop(x0, np.tile(x0[13:], (2000, 1)), tello.packed(), 1e-3)
    np.testing.assert_allclose(xs[-1], x0, atol=1e-9)
    # hover thrust balances weight: 4 kf w^2 = m g
    assert 4 * tello.kf * x0[13] ** 2 == pytest.approx(tello.mass * 9.81, rel=1e-12)


def test_free_fall_matches_g(tello):
    x0 = hover_state(tello, [0, 0, 10.0])
    x0[13:] = 0.0
    x0[3:6] = [1.0, -0.5, 2.0]
    xs = simulate_open_loop(x0, np.zeros((1500, 4)), tello.packed(), 1e-3)
    t = 1.5
    np.testing.assert_allclose(xs[-1, :3], [1.5, -0.75, 10 + 2 * t - 0.5 * 9.81 * t * t], atol=1e-9)
    np.testing.assert_allclose(xs[-1, 3:6], [1.0, -0.5, 2 - 9.81 * t], atol=1e-9)


def test_rk4_is_fourth_order(tello):
    """An open-loop manoeuvre with time-varying commands: halving dt divides the error by about 16."""
    P = tello.packed()
    x0 = hover_state(tello, [0, 0, 1.0])
    x0[10:13] = [0.5, -0.3, 0.2]
    T = 0.5

    def cmds(dt):
        t = np.arange(int(round(T / dt))) * dt
        base = tello.hover_rotor_state
        return np.stack([base * (1 + 0.05 * np.sin(2 * np.pi * (i + 1) * t)) for i in range(4)], axis=1)

    # the commands change every step, so compare on a common grid of piecewise-constant inputs: hold each
    # command over 8 ms and integrate with dt = 8, 4, 2 ms and a 0.125 ms reference
    def run(dt, hold=8e-3):
        n_hold = int(round(hold / dt))
        c = np.repeat(cmds(hold), n_hold, axis=0)
        return simulate_open_loop(x0, c, P, dt)[-1]

    ref = run(1.25e-4)
    e = [np.abs(run(dt)[:13] - ref[:13]).max() for dt in (8e-3, 4e-3, 2e-3)]
    r1, r2 = e[0] / e[1], e[1] / e[2]
    assert 11 < r1 < 22 and 11 < r2 < 22, (e, r1, r2)


def test_torque_free_motion_conserves_angular_momentum(tello):
    x0 = hover_state(tello, [0, 0, 0])
    x0[13:] = 0.0
    x0[10:13] = [3.0, 0.5, -1.0]  # asymmetric inertia: the rates precess, world-frame momentum stays
    xs = simulate_open_loop(x0, np.zeros((5000, 4)), tello.packed(), 1e-3)
    J = np.array(tello.inertia)

    def world_momentum(x):
        w, a, b, c = x[6:10]
        R = np.array([[1 - 2 * (b * b + c * c), 2 * (a * b - w * c), 2 * (a * c + w * b)],
                      [2 * (a * b + w * c), 1 - 2 * (a * a + c * c), 2 * (b * c - w * a)],
                      [2 * (a * c - w * b), 2 * (b * c + w * a), 1 - 2 * (a * a + b * b)]])
        return R @ (J * x[10:13])

    h0 = world_momentum(xs[0])
    for x in xs[::500]:
        np.testing.assert_allclose(world_momentum(x), h0, rtol=1e-9, atol=1e-15)
    assert np.abs(xs[-1, 10:13] - xs[0, 10:13]).max() > 0.1  # it did precess
    energy = lambda x: 0.5 * np.sum(J * x[10:13] ** 2)  # noqa: E731
    assert energy(xs[-1]) == pytest.approx(energy(xs[0]), rel=1e-9)


@pytest.mark.parametrize("controller", ["px4-pid", "se3"])
def test_position_step_settles(tello, controller):
    traj = Trajectory([3.0], np.tile([[0.0, 0.0, 1.0]], (8, 1))[None])
    f = fly(traj, tello, controller, start=[0.5, -0.3, 0.8])
    assert f.status == "goal reached"
    p = f.states[:, :3]
    assert np.linalg.norm(p[-1] - [0, 0, 1]) < 0.05
    # no divergence, and a bounded overshoot past the target along x
    assert p[:, 0].min() > -0.1 and np.abs(f.states[:, 10:13]).max() < 20


@pytest.mark.parametrize("name", ASSIGNMENT)
def test_every_map_is_flown_within_5cm(name, tello):
    w = load_world(MAPS / f"{name}.txt")
    r = Robot()
    p = plan(w, r, **BOUNDED)
    tr = optimise(p.path, w, r, head=len(p.start_escape) - 1, tail=len(p.goal_escape) - 1)
    f = fly(tr.trajectory, tello, "px4-pid", world=w, robot=r)
    m = f.metrics
    assert f.status == "goal reached"
    assert m["rmse"] <= 0.05 and not m["collided"], m
    assert m["min_clearance"] > 0


def test_report_gains_on_course_starter_fly_with_large_error():
    """The report's gains on its course model: they fly the step but saturate and overshoot (as reported)."""
    traj = quintic_trajectory(np.array([[0, 0, 1.0], [2, 0, 1.0]]), np.array([4.0]))
    f = fly(traj, "course-starter", "px4-pid", "report-gains")
    assert f.status == "goal reached"
    overshoot = f.states[:, 0].max() - 2.0
    assert 0.02 < overshoot < 0.5
    assert f.metrics["saturation_time"] > 1.0
    tuned = fly(traj, "tello", "px4-pid")
    assert tuned.metrics["rmse"] < 0.2 * f.metrics["rmse"]


def test_quaternion_stays_unit_and_state_shape(tello):
    traj = quintic_trajectory(np.array([[0, 0, 1.0], [3, 2, 2.0], [0, 4, 1.0]]), np.array([3.0, 3.0]))
    f = fly(traj, tello)
    assert f.states.shape[1] == NX
    np.testing.assert_allclose(np.linalg.norm(f.states[:, 6:10], axis=1), 1.0, atol=1e-12)


def test_bad_presets(tmp_path):
    with pytest.raises(FlightError, match="unknown vehicle 'nope'"):
        load_vehicle("nope")
    bad = tmp_path / "v.toml"
    bad.write_text('thrust_model = "quadratic"\nmass = 0.08\n')
    with pytest.raises(ConfigError, match=r"v.toml: inertia: missing \(required\)"):
        load_vehicle(str(bad))
    g = tmp_path / "g.toml"
    g.write_text("[position]\nkp = [1, 1]\n")
    with pytest.raises(ConfigError, match=r"g.toml: position.kp: too few values \(value 3 is missing\)"):
        load_gains(str(g))
    g.write_text("[position]\nkp = 1\n")
    with pytest.raises(ConfigError, match=r"g.toml: position.ki: missing \(required\)"):
        load_gains(str(g))
    g.write_text("[position]\nkp=1\nki=0\nkd=0\n")
    with pytest.raises(ConfigError, match=r"g.toml: missing section\(s\) \[velocity\], \[attitude\], \[rate\]"):
        load_gains(str(g))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_collision_metrics_match_python_fcl_at_every_step(seed):
    """The branch-and-bound minimum clearance equals python-fcl's minimum over every step, and collisions are
    the steps FCL calls colliding (random poses near the obstacles, random attitudes)."""
    from quadplan.flight.simulate import collision_metrics
    from quadplan.world import FclScene, Robot, load_world

    w = load_world(MAPS / "map1.txt")
    rng = np.random.default_rng(seed)
    n = 3000
    k = rng.integers(0, w.n_boxes, n)
    P = rng.uniform(w.lo[k] - 0.4, w.hi[k] + 0.4)  # around the boxes: near misses and some collisions
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    states = np.zeros((n, 17))
    states[:, :3], states[:, 6:10] = P, q
    robot = Robot()
    got = collision_metrics(states, w, robot)
    scene = FclScene(w, Robot(robot.half_extents, 0.0))
    dense = np.array([scene.clearance(s[:3], s[6:10]) for s in states])
    assert got["min_clearance"] == dense.min()
    hits = np.flatnonzero(dense <= 0.0)
    assert got["first_collision_step"] == (int(hits[0]) if len(hits) else None)
    assert got["clearance_queries"] < n / 2  # the bound prunes, it does not query everything


def test_collision_metrics_of_a_diverged_flight_use_its_finite_part():
    from quadplan.flight.simulate import collision_metrics
    from quadplan.world import Robot, load_world

    w = load_world(MAPS / "map1.txt")
    st = np.zeros((100, 17))
    st[:, :3], st[:, 6] = [5.0, 17.5, 2.0], 1.0
    st[50:] = np.nan  # the simulation diverged at step 50
    m = collision_metrics(st, w, Robot())
    assert np.isfinite(m["min_clearance"]) and not m["collided"]
