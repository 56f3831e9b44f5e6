"""Flight: vehicle presets and RK4 dynamics, px4-pid and se3 controllers, closed-loop simulation, metrics."""

from .controllers import CONTROLLERS, Gains, load_gains
from .simulate import FlightResult, FlightSettings, fly
from .vehicle import Vehicle, load_vehicle

__all__ = ["CONTROLLERS", "FlightResult", "FlightSettings", "Gains", "Vehicle", "fly", "load_gains", "load_vehicle"]
