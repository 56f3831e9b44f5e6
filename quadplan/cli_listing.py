"""`quadplan planners`, `solvers` and `controllers`: each prints its registry (names, parameters, loops)."""

from __future__ import annotations


def _cmd_planners(args) -> int:
    from .planning import describe_planners

    for name, params in describe_planners():
        print(name)
        for key, typ, default in params:
            print(f"    {key:38s} {typ:6s} default {default}")
    from .planning.registry import BOX_SAMPLING

    print(f"\nsampler=boxes (draw from the exact free-space boxes) works with {', '.join(BOX_SAMPLING)}; the\n"
          "other OMPL planners draw from the state space's sampler, which OMPL 2.0.1's Python bindings cannot "
          "replace.")
    return 0


def _cmd_solvers(args) -> int:
    from .trajectory import solver_names

    print("\n".join(solver_names()))
    return 0


def _cmd_controllers(args) -> int:
    from .flight.controllers import REGISTRY, load_gains

    for name, c in REGISTRY.items():
        print(name)
        print(f"    loops ([rates] keys, Hz)                {', '.join(c.loops)}")
        print(f"    gains                                   {c.gains_type.__name__}: "
              f"{' '.join(f'[{s}]' for s in c.sections)} [rates]")
        for veh, gains in c.default_gains.items():
            g = load_gains(gains, name)
            rates = ", ".join(f"{k} {v:g}" for k, v in g.rates.items())
            print(f"    default gains on {veh:22s} {gains} ({rates} Hz)")
    return 0
