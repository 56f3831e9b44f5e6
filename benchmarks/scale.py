"""Issue 24's scale table: big worlds (seeded generators shipped in quadplan.world.generate), each case in a fresh
process so its peak memory (ru_maxrss) is its own, with the warm-up of the compiled kernels excluded.

| case | target |
| 10,000-building grid (city(100, 6, 4), 1 km square): decomposition + boxes plan | <= 3 s, <= 1 GB |
| 100,000 random boxes (random_boxes(100_000)): decomposition + boxes plan | <= 60 s, <= 4 GB |
| 1,600-building city (city(40, 5, 3), 320 m square), boxes | <= 1 s |
| RRT* --time 5 on 10,000 random and 100,000 random boxes | answers in <= 5.5 s |
| maps check on 10,000 random boxes | <= 2 x its decomposition |
| the shipped city's trajectory stage (boxes path) | <= 5 s wall, certified optimal |

Also checks the big decompositions exactly at sampled points (every free sample in a box, no occupied one).
Run: .venv/bin/python benchmarks/scale.py [--skip-100k]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import textwrap

CASE = textwrap.dedent('''
    import json, resource, sys, time
    import numpy as np
    from quadplan import Robot, load_world, plan
    from quadplan.world import make_checker
    from quadplan.world.freespace import clear_cache, free_space
    from quadplan.world.generate import city, random_boxes
    kind, arg = sys.argv[1], sys.argv[2]
    plan(random_boxes(40), Robot(), planner="boxes")  # warm: imports and compiled kernels
    clear_cache()
    out = {}
    world = {"grid": lambda: city(100, 6.0, 4.0), "city1600": lambda: city(40, 5.0, 3.0),
             "r10k": lambda: random_boxes(10_000), "r100k": lambda: random_boxes(100_000),
             "shipped-city": lambda: load_world(arg)}[sys.argv[3]]()
    out["obstacles"] = int(world.n_boxes)
    if kind == "boxes":
        t = time.perf_counter()
        p = plan(world, Robot(), planner="boxes", time_limit=600.0)
        out.update(wall=time.perf_counter() - t, status=p.status, check=p.check_time, length=p.length)
        fs = free_space(world, Robot())
        P = np.random.default_rng(1).uniform(world.bounds_lo, world.bounds_hi, size=(20_000, 3))
        valid = make_checker(world, Robot()).points_valid(P)
        at = fs.locate(P)
        out.update(free_boxes=fs.n_boxes, exact_samples=bool(np.all(at[valid] >= 0) and np.all(at[~valid] < 0)),
                   path_free=bool(make_checker(world, Robot()).path_valid(p.path)) if len(p.path) else False)
    elif kind == "rrt":
        t = time.perf_counter()
        p = plan(world, Robot(), planner="RRTstar", time_limit=float(arg), seed=1)
        out.update(wall=time.perf_counter() - t, status=p.status, check=p.check_time, notes=list(p.notes))
    elif kind == "check":
        t = time.perf_counter()
        free_space(world, Robot())
        out["decomposition"] = time.perf_counter() - t
        clear_cache()
        import subprocess, tempfile, os
        from quadplan.world.formats import save_world
        d = tempfile.mkdtemp()
        f = os.path.join(d, "w.json")
        save_world(world, f)
        t = time.perf_counter()
        exe = os.path.join(os.path.dirname(sys.executable), "quadplan")
        r = subprocess.run([exe, "maps", "check", f], capture_output=True, text=True)
        out.update(wall=time.perf_counter() - t, rc=r.returncode, first=r.stdout.splitlines()[:1])
        t = time.perf_counter()  # the same in this (warm) process, without the interpreter's start
        from quadplan.cli.main import main as cli
        import contextlib, io
        with contextlib.redirect_stdout(io.StringIO()):
            out["warm_rc"] = cli(["maps", "check", f])
        out["warm"] = time.perf_counter() - t
    elif kind == "traj":
        from quadplan.trajectory import TrajectorySettings, optimise
        p = plan(world, Robot(), planner="boxes", time_limit=60.0)
        head, tail = p.head, p.tail
        t, c = time.perf_counter(), time.process_time()
        r = optimise(p.path, world, Robot(), TrajectorySettings(), head=head, tail=tail)
        out.update(wall=time.perf_counter() - t, cpu=time.process_time() - c, status=r.status,
                   certified=bool(r.certified), pieces=int(r.corridor.n_boxes), resolves=int(r.resolves))
    out["peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps(out))
''')


def run(kind: str, arg: str, world: str, timeout: float = 900.0) -> dict:
    try:
        r = subprocess.run([sys.executable, "-c", CASE, kind, arg, world], capture_output=True, text=True,
                           timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"error": f"no answer in {timeout:g} s"}
    if r.returncode != 0:
        return {"error": (r.stderr.strip().splitlines() or ["?"])[-1]}
    return json.loads(r.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--skip-100k", action="store_true", help="leave out the 100,000-box cases (~1 min each)")
    a = ap.parse_args()
    from pathlib import Path

    city_json = str(Path(__file__).resolve().parent.parent / "maps" / "city.json")
    rows = []

    def row(case, target, res, value, ok):
        extra = "" if "error" not in res else f" ({res['error']})"
        rows.append((case, target, value + extra, "met" if ok else "MISSED"))
        print(f"| {case} | {target} | {value}{extra} | {'met' if ok else 'MISSED'} |", flush=True)

    print("| case | target | measured | |\n|---|---|---|---|")
    big = [("grid", "10,000-building grid", 3.0, 1024, "<= 3 s, <= 1 GB")]
    if not a.skip_100k:
        big.append(("r100k", "100,000 random boxes", 60.0, 4096, "<= 60 s, <= 4 GB"))
    for key, label, secs, mb, target in big:
        r = run("boxes", "", key)
        row(f"{label}: decomposition + boxes plan", target, r,
            f"{r.get('wall', float('nan')):.2f} s ({r.get('check', 0):.2f} s decomposition), "
            f"{r.get('peak_mb', 0):.0f} MB, {r.get('free_boxes', 0)} free boxes, {r.get('status')}, samples exact "
            f"{r.get('exact_samples')}, path free {r.get('path_free')}",
            r.get("wall", 1e9) <= secs and r.get("peak_mb", 1e9) <= mb and r.get("exact_samples", False))
    r = run("boxes", "", "city1600")
    row("1,600-building city, boxes", "<= 1 s", r, f"{r.get('wall', float('nan')):.2f} s, {r.get('status')}",
        r.get("wall", 1e9) <= 1.0)
    for w in ["r10k"] + ([] if a.skip_100k else ["r100k"]):
        r = run("rrt", "5", w)
        row(f"RRT* --time 5, {'10,000' if w == 'r10k' else '100,000'} random boxes", "answers in <= 5.5 s", r,
            f"{r.get('wall', float('nan')):.2f} s, {r.get('status')}, check {r.get('check', 0):.2f} s"
            + (" (cut off)" if any("did not finish" in n for n in r.get("notes", [])) else ""),
            r.get("wall", 1e9) <= 5.5)
    r = run("check", "", "r10k")
    ratio = r.get("warm", float("nan")) / max(r.get("decomposition", float("nan")), 1e-9)
    row("maps check, 10,000 random boxes", "<= 2 x its decomposition", r,
        f"{r.get('warm', float('nan')):.2f} s warm ({r.get('wall', float('nan')):.2f} s as a new process, exit "
        f"{r.get('rc')}), "
        f"decomposition {r.get('decomposition', float('nan')):.2f} s: {ratio:.2f} x", ratio <= 2.0)
    r = run("traj", city_json, "shipped-city")
    row("the shipped city's trajectory stage (boxes path)", "<= 5 s wall, certified optimal", r,
        f"{r.get('wall', float('nan')):.2f} s wall, {r.get('cpu', float('nan')):.2f} s CPU, {r.get('pieces')} "
        f"pieces, {r.get('resolves')} solves, {r.get('status')}, certified {r.get('certified')}",
        r.get("wall", 1e9) <= 5 and r.get("certified", False))


if __name__ == "__main__":
    main()
