"""One isolated run: `python -m quadplan.bench.child` reads a RunSpec (JSON) on stdin and prints the result
(JSON) as its last line. A fresh interpreter per run, so OMPL's seed always takes effect and a planner that
kills its process only loses that run."""

from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import replace

from ..errors import ConfigError, PlanningError
from ..flight import FlightSettings
from ..pipeline import Scenario, merge, run
from ..schema import dump, load
from ..trajectory import TrajectorySettings
from ..trajectory.solvers import ModelCache
from ..world import load_world


def _num(v):
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def variant_settings(v: dict, vmax: float, amax: float) -> dict:
    """A trajectory variant of a sweep (config.TrajVariant as a dict) as TrajectorySettings keys."""
    out = {"qp": {"degree": v["degree"], "minimize": v["minimize"], "corridor": v["corridor"]},
           "solver": v["solver"], "vmax": vmax, "amax": amax}
    if v.get("continuity") is not None:
        out["qp"]["continuity"] = v["continuity"]
    if v.get("time_allocation") is not None:
        out["time_allocation"] = v["time_allocation"]
    if v.get("time_weight") is not None:
        out["time_weight"] = v["time_weight"]
    return out


STAGE_MARK = "quadplan-stage "


def _stage(name: str) -> None:
    """Say on stderr which stage starts, so a run that crashes or hangs is reported with its stage."""
    sys.stderr.write(f"{STAGE_MARK}{name}\n")
    sys.stderr.flush()


def last_stage(log: str) -> str | None:
    """The stage a run's log last entered (None before planning started)."""
    marks = [ln[len(STAGE_MARK):].strip() for ln in log.splitlines() if ln.startswith(STAGE_MARK)]
    return marks[-1] if marks else None


def run_hook(spec: dict) -> None:
    """QUADPLAN_RUN_HOOK=module:function: call function(spec) in the run's own process before it starts (for
    tracing, profiling or fault injection: the harness's tests make a planner kill its process this way)."""
    target = os.environ.get("QUADPLAN_RUN_HOOK")
    if not target:
        return
    import importlib

    module, _, name = target.partition(":")
    getattr(importlib.import_module(module), name or "hook")(spec)


