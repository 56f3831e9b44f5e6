"""Reading and writing worlds: the course's text format and the rotorpy / UPenn flightsim JSON world.

Text format, one item a line, ``#`` starts a comment, blank lines allowed, any order::

    boundary xmin ymin zmin xmax ymax zmax
    block    xmin ymin zmin xmax ymax zmax [r g b]     (r g b in 0..255; default grey)
    start    x y z                                     (quadplan's own, optional)
    goal     x y z                                     (quadplan's own, optional)

Commas, parentheses and a colon after the keyword are read as spaces, so ``start: (0,0,0)`` works too.

JSON: ``{"bounds": {"extents": [xmin, xmax, ymin, ymax, zmin, zmax]},
"blocks": [{"extents": [...], "color": [r, g, b]}]}`` with colours in 0..1 and the interleaved order.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np

from ..errors import ConfigError, QuadplanError, WorldFormatError
from ..files_in import read_regular_bytes
from ..schema import check_arg
from .model import MAX_COORDINATE, Query, World

DEFAULT_COLOR = (0.5, 0.5, 0.5)
_SEPARATORS = re.compile(r"[\s,()\[\]]+")
_JSON_OPTIONAL_KEYS = {"start", "goal", "resolution", "margin", "expected_path_length", "name"}


def _read(path: Path, what: str) -> bytes:
    """The file's bytes (a regular file of bounded size) or a WorldFormatError naming it."""
    def error(message: str) -> WorldFormatError:
        prefix = f"{path}: "
        return WorldFormatError(str(path), None, message.removeprefix(prefix))

    return read_regular_bytes(path, what, error)


def load_world(path: str | Path, *, clip: bool = False) -> World:
    """Read a world file (.txt course format or .json flightsim format) into a World.

    clip=True clips boxes that stick out of the bounds (otherwise they are kept and a warning is recorded).
    """
    import os

    if not isinstance(path, str | os.PathLike):
        raise ConfigError(f"load_world: a world file's path (e.g. 'maps/map1.txt'); got {type(path).__name__} "
                          f"{path!r:.60}")
    path = Path(path)
    source = str(path)
    text = _decode(_read(path, "world file"), source)
    if path.suffix.lower() == ".json":
        world = parse_json_world(text, source)
    else:
        world = parse_text_world(text, source)
    return world.clipped() if clip else world


def load_query(path: str | Path) -> Query:
    """Read a start/goal file: ``start x y z`` and ``goal x y z`` lines (``start: (x,y,z)`` works too)."""
    path = Path(path)
    source = str(path)
    text = _decode(_read(path, "start/goal file"), source)
    found: dict[str, tuple[np.ndarray, int]] = {}
    for lineno, tokens in _lines(text):
        key = tokens[0].lower()
        if key not in ("start", "goal"):
            raise WorldFormatError(source, lineno, f"unknown keyword {tokens[0]!r}; a query file has "
                                   "only 'start x y z' and 'goal x y z' lines")
        if key in found:
            raise WorldFormatError(source, lineno, f"a second '{key}' line (the first is on line {found[key][1]}); "
                                   "keep one")
        found[key] = (_numbers(tokens, 3, source, lineno), lineno)
    for key in ("start", "goal"):
        if key not in found:
            raise WorldFormatError(source, None, f"no '{key} x y z' line; add one")
    return Query(found["start"][0], found["goal"][0])


def _decode(raw: bytes, source: str) -> str:
    if not raw.strip():
        raise WorldFormatError(source, None, "the file is empty; a world needs at least a 'boundary' line")
    if b"\x00" in raw:
        raise WorldFormatError(source, None, "looks like a binary file, not a text or JSON world")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise WorldFormatError(source, None, f"is not UTF-8 text (byte {e.start}); save it as plain text") from None


