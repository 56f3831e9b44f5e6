"""benchmarks/peers.py's judge against closed forms: the minimum-jerk quintic's peak speed 15 L / (8 T) and
acceleration 10 L / (sqrt(3) T^2), the velocity jump of a curve split at its midpoint whose second half is flown
at half speed, a curve cutting a corner of an L of free boxes, and a curve that ends moving. No peer is needed."""

from __future__ import annotations

import importlib.util
import sys
from math import sqrt

import numpy as np
import pytest
from conftest import ROOT

from quadplan.trajectory import Trajectory
from quadplan.trajectory.bernstein import subdivision_matrix


@pytest.fixture(scope="module")
def peers():
    spec = importlib.util.spec_from_file_location("peers", ROOT / "benchmarks" / "peers.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["peers"] = mod  # its dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


L, T = 6.0, 6.0  # peak speed 1.875 m/s, acceleration 0.962 m/s^2: inside the default limits
START, GOAL = np.zeros(3), np.array([L, 0.0, 0.0])
BOX_LO, BOX_HI = np.array([[-1.0, -1.0, -1.0]]), np.array([[L + 1.0, 1.0, 1.0]])


def min_jerk(length: float = L, axis=(1.0, 0.0, 0.0)) -> np.ndarray:
    """Bernstein control points (6, 3) of q(s) = length (10 s^3 - 15 s^4 + 6 s^5) along axis."""
    a = np.zeros((6, 3))
    a[3:, :] = np.outer([10.0, -15.0, 6.0], axis) * length
    return Trajectory([1.0], a[None], basis="monomial").control_points()[0]


def test_the_judge_measures_the_quintic_exactly_and_passes_it(peers):
    v = peers.judge([T], [min_jerk()], BOX_LO, BOX_HI, START, GOAL, vmax=2.0, amax=2.0)
    assert v.valid, v.reasons
    assert v.duration == pytest.approx(T, abs=1e-12)
    assert v.vmax == pytest.approx(15 * L / (8 * T), rel=1e-9)
    assert v.amax == pytest.approx(10 * L / (sqrt(3) * T ** 2), rel=1e-9)
    assert max(v.jumps) == 0.0


def test_a_limit_one_part_in_a_million_below_the_peak_is_invalid(peers):
    peak_v, peak_a = 15 * L / (8 * T), 10 * L / (sqrt(3) * T ** 2)
    ok = peers.judge([T], [min_jerk()], BOX_LO, BOX_HI, START, GOAL, vmax=peak_v, amax=peak_a)
    assert ok.valid, ok.reasons  # exactly at the limit
    v = peers.judge([T], [min_jerk()], BOX_LO, BOX_HI, START, GOAL, vmax=peak_v * (1 - 3e-6), amax=peak_a)
    a = peers.judge([T], [min_jerk()], BOX_LO, BOX_HI, START, GOAL, vmax=peak_v, amax=peak_a * (1 - 3e-6))
    assert [r.split(" ")[1] for r in v.reasons] == ["speed"]
    assert [r.split(" ")[1] for r in a.reasons] == ["acceleration"]


def test_a_curve_continuous_in_its_path_parameter_but_not_in_time_has_a_velocity_jump(peers):
    halves = (subdivision_matrix(5, 2) @ min_jerk()).reshape(2, 6, 3)  # de Casteljau at s = 1/2
    same = peers.judge([T / 2, T / 2], halves, BOX_LO, BOX_HI, START, GOAL)
    assert same.valid, same.reasons
    assert max(same.jumps) < 1e-12
    slow = peers.judge([T / 2, T], halves, BOX_LO, BOX_HI, START, GOAL)  # the second half at half speed
    # v(T/2) = 15 L / (8 T) on the left, half that on the right; a(T/2) = 0 on both sides
    assert slow.jumps[1] == pytest.approx(15 * L / (16 * T), rel=1e-9)
    assert slow.jumps[2] < 1e-12
    assert len(slow.reasons) == 1 and slow.reasons[0].startswith("velocity jumps")


def test_a_curve_that_cuts_the_corner_of_an_l_of_free_boxes_leaves_them(peers):
    # free: x in [0, 1] for every y in [0, 4], and y in [3, 4] for every x in [0, 4]; the curve from (0.5, 0.5)
    # to (3.5, 3.5) with control points on the L's centre line (0.5, 3.5) cuts the corner square's inside
    lo, hi = np.array([[0.0, 0.0, -1.0], [0.0, 3.0, -1.0]]), np.array([[1.0, 4.0, 1.0], [4.0, 4.0, 1.0]])
    s, g, c = np.array([0.5, 0.5, 0.0]), np.array([3.5, 3.5, 0.0]), np.array([0.5, 3.5, 0.0])
    pts = np.array([s, s, s, c, g, g, g])  # degree 6: rest at both ends (three equal points at each)
    v = peers.judge([10.0], [pts], lo, hi, s, g)
    assert v.valid is False
    assert any(r.startswith("leaves the free boxes") for r in v.reasons)
    assert not any(r.startswith("control point") for r in v.reasons)  # every control point is free


def test_a_curve_that_ends_moving_is_not_at_rest(peers):
    line = np.linspace(START, GOAL, 6)  # constant velocity L / T from end to end
    v = peers.judge([T], [line], BOX_LO, BOX_HI, START, GOAL)
    assert [r for r in v.reasons if "rest" in r] == [f"not at rest at an end (|v| = {L / T:.3g} m/s)"]


def test_a_planar_piece_with_a_constant_axis_is_measured(peers):
    # a constant z (all its monomial coefficients but the first are zero) and a quadratic y: the squared norm's
    # terms have different lengths; the peak speed of (s, s^2) over T = 1 s is sqrt(5) at s = 1
    m = Trajectory([1.0], np.array([[[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]]), basis="monomial")
    c = Trajectory([1.0], m.control_points())  # Bernstein
    assert peers.exact_max_norm(c.segment_derivative(1)[0]) == pytest.approx(sqrt(5), rel=1e-12)
    assert peers.judge([1.0], c.control_points(), [[-1, -1, 0]], [[2, 2, 2]], [0, 0, 1], [1, 1, 1]).vmax == \
        pytest.approx(sqrt(5), rel=1e-12)


def test_saved_peer_rows_are_judged_against_a_fresh_quadplan_run(peers, capsys):
    """--peers-from: the saved rows of peers stand beside this run's quadplan rows; a peer is dominated exactly
    when a quadplan point has duration <= and CPU <= its own (ties included), an invalid saved row never counts,
    and the saved T_lb is used when this run carries none."""
    v = peers.Verdict(20.0, 2.0, 2.0, (0.0, 0.0, 0.0), ())
    runs = {"quadplan default": [{"cpu": 0.5}], "quadplan min-time": [{"cpu": 1.0}]}
    verdicts = {"quadplan default": [v], "quadplan min-time": [peers.Verdict(18.0, 2.0, 2.0, (0.0,) * 3, ())]}
    saved = {"T_lb": 16.0, "T_lb_label": "certified",
             "rows": {"GCS a": {"duration": 19.0, "cpu": 1.0, "state": "valid"},  # min-time only (a tie in CPU)
                      "GCS b": {"duration": 25.0, "cpu": 0.4, "state": "valid"},  # cheaper than both: none
                      "GCS c": {"duration": 20.0, "cpu": 3.0, "state": "valid"},  # both (a tie in duration)
                      "GCS d": {"duration": 10.0, "cpu": 0.1, "state": "INVALID: jumps"}}}
    rec = peers.report_map("m", runs, verdicts, saved)
    out = capsys.readouterr().out
    assert rec["T_lb"] == 16.0 and "saved" in rec["T_lb_label"]
    line = {r.split("|")[1].strip(): r.split("|")[-2].strip() for r in out.splitlines() if r.startswith("| GCS")}
    assert line["GCS a"] == "quadplan min-time"
    assert line["GCS b"] == "none"
    assert line["GCS c"] == "quadplan default, quadplan min-time"
    assert line["GCS d"].startswith("INVALID")
    assert set(rec["rows"]) == {"quadplan default", "quadplan min-time", "GCS a", "GCS b", "GCS c", "GCS d"}
