"""The stage commands of the CLI (plan, traj, fly, run): each builds its Scenario from the options
(args.scenario_from_args, validated by the schema), hands it and any given path or trajectory to
pipeline.run (the one place that sequences the stages and decides failure), writes each stage's files through
its I/O module and prints one summary. Exit 0: every stage succeeded; 1: a stage ran and failed; 2 (a
QuadplanError, cli.py): bad input, refused before any work."""

from __future__ import annotations

import gc

from ..errors import ConfigError
from ..files_in import read_json
from ..flight.files import write_flight
from ..outputs import check_out
from ..pipeline import run
from ..planning.files import read_path_csv, write_plan
from ..run_files import write_run, write_run_json
from ..schema import dump
from ..status import BoundStatus
from ..trajectory import Trajectory
from ..trajectory.files import write_traj
from ..trajectory.optimise import QPInstance, cost_unit
from ..viz.background import FigurePool
from .args import check_rate, scenario_from_args


def _print_summary(args, text: str, data: dict) -> None:
    from ..outputs import json_text

    if args.quiet:
        return
    if args.json:  # strict JSON, as the files (a NaN is null)
        print(json_text(data), end="")
    else:
        print(text)


def default_out(source: str):
    """out/<map or scenario stem>-<date>-<time> (a second's precision; -2, -3, ... when taken)."""
    import time
    from pathlib import Path

    stem = Path(str(source)).stem or "run"
    base = Path("out") / f"{stem}-{time.strftime('%Y%m%d-%H%M%S')}"
    out, k = base, 2
    while out.exists():
        out, k = base.with_name(f"{base.name}-{k}"), k + 1
    return out


def _given(args):
    """What the options give instead of planning or optimising: a path (--path path.csv), a trajectory
    (--trajectory trajectory.json) and/or the piece durations to solve at (--durations trajectory.json)."""
    path = getattr(args, "path", None)
    traj = getattr(args, "trajectory", None)
    if path and traj:
        raise ConfigError(f"--path {path} and --trajectory {traj}: give one (a path is optimised, a trajectory "
                          "flown)")
    given = {}
    if path:
        given["path"] = read_path_csv(path)
    if traj or getattr(args, "durations", None):
        if traj:
            given["trajectory"] = Trajectory.load(traj)
        if getattr(args, "durations", None):
            given["durations"] = _durations(args.durations)
    return given


def _durations(path):
    """--durations FILE: the QP instance FILE's run solved (trajectory.json's "instance": its settings,
    durations and limit sub-intervals), else (a file without one) just its piece durations."""

    traj = Trajectory.load(path)
    data = read_json(path, "trajectory.json")
    if isinstance(data, dict) and "instance" in data:
        return QPInstance.from_dict(data["instance"], str(path))
    return traj.durations


def _execute(args, stages: tuple[str, ...] | None):
    """Scenario from the options (refused before any work), then the pipeline on it and the given inputs. With
    --durations of a file that carries its QP instance, the instance's trajectory settings are the base and the
    options typed override them (--solver: another back end on the same instance)."""
    check_out(getattr(args, "out", None))
    given = _given(args)
    inst = given.get("durations")
    base = {"trajectory": dump(inst.settings)} if isinstance(inst, QPInstance) else None
    scen = scenario_from_args(args, stages, getattr(args, "tree", True), base=base)
    return run(scen, isolate=True, **given)


def plan_text(res, source: str) -> str:
    """One line of a plan's numbers."""
    return (f"{res.planner} on {source}: {res.status}, length {res.length:.3f} m ({len(res.path)} waypoints; "
            f"raw {res.raw_length:.3f} m), {res.time:.3f} s, {res.iterations} iterations, {res.state_checks} "
            f"state / {res.edge_checks} edge checks")


def _bound_text(res) -> str:
    """' (1.141 x the certified lower bound 11.94 s)', or nothing without a bound."""
    b = res.bound
    if b is None or not b.duration > 0:
        return ""
    what = "certified lower bound" if b.length.status in BoundStatus.CERTIFIED else "lower bound (straight line)"
    return f" ({res.duration_gap:.3f} x the {what} {b.duration:.2f} s)"


def trajectory_text(res, source: str) -> str:
    """One line of a trajectory's numbers, then its recovery log."""
    text = (f"{res.solver} on {source}: {res.status}, {res.corridor.n_boxes} pieces, "
            + (f"duration {res.trajectory.duration:.2f} s{_bound_text(res)}, "
               f"cost {res.cost:.4g} {cost_unit(res.settings.qp)}, "
               f"max violation "
               f"{res.max_violation_mm:.3g} mm, max speed {res.max_speed:.3f} m/s, max acc "
               f"{res.max_acceleration:.3f} m/s^2, solver {1e3 * res.solve_time:.1f} ms, modelling "
               f"{1e3 * res.model_time:.1f} ms" if res.ok else "no trajectory"))
    return "\n".join([text, *(f"  {a}" for a in res.attempts)])