def _lines(text: str):
    for lineno, line in enumerate(text.splitlines(), start=1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        tokens = [t for t in _SEPARATORS.split(line) if t]
        if tokens and tokens[0].endswith(":"):
            tokens[0] = tokens[0][:-1]
        if tokens:
            yield lineno, tokens


def _number(token: str, source: str, lineno: int | None, what: str) -> float:
    try:
        v = float(token)
    except ValueError:
        raise WorldFormatError(source, lineno, f"{what}: {token!r} is not a number") from None
    if not math.isfinite(v):
        raise WorldFormatError(source, lineno, f"{what}: {token!r} is not a finite number; use a real value")
    if abs(v) > MAX_COORDINATE:
        raise WorldFormatError(source, lineno, f"{what}: {token} is beyond +-{MAX_COORDINATE:g} m, where float64 no "
                               "longer resolves the 1e-9 m the exact checks need; move the world to a local frame")
    return v


def _numbers(tokens: list[str], n: int, source: str, lineno: int) -> np.ndarray:
    if len(tokens) - 1 != n:
        raise WorldFormatError(source, lineno, f"'{tokens[0]}' takes {n} numbers, found {len(tokens) - 1}")
    return np.array([_number(t, source, lineno, f"'{tokens[0]}' value {i + 1}") for i, t in
                     enumerate(tokens[1:])])


def _check_box(lo, hi, source: str, lineno: int | None, what: str) -> None:
    for k, axis in enumerate("xyz"):
        if lo[k] > hi[k]:
            raise WorldFormatError(source, lineno, f"{what} has {axis}min {lo[k]:g} > {axis}max {hi[k]:g}; "
                                   "swap them")
        if lo[k] == hi[k]:
            raise WorldFormatError(source, lineno, f"{what} has zero size along {axis} ({axis}min = {axis}max "
                                   f"= {lo[k]:g}); give it a thickness")


def _finish(source, bounds, blocks, query) -> World:
    lo_b, hi_b = bounds
    lo = np.array([b[0] for b in blocks]).reshape(-1, 3)
    hi = np.array([b[1] for b in blocks]).reshape(-1, 3)
    colors = np.array([b[2] for b in blocks]).reshape(-1, 3)
    warnings = []
    if len(blocks) > 1:  # a block listed again with the same corners is one obstacle: kept once (the first)
        _, first = np.unique(np.hstack([lo, hi]), axis=0, return_index=True)
        if len(first) < len(blocks):
            keep = np.sort(first)
            warnings.append(f"{source}: {len(blocks) - len(keep)} blocks repeat an earlier block exactly (the same "
                            f"corners); each kept once ({len(keep)} blocks)")
            blocks, lo, hi, colors = [blocks[i] for i in keep], lo[keep], hi[keep], colors[keep]
    for i, b in enumerate(blocks):
        if np.any(b[0] < lo_b) or np.any(b[1] > hi_b):
            where = f"line {b[3]}" if b[3] is not None else f"block {i}"
            warnings.append(f"{source}: {where}: block sticks out of the boundary (kept; clip with --clip)")
    return World(lo_b, hi_b, lo, hi, colors, source, query, tuple(warnings))


def parse_text_world(text: str, source: str = "<text>") -> World:
    """Parse the course's text world format (see module docstring)."""
    bounds = None
    bounds_line = None
    blocks = []
    start = goal = None
    seen: dict[str, int] = {}
    for lineno, tokens in _lines(text):
        key = tokens[0].lower()
        if key == "boundary":
            if bounds is not None:
                raise WorldFormatError(source, lineno, f"a second 'boundary' (the first is on line "
                                       f"{bounds_line}); keep one")
            v = _numbers(tokens, 6, source, lineno)
            _check_box(v[:3], v[3:], source, lineno, "the boundary")
            bounds, bounds_line = (v[:3], v[3:]), lineno
        elif key == "block":
            if len(tokens) - 1 not in (6, 9):
                raise WorldFormatError(source, lineno, "'block' takes 6 numbers (xmin ymin zmin xmax ymax zmax) "
                                       f"and optionally r g b in 0..255; found {len(tokens) - 1}")
            v = np.array([_number(t, source, lineno, f"'block' value {i + 1}") for i, t in
                          enumerate(tokens[1:])])
            _check_box(v[:3], v[3:6], source, lineno, "the block")
            if len(v) == 9:
                if np.any(v[6:] < 0) or np.any(v[6:] > 255):
                    raise WorldFormatError(source, lineno, f"colour {v[6]:g} {v[7]:g} {v[8]:g} is outside "
                                           "0..255")
                color = v[6:] / 255.0
            else:
                color = np.array(DEFAULT_COLOR)
            blocks.append((v[:3], v[3:6], color, lineno))
        elif key in ("start", "goal"):
            if key in seen:  # the last one won, silently
                raise WorldFormatError(source, lineno, f"a second '{key}' line (the first is on line {seen[key]}); "
                                       f"keep one (or give --start/--goal)")
            seen[key] = lineno
            if key == "start":
                start = _numbers(tokens, 3, source, lineno)
            else:
                goal = _numbers(tokens, 3, source, lineno)
        else:
            raise WorldFormatError(source, lineno, f"unknown keyword {tokens[0]!r}; expected 'boundary', "
                                   "'block', 'start' or 'goal'")
    if bounds is None:
        raise WorldFormatError(source, None, "no 'boundary xmin ymin zmin xmax ymax zmax' line; add one")
    if (start is None) != (goal is None):
        raise WorldFormatError(source, None, "has a 'start' line but no 'goal' line (or the reverse); "
                               "give both or neither")
    query = Query(start, goal) if start is not None else None
    return _finish(source, bounds, blocks, query)


def _json_extents(value, source: str, what: str) -> tuple[np.ndarray, np.ndarray]:
    if not isinstance(value, list) or len(value) != 6:
        raise WorldFormatError(source, None, f"{what} must be a list of 6 numbers [xmin, xmax, ymin, ymax, "
                               f"zmin, zmax], got {json.dumps(value)[:60]}")
    v = np.array([_json_number(x, source, what) for x in value])
    lo, hi = v[0::2], v[1::2]
    _check_box(lo, hi, source, None, what)
    return lo, hi


def _json_number(x, source: str, what: str) -> float:
    try:
        ok = not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x) and abs(x) <= MAX_COORDINATE
    except OverflowError:  # an integer too large for a float
        ok = False
    if not ok:
        shown = json.dumps(x)[:40] if not isinstance(x, int) else f"{str(x)[:20]}... ({len(str(x))} digits)"
        raise WorldFormatError(source, None, f"{what}: {shown} is not a finite number within +-{MAX_COORDINATE:g} m")
    return float(x)


