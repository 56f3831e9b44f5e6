"""Every stage's statuses, in one place, with their named groups (cvxpy's constants are the model: a status is
its text, as stored in databases and written to run.json/traj.json, and code asks a group, never a literal).

- PlanStatus: a planning run (Planner Arena's status enum, with its codes); SOLUTION_PRESENT.
- SolverStatus: what a QP back end said (cvxpy's words, and the direct back ends' own); SOLUTION_PRESENT,
  LIMIT_REACHED, RETRYABLE. Open: a back end may say something else, kept as it said it.
- ClarabelStatus: Clarabel's own words (the direct back end translates them into SolverStatus).
- TrajectoryStatus: a trajectory stage's result; SUCCESS (a certified or closed-form answer), UNCERTIFIED. A
  failed solve keeps the back end's own word.
- BoundStatus: the shortest-path bracket of the certified duration bound; CERTIFIED. AllocationStatus: the
  time allocation's loop.
- FlightStatus: how a flight ended (goal reached, timeout, diverged).
- RunOutcome: a sweep's isolated run (ok, crash, timeout; elsewhere: another sweep on the database has it).

The str-valued classes compare and print as their text (`PlanStatus.EXACT == "exact solution"`).
"""

from __future__ import annotations

from enum import Enum


class _Text(str, Enum):
    """A status that is its text (compares, formats and stores as it)."""

    def __str__(self) -> str:
        return self.value

    def __format__(self, spec: str) -> str:
        return format(self.value, spec)


class PlanStatus(_Text):
    """A planning run's status: Planner Arena's enum (runs.status holds its code)."""

    UNKNOWN = "unknown"
    INVALID_START = "invalid start"
    INVALID_GOAL = "invalid goal"
    UNRECOGNIZED_GOAL_TYPE = "unrecognized goal type"
    TIMEOUT = "timeout"
    APPROXIMATE = "approximate solution"
    EXACT = "exact solution"
    CRASH = "crash"
    ABORT = "abort"
    INFEASIBLE = "infeasible"

    @property
    def code(self) -> int:
        """Planner Arena's code (the enums table)."""
        return list(PlanStatus).index(self)


PlanStatus.SOLUTION_PRESENT = (PlanStatus.EXACT, PlanStatus.APPROXIMATE)  # a path came back


def plan_status_from_ompl(text: str, exact: bool, approximate: bool) -> str:
    """OMPL's PlannerStatus (its printed text) as quadplan's: exact or approximate when the problem definition
    holds such a solution; a timeout for OMPL's 'Timeout', 'Exact solution not found'-style and 'Unknown status'
    texts (the budget ended without a path); else OMPL's own text, lower case (e.g. 'invalid start')."""
    if exact:
        return PlanStatus.EXACT
    if approximate:
        return PlanStatus.APPROXIMATE
    text = str(text).lower()
    if any(word in text for word in ("timeout", "not found", "unknown")):
        return PlanStatus.TIMEOUT
    return text
PLAN_CODES = {s.value: s.code for s in PlanStatus}  # {text: Planner Arena code}


class SolverStatus:
    """A QP back end's own word (cvxpy's constants, and the direct back ends' own)."""

    OPTIMAL = "optimal"
    OPTIMAL_INACCURATE = "optimal_inaccurate"
    USER_LIMIT = "user_limit"
    USER_LIMIT_INACCURATE = "user_limit_inaccurate"
    NUMERICAL_ERROR = "numerical error"
    INSUFFICIENT_PROGRESS = "insufficient progress"
    SINGULAR = "singular"
    CLOSED_FORM = "closed form"
    SOLUTION_PRESENT = (OPTIMAL, OPTIMAL_INACCURATE)  # an answer to check
    LIMIT_REACHED = (USER_LIMIT, USER_LIMIT_INACCURATE)  # stopped at its own time or iteration limit
    RETRYABLE = (NUMERICAL_ERROR, INSUFFICIENT_PROGRESS)  # no answer, but another formulation may get one


class ClarabelStatus:
    """Clarabel's own words (its SolverStatus printed), read by the direct back end and the boxes planner."""

    SOLVED = "Solved"
    ALMOST_SOLVED = "AlmostSolved"
    NUMERICAL_ERROR = "NumericalError"
    INSUFFICIENT_PROGRESS = "InsufficientProgress"
    SOLUTION_PRESENT = (SOLVED, ALMOST_SOLVED)
    RETRYABLE = (NUMERICAL_ERROR, INSUFFICIENT_PROGRESS)


class TrajectoryStatus:
    """A trajectory stage's status (a failed solve keeps the back end's own word, a SolverStatus)."""

    OPTIMAL = "optimal"  # certified against its model (certificate.py)
    CLOSED_FORM = "closed form"  # the quintic baseline: no QP
    INACCURATE = "inaccurate"  # an answer the certificate does not confirm
    TIME_LIMIT = "time limit"
    ITERATION_LIMIT = "iteration limit"
    OVER_LIMITS = "over limits"  # certified, but the curve exceeds vmax or amax at dense samples
    NOT_RUN = "not run"
    SUCCESS = (OPTIMAL, CLOSED_FORM)
    UNCERTIFIED = (INACCURATE, TIME_LIMIT)


class BoundStatus:
    """The shortest-path length bracket behind the certified duration bound (bound.py)."""

    EXACT = "exact"  # branch and bound closed the gap
    BUDGET = "budget"  # it ran out of nodes: a valid, looser bracket
    UNREACHABLE = "unreachable"  # the free boxes do not connect the ends
    STRAIGHT = "straight line"  # no search: the straight line's length
    CERTIFIED = (EXACT, BUDGET)


class AllocationStatus:
    """How the time allocation's loop ended (allocation.py); other texts name a trust-region stop."""

    CONVERGED = "converged"
    BUDGET = "budget"


class FlightStatus(_Text):
    """How a flight ended."""

    GOAL_REACHED = "goal reached"
    TIMEOUT = "timeout"
    DIVERGED = "diverged"


class RunOutcome(_Text):
    """A sweep's isolated run (quadplan_runs.outcome)."""

    OK = "ok"
    CRASH = "crash"
    TIMEOUT = "timeout"
    ELSEWHERE = "elsewhere"  # another sweep on this database stored it first
    STOPPED = "stopped"  # the sweep was interrupted before the run ended (nothing stored)


RunOutcome.FAILED = (RunOutcome.CRASH, RunOutcome.TIMEOUT)  # no result: the run itself failed


__all__ = ["PLAN_CODES", "AllocationStatus", "BoundStatus", "ClarabelStatus", "FlightStatus", "PlanStatus",
           "RunOutcome", "SolverStatus", "TrajectoryStatus", "plan_status_from_ompl"]
