"""The one door to quadplan's heavy third-party modules: `lazy.cvxpy` imports cvxpy on first attribute access.

Importing any quadplan module costs none of them; a command pays for a module when it first reads it (cvxpy
~1 s, OMPL's bindings ~0.1 s, matplotlib ~0.3 s, pandas ~0.4 s, pydantic ~0.1 s, dask.distributed ~1 s, python-fcl
~0.1 s on this project's machine). No other quadplan module imports these (tests/test_imports.py checks it):

    from ._lazy import lazy
    cp = lazy.cvxpy                 # the cvxpy module itself, imported now (once: sys.modules keeps it)
    plt = lazy.pyplot

The names and the modules they stand for are MODULES; an unknown name is an AttributeError naming the known
ones. Nothing is stored here: Python's own module cache is the only state. lazy_module(name) is a module alias
that imports on first use (scipy.sparse for the trajectory stage's modules, which `plan` imports but never runs).
"""

from __future__ import annotations

import importlib
from types import ModuleType

MODULES = {
    "cvxpy": "cvxpy",
    "ompl_base": "ompl.base",
    "ompl_geometric": "ompl.geometric",
    "ompl_util": "ompl.util",
    "matplotlib": "matplotlib",
    "pyplot": "matplotlib.pyplot",
    "mpl_animation": "matplotlib.animation",
    "mpl_backend_agg": "matplotlib.backends.backend_agg",
    "mpl_collections": "matplotlib.collections",
    "mplot3d_art3d": "mpl_toolkits.mplot3d.art3d",
    "pandas": "pandas",
    "pydantic": "pydantic",
    "pydantic_core_schema": "pydantic_core.core_schema",
    "distributed": "distributed",
    "fcl": "fcl",
    "plotly_go": "plotly.graph_objects",
    "plotly_offline": "plotly.offline",
}


class _Lazy:
    """Attribute access imports: lazy.NAME is importlib.import_module(MODULES[NAME])."""

    __slots__ = ()

    def __getattr__(self, name: str) -> ModuleType:
        try:
            module = MODULES[name]
        except KeyError:
            raise AttributeError(f"quadplan._lazy has no module {name!r}; it has {', '.join(MODULES)}") from None
        return importlib.import_module(module)

    def __dir__(self) -> list[str]:
        return sorted(MODULES)


lazy = _Lazy()


class _LazyModule(ModuleType):
    """Stands for a module, importing it on the first attribute read (its names then copied in, so later reads
    cost a plain attribute's; a name the module gains later is read from it)."""

    def __getattr__(self, attr: str):
        module = importlib.import_module(self.__name__)
        self.__dict__.update({k: v for k, v in vars(module).items() if k not in ("__name__", "__spec__")})
        return getattr(module, attr)


def lazy_module(name: str) -> ModuleType:
    """A module-level alias that imports `name` only when first used: `sp = lazy_module("scipy.sparse")` in a
    module whose functions use scipy.sparse but whose import (by a command that never calls them: `plan`
    imports the trajectory stage's modules) must not pay its ~0.2 s. For the modules not in MODULES."""
    return _LazyModule(name)


__all__ = ["MODULES", "lazy", "lazy_module"]
