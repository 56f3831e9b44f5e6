"""A hostile-input audit of the `quadplan` command and its Python API (issue 37's fourth round).

    .venv/bin/python benchmarks/hostile.py                 # every case, verdicts to out/hostile/hostile.{csv,json}
    .venv/bin/python benchmarks/hostile.py --only world    # the cases whose category or name holds a word
    .venv/bin/python benchmarks/hostile.py --fresh         # a fresh `quadplan` interpreter per CLI case (slower)

Each case is a command line (or a Python snippet) with the files it needs, run in a directory of its own by a
process of its own with a time limit: by default a fork of this warm process (every stage imported and the
kernels loaded once, as the sweep's zygote does), so 800 cases fit in minutes; `--fresh` runs the installed
console script instead. Signal cases always run the console script.

A case is *handled* when:
  * exit 2: stderr is one line, `quadplan: error: ...`, long enough to name something, and nothing was written
    (no --out directory, no database, no changed input file);
  * exit 1: a one-line reason is printed (on stderr under --quiet);
  * exit 0 or 1: every JSON file written is strict JSON (no NaN/Infinity), no CSV holds nan/inf, and a 0 is only
    for stages that succeeded exactly (plan.json exact, traj.json optimal, metrics.json not collided);
  * the exit status is one the case allows (e.g. `--goal-tolerance nan` must be refused, not accepted);
  * no traceback, no signal, no hang (past the case's time limit), and the case's own check holds.
API cases raise a QuadplanError (a ConfigError for wrong types and unknown keys) with a one-line message, or
return a correct result; any other exception is a defect.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import tempfile
import textwrap
import time
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
QUADPLAN = Path(sys.executable).parent / "quadplan"

REFUSE, OK, FAIL = {2}, {0}, {1}
RUN = {0, 1}  # accepted: ran, succeeded or failed (with its reason)
ANY = {0, 1, 2}  # any handled outcome
NOT_OK = {1, 2}  # never success
OK_OR_REFUSE = {0, 2}

# a small world: a wall with a gap, start and goal on either side (margin 0.25 m)
WORLD = """boundary 0 0 0 10 10 5
block 4 0 0 5 7 5
start 1 1 1
goal 9 1 1
"""
WORLD_LINES = WORLD.splitlines()
WORLD_JSON = {
    "bounds": {"extents": [0, 10, 0, 10, 0, 5]},
    "blocks": [{"extents": [4, 5, 0, 7, 0, 5], "color": [1, 0, 0]}],
    "start": [1, 1, 1],
    "goal": [9, 1, 1],
}
PLAN = ("--time", "0.5", "--iterations", "300", "--seed", "1")
BOXES = ("--planner", "boxes", "--time", "5")


@dataclass(frozen=True)
class Case:
    """One hostile input: the command line after `quadplan` (or a Python snippet), the files it needs (name ->
    text or bytes; a callable gets the case directory), the exit statuses it may end with, its own check
    (directory, rc, stdout, stderr) -> a problem or None, and its time limit in s."""

    cat: str
    name: str
    argv: tuple = ()
    files: dict = field(default_factory=dict)
    expect: frozenset = frozenset(ANY)
    check: object = None
    timeout: float = 60.0
    code: str | None = None  # a Python API case: the snippet (names: np, qp = quadplan, W = a small world)
    real: bool = False  # run the console script even without --fresh (signals)
    driver: object = None  # real cases: a function(proc, dir) that acts on the running process
    readonly: tuple = ()  # paths made immutable (chattr +i: root ignores permission bits, not this)


def cli(cat, name, *argv, files=None, expect=ANY, check=None, timeout=60.0, **kw) -> Case:
    """A CLI case; the world w.txt is present unless files says otherwise. A sweep (bench without --dry-run) gets
    a guard of 240 s: on a loaded 2-core machine a one-run sweep took 14-22 s where it takes 4 s idle."""
    f = {"w.txt": WORLD} if files is None else files
    if argv and argv[0] == "bench" and "--dry-run" not in argv:
        timeout = max(timeout, 240.0)
    return Case(cat, name, tuple(argv), f, frozenset(expect), check, timeout, **kw)


def api(name, code, expect=REFUSE, check=None, files=None) -> Case:
    """A Python API case (expect {2}: a QuadplanError; {0}: returns; check gets the snippet's printed output)."""
    return Case("api", name, (), files or {}, frozenset(expect), check, 60.0, code=textwrap.dedent(code))


# ----------------------------------------------------------------------------------------------- checks


def strict_json(text: str):
    def bad(c):
        raise ValueError(f"non-JSON constant {c}")

    return json.loads(text, parse_constant=bad)


def no_dir(name):
    def check(d, rc, out, err):
        p = d / name
        if p.exists() and (not p.is_dir() or any(p.iterdir())):
            return f"{name} written"

    return check


def stdout_has(*words):
    def check(d, rc, out, err):
        text = (out + err).lower()
        missing = [w for w in words if w.lower() not in text]
        return f"output lacks {missing}" if missing else None

    return check


def file_is(name, content):
    def check(d, rc, out, err):
        p = d / name
        if not p.exists():
            return f"{name} lost"
        data = p.read_bytes()
        want = content.encode() if isinstance(content, str) else content
        return None if data == want else f"{name} changed"

    return check


def json_field(name, key, pred, what):
    def check(d, rc, out, err):
        p = d / name
        if rc == 2:
            return None
        if not p.exists():
            return f"{name} not written"
        v = strict_json(p.read_text())
        for k in key.split("."):
            v = v.get(k) if isinstance(v, dict) else None
        return None if pred(v) else f"{name} {key} = {v!r}: {what}"

    return check


def all_of(*checks):
    def check(d, rc, out, err):
        for c in checks:
            if c is not None:
                p = c(d, rc, out, err)
                if p:
                    return p

    return check


# ----------------------------------------------------------------------------------------------- verdict


def generic_problems(case: Case, d: Path, rc: int, out: str, err: str, before: dict) -> str | None:
    """The checks every case gets (see the module docstring)."""
    text = out + err
    if "Traceback (most recent call last)" in text or "Fatal Python error" in text:
        return "traceback"
    if rc < 0:
        return f"signal {-rc}"
    if rc not in case.expect:
        return f"exit {rc}, expected {sorted(case.expect)}"
    if case.code is not None:
        if rc == 2:
            lines = [x for x in err.splitlines() if x.strip()]
            if len(lines) != 1 or len(lines[0]) < 25:
                return f"API error not one clear line: {err.strip()[:200]!r}"
        return None
    if rc == 2:
        lines = [x for x in err.splitlines() if x.strip() and not x.lower().startswith(("warning", "note"))]
        if len(lines) != 1 or not lines[0].startswith("quadplan: error:") or len(lines[0]) < 30:
            return f"refusal not one clear line: {err.strip()[:200]!r}"
        for rel, digest in before.items():
            p = d / rel
            if not p.exists() or (p.is_file() and _digest(p) != digest):
                return f"refused but {rel} changed"
        new = [
            p
            for p in d.rglob("*")
            if p.is_file()
            and str(p.relative_to(d)) not in before
            and p.name not in (".stdout", ".stderr")
            and not p.name.endswith(("-wal", "-shm", "-journal"))
        ]
        if new:
            return f"refused but wrote {new[0].relative_to(d)}"
    if rc == 1:
        if "--quiet" in case.argv and not err.strip():
            return "exit 1 under --quiet without a reason on stderr"
        if not text.strip():
            return "exit 1 without a reason"
    if rc in (0, 1):
        for p in d.rglob("*"):
            rel = str(p.relative_to(d))
            if not p.is_file() or rel in before or p.name.startswith("."):
                continue
            if p.suffix == ".json":
                try:
                    strict_json(p.read_text())
                except (ValueError, UnicodeDecodeError) as e:
                    return f"{rel}: not strict JSON ({str(e)[:60]})"
            elif p.suffix == ".csv" and p.stat().st_size < 50_000_000:
                low = p.read_text(errors="replace").lower()
                if any(tok in low for tok in (",nan", "nan,", ",inf", "inf,", "-inf")):
                    return f"{rel}: holds nan/inf"
    if rc == 0:
        for p in d.rglob("plan.json"):
            st = str(strict_json(p.read_text()).get("status", "")).lower()
            if any(w in st for w in ("approx", "timeout", "infeasible", "crash", "fail")):
                return f"exit 0 with plan status {st!r}"
        for p in d.rglob("metrics.json"):
            m = strict_json(p.read_text())
            if m.get("collided"):
                return "exit 0 with a collided flight"
    return None


def _digest(p: Path) -> str:
    st = p.stat()
    if st.st_size > 50_000_000:  # a sparse giant: its size and time stand for its bytes
        return f"{st.st_size}:{st.st_mtime_ns}"
    return hashlib.sha256(p.read_bytes()).hexdigest()


def snapshot(d: Path) -> dict:
    return {
        str(p.relative_to(d)): (_digest(p) if p.is_file() else "dir")
        for p in d.rglob("*")
        if p.is_file() and not p.name.startswith(".")
    }


# ----------------------------------------------------------------------------------------------- running


def materialise(case: Case, d: Path) -> None:
    d.mkdir(parents=True, exist_ok=True)
    for rel, content in case.files.items():
        p = d / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        if callable(content):
            content(p)
        elif isinstance(content, bytes):
            p.write_bytes(content)
        else:
            p.write_text(content)
    for name in (".stdout", ".stderr"):
        (d / name).touch()
    for rel in case.readonly:
        subprocess.run(["chattr", "+i", str(d / rel)], check=True)


def release(case: Case, d: Path) -> None:
    """Undo materialise's chattr +i, so the directory can be read and removed."""
    for rel in case.readonly:
        subprocess.run(["chattr", "-i", str(d / rel)], check=False)


def _child_main(case: Case, d: Path) -> None:
    """In the forked child: run the case, exit with its status (never returns)."""
    rc = 1
    try:
        os.setpgid(0, 0)
        os.chdir(d)
        fo = os.open(d / ".stdout", os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        fe = os.open(d / ".stderr", os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        fi = os.open(os.devnull, os.O_RDONLY)
        os.dup2(fi, 0)
        os.dup2(fo, 1)
        os.dup2(fe, 2)
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        if case.code is not None:
            rc = _run_api(case.code)
        else:
            from quadplan.cli.main import main

            sys.argv = ["quadplan", *case.argv]
            try:
                rc = int(main(list(case.argv)) or 0)
            except SystemExit as e:
                rc = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    except BaseException:  # noqa: BLE001  (what the interpreter would print)
        import traceback

        traceback.print_exc()
        rc = 1
    finally:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        except BaseException:  # noqa: BLE001
            pass
        os._exit(rc)


def _run_api(code: str) -> int:
    import numpy as np

    import quadplan as qp
    from quadplan.errors import QuadplanError

    W = qp.World(
        np.zeros(3),
        np.array([10.0, 10.0, 5.0]),
        np.array([[4.0, 0.0, 0.0]]),
        np.array([[5.0, 7.0, 5.0]]),
        np.full((1, 3), 0.5),
        source="<hostile>",
    )
    ns = {"np": np, "qp": qp, "W": W, "Q": qp.Query([1.0, 1.0, 1.0], [9.0, 1.0, 1.0])}
    try:
        exec(code, ns)
    except QuadplanError as e:
        print(f"{type(e).__name__}: {e}", file=sys.stderr)
        return 2
    return 0


def run_forked(case: Case, d: Path):
    pid = os.fork()
    if pid == 0:
        _child_main(case, d)
    return pid


def run_case(case: Case, d: Path, fresh: bool) -> dict:
    """Run one case to its verdict (blocking)."""
    shutil.rmtree(d, ignore_errors=True)
    materialise(case, d)
    before = snapshot(d)
    t0 = time.monotonic()
    if case.real or (fresh and case.code is None):
        rc, out, err = _run_real(case, d)
    else:
        pid = run_forked(case, d)
        rc = None
        while time.monotonic() - t0 < case.timeout:
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                rc = os.waitstatus_to_exitcode(status)
                break
            time.sleep(0.02)
        if rc is None:
            _kill_group(pid)
            os.waitpid(pid, 0)
        out = (d / ".stdout").read_text(errors="replace") if (d / ".stdout").exists() else ""
        err = (d / ".stderr").read_text(errors="replace") if (d / ".stderr").exists() else ""
    verdict = _verdict(case, d, rc, out, err, before, time.monotonic() - t0)
    release(case, d)
    return verdict


def _kill_group(pid: int) -> None:
    for s in (signal.SIGKILL,):
        try:
            os.killpg(pid, s)
        except ProcessLookupError:
            pass


def _run_real(case: Case, d: Path):
    with open(d / ".stdout", "wb") as fo, open(d / ".stderr", "wb") as fe:

        def pre():
            os.setpgid(0, 0)
            if case.driver is not None and getattr(case.driver, "ignore_sigint", False):
                signal.signal(signal.SIGINT, signal.SIG_IGN)

        proc = subprocess.Popen(
            [str(QUADPLAN), *case.argv], cwd=d, stdin=subprocess.DEVNULL, stdout=fo, stderr=fe, preexec_fn=pre
        )
        rc = None
        try:
            if case.driver is not None:
                case.driver(proc, d)
            rc = proc.wait(timeout=case.timeout)
        except subprocess.TimeoutExpired:
            pass
        finally:
            if rc is None:
                _kill_group(proc.pid)
                proc.wait()
    return rc, (d / ".stdout").read_text(errors="replace"), (d / ".stderr").read_text(errors="replace")


def run_all(cases: list[Case], work: Path, fresh: bool, jobs: int, progress: bool = True,
            log: Path | None = None) -> list[dict]:
    """Run the cases, `jobs` at a time (forks of this process; real ones one by one after); each verdict is also
    appended to `log` (JSON lines) as it comes, so a run stopped half-way keeps what it found."""
    results: list[dict | None] = [None] * len(cases)
    sink = open(log, "w") if log else None  # noqa: SIM115  (closed below)

    def record(i):
        if sink:
            sink.write(json.dumps(results[i]) + "\n")
            sink.flush()

    forkable = [i for i, c in enumerate(cases) if not (c.real or (fresh and c.code is None))]
    real = [i for i in range(len(cases)) if i not in set(forkable)]
    running: dict[int, tuple[int, float, dict]] = {}
    queue = list(forkable)
    n_done = 0
    while queue or running:
        while queue and len(running) < jobs:
            i = queue.pop(0)
            c, d = cases[i], work / f"{i:04d}"
            shutil.rmtree(d, ignore_errors=True)
            materialise(c, d)
            before = snapshot(d)
            running[run_forked(c, d)] = (i, time.monotonic(), before)
        time.sleep(0.01)
        for pid in list(running):
            i, t0, before = running[pid]
            c, d = cases[i], work / f"{i:04d}"
            done, status = os.waitpid(pid, os.WNOHANG)
            rc = os.waitstatus_to_exitcode(status) if done else None
            if not done and time.monotonic() - t0 < c.timeout:
                continue
            if not done:
                _kill_group(pid)
                os.waitpid(pid, 0)
            del running[pid]
            out = (d / ".stdout").read_text(errors="replace") if (d / ".stdout").exists() else ""
            err = (d / ".stderr").read_text(errors="replace") if (d / ".stderr").exists() else ""
            results[i] = _verdict(c, d, rc, out, err, before, time.monotonic() - t0)
            release(c, d)
            record(i)
            n_done += 1
            if progress:
                _progress(n_done, len(cases), results[i])
    for i in real:
        results[i] = run_case(cases[i], work / f"{i:04d}", fresh)
        record(i)
        n_done += 1
        if progress:
            _progress(n_done, len(cases), results[i])
    if sink:
        sink.close()
    return results  # type: ignore[return-value]


def _verdict(case, d, rc, out, err, before, wall) -> dict:
    if rc is None:
        problem = f"hang (> {case.timeout:g} s)"
    else:
        try:
            problem = generic_problems(case, d, rc, out, err, before)
            if problem is None and case.check is not None:
                problem = case.check(d, rc, out, err)
        except Exception as e:  # noqa: BLE001
            problem = f"check failed: {type(e).__name__}: {e}"
    return {
        "category": case.cat,
        "name": case.name,
        "argv": " ".join(case.argv) if case.code is None else case.code.strip()[:200],
        "rc": rc,
        "wall_s": round(wall, 2),
        "handled": problem is None,
        "problem": problem or "",
        "stderr": err.strip()[-300:],
    }


def _progress(k, n, r):
    mark = "ok " if r["handled"] else "BAD"
    line = f"[{k:4d}/{n}] {mark} {r['category']:9s} {r['name'][:50]:50s} rc={r['rc']} {r['wall_s']:5.1f}s"
    if not r["handled"]:
        line += f"  {r['problem'][:120]}"
    print(line, flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "hostile", help="where the verdicts go")
    ap.add_argument("--only", action="append", help="run the cases whose category or name contains this word")
    ap.add_argument("--fresh", action="store_true", help="a fresh console-script process per CLI case")
    ap.add_argument("--jobs", type=int, default=2, help="cases at once (default 2)")
    ap.add_argument("--quiet", action="store_true", help="no line per case")
    a = ap.parse_args(argv)
    cases = all_cases()
    if a.only:
        cases = [c for c in cases if any(w in c.cat or w in c.name for w in a.only)]
    names = Counter((c.cat, c.name) for c in cases)
    dup = [k for k, v in names.items() if v > 1]
    if dup:
        raise SystemExit(f"duplicate case names: {dup[:5]}")
    a.out.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="quadplan-hostile-"))
    t0 = time.monotonic()
    from quadplan.bench.zygote import warm

    warm()  # what every fork inherits: the stages imported, the kernels loaded
    prepare(work)
    results = run_all(cases, work, a.fresh, a.jobs, not a.quiet, a.out / "hostile.jsonl")
    wall = time.monotonic() - t0
    with open(a.out / "hostile.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(results[0]))
        w.writeheader()
        w.writerows(results)
    (a.out / "hostile.json").write_text(json.dumps(results, indent=1))
    by = defaultdict(lambda: [0, 0])
    for r in results:
        by[r["category"]][0] += r["handled"]
        by[r["category"]][1] += 1
    print(f"\n{'category':10s} {'cases':>6s} {'handled':>8s} {'%':>7s}")
    for cat, (h, n) in sorted(by.items()):
        print(f"{cat:10s} {n:6d} {h:8d} {100 * h / n:6.1f}%")
    cli_r = [r for r in results if r["category"] != "api"]
    api_r = [r for r in results if r["category"] == "api"]
    for what, rs in (("CLI", cli_r), ("API", api_r), ("all", results)):
        if rs:
            h = sum(r["handled"] for r in rs)
            print(f"{what:10s} {len(rs):6d} {h:8d} {100 * h / len(rs):6.1f}%")
    print(f"\n{wall:.0f} s; verdicts in {a.out / 'hostile.csv'}; case directories in {work}")
    bad = [r for r in results if not r["handled"]]
    for r in bad:
        print(
            f"BAD {r['category']}/{r['name']}: {r['problem']}\n    quadplan {r['argv'][:160]}\n    "
            f"{r['stderr'][-160:]!r}"
        )
    shutil.rmtree(work, ignore_errors=True) if not bad else None
    return 0 if not bad else 1


# ----------------------------------------------------------------------------------------------- cases


def _w(*lines, keep=True) -> str:
    """The small world with lines added (keep=False: only the lines)."""
    return "\n".join([*(WORLD_LINES if keep else []), *lines]) + "\n"


def _no_query(*lines) -> str:
    return "\n".join([*WORLD_LINES[:2], *lines]) + "\n"


def _many_blocks(n: int, seed: int = 0) -> str:
    import random

    r = random.Random(seed)
    rows = ["boundary 0 0 0 100 100 20"]
    for _ in range(n):
        x, y, z = r.uniform(0, 98), r.uniform(0, 98), r.uniform(0, 18)
        rows.append(
            f"block {x:.3f} {y:.3f} {z:.3f} {x + r.uniform(0.1, 2):.3f} {y + r.uniform(0.1, 2):.3f} "
            f"{z + r.uniform(0.1, 2):.3f}"
        )
    return "\n".join(rows) + "\n"


def _sparse(size: int):
    def make(p: Path):
        with open(p, "wb") as f:
            f.truncate(size)

    return make


def _fifo(p: Path):
    os.mkfifo(p)


def _mkdir(p: Path):
    p.mkdir(parents=True, exist_ok=True)


def _symlink_loop(p: Path):
    os.symlink(p.name, p)


def world_cases() -> list[Case]:
    bad_text = {  # name -> text world content: every one must be refused with its line
        "empty": "",
        "blank-lines": "\n\n \n\t\n",
        "comments-only": "# a comment\n# another\n",
        "no-boundary": "block 1 1 1 2 2 2\nstart 0.5 0.5 0.5\ngoal 3 3 3\n",
        "boundary-5-numbers": _w().replace("boundary 0 0 0 10 10 5", "boundary 0 0 0 10 10"),
        "boundary-7-numbers": _w().replace("boundary 0 0 0 10 10 5", "boundary 0 0 0 10 10 5 7"),
        "boundary-word": _w().replace("boundary 0 0 0 10 10 5", "boundary 0 0 0 ten 10 5"),
        "boundary-nan": _w().replace("boundary 0 0 0 10 10 5", "boundary 0 0 0 nan 10 5"),
        "boundary-inf": _w().replace("boundary 0 0 0 10 10 5", "boundary 0 0 0 inf 10 5"),
        "boundary-minus-inf": _w().replace("boundary 0 0 0 10 10 5", "boundary -inf 0 0 10 10 5"),
        "boundary-1e400": _w().replace("boundary 0 0 0 10 10 5", "boundary 0 0 0 1e400 10 5"),
        "boundary-inverted": _w().replace("boundary 0 0 0 10 10 5", "boundary 10 10 5 0 0 0"),
        "boundary-flat": _w().replace("boundary 0 0 0 10 10 5", "boundary 0 0 0 10 10 0"),
        "boundary-twice": _w("boundary 0 0 0 20 20 5"),
        "boundary-hex": _w().replace("boundary 0 0 0 10 10 5", "boundary 0 0 0 0xA 10 5"),
        "block-nan": _w("block 1 1 nan 2 2 2"),
        "block-inf": _w("block 1 1 1 inf 2 2"),
        "block-minus-inf": _w("block -inf 1 1 2 2 2"),
        "block-inverted": _w("block 2 2 2 1 1 1"),
        "block-5-numbers": _w("block 1 1 1 2 2"),
        "block-word": _w("block 1 1 1 2 two 2"),
        "block-no-numbers": _w("block"),
        "block-colour-300": _w("block 6 6 1 7 7 2 300 0 0"),
        "block-colour-negative": _w("block 6 6 1 7 7 2 -5 0 0"),
        "block-colour-2": _w("block 6 6 1 7 7 2 255 0"),
        "block-colour-nan": _w("block 6 6 1 7 7 2 nan 0 0"),
        "block-10-numbers": _w("block 6 6 1 7 7 2 1 2 3 4"),
        "unknown-keyword": _w("wall 1 1 1 2 2 2"),
        "unicode-keyword": _w("blöck 1 1 1 2 2 2"),
        "start-twice": _w("start 2 2 2"),
        "goal-twice": _w("goal 8 8 2"),
        "start-2-numbers": _no_query("start 1 1", "goal 9 1 1"),
        "goal-4-numbers": _no_query("start 1 1 1", "goal 9 1 1 1"),
        "start-nan": _no_query("start nan 1 1", "goal 9 1 1"),
        "goal-inf": _no_query("start 1 1 1", "goal inf 1 1"),
        "start-word": _no_query("start one 1 1", "goal 9 1 1"),
        "only-start": _no_query("start 1 1 1"),
        "only-goal": _no_query("goal 9 1 1"),
        "nul-byte": _w("block 6 6 1 7 7 2\x00"),
        "zero-width-space": _w("block 6\u200b 6 1 7 7 2"),
        "semicolons": _w("block 6;6;1;7;7;2"),
        "trailing-garbage": _w("block 6 6 1 7 7 2 junk"),
        "yaml-content": "bounds:\n  extents: [0, 10, 0, 10, 0, 5]\nblocks: []\n",
        "json-in-txt": json.dumps(WORLD_JSON),
        "start-outside": _no_query("start -5 1 1", "goal 9 1 1"),
        "goal-in-block": _no_query("start 1 1 1", "goal 4.5 3 2"),
        "boundary-huge": _w().replace("boundary 0 0 0 10 10 5", "boundary 0 0 0 1e300 1e300 1e300"),
        "boundary-negative-huge": _w().replace(
            "boundary 0 0 0 10 10 5", "boundary -1e308 -1e308 -1e308 1e308 1e308 1e308"
        ),
        "long-line": _w("block " + " ".join(["1"] * 200_000)),
    }
    # accepted and handled (exit 0 or 1 with a reason, or refused with one line): the check says what is right
    fine_text = {
        "bom": "\ufeff" + WORLD,
        "crlf": WORLD.replace("\n", "\r\n"),
        "cr-only": WORLD.replace("\n", "\r"),
        "tabs": WORLD.replace(" ", "\t"),
        "uppercase-keywords": WORLD.upper(),
        "trailing-comments": WORLD.replace("\n", "  # note\n"),
        "no-final-newline": WORLD.rstrip("\n"),
        "duplicate-block-twice": _w("block 4 0 0 5 7 5"),
        "duplicate-block-10000": _w(*["block 6 6 1 7 7 2"] * 10_000),
        "degenerate-block-flat": _w("block 6 6 1 7 7 1"),
        "degenerate-block-point": _w("block 6 6 1 6 6 1"),
        "commas": _w("block 6,6,1,7,7,2"),
        "block-outside-bounds": _w("block 20 20 20 30 30 30"),
        "block-sticking-out": _w("block 8 8 4 12 12 7"),
        "block-covers-world": _w("block -1 -1 -1 11 11 6"),
        "block-negative-zero": _w("block -0 -0 -0 0.5 0.5 0.5"),
        "block-scientific": _w("block 6e0 6E0 1e-0 7.0e+0 7 2"),
        "block-underscore-number": _w("block 6 6 1 7_0 7 2"),
        "fullwidth-digits": _w("block \uff16 6 1 7 7 2"),
        "colour-0-255": _w("block 6 6 1 7 7 2 0 255 128"),
        "colour-floats": _w("block 6 6 1 7 7 2 0.5 0.5 0.5"),
        "start-equals-goal": _no_query("start 1 1 1", "goal 1 1 1"),
        "start-on-margin": _no_query("start 3.75 1 1", "goal 9 1 1"),
        "start-in-wall-bare": _no_query("start 4.5 1 1", "goal 9 1 1"),
        "goal-unreachable": _w("block 4 0 0 5 10 5"),
        "latin1": WORLD.replace("start", "# caf\xe9\nstart").encode("latin-1"),
        "utf16": WORLD.encode("utf-16"),
        "many-blocks-3000": _many_blocks(3000),
        "tiny-world": "boundary 0 0 0 0.4 0.4 0.3\nstart 0.2 0.2 0.15\ngoal 0.21 0.2 0.15\n",
        "thin-world": "boundary 0 0 0 100 0.6 0.6\nstart 1 0.3 0.3\ngoal 99 0.3 0.3\n",
        "far-world": _w().replace("boundary 0 0 0 10 10 5", "boundary -1e6 -1e6 -1e6 1e6 1e6 1e6"),
        "offset-world": "boundary 1e6 1e6 0 1e6+10 1e6+10 5\n",
        "no-query": _no_query(),
        "unicode-comment": _w("# ☃ 雪 emoji 🚁"),
    }
    json_bad = {
        "json-empty-object": "{}",
        "json-array": "[1, 2, 3]",
        "json-string": '"world"',
        "json-null": "null",
        "json-no-bounds": json.dumps({"blocks": []}),
        "json-bounds-no-extents": json.dumps({"bounds": {}}),
        "json-extents-5": json.dumps({"bounds": {"extents": [0, 10, 0, 10, 0]}}),
        "json-extents-strings": json.dumps({"bounds": {"extents": ["0", "10", "0", "10", "0", "5"]}}),
        "json-extents-bool": json.dumps({"bounds": {"extents": [False, True, 0, 10, 0, 5]}}),
        "json-extents-null": json.dumps({"bounds": {"extents": [0, None, 0, 10, 0, 5]}}),
        "json-extents-nan": '{"bounds": {"extents": [0, NaN, 0, 10, 0, 5]}}',
        "json-extents-infinity": '{"bounds": {"extents": [0, Infinity, 0, 10, 0, 5]}}',
        "json-extents-inverted": json.dumps({"bounds": {"extents": [10, 0, 0, 10, 0, 5]}}),
        "json-blocks-object": json.dumps({"bounds": {"extents": [0, 10, 0, 10, 0, 5]}, "blocks": {"a": 1}}),
        "json-block-no-extents": json.dumps({"bounds": {"extents": [0, 10, 0, 10, 0, 5]}, "blocks": [{}]}),
        "json-block-colour-4": json.dumps(
            {**WORLD_JSON, "blocks": [{"extents": [4, 5, 0, 7, 0, 5], "color": [1, 0, 0, 1]}]}
        ),
        "json-block-colour-255": json.dumps(
            {**WORLD_JSON, "blocks": [{"extents": [4, 5, 0, 7, 0, 5], "color": [255, 0, 0]}]}
        ),
        "json-block-nan": '{"bounds": {"extents": [0, 10, 0, 10, 0, 5]}, '
        '"blocks": [{"extents": [4, NaN, 0, 7, 0, 5]}]}',
        "json-block-inverted": json.dumps({**WORLD_JSON, "blocks": [{"extents": [5, 4, 0, 7, 0, 5]}]}),
        "json-truncated": json.dumps(WORLD_JSON)[:-7],
        "json-trailing-comma": '{"bounds": {"extents": [0,10,0,10,0,5],}}',
        "json-deep": "[" * 100_000 + "]" * 100_000,
        "json-deep-object": '{"bounds": ' * 50_000 + "1" + "}" * 50_000,
        "json-huge-int": '{"bounds": {"extents": [0, 1' + "0" * 5000 + ", 0, 10, 0, 5]}}",
        "json-start-string": json.dumps({**WORLD_JSON, "start": "1,1,1"}),
        "json-start-2": json.dumps({**WORLD_JSON, "start": [1, 1]}),
        "json-goal-nan": json.dumps({**WORLD_JSON, "goal": [float("nan"), 1, 1]}),
        "json-unknown-key": json.dumps({**WORLD_JSON, "obstacles": []}),
        "json-binary": b"\x89PNG\r\n\x1a\n\x00\x00",
        "json-comments": "// a world\n" + json.dumps(WORLD_JSON),
    }
    json_fine = {
        "json-valid": json.dumps(WORLD_JSON),
        "json-bom": "\ufeff" + json.dumps(WORLD_JSON),
        "json-duplicate-keys": '{"bounds": {"extents": [0, 1, 0, 1, 0, 1]}, '
        '"bounds": {"extents": [0, 10, 0, 10, 0, 5]},'
        ' "start": [1, 1, 1], "goal": [9, 1, 1]}',
        "json-no-blocks": json.dumps(
            {"bounds": {"extents": [0, 10, 0, 10, 0, 5]}, "start": [1, 1, 1], "goal": [9, 1, 1]}
        ),
        "json-ints-as-floats": json.dumps(WORLD_JSON).replace("10", "10.000000000000000001"),
        "json-block-duplicate-1000": json.dumps({**WORLD_JSON, "blocks": WORLD_JSON["blocks"] * 1000}),
        "json-unicode-name": json.dumps({**WORLD_JSON, "name": "mönchengladbach ☃"}),
    }
    out = []
    for name, text in bad_text.items():
        files = {"w.txt": text}
        out.append(
            cli(
                "world",
                f"check-{name}",
                "maps",
                "check",
                "w.txt",
                files=files,
                expect=REFUSE
                if name not in ("start-outside", "goal-in-block", "boundary-huge", "boundary-negative-huge")
                else NOT_OK,
                timeout=60,
            )
        )
        out.append(
            cli(
                "world",
                f"plan-{name}",
                "plan",
                "w.txt",
                *PLAN,
                "--out",
                "o",
                files=files,
                expect=REFUSE
                if name not in ("start-outside", "goal-in-block", "boundary-huge", "boundary-negative-huge")
                else NOT_OK,
                timeout=60,
            )
        )
    for name, text in fine_text.items():
        files = {"w.txt": text}
        exp = ANY
        if name in (
            "bom",
            "crlf",
            "tabs",
            "trailing-comments",
            "no-final-newline",
            "duplicate-block-twice",
            "colour-0-255",
            "block-scientific",
            "block-outside-bounds",
            "block-sticking-out",
            "block-negative-zero",
            "commas",
        ):
            exp = OK
        if name in ("goal-unreachable", "block-covers-world", "latin1", "utf16", "offset-world"):
            exp = NOT_OK
        if name == "no-query":
            exp = OK
        out.append(cli("world", f"check-{name}", "maps", "check", "w.txt", files=files, expect=exp, timeout=60))
        pexp = REFUSE if name == "no-query" else (NOT_OK if exp == NOT_OK else ANY)
        out.append(
            cli("world", f"plan-{name}", "plan", "w.txt", *BOXES, "--out", "o", files=files, expect=pexp, timeout=60)
        )
    for name, text in json_bad.items():
        files = {"w.json": text}
        out.append(cli("world", f"check-{name}", "maps", "check", "w.json", files=files, expect=REFUSE))
        out.append(cli("world", f"convert-{name}", "maps", "convert", "w.json", "o.txt", files=files, expect=REFUSE))
    for name, text in json_fine.items():
        files = {"w.json": text}
        out.append(cli("world", f"check-{name}", "maps", "check", "w.json", files=files, expect=OK))
        out.append(
            cli(
                "world",
                f"plan-{name}",
                "plan",
                "w.json",
                *BOXES,
                "--out",
                "o",
                files=files,
                expect=OK,
                check=json_field("o/plan.json", "status", lambda v: "exact" in str(v), "not exact"),
            )
        )
    # not a world file at all
    specials = {
        "directory": {"w.txt": _mkdir},
        "fifo": {"w.txt": _fifo},
        "symlink-loop": {"w.txt": _symlink_loop},
        "sparse-3gb": {"w.txt": _sparse(3 * 2**30)},
        "missing": {},
    }
    for name, files in specials.items():
        out.append(cli("world", f"check-{name}", "maps", "check", "w.txt", files=files, expect=REFUSE, timeout=30))
        out.append(
            cli("world", f"plan-{name}", "plan", "w.txt", *PLAN, "--out", "o", files=files, expect=REFUSE, timeout=30)
        )
    out += [
        cli("world", "dev-null", "maps", "check", "/dev/null", files={}, expect=REFUSE),
        cli("world", "dev-zero", "maps", "check", "/dev/zero", files={}, expect=REFUSE, timeout=90),
        cli("world", "dev-urandom", "plan", "/dev/urandom", *PLAN, files={}, expect=REFUSE, timeout=90),
        cli("world", "proc-file", "maps", "check", "/proc/self/status", files={}, expect=REFUSE),
        cli("world", "yaml-world", "maps", "check", "w.yaml", files={"w.yaml": "bounds: [0, 10]\n"}, expect=REFUSE),
        cli("world", "yml-text-world", "plan", "w.yml", *BOXES, files={"w.yml": WORLD}, expect=ANY),
        cli("world", "toml-as-world", "maps", "check", "w.toml", files={"w.toml": "world = 1\n"}, expect=REFUSE),
        cli("world", "unknown-shipped-name", "plan", "map9", *PLAN, files={}, expect=REFUSE),
        cli("world", "shipped-name-case", "maps", "check", "MAP1", files={}, expect=ANY),
        cli("world", "shipped-city", "maps", "check", "city", files={}, expect=OK, timeout=60),
        cli("world", "empty-name", "maps", "check", "", files={}, expect=REFUSE),
        cli("world", "space-name", "maps", "check", " ", files={}, expect=REFUSE),
        cli("world", "dash-name", "maps", "check", "-", files={}, expect=REFUSE),
        cli("world", "newline-name", "maps", "check", "a\nb.txt", files={"a\nb.txt": WORLD}, expect=OK),
        cli("world", "unicode-name", "maps", "check", "wörld ☃.txt", files={"wörld ☃.txt": WORLD}, expect=OK),
        cli("world", "long-name-300", "maps", "check", "w" * 300 + ".txt", files={}, expect=REFUSE),
        cli("world", "long-path-5000", "maps", "check", "/".join(["d" * 200] * 25) + "/w.txt", files={}, expect=REFUSE),
        cli("world", "under-regular-file", "maps", "check", "w.txt/x.txt", expect=REFUSE),
        cli("world", "check-many-files", "maps", "check", "w.txt", "w.txt", "map1", expect=OK),
        cli("world", "check-one-bad-of-two", "maps", "check", "w.txt", "nope.txt", expect=REFUSE),
        cli(
            "world",
            "clip-sticking-out",
            "maps",
            "check",
            "w.txt",
            "--clip",
            files={"w.txt": _w("block 8 8 4 12 12 7")},
            expect=OK,
        ),
        cli(
            "world",
            "big-random-20000",
            "maps",
            "check",
            "w.txt",
            "--margin",
            "0.05",
            files={"w.txt": _many_blocks(20_000) + "start 0.5 0.5 0.5\ngoal 99.5 99.5 19.5\n"},
            expect=ANY,
            timeout=90,
        ),
        cli(
            "world",
            "duplicate-block-10000-boxes-plan",
            "plan",
            "w.txt",
            "--planner",
            "boxes",
            files={"w.txt": _w(*["block 6 6 1 7 7 2"] * 10_000)},
            expect=OK,
            timeout=60,
        ),
    ]
    return out


def _qfile(text):
    return {"w.txt": WORLD, "q.txt": text}


def query_cases() -> list[Case]:
    out = []
    vec_bad = [
        "nan,1,1",
        "1,nan,1",
        "inf,1,1",
        "-inf,1,1",
        "1,1",
        "1,1,1,1",
        "a,b,c",
        "",
        " ",
        ",,,",
        "1;1;1",
        "1e400,1,1",
        "1,,1",
        "0x1,1,1",
        "(1,1,1)",
        "[1,1,1]",
        "1,1,1,",
        "1 1",
        "--",
        "1e308,1e308,1e308",
    ]
    for i, v in enumerate(vec_bad):
        out.append(
            cli(
                "query",
                f"check-start-{i}-{v or 'empty'}",
                "maps",
                "check",
                "w.txt",
                "--start",
                v,
                "--goal",
                "9,1,1",
                expect=REFUSE if i not in (16,) else ANY,
            )
        )
        out.append(
            cli(
                "query",
                f"plan-goal-{i}-{v or 'empty'}",
                "plan",
                "w.txt",
                *PLAN,
                "--start",
                "1,1,1",
                "--goal",
                v,
                "--out",
                "o",
                expect=REFUSE if i not in (16,) else ANY,
            )
        )
    geo = {  # geometric trouble: refused (2) or a stated failure (1), never success
        "start-outside": ("-1,1,1", "9,1,1"),
        "goal-outside-z": ("1,1,1", "9,1,50"),
        "start-in-block": ("4.5,3,2", "9,1,1"),
        "goal-in-block": ("1,1,1", "4.5,6.9,4.9"),
        "start-on-boundary": ("0,0,0", "9,1,1"),
        "goal-on-corner": ("1,1,1", "10,10,5"),
        "both-in-block": ("4.2,1,1", "4.8,1,1"),
        "goal-far": ("1,1,1", "1e9,1,1"),
        "goal-negative-zero": ("1,1,1", "-0,-0,-0"),
    }
    for name, (s, g) in geo.items():  # an end on the bound is repaired inward (the bare box touches nothing)
        exp = ANY if name in ("start-on-boundary", "goal-on-corner", "goal-negative-zero") else NOT_OK
        out.append(cli("query", f"check-{name}", "maps", "check", "w.txt", "--start", s, "--goal", g, expect=exp))
        out.append(
            cli("query", f"plan-{name}", "plan", "w.txt", *BOXES, "--start", s, "--goal", g, "--out", "o", expect=exp)
        )
    fine = {
        "start-equals-goal": ("1,1,1", "1,1,1"),
        "space-separated": ("1 1 1", "9 1 1"),
        "negative-joined": ("1,1,1", "9,1,1"),
        "plus-signs": ("+1,+1,+1", "+9,+1,+1"),
        "scientific": ("1e0,1e0,1e0", "9e0,1E0,1.0e+0"),
        "near-margin": ("3.75,1,1", "9,1,1"),
        "margin-repair": ("4.1,8,2", "9,1,1"),
    }
    for name, (s, g) in fine.items():
        out.append(
            cli(
                "query",
                f"plan-{name}",
                "plan",
                "w.txt",
                *BOXES,
                "--start",
                s,
                "--goal",
                g,
                "--out",
                "o",
                expect=ANY if name in ("start-equals-goal", "margin-repair") else OK,
            )
        )
    out += [
        cli("query", "start-only", "plan", "w.txt", *PLAN, "--start", "1,1,1", expect=REFUSE),
        cli("query", "goal-only", "maps", "check", "w.txt", "--goal", "9,1,1", expect=REFUSE),
        cli(
            "query",
            "start-negative-split",
            "plan",
            "w.txt",
            *PLAN,
            "--start",
            "-1,1,1",
            "--goal",
            "9,1,1",
            expect=NOT_OK,
        ),
        cli(
            "query",
            "start-twice-flag",
            "plan",
            "w.txt",
            *BOXES,
            "--start",
            "2,1,1",
            "--start",
            "1,1,1",
            "--goal",
            "9,1,1",
            expect=ANY,
        ),
        cli(
            "query",
            "query-and-start",
            "plan",
            "w.txt",
            *PLAN,
            "--query",
            "q.txt",
            "--start",
            "1,1,1",
            "--goal",
            "9,1,1",
            files=_qfile("start 1 1 1\ngoal 9 1 1\n"),
            expect=REFUSE,
        ),
    ]
    qbad = {
        "q-empty": "",
        "q-no-goal": "start 1 1 1\n",
        "q-no-start": "goal 9 1 1\n",
        "q-extra-keyword": "start 1 1 1\ngoal 9 1 1\nblock 1 1 1 2 2 2\n",
        "q-second-start": "start 1 1 1\nstart 2 2 2\ngoal 9 1 1\n",
        "q-nan": "start nan 1 1\ngoal 9 1 1\n",
        "q-inf": "start 1 1 1\ngoal 9 inf 1\n",
        "q-two-numbers": "start 1 1\ngoal 9 1 1\n",
        "q-words": "start a b c\ngoal 9 1 1\n",
        "q-binary": b"\x00\x01\x02",
        "q-json": '{"start": [1, 1, 1], "goal": [9, 1, 1]}',
        "q-latin1": "start 1 1 1 # caf\xe9\ngoal 9 1 1\n".encode("latin-1"),
    }
    for name, text in qbad.items():
        out.append(
            cli(
                "query",
                f"check-{name}",
                "maps",
                "check",
                "w.txt",
                "--query",
                "q.txt",
                files=_qfile(text),
                expect=REFUSE,
            )
        )
        out.append(
            cli(
                "query",
                f"plan-{name}",
                "plan",
                "w.txt",
                *PLAN,
                "--query",
                "q.txt",
                "--out",
                "o",
                files=_qfile(text),
                expect=REFUSE,
            )
        )
    qfine = {
        "q-colon-form": "start: (1, 1, 1)\ngoal: (9, 1, 1)\n",
        "q-bom": "\ufeffstart 1 1 1\ngoal 9 1 1\n",
        "q-crlf": "start 1 1 1\r\ngoal 9 1 1\r\n",
        "q-comments": "# q\nstart 1 1 1 # s\n\ngoal 9 1 1\n",
        "q-uppercase": "START 1 1 1\nGOAL 9 1 1\n",
    }
    for name, text in qfine.items():
        out.append(
            cli(
                "query",
                f"plan-{name}",
                "plan",
                "w.txt",
                *BOXES,
                "--query",
                "q.txt",
                "--out",
                "o",
                files=_qfile(text),
                expect=OK,
            )
        )
    out += [
        cli("query", "q-missing", "plan", "w.txt", *PLAN, "--query", "nope.txt", expect=REFUSE),
        cli(
            "query",
            "q-directory",
            "plan",
            "w.txt",
            *PLAN,
            "--query",
            "qd",
            files={"w.txt": WORLD, "qd": _mkdir},
            expect=REFUSE,
        ),
        cli(
            "query",
            "q-fifo",
            "maps",
            "check",
            "w.txt",
            "--query",
            "qf",
            files={"w.txt": WORLD, "qf": _fifo},
            expect=REFUSE,
            timeout=20,
        ),
        cli("query", "q-empty-name", "maps", "check", "w.txt", "--query", "", expect=ANY),
    ]
    for v, exp in (
        ("-1", REFUSE),
        ("nan", REFUSE),
        ("inf", REFUSE),
        ("-inf", REFUSE),
        ("1e300", ANY),
        ("abc", REFUSE),
        ("", REFUSE),
        ("0", OK),
        ("0.5", OK),
        ("-0", OK),
    ):
        out.append(
            cli(
                "query",
                f"check-goal-tolerance-{v or 'empty'}",
                "maps",
                "check",
                "w.txt",
                "--goal-tolerance",
                v,
                expect=exp,
            )
        )
        out.append(
            cli(
                "query",
                f"plan-goal-tolerance-{v or 'empty'}",
                "plan",
                "w.txt",
                *BOXES,
                "--goal-tolerance",
                v,
                "--out",
                "o",
                expect=exp if exp != OK else ANY,
            )
        )
    return out


def flag_cases() -> list[Case]:
    """Every numeric option of every command with hostile values, and every named option with bad names."""
    out = []
    base = {
        "plan": ("plan", "w.txt", "--planner", "boxes", "--time", "5"),
        "traj": ("traj", "w.txt", "--planner", "boxes", "--time", "5"),
        "fly": ("fly", "w.txt", "--planner", "boxes", "--time", "5"),
        "run": ("run", "w.txt", "--planner", "boxes", "--time", "5"),
    }
    numeric = {  # option -> (command, values refused beyond the common ones)
        "--margin": ("plan", ["-1", "-0.001"]),
        "--time": ("plan", ["-1", "0"]),
        "--iterations": ("plan", ["-1", "0", "1.5"]),
        "--seed": ("plan", ["-1", "0", "1.5"]),
        "--goal-tolerance": ("plan", ["-1"]),
        "--order": ("traj", ["-1", "0", "1.5", "99"]),
        "--continuity": ("traj", ["-1", "1.5", "99"]),
        "--max-piece": ("traj", ["-1", "0"]),
        "--max-pieces": ("traj", ["-1", "0", "1.5"]),
        "--limit-parts": ("traj", ["-1", "0", "99", "1.5"]),
        "--limit-refine": ("traj", ["-1", "99", "1.5"]),
        "--bound-nodes": ("traj", ["-1", "1.5"]),
        "--vmax": ("traj", ["-1", "0"]),
        "--amax": ("traj", ["-1", "0"]),
        "--time-weight": ("traj", ["-1"]),
        "--max-resolves": ("traj", ["-1", "1.5"]),
        "--solver-time": ("traj", ["-1", "0"]),
        "--rate": ("traj", ["-1", "0", "1e6"]),
        "--dt": ("fly", ["-1", "0", "1"]),
        "--speed": ("run", ["-1", "0"]),
        "--follow": ("run", ["-1", "0"]),
        "--body-scale": ("run", ["-1", "0"]),
    }
    common_bad = ["nan", "inf", "-inf", "abc", "", "1e309", "0x10", "1,5"]
    for opt, (cmd, bad) in numeric.items():
        for v in common_bad + bad:
            out.append(
                cli("flags", f"{cmd}{opt}={v or 'empty'}", *base[cmd], opt, v, "--out", "o", expect=REFUSE, timeout=60)
            )
        for v in ("1e300", "-1e300", "1e-300"):
            if v == "-1e300" and "-1" in bad or v == "1e-300" and opt in ("--dt", "--speed"):
                exp = REFUSE if v == "-1e300" else ANY
            else:
                exp = ANY
            out.append(cli("flags", f"{cmd}{opt}={v}", *base[cmd], opt, v, "--out", "o", expect=exp, timeout=60))
    # --time 1e300 and a huge iteration count must stay bounded by the other budget
    out.append(
        cli(
            "flags",
            "plan-time-huge-with-iterations",
            "plan",
            "w.txt",
            "--time",
            "1e300",
            "--iterations",
            "200",
            "--seed",
            "1",
            "--out",
            "o",
            expect=ANY,
        )
    )
    out.append(
        cli(
            "flags",
            "plan-iterations-huge-with-time",
            "plan",
            "w.txt",
            "--time",
            "0.5",
            "--iterations",
            "10000000000000000000000",
            "--seed",
            "1",
            "--out",
            "o",
            expect=ANY,
        )
    )
    names = {
        "--planner": (
            "plan",
            [
                "nope",
                "",
                " ",
                "RRTstar:",
                "RRTstar:range",
                "RRTstar:range=",
                "RRTstar:range=abc",
                "RRTstar:range=-1",
                "RRTstar:range=nan",
                "RRTstar:bogus=1",
                "RRTstar:range=1,range=2",
                "RRTstar:=1",
                ":range=1",
                "rrtstar",
                "RRTstar::range=1",
                "RRTstar:range=1e400",
                "RRTstar:goal_bias=2",
                "boxes:range=1",
                "PRM:sampler=nope",
                "RRTstar:sampler=boxes",
                "RRT*",
                "RRTstar;rm -rf",
                "RRTstar:range=1;",
                "RRTstar:range=inf",
            ],
        ),
        "--space": ("plan", ["nope", "", "R3", "se2", "SE3 "]),
        "--objective": ("plan", ["nope", "", "length+", "clearance"]),
        "--preset": ("traj", ["nope", "", "REPORT"]),
        "--minimize": ("traj", ["nope", "", "velocity2", "-1"]),
        "--solver": ("traj", ["nope", "", "CLARABEL", "clarabel "]),
        "--corridor": ("traj", ["nope", ""]),
        "--waypoints": ("traj", ["nope", ""]),
        "--time-allocation": ("traj", ["nope", "", "optimized"]),
        "--vehicle": ("fly", ["nope", "", "nope.toml", "/etc/passwd", "/dev/null", "."]),
        "--controller": ("fly", ["nope", "", "PX4-PID"]),
        "--gains": ("fly", ["nope", "", "nope.toml", "/dev/null", ".", "tello"]),
    }
    for opt, (cmd, bad) in names.items():
        for v in bad:
            exp = REFUSE
            if opt == "--planner" and v in ("RRTstar:range=1;", "rrtstar", "RRTstar:"):
                exp = ANY
            out.append(cli("flags", f"{cmd}{opt}={v or 'empty'}", *base[cmd], opt, v, "--out", "o", expect=exp))
    # options in combinations a back end or planner cannot honour: refused before any work
    combos = [
        ("traj-kkt-corridor", "traj", ("--solver", "kkt", "--corridor", "bernstein")),
        ("traj-quintic-order", "traj", ("--solver", "quintic", "--order", "9")),
        ("traj-osqp-cones", "traj", ("--solver", "osqp", "--time-allocation", "optimised")),
        ("traj-order-3-snap", "traj", ("--order", "3", "--minimize", "snap")),
        ("traj-continuity-over-degree", "traj", ("--order", "5", "--continuity", "6")),
        ("traj-limit-refine-scaled", "traj", ("--time-allocation", "scaled", "--limit-refine", "4")),
        ("traj-qp-limits-optimised", "traj", ("--qp-limits",)),
        ("traj-refine-times-optimised", "traj", ("--refine-times",)),
        ("plan-prm-iterations", "plan", ("--planner", "PRM", "--iterations", "100")),
        ("plan-boxes-se3", "plan", ("--planner", "boxes", "--space", "se3")),
        ("plan-boxes-tolerance", "plan", ("--planner", "boxes", "--goal-tolerance", "0.5")),
        ("fly-se3-px4-gains", "fly", ("--controller", "se3", "--gains", "tello-gains")),
        ("fly-vehicle-gains-mismatch", "fly", ("--vehicle", "course-starter", "--gains", "tello-gains")),
        ("fly-dt-controller-rate", "fly", ("--dt", "0.0007")),
        ("traj-solver-time-kkt", "traj", ("--solver", "kkt", "--solver-time", "1")),
        ("plan-report-rrtstar-objective", "plan", ("--planner", "report-rrtstar", "--objective", "length+clearance")),
        ("plan-quiet-json", "plan", ("--quiet", "--json")),
        ("run-no-files-and-out", "run", ("--no-files",)),
    ]
    for name, cmd, extra in combos:
        exp = (
            ANY
            if name
            in (
                "traj-order-3-snap",
                "fly-dt-controller-rate",
                "plan-quiet-json",
                "traj-osqp-cones",
                "traj-qp-limits-optimised",
                "traj-limit-refine-scaled",
                "fly-vehicle-gains-mismatch",
            )
            else REFUSE
        )
        out.append(cli("flags", name, *base[cmd], *extra, "--out", "o", expect=exp))
    # unknown, misspelt and misplaced options: argparse's one line, and never a suggestion of itself
    for cmd, opt in (
        ("traj", "--no-files"),
        ("plan", "--video"),
        ("plan", "--orderr"),
        ("fly", "--trajectroy"),
        ("bench", "--db2"),
        ("maps", "--json"),
        ("report", "--format"),
        ("plan", "--out="),
    ):
        argv = (cmd, "w.txt", opt) if cmd not in ("bench", "report", "maps") else (cmd, opt)

        def no_self(d, rc, out_, err, opt=opt):
            return f"suggests {opt} itself" if f"did you mean '{opt}'" in err else None

        out.append(cli("flags", f"unknown-{cmd}{opt}", *argv, expect=REFUSE, check=no_self))
    simple = [
        ("no-command", ()),
        ("bad-command", ("plna",)),
        ("maps-no-sub", ("maps",)),
        ("maps-bad-sub", ("maps", "chek")),
        ("plan-no-map", ("plan",)),
        ("plan-two-maps", ("plan", "w.txt", "w.txt")),
        ("completion-bad-shell", ("completion", "fish")),
        ("export-bad-format", ("export", "x.db", "--format", "xml")),
        ("run-bad-format", ("run", "w.txt", "--format", "jpg")),
        ("demo-bad-maps", ("demo", "--maps", "map9", "--out", "o")),
        ("demo-empty-maps", ("demo", "--maps", "", "--out", "o")),
        ("demo-seed-0", ("demo", "--seed", "0", "--out", "o")),
        ("demo-iterations-0", ("demo", "--iterations", "0", "--out", "o")),
        ("demo-iterations-neg", ("demo", "--iterations", "-5", "--out", "o")),
        ("demo-maps-commas", ("demo", "--maps", ",,,", "--out", "o")),
        ("demo-out-empty", ("demo", "--out", "")),
        ("help-flag-value", ("plan", "--help=1")),
        ("dash-dash", ("plan", "--", "--time", "1")),
    ]
    for name, argv in simple:
        out.append(cli("flags", name, *argv, expect=REFUSE))
    listings = [
        ("planners",),
        ("planners", "--json"),
        ("solvers",),
        ("solvers", "--json"),
        ("controllers",),
        ("controllers", "--json"),
        ("maps", "list"),
        ("completion", "bash"),
        ("completion", "zsh"),
        ("completion", "tcsh"),
        ("--version",),
        ("--help",),
        ("plan", "--help"),
        ("bench", "--help"),
    ]
    for argv in listings:

        def listing_ok(d, rc, out_, err, argv=argv):
            if "--json" in argv:
                strict_json(out_)
            return None if out_.strip() else "printed nothing"

        out.append(cli("flags", "list-" + "-".join(a.strip("-") for a in argv), *argv, expect=OK, check=listing_ok))
    out.append(cli("flags", "planners-json-extra", "planners", "--json", "--json", expect=ANY))
    return out


def _toml(text):
    return {"w.txt": WORLD, "s.toml": text}


SCEN = 'world = "w.txt"\nstages = ["plan"]\n[planning]\nplanner = "boxes"\ntime_limit = 5.0\n'


def scenario_cases() -> list[Case]:
    bad = {
        "invalid-toml": "world = \n",
        "unknown-top-key": SCEN + "\nbogus = 1\n",
        "unknown-section": SCEN + "[bogus]\nx = 1\n",
        "unknown-planning-key": SCEN + "seeed = 1\n",
        "margin-string": SCEN + '[robot]\nmargin = "0.2"\n',
        "margin-nan": SCEN + "[robot]\nmargin = nan\n",
        "margin-inf": SCEN + "[robot]\nmargin = inf\n",
        "margin-negative": SCEN + "[robot]\nmargin = -0.1\n",
        "seed-true": SCEN + "seed = true\n",
        "seed-float": SCEN + "seed = 1.5\n",
        "seed-zero": SCEN + "seed = 0\n",
        "seed-huge": SCEN + "seed = 99999999999999999999\n",
        "time-string": SCEN.replace("time_limit = 5.0", 'time_limit = "5"'),
        "time-negative": SCEN.replace("time_limit = 5.0", "time_limit = -5.0"),
        "time-nan": SCEN.replace("time_limit = 5.0", "time_limit = nan"),
        "time-date": SCEN.replace("time_limit = 5.0", "time_limit = 1979-05-27"),
        "iterations-array": SCEN + "iterations = [1, 2]\n",
        "world-missing": 'stages = ["plan"]\n',
        "world-int": 'world = 5\nstages = ["plan"]\n',
        "world-nonexistent": 'world = "nope.txt"\nstages = ["plan"]\n',
        "world-empty": 'world = ""\nstages = ["plan"]\n',
        "world-dir": 'world = "."\nstages = ["plan"]\n',
        "stages-string": SCEN.replace('stages = ["plan"]', 'stages = "plan"'),
        "stages-not-prefix": SCEN.replace('stages = ["plan"]', 'stages = ["trajectory"]'),
        "stages-empty": SCEN.replace('stages = ["plan"]', "stages = []"),
        "stages-duplicate": SCEN.replace('stages = ["plan"]', 'stages = ["plan", "plan"]'),
        "stages-unknown": SCEN.replace('stages = ["plan"]', 'stages = ["plan", "fly"]'),
        "planner-params-list": SCEN.replace('planner = "boxes"', 'planner = {name = "RRTstar", params = [1, 2]}'),
        "planner-params-bad-key": SCEN.replace(
            'planner = "boxes"', 'planner = {name = "RRTstar", params = {bogus = 1}}'
        ),
        "planner-params-bad-value": SCEN.replace(
            'planner = "boxes"', 'planner = {name = "RRTstar", params = {range = -1}}'
        ),
        "planner-params-string-num": SCEN.replace(
            'planner = "boxes"', 'planner = {name = "RRTstar", params = {range = "x"}}'
        ),
        "planner-no-name": SCEN.replace('planner = "boxes"', "planner = {params = {range = 1}}"),
        "planner-extra-key": SCEN.replace('planner = "boxes"', 'planner = {name = "RRTstar", colour = 1}'),
        "planner-int": SCEN.replace('planner = "boxes"', "planner = 5"),
        "planner-unknown": SCEN.replace('planner = "boxes"', 'planner = "nope"'),
        "planner-array": SCEN.replace('planner = "boxes"', 'planner = ["RRTstar"]'),
        "deep-nesting": "x = " + "[" * 20_000 + "]" * 20_000 + "\n",
        "deep-tables": "a = " + "{b = " * 5000 + "1" + "}" * 5000 + "\n",
        "integer-5000-digits": SCEN + "seed = 1" + "0" * 5000 + "\n",
        "float-5000-digits": SCEN.replace("time_limit = 5.0", "time_limit = 1" + "0" * 5000 + ".0"),
        "duplicate-key": SCEN + "seed = 1\nseed = 2\n",
        "binary": b"\x00\xff\xfe",
        "latin1": (SCEN + "# caf\xe9\n").encode("latin-1"),
        "query-start-only": SCEN + "[query]\nstart = [1.0, 1.0, 1.0]\n",
        "query-goal-nan": SCEN + "[query]\nstart = [1.0, 1.0, 1.0]\ngoal = [nan, 1.0, 1.0]\n",
        "query-goal-2": SCEN + "[query]\nstart = [1.0, 1.0, 1.0]\ngoal = [9.0, 1.0]\n",
        "query-goal-strings": SCEN + '[query]\nstart = [1.0, 1.0, 1.0]\ngoal = ["9", "1", "1"]\n',
        "half-extents-2": SCEN + "[robot]\nhalf_extents = [0.05, 0.05]\n",
        "half-extents-negative": SCEN + "[robot]\nhalf_extents = [0.05, -0.05, 0.02]\n",
        "robot-array-of-tables": SCEN + "[[robot]]\nmargin = 0.1\n",
        "degree-99": SCEN.replace('["plan"]', '["plan", "trajectory"]') + "[trajectory.qp]\ndegree = 99\n",
        "minimize-bogus": SCEN.replace('["plan"]', '["plan", "trajectory"]') + '[trajectory.qp]\nminimize = "bogus"\n',
        "solver-bogus": SCEN.replace('["plan"]', '["plan", "trajectory"]') + '[trajectory]\nsolver = "bogus"\n',
        "vmax-zero": SCEN.replace('["plan"]', '["plan", "trajectory"]') + "[trajectory]\nvmax = 0.0\n",
        "trajectory-qp-string": SCEN.replace('["plan"]', '["plan", "trajectory"]') + '[trajectory]\nqp = "report"\n',
        "dt-zero": SCEN.replace('["plan"]', '["plan", "trajectory", "flight"]') + "[flight]\ndt = 0.0\n",
        "vehicle-bogus": SCEN.replace('["plan"]', '["plan", "trajectory", "flight"]') + '[flight]\nvehicle = "bogus"\n',
        "gains-empty": SCEN.replace('["plan"]', '["plan", "trajectory", "flight"]') + '[flight]\ngains = ""\n',
        "vehicle-empty": SCEN.replace('["plan"]', '["plan", "trajectory", "flight"]') + '[flight]\nvehicle = ""\n',
        "flight-keys-without-flight": SCEN + "[flight]\ndt = 0.001\n",
        "trajectory-keys-without-trajectory": SCEN + "[trajectory]\nvmax = 1.0\n",
        "huge-string": SCEN + '[flight]\nvehicle = "' + "v" * 1_000_000 + '"\n',
        "empty-file": "",
        "only-comment": "# nothing\n",
        "tolerance-negative": SCEN + "[query]\ngoal_tolerance = -1.0\n",
    }
    fine = {
        "bom": "\ufeff" + SCEN,
        "crlf": SCEN.replace("\n", "\r\n"),
        "plain": SCEN,
        "planner-table": SCEN.replace('planner = "boxes"', 'planner = {name = "boxes"}'),
        "inline-robot": "robot = {margin = 0.2}\n" + SCEN,
        "int-for-float": SCEN.replace("5.0", "5"),
        "unicode-comment": SCEN + "# ☃ 🚁\n",
    }
    out = []
    for name, text in bad.items():
        exp = REFUSE
        if name in ("flight-keys-without-flight", "trajectory-keys-without-trajectory", "huge-string"):
            exp = ANY  # a scenario holds every stage's settings; `plan scenario.toml` runs a prefix of them
        out.append(cli("toml", f"scenario-{name}", "run", "s.toml", "--out", "o", files=_toml(text), expect=exp))
    for name, text in fine.items():
        out.append(
            cli(
                "toml",
                f"scenario-{name}",
                "run",
                "s.toml",
                "--out",
                "o",
                files=_toml(text),
                expect=OK,
                check=json_field("o/run.json", "ok", lambda v: v is True, "not ok"),
            )
        )
    out += [
        cli("toml", "scenario-missing", "run", "nope.toml", "--out", "o", expect=REFUSE),
        cli("toml", "scenario-dir", "run", "d.toml", "--out", "o", files={"d.toml": _mkdir}, expect=REFUSE),
        cli(
            "toml",
            "scenario-flag-override-bad",
            "run",
            "s.toml",
            "--margin",
            "nan",
            "--out",
            "o",
            files=_toml(SCEN),
            expect=REFUSE,
        ),
        cli(
            "toml",
            "scenario-flag-override",
            "run",
            "s.toml",
            "--margin",
            "0.2",
            "--out",
            "o",
            files=_toml(SCEN),
            expect=OK,
        ),
        cli(
            "toml",
            "scenario-world-relative",
            "run",
            "sub/s.toml",
            "--out",
            "o",
            files={"sub/w.txt": WORLD, "sub/s.toml": SCEN},
            expect=OK,
        ),
        cli("toml", "scenario-as-plan-map", "plan", "s.toml", "--out", "o", files=_toml(SCEN), expect=ANY),
    ]
    # vehicle and gains TOML files
    veh_bad = {
        "empty": "",
        "invalid": "mass = \n",
        "unknown-key": "bogus = 1\n",
        "mass-negative": "mass = -1.0\n",
        "mass-nan": "mass = nan\n",
        "mass-string": 'mass = "1"\n',
        "deep": "a = " + "[" * 5000 + "]" * 5000,
        "binary": b"\x00\x01",
    }
    for name, text in veh_bad.items():
        out.append(
            cli(
                "toml",
                f"vehicle-{name}",
                "fly",
                "w.txt",
                *BOXES,
                "--vehicle",
                "v.toml",
                "--out",
                "o",
                files={"w.txt": WORLD, "v.toml": text},
                expect=REFUSE,
            )
        )
        out.append(
            cli(
                "toml",
                f"gains-{name}",
                "fly",
                "w.txt",
                *BOXES,
                "--gains",
                "g.toml",
                "--out",
                "o",
                files={"w.txt": WORLD, "g.toml": text},
                expect=REFUSE,
            )
        )
    return out


SWEEP = """[sweep]
name = "h"
maps = ["w.txt"]
runs = 1
seed = 1
time_limit = 0.5
stages = ["plan"]

[[planners]]
name = "boxes"
"""


def _sw(text):
    return {"w.txt": WORLD, "s.toml": text}


def sweep_cases() -> list[Case]:
    bad = {
        "no-planners": SWEEP.split("[[planners]]")[0],
        "planners-empty": "planners = []\n" + SWEEP.split("[[planners]]")[0],
        "planners-int": "planners = 5\n" + SWEEP.split("[[planners]]")[0],
        "planner-unknown": SWEEP.replace('name = "boxes"', 'name = "nope"'),
        "planner-params-list": SWEEP + "params = [1, 2]\n",
        "planner-grid-bad": SWEEP.replace('name = "boxes"', 'name = "RRTstar"') + '[planners.grid]\nrange = "x"\n',
        "planner-grid-empty": SWEEP.replace('name = "boxes"', 'name = "RRTstar"') + "[planners.grid]\nrange = []\n",
        "planner-grid-duplicate": SWEEP.replace('name = "boxes"', 'name = "RRTstar"')
        + "[planners.grid]\nrange = [1.0, 1.0]\n",
        "sweep-unknown-key": SWEEP.replace('name = "h"', 'name = "h"\nbogus = 1'),
        "runs-zero": SWEEP.replace("runs = 1", "runs = 0"),
        "runs-negative": SWEEP.replace("runs = 1", "runs = -1"),
        "runs-string": SWEEP.replace("runs = 1", 'runs = "1"'),
        "runs-true": SWEEP.replace("runs = 1", "runs = true"),
        "runs-float": SWEEP.replace("runs = 1", "runs = 1.5"),
        "runs-huge": SWEEP.replace("runs = 1", "runs = 10000000000"),
        "runs-5000-digits": SWEEP.replace("runs = 1", "runs = 1" + "0" * 5000),
        "maps-empty": SWEEP.replace('maps = ["w.txt"]', "maps = []"),
        "maps-nonexistent": SWEEP.replace('maps = ["w.txt"]', 'maps = ["nope.txt"]'),
        "maps-glob-nothing": SWEEP.replace('maps = ["w.txt"]', 'maps = ["*.nothing"]'),
        "maps-int": SWEEP.replace('maps = ["w.txt"]', "maps = [5]"),
        "maps-bad-world": SWEEP.replace('maps = ["w.txt"]', 'maps = ["s.toml"]'),
        "time-nan": SWEEP.replace("time_limit = 0.5", "time_limit = nan"),
        "time-negative": SWEEP.replace("time_limit = 0.5", "time_limit = -1.0"),
        "seed-zero": SWEEP.replace("seed = 1", "seed = 0"),
        "stages-bad": SWEEP.replace('stages = ["plan"]', 'stages = ["flight"]'),
        "queries-bogus": SWEEP.replace('name = "h"', 'name = "h"\nqueries = "bogus"'),
        "queries-random-negative": SWEEP.replace('name = "h"', 'name = "h"\nqueries = { random = -1, seed = 1 }'),
        "queries-random-huge": SWEEP.replace('name = "h"', 'name = "h"\nqueries = { random = 100000000000, seed = 1 }'),
        "queries-random-extra": SWEEP.replace('name = "h"', 'name = "h"\nqueries = { random = 2, seed = 1, x = 1 }'),
        "margin-list-empty": SWEEP.replace('name = "h"', 'name = "h"\nmargin = []'),
        "robot-2": SWEEP.replace('name = "h"', 'name = "h"\nrobot = [0.1, 0.1]'),
        "run-timeout-zero": SWEEP.replace('name = "h"', 'name = "h"\nrun_timeout = 0'),
        "grid-huge": SWEEP + '[grid]\n"robot.margin" = [' + ", ".join(f"0.{i:04d}1" for i in range(1000)) + "]\n"
        '"planning.seed" = [' + ", ".join(str(i + 1) for i in range(1000)) + "]\n",
        "grid-unknown-key": SWEEP + '[grid]\n"planning.bogus" = [1, 2]\n',
        "grid-own-axis": SWEEP + '[grid]\n"planning.planner" = ["RRTstar", "boxes"]\n',
        "grid-empty-axis": SWEEP + '[grid]\n"robot.margin" = []\n',
        "grid-duplicate": SWEEP + '[grid]\n"robot.margin" = [0.1, 0.1]\n',
        "grid-bad-value": SWEEP + '[grid]\n"robot.margin" = [0.1, "x"]\n',
        "grid-flight-without-flight": SWEEP + '[grid]\n"flight.dt" = [0.001, 0.0005]\n',
        "grid-trajectory-without-trajectory": SWEEP + '[grid]\n"trajectory.max_piece" = [3.0, 6.0]\n',
        "trajectory-orders-empty": SWEEP.replace('["plan"]', '["plan", "trajectory"]') + "[trajectory]\norders = []\n",
        "trajectory-orders-99": SWEEP.replace('["plan"]', '["plan", "trajectory"]') + "[trajectory]\norders = [99]\n",
        "trajectory-solver-bogus": SWEEP.replace('["plan"]', '["plan", "trajectory"]')
        + '[trajectory]\nsolvers = ["nope"]\n',
        "trajectory-unknown": SWEEP.replace('["plan"]', '["plan", "trajectory"]') + "[trajectory]\nbogus = [1]\n",
        "flight-vehicle-bogus": SWEEP.replace('["plan"]', '["plan", "trajectory", "flight"]')
        + '[flight]\nvehicles = ["nope"]\n',
        "flight-without-flight-stage": SWEEP + '[flight]\nvehicles = ["tello"]\n',
        "deep-nesting": SWEEP + "x = " + "[" * 20_000 + "]" * 20_000 + "\n",
        "invalid-toml": SWEEP + "[sweep\n",
        "binary": b"\x00\xff",
        "empty": "",
        "trajectory-grid-huge": SWEEP.replace('["plan"]', '["plan", "trajectory"]')
        + '[grid]\n"trajectory.max_piece" = ['
        + ", ".join(f"{1 + i / 1000:.4f}" for i in range(20000))
        + "]\n",
    }
    fine = {
        "plain": SWEEP,
        "bom": "\ufeff" + SWEEP,
        "crlf": SWEEP.replace("\n", "\r\n"),
        "grid-small": SWEEP + '[grid]\n"robot.margin" = [0.2, 0.25]\n',
        "grid-one-value": SWEEP + '[grid]\n"robot.margin" = 0.1\n',  # one value or a list (config._axis)
        "planner-string-list": 'planners = ["boxes", "RRTConnect:range=2"]\n' + SWEEP.split("[[planners]]")[0],
        "queries-random": SWEEP.replace('name = "h"', 'name = "h"\nqueries = { random = 2, seed = 3 }'),
        "unicode-name": SWEEP.replace('name = "h"', 'name = "häus ☃"'),
    }
    out = []
    for name, text in bad.items():
        if name == "flight-without-flight-stage":  # a stage's table is checked even when not run (config.py)
            out.append(
                cli("sweep", f"dry-{name}", "bench", "s.toml", "--dry-run", "--db", "b.db", files=_sw(text), expect=ANY)
            )
            continue
        if name == "no-planners":  # no planners: RRTstar (the README's default)
            out.append(
                cli("sweep", f"dry-{name}", "bench", "s.toml", "--dry-run", "--db", "b.db", files=_sw(text), expect=OK)
            )
            continue
        out.append(
            cli(
                "sweep",
                f"dry-{name}",
                "bench",
                "s.toml",
                "--dry-run",
                "--db",
                "b.db",
                files=_sw(text),
                expect=REFUSE,
                timeout=60,
            )
        )
        out.append(
            cli(
                "sweep",
                f"bench-{name}",
                "bench",
                "s.toml",
                "--db",
                "b.db",
                "--quiet",
                files=_sw(text),
                expect=REFUSE,
                timeout=60,
            )
        )
    for name, text in fine.items():
        out.append(
            cli(
                "sweep",
                f"dry-{name}",
                "bench",
                "s.toml",
                "--dry-run",
                "--db",
                "b.db",
                files=_sw(text),
                expect=OK,
                check=lambda d, rc, o, e: "dry run wrote the database" if (d / "b.db").exists() else None,
            )
        )
        out.append(
            cli(
                "sweep",
                f"bench-{name}",
                "bench",
                "s.toml",
                "--db",
                "b.db",
                "--workers",
                "1",
                "--quiet",
                files=_sw(text),
                expect=OK,
                timeout=120,
            )
        )
    out += [
        cli("sweep", "config-missing", "bench", "nope.toml", "--db", "b.db", expect=REFUSE),
        cli("sweep", "config-dir", "bench", "d", "--db", "b.db", files={"d": _mkdir}, expect=REFUSE),
        cli("sweep", "config-is-world", "bench", "w.txt", "--db", "b.db", expect=REFUSE),
        cli(
            "sweep",
            "retry-without-resume",
            "bench",
            "s.toml",
            "--db",
            "b.db",
            "--retry-failed",
            files=_sw(SWEEP),
            expect=REFUSE,
        ),
        cli(
            "sweep",
            "resume-no-db",
            "bench",
            "s.toml",
            "--db",
            "b.db",
            "--resume",
            "--quiet",
            "--workers",
            "1",
            files=_sw(SWEEP),
            expect=ANY,
        ),
    ]
    for v in ("0", "-1", "abc", "", "1.5", "nan"):
        out.append(
            cli(
                "sweep",
                f"workers-{v or 'empty'}",
                "bench",
                "s.toml",
                "--db",
                "b.db",
                "--workers",
                v,
                files=_sw(SWEEP),
                expect=REFUSE,
            )
        )
    out.append(
        cli(
            "sweep",
            "workers-1000",
            "bench",
            "s.toml",
            "--db",
            "b.db",
            "--workers",
            "1000",
            "--quiet",
            files=_sw(SWEEP),
            expect=OK,
            timeout=120,
        )
    )
    for v in (
        "bogus",
        "inproc://x",
        "tcp://127.0.0.1:1",
        "",
        "tcp://",
        "tcp://host:notaport",
        "tcp://256.1.1.1:8786",
        "http://127.0.0.1:8786",
        "tcp://[::1]:1",
    ):
        out.append(
            cli(
                "sweep",
                f"scheduler-{v or 'empty'}",
                "bench",
                "s.toml",
                "--db",
                "b.db",
                "--scheduler",
                v,
                "--quiet",
                files=_sw(SWEEP),
                expect=REFUSE,
                timeout=30,
            )
        )
    return out


BASE: dict[str, Path] = {}  # prepare(): the outputs cases edit (a flown run, a sweep's database)


def prepare(work: Path) -> None:
    """A real run's files (path.csv, trajectory.json, ...) and a small sweep's database, made once by the CLI."""
    d = work / "base"
    d.mkdir(parents=True, exist_ok=True)
    (d / "w.txt").write_text(WORLD)
    (d / "s.toml").write_text(SWEEP.replace('name = "boxes"', 'name = "boxes"\n\n[[planners]]\nname = "RRTConnect"'))
    for argv in (
        ("fly", "w.txt", "--planner", "boxes", "--time", "5", "--out", "run", "--quiet"),
        ("bench", "s.toml", "--db", "bench.db", "--workers", "1", "--quiet"),
    ):
        case = Case("base", "base", argv, {}, frozenset(OK))
        pid = run_forked(case, d)
        _, status = os.waitpid(pid, 0)
        if os.waitstatus_to_exitcode(status) != 0:
            raise SystemExit(
                f"preparing the base files failed: quadplan {' '.join(argv)}\n{(d / '.stderr').read_text()}"
            )
    BASE["dir"] = d


def _from_base(rel: str, edit=None):
    """A file content maker: the base run's file rel, edited by edit(text) -> text (or bytes)."""

    def make(p: Path):
        data = (BASE["dir"] / rel).read_bytes()
        if edit is not None:
            data = edit(data.decode())
            data = data.encode() if isinstance(data, str) else data
        p.write_bytes(data)

    return make


def _path_edit(fn):
    def edit(text):
        rows = [r.split(",") for r in text.strip().splitlines()]
        return "\n".join(",".join(r) for r in fn(rows[0], rows[1:])) + "\n"

    return _from_base("run/path.csv", edit)


def _traj_edit(fn):
    def edit(text):
        d = json.loads(text)
        r = fn(d)
        return r if isinstance(r, str) else json.dumps(d if r is None else r)

    return _from_base("run/trajectory.json", edit)


def _dense_path(n):
    def edit(text):
        import numpy as np

        rows = [list(map(float, r.split(","))) for r in text.strip().splitlines()[1:]]
        P = np.array(rows)
        pts = [P[0]]
        for a, b in zip(P[:-1], P[1:], strict=True):
            for t in np.linspace(0, 1, n // (len(P) - 1) + 1)[1:]:
                pts.append(a + t * (b - a))
        return "x,y,z\n" + "\n".join(",".join(repr(float(v)) for v in q) for q in pts) + "\n"

    return _from_base("run/path.csv", edit)


def _set(d, key, value):
    d[key] = value


def fedback_cases() -> list[Case]:
    out = []
    path_edits = {
        "nan-cell": lambda h, r: [h, r[0], ["nan", *r[1][1:]], *r[2:]],
        "inf-cell": lambda h, r: [h, r[0], ["inf", *r[1][1:]], *r[2:]],
        "huge-cell": lambda h, r: [h, r[0], ["1e300", *r[1][1:]], *r[2:]],
        "word-cell": lambda h, r: [h, r[0], ["abc", *r[1][1:]], *r[2:]],
        "empty-cell": lambda h, r: [h, r[0], ["", *r[1][1:]], *r[2:]],
        "two-columns": lambda h, r: [h[:2], *[x[:2] for x in r]],
        "four-columns": lambda h, r: [[*h, "w"], *[[*x, "0"] for x in r]],
        "ragged": lambda h, r: [h, r[0], r[1][:2], *r[2:]],
        "header-only": lambda h, r: [h],
        "one-point": lambda h, r: [h, r[0]],
        "no-header": lambda h, r: r,
        "wrong-header": lambda h, r: [["a", "b", "c"], *r],
        "reversed": lambda h, r: [h, *r[::-1]],
        "shuffled": lambda h, r: [h, r[0], r[2], r[1], *r[3:]],
        "through-wall": lambda h, r: [h, r[0], r[-1]],
        "outside-bounds": lambda h, r: [h, r[0], ["-5", "1", "1"], r[-1]],
        "duplicate-points": lambda h, r: [h, *[x for x in r for _ in range(3)]],
        "semicolons": lambda h, r: [[";".join(h)], *[[";".join(x)] for x in r]],
        "spaces": lambda h, r: [h, *[[" " + v + " " for v in x] for x in r]],
        "wrong-start": lambda h, r: [h, ["2", "1", "1"], *r[1:]],
        "wrong-goal": lambda h, r: [h, *r[:-1], ["8", "1", "1"]],
        "header-xyz-upper": lambda h, r: [["X", "Y", "Z"], *r],
    }
    for name, fn in path_edits.items():
        files = {"w.txt": WORLD, "p.csv": _path_edit(fn)}
        exp = REFUSE
        if name in ("duplicate-points", "spaces", "header-xyz-upper", "four-columns"):
            exp = ANY  # raw_path.csv's x,y,z,qw,qx,qy,qz reads back as its x,y,z
        if name in ("reversed", "wrong-start", "wrong-goal", "shuffled"):
            exp = NOT_OK
        out.append(
            cli(
                "fedback",
                f"traj-path-{name}",
                "traj",
                "w.txt",
                "--path",
                "p.csv",
                "--out",
                "o",
                files=files,
                expect=exp,
            )
        )
        out.append(
            cli("fedback", f"fly-path-{name}", "fly", "w.txt", "--path", "p.csv", "--out", "o", files=files, expect=exp)
        )
        out.append(
            cli("fedback", f"run-path-{name}", "run", "w.txt", "--path", "p.csv", "--out", "o", files=files, expect=exp)
        )
    path_files = {"empty": b"", "binary": b"\x00\x01\x02", "bom": None, "crlf": None, "latin1": b"x,y,z\n1,1,1\n\xe9\n"}
    for name, content in path_files.items():
        if name == "bom":
            content = _from_base("run/path.csv", lambda t: "\ufeff" + t)
        if name == "crlf":
            content = _from_base("run/path.csv", lambda t: t.replace("\n", "\r\n"))
        exp = OK if name in ("bom", "crlf") else REFUSE
        out.append(
            cli(
                "fedback",
                f"traj-pathfile-{name}",
                "traj",
                "w.txt",
                "--path",
                "p.csv",
                "--out",
                "o",
                files={"w.txt": WORLD, "p.csv": content},
                expect=exp,
            )
        )
    for n in (1000, 4000, 20000):
        out.append(
            cli(
                "fedback",
                f"traj-path-dense-{n}",
                "traj",
                "w.txt",
                "--path",
                "p.csv",
                "--out",
                "o",
                files={"w.txt": WORLD, "p.csv": _dense_path(n)},
                expect=OK,
                timeout=120,
            )
        )
    out += [
        cli("fedback", "traj-path-missing", "traj", "w.txt", "--path", "nope.csv", "--out", "o", expect=REFUSE),
        cli(
            "fedback",
            "traj-path-dir",
            "traj",
            "w.txt",
            "--path",
            "pd",
            "--out",
            "o",
            files={"w.txt": WORLD, "pd": _mkdir},
            expect=REFUSE,
        ),
        cli(
            "fedback",
            "traj-path-roundtrip",
            "traj",
            "w.txt",
            "--path",
            "p.csv",
            "--out",
            "o",
            files={"w.txt": WORLD, "p.csv": _from_base("run/path.csv")},
            expect=OK,
        ),
        cli(
            "fedback",
            "run-path-length",
            "run",
            "w.txt",
            "--path",
            "p.csv",
            "--out",
            "o",
            files={"w.txt": WORLD, "p.csv": _from_base("run/path.csv")},
            expect=OK,
            check=json_field(
                "o/run.json",
                "path_length",
                lambda v: isinstance(v, float) and abs(v - 15.76) < 0.01,
                "not the given path's length",
            ),
        ),
        cli(
            "fedback",
            "path-and-trajectory",
            "fly",
            "w.txt",
            "--path",
            "p.csv",
            "--trajectory",
            "t.json",
            "--out",
            "o",
            files={"w.txt": WORLD, "p.csv": _from_base("run/path.csv"), "t.json": _from_base("run/trajectory.json")},
            expect=REFUSE,
        ),
        cli(
            "fedback",
            "path-other-world",
            "traj",
            "map1",
            "--path",
            "p.csv",
            "--out",
            "o",
            files={"p.csv": _from_base("run/path.csv")},
            expect=NOT_OK,
        ),
    ]
    traj_edits = {
        "coef-nan": lambda d: json.dumps(d).replace(str(d["coefficients"][0][0][0]), "NaN", 1),
        "coef-infinity": lambda d: json.dumps(d).replace(str(d["coefficients"][0][0][0]), "Infinity", 1),
        "coef-1e300": lambda d: d["coefficients"][0][1].__setitem__(0, 1e300),
        "coef-string": lambda d: d["coefficients"][0][1].__setitem__(0, "1"),
        "coef-null": lambda d: d["coefficients"][0][1].__setitem__(0, None),
        "coef-bool": lambda d: d["coefficients"][0][1].__setitem__(0, True),
        "coef-short-row": lambda d: d["coefficients"][0].__setitem__(1, [0.0, 0.0]),
        "coef-missing-piece": lambda d: d["coefficients"].pop(),
        "coef-empty": lambda d: _set(d, "coefficients", []),
        "coef-flat": lambda d: _set(d, "coefficients", [1.0, 2.0, 3.0]),
        "order-99": lambda d: _set(d, "order", 99),
        "order-string": lambda d: _set(d, "order", "7"),
        "order-negative": lambda d: _set(d, "order", -1),
        "order-missing": lambda d: d.pop("order"),
        "basis-bogus": lambda d: _set(d, "basis", "fourier"),
        "basis-missing": lambda d: d.pop("basis"),
        "durations-negative": lambda d: d["durations"].__setitem__(0, -1.0),
        "durations-zero": lambda d: d["durations"].__setitem__(0, 0.0),
        "durations-nan": lambda d: json.dumps(d).replace(str(d["durations"][0]), "NaN", 1),
        "durations-huge": lambda d: d["durations"].__setitem__(0, 1e300),
        "durations-short": lambda d: d["durations"].pop(),
        "durations-empty": lambda d: _set(d, "durations", []),
        "durations-string": lambda d: _set(d, "durations", "1,2"),
        "durations-missing": lambda d: d.pop("durations"),
        "origin-wrong-shape": lambda d: _set(d, "origin", [[0.0, 0.0]]),
        "origin-far": lambda d: d["origin"].__setitem__(0, [1e12, 0.0, 0.0]),
        "origin-missing": lambda d: d.pop("origin"),
        "top-array": lambda d: "[1, 2, 3]",
        "top-string": lambda d: '"t"',
        "truncated": lambda d: json.dumps(d)[:-20],
        "empty-object": lambda d: "{}",
        "deep": lambda d: "[" * 100_000 + "]" * 100_000,
        "huge-int": lambda d: json.dumps(d).replace('"order": 7', '"order": 7' + "0" * 5000),
        "extra-key": lambda d: _set(d, "bogus", 1),
        "instance-bogus": lambda d: _set(d, "instance", {"x": 1}),
        "instance-null": lambda d: _set(d, "instance", None),
    }
    for name, fn in traj_edits.items():
        files = {"w.txt": WORLD, "t.json": _traj_edit(fn)}
        fexp = REFUSE
        if name in ("origin-missing", "extra-key", "instance-bogus", "instance-null"):
            fexp = ANY
        out.append(
            cli(
                "fedback",
                f"fly-traj-{name}",
                "fly",
                "w.txt",
                "--trajectory",
                "t.json",
                "--out",
                "o",
                files=files,
                expect=fexp,
            )
        )
        out.append(
            cli(
                "fedback",
                f"run-traj-{name}",
                "run",
                "w.txt",
                "--trajectory",
                "t.json",
                "--out",
                "o",
                files=files,
                expect=fexp,
            )
        )
        dexp = (
            REFUSE
            if name
            not in (
                "origin-missing",
                "extra-key",
                "origin-far",
                "coef-1e300",
                "coef-nan",
                "coef-infinity",
                "coef-string",
                "coef-null",
                "coef-bool",
                "instance-null",
                "origin-wrong-shape",
                "basis-bogus",
                "order-99",
            )
            else ANY
        )
        out.append(
            cli(
                "fedback",
                f"durations-{name}",
                "traj",
                "w.txt",
                "--path",
                "p.csv",
                "--durations",
                "t.json",
                "--out",
                "o",
                files={**files, "p.csv": _from_base("run/path.csv")},
                expect=dexp,
            )
        )
    out += [
        cli(
            "fedback",
            "fly-traj-roundtrip",
            "fly",
            "w.txt",
            "--trajectory",
            "t.json",
            "--out",
            "o",
            files={"w.txt": WORLD, "t.json": _from_base("run/trajectory.json")},
            expect=OK,
        ),
        cli(
            "fedback",
            "fly-traj-quiet",
            "fly",
            "w.txt",
            "--trajectory",
            "t.json",
            "--quiet",
            "--out",
            "o",
            files={"w.txt": WORLD, "t.json": _from_base("run/trajectory.json")},
            expect=OK,
            check=lambda d, rc, o, e: "printed under --quiet" if (o + e).strip() else None,
        ),
        cli("fedback", "fly-traj-missing", "fly", "w.txt", "--trajectory", "nope.json", "--out", "o", expect=REFUSE),
        cli(
            "fedback",
            "fly-traj-binary",
            "fly",
            "w.txt",
            "--trajectory",
            "t.json",
            "--out",
            "o",
            files={"w.txt": WORLD, "t.json": b"\x00\x01"},
            expect=REFUSE,
        ),
        cli(
            "fedback",
            "fly-traj-other-world",
            "fly",
            "map1",
            "--trajectory",
            "t.json",
            "--out",
            "o",
            files={"t.json": _from_base("run/trajectory.json")},
            expect=NOT_OK,
        ),
        cli(
            "fedback",
            "fly-traj-bom",
            "fly",
            "w.txt",
            "--trajectory",
            "t.json",
            "--out",
            "o",
            files={"w.txt": WORLD, "t.json": _from_base("run/trajectory.json", lambda t: "\ufeff" + t)},
            expect=ANY,
        ),
        cli(
            "fedback",
            "durations-roundtrip",
            "traj",
            "w.txt",
            "--path",
            "p.csv",
            "--durations",
            "t.json",
            "--out",
            "o",
            files={"w.txt": WORLD, "t.json": _from_base("run/trajectory.json"), "p.csv": _from_base("run/path.csv")},
            expect=OK,
        ),
        cli(
            "fedback",
            "durations-other-path",
            "traj",
            "w.txt",
            "--durations",
            "t.json",
            "--out",
            "o",
            "--planner",
            "RRTConnect",
            "--seed",
            "2",
            "--iterations",
            "500",
            files={"w.txt": WORLD, "t.json": _from_base("run/trajectory.json")},
            expect=ANY,
        ),
    ]
    return out


def _db_corrupt(p: Path):
    p.write_bytes(b"SQLite format 3\x00" + os.urandom(4096))


def _db_foreign(p: Path):
    con = sqlite3.connect(p)
    con.execute("create table runs (id integer primary key, name text)")
    con.execute("insert into runs values (1, 'mine')")
    con.commit()
    con.close()


def _db_base(p: Path):
    shutil.copy(BASE["dir"] / "bench.db", p)


def _db_wrong_version(p: Path):
    _db_base(p)
    con = sqlite3.connect(p)
    con.execute("update quadplan_meta set value = '999' where key = 'schema_version'")
    con.commit()
    con.close()


def _db_dropped_table(p: Path):
    _db_base(p)
    con = sqlite3.connect(p)
    con.execute("drop table if exists progress")
    con.commit()
    con.close()


def _db_text(p: Path):
    p.write_text("not a database\n")


def _keep_db(name="b.db"):
    """The database is still a readable SQLite file with its runs (nothing stored lost)."""

    def check(d, rc, o, e):
        p = d / name
        if not p.exists():
            return f"{name} lost"
        try:
            con = sqlite3.connect(f"file:{p}?mode=ro", uri=True)
            n = con.execute("select count(*) from runs").fetchone()[0]
            con.close()
        except sqlite3.Error as ex:
            return f"{name} unreadable after the command: {ex}"
        return None if n >= 2 else f"{name} has {n} runs"

    return check


def _foreign_kept(d, rc, o, e):
    con = sqlite3.connect(d / "b.db")
    rows = con.execute("select * from runs").fetchall()
    tables = {r[0] for r in con.execute("select name from sqlite_master where type = 'table'")}
    con.close()
    if rows != [(1, "mine")] or tables != {"runs"}:
        return f"the foreign database was changed: {sorted(tables)}"


def db_cases() -> list[Case]:
    out = []
    kinds = {
        "corrupt": _db_corrupt,
        "foreign": _db_foreign,
        "text": _db_text,
        "wrong-version": _db_wrong_version,
        "empty-file": b"",
        "directory": _mkdir,
    }
    for name, make in kinds.items():
        files = {"w.txt": WORLD, "s.toml": SWEEP, "b.db": make}
        chk = _foreign_kept if name == "foreign" else None
        out.append(
            cli(
                "db",
                f"bench-{name}",
                "bench",
                "s.toml",
                "--db",
                "b.db",
                "--quiet",
                "--workers",
                "1",
                files=files,
                expect=REFUSE if name != "empty-file" else ANY,
                check=chk,
            )
        )
        out.append(
            cli(
                "db",
                f"resume-{name}",
                "bench",
                "s.toml",
                "--db",
                "b.db",
                "--resume",
                "--quiet",
                "--workers",
                "1",
                files=files,
                expect=REFUSE if name != "empty-file" else ANY,
                check=chk,
            )
        )
        out.append(cli("db", f"report-{name}", "report", "b.db", "--out", "r", files=files, expect=REFUSE, check=chk))
        for fmt in ("csv", "parquet", "ompl-log"):
            out.append(
                cli(
                    "db",
                    f"export-{fmt}-{name}",
                    "export",
                    "b.db",
                    "--format",
                    fmt,
                    "--out",
                    "x",
                    files=files,
                    expect=REFUSE,
                    check=chk,
                )
            )
    for name, make in (("dropped-table", _db_dropped_table),):
        files = {"w.txt": WORLD, "s.toml": SWEEP, "b.db": make}
        out.append(cli("db", f"report-{name}", "report", "b.db", "--out", "r", files=files, expect=ANY))
        out.append(cli("db", f"export-{name}", "export", "b.db", "--out", "x", files=files, expect=ANY))
        out.append(
            cli(
                "db",
                f"bench-{name}",
                "bench",
                "s.toml",
                "--db",
                "b.db",
                "--quiet",
                "--workers",
                "1",
                files=files,
                expect=ANY,
            )
        )
    good = {"w.txt": WORLD, "s.toml": SWEEP, "b.db": _db_base}
    out += [
        cli("db", "report-good", "report", "b.db", "--out", "r", files=good, expect=OK, check=_keep_db()),
        cli(
            "db",
            "report-baseline-nope",
            "report",
            "b.db",
            "--out",
            "r",
            "--baseline",
            "nope",
            files=good,
            expect=REFUSE,
            check=_keep_db(),
        ),
        cli(
            "db",
            "report-baseline-empty",
            "report",
            "b.db",
            "--out",
            "r",
            "--baseline",
            "",
            files=good,
            expect=REFUSE,
            check=_keep_db(),
        ),
        cli(
            "db",
            "report-baseline-boxes",
            "report",
            "b.db",
            "--out",
            "r",
            "--baseline",
            "boxes",
            files=good,
            expect=OK,
            check=_keep_db(),
        ),
        cli(
            "db",
            "report-missing",
            "report",
            "nope.db",
            "--out",
            "r",
            expect=REFUSE,
            check=lambda d, rc, o, e: "report created the database" if (d / "nope.db").exists() else None,
        ),
        cli(
            "db",
            "export-missing",
            "export",
            "nope.db",
            "--out",
            "x",
            expect=REFUSE,
            check=lambda d, rc, o, e: "export created the database" if (d / "nope.db").exists() else None,
        ),
        cli("db", "export-good-csv", "export", "b.db", "--out", "x", files=good, expect=OK, check=_keep_db()),
        cli("db", "export-good-ompl", "export", "b.db", "--format", "ompl-log", "--out", "x", files=good, expect=OK),
        cli("db", "export-good-parquet", "export", "b.db", "--format", "parquet", "--out", "x", files=good, expect=OK),
        cli(
            "db",
            "bench-append",
            "bench",
            "s.toml",
            "--db",
            "b.db",
            "--quiet",
            "--workers",
            "1",
            files=good,
            expect=OK,
            check=_keep_db(),
        ),
        cli(
            "db",
            "bench-resume-good",
            "bench",
            "s.toml",
            "--db",
            "b.db",
            "--resume",
            "--quiet",
            "--workers",
            "1",
            files=good,
            expect=OK,
            check=_keep_db(),
        ),
        cli("db", "bench-db-under-file", "bench", "s.toml", "--db", "w.txt/x.db", "--quiet", files=good, expect=REFUSE),
        cli(
            "db",
            "bench-db-long-name",
            "bench",
            "s.toml",
            "--db",
            "b" * 300 + ".db",
            "--quiet",
            files=good,
            expect=REFUSE,
        ),
        cli(
            "db", "bench-db-proc", "bench", "s.toml", "--db", "/proc/quadplan.db", "--quiet", files=good, expect=REFUSE
        ),
        cli("db", "bench-db-dev-null", "bench", "s.toml", "--db", "/dev/null", "--quiet", files=good, expect=REFUSE),
        cli("db", "bench-db-empty-name", "bench", "s.toml", "--db", "", "--quiet", files=good, expect=REFUSE),
        cli(
            "db",
            "bench-db-readonly",
            "bench",
            "s.toml",
            "--db",
            "b.db",
            "--quiet",
            "--workers",
            "1",
            files={"w.txt": WORLD, "s.toml": SWEEP, "b.db": _db_base},
            expect=REFUSE,
            readonly=("b.db",),
            check=_keep_db(),
        ),
        cli(
            "db",
            "bench-db-readonly-dir",
            "bench",
            "s.toml",
            "--db",
            "ro/b.db",
            "--quiet",
            "--workers",
            "1",
            files={"w.txt": WORLD, "s.toml": SWEEP, "ro/b.db": _db_base},
            expect=REFUSE,
            readonly=("ro",),
        ),
        cli(
            "db",
            "report-readonly",
            "report",
            "b.db",
            "--out",
            "r",
            files={"b.db": _db_base},
            expect=OK,
            readonly=("b.db",),
        ),
        cli(
            "db",
            "export-readonly",
            "export",
            "b.db",
            "--out",
            "x",
            files={"b.db": _db_base},
            expect=OK,
            readonly=("b.db",),
        ),
    ]
    return out


def _locker(seconds: float):
    """A driver-less lock: a helper process holding an exclusive lock on b.db for `seconds`."""

    def make(p: Path):
        _db_base(p)
        code = (
            f"import sqlite3,time;c=sqlite3.connect({str(p)!r},isolation_level=None);"
            f"c.execute('begin exclusive');print('locked',flush=True);time.sleep({seconds})"
        )
        proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE)
        proc.stdout.readline()

    return make


class _Signal:
    """A driver: send `sig` to the command `after` s after it starts (when `marker` is in its stdout, if given)."""

    def __init__(self, sig, after, ignore_sigint=False, limit=2.0):
        self.sig, self.after, self.ignore_sigint, self.limit = sig, after, ignore_sigint, limit

    def __call__(self, proc, d):
        time.sleep(self.after)
        self.sent = time.monotonic()
        if proc.poll() is None:
            proc.send_signal(self.sig)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                pass
            (d / ".stopped_after").write_text(f"{time.monotonic() - self.sent:.2f}")


LONG_SWEEP = (
    SWEEP.replace("runs = 1", "runs = 40")
    .replace('name = "boxes"', 'name = "RRTstar"')
    .replace("time_limit = 0.5", "time_limit = 0.5")
)


def _stopped(limit, code):
    def check(d, rc, o, e):
        t = float((d / ".stopped_after").read_text()) if (d / ".stopped_after").exists() else None
        if t is None:
            return "finished before the signal"
        if t > limit:
            return f"stopped {t:.1f} s after the signal (> {limit} s)"
        if rc != code:
            return f"exit {rc} on the signal, expected {code}"
        if "--resume" not in o + e:
            return "does not say how to resume"
        if (d / "b.db").exists():
            con = sqlite3.connect(d / "b.db")
            try:
                n = con.execute("select count(*) from quadplan_claims").fetchone()[0]
            except sqlite3.Error:
                n = 0
            con.close()
            if n:
                return f"{n} claims left"

    return check


def signal_cases() -> list[Case]:
    files = {"w.txt": WORLD, "s.toml": LONG_SWEEP}
    out = []
    for name, sig, code, ign in (
        ("sigint", signal.SIGINT, 130, False),
        ("sigterm", signal.SIGTERM, 143, False),
        ("sigint-ignored-start", signal.SIGINT, 130, True),
        ("sigterm-ignored-start", signal.SIGTERM, 143, True),
    ):
        for workers in ("1", "2"):
            out.append(
                Case(
                    "signal",
                    f"bench-{name}-w{workers}",
                    ("bench", "s.toml", "--db", "b.db", "--workers", workers),
                    files,
                    frozenset({code}),
                    _stopped(2.5, code),
                    90.0,
                    real=True,
                    driver=_Signal(sig, 6.0, ign),
                )
            )
    for cmd in ("plan", "run"):
        argv = (
            (cmd, "w.txt", "--time", "30", "--out", "o")
            if cmd == "plan"
            else (cmd, "w.txt", "--time", "30", "--out", "o")
        )
        out.append(
            Case(
                "signal",
                f"{cmd}-sigint",
                argv,
                {"w.txt": WORLD},
                frozenset({130, 1}),
                lambda d, rc, o, e: (
                    "left a partial --out" if (d / "o").exists() and rc == 130 and any((d / "o").iterdir()) else None
                ),
                60.0,
                real=True,
                driver=_Signal(signal.SIGINT, 4.0),
            )
        )
    out.append(
        Case(
            "signal",
            "bench-locked-db",
            ("bench", "s.toml", "--db", "b.db", "--quiet", "--workers", "1"),
            {"w.txt": WORLD, "s.toml": SWEEP, "b.db": _locker(40)},
            frozenset(REFUSE),
            lambda d, rc, o, e: None,
            30.0,
            real=True,
        )
    )
    out.append(
        Case(
            "signal",
            "resume-locked-db",
            ("bench", "s.toml", "--db", "b.db", "--resume", "--quiet"),
            {"w.txt": WORLD, "s.toml": SWEEP, "b.db": _locker(40)},
            frozenset(REFUSE),
            None,
            30.0,
            real=True,
        )
    )
    out.append(
        Case(
            "signal",
            "report-locked-db",
            ("report", "b.db", "--out", "r"),
            {"b.db": _locker(40)},
            frozenset({0, 2}),
            None,
            30.0,
            real=True,
        )
    )
    return out


def files_cases() -> list[Case]:
    out = []
    outs = {
        "out-is-file": ("w.txt", REFUSE),
        "out-under-file": ("w.txt/o", REFUSE),
        "out-long-300": ("o" * 300, REFUSE),
        "out-long-path": ("/".join(["d" * 250] * 20), REFUSE),
        "out-proc": ("/proc/quadplan-o", REFUSE),
        "out-dev-null": ("/dev/null", REFUSE),
        "out-sys": ("/sys/quadplan-o", REFUSE),
        "out-empty": ("", REFUSE),
        "out-space": (" ", REFUSE),
        "out-unicode": ("ö ☃ 🚁", OK),
        "out-newline": ("a\nb", OK),
        "out-dash": ("-", ANY),
    }
    for name, (o, exp) in outs.items():
        for cmd in ("plan", "traj", "run"):
            out.append(cli("files", f"{cmd}-{name}", cmd, "w.txt", *BOXES, "--out", o, expect=exp))
    out += [
        cli(
            "files",
            "plan-out-existing-results",
            "plan",
            "w.txt",
            *BOXES,
            "--out",
            "o",
            files={"w.txt": WORLD, "o/keep.txt": "mine"},
            expect=ANY,
            check=file_is("o/keep.txt", "mine"),
        ),
        cli(
            "files",
            "plan-out-existing-refused",
            "plan",
            "w.txt",
            *PLAN,
            "--margin",
            "nan",
            "--out",
            "o",
            files={"w.txt": WORLD, "o/plan.json": '{"mine": 1}'},
            expect=REFUSE,
            check=file_is("o/plan.json", '{"mine": 1}'),
        ),
        cli(
            "files",
            "traj-out-existing-refused",
            "traj",
            "w.txt",
            "--path",
            "nope.csv",
            "--out",
            "o",
            files={"w.txt": WORLD, "o/path.csv": "mine"},
            expect=REFUSE,
            check=file_is("o/path.csv", "mine"),
        ),
        cli(
            "files",
            "plan-out-readonly",
            "plan",
            "w.txt",
            *BOXES,
            "--out",
            "ro/o",
            files={"w.txt": WORLD, "ro": _mkdir},
            expect=REFUSE,
            readonly=("ro",),
        ),
        cli(
            "files",
            "run-default-out-readonly-cwd",
            "run",
            "w.txt",
            *BOXES,
            files={"w.txt": WORLD},
            expect=REFUSE,
            readonly=(".",),
        ),
        cli(
            "files",
            "run-no-files",
            "run",
            "w.txt",
            *BOXES,
            "--no-files",
            expect=OK,
            check=lambda d, rc, o, e: "--no-files wrote files" if (d / "out").exists() else None,
        ),
        cli(
            "files",
            "run-default-out",
            "run",
            "w.txt",
            *BOXES,
            expect=OK,
            check=lambda d, rc, o, e: None if (d / "out").is_dir() else "no default out/",
        ),
        cli(
            "files",
            "convert-same-file",
            "maps",
            "convert",
            "w.txt",
            "w.txt",
            expect=REFUSE,
            check=file_is("w.txt", WORLD),
        ),
        cli(
            "files",
            "convert-same-file-other-spelling",
            "maps",
            "convert",
            "w.txt",
            "./w.txt",
            expect=REFUSE,
            check=file_is("w.txt", WORLD),
        ),
        cli("files", "convert-yaml", "maps", "convert", "w.txt", "o.yaml", expect=REFUSE),
        cli("files", "convert-no-ext", "maps", "convert", "w.txt", "o", expect=REFUSE),
        cli(
            "files",
            "convert-to-dir",
            "maps",
            "convert",
            "w.txt",
            "d",
            files={"w.txt": WORLD, "d": _mkdir},
            expect=REFUSE,
        ),
        cli("files", "convert-under-file", "maps", "convert", "w.txt", "w.txt/o.json", expect=REFUSE),
        cli("files", "convert-long-name", "maps", "convert", "w.txt", "o" * 300 + ".json", expect=REFUSE),
        cli("files", "convert-proc", "maps", "convert", "w.txt", "/proc/o.json", expect=REFUSE),
        cli(
            "files",
            "convert-existing",
            "maps",
            "convert",
            "w.txt",
            "o.json",
            files={"w.txt": WORLD, "o.json": "mine"},
            expect=ANY,
        ),
        cli(
            "files",
            "convert-txt-json-txt",
            "maps",
            "convert",
            "w.txt",
            "o.json",
            expect=OK,
            check=lambda d, rc, o, e: None if json.loads((d / "o.json").read_text())["bounds"] else "bad json",
        ),
        cli(
            "files",
            "convert-json-txt",
            "maps",
            "convert",
            "w.json",
            "o.txt",
            files={"w.json": json.dumps(WORLD_JSON)},
            expect=OK,
        ),
        cli(
            "files",
            "convert-readonly-dir",
            "maps",
            "convert",
            "w.txt",
            "ro/o.json",
            files={"w.txt": WORLD, "ro": _mkdir},
            expect=REFUSE,
            readonly=("ro",),
        ),
        cli("files", "convert-upper-ext", "maps", "convert", "w.txt", "o.JSON", expect=ANY),
        cli("files", "examples-fresh", "examples", "ex", files={}, expect=OK),
        cli(
            "files",
            "examples-into-file",
            "examples",
            "f",
            files={"f": "mine"},
            expect=REFUSE,
            check=file_is("f", "mine"),
        ),
        cli("files", "examples-under-file", "examples", "f/x", files={"f": "mine"}, expect=REFUSE),
        cli(
            "files",
            "examples-existing",
            "examples",
            "ex",
            files={"ex/sweeps/small.toml": "mine"},
            expect=REFUSE,
            check=file_is("ex/sweeps/small.toml", "mine"),
        ),
        cli("files", "examples-force", "examples", "ex", "--force", files={"ex/sweeps/small.toml": "mine"}, expect=OK),
        cli("files", "examples-long", "examples", "e" * 300, files={}, expect=REFUSE),
        cli("files", "examples-readonly", "examples", "ro/ex", files={"ro": _mkdir}, expect=REFUSE, readonly=("ro",)),
        cli("files", "examples-empty", "examples", "", files={}, expect=REFUSE),
        cli(
            "files",
            "report-out-is-file",
            "report",
            "b.db",
            "--out",
            "f",
            files={"b.db": _db_base, "f": "mine"},
            expect=REFUSE,
            check=file_is("f", "mine"),
        ),
        cli(
            "files",
            "report-out-under-file",
            "report",
            "b.db",
            "--out",
            "f/r",
            files={"b.db": _db_base, "f": "mine"},
            expect=REFUSE,
        ),
        cli(
            "files",
            "export-out-is-file",
            "export",
            "b.db",
            "--out",
            "f",
            files={"b.db": _db_base, "f": "mine"},
            expect=REFUSE,
            check=file_is("f", "mine"),
        ),
        cli("files", "export-out-long", "export", "b.db", "--out", "x" * 300, files={"b.db": _db_base}, expect=REFUSE),
        cli(
            "files",
            "demo-out-under-file",
            "demo",
            "--maps",
            "map1",
            "--out",
            "f/d",
            "--no-video",
            files={"f": "mine"},
            expect=REFUSE,
        ),
        cli(
            "files",
            "vehicle-dir",
            "fly",
            "w.txt",
            *BOXES,
            "--vehicle",
            "vd",
            "--out",
            "o",
            files={"w.txt": WORLD, "vd": _mkdir},
            expect=REFUSE,
        ),
        cli(
            "files",
            "vehicle-fifo",
            "fly",
            "w.txt",
            *BOXES,
            "--vehicle",
            "vf.toml",
            "--out",
            "o",
            files={"w.txt": WORLD, "vf.toml": _fifo},
            expect=REFUSE,
            timeout=20,
        ),
        cli(
            "files",
            "gains-sparse",
            "fly",
            "w.txt",
            *BOXES,
            "--gains",
            "g.toml",
            "--out",
            "o",
            files={"w.txt": WORLD, "g.toml": _sparse(2**31)},
            expect=REFUSE,
            timeout=90,
        ),
        cli(
            "files",
            "scenario-sparse",
            "run",
            "s.toml",
            "--out",
            "o",
            files={"s.toml": _sparse(2**31)},
            expect=REFUSE,
            timeout=90,
        ),
        cli(
            "files",
            "sweep-sparse",
            "bench",
            "s.toml",
            "--db",
            "b.db",
            files={"s.toml": _sparse(2**31)},
            expect=REFUSE,
            timeout=90,
        ),
        cli(
            "files",
            "path-sparse",
            "traj",
            "w.txt",
            "--path",
            "p.csv",
            "--out",
            "o",
            files={"w.txt": WORLD, "p.csv": _sparse(2**31)},
            expect=REFUSE,
            timeout=90,
        ),
        cli(
            "files",
            "trajectory-sparse",
            "fly",
            "w.txt",
            "--trajectory",
            "t.json",
            "--out",
            "o",
            files={"w.txt": WORLD, "t.json": _sparse(2**31)},
            expect=REFUSE,
            timeout=90,
        ),
        cli(
            "files",
            "quiet-failure-reason",
            "plan",
            "w.txt",
            *BOXES,
            "--quiet",
            "--out",
            "o",
            files={"w.txt": _w("block 4 0 0 5 10 5")},
            expect=FAIL,
        ),
        cli(
            "files",
            "fly-quiet-failure-run-json",
            "fly",
            "w.txt",
            *BOXES,
            "--quiet",
            "--out",
            "o",
            files={"w.txt": _w("block 4 0 0 5 10 5")},
            expect=FAIL,
            check=json_field("o/run.json", "ok", lambda v: v is False, "run.json not ok: false"),
        ),
    ]
    return out


def api_cases() -> list[Case]:
    P = "p = qp.plan(W, qp.Robot(), Q, 'boxes', time_limit=5.0)\n"
    T = P + "t = qp.optimise(p.path, W, qp.Robot(), head=p.head, tail=p.tail)\n"
    cases = [
        ("load-world-int", "qp.load_world(5)"),
        ("load-world-none", "qp.load_world(None)"),
        ("load-world-missing", "qp.load_world('nope.txt')"),
        ("load-world-list", "qp.load_world(['a'])"),
        ("load-world-bytes-content", "qp.load_world(b'boundary 0 0 0 1 1 1')"),
        ("load-world-dir", "qp.load_world('.')"),
        ("load-world-clip-str", "qp.load_world('map1', clip='yes')"),
        ("robot-margin-negative", "qp.Robot(margin=-1)"),
        ("robot-margin-string", "qp.Robot(margin='a')"),
        ("robot-margin-nan", "qp.Robot(margin=float('nan'))"),
        ("robot-margin-inf", "qp.Robot(margin=float('inf'))"),
        ("robot-half-2", "qp.Robot(half_extents=(1, 2))"),
        ("robot-half-negative", "qp.Robot(half_extents=(1, -2, 1))"),
        ("robot-half-string", "qp.Robot(half_extents='abc')"),
        ("robot-unknown-key", "qp.Robot(bogus=1)"),
        ("robot-margin-bool", "qp.Robot(margin=True)"),
        ("robot-margin-list", "qp.Robot(margin=[0.1])"),
        ("query-nan", "qp.Query((float('nan'), 0, 0), (1, 1, 1))"),
        ("query-2d", "qp.Query((1, 2), (3, 4, 5))"),
        ("query-strings", "qp.Query('abc', 'def')"),
        ("query-tolerance-negative", "qp.Query((1, 1, 1), (2, 2, 2), -1)"),
        ("query-none", "qp.Query(None, None)"),
        ("plan-planner-unknown", "qp.plan(W, qp.Robot(), Q, 'nope')"),
        ("plan-settings-int", "qp.plan(W, qp.Robot(), Q, 5)"),
        ("plan-world-string", "qp.plan('maps/map1.txt')"),
        ("plan-world-none", "qp.plan(None)"),
        ("plan-robot-string", "qp.plan(W, 'robot', Q)"),
        ("plan-query-string", "qp.plan(W, qp.Robot(), 'q')"),
        ("plan-query-tuple", "qp.plan(W, qp.Robot(), ((1, 1, 1), (9, 1, 1)))"),
        ("plan-time-negative", "qp.plan(W, qp.Robot(), Q, 'RRTstar', time_limit=-1)"),
        ("plan-time-string", "qp.plan(W, qp.Robot(), Q, 'RRTstar', time_limit='1')"),
        ("plan-unknown-keyword", "qp.plan(W, qp.Robot(), Q, 'RRTstar', bogus=1)"),
        ("plan-seed-zero", "qp.plan(W, qp.Robot(), Q, 'RRTstar', seed=0)"),
        ("plan-iterations-float", "qp.plan(W, qp.Robot(), Q, 'RRTstar', iterations=1.5)"),
        ("plan-space-bogus", "qp.plan(W, qp.Robot(), Q, 'RRTstar', space='se2')"),
        ("plan-param-bogus", "qp.plan(W, qp.Robot(), Q, 'RRTstar:bogus=1')"),
        ("plan-query-outside", "qp.plan(W, qp.Robot(), qp.Query((-5, 1, 1), (9, 1, 1)), 'boxes')"),
        (
            "plan-no-query",
            "qp.plan(qp.World(np.zeros(3), np.ones(3) * 10, np.zeros((0, 3)), np.zeros((0, 3)),"
            " np.zeros((0, 3))), qp.Robot())",
        ),
        ("planningsettings-planner-int", "qp.PlanningSettings(planner=5)"),
        ("planningsettings-time-string", "qp.PlanningSettings(time_limit='1')"),
        ("planningsettings-unknown", "qp.PlanningSettings(bogus=1)"),
        (
            "plannerspec-bad",
            "qp.plan(W, qp.Robot(), Q, qp.PlanningSettings(planner=qp.PlannerSpec('RRTstar', {'range': 'x'})))",
        ),
        ("optimise-path-none", "qp.optimise(None, W)"),
        ("optimise-path-2d", "qp.optimise(np.zeros((3, 2)), W)"),
        ("optimise-path-nan", "qp.optimise(np.array([[1, 1, 1], [np.nan, 1, 1], [9, 1, 1.0]]), W)"),
        ("optimise-path-one", "qp.optimise(np.array([[1, 1, 1.0]]), W)"),
        ("optimise-world-string", "qp.optimise(np.array([[1, 1, 1], [2, 1, 1.0]]), 'map1')"),
        ("optimise-settings-int", "qp.optimise(np.array([[1, 1, 1], [2, 1, 1.0]]), W, qp.Robot(), 5)"),
        ("optimise-through-wall", "qp.optimise(np.array([[1, 1, 1], [9, 1, 1.0]]), W)"),
        ("optimise-head-negative", P + "qp.optimise(p.path, W, head=-1)"),
        ("optimise-head-huge", P + "qp.optimise(p.path, W, head=100)"),
        ("optimise-durations-wrong", P + "qp.optimise(p.path, W, durations=[1.0])"),
        ("optimise-durations-nan", P + "qp.optimise(p.path, W, durations=[float('nan')] * 50)"),
        ("trajsettings-vmax-negative", "qp.TrajectorySettings(vmax=-1)"),
        ("trajsettings-unknown", "qp.TrajectorySettings(bogus=1)"),
        ("trajsettings-solver-bogus", "qp.TrajectorySettings(solver='nope')"),
        ("qpsettings-degree-99", "qp.QPSettings(degree=99)"),
        ("qpsettings-minimize", "qp.QPSettings(minimize='nope')"),
        ("qpsettings-degree-string", "qp.QPSettings(degree='7')"),
        ("qpsettings-unknown", "qp.QPSettings(dgree=7)"),
        ("flightsettings-dtt", "qp.FlightSettings(dtt=0.001)"),
        ("flightsettings-dt-negative", "qp.FlightSettings(dt=-1)"),
        ("flightsettings-dt-string", "qp.FlightSettings(dt='a')"),
        ("flightsettings-vehicle-int", "qp.FlightSettings(vehicle=5)"),
        ("fly-none", "qp.fly(None)"),
        ("fly-string", "qp.fly('trajectory.json')"),
        ("fly-world-string", T + "qp.fly(t.trajectory, world='map1')"),
        ("fly-vehicle-bogus", T + "qp.fly(t.trajectory, 'nope')"),
        ("fly-controller-int", T + "qp.fly(t.trajectory, controller=5)"),
        ("fly-gains-int", T + "qp.fly(t.trajectory, gains=5)"),
        ("fly-settings-dict", T + "qp.fly(t.trajectory, settings={'dt': 0.001})"),
        ("fly-robot-string", T + "qp.fly(t.trajectory, robot='r')"),
        ("fly-start-2d", T + "qp.fly(t.trajectory, start=(1, 1))"),
        ("scenario-world-int", "qp.Scenario(world=5)"),
        ("scenario-unknown", "qp.Scenario(bogus=1)"),
        ("scenario-stages-bad", "qp.Scenario(world='map1', stages=('x',))"),
        ("run-string", "qp.run('maps/map1.txt')"),
        ("run-none", "qp.run(None)"),
        ("run-path-string", "qp.run(qp.Scenario(world='map1', stages=('plan', 'trajectory')), path='x.csv')"),
        ("run-path-1-point", "qp.run(qp.Scenario(world='map1', stages=('plan', 'trajectory')), path=np.zeros((1, 3)))"),
        ("run-trajectory-string", "qp.run(qp.Scenario(world='map1'), trajectory='t.json')"),
        ("load-scenario-missing", "qp.load_scenario('nope.toml')"),
        ("load-scenario-int", "qp.load_scenario(5)"),
        ("load-scenario-overrides-bad", "qp.load_scenario('s.toml', {'bogus': 1})"),
        ("schema-load-bad", "qp.load(qp.Robot, {'margin': 'x'})"),
        ("schema-load-int", "qp.load(qp.Robot, 5)"),
        ("schema-load-unknown", "qp.load(qp.Robot, {'bogus': 1})"),
        ("check-query-outside", "qp.check_query(W, qp.Robot(), qp.Query((-5, 1, 1), (9, 1, 1)))"),
        ("check-query-world-string", "qp.check_query('map1', qp.Robot(), Q)"),
        ("save-world-proc", "qp.save_world(W, '/proc/x.txt')"),
        ("save-world-yaml", "qp.save_world(W, 'x.yaml')"),
        ("save-world-int", "qp.save_world(5, 'x.txt')"),
        ("save-world-dir", "qp.save_world(W, '.')"),
        ("trajectory-load-missing", "qp.Trajectory.load('nope.json')"),
        ("trajectory-load-bad", "open('t.json', 'w').write('{}'); qp.Trajectory.load('t.json')"),
        ("trajectory-load-int", "qp.Trajectory.load(5)"),
        ("results-load-missing", "import quadplan.results as r; r.load('nope.db')"),
        ("results-load-text", "open('x.db', 'w').write('hi'); import quadplan.results as r; r.load('x.db')"),
        ("results-load-int", "import quadplan.results as r; r.load(5)"),
        (
            "world-nan-bounds",
            "qp.World(np.array([0, 0, np.nan]), np.ones(3), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)))",
        ),
        ("world-inverted", "qp.World(np.ones(3), np.zeros(3), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)))"),
        ("world-shapes", "qp.World(np.zeros(3), np.ones(3), np.zeros((2, 3)), np.zeros((1, 3)), np.zeros((2, 3)))"),
    ]
    out = [api(n, c, files={"s.toml": SCEN, "w.txt": WORLD}) for n, c in cases]
    ok_cases = [
        ("plan-ok", P + "assert p.solved, p.status"),
        ("optimise-ok", T + "assert t.ok, t.status"),
        ("fly-ok", T + "f = qp.fly(t.trajectory, 'tello', 'px4-pid', world=W)\nassert f.metrics['collided'] is False"),
        (
            "run-scenario-ok",
            "r = qp.run(qp.Scenario(world='w.txt', stages=('plan',), planning=qp.PlanningSettings("
            "planner='boxes', time_limit=5.0)))\nassert r.ok",
        ),
        ("load-world-pathlike", "import pathlib; w = qp.load_world(pathlib.Path('w.txt')); assert w.n_boxes == 1"),
        ("robot-int-margin", "assert qp.Robot(margin=0).margin == 0"),
        # plain data the settings loader converts: a list path, a dict for a settings section
        ("optimise-path-list", "assert qp.optimise([[1, 1, 1], [2, 1, 1]], W).ok"),
        ("trajsettings-qp-dict", "assert qp.TrajectorySettings(qp={'degree': 9}).qp.degree == 9"),
        ("scenario-robot-dict", "assert qp.Scenario(world='map1', robot={'margin': 0.1}).robot.margin == 0.1"),
    ]
    out += [api(n, c, expect=OK, files={"w.txt": WORLD}) for n, c in ok_cases]
    return out


def all_cases() -> list[Case]:
    return (
        world_cases()
        + query_cases()
        + flag_cases()
        + scenario_cases()
        + sweep_cases()
        + fedback_cases()
        + files_cases()
        + db_cases()
        + signal_cases()
        + api_cases()
    )


if __name__ == "__main__":
    sys.exit(main())
