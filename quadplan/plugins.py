"""Plugins: modules from outside the package that register parts (planners: planning.registry.register_planner,
QP back ends: trajectory.solvers.register_backend, controllers: flight.controllers.register_controller), and what
every registry shares: a record's check, where a registration was made. Every process that asks a registry for
its names loads them once (the CLI, a notebook, each benchmark run's child), so a registered part is known
everywhere."""

from __future__ import annotations

import re
from dataclasses import fields

from .errors import ConfigError

NAME_PATTERN = r"[A-Za-z][A-Za-z0-9_.+-]*"  # a part's name: letters, digits and _ . + -, from a letter

PLUGINS_ENV = "QUADPLAN_PLUGINS"  # comma-separated modules imported once per process; each registers parts
ENTRY_POINTS = "quadplan.plugins"  # or an installed package's entry points in this group (a module each)
_LOADED: list[str] = []


def load_plugins() -> tuple[str, ...]:
    """Import the modules named in $QUADPLAN_PLUGINS and the `quadplan.plugins` entry points, once per process
    (every process asks: the CLI, a notebook, each benchmark run's child), so that a part registered from
    outside the package is known everywhere. A module that cannot be imported is a ConfigError naming it; a record
    a registry refuses (its ConfigError) is said in one line on stderr, and everything else stays usable."""
    import importlib
    import os
    import sys
    from importlib.metadata import entry_points

    if _LOADED:
        return tuple(_LOADED[1:])
    _LOADED.append("")  # loading (a plugin that asks for the registry does not load again)
    names = [n.strip() for n in os.environ.get(PLUGINS_ENV, "").split(",") if n.strip()]
    names += [ep.value for ep in entry_points(group=ENTRY_POINTS)]
    for name in names:
        try:
            importlib.import_module(name.partition(":")[0])
        except ConfigError as e:  # a record a registry refused: what it registered before stays
            print(f"quadplan: plugin {name!r}: {e} (refused; everything else is available)", file=sys.stderr)
        except Exception as e:  # noqa: BLE001  (any failure of a user's module is theirs to see, in one line)
            _LOADED.clear()  # asked again, it fails again (not silently with part of the plugins)
            raise ConfigError(f"plugin {name!r} (${PLUGINS_ENV} or entry point {ENTRY_POINTS}) failed to import: "
                              f"{type(e).__name__}: {e}") from None
        _LOADED.append(name)
    return tuple(_LOADED[1:])


def registered_from(frame) -> dict[str, str]:
    """Where a registration call was made: {'module': its module's name, 'file': its file ('' if none)}, from the
    caller's frame (a sweep's workers import that module to know the part: bench/child.py)."""
    g = frame.f_globals
    return {"module": str(g.get("__name__", "")), "file": str(g.get("__file__") or "")}


def check_record(record, kind: str) -> None:
    """Refuse a part's record whose fields are not of their declared types (bool, str, tuple of str), in one
    line naming the part and the field, and a name that is not letters, digits and _ . + - (from a letter)."""
    name = getattr(record, "name", None)
    if not isinstance(name, str) or not re.fullmatch(NAME_PATTERN, name):
        raise ConfigError(f"{kind} name {name!r}: letters, digits and _ . + - only, starting with a letter")
    for f in fields(record):
        v, t = getattr(record, f.name), f.type
        ok = (isinstance(v, bool) if t == "bool" else isinstance(v, str) if t == "str" else
              isinstance(v, tuple) and all(isinstance(x, str) for x in v) if t == "tuple[str, ...]" else True)
        if not ok:
            raise ConfigError(f"{kind} {name!r}: {f.name}={v!r} is not a {t}")


__all__ = ["ENTRY_POINTS", "NAME_PATTERN", "PLUGINS_ENV", "check_record", "load_plugins", "registered_from"]
