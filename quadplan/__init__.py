"""quadplan: plan (OMPL), optimise (cvxpy + Clarabel) and fly (RK4 + cascaded PID) quadrotors in box worlds.

The public API: load_world, Robot, Query, check_query; plan (PlanResult); optimise (TrajectoryResult,
TrajectorySettings, QPSettings); fly (FlightResult, FlightSettings); Scenario, run (RunResult); plotting in
quadplan.viz. Shapes are (n, 3) arrays in metres and seconds, z up.
"""

__version__ = "0.1.0"

from .errors import QuadplanError
from .flight import FlightResult, FlightSettings, fly
from .pipeline import RunResult, Scenario, load_scenario, run
from .planning import PlannerSpec, PlanResult, plan
from .trajectory import QPSettings, Trajectory, TrajectoryResult, TrajectorySettings, optimise
from .world import Query, Robot, World, check_query, load_world, save_world

__all__ = ["FlightResult", "FlightSettings", "PlanResult", "PlannerSpec", "QPSettings", "QuadplanError", "Query",
           "Robot", "RunResult", "Scenario", "Trajectory", "TrajectoryResult", "TrajectorySettings", "World",
           "__version__", "check_query", "fly", "load_scenario", "load_world", "optimise", "plan", "run",
           "save_world"]
