"""A benchmark database as tidy pandas DataFrames, and the questions people ask of it.

    res = quadplan.results.load("out/bench.db")
    quadplan.results.summary(res)            # per configuration and problem: runs, success with its CI, times, cost
    quadplan.results.success_rate(res.runs)  # exact (Clopper-Pearson) intervals, scipy.stats.binomtest
    quadplan.results.compare(res, "report-rrtstar")  # Mann-Whitney U per planner, Holm-corrected (statsmodels)

Tables (units in the column names where there are any; joined on run_id):

- runs: one row per run. run_id, experiment (the problem: map, query, robot, budget), map, query, planner (the
  configuration's name, `RRTstar[range=4]`), settings (JSON), seed, run_index, status (text), solved (bool),
  approximate (bool), outcome (ok / crash / timeout), stage (where a crash or timeout happened), error,
  time_s (the solve; NaN for crashes), simplification_time_s, wall_time_s (the isolated run), memory_mb,
  best_cost, solution_length_m, simplified_solution_length_m, iterations, state_checks, edge_checks,
  time_limit_s, sweep, key, grid (the run's [grid] point: a partial Scenario as JSON, or None), variant (the
  run's whole configuration as canonical JSON: planner and [grid] point) and configuration (its label: the
  planner, then the settings in which the database's configurations differ).
- progress: run_id, time_s, best_cost (the planner's best cost over time).
- trajectories: trajectory_id, run_id, degree, minimize, continuity, solver, corridor, status, cost,
  solve_time_s, model_time_s, duration_s, max_violation_mm, collides, max_speed_mps, max_acceleration_mps2,
  segments, time_allocation, time_weight, resolves, allocation_time_s, settings (the variant's [grid] trajectory
  keys, JSON), certified (bool: the final QP answer checked optimal against its model), rel_gap, primal_residual,
  solver_status (what the back end said), instance (rows with one key solved the identical QP),
  duration_lower_bound_s (the certified lower bound on any valid trajectory's duration between these ends),
  duration_gap (duration_s / that bound), length_lower_bound_m and length_upper_bound_m (the bracket on the
  shortest free path's length, escape legs included), plus the run's
  experiment and planner, variant (every setting: the run's and the complete TrajectorySettings) and
  configuration (its label). `solver_comparison` ranks back ends per instance, certified rows only.
- flights: flight_id, run_id, trajectory_id, vehicle, controller, status, rmse_m, max_error_m, final_error_m,
  time_to_goal_s, collided, min_clearance_m, saturation_time_s, control_effort, wall_time_s, settings (the
  flight's [grid] keys, JSON), plus the run's experiment and planner, variant (the trajectory's and the complete
  FlightSettings) and configuration.

The trajectories and flights tables also have a column per setting of their stage (named by its record,
quadplan.schema.records: qp_samples, recover, hover_time, ...; NULL in rows written before it existed).

Two rows share a configuration only when every setting is equal (quadplan.bench.variant): a summary never pools
two configurations.
"""

from __future__ import annotations

import sqlite3
from dataclasses import dataclass
from pathlib import Path

from .._lazy import lazy
from ..errors import QuadplanError
from ..schema import check_arg
from ..status import RunOutcome
from . import variant as _variant
from .store import check_database

_RUN_RENAME = {"id": "run_id", "time": "time_s", "simplification_time": "simplification_time_s",
               "wall_time": "wall_time_s", "memory": "memory_mb", "solution_length": "solution_length_m",
               "simplified_solution_length": "simplified_solution_length_m",
               "approximate_solution": "approximate", "timelimit": "time_limit_s"}
_TRAJ_RENAME = {"id": "trajectory_id", "runid": "run_id", "solve_time": "solve_time_s", "model_time": "model_time_s",
                "duration": "duration_s", "max_speed": "max_speed_mps", "max_acceleration": "max_acceleration_mps2",
                "allocation_time": "allocation_time_s", "duration_lower_bound": "duration_lower_bound_s",
                "length_lower_bound": "length_lower_bound_m", "length_upper_bound": "length_upper_bound_m"}
_FLIGHT_RENAME = {"id": "flight_id", "runid": "run_id", "trajectoryid": "trajectory_id", "rmse": "rmse_m",
                  "max_error": "max_error_m", "final_error": "final_error_m", "time_to_goal": "time_to_goal_s",
                  "min_clearance": "min_clearance_m", "saturation_time": "saturation_time_s",
                  "wall_time": "wall_time_s"}


@dataclass(frozen=True, eq=False)
class Results:
    """The four tables of a benchmark database (see the module docstring)."""

    runs: object
    progress: object
    trajectories: object
    flights: object


