"""The pipeline end to end, failing stages, figures and the animation."""

import json

import numpy as np
import pytest
from conftest import BOUNDED, MAPS, SEEDED

from quadplan.pipeline import Scenario, load_scenario, run
from quadplan.planning import PlannerSpec, PlanningSettings
from quadplan.trajectory import QPSettings, TrajectorySettings


@pytest.mark.parametrize("name", ["map1", "map4"])
def test_pipeline_end_to_end(name, tmp_path):
    from quadplan.run_files import write_run

    res = run(Scenario(world=str(MAPS / f"{name}.txt"), planning=PlanningSettings(**BOUNDED)))
    assert res.ok, res.error
    assert res.plan.solved and res.trajectory.ok and res.flight.status == "goal reached"
    assert res.flight.metrics["rmse"] < 0.05 and not res.flight.metrics["collided"]
    files = write_run(res, tmp_path)
    names = {f.name for f in files}
    for expected in ("path.csv", "trajectory.json", "samples.csv", "corridor.json", "flight.csv", "metrics.json",
                     "plan_tree_path.png", "trajectory.png", "profiles.png", "tracking.png", "top_down.png"):
        assert expected in names
        assert (tmp_path / expected).stat().st_size > 0
    summary = json.loads((tmp_path / "run.json").read_text())
    assert summary["ok"] and summary["rmse"] == pytest.approx(res.flight.metrics["rmse"])


def test_failing_stage_keeps_earlier_results():
    """Degree 5 with C4 through fixed waypoints and no recovery cannot meet the corridor: the trajectory stage
    fails, the plan stays. (Free waypoints, the optimised allocation's default since issue 38, leave it enough
    freedom: that case is certified optimal.)"""
    s = Scenario(world=str(MAPS / "map3.txt"), planning=PlanningSettings(**BOUNDED),
                 trajectory=TrajectorySettings(qp=QPSettings(degree=5, continuity=4, waypoints="fixed"),
                                               recover=False))
    res = run(s)
    assert res.failed_stage == "trajectory" and res.plan is not None and res.plan.solved
    assert res.trajectory is not None and not res.trajectory.ok and res.flight is None


def test_planning_failure_is_recorded(tmp_path):
    from quadplan.run_files import write_run

    s = Scenario(world=str(MAPS / "window.txt"),
                 planning=PlanningSettings(planner=PlannerSpec("RRT"), time_limit=None, iterations=5))
    res = run(s)
    assert res.failed_stage == "plan" and res.trajectory is None
    write_run(res, tmp_path)  # the files of a failed run are still written (here: RRT's approximate path)
    assert (tmp_path / "path.csv").read_text().startswith("x,y,z")
    assert json.loads((tmp_path / "plan.json").read_text())["status"] in ("approximate solution", "timeout")
    assert json.loads((tmp_path / "run.json").read_text())["failed_stage"] == "plan"


def test_empty_path_writes_header_only_csv(tmp_path):
    from quadplan.planning.files import write_points_csv

    write_points_csv(tmp_path / "p.csv", np.zeros((0, 3)))
    assert (tmp_path / "p.csv").read_text().strip() == "x,y,z"


def test_figures_have_expected_axes():
    import matplotlib.pyplot as plt

    from quadplan.viz import plot_profiles, plot_tracking, plot_trajectory, plot_world_tree_path

    res = run(Scenario(world=str(MAPS / "map4.txt"), planning=PlanningSettings(**BOUNDED)))
    fig = plot_world_tree_path(res.world, res.plan)
    ax = fig.axes[0]
    assert ax.get_xlabel() == "x (m)" and ax.get_zlabel() == "z (m)"
    assert any("simplified path" in t.get_text() for t in ax.get_legend().get_texts())
    fig2 = plot_profiles(res.trajectory)
    assert [a.get_ylabel() for a in fig2.axes] == ["speed (m/s)", "acceleration (m/s²)", "jerk (m/s³)"]
    limit_lines = [ln for ln in fig2.axes[0].get_lines() if ln.get_linestyle() == "--"]
    assert limit_lines and np.allclose(limit_lines[0].get_ydata(), 2.0)
    fig3 = plot_tracking(res.flight)
    assert len(fig3.axes) == 4 and fig3.axes[-1].get_xlabel() == "time (s)"
    fig4 = plot_trajectory(res.world, res.trajectory)
    assert "violation" in fig4.axes[0].get_title()
    for f in (fig, fig2, fig3, fig4):
        plt.close(f)