def flight_summary(res) -> str:
    """One line of flight metrics."""
    m = res.metrics
    return (f"{res.controller} on {res.vehicle} ({res.gains}): {res.status}, RMSE {100 * m['rmse']:.2f} cm, "
            f"max error {100 * m['max_error']:.2f} cm, flight {m['flight_time']:.2f} s, saturated "
            f"{m['saturation_time']:.2f} s, " + (f"collided {m['collided']}, min clearance {m['min_clearance']:.3f} m, "
                                                 if "collided" in m else "")
            + f"{m['sim_speed']:.0f} x real time")


def _report_stages(args, res, rate: float) -> int:
    """Print what each stage that ran gave, write its files under --out, and the exit status (0 / 1)."""
    source = res.world.source
    lines = [] if args.quiet or args.json else [f"note: {n}" for n in res.notes]
    files, data = [], None  # the last stage's numbers; the run's summary (a dump of the scenario) only without one
    if res.plan is not None:
        lines.append(plan_text(res.plan, source))
        data = res.plan.summary()
        if args.out:
            files += write_plan(res.plan, args.out, {"map": source})
    if res.trajectory is not None:
        lines.append(trajectory_text(res.trajectory, source))
        data = res.trajectory.summary()
        if args.out:
            files += write_traj(res.trajectory, args.out, rate)
    if res.flight is not None:
        lines.append(flight_summary(res.flight))
        data = dict(res.flight.metrics)
        if args.out:
            files += write_flight(res.flight, args.out)
    if args.out and "flight" in res.scenario.stages:  # fly: why it failed, for a script (as run writes it)

        files += write_run_json(res, args.out)
    if files:
        lines.append(f"wrote {', '.join(str(f) for f in files)}")
    if not res.ok:
        lines.append(failed_line(res))
    _print_summary(args, "\n".join(lines), res.summary() if data is None else data)
    _quiet_failure(args, res)
    return 0 if res.ok else 1


def failed_line(res) -> str:
    """'FAILED: why' of a run that failed (the one line an exit 1 prints, --quiet or not)."""
    return f"FAILED: {str(res.error).removeprefix('failed: ')}"


def _quiet_failure(args, res) -> None:
    """--quiet prints nothing but, for an exit 1, the one line that says why (on stderr)."""
    import sys

    if args.quiet and not res.ok:
        print(f"quadplan: {failed_line(res)}", file=sys.stderr)


def _cmd_plan(args) -> int:
    return _report_stages(args, _execute(args, ("plan",)), 100.0)


def _cmd_traj(args) -> int:
    rate = check_rate(args.rate)
    return _report_stages(args, _execute(args, ("plan", "trajectory")), rate)


def _cmd_fly(args) -> int:
    rate = check_rate(args.rate)
    return _report_stages(args, _execute(args, ("plan", "trajectory", "flight")), rate)


def run_summary_line(res, timings: bool = True) -> str:
    """One line per run for the terminal (timings=False: only what a seeded, iteration-bounded run repeats)."""
    s = res.summary()
    parts = []
    if res.plan is not None:
        parts.append((f"plan {s['plan_time']:.2f} s, " if timings else f"plan {res.plan.iterations} iterations, ")
                     + f"path {s['path_length']:.1f} m")
    if res.trajectory is not None and res.trajectory.ok:
        unit = cost_unit(res.trajectory.settings.qp)
        parts.append(f"trajectory {s['traj_duration']:.1f} s, cost {s['traj_cost']:.3g} {unit}")
    if res.flight is not None:
        parts.append(f"RMSE {100 * s['rmse']:.2f} cm, max {100 * s['max_error']:.2f} cm, collided {s['collided']}")
    if res.failed_stage:
        parts.append(f"FAILED at {res.failed_stage}: {res.error}")
    return f"{s['map']}: " + ", ".join(parts)


def _cmd_run(args) -> int:
    rate = check_rate(args.rate)
    if args.no_files and args.out:
        raise ConfigError(f"--no-files and --out {args.out}: give one (files under --out, or none)")
    if args.out is None and not args.no_files:  # a run keeps its files by default, in a new folder of its own
        args.out = default_out(args.map)
    check_out(args.out)
    for name in ("speed", "follow", "body_scale"):
        v = getattr(args, name)
        if v is not None and not (0 < v < 1e6):
            raise ConfigError(f"--{name.replace('_', '-')} {v}: must be a number > 0")
    if args.html:
        from importlib.util import find_spec

        if find_spec("plotly") is None:
            raise ConfigError("--html needs plotly: pip install 'quadplan[viz]' (or plotly)")
    scen = scenario_from_args(args, None)  # the scenario's own stages; every option refused before any work
    given = _given(args)
    gc.freeze()  # the heap so far (the imports) is not scanned during the run, nor copied by the forks' collections
    try:
        with FigurePool(workers=2 if args.out else 0) as figures:  # forked now, it imports while we plan
            res = run(scen, isolate=True, **given)
            text = "\n".join([*(f"note: {n}" for n in res.notes), run_summary_line(res)])
            if args.out:
                files = write_run(res, args.out, rate, args.video, args.format, figures=figures, speed=args.speed,
                                  follow=args.follow, body_scale=args.body_scale, html=args.html)
                text += f"\nwrote {len(files)} files under {args.out}"
    finally:
        gc.unfreeze()  # collectable again (main() called in a process that goes on: a test, a notebook)
    _print_summary(args, text, res.summary())
    _quiet_failure(args, res)
    return 0 if res.ok else 1
