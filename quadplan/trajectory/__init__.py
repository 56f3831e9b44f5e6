"""Trajectories: Bernstein/monomial pieces, corridors, time allocation, the QP and its back ends."""

import lazy_loader

# names resolve on first use (PEP 562), so importing the package costs nothing until a stage runs
__getattr__, __dir__, __all__ = lazy_loader.attach(__name__, submod_attrs={
    'corridor': ['Corridor', 'box_is_free', 'build_corridor'],
    'costs': ['CostTerm', 'Quadratic', 'cost_names', 'derivative_integral', 'from_matrix', 'register_cost',
              'unregister_cost'],
    'optimise': ['TrajectoryResult', 'TrajectorySettings', 'corridor_for_path', 'optimise', 'trajectory_cost'],
    'polynomial': ['Trajectory'],
    'qp': ['DERIVATIVES', 'QPSettings', 'build_structure', 'preset', 'qp_numbers'],
    'quintic': ['quintic_trajectory'],
    'solvers': ['ModelCache', 'solve_qp', 'solver_names'],
    'timing': ['scale_to_limits', 'trapezoid_times'],
})
