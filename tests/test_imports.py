"""The import rules (issue 36 item 5, issue 38 item 1): quadplan's modules import each other at module level
without a circle, function-local imports of the package's own modules are at most 3 per 1,000 lines, heavy
third-party modules are reached only through quadplan._lazy, and a `plan` imports neither cvxpy nor matplotlib.

The graph is read from the sources with ast (every import statement outside a function or class body, an
`if TYPE_CHECKING:` block excepted), a name taken from a lazy_loader package resolved to the submodule it comes
from; the sys.modules checks run the real command in a fresh interpreter."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "quadplan"
HEAVY = ("cvxpy", "ompl", "matplotlib", "mpl_toolkits", "pandas", "pydantic", "pydantic_core", "dask", "distributed",
         "fcl", "plotly")


def _name(f: Path) -> str:
    parts = list(f.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _sources() -> dict[str, tuple[Path, ast.Module]]:
    return {_name(f): (f, ast.parse(f.read_text(encoding="utf-8"))) for f in sorted(PACKAGE.rglob("*.py"))}


def _lazy_attrs(tree: ast.Module) -> dict[str, str]:
    """A lazy_loader package's names -> the submodule each comes from (its attach(submod_attrs={...}))."""
    out = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "attach":
            for kw in node.keywords:
                if kw.arg == "submod_attrs":
                    for sub, names in ast.literal_eval(kw.value).items():
                        out.update({n: sub for n in names})
    return out


