"""schema.load's plain path (issue 38: a `plan` pays no pydantic): what the command line and most files give is
checked by the settings classes themselves, with the same result as pydantic's validation, and anything that is
not plain (a value pydantic must convert or refuse, an unknown key) goes to pydantic, which words the error."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadplan import schema
from quadplan.errors import ConfigError
from quadplan.pipeline import Scenario

MAP = "maps/map1.txt"
GIVEN = [
    {"world": MAP, "planning": {"planner": "boxes", "tree": False}, "stages": ["plan"]},
    {"world": MAP, "planning": {"planner": "boxes", "tree": False}, "stages": ["plan", "trajectory"]},
    {"world": MAP, "planning": {"iterations": 3000, "time_limit": None, "seed": 1}},
    {"world": MAP, "planning": {"planner": "RRTstar:range=2", "time_limit": 2.5, "space": "r3"},
     "robot": {"half_extents": (0.2, 0.2, 0.1), "margin": 0.05}, "query": {"start": [1.0, 2.0, 3.0],
                                                                          "goal": (4.0, 5.0, 6.0)}},
    {"world": MAP, "clip": True, "trajectory": {}, "flight": {}},
]


def _pydantic(data):
    return schema._adapter(Scenario).validate_python(data)


def _pydantic_dump(obj):
    return schema._adapter(type(obj)).dump_python(obj, mode="json")


@pytest.mark.parametrize("data", GIVEN)
def test_plain_values_give_pydantics_scenario(data):
    fast = schema._construct(Scenario, data)
    assert fast is not schema._MISS
    assert fast == _pydantic(data)
    assert schema.load(Scenario, data) == fast
    assert schema._plain_dump(fast) == _pydantic_dump(fast)
    for section in (fast.planning, fast.trajectory, fast.flight, fast.robot, fast.query):
        assert schema._plain_dump(section) == _pydantic_dump(section)


def test_a_dump_pydantic_must_make_goes_to_pydantic():
    import copy

    import numpy as np

    odd = copy.copy(schema._construct(Scenario, GIVEN[0]).planning)
    object.__setattr__(odd, "time_limit", np.float64(2.0))  # not plain: pydantic dumps it
    assert schema._plain_dump(odd) is schema._MISS
    assert schema.dump(odd)["time_limit"] == 2.0


@pytest.mark.parametrize("data", [
    {"world": MAP, "planning": {"time_limt": 2.0}},  # unknown key
    {"world": MAP, "planning": {"time_limit": -1.0}},  # out of range
    {"world": MAP, "planning": {"space": "r4"}},  # not a choice
    {"world": MAP, "planning": {"planner": "NoSuchPlanner"}},  # the parser refuses it
    {"world": MAP, "planning": {"time_limit": None, "iterations": None}},  # the section's own check
    {"world": MAP, "stages": ["trajectory"]},  # the Scenario's own check
    {"world": 3},
])
def test_what_is_not_plain_goes_to_pydantic_and_its_error(data):
    assert schema._construct(Scenario, data) is schema._MISS
    with pytest.raises(ConfigError):
        schema.load(Scenario, data)


def test_a_value_pydantic_converts_goes_to_pydantic():
    data = {"world": MAP, "planning": {"time_limit": 2}}  # an int for a float: pydantic converts it
    assert schema._construct(Scenario, data) is schema._MISS
    s = schema.load(Scenario, data)
    assert s.planning.time_limit == 2.0 and type(s.planning.time_limit) is float


_SCALARS = st.one_of(st.none(), st.booleans(), st.integers(-5, 10**6), st.floats(allow_nan=True),
                     st.sampled_from(["r3", "se3", "length", "boxes", "plan", "snap", "", "x"]),
                     st.lists(st.floats(-10, 10), max_size=4))


@settings(max_examples=300, deadline=None)
@given(data=st.data())
def test_any_one_value_is_accepted_plainly_only_as_pydantic_accepts_it(data):
    """One field of the Scenario set to an arbitrary value: the plain path either declines or gives exactly
    pydantic's Scenario; it never accepts what pydantic refuses."""
    rec = data.draw(st.sampled_from(schema.records(Scenario)))
    value = data.draw(_SCALARS)
    mapping: dict = {"world": MAP}
    d = mapping
    for k in rec.path[:-1]:
        d = d.setdefault(k, {})
    d[rec.path[-1]] = value
    fast = schema._construct(Scenario, mapping)
    try:
        ref = _pydantic(mapping)
    except Exception:  # noqa: BLE001  (pydantic refuses it, or a section's check does)
        assert fast is schema._MISS
        return
    if fast is not schema._MISS:
        assert fast == ref
    assert schema._plain_dump(ref) in (schema._MISS, _pydantic_dump(ref))
