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
from ..status import PlanStatus
from ..trajectory import TrajectorySettings
from ..trajectory.solvers import ModelCache
from ..world import load_world
from .variant import variant_settings


def _num(v):
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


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


def import_parts(parts) -> None:
    """Import the modules the sweep's parts were registered in (config.RunSpec.parts: (module, file) pairs), so a
    part registered in the sweep's own process (a notebook's module) is known in this one: by name where that
    finds the same file, else from the file."""
    import importlib
    import importlib.util
    from pathlib import Path

    for name, file in parts:
        if name in sys.modules:
            continue
        try:
            found = importlib.util.find_spec(name)
        except (ImportError, ValueError):
            found = None
        if found is not None and found.origin and Path(found.origin).resolve() == Path(file).resolve():
            importlib.import_module(name)
            continue
        spec = importlib.util.spec_from_file_location(name, file)
        if spec is None or spec.loader is None:
            raise ConfigError(f"cannot import {file} (module {name}), where a part of this sweep was registered")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            sys.modules.pop(name, None)
            raise


def _scenario(spec: dict, source: str):
    """The run's Scenario (planning only): the RunSpec's problem and budget, under its [grid] point."""

    grid = json.loads(spec["grid"]) if spec.get("grid") else {}  # a [grid] point: a partial Scenario
    return load(Scenario, merge({"world": spec["map"], "robot": {"half_extents": spec["half_extents"],
                                                                 "margin": spec["margin"]},
                                 "query": {"start": spec["start"], "goal": spec["goal"]},
                                 "planning": {"planner": spec["planner"], "time_limit": spec["time_limit"],
                                              "iterations": spec["iterations"], "seed": spec["seed"],
                                              "tree": False},
                                 "stages": ["plan"]}, grid), source)


def _plan_row(pr) -> dict:
    """A planning result as the runs table's attributes (OMPL's names)."""
    return {
        "time": pr.time, "status": pr.status_code, "solved": int(pr.solved),
        "approximate_solution": int(pr.status == PlanStatus.APPROXIMATE),
        "solution_length": _num(pr.raw_length) if pr.solved else None,
        "solution_segments": len(pr.raw_path) - 1 if pr.solved else None,
        "simplified_solution_length": _num(pr.length) if pr.solved else None,
        "simplified_solution_segments": len(pr.path) - 1 if pr.solved else None,
        "simplification_time": pr.simplify_time, "best_cost": _num(pr.cost) if pr.solved else None,
        "iterations": pr.iterations, "state_checks": pr.state_checks, "edge_checks": pr.edge_checks,
        "seeded": int(pr.seeded), "settings": pr.settings,
    }


def _settings_row(v: dict, ts) -> dict:
    """A trajectory row's setting columns (one per settings record, generated) and the variant's own spelling
    of its axes; stage_settings: every setting, as JSON (the row's variant)."""
    from ..schema import column_values

    return {**column_values(ts), **v, "settings": v.get("settings") or None,
            "stage_settings": json.dumps(dump(ts), sort_keys=True)}


def _traj_row(v: dict, ts, tr) -> dict:
    """A trajectory result as a trajectories row (its settings' columns, then its outcome)."""
    cert, bound = tr.certificate, tr.bound
    return {**_settings_row(v, ts), "status": tr.status, "cost": _num(tr.cost), "solve_time": tr.solve_time,
            "model_time": tr.model_time, "iterations": tr.iterations,
            "duration": tr.trajectory.duration if tr.ok else None,
            "max_violation_mm": _num(tr.max_violation_mm), "collides": int(tr.collides) if tr.ok else None,
            "max_speed": _num(tr.max_speed), "max_acceleration": _num(tr.max_acceleration),
            "segments": tr.corridor.n_boxes, "time_allocation": tr.allocation, "resolves": tr.resolves,
            "allocation_time": tr.allocation_time, "certified": int(tr.certified),
            "rel_gap": _num(cert.gap) if cert else None,
            "primal_residual": _num(cert.primal_residual) if cert else None,
            "solver_status": tr.solver_status or None, "instance": tr.instance or None,
            "duration_lower_bound": _num(tr.duration_lower_bound), "duration_gap": _num(tr.duration_gap),
            "length_lower_bound": _num(bound.length.lower + bound.legs) if bound else None,
            "length_upper_bound": _num(bound.length.upper + bound.legs) if bound else None, "flights": []}


def _flight_row(fs, grid: str | None, fr, error: str | None, wall: float) -> dict:
    """A flight (or its error) as a flights row: its settings' columns, then its outcome."""
    from ..schema import column_values

    row = {**column_values(fs), "settings": grid, "stage_settings": json.dumps(dump(fs), sort_keys=True),
           "wall_time": wall}
    if fr is None:
        return {**row, "status": f"error: {error}"[:200]}
    m = fr.metrics
    return {**row, "status": fr.status, "rmse": _num(m["rmse"]), "max_error": _num(m["max_error"]),
            "final_error": _num(m["final_error"]), "time_to_goal": m["time_to_goal"],
            "collided": int(m["collided"]), "min_clearance": _num(m["min_clearance"]),
            "saturation_time": m["saturation_time"], "control_effort": _num(m["control_effort"])}


def _fly_all(spec: dict, s2, tr, world, source: str) -> list[dict]:
    """Every flight of the spec, of this trajectory: a row each (a failed flight is a row with its error)."""
    from ..pipeline import merge
    from ..schema import load

    rows = []
    for veh, ctl, *more in spec["flights"]:
        extra = json.loads(more[0]) if more and more[0] else {}  # the flight's [grid] keys
        fs = load(FlightSettings, merge({"vehicle": veh, "controller": ctl}, extra), source)
        s3 = replace(s2, flight=fs, stages=("plan", "trajectory", "flight"))
        _stage("flight")
        t0 = time.perf_counter()
        r3 = run(s3, trajectory=tr, world=world)  # this trajectory, flown by this vehicle
        rows.append(_flight_row(fs, more[0] if more else None, r3.flight, r3.error, time.perf_counter() - t0))
    return rows


def run_spec(spec: dict) -> dict:
    """Execute a RunSpec dict: import the modules its parts were registered in, then plan, then every trajectory
    variant, then every flight of each."""
    from ..pipeline import merge
    from ..schema import load

    import_parts(spec.get("parts") or ())
    run_hook(spec)
    source = f"run {spec['key']}"
    scen = _scenario(spec, source)
    world = load_world(spec["map"])
    _stage("plan")
    res = run(scen, world=world)  # the pipeline sequences and judges every stage, here as in the CLI
    pr = res.plan
    if pr is None:  # planning raised (a bad input the sweep's checks let through): the harness records it
        raise PlanningError(res.error)
    out = {"plan": _plan_row(pr), "progress": [[float(t), _num(c)] for t, c in pr.cost_history],
           "trajectories": []}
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
            out["trajectories"].append({**_settings_row(v, ts), "status": f"error: {e}"[:200], "flights": []})
            continue
        tr = r2.trajectory
        if tr is None:  # a failed variant is a row with its error, the sweep goes on
            out["trajectories"].append({**_settings_row(v, ts), "status": f"error: {r2.error}"[:200],
                                        "flights": []})
            continue
        row = _traj_row(v, ts, tr)
        if "flight" in spec["stages"] and tr.ok:
            row["flights"] = _fly_all(spec, s2, tr, world, source)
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
