"""The plan path's compiled kernels, ahead of time: one extension module built with numba.pycc, loaded with no
numba import (a process that plans with the boxes planner pays neither numba's import nor its compiler's set-up).

A kernel is written once, as a plain Python function decorated with ``@kernel("f8 f8 i8[:] -> b1")`` (its
argument and result types: f8, i8, b1 scalars; ``[:]`` / ``[:,:]`` C-contiguous arrays; several results a
tuple) or ``@kernel()`` (a helper only other kernels call). The same function is compiled both ways:

* ahead of time: every signed kernel of the modules in AOT_MODULES goes into one extension, built on first use
  (or by ``python -m quadplan._aot``, the Makefile's install step) into ``$QUADPLAN_CACHE_DIR/aot/<key>`` (default:
  the user cache directory), where key hashes the kernel modules' sources (and the package modules they import),
  this file, and the Python, numpy and numba versions: an edit builds a new one, two checkouts with the same
  sources share it. The build runs under a file lock (a second process waits for the first one's);
* just in time (numba.njit, cached by _kernel_cache), when the build fails (no C compiler, ...) -- the failure
  is recorded beside, so later processes do not retry it, and said in one line at INFO level of the 'quadplan'
  logger (--verbose) -- or when QUADPLAN_KERNELS=jit.

The module-level name is a Kernel (callable): through the extension its arguments are first coerced to the
declared types (the extension's unboxing checks neither dtype nor layout); through numba it calls its
dispatcher. numba types a Kernel as its dispatcher (the `_numba_type_` protocol), so a kernel calling another,
or a numba function elsewhere calling one (the flight dynamics call obb.quat_to_rot), compiles as before.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import os
import sys
from pathlib import Path

import numpy as np

from . import _kernel_cache

AOT_MODULES = ("quadplan.world.geometry", "quadplan.world.decompose", "quadplan.world.obb")
EXTENSION = "quadplan_kernels"
_DTYPES = {"f8": np.float64, "i8": np.int64, "b1": np.bool_}
_SCALARS = {"f8": float, "i8": int, "b1": bool}
_KERNELS: dict[str, Kernel] = {}  # "module:name" -> Kernel, in definition order
_STATE: dict = {}  # "mode": "aot" | "jit", "module": the loaded extension


def _parse(spec: str) -> tuple[list[str], list[str]]:
    args, _, res = spec.partition("->")
    return args.split(), res.split()


def _coercer(tok: str):
    """A function making one argument of type tok (f8, i8[:], ...) exactly what the extension expects."""
    base, nd = tok[:2], tok.count(":")
    if nd == 0:
        return _SCALARS[base]
    dt = np.dtype(_DTYPES[base])

    def array(a):
        if type(a) is not np.ndarray or a.dtype != dt or not a.flags.c_contiguous:
            a = np.ascontiguousarray(a)
            if a.dtype != dt:
                if not np.can_cast(a.dtype, dt, "same_kind"):
                    raise TypeError(f"a kernel argument of dtype {a.dtype} where {tok} is expected")
                a = a.astype(dt)
        if a.ndim != nd:
            raise TypeError(f"a kernel argument of {a.ndim} dimensions where {tok} is expected")
        return a

    return array


class Kernel:
    """One compiled function (see the module docstring); calling it runs the extension's or numba's."""

    def __init__(self, py_func, spec: str | None, options: dict):
        self.py_func, self.spec, self.options = py_func, spec, options
        self.key = f"{py_func.__module__}:{py_func.__name__}"
        self.__name__, self.__doc__, self.__module__ = py_func.__name__, py_func.__doc__, py_func.__module__
        self.__wrapped__ = py_func
        self._impl = None
        self._jit = None

    @property
    def export_name(self) -> str:
        return self.key.replace("quadplan.", "").replace(".", "_").replace(":", "__")

    def __call__(self, *args):
        impl = self._impl
        if impl is None:
            impl = self._resolve()
        return impl(*args)

    def _resolve(self):
        ext = extension() if self.spec is not None else None
        self._impl = self.aot_function(ext) if ext is not None else self.jit_function()
        return self._impl

    def aot_function(self, ext):
        """The extension's function with its arguments coerced to the declared types."""
        return self._coerced(getattr(ext, self.export_name))

    def jit_function(self):
        """The numba dispatcher, its arguments coerced to the declared types as the extension's are (so numba
        compiles the one specialisation load() functions warm, not one per layout of the arrays given)."""
        return self.jit() if self.spec is None else self._coerced(self.jit())

    def _coerced(self, f):
        coerce = [_coercer(t) for t in _parse(self.spec)[0]]
        n = len(coerce)

        def call(*args):
            if len(args) != n:
                raise TypeError(f"{self.__name__}() takes {n} arguments ({len(args)} given)")
            return f(*[c(a) for c, a in zip(coerce, args, strict=True)])

        call.__name__ = self.__name__
        return call

    def jit(self):
        """The numba dispatcher of this kernel (made on first use; cached on disk by _kernel_cache)."""
        if self._jit is None:
            import numba

            _kernel_cache.register()
            self._jit = numba.njit(cache=True, **self.options)(self.py_func)
        return self._jit

    def __reduce__(self):  # pickled by name, as a function is (its module's attribute)
        return _by_key, (self.key,)

    @property
    def _numba_type_(self):
        """What numba types this object as (numba's typeof protocol): a kernel calling another one, or a numba
        function of another module calling a kernel, compiles against its dispatcher."""
        from numba.core import types

        return types.Dispatcher(self.jit())


def _by_key(key: str) -> Kernel:
    """The kernel registered as 'module:name' (importing its module: an unpickled kernel in a fresh process)."""
    import importlib

    module, _, name = key.partition(":")
    return getattr(importlib.import_module(module), name)