def load(db: str | Path) -> Results:
    """Read a quadplan benchmark database into DataFrames (QuadplanError if it is not one)."""
    pd = lazy.pandas

    check_arg(db, (str, Path), "results.load(db)", "'out/planners.db'")
    db = Path(db)
    check_database(db, create=False)
    conn = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    try:
        # schema 4 keeps the map in quadplan_experiments; a version 3 file (opened read-only, not migrated) in
        # experiments itself
        v4 = conn.execute("SELECT 1 FROM sqlite_master WHERE name = 'quadplan_experiments'").fetchone()
        map_col, join = (("qe.map", "LEFT JOIN quadplan_experiments qe ON qe.experimentid = experiments.id ")
                         if v4 else ("experiments.map", ""))
        # schema 5: the run's [grid] point (a partial Scenario, JSON); older files have none
        has_grid = any(r[1] == "grid" for r in conn.execute("PRAGMA table_info(quadplan_runs)"))
        grid_col = "q.grid" if has_grid else "NULL"
        runs = pd.read_sql(
            "SELECT runs.*, plannerConfigs.name AS planner, plannerConfigs.settings AS settings, experiments.name "
            f"AS experiment, {map_col} AS map, experiments.timelimit AS timelimit, q.outcome AS outcome, "
            f"q.stage AS stage, q.error AS error, q.sweep AS sweep, q.key AS key, {grid_col} AS grid, "
            "enums.description AS status_text "
            "FROM runs JOIN plannerConfigs ON runs.plannerid = plannerConfigs.id JOIN experiments ON "
            f"runs.experimentid = experiments.id {join}LEFT JOIN quadplan_runs q ON q.runid = runs.id LEFT JOIN "
            "enums ON enums.name = 'status' AND enums.value = runs.status", conn)
        progress = pd.read_sql("SELECT runid AS run_id, time AS time_s, best_cost FROM progress ORDER BY runid, time",
                               conn)
        traj = pd.read_sql("SELECT * FROM trajectories", conn)
        flights = pd.read_sql("SELECT * FROM flights", conn)
    except (sqlite3.DatabaseError, pd.errors.DatabaseError) as e:
        raise QuadplanError(f"{db}: not a quadplan benchmark database ({e})") from None
    finally:
        conn.close()
    runs["planner"] = runs["planner"].str.replace("geometric_", "", regex=False)
    runs = runs.drop(columns=["status"]).rename(columns={"status_text": "status", **_RUN_RENAME})
    runs["status"] = runs["status"].str.lower()
    for col in ("solved", "approximate"):
        runs[col] = runs[col].fillna(0).astype(bool)
    runs = runs.drop(columns=[c for c in ("experimentid", "plannerid") if c in runs])
    who = runs[["run_id", "experiment", "planner"]]
    traj = traj.rename(columns=_TRAJ_RENAME).merge(who, on="run_id", how="left")
    flights = flights.rename(columns=_FLIGHT_RENAME).merge(who, on="run_id", how="left")
    _add_variants(runs, traj, flights)
    return Results(runs, progress, traj, flights)


def _add_variants(runs, traj, flights) -> None:
    """The variant (every setting, canonical JSON) and configuration (its label) columns of the three tables."""
    by_run = {r["run_id"]: _variant.run_variant(r["planner"], r.get("grid")) for r in runs.to_dict("records")}
    by_traj = {r["trajectory_id"]: _variant.trajectory_variant(by_run.get(r["run_id"], {}), r)
               for r in traj.to_dict("records")}
    fl = [_variant.flight_variant(by_traj.get(r["trajectory_id"], {}), r) for r in flights.to_dict("records")]
    for table, variants in ((runs, [by_run[i] for i in runs["run_id"]]),
                            (traj, [by_traj[i] for i in traj["trajectory_id"]]), (flights, fl)):
        table["variant"] = [_variant.key(v) for v in variants]
        table["configuration"] = _variant.labels(variants)


def _configuration(table) -> str:
    """The column that names a configuration: 'configuration' in a loaded database, else 'planner'."""
    return "configuration" if "configuration" in table else "planner"


def solver_comparison(res: Results):
    """Per QP instance (trajectories.instance) and back end: status, certified, rel_gap, cost, its ratio to the
    instance's best certified cost (cost_ratio), and a rank by solve time among the certified rows only (they
    agree on the optimum to the certificate's 1e-6; NaN for an uncertified row, which is never ranked). Rows of
    databases older than schema 6 (no instance) are left out."""
    import numpy as np

    t = res.trajectories
    if "instance" not in t:
        return t.iloc[0:0]
    t = t[t["instance"].notna()].copy()
    t["certified"] = t["certified"].fillna(0).astype(bool)
    best = t[t["certified"]].groupby("instance")["cost"].min()
    t["cost_ratio"] = t["cost"] / t["instance"].map(best)
    t["rank"] = np.nan
    c = t["certified"]
    t.loc[c, "rank"] = t[c].groupby("instance")["solve_time_s"].rank(method="min")
    cols = ["instance", "experiment", "planner", "solver", "status", "certified", "rel_gap", "primal_residual",
            "cost", "cost_ratio", "rank", "solver_status", "solve_time_s"]
    return t[[k for k in cols if k in t]].sort_values(["instance", "rank"], na_position="last")


