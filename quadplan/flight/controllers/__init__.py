"""Flight controllers by name: one record each (Controller), made by `register_controller(name, step,
gains_schema)`: a step function the compiled loop calls at every simulation step (numba compiles it to
STEP_SIGNATURE) and the schema of its gains file. `px4_pid` and `se3` are two such modules; a controller from
outside the package is one module and one registration call, nothing else in the package names it. Gains come
from TOML files (presets/ or a path) read by the controller's parser (a schema's: SchemaGains); a gains file
declares the vehicles it was tuned for.

    c = controller("se3")                  # Controller: name, loops, gains type, default gains per vehicle
    g = load_gains("se3-tello", "se3")     # SE3Gains (px4-pid: PX4Gains); g.packed() is what the step reads
    check_gains(g, "se3", vehicle)         # refused when the file says it was tuned for other vehicles
"""

from __future__ import annotations

import dataclasses
import difflib
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any, Union

import numpy as np

from ... import _kernel_cache
from ...errors import ConfigError, FlightError
from ...plugins import NAME_PATTERN, load_plugins, registered_from
from ...schema import Validated, load
from ..vehicle import _read_toml, preset_path
from . import px4_pid, se3
from .common import N_STATE, mix
from .px4_pid import PX4Gains, px4_attitude, px4_outer, px4_rate
from .schema import PX4File, SE3File, _Header
from .se3 import SE3Gains, se3_control

# step(k, x (17,), ref (9,: p v a), G (packed gains), C (N_STATE controller state: thrust at common.C_T, torques
# at C_TAU), P (packed vehicle), dt (s), div (int64: steps of dt between runs of each loop, outer to inner),
# R (3, 3 scratch), qd (4, scratch)) -> None: writes C, which the mixer then reads. In numba's signature syntax:
# numba is imported only when a step is compiled
STEP_SIGNATURE = ("void(int64, float64[::1], float64[::1], float64[::1], float64[::1], float64[::1], float64, "
                  "int64[::1], float64[:, ::1], float64[::1])")


@dataclass(frozen=True)
class SchemaGains:
    """Gains read through a registered controller's gains schema: the loaded table, values (its numbers in
    field order, what the step reads as G), rates (Hz by loop), the vehicles it was tuned for."""

    name: str
    controller: str
    table: Any
    values: tuple[float, ...]
    rates: dict
    vehicles: tuple[str, ...] = ()

    def packed(self) -> np.ndarray:
        """The array the step reads (G)."""
        return np.array(self.values, dtype=float)


Gains = Union[PX4Gains, SE3Gains, SchemaGains]  # noqa: UP007 (a runtime alias, also for isinstance)


@dataclass(frozen=True)
class Controller:
    """One interchangeable controller: its name; step (a numba-compilable function of STEP_SIGNATURE, plain or
    @njit); gains_schema (the Validated dataclass of its gains file); loops ([rates] keys, outer to inner);
    sections (the gains file's tables); parse(d, path) -> its gains (gains_type); default_gains (preset per
    vehicle); summary; module, file: where it was registered from (a sweep's workers import it)."""

    name: str
    step: Callable
    gains_schema: type
    loops: tuple[str, ...]
    sections: tuple[str, ...]
    parse: Callable
    gains_type: type
    default_gains: dict[str, str]
    summary: str = ""
    module: str = ""
    file: str = ""

    def kernel(self):
        """The compiled step (a numba cfunc of STEP_SIGNATURE, cached by content: _kernel_cache)."""
        return compiled_step(self.step)


@cache
def compiled_step(step: Callable):
    """step compiled to STEP_SIGNATURE (its Python function when an @njit dispatcher is given), cached on disk
    by the content of its file and quadplan's kernel sources (_kernel_cache serves it even from outside the
    package: the compiled loop calls it through a pointer, so an edit of it never flies stale code)."""
    import numba

    py_func = getattr(step, "py_func", step)
    py_func._quadplan_kernel = True  # noqa: SLF001  (the cache locator serves it: _kernel_cache)
    _kernel_cache.register()
    return numba.cfunc(STEP_SIGNATURE, cache=True)(py_func)


def _schema_sections(schema: type) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(schema) if f.name not in ("name", "vehicle", "vehicles"))


def _schema_loops(schema: type) -> tuple[str, ...]:
    rates = next((f for f in dataclasses.fields(schema) if f.name == "rates"), None)
    if rates is None:
        return ()
    kind = rates.default if rates.default is not dataclasses.MISSING else None
    kind = type(kind) if kind is not None else rates.type
    return tuple(f.name for f in dataclasses.fields(kind)) if dataclasses.is_dataclass(kind) else ()