def _json_point(value, source: str, what: str) -> np.ndarray:
    if not isinstance(value, list) or len(value) != 3:
        raise WorldFormatError(source, None, f"{what} must be a list [x, y, z]")
    return np.array([_json_number(x, source, what) for x in value])


def parse_json_world(text: str, source: str = "<json>") -> World:
    """Parse a rotorpy / flightsim JSON world (interleaved extents, colours 0..1)."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise WorldFormatError(source, e.lineno, f"invalid JSON: {e.msg} (column {e.colno})") from None
    except RecursionError:
        raise WorldFormatError(source, None, "invalid JSON: nested too deeply for a world file") from None
    except ValueError as e:  # e.g. an integer literal longer than Python converts
        raise WorldFormatError(source, None, f"invalid JSON: {e}") from None
    if not isinstance(data, dict):
        raise WorldFormatError(source, None, "the top level must be an object with 'bounds' and 'blocks'")
    unknown = set(data) - {"bounds", "blocks"} - _JSON_OPTIONAL_KEYS
    if unknown:
        raise WorldFormatError(source, None, f"unknown key(s) {sorted(unknown)}; expected 'bounds', 'blocks' "
                               f"and optionally {sorted(_JSON_OPTIONAL_KEYS)}")
    if "bounds" not in data:
        raise WorldFormatError(source, None, "missing key 'bounds' ({\"extents\": [xmin, xmax, ...]})")
    if not isinstance(data["bounds"], dict) or "extents" not in data["bounds"]:
        raise WorldFormatError(source, None, "'bounds' must be an object with key 'extents'")
    extra = set(data["bounds"]) - {"extents"}
    if extra:
        raise WorldFormatError(source, None, f"bounds: unknown key(s) {sorted(extra)}; a bounds object has only "
                                             "'extents'")
    bounds = _json_extents(data["bounds"]["extents"], source, "bounds.extents")
    blocks_in = data.get("blocks", [])
    if not isinstance(blocks_in, list):
        raise WorldFormatError(source, None, "'blocks' must be a list of objects with 'extents'")
    blocks = []
    for i, b in enumerate(blocks_in):
        if not isinstance(b, dict) or "extents" not in b:
            raise WorldFormatError(source, None, f"blocks[{i}] must be an object with key 'extents'")
        extra = set(b) - {"extents", "color"}
        if extra:
            import difflib

            near = [difflib.get_close_matches(k, ["extents", "color"], n=1, cutoff=0.6) for k in sorted(extra)]
            hint = "".join(f"; did you mean {m[0]!r} for {k!r}?" for k, m in zip(sorted(extra), near, strict=True)
                           if m)
            raise WorldFormatError(source, None, f"blocks[{i}]: unknown key(s) {sorted(extra)}{hint} (a block has "
                                                 "'extents' and optionally 'color')")
        lo, hi = _json_extents(b["extents"], source, f"blocks[{i}].extents")
        color = b.get("color", list(DEFAULT_COLOR))
        if not isinstance(color, list) or len(color) != 3:
            raise WorldFormatError(source, None, f"blocks[{i}].color must be [r, g, b] in 0..1")
        c = np.array([_json_number(x, source, f"blocks[{i}].color") for x in color])
        if np.any(c < 0) or np.any(c > 1):
            raise WorldFormatError(source, None, f"blocks[{i}].color {color} is outside 0..1")
        blocks.append((lo, hi, c, None))
    query = None
    if ("start" in data) != ("goal" in data):
        raise WorldFormatError(source, None, "has 'start' but no 'goal' (or the reverse); give both or neither")
    if "start" in data:
        query = Query(_json_point(data["start"], source, "start"), _json_point(data["goal"], source, "goal"))
    return _finish(source, bounds, blocks, query)


def _fmt(v: float) -> str:
    return repr(float(v))


def world_to_text(world: World) -> str:
    """The world in the text format, with numbers written so that reading them back is exact."""
    out = [f"# {Path(world.source).name}", "",
           "boundary " + " ".join(_fmt(v) for v in (*world.bounds_lo, *world.bounds_hi))]
    if world.query is not None:
        out.append("start " + " ".join(_fmt(v) for v in world.query.start))
        out.append("goal " + " ".join(_fmt(v) for v in world.query.goal))
    for lo, hi, c in zip(world.lo, world.hi, world.colors, strict=True):
        out.append("block " + " ".join(_fmt(v) for v in (*lo, *hi)) + " " + " ".join(_fmt(v) for v in
                                                                                    _to_255(c)))
    return "\n".join(out) + "\n"


def _to_255(c: np.ndarray) -> np.ndarray:
    """Colour 0..1 -> 0..255, picking among the doubles nearest to 255 c one that divides back to exactly c
    (one exists for every colour seen in practice; otherwise the nearest, 1 ulp off)."""
    out = []
    for v in c:
        w = float(v) * 255.0
        cand = w
        for _ in range(8):
            if cand / 255.0 == v:
                w = cand
                break
            cand = float(np.nextafter(cand, np.inf if cand / 255.0 < v else -np.inf))
        out.append(w)
    return np.array(out)


def world_to_json(world: World) -> str:
    """The world in the rotorpy / flightsim JSON format (interleaved extents, colours 0..1)."""

    def ext(lo, hi):
        return [float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]), float(lo[2]), float(hi[2])]

    data: dict = {"bounds": {"extents": ext(world.bounds_lo, world.bounds_hi)}}
    if world.query is not None:
        data["start"] = [float(v) for v in world.query.start]
        data["goal"] = [float(v) for v in world.query.goal]
    data["blocks"] = [{"extents": ext(lo, hi), "color": [float(v) for v in c]}
                      for lo, hi, c in zip(world.lo, world.hi, world.colors, strict=True)]
    lines = ["{", f'    "bounds": {json.dumps(data["bounds"])},']
    for key in ("start", "goal"):
        if key in data:
            lines.append(f'    "{key}": {json.dumps(data[key])},')
    blocks = [f"        {json.dumps(b)}" for b in data["blocks"]]
    lines.append('    "blocks": [' + ("\n" + ",\n".join(blocks) + "\n    ]" if blocks else "]"))
    lines.append("}")
    return "\n".join(lines) + "\n"


def save_world(world: World, path: str | Path) -> None:
    """Write a world, in JSON when the path ends in .json, else in the text format."""
    import os
    import stat

    check_arg(world, World, "save_world(world)", "load_world('maps/map1.txt')")
    check_arg(path, (str, os.PathLike), "save_world(path)", "'out/world.json'")
    path = Path(path)
    if path.suffix.lower() not in (".txt", ".json"):  # .yaml got the text format under a name that says YAML
        raise ConfigError(f"{path}: the extension picks the format: .txt (the course text format) or .json "
                          f"(flightsim), not {path.suffix or 'none'!r}")
    if path.exists() and not stat.S_ISREG(os.stat(path).st_mode):  # never replace a device, FIFO or directory
        raise QuadplanError(f"{path}: exists and is not a regular file; give another file name")
    text = world_to_json(world) if path.suffix.lower() == ".json" else world_to_text(world)
    tmp = path.with_name(f".{path.name}.partial")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)  # a complete file or the old one, never half of the new
    except OSError as e:
        tmp.unlink(missing_ok=True)
        raise QuadplanError(f"{path}: cannot be written ({e.strerror}); nothing was changed") from None