def _module_level(tree: ast.Module):
    """The import statements executed when the module is imported (not those in functions or classes, nor
    those under `if TYPE_CHECKING:`)."""
    todo = list(tree.body)
    while todo:
        node = todo.pop()
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        elif isinstance(node, ast.If):
            if not (isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING"):
                todo += node.body + node.orelse
        elif isinstance(node, ast.Try):
            todo += node.body + node.orelse + node.finalbody + [s for h in node.handlers for s in h.body]
        elif isinstance(node, ast.With):
            todo += node.body


def _absolute(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - node.level + 1]
    return ".".join(base + ([node.module] if node.module else []))


def import_graph() -> dict[str, set[str]]:
    """quadplan's modules -> the package modules importing it runs (module level, transitively resolved through
    lazy_loader packages to the submodule a name comes from)."""
    src = _sources()
    lazy = {m: _lazy_attrs(t) for m, (f, t) in src.items() if f.name == "__init__.py"}
    graph: dict[str, set[str]] = {}
    for m, (f, tree) in src.items():
        edges = set()
        for node in _module_level(tree):
            if isinstance(node, ast.Import):
                targets = [(a.name, None) for a in node.names]
            elif node.level:
                targets = [(_absolute(m, f.name == "__init__.py", node), a.name) for a in node.names]
            else:
                targets = [(node.module or "", a.name) for a in node.names]
            for target, name in targets:
                if not target.startswith("quadplan"):
                    continue
                parts = target.split(".")
                ancestors = {".".join(m.split(".")[:k]) for k in range(1, m.count(".") + 1)}  # imported first
                edges |= ({".".join(parts[:k]) for k in range(1, len(parts) + 1)} & set(src)) - ancestors
                if name is not None and f"{target}.{name}" in src:
                    edges.add(f"{target}.{name}")
                elif name is not None and name in lazy.get(target, {}):
                    edges.add(f"{target}.{lazy[target][name]}")
        graph[m] = edges - {m}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def local_imports() -> tuple[int, int, list[str]]:
    """(function-local imports of the package's own modules, lines of the package, where each is)."""
    count, lines, where = 0, 0, []
    for m, (f, tree) in _sources().items():
        lines += f.read_text(encoding="utf-8").count("\n")
        seen = set()
        for fn in ast.walk(tree):
            if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for node in ast.walk(fn):
                own = (isinstance(node, ast.ImportFrom) and (node.level or (node.module or "").startswith("quadplan"))
                       or isinstance(node, ast.Import) and any(a.name.startswith("quadplan") for a in node.names))
                if own and id(node) not in seen:
                    seen.add(id(node))
                    count += 1
                    where.append(f"{m}:{node.lineno}")
    return count, lines, where


def test_no_import_circle():
    assert cycles(import_graph()) == []


def test_graph_finds_a_circle():
    """The check itself: a circle through a lazy_loader name and a relative import is found."""
    g = {"quadplan.a": {"quadplan.b"}, "quadplan.b": {"quadplan.c"}, "quadplan.c": {"quadplan.a"}, "quadplan.d": set()}
    assert cycles(g) == [["quadplan.a", "quadplan.b", "quadplan.c"]]
    graph = import_graph()
    assert "quadplan.world.formats" in graph["quadplan.pipeline"]  # `from .world import load_world`, resolved


# the layers (DESIGN.md): a module imports only from lower layers (its own area aside); rank 0 is the shared base
# (errors, schema, tomlfile, outputs, _lazy, _kernel_cache, ...), which imports nothing above it
LAYERS = {"world": 1, "planning": 2, "trajectory": 2, "flight": 3, "pipeline": 4, "viz": 4, "run_files": 5, "bench": 5,
          "results": 6, "cli": 6, "reference": 7}  # reference: the documentation's pages, generated from all of it


def _area(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def test_imports_point_down_the_layers():
    """Every import of the package's own modules, module-level or in a function, goes to a lower layer: no
    arrow up (results.py reading bench/store was one: the database reader is bench/results.py now, and
    quadplan.results its public name)."""
    src = _sources()
    up, areas = [], {}
    for m, (f, tree) in src.items():
        for node in ast.walk(tree):
            if not isinstance(node, ast.ImportFrom) or not (node.level or (node.module or "").startswith("quadplan")):
                continue
            target = _absolute(m, f.name == "__init__.py", node) if node.level else node.module
            for t in [target] + [f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in src]:
                a, b = _area(m), _area(t)
                if b and a != b:
                    areas.setdefault(a, set()).add(b)
                if b and a != b and LAYERS.get(b, 0) >= LAYERS.get(a, 0) and (a in LAYERS or b in LAYERS):
                    up.append(f"{m}:{node.lineno} -> {t}")
    assert up == []
    assert cycles(areas) == []  # nor two areas that import each other (bench <-> results was one)


def test_local_imports_of_the_package_few():
    count, lines, where = local_imports()
    assert count <= 3 * lines / 1000, f"{count} function-local imports of quadplan in {lines} lines: {where}"


def test_heavy_modules_only_through_the_facade():
    """cvxpy, ompl, matplotlib, pandas, pydantic, dask and plotly are imported by quadplan/_lazy.py alone."""
    found = []
    for m, (_, tree) in _sources().items():
        if m == "quadplan._lazy":
            continue
        for node in ast.walk(tree):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level else [])
            found += [f"{m}:{node.lineno} {n}" for n in names if n.split(".")[0] in HEAVY]
    assert found == []


_PROBE = """
import json, sys
from quadplan.cli.main import main
rc = main(sys.argv[1:])
print(json.dumps({"rc": rc, "modules": sorted(m.split('.')[0] for m in sys.modules)}))
"""


def _modules_after(args: list[str], cwd: Path) -> set[str]:
    out = subprocess.run([sys.executable, "-c", _PROBE, *args], capture_output=True, text=True, cwd=cwd,
                         timeout=600)  # a guard: a fresh kernel cache compiles first (~11 s CPU)
    assert out.returncode == 0, out.stderr
    last = json.loads(out.stdout.strip().splitlines()[-1])
    assert last["rc"] == 0
    return set(last["modules"])


def test_plan_imports_neither_cvxpy_nor_matplotlib(tmp_path):
    """The default boxes plan (a 60 s guard for a loaded machine, not the default 1 s) loads no later stage's
    modules: no cvxpy, no matplotlib, no FCL (the flight's metrics), and no OMPL (boxes is not an OMPL
    planner: load_planning(ompl=False))."""
    mods = _modules_after(["plan", "map1", "--planner", "boxes", "--time", "60", "--out", str(tmp_path / "p"),
                           "--quiet"], tmp_path)
    assert (tmp_path / "p" / "path.csv").is_file()
    assert "quadplan" in mods and "numpy" in mods  # the probe sees what was imported
    assert {"cvxpy", "matplotlib", "pandas", "dask", "fcl", "plotly", "ompl"} & mods == set()


@pytest.mark.parametrize("args", [["--help"], ["planners"], ["solvers"], ["controllers"]])
def test_listings_import_no_stage(args, tmp_path):
    """--help and the listings import no stage's heavy modules (the controllers' listing reads each controller's
    module, whose compiled kernels import numba, and its gains files, which pydantic checks: only it may)."""
    if args == ["--help"]:
        out = subprocess.run([sys.executable, "-c", "import json, sys; from quadplan.cli.main import build_parser; "
                              "build_parser().format_help(); print(json.dumps(sorted(sys.modules)))"],
                             capture_output=True, text=True, cwd=tmp_path, timeout=120)
        mods = {m.split(".")[0] for m in json.loads(out.stdout)}
        assert "quadplan" in mods
        assert {"numpy", "scipy"} & mods == set()
    else:
        mods = _modules_after(args, tmp_path)
    heavy = {"cvxpy", "matplotlib", "pandas", "dask", "ompl"}
    heavy |= set() if args == ["controllers"] else {"numba", "pydantic"}  # gains files: schema-checked
    heavy |= {"numpy", "scipy"} if args == ["planners"] else set()  # the records only (~0.14 s of CPU, not 0.26)
    assert heavy & mods == set()
