"""World files: the four assignment maps, neighbouring tools' worlds, round trips and every bad input."""

import json

import numpy as np
import pytest
from conftest import ASSIGNMENT, DATA, MAPS, shared_worlds
from hypothesis import given, settings
from hypothesis import strategies as st

from quadplan.errors import WorldFormatError
from quadplan.world import (
    World,
    load_query,
    load_world,
    parse_json_world,
    parse_text_world,
    world_to_json,
    world_to_text,
)

EXPECTED = {  # boxes, bounds lo, bounds hi, read by hand from the files
    "map1": (8, (0, -5, 0), (10, 20, 6)),
    "map2": (2, (0, -5, 0), (10, 30, 5)),
    "map3": (7, (0, 0, 0), (20, 5, 6)),
    "map4": (2, (0, 0, 0), (45, 35, 6)),
}


@pytest.mark.parametrize("name", ASSIGNMENT)
def test_assignment_maps_load(name):
    w = load_world(MAPS / f"{name}.txt")
    n, lo, hi = EXPECTED[name]
    assert w.n_boxes == n
    np.testing.assert_array_equal(w.bounds_lo, lo)
    np.testing.assert_array_equal(w.bounds_hi, hi)
    assert w.query is not None
    assert np.all(w.hi > w.lo)


@pytest.mark.parametrize("name", ASSIGNMENT)
def test_verbatim_shared_maps_load(name):
    """The untouched course files (comments, %f numbers, boundary mid-file, CRLF) parse too."""
    w = load_world(DATA / "assignment" / f"{name}.txt")
    ours = load_world(MAPS / f"{name}.txt")
    np.testing.assert_array_equal(w.lo, ours.lo)
    np.testing.assert_array_equal(w.hi, ours.hi)


def test_map3_values_and_colours():
    w = load_world(MAPS / "map3.txt")
    # the fourth block line: block 0.1 0 0 0.9 5 3.9 0 0 255 (blue)
    np.testing.assert_array_equal(w.lo[3], [0.1, 0.0, 0.0])
    np.testing.assert_array_equal(w.hi[3], [0.9, 5.0, 3.9])
    np.testing.assert_array_equal(w.colors[3], [0, 0, 1])


@pytest.mark.parametrize("path", shared_worlds(), ids=lambda p: p.name)
def test_neighbouring_worlds_load_as_they_are(path):
    w = load_world(path)
    assert w.n_boxes >= 1
    if path.suffix == ".json":
        data = json.loads(path.read_text())
        ext = np.array(data["bounds"]["extents"], float)
        np.testing.assert_array_equal(w.bounds_lo, ext[0::2])
        np.testing.assert_array_equal(w.bounds_hi, ext[1::2])
        np.testing.assert_array_equal(w.colors[0], data["blocks"][0]["color"])


def test_splat_block_sticking_out_is_kept_with_warning():
    p = DATA / "worlds" / "splat.txt"
    w = load_world(p)
    assert w.n_boxes == 2 and len(w.warnings) == 1 and "line 8" in w.warnings[0]
    c = load_world(p, clip=True)
    assert c.hi[:, 2].max() <= c.bounds_hi[2]


def test_p2b_startgoal_file():
    q = load_query(DATA / "worlds" / "p2b_real.startgoal.txt")
    np.testing.assert_array_equal(q.start, [0, 0, 0])
    np.testing.assert_array_equal(q.goal, [-0.59, 6.81, 0])


@pytest.mark.parametrize("path", sorted(MAPS.glob("*.txt")) + sorted(MAPS.glob("*.json")), ids=lambda p: p.name)
def test_round_trip_both_formats(path, tmp_path):
    w = load_world(path)
    for ext in (".txt", ".json"):
        f = tmp_path / f"w{ext}"
        f.write_text(world_to_json(w) if ext == ".json" else world_to_text(w))
        assert load_world(f).same_as(w)


def test_json_to_text_to_json_is_identical(tmp_path):
    src = MAPS / "city.json"
    text = tmp_path / "city.txt"
    text.write_text(world_to_text(load_world(src)))
    assert world_to_json(load_world(text)) == world_to_json(load_world(src))
    for p in shared_worlds():
        if p.suffix == ".json":
            t = tmp_path / (p.stem + ".txt")
            t.write_text(world_to_text(load_world(p)))
            assert world_to_json(load_world(t)) == world_to_json(load_world(p))


def test_project_maps_are_what_they_promise():
    forest = load_world(MAPS / "forest.txt")
    assert forest.n_boxes >= 200
    city = load_world(MAPS / "city.json")
    assert city.n_boxes >= 1000 and np.all(city.extent[:2] >= 200)
    window = load_world(MAPS / "window.txt")
    # the window: the gap in y and z between the wall pieces is only a little wider than the grown robot
    gap_y = window.lo[1, 1] - window.hi[0, 1]
    gap_z = window.lo[3, 2] - window.hi[2, 2]
    assert 0.6 < gap_y <= 0.75 and 0.55 < gap_z <= 0.7


finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)


@st.composite
def worlds(draw):
    lo = np.array([draw(finite) for _ in range(3)])
    size = np.array([draw(st.floats(0.01, 1e3)) for _ in range(3)])
    n = draw(st.integers(0, 6))
    blo, bhi, col = [], [], []
    for _ in range(n):
        a = np.array([draw(finite) for _ in range(3)])
        blo.append(a)
        bhi.append(a + np.array([draw(st.floats(1e-3, 1e3)) for _ in range(3)]))
        col.append([draw(st.floats(0, 1)) for _ in range(3)])
    q = None
    if draw(st.booleans()):
        from quadplan.world import Query

        q = Query([draw(finite) for _ in range(3)], [draw(finite) for _ in range(3)])
    return World(lo, lo + size, np.array(blo).reshape(-1, 3), np.array(bhi).reshape(-1, 3),
                 np.array(col).reshape(-1, 3), "hyp", q)


