"""Flight controllers by name: one module each (`px4_pid`, `se3`) with its own gains type, loops and compiled
kernels, registered here once with the same contract (Controller). Gains come from TOML files (presets/ or a
path) read by the controller's own parser; a gains file declares the vehicles it was tuned for.

    c = controller("se3")                  # Controller: name, loops, gains type, default gains per vehicle
    g = load_gains("se3-tello", "se3")     # SE3Gains (px4-pid: PX4Gains); g.packed() is what the loop reads
    check_gains(g, vehicle)                # refused when the file says it was tuned for other vehicles
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Union

from ...errors import ConfigError, FlightError
from ..vehicle import _read_toml, preset_path
from . import px4_pid, se3
from .common import N_STATE, mix
from .px4_pid import PX4Gains, px4_attitude, px4_outer, px4_rate
from .se3 import SE3Gains, se3_control

Gains = Union[PX4Gains, SE3Gains]  # noqa: UP007 (a runtime alias, also for isinstance)


@dataclass(frozen=True)
class Controller:
    """One interchangeable controller: its name, loops ([rates] keys, outer to inner), gains type, the
    tables of its gains file and their parser, the default gains preset per vehicle, and `code`, the branch of
    simulate's compiled loop that runs it."""

    name: str
    loops: tuple[str, ...]
    gains_type: type
    sections: tuple[str, ...]
    parse: Callable
    default_gains: dict[str, str]
    code: int


REGISTRY = {
    px4_pid.NAME: Controller(px4_pid.NAME, px4_pid.LOOPS, PX4Gains, px4_pid.SECTIONS, px4_pid.parse,
                             px4_pid.DEFAULT_GAINS, 0),
    se3.NAME: Controller(se3.NAME, se3.LOOPS, SE3Gains, se3.SECTIONS, se3.parse, se3.DEFAULT_GAINS, 1),
}
CONTROLLERS = tuple(REGISTRY)
LOOPS = {name: c.loops for name, c in REGISTRY.items()}
DEFAULT_GAINS = {(name, veh): g for name, c in REGISTRY.items() for veh, g in c.default_gains.items()}


def controller(name: str) -> Controller:
    """The registered controller of that name."""
    try:
        return REGISTRY[name]
    except KeyError:
        raise FlightError(f"unknown controller {name!r}; known controllers: {', '.join(CONTROLLERS)}") from None


def load_gains(name_or_path: str, controller_name: str = "px4-pid") -> Gains:
    """Read a gains preset or file with the controller's own parser: every table and key it does not read, a
    missing gain, a non-numeric or non-finite value and a rate out of order is refused, naming the file."""
    c = controller(controller_name)
    path = preset_path(name_or_path, "gains")
    d = _read_toml(path)
    for other in REGISTRY.values():  # another controller's file: say so, before its keys are found wrong
        theirs = [s for s in other.sections if s in d and s not in c.sections]
        if other is not c and theirs and not any(s in d for s in c.sections):
            raise ConfigError(f"{path}: {', '.join(theirs)}: not read by {c.name}, whose gains file has "
                              f"{', '.join(f'[{s}]' for s in c.sections)}; it is a {other.name} gains file "
                              f"(fly it with --controller {other.name})")
    return c.parse(d, path)


def check_gains(gains: Gains, controller_name: str, vehicle_name: str) -> None:
    """Gains must be the controller's type, and tuned for the vehicle when the file names vehicles."""
    c = controller(controller_name)
    if not isinstance(gains, c.gains_type):
        raise FlightError(f"gains {gains.name} are {gains.controller} gains; {c.name} takes "
                          f"{c.gains_type.__name__} (a gains file with {', '.join(f'[{s}]' for s in c.sections)})")
    if gains.vehicles and vehicle_name not in gains.vehicles:
        raise FlightError(f"gains {gains.name} were tuned for {', '.join(gains.vehicles)}, not {vehicle_name}; fly "
                          f"{' or '.join(gains.vehicles)}, or give gains for {vehicle_name} (a gains file without "
                          "`vehicle` applies to any)")


def loop_divisors(g: Gains, dt: float) -> tuple[int, int, int]:
    """Steps of dt between runs of the position, attitude and rate loops; every rate must be 1/(k dt) for a
    whole k >= 1 (a rate the step cannot honour is refused, not rounded)."""
    out = []
    for name, rate in (("position", g.rate_position), ("attitude", g.rate_attitude), ("rate", g.rate_rate)):
        k = 1.0 / (rate * dt)
        if round(k) < 1 or abs(k - round(k)) > 1e-6 * k:
            raise FlightError(f"gains {g.name}: the {name} loop at {rate:g} Hz is not the simulation rate "
                              f"{1 / dt:g} Hz divided by a whole number; change [rates] {name} or --dt")
        out.append(int(round(k)))
    return out[0], out[1], out[2]


__all__ = ["CONTROLLERS", "DEFAULT_GAINS", "LOOPS", "N_STATE", "REGISTRY", "Controller", "Gains", "PX4Gains",
           "SE3Gains", "check_gains", "controller", "load_gains", "loop_divisors", "mix", "px4_attitude",
           "px4_outer", "px4_rate", "se3_control"]
