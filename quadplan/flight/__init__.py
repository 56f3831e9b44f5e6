"""Flight: vehicle presets and RK4 dynamics, px4-pid and se3 controllers, closed-loop simulation, metrics."""

from ._cache import drop_stale

drop_stale()

from .controllers import CONTROLLERS, Gains, load_gains  # noqa: E402
from .simulate import FlightResult, FlightSettings, fly  # noqa: E402
from .vehicle import Vehicle, load_vehicle  # noqa: E402

__all__ = ["CONTROLLERS", "FlightResult", "FlightSettings", "Gains", "Vehicle", "fly", "load_gains", "load_vehicle"]
