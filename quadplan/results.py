"""A benchmark database as tidy pandas DataFrames, and the questions people ask of it (the public name of
quadplan.bench.results, the reader of what `quadplan bench` writes; its docstring lists the tables and columns).

    res = quadplan.results.load("out/bench.db")
    quadplan.results.summary(res)            # per configuration and problem: runs, success with its CI, times, cost
    quadplan.results.success_rate(res.runs)  # exact (Clopper-Pearson) intervals
    quadplan.results.compare(res, "report-rrtstar")  # Mann-Whitney U per planner, Holm-corrected
"""

from .bench.results import (
    Results,
    baseline_variant,
    compare,
    load,
    normalised_cost,
    solver_comparison,
    success_rate,
    summary,
    time_to_first_solution,
)

__all__ = ["Results", "baseline_variant", "compare", "load", "normalised_cost", "solver_comparison", "success_rate",
           "summary", "time_to_first_solution"]
