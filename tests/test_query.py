"""Start/goal validation and repair."""

import numpy as np
import pytest
from conftest import MAPS

from quadplan.errors import QueryError
from quadplan.world import Query, Robot, check_query, load_world, make_checker


@pytest.mark.parametrize("name", ["map2", "map3"])
def test_map2_map3_are_accepted_by_repair(name):
    w = load_world(MAPS / f"{name}.txt")
    r = Robot()
    cq = check_query(w, r)
    c = make_checker(w, r)
    bare = make_checker(w, r.bare(), bounds_shrink=0.0)
    for e in (cq.start, cq.goal):
        assert c.point_valid(e.position)
        np.testing.assert_array_equal(e.escape[0], e.original)
        np.testing.assert_array_equal(e.escape[-1], e.position)
        assert bare.path_valid(e.escape)
    assert cq.start.repaired


def test_map3_start_repair_is_the_nearest_reachable():
    w = load_world(MAPS / "map3.txt")
    cq = check_query(w, Robot())
    # hand-derived: x >= 0.3 (boundary + 0.3) and above the block 0.1-0.9 grown to z 3.9 + 0.275
    np.testing.assert_allclose(cq.start.position, [0.3, 3.0, 4.175])
    np.testing.assert_allclose(cq.goal.position, [19.7, 2.0, 4.0])


def test_valid_query_is_unchanged():
    w = load_world(MAPS / "map1.txt")
    cq = check_query(w, Robot())
    assert not cq.start.repaired and not cq.goal.repaired


def test_outside_bounds_is_an_error():
    w = load_world(MAPS / "map1.txt")
    with pytest.raises(QueryError, match=r"start \(5, 17.5, 7\) is outside the bounds"):
        check_query(w, Robot(), Query([5, 17.5, 7], [5, -3, 3.5]))


def test_inside_obstacle_is_an_error():
    w = load_world(MAPS / "map1.txt")
    with pytest.raises(QueryError, match=r"goal \(5, 2.2, 0.5\): the robot box there overlaps obstacle 0"):
        check_query(w, Robot(), Query([5, 17.5, 2], [5, 2.2, 0.5]))


def test_margin_too_large_for_the_map():
    w = load_world(MAPS / "map1.txt")
    with pytest.raises(QueryError, match="does not fit inside the bounds"):
        check_query(w, Robot(margin=3.5))