def _numbers(value, where: str) -> list[float]:
    """A loaded table's numbers in field order (nested tables and tuples flattened)."""
    if isinstance(value, bool | int | float):
        return [float(value)]
    if isinstance(value, tuple):
        return [v for x in value for v in _numbers(x, where)]
    if dataclasses.is_dataclass(value):
        return [v for f in dataclasses.fields(value) for v in _numbers(getattr(value, f.name), f"{where}.{f.name}")]
    if value is None:
        return []
    raise ConfigError(f"{where}: {value!r} is not a number (a controller's step reads numbers only)")


def _schema_parser(name: str, schema: type) -> Callable:
    def parse(d: dict, path: Path) -> SchemaGains:
        head = load(_Header, {k: d[k] for k in ("name", "vehicle", "vehicles") if k in d}, str(path))
        table = load(schema, {k: v for k, v in d.items() if k not in ("name", "vehicle", "vehicles")}, str(path))
        rates = getattr(table, "rates", None)
        hz = {f.name: float(getattr(rates, f.name)) for f in dataclasses.fields(rates)} if rates is not None else {}
        values = [v for f in dataclasses.fields(table) if f.name != "rates"
                  for v in _numbers(getattr(table, f.name), f"{path}: {f.name}")]
        return SchemaGains(head.name or path.stem, name, table, tuple(values), hz, head.tuned_for)

    return parse


def _builtin() -> dict[str, Controller]:
    return {
        px4_pid.NAME: Controller(px4_pid.NAME, px4_pid.step, PX4File, px4_pid.LOOPS, px4_pid.SECTIONS,
                                 px4_pid.parse, PX4Gains, px4_pid.DEFAULT_GAINS,
                                 "the founding report's PX4-style cascade", px4_pid.__name__, px4_pid.__file__),
        se3.NAME: Controller(se3.NAME, se3.step, SE3File, se3.LOOPS, se3.SECTIONS, se3.parse, SE3Gains,
                             se3.DEFAULT_GAINS, "Lee, Leok and McClamroch's geometric controller", se3.__name__,
                             se3.__file__),
    }


REGISTRY: dict[str, Controller] = _builtin()
_BUILTIN = frozenset(REGISTRY)


def register_controller(name: str, step: Callable, gains_schema: type, *, default_gains: dict | None = None,
                        summary: str = "", replace: bool = False) -> Controller:
    """Add a controller: step, a function of STEP_SIGNATURE (plain or @njit) the compiled loop calls at every
    simulation step, compiled now (a step that does not compile is refused here, in one line); gains_schema, a
    quadplan.schema.Validated dataclass whose tables are its gains file's (an optional `rates` table of loop
    rates in Hz, outer to inner, gives its loops; the step reads the other numbers, in field order, as G);
    default_gains: a gains preset or file per vehicle name. replace: allow a name registered already from
    outside (built-in ones stay). It is then flown by fly(), listed by `quadplan controllers`, taken by
    --controller, scenario files and sweeps."""
    if not isinstance(name, str) or not re.fullmatch(NAME_PATTERN, name):
        raise ConfigError(f"controller name {name!r}: letters, digits and _ . + - only, starting with a letter")
    if name in _BUILTIN or (name in REGISTRY and not replace):
        raise ConfigError(f"a controller named {name!r} is registered already" +
                          ("" if name in _BUILTIN else " (replace=True to replace it)"))
    if not callable(step):
        raise ConfigError(f"controller {name}: step must be a function of STEP_SIGNATURE, got {type(step).__name__}")
    if not (isinstance(gains_schema, type) and dataclasses.is_dataclass(gains_schema)
            and issubclass(gains_schema, Validated)):
        raise ConfigError(f"controller {name}: gains_schema must be a quadplan.schema.Validated dataclass (the "
                          f"gains file's tables), got {gains_schema!r}")
    defaults = dict(default_gains or {})
    if not all(isinstance(k, str) and isinstance(v, str) for k, v in defaults.items()):
        raise ConfigError(f"controller {name}: default_gains maps vehicle names to gains presets or files "
                          f"(text), got {defaults!r}")
    try:
        compiled_step(step)
    except Exception as e:  # noqa: BLE001  (numba's typing errors are many kinds; one line, the first of them)
        first = next((ln for ln in str(e).splitlines() if ln.strip()), type(e).__name__)
        raise ConfigError(f"controller {name}: its step does not compile as step(k, x, ref, G, C, P, dt, div, R, "
                          f"qd) (controllers.STEP_SIGNATURE): {first}") from None
    where = registered_from(sys._getframe(1))
    c = Controller(name, step, gains_schema, _schema_loops(gains_schema), _schema_sections(gains_schema),
                   _schema_parser(name, gains_schema), SchemaGains, defaults, summary, where["module"],
                   where["file"])
    REGISTRY[name] = c
    return c


