"""The planner contract: what every planner gets (PlanTask), says it can do (PlannerInfo) and returns
(PlannerOutput). A planner is one record in the registry (registry.register_planner); plan() reads the record's
capabilities to refuse what it cannot honour, and calls its solve(task) -> PlannerOutput. Adding a planner is
one module and one registration; nothing else names it.
"""

from __future__ import annotations

import importlib
import re
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from ..errors import ConfigError
from ..plugins import check_record

if TYPE_CHECKING:
    import numpy as np

SPACES = ("r3", "se3")
OBJECTIVES = ("length", "length+clearance")
ENTRY_POINT = r"[A-Za-z_]\w*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*"  # a solve named 'package.module:function'
# every planner class OMPL 2.0.1 binds in ompl.geometric (a record's ompl_class is one of them)
OMPL_CLASSES = ("RRT", "RRTConnect", "RRTstar", "InformedRRTstar", "SORRTstar", "AORRTC", "BITstar", "FMT",
                "BFMT", "PRM", "PRMstar", "KPIECE1", "BKPIECE1", "LBKPIECE1")


@dataclass(frozen=True)
class Param:
    """One planner parameter: key (snake_case), OMPL setter name ('' when it is ours, not OMPL's), type,
    default and, for a text parameter, its choices and the values this planner cannot honour (value, why)."""

    key: str
    setter: str
    type: type
    default: object
    choices: tuple[str, ...] = ()
    unavailable: tuple[tuple[str, str], ...] = ()


@dataclass(frozen=True)
class PlannerSpec:
    """A planner name and its parameter overrides, as given by the user."""

    name: str
    params: dict = field(default_factory=dict)

    def label(self) -> str:
        """NAME or NAME:k=v,... (stable order)."""
        if not self.params:
            return self.name
        return self.name + ":" + ",".join(f"{k}={v}" for k, v in sorted(self.params.items()))


# numpy is imported where a task or an output is made, not with the records: reading the registry (`quadplan
# planners`) needs no numpy (its import is 0.1-0.15 s of CPU, most of what listing the planners would cost)
def _empty() -> np.ndarray:
    import numpy as np

    return np.zeros((0, 3))


def _no_history() -> np.ndarray:
    import numpy as np

    return np.zeros((0, 2))


@dataclass(frozen=True, eq=False)
class PlanTask:
    """One solve's inputs. start, goal: (3,) m, both valid for the grown robot (plan() took any escape legs
    already). checker: exact point and segment checks (world.geometry.ExactChecker: point_valid, segment_valid,
    free_lo/free_hi bounds of the robot's centre). params: the planner's whole parameter table, the user's
    values over the defaults. time_limit: the plan's limit (s) and deadline the time.perf_counter() at which it
    ends (counted from the plan() call); iterations: the iteration budget (either may be None, not both).
    seed: > 0 or None. want_tree: also return the planner's graph. box_draws: the free-space boxes' draw
    tables when params['sampler'] == 'boxes'. reach: the exact decomposition's reachability verdict (r3).
    check_time: what that verdict cost (s). info: the planner's PlannerInfo. exits_after: the solve runs in a
    forked child that exits right after (plan(isolate=True)), so it need not free what it built."""

    world: Any
    robot: Any
    checker: Any
    start: np.ndarray
    goal: np.ndarray
    name: str
    params: dict
    space: str = "r3"
    objective: str = "length"
    goal_tolerance: float = 0.0
    time_limit: float | None = 1.0
    deadline: float | None = None
    iterations: int | None = None
    seed: int | None = None
    want_tree: bool = False
    simplify: bool = True
    box_draws: Any = None
    reach: Any = None
    check_time: float = 0.0
    exits_after: bool = False
    info: Any = None  # the planner's record (PlannerInfo): its OMPL class, threads, tree, ...

    def seconds_left(self, floor: float = 1e-3) -> float | None:
        """Seconds to the deadline (at least floor), or None without a time limit."""
        if self.deadline is None:
            return None
        return max(self.deadline - time.perf_counter(), floor)


@dataclass(frozen=True, eq=False)
class PlannerOutput:
    """What a solve returns. status: one of planning.result.STATUS_CODES; raw: (n, 3) m the planner's path from
    task.start to task.goal (or to where it got: 'approximate solution'), simplified: the same after the
    planner's own simplification (raw if none); orientations: (n, 4) quaternions (w, x, y, z) of raw over se3;
    time: the solve (s); iterations; cost: the objective's value (m for length; NaN if none); history: (k, 2)
    [time s, best cost]; state_checks, edge_checks, samples: counts; seeded: the seed governed the random
    numbers; simplify_time (s); tree_vertices (v, 3), tree_edges (e, 2) when task.want_tree; notes: sentences
    for the user."""

    status: str
    raw: np.ndarray = field(default_factory=_empty)
    simplified: np.ndarray | None = None
    time: float = 0.0
    iterations: int = 0
    cost: float = float("nan")
    history: np.ndarray = field(default_factory=_no_history)
    orientations: np.ndarray | None = None
    state_checks: int = 0
    edge_checks: int = 0
    samples: int = 0
    seeded: bool = False
    simplify_time: float = 0.0
    tree_vertices: np.ndarray | None = None
    tree_edges: np.ndarray | None = None
    notes: tuple[str, ...] = ()

    def __post_init__(self):
        import numpy as np

        object.__setattr__(self, "raw", np.asarray(self.raw, float).reshape(-1, 3))
        simplified = self.raw if self.simplified is None else np.asarray(self.simplified, float).reshape(-1, 3)
        object.__setattr__(self, "simplified", simplified)
        object.__setattr__(self, "history", np.asarray(self.history, float).reshape(-1, 2))
        object.__setattr__(self, "notes", tuple(self.notes))