def kernel(spec: str | None = None, **options):
    """Decorator: a kernel of the given signature (None: a helper other kernels call); options go to numba.njit."""
    def wrap(py_func):
        k = Kernel(py_func, spec, options)
        _KERNELS[k.key] = k
        return k

    return wrap


def _numba_version() -> str:
    spec = importlib.util.find_spec("numba")
    if spec is None or not spec.submodule_search_locations:
        return "none"
    site = Path(next(iter(spec.submodule_search_locations))).parent
    return " ".join(sorted(p.name for p in site.glob("numba-*.dist-info"))) or "unknown"


def key() -> str:
    """The extension's key: sha256 over the kernel modules' sources and the package modules they import, this
    file, and the Python, numpy and numba versions (16 hex digits)."""
    if "key" in _STATE:
        return _STATE["key"]
    package = _kernel_cache.PACKAGE
    files = {package / (m.split(".", 1)[1].replace(".", "/") + ".py") for m in AOT_MODULES} | {Path(__file__)}
    todo = list(files)
    while todo:
        for g in _kernel_cache._imports(package, todo.pop()):
            if g not in files:
                files.add(g)
                todo.append(g)
    h = hashlib.sha256(f"{sys.version} numpy {np.__version__} {_numba_version()}".encode())
    for f in sorted(files):
        h.update(f.relative_to(package).as_posix().encode())
        h.update(f.read_bytes())
    _STATE["key"] = h.hexdigest()[:16]
    return _STATE["key"]


def directory() -> Path:
    """Where the extension of this key lives (or would)."""
    base = os.environ.get("QUADPLAN_CACHE_DIR")
    if not base:
        from platformdirs import user_cache_dir

        base = user_cache_dir("quadplan", appauthor=False)
    return Path(base) / "aot" / key()


def _load(d: Path):
    for f in d.glob(EXTENSION + ".*"):
        if f.suffix in (".so", ".pyd"):
            loader = importlib.machinery.ExtensionFileLoader(EXTENSION, str(f))
            spec = importlib.util.spec_from_file_location(EXTENSION, f, loader=loader)
            module = importlib.util.module_from_spec(spec)
            loader.exec_module(module)
            return module
    return None


def extension():
    """The loaded extension (built now if it is missing), or None: numba's JIT then serves (QUADPLAN_KERNELS=jit,
    or the build failed: see the module docstring)."""
    if "mode" in _STATE:
        return _STATE.get("module")
    module = None
    if os.environ.get("QUADPLAN_KERNELS", "aot").lower() != "jit":
        try:
            module = _load(directory())
            if module is None:
                module = _build_locked(directory())
        except Exception as e:  # noqa: BLE001  (a failed build or load of any kind falls back to numba)
            import logging

            logging.getLogger("quadplan").info(
                "compiled kernels: ahead-of-time build unavailable (%s); numba compiles them instead",
                str(e).splitlines()[0] if str(e) else type(e).__name__)
            module = None
    _STATE["mode"], _STATE["module"] = ("aot" if module is not None else "jit"), module
    return module


def mode() -> str:
    """'aot' or 'jit': how this process's kernels run (deciding it, building the extension if need be)."""
    extension()
    return _STATE["mode"]


def _build_locked(d: Path):
    """Build the extension into d under a lock (another process's build is waited for), then load it; a failure
    is recorded in d / FAILED, so later processes fall back at once."""
    d.mkdir(parents=True, exist_ok=True)
    failed = d / "FAILED"
    if failed.exists():
        raise RuntimeError(failed.read_text(encoding="utf-8").strip() or "an earlier build failed")
    with open(d / "lock", "w") as lock:
        try:
            import fcntl

            fcntl.flock(lock, fcntl.LOCK_EX)
        except ImportError:  # no fcntl (Windows): builds may race; each writes its own file, renamed atomically
            pass
        module = _load(d)
        if module is not None:
            return module
        try:
            build(d)
        except Exception as e:
            failed.write_text(f"{type(e).__name__}: {e}".splitlines()[0] + "\n", encoding="utf-8")
            raise
    return _load(d)


def _numba_type(tok: str):
    from numba import types

    base = {"f8": types.float64, "i8": types.int64, "b1": types.boolean}[tok[:2]]
    nd = tok.count(":")
    return types.Array(base, nd, "C") if nd else base


def signature(spec: str):
    """The numba signature of a kernel spec ("f8 i8[:] -> b1")."""
    from numba import types

    args, res = _parse(spec)
    ret = _numba_type(res[0]) if len(res) == 1 else types.Tuple(tuple(_numba_type(t) for t in res))
    return ret(*[_numba_type(t) for t in args])


def build(d: Path) -> Path:
    """Compile every signed kernel of AOT_MODULES into the extension in d (numba.pycc; a C compiler needed)."""
    import importlib
    import tempfile

    from numba.pycc import CC

    for m in AOT_MODULES:
        importlib.import_module(m)
    d.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=d) as tmp:
        cc = CC(EXTENSION)
        cc.output_dir = tmp
        cc.verbose = False
        for k in _KERNELS.values():
            if k.spec is not None and k.py_func.__module__ in AOT_MODULES:
                cc.export(k.export_name, signature(k.spec))(k.py_func)
        cc.compile()
        (built,) = [f for f in Path(tmp).iterdir() if f.name.startswith(EXTENSION + ".")]
        target = d / built.name
        os.replace(built, target)
    return target


if __name__ == "__main__":  # python -m quadplan._aot: build the extension now (the Makefile's install step)
    import logging

    from quadplan import _aot  # the package's own copy (this file runs as __main__), where kernels register

    logging.basicConfig(level=logging.INFO, format="%(message)s")
    print(f"compiled kernels: {_aot.mode()} ({_aot.directory()})")
