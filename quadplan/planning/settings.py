"""The planning stage's settings (one section of a Scenario; see quadplan.schema)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Literal

from annotated_types import Ge, Le

from ..errors import ConfigError
from ..schema import Bool, Parsed, Strict, Validated, no_extra, setting
from .contract import OBJECTIVES, SPACES
from .registry import PlannerSpec, parse_planner


def _planner(value):
    """'RRTstar', 'RRTstar:range=2' or {name = ..., params = {...}} -> a PlannerSpec checked against the
    planner's own parameter table (an unknown name or key lists the valid ones)."""
    if isinstance(value, dict):
        unknown = set(value) - {"name", "params"}
        if unknown or "name" not in value:
            raise ConfigError(f"a planner table has 'name' and optional 'params'; got keys {sorted(value)}")
        name, params = value["name"], value.get("params", {})
        if not isinstance(name, str):
            raise ConfigError(f"a planner table's name is a planner's name such as 'RRTstar'; got {name!r}")
        if not isinstance(params, dict):
            raise ConfigError(f"planner {name}: params is a table of parameters such as {{range = 2}}; got "
                              f"{params!r}")
        return parse_planner(name, dict(params))
    if isinstance(value, str | PlannerSpec):
        return parse_planner(value)
    raise ConfigError(f"planner {value!r}: give a name such as 'RRTstar' or 'RRTstar:range=2'")


# the budget's and the seed's ranges, written once (a sweep's [sweep] table takes the same types)
TimeLimit = Annotated[float, Strict, Ge(1e-3), Le(86_400)]  # s
Iterations = Annotated[int, Strict, Ge(1), Le(10**9)]
Seed = Annotated[int, Strict, Ge(1), Le(2**31 - 1)]  # OMPL ignores 0; its seed is a 32-bit int


@no_extra
@dataclass(frozen=True)
class PlanningSettings(Validated):
    """planner (NAME or NAME:key=value,...; `quadplan planners`), time_limit (s, the planner's whole window)
    and/or iterations, seed (> 0; with iterations, the same result on every run), space ('r3' or 'se3'),
    objective, tree (keep the planner's graph for figures)."""

    planner: Annotated[PlannerSpec, Parsed(_planner)] = setting(
        factory=lambda: PlannerSpec("RRTstar"), help="NAME or NAME:key=value,... (see `quadplan planners`)",
        sweep="[[planners]] (with [planners.grid])", show=PlannerSpec.label)
    time_limit: TimeLimit | None = setting(
        1.0, unit="s", flag="--time", help="planning time limit (with --iterations, whichever ends first)",
        sweep="[sweep] time_limit")
    iterations: Iterations | None = setting(
        None, help="planning iteration limit; without --time there is then no time limit (a scenario file's own "
        "time_limit stays)", sweep="[sweep] iterations")
    seed: Seed | None = setting(None, help="random seed (> 0); with --iterations the path is reproducible",
                                sweep="[sweep] seed and runs")
    space: Literal[SPACES] = setting("r3", help="state space")
    objective: Literal[OBJECTIVES] = setting("length", help="what the planner minimises")
    tree: Bool = setting(True, manual=True, help="keep the planner's graph (the CLI: --tree writes tree.csv)",
                         sweep="nothing (sweeps keep no trees)")

    def __post_init__(self):
        super().__post_init__()
        if self.time_limit is None and self.iterations is None:
            raise ConfigError("give a time limit (s) or an iteration limit, or both")


DEFAULT_PLANNING = PlanningSettings()  # plan()'s default

__all__ = ["DEFAULT_PLANNING", "OBJECTIVES", "SPACES", "PlanningSettings"]
