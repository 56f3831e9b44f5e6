"""Planning: OMPL planners over r3/se3 with exact validity, the report's RRT*, path shortcutting."""

from .plan import plan
from .registry import PlannerSpec, describe_planners, parse_planner, planner_names, planner_params
from .result import STATUS_CODES, PlanResult, path_length
from .simplify import shortcut

__all__ = ["STATUS_CODES", "PlanResult", "PlannerSpec", "describe_planners", "parse_planner", "path_length",
           "plan", "planner_names", "planner_params", "shortcut"]
