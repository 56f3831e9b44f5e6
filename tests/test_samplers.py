"""sampler=boxes: draws against the decomposition (every point free by the exact checker, box frequencies
against the closed-form mixture weights), the planners that take it, and the refusals where OMPL 2.0.1's
Python bindings give no way in."""

import subprocess
import sys

import numpy as np
import pytest
from conftest import MAPS
from hypothesis import given, settings
from hypothesis import strategies as st

from quadplan.errors import ConfigError
from quadplan.planning import parse_planner, plan
from quadplan.planning.samplers import UNIFORM_SHARE, box_sampling
from quadplan.world import Robot, World, load_world, make_checker
from quadplan.world.freespace import free_space
from quadplan.world.verify import sampled_path_free


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 10_000), st.integers(0, 20), st.floats(0.0, 0.3))
def test_every_drawn_point_is_free_and_in_its_box(seed, n, margin):
    rng = np.random.default_rng(seed)
    lo = rng.uniform(0, 8, size=(n, 3)) * [1, 1, 0.5]
    w = World([0, 0, 0], [10, 10, 5], lo, np.minimum(lo + rng.uniform(0.2, 3, size=(n, 3)), [10, 10, 5]),
              np.zeros((n, 3)))
    robot = Robot(margin=margin)
    draws = box_sampling(free_space(w, robot))
    if draws is None:
        return
    pts = draws.draw_many(rng, 300)
    checker = make_checker(w, robot)
    assert all(checker.point_valid(p) for p in pts)  # the exact checker, independent of the decomposition


def test_box_frequencies_follow_the_mixture_weights():
    # window.txt: a few large boxes and thin window boxes; the draw frequency of each box against
    # UNIFORM_SHARE * v / V + (1 - UNIFORM_SHARE) * v^(1/3) / sum v^(1/3), within 5 binomial standard errors
    fs = free_space(load_world(MAPS / "window.txt"), Robot())
    draws = box_sampling(fs)
    n = 40_000
    pts = draws.draw_many(np.random.default_rng(7), n)
    idx = fs.locate(pts)
    assert np.all(idx >= 0)
    vol = np.prod(fs.hi - fs.lo, axis=1)
    expect = UNIFORM_SHARE * vol / vol.sum() + (1 - UNIFORM_SHARE) * np.cbrt(vol) / np.cbrt(vol).sum()
    got = np.bincount(idx, minlength=fs.n_boxes) / n
    # locate() returns the first box containing a point on a shared face: measure-zero, so it does not bias
    assert np.all(np.abs(got - expect) <= 5 * np.sqrt(expect * (1 - expect) / n) + 1e-9)
    thin = np.argmin(np.min(fs.hi - fs.lo, axis=1))  # the thinnest box is drawn far above its volume share
    assert got[thin] > 3 * vol[thin] / vol.sum()


@pytest.mark.parametrize("planner", ["PRMstar:sampler=boxes", "PRM:sampler=boxes"])
def test_prm_planners_draw_from_the_boxes_and_solve_the_window(planner):
    w = load_world(MAPS / "window.txt")
    r = plan(w, Robot(), planner=planner, time_limit=1.0, seed=3)
    note = [n for n in r.notes if n.startswith("sampler=boxes")]
    assert note and int(note[0].split()[1]) > 100  # samples were drawn from the decomposition
    assert r.settings["sampler"] == "boxes"
    assert r.solved and sampled_path_free(r.margin_part(), w, Robot())[0]


def test_report_rrtstar_with_box_samples_solves_the_two_window_wall():
    w = load_world(MAPS / "two-windows.txt")
    r = plan(w, Robot(), planner="report-rrtstar:sampler=boxes", time_limit=None, iterations=4000, seed=2)
    assert r.solved and sampled_path_free(r.margin_part(), w, Robot())[0]
    assert any(n.startswith("sampler=boxes: ") for n in r.notes)


def test_uniform_is_the_default_and_changes_nothing():
    assert parse_planner("RRTstar:sampler=uniform").params == {"sampler": "uniform"}
    w = load_world(MAPS / "map1.txt")
    a = plan(w, Robot(), planner="report-rrtstar", time_limit=None, iterations=300, seed=5)
    b = plan(w, Robot(), planner="report-rrtstar:sampler=uniform", time_limit=None, iterations=300, seed=5)
    assert np.array_equal(a.path, b.path) and not any(n.startswith("sampler=") for n in b.notes)


@pytest.mark.parametrize("planner", ["RRTstar", "RRTConnect", "BITstar", "FMT", "KPIECE1", "AORRTC"])
def test_planners_that_cannot_take_box_samples_refuse_them_and_say_why(planner):
    with pytest.raises(ConfigError, match="setStateSamplerAllocator is not bound.*PRM, PRMstar, report-rrtstar"):
        parse_planner(f"{planner}:sampler=boxes")


def test_unknown_sampler_and_se3_box_samples_are_refused():
    with pytest.raises(ConfigError, match="sampler='gauss'; choose one of uniform, boxes"):
        parse_planner("PRMstar:sampler=gauss")
    with pytest.raises(ConfigError, match="exact over r3 only"):
        plan(load_world(MAPS / "map1.txt"), Robot(), planner="PRMstar:sampler=boxes", space="se3")
    from quadplan.planning.plan import check_capabilities

    with pytest.raises(ConfigError, match="exact over r3 only"):  # a label with parameters, as a sweep gives it
        check_capabilities("PRMstar:sampler=boxes", iterations=None, space="se3", objective="length",
                           goal_tolerance=0.0)
    with pytest.raises(ConfigError, match="no parameter 'sampler'"):
        parse_planner("boxes:sampler=boxes")


def test_cli_refuses_box_samples_for_rrtstar_with_exit_2(tmp_path):
    out = subprocess.run([sys.executable, "-m", "quadplan.cli", "plan", str(MAPS / "window.txt"), "--planner",
                          "RRTstar:sampler=boxes", "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and "sampler=boxes cannot be honoured" in out.stderr
    assert not (tmp_path / "o").exists()
