"""Warm isolated workers (bench/zygote.py): a crash or hang loses only its run, seeds still take effect in
every forked run, and nothing outlives a sweep killed with SIGKILL."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from dataclasses import asdict
from pathlib import Path

import pytest
from conftest import crash_planner

from quadplan.bench import load_sweep
from quadplan.bench.worker import WorkerPool, execute_spawn
from quadplan.bench.zygote import run_forked

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="zygotes need os.fork")


def _crash(spec):
    os.kill(os.getpid(), signal.SIGSEGV)


def _hang(spec):
    while True:
        time.sleep(0.05)


def _echo(spec):
    return {"got": spec["x"] * 2}


def test_forked_runs_report_ok_crash_and_timeout():
    ok = run_forked({"x": 21}, 10.0, target=_echo)
    assert ok["outcome"] == "ok" and ok["result"] == {"got": 42} and ok["memory_mb"] > 1
    crash = run_forked({}, 10.0, target=_crash)
    assert crash["outcome"] == "crash" and "signal 11" in crash["error"]
    t0 = time.perf_counter()
    hang = run_forked({}, 0.5, target=_hang)
    assert hang["outcome"] == "timeout" and time.perf_counter() - t0 < 3.0


def _plan_spec(tmp_path, iterations=300, seed=4, runs=1):
    f = tmp_path / "s.toml"
    f.write_text(textwrap.dedent(f"""
        [sweep]
        maps = ["{ROOT / 'maps/map1.txt'}"]
        runs = {runs}
        seed = {seed}
        time_limit = 60
        iterations = {iterations}
        stages = ["plan"]
        [[planners]]
        name = "RRTstar"
    """))
    return load_sweep(f).runs


def test_seeds_take_effect_in_every_forked_run_and_match_a_fresh_interpreter(tmp_path):
    spec = _plan_spec(tmp_path)[0]
    with WorkerPool(1) as pool:
        assert pool.mode == "zygote"
        a, b = pool.execute(spec), pool.execute(spec)
    fresh = execute_spawn(spec)
    plans = [o["result"]["plan"] for o in (a, b, fresh)]
    assert all(p["seeded"] == 1 and p["iterations"] == 300 for p in plans)
    assert plans[0]["best_cost"] == plans[1]["best_cost"] == plans[2]["best_cost"]  # same seed, same path


def test_a_crash_in_one_run_leaves_the_zygote_serving(tmp_path, monkeypatch):
    crash_planner(monkeypatch, "RRTstar")
    spec = _plan_spec(tmp_path)[0]
    with WorkerPool(1) as pool:
        first = pool.execute(spec)
        monkeypatch.delenv("CRASH_PLANNER")
        second = pool.execute(spec)  # the zygote's environment still has the hook: it crashes again
        pid = pool._all[0].pid
        assert first["outcome"] == second["outcome"] == "crash" and "signal 11" in first["error"]
        assert pool._all[0].proc.poll() is None and pool._all[0].pid == pid  # same zygote, still alive


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as f:  # a zombie waiting for its reaper counts as gone
        return f.read().split(")")[-1].split()[0] != "Z"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_kill_9_of_the_sweep_leaves_no_process_behind(tmp_path):
    spec = asdict(_plan_spec(tmp_path)[0]) | {"time_limit": 300.0, "iterations": None}  # runs for minutes
    script = tmp_path / "parent.py"
    script.write_text(textwrap.dedent(f"""
        import json, time
        from quadplan.bench.zygote import Zygote
        z = Zygote()
        print(json.dumps({{"zygote": z.pid}}), flush=True)
        z.run({spec!r}, 600.0)  # blocks: the sweep is killed during this run
    """))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, env=env, cwd=tmp_path)
    zpid = json.loads(p.stdout.readline())["zygote"]
    deadline = time.time() + 20
    kids = []
    while time.time() < deadline and not kids:
        time.sleep(0.1)
        try:
            kids = [int(k) for k in Path(f"/proc/{zpid}/task/{zpid}/children").read_text().split()]
        except OSError:
            break
    assert kids, "the zygote forked no child for the run"
    p.send_signal(signal.SIGKILL)
    p.wait()
    t0 = time.time()
    while time.time() - t0 < 3.0 and any(_alive(x) for x in [zpid, *kids]):
        time.sleep(0.05)
    assert not any(_alive(x) for x in [zpid, *kids]), "a zygote or run outlived its sweep by 3 s"


WARM_PROBE = """
import gc, json, sys
from dataclasses import asdict
from quadplan.bench import load_sweep, zygote

zygote.warm()
gc.collect()
gc.freeze()

def kernels():
    from quadplan import _aot
    out = {}
    for name, mod in list(sys.modules.items()):
        if name.startswith("quadplan"):
            for attr, obj in list(vars(mod).items()):
                if isinstance(obj, _aot.Kernel):  # resolved (extension or numba), and numba's loaded overloads
                    out[f"{name}.{attr}"] = (obj._impl is not None) + (len(obj._jit.overloads) if obj._jit else 0)
    return out

def target(spec):
    from quadplan.bench.child import run_spec
    before = kernels()
    res = run_spec(spec)
    after = kernels()
    return {"status": res["plan"]["status"], "iterations": res["plan"]["iterations"],
            "loaded": sorted(k for k, n in after.items() if n > before.get(k, 0))}

spec = asdict(load_sweep(sys.argv[1]).runs[0])
print(json.dumps(zygote.run_forked(spec, 60.0, target=target)))
"""


def test_a_forked_run_loads_no_compiled_kernel_of_its_own(tmp_path):
    """The zygote pays every first call of the planning stage: a fork that loaded the exact decomposition's
    kernels from numba's cache itself spent 30-60 ms on it, so at a 0.05 s limit 830 of 1,000 RRTConnect runs
    on map1 timed out before their planner started (benchmarks/dask_scale.py). Counted, not timed: no kernel
    gains a loaded overload inside the forked run."""
    cfg = tmp_path / "s.toml"
    cfg.write_text(f'[sweep]\nmaps = ["{ROOT / "maps/map1.txt"}"]\nseed = 1\niterations = 300\ntime_limit = 60\n'
                   'stages = ["plan"]\n\n[[planners]]\nname = "RRTConnect"\n')
    probe = tmp_path / "probe.py"
    probe.write_text(WARM_PROBE)
    p = subprocess.run([sys.executable, str(probe), str(cfg)], capture_output=True, text=True, timeout=300,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert p.returncode == 0, p.stderr[-2000:]
    out = json.loads(p.stdout.strip().splitlines()[-1])
    assert out["outcome"] == "ok", out["error"]
    res = out["result"]
    assert res["status"] == 6 and res["iterations"] > 0  # exact solution, the planner ran
    assert res["loaded"] == [], f"the forked run loaded these kernels itself: {res['loaded']}"