def unregister_controller(name: str) -> None:
    """Remove a controller added by register_controller (the built-in ones stay)."""
    if name in _BUILTIN:
        raise ConfigError(f"{name} is built in and cannot be removed")
    REGISTRY.pop(name, None)


def controller_names() -> tuple[str, ...]:
    """Every registered controller (the plugins' included)."""
    load_plugins()
    return tuple(REGISTRY)


def resolve_controller(name) -> str:
    """A controller's registered name (the settings' parser: an unknown one lists the known)."""
    if isinstance(name, str) and name in controller_names():
        return name
    close = difflib.get_close_matches(str(name), controller_names(), n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    raise ConfigError(f"unknown controller {name!r}{hint}; known controllers: {', '.join(controller_names())}")


def default_gains(controller_name: str, vehicle_name: str) -> str | None:
    """The gains preset a controller flies a vehicle with by default (None: there is none)."""
    return controller(controller_name).default_gains.get(vehicle_name)


def controller(name: str) -> Controller:
    """The registered controller of that name."""
    try:
        return REGISTRY[name]
    except KeyError:
        load_plugins()
        if name in REGISTRY:
            return REGISTRY[name]
        raise FlightError(f"unknown controller {name!r}; known controllers: {', '.join(REGISTRY)}") from None


def load_gains(name_or_path: str, controller_name: str = "px4-pid") -> Gains:
    """Read a gains preset or file with the controller's own parser: every table and key it does not read, a
    missing gain, a non-numeric or non-finite value and a rate out of order is refused, naming the file."""
    c = controller(controller_name)
    path = preset_path(name_or_path, "gains")
    d = _read_toml(path)
    for other in REGISTRY.values():  # another controller's file: say so, before its keys are found wrong
        theirs = [s for s in other.sections if s in d and s not in c.sections and s != "rates"]
        if other is not c and theirs and not any(s in d for s in c.sections if s != "rates"):
            raise ConfigError(f"{path}: {', '.join(theirs)}: not read by {c.name}, whose gains file has "
                              f"{', '.join(f'[{s}]' for s in c.sections)}; it is a {other.name} gains file "
                              f"(fly it with --controller {other.name})")
    return c.parse(d, path)


def check_gains(gains: Gains, controller_name: str, vehicle_name: str) -> None:
    """Gains must be the controller's type, and tuned for the vehicle when the file names vehicles."""
    c = controller(controller_name)
    if not isinstance(gains, c.gains_type) or gains.controller != c.name:
        raise FlightError(f"gains {gains.name} are {gains.controller} gains; {c.name} takes "
                          f"{c.gains_type.__name__} (a gains file with {', '.join(f'[{s}]' for s in c.sections)})")
    if gains.vehicles and vehicle_name not in gains.vehicles:
        raise FlightError(f"gains {gains.name} were tuned for {', '.join(gains.vehicles)}, not {vehicle_name}; fly "
                          f"{' or '.join(gains.vehicles)}, or give gains for {vehicle_name} (a gains file without "
                          "`vehicle` applies to any)")


def loop_divisors(g: Gains, dt: float) -> tuple[int, ...]:
    """Steps of dt between runs of each of the controller's loops (g.rates, outer to inner; a controller without
    rates runs at every step); every rate must be 1/(k dt) for a whole k >= 1 (a rate the step cannot honour is
    refused, not rounded)."""
    out = []
    for name, rate in g.rates.items():
        k = 1.0 / (rate * dt)
        if round(k) < 1 or abs(k - round(k)) > 1e-6 * k:
            raise FlightError(f"gains {g.name}: the {name} loop at {rate:g} Hz is not the simulation rate "
                              f"{1 / dt:g} Hz divided by a whole number; change [rates] {name} or --dt")
        out.append(int(round(k)))
    return tuple(out) or (1,)


__all__ = ["N_STATE", "REGISTRY", "STEP_SIGNATURE", "Controller", "Gains", "PX4Gains", "SE3Gains", "SchemaGains",
           "check_gains", "compiled_step", "controller", "controller_names", "default_gains", "load_gains",
           "loop_divisors", "mix", "px4_attitude", "px4_outer", "px4_rate", "register_controller",
           "resolve_controller", "se3_control", "unregister_controller"]
