"""One status vocabulary per stage (quadplan/status.py): the stored texts are unchanged, and no module compares a
status with a literal of its own."""

from __future__ import annotations

import ast
import json
from pathlib import Path

from quadplan.flight import FlightStatus
from quadplan.planning.result import STATUS_CODES
from quadplan.status import (
    PLAN_CODES,
    PlanStatus,
    RunOutcome,
    SolverStatus,
    TrajectoryStatus,
    plan_status_from_ompl,
)

PACKAGE = Path(__file__).resolve().parent.parent / "quadplan"

# OMPL's ompl::base::PlannerStatus::StatusType, in order (Planner Arena's enums table), as strings
OMPL_STATUS = ["unknown", "invalid start", "invalid goal", "unrecognized goal type", "timeout",
               "approximate solution", "exact solution", "crash", "abort", "infeasible"]


def test_the_texts_and_codes_are_the_stored_ones():
    assert PLAN_CODES == STATUS_CODES == {s: i for i, s in enumerate(OMPL_STATUS)}
    assert json.dumps([PlanStatus.EXACT, FlightStatus.GOAL_REACHED, RunOutcome.CRASH]) == \
        '["exact solution", "goal reached", "crash"]'
    assert f"{FlightStatus.DIVERGED:>9}|{PlanStatus.TIMEOUT}" == " diverged|timeout"
    assert "approximate solution" in PlanStatus.SOLUTION_PRESENT and "timeout" not in PlanStatus.SOLUTION_PRESENT
    assert SolverStatus.SOLUTION_PRESENT == ("optimal", "optimal_inaccurate")  # cvxpy's words
    assert TrajectoryStatus.SUCCESS == ("optimal", "closed form") and "crash" in RunOutcome.FAILED


def test_ompl_statuses_become_ours():
    assert plan_status_from_ompl("Exact solution", True, False) == "exact solution"
    assert plan_status_from_ompl("Approximate solution", False, True) == "approximate solution"
    assert plan_status_from_ompl("Timeout", False, False) == plan_status_from_ompl("Unknown status", False, False) \
        == "timeout"
    assert plan_status_from_ompl("Invalid start", False, False) == "invalid start"


def _literal(node) -> bool:
    if isinstance(node, ast.Constant):
        return isinstance(node.value, str)
    return isinstance(node, ast.Tuple | ast.List | ast.Set) and any(_literal(e) for e in node.elts)


def _names_status(node) -> bool:
    text = ast.unparse(node)
    return "status" in text or "outcome" in text


def test_no_module_compares_a_status_with_a_literal():
    """Every `x.status == 'text'`, `outcome in ('a', 'b')` or `.eq('text')` outside quadplan/status.py."""
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path.name == "status.py" and path.parent == PACKAGE:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Compare):
                sides = [node.left, *node.comparators]
                if any(_literal(s) for s in sides) and any(_names_status(s) for s in sides if not _literal(s)):
                    found.append(f"{path.relative_to(PACKAGE)}:{node.lineno}: {ast.unparse(node)}")
            elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "eq" \
                    and node.args and _literal(node.args[0]) and _names_status(node.func.value):
                found.append(f"{path.relative_to(PACKAGE)}:{node.lineno}: {ast.unparse(node)}")
    assert not found, "\n".join(found)
