"""What a stored run's configuration is, derived from the settings records it ran with.

A report row is a whole variant: two stored runs share a row only when every setting is equal. A planning run's
variant is its planner configuration and its `[grid]` point; a trajectory's adds the complete
TrajectorySettings it was optimised with (stored as JSON, `schema.dump` of the dataclass, so a new setting is
part of the variant without being listed anywhere); a flight's adds the complete FlightSettings. A variant is a
flat mapping of dotted TOML keys (`trajectory.qp.degree`) to values; its key is that mapping as canonical JSON,
and its label names the keys in which the variants of a table differ.
"""

from __future__ import annotations

import json
from dataclasses import field, fields, make_dataclass

from ..schema import nested, records
from ..trajectory.optimise import TrajectorySettings


def flatten(d: dict, prefix: str = "") -> dict:
    """A nested mapping as {dotted key: value} (lists and scalars are leaves)."""
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def nest(flat: dict) -> dict:
    """{dotted key: value} back as a nested mapping (the inverse of flatten)."""
    out: dict = {}
    for key, v in flat.items():
        *path, last = key.split(".")
        node = out
        for p in path:
            node = node.setdefault(p, {})
        node[last] = v
    return out


def grid_label(settings_json: str, section: str | None = None) -> str:
    """'key=value,...' of a grid point (JSON of a partial Scenario or section), for labels and reports."""
    flat = flatten(json.loads(settings_json)) if settings_json else {}
    return ",".join(f"{k}={v}" for k, v in sorted(flat.items()))


def _trajectory_records() -> tuple:
    return records(TrajectorySettings)


def variant_records() -> tuple:
    """The trajectory settings records with a list axis of their own in a sweep's [trajectory] table (orders,
    minimize, ...): the fields of TrajVariant, named by their database columns."""
    return tuple(r for r in _trajectory_records() if r.own_axis and r.sweep_list and r.sweep.startswith("[trajectory]"))


def variant_scalars() -> tuple:
    """The trajectory settings records a sweep's [trajectory] table sets once for the whole sweep (vmax, amax)."""
    return tuple(r for r in _trajectory_records() if r.own_axis and not r.sweep_list
                 and r.sweep.startswith("[trajectory]"))


def flight_axis_records() -> tuple:
    """The flight settings records with an axis of their own in a sweep's [flight] table (vehicles, controllers)."""
    from ..flight import FlightSettings  # the flight stage's modules only when a sweep flies

    return tuple(r for r in records(FlightSettings) if r.own_axis and r.sweep.startswith("[flight]"))


def axis_name(rec) -> str:
    """A record's key in its sweep table: '[trajectory] orders' -> 'orders'."""
    return rec.sweep.split("] ", 1)[1]


class _Variant:
    """TrajVariant's behaviour (its fields are generated from the settings records)."""

    def label(self) -> str:
        """Short name: each own-axis setting that is set, in its record's label format, then the [grid] keys."""
        parts = [r.label.format(getattr(self, r.column)) for r in variant_records()
                 if getattr(self, r.column) is not None]
        g = f" {grid_label(self.settings, 'trajectory')}" if self.settings else ""
        return " ".join(parts) + g


def _variant_class():
    spec = [(r.column, object, field(default=r.default)) for r in variant_records()]
    spec.append(("settings", str, field(default="")))  # a [grid] point's trajectory keys, as JSON
    cls = make_dataclass("TrajVariant", spec, bases=(_Variant,), frozen=True)
    cls.__module__ = __name__
    cls.__doc__ = ("One trajectory configuration of a sweep's grid: a value per trajectory setting with a [trajectory] "
                   "axis of its own (fields named by their columns: " + ", ".join(r.column for r in variant_records())
                   + ") and a [grid] point's trajectory keys (settings, JSON). Generated from the settings records.")
    return cls


TrajVariant = _variant_class()


def variant_settings(v: dict, vmax: float, amax: float) -> dict:
    """A trajectory variant of a sweep (TrajVariant as a dict) as TrajectorySettings keys, with the sweep's
    vmax and amax: the inverse of TrajVariant, from the same records (a value left None is the setting's
    default)."""
    out: dict = {}
    for r in variant_records():
        if v.get(r.column) is not None:
            nested(r, v[r.column], out)
    for r, value in zip(variant_scalars(), (vmax, amax), strict=True):
        nested(r, value, out)
    return out


def _loads(text) -> dict:
    return json.loads(text) if isinstance(text, str) and text else {}


def run_variant(planner: str, grid) -> dict:
    """A planning run's variant: its planner configuration and its [grid] point (a partial Scenario, JSON)."""
    return {"planner": planner, **flatten(_loads(grid))}


def trajectory_variant(run: dict, row: dict) -> dict:
    """A stored trajectory's variant: its run's, plus every trajectory setting it ran with (the stored
    TrajectorySettings; a row written before they were stored gives its TrajVariant columns instead)."""
    stored = _loads(row.get("stage_settings"))
    if stored:
        return {**run, **flatten({"trajectory": stored})}
    own = {f.name: row.get(f.name) for f in fields(TrajVariant) if f.name != "settings"}
    return {**run, **flatten({"trajectory": own}), **flatten({"trajectory": _loads(row.get("settings"))})}


def flight_variant(trajectory: dict, row: dict) -> dict:
    """A stored flight's variant: its trajectory's, plus every flight setting it ran with (the stored
    FlightSettings; an older row gives its vehicle, controller and [grid] keys)."""
    stored = _loads(row.get("stage_settings"))
    if not stored:
        stored = {"vehicle": row.get("vehicle"), "controller": row.get("controller"), **_loads(row.get("settings"))}
    return {**trajectory, **flatten({"flight": stored})}


def key(variant: dict) -> str:
    """A variant's identity: canonical JSON (equal iff every setting is equal)."""
    return json.dumps(variant, sort_keys=True, default=str)


def _norm(v):
    """A value as it is compared and printed (NaN from a DataFrame is None)."""
    if isinstance(v, float) and v != v:
        return None
    return v


def labels(variants: list[dict]) -> list[str]:
    """A label per variant: its planner configuration, then the settings in which the given variants differ
    (`key=value`); equal labels iff equal variants."""
    variants = [{k: _norm(v) for k, v in var.items()} for var in variants]
    keys = sorted({k for var in variants for k in var} - {"planner"})
    differ = [k for k in keys if len({json.dumps(var.get(k, "<unset>"), sort_keys=True, default=str)
                                      for var in variants}) > 1]
    out = []
    for var in variants:
        parts = [f"{k}={_show(var.get(k, '<unset>'))}" for k in differ]
        head = str(var.get("planner", "")) if "planner" in var else ""
        out.append((f"{head} [{', '.join(parts)}]" if head else ", ".join(parts)) if parts else (head or "default"))
    return out


def _show(v) -> str:
    if isinstance(v, float):
        return format(v, "g")
    if isinstance(v, str):
        return v
    return json.dumps(v, default=str)
