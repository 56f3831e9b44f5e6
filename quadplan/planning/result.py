"""PlanResult: what a planner run returns (plain numpy data, no OMPL objects)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..status import PLAN_CODES, PlanStatus

STATUS_CODES = PLAN_CODES  # Planner Arena's status enum (runs.status joined with enums 'status'; quadplan.status)


def path_length(path: np.ndarray) -> float:
    """Length (m) of a polyline (n, 3)."""
    path = np.asarray(path, float)
    return float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1))) if len(path) > 1 else 0.0


@dataclass(frozen=True, eq=False)
class PlanResult:
    """One planning run.

    path: (n, 3) m, the simplified path including the start/goal escape segments; raw_path: the planner's
    own path (with escapes). orientations: (n, 4) quaternions (w, x, y, z) of the raw path for SE3, else None.
    cost_history: (k, 2) [time s, best cost]. tree_vertices (v, 3), tree_edges (e, 2) when asked.
    time: the solve (s); simplify_time: OMPL's simplifier (s); wall_time: the whole plan() call (query check,
    exact infeasibility check, set-up, solve, simplification, shortcutting, tree; less loading compiled kernels
    once per process), which a time limit bounds; check_time: the exact infeasibility check's share of it
    (free-space decomposition, s).
    """

    status: str
    planner: str
    settings: dict
    space: str
    path: np.ndarray
    raw_path: np.ndarray
    time: float
    iterations: int
    cost: float
    cost_history: np.ndarray
    state_checks: int
    edge_checks: int
    seed: int | None
    seeded: bool
    simplify_time: float = 0.0
    orientations: np.ndarray | None = None
    tree_vertices: np.ndarray | None = None
    tree_edges: np.ndarray | None = None
    notes: tuple[str, ...] = field(default=())
    start_escape: np.ndarray | None = None
    wall_time: float = 0.0
    check_time: float = 0.0
    goal_escape: np.ndarray | None = None

    @property
    def head(self) -> int:
        """How many leading segments of `path` are the start's escape leg (0 when the start needed none):
        optimise(..., head=p.head, tail=p.tail)."""
        return max(len(self.start_escape) - 1, 0) if self.start_escape is not None else 0

    @property
    def tail(self) -> int:
        """How many trailing segments of `path` are the goal's escape leg (0 when none, and for an approximate
        path, which stops short of the goal)."""
        return max(len(self.goal_escape) - 1, 0) if self.goal_escape is not None else 0

    def margin_part(self, path: np.ndarray | None = None) -> np.ndarray:
        """The part of a path (default: self.path) between the escape legs, which keeps the full margin."""
        path = self.path if path is None else path
        return path[self.head: len(path) - self.tail]

    @property
    def solved(self) -> bool:
        """True for an exact solution."""
        return self.status == PlanStatus.EXACT

    @property
    def length(self) -> float:
        """Length of the simplified path (m)."""
        return path_length(self.path)

    @property
    def raw_length(self) -> float:
        """Length of the raw path (m)."""
        return path_length(self.raw_path)

    @property
    def status_code(self) -> int:
        """Planner Arena's status number."""
        return STATUS_CODES.get(self.status, 0)

    def summary(self) -> dict:
        """JSON-ready metrics (what plan.json holds)."""
        return {
            "status": self.status, "planner": self.planner, "settings": self.settings, "space": self.space,
            "solved": self.solved, "cost": self.cost, "length": self.length, "raw_length": self.raw_length,
            "waypoints": int(len(self.path)), "raw_waypoints": int(len(self.raw_path)), "time": self.time,
            "simplify_time": self.simplify_time, "wall_time": self.wall_time, "check_time": self.check_time,
            "iterations": self.iterations,
            "state_checks": self.state_checks, "edge_checks": self.edge_checks, "seed": self.seed,
            "seeded": self.seeded, "notes": list(self.notes),
            "cost_history": [[float(t), float(c)] for t, c in self.cost_history],
        }