def success_rate(runs, by=None, alpha: float = 0.05):
    """Per group (default: experiment and configuration): runs, solved, rate and its exact (Clopper-Pearson)
    1 - alpha interval (scipy.stats.binomtest(...).proportion_ci(method='exact')), and the planner."""
    pd = lazy.pandas
    from scipy.stats import binomtest

    by = list(by or ("experiment", _configuration(runs)))
    rows = []
    for key, g in runs.groupby(by, sort=True):
        n, k = len(g), int(g["solved"].sum())
        ci = binomtest(k, n).proportion_ci(confidence_level=1 - alpha, method="exact")
        rows.append({**dict(zip(by, key if isinstance(key, tuple) else (key,), strict=True)),
                     **({"planner": g["planner"].iloc[0]} if "planner" in g and "planner" not in by else {}),
                     "runs": n, "solved": k, "rate": k / n, "ci_low": ci.low, "ci_high": ci.high})
    return pd.DataFrame(rows)


def time_to_first_solution(res: Results):
    """Per run: the time (s) of its first finite cost in the progress, else its solve time if it solved, else
    NaN (column first_solution_s, indexed like res.runs)."""
    import numpy as np

    cost = res.progress["best_cost"].astype(float)  # an empty table (no anytime planner) is of dtype object
    first = res.progress[np.isfinite(cost)].groupby("run_id")["time_s"].min()
    cols = ["run_id", "experiment", "planner", *(["configuration"] if "configuration" in res.runs else []),
            "solved", "time_s"]
    out = res.runs[cols].copy()
    out["first_solution_s"] = out["run_id"].map(first)
    out.loc[out["first_solution_s"].isna() & out["solved"], "first_solution_s"] = out["time_s"]
    return out.drop(columns=["time_s"])


def normalised_cost(res: Results):
    """Per solved run: best_cost divided by the best cost any run found for the same problem (experiment),
    so problems with different optimal costs can be pooled (column cost_ratio >= 1)."""
    runs = res.runs[res.runs["solved"]].copy()
    best = runs.groupby("experiment")["best_cost"].transform("min")
    runs["cost_ratio"] = runs["best_cost"] / best
    return runs[["run_id", "experiment", "planner", *(["configuration"] if "configuration" in runs else []),
                 "best_cost", "cost_ratio"]]


def summary(res: Results, alpha: float = 0.05):
    """Per problem and configuration: runs, success rate with its interval, median solve time, median time to
    the first solution, median best cost and median cost ratio (normalised_cost), crashes and timeouts."""
    by = ["experiment", _configuration(res.runs)]
    rates = success_rate(res.runs, by=by, alpha=alpha)
    first = time_to_first_solution(res).groupby(by)["first_solution_s"].median()
    ratio = normalised_cost(res).groupby(by)["cost_ratio"].median()
    g = res.runs.groupby(by)
    extra = g.agg(median_time_s=("time_s", "median"), median_best_cost=("best_cost", "median"),
                  crashes=("outcome", lambda s: int((s == RunOutcome.CRASH).sum())),
                  timeouts=("outcome", lambda s: int((s == RunOutcome.TIMEOUT).sum())))
    extra["median_first_solution_s"] = first
    extra["median_cost_ratio"] = ratio
    return rates.merge(extra.reset_index(), on=by)


def baseline_variant(variant: str, baseline: str) -> str:
    """The variant key of the baseline planner run with every other setting of `variant` equal."""
    import json

    return _variant.key({**json.loads(variant), "planner": baseline})


def compare(res: Results, baseline: str, metric: str = "best_cost", alpha: float = 0.05):
    """Each configuration against the baseline planner's run with the same other settings, per problem:
    two-sided Mann-Whitney U, Holm-corrected over all comparisons (statsmodels.stats.multitest.multipletests),
    with the rank-biserial effect size (positive: the configuration's values tend to be larger)."""
    pd = lazy.pandas
    from scipy.stats import mannwhitneyu
    from statsmodels.stats.multitest import multipletests

    cfg = _configuration(res.runs)
    rows = []
    for exp, g in res.runs.groupby("experiment"):
        for name, h in g.groupby(cfg):
            if h["planner"].iloc[0] == baseline:
                continue
            if "variant" in h:  # like with like: the baseline with this configuration's other settings
                base = g.loc[g["variant"] == baseline_variant(h["variant"].iloc[0], baseline), metric].dropna()
            else:
                base = g.loc[g["planner"] == baseline, metric].dropna()
            x = h[metric].dropna()
            if len(x) == 0 or len(base) == 0:
                continue
            u, p = mannwhitneyu(x, base, alternative="two-sided")
            rows.append({"experiment": exp, **({cfg: name} if cfg != "planner" else {}),
                         "planner": h["planner"].iloc[0], "baseline": baseline, "n": len(x),
                         "n_baseline": len(base), "median": x.median(), "median_baseline": base.median(),
                         "u": u, "p": p, "rank_biserial": 2 * u / (len(x) * len(base)) - 1})
    out = pd.DataFrame(rows)
    if len(out):
        reject, adjusted, _, _ = multipletests(out["p"], alpha=alpha, method="holm")
        out["p_holm"], out["significant"] = adjusted, reject
    return out