def run_spec(spec: dict) -> dict:
    """Execute a RunSpec dict: plan, then every trajectory variant, then every flight of each."""
    run_hook(spec)
    source = f"run {spec['key']}"
    grid = json.loads(spec["grid"]) if spec.get("grid") else {}  # a [grid] point: a partial Scenario
    scen = load(Scenario, merge({"world": spec["map"], "robot": {"half_extents": spec["half_extents"],
                                                                 "margin": spec["margin"]},
                                 "query": {"start": spec["start"], "goal": spec["goal"]},
                                 "planning": {"planner": spec["planner"], "time_limit": spec["time_limit"],
                                              "iterations": spec["iterations"], "seed": spec["seed"],
                                              "tree": False},
                                 "stages": ["plan"]}, grid), source)
    world = load_world(spec["map"])
    _stage("plan")
    res = run(scen, world=world)  # the pipeline sequences and judges every stage, here as in the CLI
    pr = res.plan
    if pr is None:  # planning raised (a bad input the sweep's checks let through): the harness records it
        raise PlanningError(res.error)
    out = {
        "plan": {
            "time": pr.time, "status": pr.status_code, "solved": int(pr.solved),
            "approximate_solution": int(pr.status == "approximate solution"),
            "solution_length": _num(pr.raw_length) if pr.solved else None,
            "solution_segments": len(pr.raw_path) - 1 if pr.solved else None,
            "simplified_solution_length": _num(pr.length) if pr.solved else None,
            "simplified_solution_segments": len(pr.path) - 1 if pr.solved else None,
            "simplification_time": pr.simplify_time, "best_cost": _num(pr.cost) if pr.solved else None,
            "iterations": pr.iterations, "state_checks": pr.state_checks, "edge_checks": pr.edge_checks,
            "seeded": int(pr.seeded), "settings": pr.settings,
        },
        "progress": [[float(t), _num(c)] for t, c in pr.cost_history],
        "trajectories": [],
    }
    if "trajectory" not in spec["stages"] or not pr.solved:
        return out
    cache = ModelCache()
    for v in spec["trajectories"]:
        extra = json.loads(v["settings"]) if v.get("settings") else {}  # the variant's [grid] trajectory keys
        ts = load(TrajectorySettings, merge(variant_settings(v, spec["vmax"], spec["amax"]), extra), source)
        s2 = replace(scen, trajectory=ts, stages=("plan", "trajectory"))
        _stage("trajectory")
        try:
            r2 = run(s2, cache, path=pr, world=world)  # this plan, optimised this way
        except ConfigError as e:  # a setting this variant cannot honour: its row says so, the sweep goes on
            out["trajectories"].append({**v, "status": f"error: {e}"[:200], "flights": [],
                                        "stage_settings": json.dumps(dump(ts), sort_keys=True)})
            continue
        tr = r2.trajectory
        if tr is None:  # a failed variant is a row with its error, the sweep goes on
            out["trajectories"].append({**v, "status": f"error: {r2.error}"[:200], "flights": [],
                                        "stage_settings": json.dumps(dump(ts), sort_keys=True)})
            continue
        row = {**v, "settings": v.get("settings") or None, "status": tr.status, "cost": _num(tr.cost),
               "solve_time": tr.solve_time,
               "model_time": tr.model_time, "iterations": tr.iterations,
               "duration": tr.trajectory.duration if tr.ok else None,
               "max_violation_mm": _num(tr.max_violation_mm), "collides": int(tr.collides) if tr.ok else None,
               "max_speed": _num(tr.max_speed), "max_acceleration": _num(tr.max_acceleration),
               "segments": tr.corridor.n_boxes, "time_allocation": tr.allocation, "resolves": tr.resolves,
               "allocation_time": tr.allocation_time, "certified": int(tr.certified),
               "rel_gap": _num(tr.certificate.gap) if tr.certificate else None,
               "primal_residual": _num(tr.certificate.primal_residual) if tr.certificate else None,
               "solver_status": tr.solver_status or None, "instance": tr.instance or None,
               "stage_settings": json.dumps(dump(ts), sort_keys=True),
               "duration_lower_bound": _num(tr.duration_lower_bound), "duration_gap": _num(tr.duration_gap),
               "length_lower_bound": _num(tr.bound.length.lower + tr.bound.legs) if tr.bound else None,
               "length_upper_bound": _num(tr.bound.length.upper + tr.bound.legs) if tr.bound else None,
               "flights": []}
        if "flight" in spec["stages"] and tr.ok:
            for veh, ctl, *more in spec["flights"]:
                extra = json.loads(more[0]) if more and more[0] else {}  # the flight's [grid] keys
                fs = load(FlightSettings, merge({"vehicle": veh, "controller": ctl}, extra), source)
                s3 = replace(s2, flight=fs, stages=("plan", "trajectory", "flight"))
                flown = json.dumps(dump(fs), sort_keys=True)  # every flight setting: the flight's variant
                _stage("flight")
                t0 = time.perf_counter()
                r3 = run(s3, trajectory=tr, world=world)  # this trajectory, flown by this vehicle
                fr = r3.flight
                if fr is None:  # a failed flight is a flight row with its error, not a planner crash
                    row["flights"].append({"vehicle": veh, "controller": ctl, "settings": more[0] if more else None,
                                           "stage_settings": flown, "status": f"error: {r3.error}"[:200],
                                           "wall_time": time.perf_counter() - t0})
                    continue
                m = fr.metrics
                row["flights"].append({"vehicle": veh, "controller": ctl, "settings": more[0] if more else None,
                                       "stage_settings": flown, "status": fr.status,
                                       "rmse": _num(m["rmse"]), "max_error": _num(m["max_error"]),
                                       "final_error": _num(m["final_error"]), "time_to_goal": m["time_to_goal"],
                                       "collided": int(m["collided"]), "min_clearance": _num(m["min_clearance"]),
                                       "saturation_time": m["saturation_time"],
                                       "control_effort": _num(m["control_effort"]),
                                       "wall_time": time.perf_counter() - t0})
        out["trajectories"].append(row)
    return out


def main() -> None:
    spec = json.loads(sys.stdin.read())
    result = run_spec(spec)
    sys.stdout.write("\n" + json.dumps(result) + "\n")
    sys.stdout.flush()
    os._exit(0)  # skip interpreter teardown (OMPL objects are gone already; this is only faster)


if __name__ == "__main__":
    main()
