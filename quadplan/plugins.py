"""Plugins: modules from outside the package that register parts (planners: planning.registry.register_planner,
QP back ends: trajectory.solvers.register_backend). Every process that asks a registry for its names loads them
once (the CLI, a notebook, each benchmark run's child), so a registered part is known everywhere."""

from __future__ import annotations

from .errors import ConfigError

PLUGINS_ENV = "QUADPLAN_PLUGINS"  # comma-separated modules imported once per process; each registers parts
ENTRY_POINTS = "quadplan.plugins"  # or an installed package's entry points in this group (a module each)
_LOADED: list[str] = []


def load_plugins() -> tuple[str, ...]:
    """Import the modules named in $QUADPLAN_PLUGINS and the `quadplan.plugins` entry points, once per process
    (every process asks: the CLI, a notebook, each benchmark run's child), so that a part registered from
    outside the package is known everywhere. A module that cannot be imported is a ConfigError naming it."""
    import importlib
    import os
    from importlib.metadata import entry_points

    if _LOADED:
        return tuple(_LOADED[1:])
    _LOADED.append("")  # loading (a plugin that asks for the registry does not load again)
    names = [n.strip() for n in os.environ.get(PLUGINS_ENV, "").split(",") if n.strip()]
    names += [ep.value for ep in entry_points(group=ENTRY_POINTS)]
    for name in names:
        try:
            importlib.import_module(name.partition(":")[0])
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


__all__ = ["ENTRY_POINTS", "PLUGINS_ENV", "load_plugins", "registered_from"]
