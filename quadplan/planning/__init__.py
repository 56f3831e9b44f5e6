"""Planning: OMPL planners over r3/se3 with exact validity, the report's RRT*, path shortcutting."""

import lazy_loader

# names resolve on first use (PEP 562), so importing the package costs nothing until a stage runs
__getattr__, __dir__, __all__ = lazy_loader.attach(__name__, submod_attrs={
    'plan': ['plan'],
    'registry': ['PlannerSpec', 'describe_planners', 'parse_planner', 'planner_names', 'planner_params'],
    'result': ['PlanResult', 'STATUS_CODES', 'path_length'],
    'settings': ['PlanningSettings'],
    'simplify': ['shortcut'],
})
