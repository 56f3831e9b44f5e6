"""Vehicle presets (TOML): mass, inertia, rotor geometry and thrust model, packed for the compiled simulator."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from annotated_types import Ge, Gt, Le

from ..errors import FlightError
from ..schema import PositiveVec3, Str, Strict, Validated, finite, load, no_extra
from ..tomlfile import read_toml

PRESETS = Path(__file__).resolve().parent / "presets"
G = 9.81

Inertia = Annotated[float, Strict, finite, Ge(1e-9), Le(1e4)]  # kg m^2, per axis

# packed parameter layout (dynamics.py reads these indices)
P_MASS, P_J, P_A, P_QUAD, P_K, P_KM, P_WMAX, P_TAU, P_JR, P_DRAG, P_G, P_FMAX = 0, 1, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13


@no_extra
@dataclass(frozen=True)
class Vehicle(Validated):
    """A quadrotor in X configuration. SI units: kg, kg m^2 (diagonal inertia), m, rad/s, s, N.

    thrust_model 'quadratic': thrust = kf w^2 with rotor speed w <= rotor_speed_max and first-order lag;
    'linear': thrust = U thrust_max_per_rotor with the command U in [0, 1] (the course simulator).
    size (m): the body's box; a run refuses to plan for a robot box smaller than it (pipeline.check_scenario).
    """

    name: Str
    mass: Annotated[float, Strict, finite, Ge(1e-3), Le(1e3)]  # kg: a 1 g micro drone to a 1 t cargo lifter
    inertia: tuple[Inertia, Inertia, Inertia]  # kg m^2
    arm: Annotated[float, Strict, finite, Ge(1e-3), Le(20.0)]  # m
    thrust_model: Literal["quadratic", "linear"]
    kf: Annotated[float, Strict, finite, Gt(0), Le(1e5)]  # N/(rad/s)^2 (quadratic) or N per rotor (linear)
    km_over_kf: Annotated[float, Strict, finite, Gt(0), Le(1.0)]  # m
    rotor_speed_max: Annotated[float, Strict, finite, Gt(0), Le(1e5)]  # rad/s (quadratic; 1 for the linear model's U)
    motor_time_constant: Annotated[float, Strict, finite, Ge(0), Le(10.0)]  # s; 0: no motor lag (the course simulator)
    rotor_inertia: Annotated[float, Strict, finite, Ge(0), Le(1.0)] = 0.0  # kg m^2
    linear_drag: Annotated[float, Strict, finite, Ge(0), Le(1e3)] = 0.0  # N s/m
    size: PositiveVec3 = (0.1, 0.1, 0.05)

    def __post_init__(self):
        super().__post_init__()
        # what the numbers must give together: a vehicle that can hover, and not a rocket (a thrust of 1e300 N
        # flew 'successfully'; mass 1e-300 divided by zero after planning and optimising)
        tw = 4 * self.thrust_max_per_rotor / (self.mass * G)
        if not 1.05 <= tw <= 100.0:
            raise FlightError(f"vehicle {self.name}: thrust-to-weight {tw:.3g} (4 x {self.thrust_max_per_rotor:.3g} "
                              f"N against {self.mass:g} kg x g) is outside 1.05..100: it cannot hover and climb, "
                              "or is no multirotor; check mass, kf and rotor_speed_max")

    @property
    def thrust_max_per_rotor(self) -> float:
        """Largest thrust one rotor gives (N)."""
        return self.kf * self.rotor_speed_max**2 if self.thrust_model == "quadratic" else self.kf

    @property
    def hover_command(self) -> float:
        """Per-rotor thrust fraction (0..1) that holds hover."""
        return self.mass * G / (4 * self.thrust_max_per_rotor)

    @property
    def hover_rotor_state(self) -> float:
        """Rotor state (rad/s, or U) at hover."""
        u = self.hover_command
        return self.rotor_speed_max * math.sqrt(u) if self.thrust_model == "quadratic" else u

    def rotor_thrusts(self, rotor_states: np.ndarray) -> np.ndarray:
        """Thrust (N) of rotor states (any shape): kf w^2 (quadratic, w rad/s) or kf u (linear, u 0..1), as
        dynamics.rotor_thrust."""
        r = np.asarray(rotor_states, float)
        return self.kf * r * r if self.thrust_model == "quadratic" else self.kf * r

    def packed(self) -> np.ndarray:
        """The parameter array the compiled dynamics read."""
        a = self.arm / math.sqrt(2.0)
        return np.array([self.mass, *self.inertia, a, 1.0 if self.thrust_model == "quadratic" else 0.0, self.kf,
                         self.km_over_kf, self.rotor_speed_max, self.motor_time_constant, self.rotor_inertia,
                         self.linear_drag, G, self.thrust_max_per_rotor], dtype=float)


def _read_toml(path: Path) -> dict:
    return read_toml(path, "TOML file", FlightError)


def preset_path(name_or_path: str, kind: str) -> Path:
    """A preset by name (presets/NAME.toml) or a path to a TOML file."""
    p = Path(name_or_path)
    if p.suffix == ".toml" and p.exists():
        return p
    cand = PRESETS / f"{name_or_path}.toml"
    if cand.exists():
        return cand
    known = sorted(f.stem for f in PRESETS.glob("*.toml") if _read_toml(f).get("mass") is not None) if \
        kind == "vehicle" else sorted(f.stem for f in PRESETS.glob("*gains*.toml")) + ["se3-tello"]
    raise FlightError(f"unknown {kind} {name_or_path!r}; known: {', '.join(known)} (or a path to a .toml file)")



def load_vehicle(name_or_path: str = "tello") -> Vehicle:
    """Read a vehicle preset or file through the settings schema (quadplan.schema): every missing, unknown,
    non-numeric, non-finite or out-of-range value is named with the file and the key."""
    path = preset_path(name_or_path, "vehicle")
    d = dict(_read_toml(path))
    d.setdefault("name", path.stem)
    if d.get("thrust_model") == "linear" and "thrust_max_per_rotor" in d:  # the linear model's constant
        d["kf"] = d.pop("thrust_max_per_rotor")
    try:
        return load(Vehicle, d, str(path))
    except FlightError as e:  # how the values relate (Vehicle.__post_init__): named with the file
        raise FlightError(f"{path}: {e}") from None