def test_animation_frame_count(tmp_path):
    from quadplan.flight import fly
    from quadplan.trajectory.quintic import quintic_trajectory
    from quadplan.viz import animate_flight
    from quadplan.world import load_world

    traj = quintic_trajectory(np.array([[2.0, 2, 1], [4.0, 3, 1.5]]), np.array([3.0]))
    f = fly(traj, "tello")
    w = load_world(MAPS / "map4.txt")
    path, frames = animate_flight(w, f, tmp_path / "a.gif", speedup=2.0, fps=10)
    expected = len(np.arange(0.0, f.t[-1] + 1e-9, 0.2))
    assert frames == expected
    from PIL import Image

    with Image.open(path) as im:
        assert im.n_frames == expected
    mp4, _ = animate_flight(w, f, tmp_path / "a.mp4", speedup=4.0, fps=10)
    assert mp4.stat().st_size > 1000


def test_scenario_toml(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(f'world = "{MAPS / "map4.txt"}"\nstages = ["plan", "trajectory"]\n[planning]\n'
                 'planner = "RRTConnect"\ntime_limit = 60\niterations = 3000\n[trajectory.qp]\ndegree = 9\n')
    s = load_scenario(f)
    assert s.planning.planner.name == "RRTConnect" and s.trajectory.qp.degree == 9
    res = run(s)
    assert res.ok and res.flight is None and res.trajectory.ok
    f.write_text('world = "x.txt"\n[planning]\nplaner = "RRT"\n')
    from quadplan.errors import ConfigError

    with pytest.raises(ConfigError, match=r"s.toml: planning.planer: unknown key; did you mean 'planner'\?; "
                       r"known keys here: planner, "):
        load_scenario(f)


def test_animation_frames_show_the_body_turning(tmp_path):
    """Two frames, same position, different attitude: the pixels differ, and only near the drone."""
    from dataclasses import replace as dc_replace

    from quadplan.flight import fly
    from quadplan.trajectory.quintic import quintic_trajectory
    from quadplan.viz.animation import FlightAnimator, quad_segments
    from quadplan.world import load_world

    traj = quintic_trajectory(np.array([[2.0, 2, 1], [2.5, 2.2, 1.2]]), np.array([2.0]))
    f = fly(traj, "tello")
    states = f.states.copy()
    states[1] = states[0]
    c, s = np.cos(np.radians(20)), np.sin(np.radians(20))
    states[1, 6:10] = [c, s, 0.0, 0.0]  # 40 degrees of roll at the same place
    f = dc_replace(f, states=states)
    w = load_world(MAPS / "map4.txt")
    a = FlightAnimator(w, f, robot_scale=15.0, follow=2.0)
    a.frame(0)
    level = a.image()
    a.frame(1)
    rolled = a.image()
    a.close()
    diff = np.any(level != rolled, axis=2)
    assert diff.sum() > 50  # the body was redrawn differently
    ys, xs = np.nonzero(diff)
    assert (ys.max() - ys.min()) < 0.8 * diff.shape[0] and (xs.max() - xs.min()) < 0.8 * diff.shape[1]
    seg = quad_segments(np.zeros(3), (1.0, 0.0, 0.0, 0.0), arm=0.1)
    assert np.isclose(np.abs(seg[:2, :, :2]).max(), 0.1 / np.sqrt(2))  # rotor tips at the real arm length



def test_the_follow_camera_draws_only_what_is_inside_its_window():
    """matplotlib's 3-D axes draw artists past their limits: a box far outside the follow window must leave
    the image unchanged, a box across it must show (cut to the window)."""
    from quadplan.flight import fly
    from quadplan.trajectory.quintic import quintic_trajectory
    from quadplan.viz.animation import FlightAnimator
    from quadplan.world import World

    traj = quintic_trajectory(np.array([[2.0, 2, 1], [2.5, 2.2, 1.2]]), np.array([2.0]))
    f = fly(traj, "tello")

    def image(lo, hi):
        w = World([0, 0, 0], [20, 20, 6], np.array(lo, float).reshape(-1, 3), np.array(hi, float).reshape(-1, 3),
                  np.full((len(lo), 3), 0.5))
        a = FlightAnimator(w, f, robot_scale=5.0, follow=2.0)
        a.frame(0)
        img = a.image()
        a.close()
        return img

    # the window is the 2 m cube around (2, 2, 1); these boxes are beside it, behind it and above it (each one
    # changed 800-83,000 pixels before the boxes were cut)
    empty = image([], [])
    for lo, hi in (([0, 4, 0], [4, 8, 3]), ([4, 0, 0], [8, 4, 3]), ([1.5, 1.5, 3], [2.5, 2.5, 6])):
        assert np.array_equal(empty, image([lo], [hi])), (lo, hi)
    assert np.any(empty != image([[2.5, 0, 0]], [[3.0, 20, 6]]))  # a wall through the window shows
    assert np.any(empty != image([[0, 0, 0]], [[1.2, 1.2, 0.3]]))  # and a box reaching into its corner


def _html_parts(path):
    import base64
    import gzip
    import re

    text = path.read_text()
    packed = re.search(r'const packed = "([^"]+)"', text).group(1)
    js = gzip.decompress(base64.b64decode(packed)).decode()
    fig = json.loads(re.search(r"const fig = (\{.*\});\n", text, re.S).group(1))
    return js, fig


def test_run_html_is_one_self_contained_interactive_file(tmp_path):
    import subprocess
    import sys

    city = tmp_path / "city.toml"
    # the boxes planner is deterministic; its 1 s default limit is what a loaded machine ran out of
    city.write_text(f'world = "{MAPS / "city.json"}"\nstages = ["plan"]\n[planning]\nplanner = "boxes"\n'
                    'time_limit = 60.0\n')
    p = subprocess.run([sys.executable, "-m", "quadplan.cli", "run", str(city), "--html", "--out", tmp_path / "c"],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    html = tmp_path / "c" / "run.html"
    assert html.stat().st_size < 5e6  # the 1,156-building city, plotly.js inside
    js, fig = _html_parts(html)
    assert js.startswith("/**") and "plotly.js" in js[:200]  # the whole library, offline
    mesh = [t for t in fig["data"] if t["type"] == "mesh3d"]
    assert len(mesh) == 1  # one mesh for all boxes, not a trace per box
    # every box's 8 vertices in the box's own colour, and no colour scale: plotly.js draws nothing when a scale
    # has more than 256 stops (the city's 322 colours once gave an empty scene in Chromium)
    from quadplan.world import load_world

    w = load_world(MAPS / "city.json")
    want = [f"rgb({r},{g},{b})" for r, g, b in np.round(255 * np.clip(w.colors, 0, 1)).astype(int)]
    assert mesh[0]["vertexcolor"] == [c for c in want for _ in range(8)]
    assert "colorscale" not in mesh[0] and "intensity" not in mesh[0]
    p = subprocess.run([sys.executable, "-m", "quadplan.cli", "run", str(MAPS / "map4.txt"), *SEEDED,
                        "--html", "--out", tmp_path / "m"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    fig = _html_parts(tmp_path / "m" / "run.html")[1]
    names = [t["name"] for t in fig["data"]]
    assert any(n.startswith("trajectory") for n in names) and "flown" in names and any("path" in n for n in names)
    # start and goal marked where the query puts them, and the status in the title
    marks = {t["name"]: (t["x"][0], t["y"][0], t["z"][0]) for t in fig["data"] if t["name"] in ("start", "goal")}
    w4 = load_world(MAPS / "map4.txt")
    assert np.allclose(marks["start"], w4.query.start) and np.allclose(marks["goal"], w4.query.goal)
    assert fig["layout"]["title"]["text"].startswith("map4.txt: ok")
    # a failed run says so in the title (it looked like a success)
    p = subprocess.run([sys.executable, "-m", "quadplan.cli", "run", str(MAPS / "window.txt"), "--planner", "RRT",
                        "--iterations", "5", "--time", "30", "--seed", "1", "--html", "--out", tmp_path / "f"],
                       capture_output=True, text=True)
    assert p.returncode == 1, p.stderr
    title = _html_parts(tmp_path / "f" / "run.html")[1]["layout"]["title"]["text"]
    assert title.startswith("window.txt: FAILED at plan: approximate solution"), title


def test_the_demo_video_shows_the_drone_at_least_20_pixels_across():
    """At map scale with the default body scale (what `run --video` and the demo draw), the quadrotor's arms span
    >= 20 pixels on the rendered frame: the frame with the body drawn differs from one without it over a region
    that wide (it was a 3-pixel dot)."""
    from quadplan.flight import fly, load_vehicle
    from quadplan.trajectory.quintic import quintic_trajectory
    from quadplan.viz.animation import FlightAnimator, default_body_scale
    from quadplan.world import load_world

    w = load_world(MAPS / "map1.txt")
    traj = quintic_trajectory(np.array([[5.0, 17.5, 2.0], [6.0, 16.0, 2.5]]), np.array([2.0]))
    f = fly(traj, "tello")
    scale = default_body_scale(w, load_vehicle("tello").arm)
    a = FlightAnimator(w, f, robot_scale=scale)
    a.frame(len(f.t) // 2)
    a.ghost.set_visible(False)
    a.trail.set_visible(False)
    with_body = a.image()
    a.body.set_visible(False)
    without = a.image()
    a.close()
    ys, xs = np.nonzero(np.any(with_body != without, axis=2))
    assert len(xs) and max(xs.max() - xs.min(), ys.max() - ys.min()) >= 20, (scale, xs.ptp() if len(xs) else 0)
