"""quadplan: plan (OMPL), optimise (cvxpy + Clarabel) and fly (RK4 + cascaded PID) quadrotors in box worlds.

The public API: load_world, Robot, Query, check_query; plan (PlanResult); optimise (TrajectoryResult,
TrajectorySettings, QPSettings); fly (FlightResult, FlightSettings); Scenario, run (RunResult); plotting in
quadplan.viz. Shapes are (n, 3) arrays in metres and seconds, z up.
"""

__version__ = "0.1.0"

import lazy_loader

# names resolve on first use (PEP 562), so importing the package costs nothing until a stage runs
__getattr__, __dir__, __all__ = lazy_loader.attach(__name__, submod_attrs={
    'errors': ['QuadplanError'],
    'flight': ['FlightResult', 'FlightSettings', 'fly'],
    'pipeline': ['QuerySettings', 'RunResult', 'Scenario', 'load_scenario', 'run'],
    'schema': ['dump', 'load'],
    'planning': ['PlanResult', 'PlannerSpec', 'PlanningSettings', 'plan'],
    'trajectory': ['QPSettings', 'Trajectory', 'TrajectoryResult', 'TrajectorySettings', 'optimise'],
    'world': ['Query', 'Robot', 'World', 'check_query', 'load_world', 'save_world'],
})
