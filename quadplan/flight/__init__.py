"""Flight: vehicle presets and RK4 dynamics, px4-pid and se3 controllers, closed-loop simulation, metrics."""

import lazy_loader

# names resolve on first use (PEP 562), so importing the package costs nothing until a stage runs
__getattr__, __dir__, __all__ = lazy_loader.attach(__name__, submod_attrs={
    'controllers': ['Gains', 'controller_names', 'load_gains', 'register_controller'],
    'simulate': ['FlightMetrics', 'FlightResult', 'FlightSettings', 'FlightStatus', 'fly'],
    'vehicle': ['Vehicle', 'load_vehicle'],
})