@dataclass(frozen=True)
class PlannerInfo:
    """One planner, with its capabilities as data (OMPL's PlannerSpecs are the model); callers read these
    fields, never the planner's name.

    name: the registry key (a variant of a planner has a name of its own and the same ompl_class);
    solve(task: PlanTask) -> PlannerOutput, the function or its entry point 'package.module:function' (imported
    when the planner first plans, by solver(): so a record's module imports none of the solve's, and listing
    the planners costs none of them); params: its parameter table (a mapping key -> Param, or a function
    returning one, read when first needed); spaces and objectives it plans in; iterations: it honours an
    iteration budget (iterations_why: why not); goal_tolerance: it takes one; box_sampling: it draws from
    task.box_draws (sampler=boxes); deterministic: it draws no random numbers (a seed changes nothing, no
    `sampler` parameter); native: it runs native code that may crash (plan(isolate=True) runs it in a fork);
    ompl_class: the ompl.geometric class it runs ('' when none); multithreaded: it plans in a second thread and
    stops on a time limit only; tree: it can return its search graph (task.want_tree); needs_decomposition: it
    plans on the exact free-space decomposition (the reachability check's time is its own); proves_infeasible:
    a failure of it proves there is no path (an exact planner); family: a free label of where it comes from
    ('OMPL', 'quadplan', or yours); summary: one line for `quadplan planners`; module, file: where it was
    registered from (filled by register_planner; a sweep's workers import it)."""

    name: str
    solve: Callable[[PlanTask], PlannerOutput] | str
    params: Mapping | Callable[[], Mapping] = field(default_factory=dict)
    spaces: tuple[str, ...] = SPACES
    objectives: tuple[str, ...] = OBJECTIVES
    iterations: bool = True
    iterations_why: str = ""
    goal_tolerance: bool = True
    box_sampling: bool = False
    deterministic: bool = False
    native: bool = False
    ompl_class: str = ""
    multithreaded: bool = False
    tree: bool = True
    needs_decomposition: bool = False
    proves_infeasible: bool = False
    family: str = "quadplan"
    summary: str = ""
    module: str = ""
    file: str = ""

    def __post_init__(self):
        check_record(self, "planner")
        where = f"planner {self.name!r}"
        if isinstance(self.solve, str):
            if not re.fullmatch(ENTRY_POINT, self.solve):
                raise ConfigError(f"{where}: solve={self.solve!r}; name the function as 'package.module:function'")
        elif not callable(self.solve):
            raise ConfigError(f"{where}: solve must be a function solve(task) -> PlannerOutput or its name "
                              f"'package.module:function', got {type(self.solve).__name__}")
        if not (callable(self.params) or isinstance(self.params, Mapping)):
            raise ConfigError(f"{where}: params must be a mapping key -> Param or a function returning one, got "
                              f"{type(self.params).__name__}")
        for what, allowed in (("spaces", SPACES), ("objectives", OBJECTIVES)):
            got = getattr(self, what)
            if not isinstance(got, tuple) or not got or any(v not in allowed for v in got):
                raise ConfigError(f"{where}: {what}={got!r}; a non-empty tuple of {', '.join(allowed)}")
        if self.ompl_class and self.ompl_class not in OMPL_CLASSES:
            raise ConfigError(f"{where}: ompl_class={self.ompl_class!r} is not a planner OMPL 2.0.1 binds; one of "
                              f"{', '.join(OMPL_CLASSES)} (or '' for a planner of your own)")
        if self.multithreaded and self.iterations:
            raise ConfigError(f"{where}: a multithreaded planner stops on a time limit only: set iterations=False")

    def solver(self) -> Callable[[PlanTask], PlannerOutput]:
        """The solve function itself: solve, or the function its 'module:function' names (its module imported
        now, once: sys.modules keeps it); a name that does not resolve to a function is a ConfigError."""
        return self.solve if callable(self.solve) else entry_point(self.solve, f"planner {self.name!r}")


def entry_point(text: str, where: str) -> Callable:
    """The function 'package.module:function' names (setuptools' entry-point form), its module imported now; a
    module that cannot be imported, or a name that is not a function of it, is a ConfigError in one line."""
    module, _, attr = text.partition(":")
    try:
        fn = getattr(importlib.import_module(module), attr)
    except ImportError as e:
        raise ConfigError(f"{where}: solve={text!r}: its module cannot be imported ({type(e).__name__}: {e})") \
            from None
    except AttributeError:
        raise ConfigError(f"{where}: solve={text!r}: module {module} has no {attr}") from None
    if not callable(fn):
        raise ConfigError(f"{where}: solve={text!r} is a {type(fn).__name__}, not a function")
    return fn


def snake(name: str) -> str:
    """A setter's CamelCase name as a parameter key: 'GoalBias' -> 'goal_bias'."""
    return re.sub(r"(?<=[a-z0-9])([A-Z])", r"_\1", name).lower()


def cut_budget_note(name: str, time_limit: float, done: int, iterations: int) -> str:
    """The note for an iteration budget that a time limit (s) cut short: how far the planner got."""
    return (f"the {time_limit:g} s time limit stopped {name} after {done:,} of its {iterations:,} iterations: the "
            "result depends on the machine's speed and load; without a time limit the "
            "budget is run to its end (time_limit=None; on the command line --iterations without --time)")


__all__ = ["ENTRY_POINT", "OBJECTIVES", "OMPL_CLASSES", "SPACES", "Param", "PlanTask", "PlannerInfo", "PlannerOutput",
           "PlannerSpec", "cut_budget_note", "entry_point", "snake"]