@settings(max_examples=150, deadline=None)
@given(worlds())
def test_round_trip_property(w):
    assert parse_text_world(world_to_text(w)).same_as(w)
    assert parse_json_world(world_to_json(w)).same_as(w)
    back = parse_json_world(world_to_json(parse_text_world(world_to_text(w))))
    assert back.same_as(w)  # geometry exact; a colour may be 1 ulp off (text stores 0..255, not every c / 255 is
    # exact); the shipped and neighbouring worlds convert byte-identically (test above)


@settings(max_examples=100, deadline=None)
@given(st.text(max_size=200))
def test_parser_never_crashes_on_junk(text):
    """Arbitrary text either parses or raises a WorldFormatError, never anything else."""
    for parse in (parse_text_world, parse_json_world):
        try:
            parse(text, "junk")
        except WorldFormatError as e:
            assert str(e).startswith("junk")


BAD_TEXT = {
    "fields": ("boundary 0 0 0 10 10 10\nblock 1 1 1 2 2\n", ":2:", "takes 6 numbers"),
    "nonnumber": ("boundary 0 0 0 10 10 10\nblock 1 1 x 2 2 2\n", ":2:", "'x' is not a number"),
    "nan": ("boundary 0 0 0 10 10 10\nblock 1 1 nan 2 2 2\n", ":2:", "not a finite number"),
    "inf": ("boundary 0 0 0 inf 10 10\n", ":1:", "not a finite number"),
    "keyword": ("boundary 0 0 0 10 10 10\nblok 1 1 1 2 2 2\n", ":2:", "unknown keyword 'blok'"),
    "minmax": ("boundary 0 0 0 10 10 10\n\nblock 3 1 1 2 2 2\n", ":3:", "xmin 3 > xmax 2"),
    "zero": ("boundary 0 0 0 10 10 10\nblock 1 1 1 2 1 2\n", ":2:", "zero size along y"),
    "noboundary": ("block 1 1 1 2 2 2\n", "t.txt:", "no 'boundary"),
    "twoboundaries": ("boundary 0 0 0 1 1 1\nboundary 0 0 0 2 2 2\n", ":2:", "second 'boundary'"),
    "colour": ("boundary 0 0 0 10 10 10\nblock 1 1 1 2 2 2 300 0 0\n", ":2:", "outside 0..255"),
    "startonly": ("boundary 0 0 0 10 10 10\nstart 1 1 1\n", "t.txt:", "no 'goal'"),
    "empty": ("", "t.txt:", "empty"),
    "blank": ("  \n\n # only a comment\n", "t.txt:", "boundary"),
}


@pytest.mark.parametrize("case", sorted(BAD_TEXT))
def test_bad_text_input(case, tmp_path):
    text, where, what = BAD_TEXT[case]
    f = tmp_path / "t.txt"
    f.write_text(text)
    with pytest.raises(WorldFormatError) as e:
        load_world(f)
    msg = str(e.value)
    assert where in msg and what in msg and "\n" not in msg


def test_binary_file(tmp_path):
    f = tmp_path / "b.txt"
    f.write_bytes(b"\x00\x01\x02binary\xff")
    with pytest.raises(WorldFormatError, match="binary"):
        load_world(f)


BAD_JSON = {
    "nobounds": ({"blocks": []}, "missing key 'bounds'"),
    "noextents": ({"bounds": {}}, "'bounds' must be an object with key 'extents'"),
    "shortbounds": ({"bounds": {"extents": [0, 1, 0, 1]}}, "list of 6 numbers"),
    "block": ({"bounds": {"extents": [0, 1, 0, 1, 0, 1]}, "blocks": [{"color": [0, 0, 0]}]},
              "blocks[0] must be an object with key 'extents'"),
    "string": ({"bounds": {"extents": [0, 1, 0, "a", 0, 1]}}, "is not a finite number"),
    "order": ({"bounds": {"extents": [0, 1, 0, 1, 0, 1]}, "blocks": [{"extents": [0.5, 0.2, 0, 1, 0, 1]}]},
              "xmin 0.5 > xmax 0.2"),
    "colour": ({"bounds": {"extents": [0, 1, 0, 1, 0, 1]}, "blocks": [{"extents": [0, 1, 0, 1, 0, 1],
                                                                        "color": [0, 2, 0]}]}, "outside 0..1"),
    "typo": ({"bound": {"extents": [0, 1, 0, 1, 0, 1]}}, "unknown key(s) ['bound']"),
}


@pytest.mark.parametrize("case", sorted(BAD_JSON))
def test_bad_json_input(case, tmp_path):
    data, what = BAD_JSON[case]
    f = tmp_path / "w.json"
    f.write_text(json.dumps(data))
    with pytest.raises(WorldFormatError) as e:
        load_world(f)
    assert what in str(e.value) and str(f) in str(e.value)


def test_invalid_json_syntax_names_line(tmp_path):
    f = tmp_path / "w.json"
    f.write_text('{\n "bounds": {"extents": [0, 1, 0, 1, 0, 1]},\n "blocks": [\n}')
    with pytest.raises(WorldFormatError, match=r"w.json:4: invalid JSON"):
        load_world(f)
