"""Trajectories: Bernstein/monomial pieces, corridors, time allocation, the QP and its back ends."""

from .corridor import Corridor, box_is_free, build_corridor
from .optimise import TrajectoryResult, TrajectorySettings, corridor_for_path, optimise, trajectory_cost
from .polynomial import Trajectory
from .qp import DERIVATIVES, QPSettings, build_structure, preset, qp_numbers
from .quintic import quintic_trajectory
from .solvers import ModelCache, solve_qp, solver_names
from .timing import scale_to_limits, trapezoid_times

__all__ = ["DERIVATIVES", "Corridor", "ModelCache", "QPSettings", "Trajectory", "TrajectoryResult",
           "TrajectorySettings", "box_is_free", "build_corridor", "build_structure", "corridor_for_path",
           "optimise", "preset", "qp_numbers", "quintic_trajectory", "scale_to_limits", "solve_qp",
           "solver_names", "trajectory_cost", "trapezoid_times"]
