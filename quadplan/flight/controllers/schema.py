"""The gains files' schema: each controller's file is a settings dataclass (quadplan.schema), so its keys,
ranges and defaults are written once, in the annotations below, and a bad file is one ConfigError naming the
file, the key and what is allowed. Physical bounds: gains >= 0 and at most 1e6 (a gain of 1e300 overflows the
loop), clips and rates > 0."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Literal

from annotated_types import Ge, Gt, Le, Lt

from ...errors import ConfigError
from ...schema import Parsed, Str, Strict, Validated, finite, no_extra

Gain = Annotated[float, Strict, finite, Ge(0), Le(1e6)]


def _three(value):
    """One number stands for all three axes."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        return (value, value, value)
    return value


Gain3 = Annotated[tuple[Gain, Gain, Gain], Parsed(_three)]
Hz = Annotated[float, Strict, finite, Gt(0), Le(100_000)]


@no_extra
@dataclass(frozen=True)
class _Header(Validated):
    """What every gains file may say besides its gains: a name, the vehicle(s) it was tuned for."""

    name: Str | None = None
    vehicle: Str | None = None
    vehicles: tuple[Str, ...] | None = None

    def __post_init__(self):
        super().__post_init__()
        if self.vehicle is not None and self.vehicles is not None:
            raise ConfigError("give `vehicle` or `vehicles`, not both")
        if self.vehicles is not None and (not self.vehicles or not all(self.vehicles)):
            raise ConfigError("vehicles: a non-empty list of vehicle names")

    @property
    def tuned_for(self) -> tuple[str, ...]:
        """The vehicles the file names (() = any)."""
        return (self.vehicle,) if self.vehicle else tuple(self.vehicles or ())


@no_extra
@dataclass(frozen=True)
class PX4Position(Validated):
    """[position]: PID from position error to a velocity set-point (1/s), clipped to out_max (m/s)."""

    kp: Gain3
    ki: Gain3
    kd: Gain3
    out_max: Annotated[float, Strict, finite, Gt(0), Le(1000)] = 10.0


@no_extra
@dataclass(frozen=True)
class PX4Velocity(Validated):
    """[velocity]: PID from velocity error to an acceleration set-point (1/s^2), clipped to out_max (m/s^2)."""

    kp: Gain3
    ki: Gain3
    kd: Gain3
    out_max: Annotated[float, Strict, finite, Gt(0), Le(1000)] = 5.0


@no_extra
@dataclass(frozen=True)
class PX4Attitude(Validated):
    """[attitude]: P from the attitude error to a rate set-point (1/s), clipped to max_rate (rad/s); the tilt
    limit tilt_max_deg (degrees, 0..90 exclusive)."""

    kp: Gain3
    max_rate: Annotated[float, Strict, finite, Gt(0), Le(100)] = 3.0
    tilt_max_deg: Annotated[float, Strict, finite, Gt(0), Lt(90)] = 45.0


@no_extra
@dataclass(frozen=True)
class PX4Rate(Validated):
    """[rate]: PID on the body-rate error; output 'normalized' torque (the course's) or 'acceleration'; clipped to
    max_act."""

    kp: Gain3
    ki: Gain3
    kd: Gain3
    max_act: Annotated[float, Strict, finite, Gt(0), Le(1e6)] = 1.0
    output: Literal["normalized", "acceleration"] = "normalized"


@no_extra
@dataclass(frozen=True)
class PX4Rates(Validated):
    """[rates] (Hz) of px4-pid's three loops, outer to inner."""

    position: Hz = 100.0
    attitude: Hz = 250.0
    rate: Hz = 1000.0

    def __post_init__(self):
        super().__post_init__()
        if not self.position <= self.attitude <= self.rate:
            raise ConfigError(f"[rates] position {self.position:g} <= attitude {self.attitude:g} <= rate "
                              f"{self.rate:g} Hz must hold (an outer loop cannot run faster than the one inside it)")


@no_extra
@dataclass(frozen=True)
class PX4File(_Header):
    """A px4-pid gains file: tables `[position]`, `[velocity]`, `[attitude]`, `[rate]`, optional `[rates]`."""

    position: PX4Position | None = None
    velocity: PX4Velocity | None = None
    attitude: PX4Attitude | None = None
    rate: PX4Rate | None = None
    rates: PX4Rates = PX4Rates()

    def __post_init__(self):
        super().__post_init__()
        missing = [s for s in ("position", "velocity", "attitude", "rate") if getattr(self, s) is None]
        if missing:
            raise ConfigError(f"missing section(s) {', '.join(f'[{s}]' for s in missing)} (px4-pid gains)")


@no_extra
@dataclass(frozen=True)
class SE3Table(Validated):
    """[se3]: kx (1/s^2) and kv (1/s) times the mass give the force, kr (1/s^2) and kw (1/s) times the inertia
    the moments."""

    kx: Gain3
    kv: Gain3
    kr: Gain3
    kw: Gain3


@no_extra
@dataclass(frozen=True)
class SE3Rates(Validated):
    """[rates] (Hz): se3 computes force and moments in one loop, at `position`."""

    position: Hz = 100.0


@no_extra
@dataclass(frozen=True)
class SE3File(_Header):
    """An se3 gains file: [se3], optional [rates]."""

    se3: SE3Table | None = None
    rates: SE3Rates = SE3Rates()

    def __post_init__(self):
        super().__post_init__()
        if self.se3 is None:
            raise ConfigError("missing section [se3] (se3 gains)")
