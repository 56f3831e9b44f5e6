"""quadplan: plan (OMPL), optimise (cvxpy + Clarabel) and fly (RK4 + cascaded PID) quadrotors in box worlds."""

__version__ = "0.1.0"

from .errors import QuadplanError
from .world import Query, Robot, World, check_query, load_world, save_world

__all__ = ["QuadplanError", "Query", "Robot", "World", "__version__", "check_query", "load_world", "save_world"]
