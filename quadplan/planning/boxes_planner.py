"""The `boxes` planner's record (contract.PlannerInfo), apart from its solve (boxes.py: the free-space
decomposition's compiled kernels), so the registry reads it without them; the record names the solve by its
entry point, imported when the planner first plans."""

from __future__ import annotations

from .contract import Param, PlannerInfo

DEFAULTS = {"rounds": 3}  # rounds of the search (a count of at least 1)

PLANNER = PlannerInfo(
    "boxes", "quadplan.planning.boxes:solve_task", {k: Param(k, "", int, v) for k, v in DEFAULTS.items()},
    spaces=("r3",), objectives=("length",), iterations=False, iterations_why="is exact and needs no iteration budget",
    goal_tolerance=False, deterministic=True, needs_decomposition=True, proves_infeasible=True,
    summary="shortest paths through the exact free-space decomposition")

__all__ = ["DEFAULTS", "PLANNER"]
