"""The `report-rrtstar` planner's record (contract.PlannerInfo), apart from its solve (report_rrtstar.py: the
exact segment checker's compiled kernels), so the registry reads it without them; the record names the solve by
its entry point, imported when the planner first plans."""

from __future__ import annotations

from .contract import Param, PlannerInfo

DEFAULTS = {"step_size": 1.0, "goal_bias": 0.1, "radius": 2.5, "goal_radius": 1.0}  # m, a probability, m, m

PLANNER = PlannerInfo(
    "report-rrtstar", "quadplan.planning.report_rrtstar:solve_task",
    {k: Param(k, "", float, v) for k, v in DEFAULTS.items()}, spaces=("r3",), objectives=("length",),
    goal_tolerance=False, box_sampling=True, summary="the founding report's RRT* (numpy), for comparison")

__all__ = ["DEFAULTS", "PLANNER"]
