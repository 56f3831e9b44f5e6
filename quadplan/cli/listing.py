"""`quadplan planners`, `solvers` and `controllers`: each prints its registry (names, parameters, loops)."""

from __future__ import annotations


def _cmd_planners(args) -> int:
    import json

    from ..planning import describe_planners
    from ..planning.registry import planner_info

    rows = []
    for name, params in describe_planners():
        i = planner_info(name)
        rows.append({"name": name, "family": i.family, "spaces": list(i.spaces), "objectives": list(i.objectives),
                     "iterations": i.iterations, "goal_tolerance": i.goal_tolerance, "box_sampling": i.box_sampling,
                     "deterministic": i.deterministic, "ompl_class": i.ompl_class or None,
                     "multithreaded": i.multithreaded, "tree": i.tree, "needs_decomposition": i.needs_decomposition,
                     "proves_infeasible": i.proves_infeasible, "summary": i.summary,
                     "params": [{"key": k, "type": t, "default": d} for k, t, d in params]})
    if getattr(args, "json", False):
        print(json.dumps(rows, indent=2, default=str))
        return 0
    for r in rows:
        print(r["name"])
        for p in r["params"]:
            print(f"    {p['key']:38s} {p['type']:6s} default {p['default']}")
    box = [r["name"] for r in rows if r["box_sampling"]]
    print(f"\nsampler=boxes (draw from the exact free-space boxes) works with {', '.join(box)}; the\n"
          "other OMPL planners draw from the state space's sampler, which OMPL 2.0.1's Python bindings cannot "
          "replace.")
    return 0


def _cmd_solvers(args) -> int:
    import json

    from ..trajectory.solvers import BACKENDS, solver_names

    names = solver_names()  # loads the plugins (which may register back ends) before BACKENDS is read
    rows = [{"name": n, "inequalities": BACKENDS[n].inequalities, "cones": BACKENDS[n].cones,
             "time_limit": BACKENDS[n].honours_time_limit(), "allocation": BACKENDS[n].allocation,
             "note": BACKENDS[n].note} for n in names]
    if getattr(args, "json", False):
        print(json.dumps(rows, indent=2))
        return 0
    yes = {True: "yes", False: "-"}
    print(f"{'name':16s} {'inequalities':12s} {'cones':5s} {'time limit':10s} {'allocation':10s} note")
    for r in rows:
        print(f"{r['name']:16s} {yes[r['inequalities']]:12s} {yes[r['cones']]:5s} {yes[r['time_limit']]:10s} "
              f"{r['allocation']:10s} {r['note']}")
    return 0


def _cmd_controllers(args) -> int:
    import json

    from ..flight.controllers import controller, controller_names, load_gains

    records = [controller(n) for n in controller_names()]  # the plugins' included
    if getattr(args, "json", False):
        rows = [{"name": c.name, "loops": list(c.loops), "gains_type": c.gains_type.__name__,
                 "sections": list(c.sections), "summary": c.summary, "module": c.module,
                 "default_gains": {veh: {"file": gains, "rates_hz": dict(load_gains(gains, c.name).rates)}
                                   for veh, gains in c.default_gains.items()}} for c in records]
        print(json.dumps(rows, indent=2, default=str))
        return 0
    for c in records:
        print(c.name + (f"  ({c.summary})" if c.summary else ""))
        print(f"    loops ([rates] keys, Hz)                {', '.join(c.loops) or '(every step)'}")
        print(f"    gains                                   {c.gains_type.__name__}: "
              f"{' '.join(f'[{s}]' for s in c.sections)}")
        for veh, gains in c.default_gains.items():
            g = load_gains(gains, c.name)
            rates = ", ".join(f"{k} {v:g}" for k, v in g.rates.items())
            print(f"    default gains on {veh:22s} {gains} ({rates} Hz)")
    return 0
