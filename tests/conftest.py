from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
MAPS = ROOT / "maps"
DATA = Path(__file__).resolve().parent / "data"  # verbatim copies of ../shared/maps and ../shared/worlds
ASSIGNMENT = ["map1", "map2", "map3", "map4"]


@pytest.fixture
def maps_dir():
    return MAPS


def shared_worlds():
    d = DATA / "worlds"
    return sorted(d.glob("*.json")) + [d / "splat.txt", d / "p2b_real.txt"]


def dense_path_free(path, world, robot, step=0.002):
    """Independent check: dense samples of every segment tested by brute force (quadplan.world.verify)."""
    from quadplan.world.verify import sampled_path_free

    return sampled_path_free(path, world, robot, step)


def crash_planner(monkeypatch, name: str) -> None:
    """Make every run of planner `name` kill its own process (tests/run_hooks.py through QUADPLAN_RUN_HOOK)."""
    import os

    here = str(Path(__file__).resolve().parent)
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(filter(None, [here, os.environ.get("PYTHONPATH")])))
    monkeypatch.setenv("QUADPLAN_RUN_HOOK", "run_hooks:crash")
    monkeypatch.setenv("CRASH_PLANNER", name)


# Planning that does not depend on the machine's speed: a seed and an iteration budget (the time limit is only a
# guard), so an outcome asserted on holds on a loaded machine as on an idle one
BOUNDED = {"time_limit": None, "iterations": 3000, "seed": 1}
SEEDED = ["--time", "600", "--iterations", "3000", "--seed", "1"]
