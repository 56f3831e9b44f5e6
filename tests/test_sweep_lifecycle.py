"""Sweeps that tell configurations and problems apart, retry what failed, share a database and stop when told."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time

import pytest
from conftest import MAPS, ROOT, crash_planner

from quadplan.bench import load_sweep
from quadplan.bench.sweep import bench


def sweep(tmp_path, name="s", runs=2, tl=0.2, planners='"RRTstar", "report-rrtstar"', queries='"map"',
          maps=("map1.txt",)):
    f = tmp_path / f"{name}.toml"
    f.write_text(textwrap.dedent(f"""
        planners = [{planners}]
        [sweep]
        name = "{name}"
        maps = [{", ".join(f'"{MAPS / m}"' for m in maps)}]
        queries = {queries}
        runs = {runs}
        seed = 1
        time_limit = {tl}
        stages = ["plan"]
    """))
    return f


def test_appended_sweeps_with_different_budgets_stay_separate_experiments(tmp_path):
    db = tmp_path / "a.db"
    bench(sweep(tmp_path, "fast", tl=0.1), db, workers=2, quiet=True)
    bench(sweep(tmp_path, "slow", tl=0.3), db, workers=2, quiet=True)
    conn = sqlite3.connect(db)
    exps = conn.execute("SELECT name, timelimit, (SELECT COUNT(*) FROM runs WHERE experimentid = e.id) "
                        "FROM experiments e ORDER BY timelimit").fetchall()
    assert [(e[1], e[2]) for e in exps] == [(0.1, 4), (0.3, 4)]
    assert exps[0][0].endswith("_0.1s") and exps[1][0].endswith("_0.3s")


def test_each_random_query_is_its_own_problem(tmp_path):
    db = tmp_path / "q.db"
    f = sweep(tmp_path, "rq", runs=1, planners='"RRTConnect"', queries="{ random = 3, seed = 4 }",
              maps=("forest.txt",))
    bench(f, db, workers=2, quiet=True)
    names = [r[0] for r in sqlite3.connect(db).execute("SELECT name FROM experiments ORDER BY name")]
    assert len(names) == 3 and [n.split("_")[1] for n in names] == ["q0", "q1", "q2"]


def test_retry_failed_reruns_crashed_runs_and_replaces_their_rows(tmp_path, monkeypatch):
    db = tmp_path / "r.db"
    f = sweep(tmp_path)
    crash_planner(monkeypatch, "report-rrtstar")
    bench(f, db, workers=2, quiet=True)
    conn = sqlite3.connect(db)
    crashed = conn.execute("SELECT q.key, q.stage, q.error, r.time FROM quadplan_runs q JOIN runs r ON "
                           "r.id = q.runid WHERE q.outcome = 'crash'").fetchall()
    assert len(crashed) == 2 and all(c[1] is None and c[3] is None for c in crashed)  # before planning; no time
    assert all("set-up stage" in c[2] for c in crashed)
    monkeypatch.delenv("CRASH_PLANNER")
    c = bench(f, db, workers=2, quiet=True, resume=True)
    assert c["done"] == 0  # --resume alone keeps the crash rows
    c = bench(f, db, workers=2, quiet=True, resume=True, retry_failed=True)
    assert c["done"] == 2 and c["skipped"] == 2
    rows = conn.execute("SELECT q.outcome, COUNT(*) FROM quadplan_runs q GROUP BY q.outcome").fetchall()
    assert rows == [("ok", 4)] and conn.execute("SELECT COUNT(*) FROM runs").fetchone()[0] == 4
    _kept_counts_agree(conn)  # the replaced crash rows (their own planner configuration rows) are counted out


def _kept_counts_agree(conn):
    """quadplan_run_counts and the experiments' runcount (runs per planner configuration, OMPL's meaning) and seed
    equal a recount of the runs."""
    kept = sorted(conn.execute("SELECT experimentid, plannerid, runs FROM quadplan_run_counts WHERE runs > 0"))
    assert kept == sorted(conn.execute("SELECT experimentid, plannerid, COUNT(*) FROM runs GROUP BY experimentid, "
                                       "plannerid")) and kept
    for eid, runcount, seed in conn.execute("SELECT id, runcount, seed FROM experiments").fetchall():
        assert runcount == conn.execute("SELECT MAX(n) FROM (SELECT COUNT(*) AS n FROM runs WHERE experimentid = ? "
                                        "GROUP BY plannerid)", (eid,)).fetchone()[0]
        assert int(seed) == conn.execute("SELECT MIN(seed) FROM runs WHERE experimentid = ?", (eid,)).fetchone()[0]


def test_an_older_database_gains_its_run_counts_and_stays_counted(tmp_path):
    """Schema 7 keeps the runs per experiment and planner (write_run recounted every experiment's runs at each
    stored run: 5.5 ms a run at 10,000 runs, 54 ms at 100,000). A version 6 file gets them from its runs when
    opened, and a resumed sweep keeps them."""
    from quadplan.bench.store import SCHEMA_VERSION, connect

    db = tmp_path / "o.db"
    f = sweep(tmp_path, "old", runs=3)
    bench(f, db, workers=2, quiet=True)
    conn = sqlite3.connect(db)
    _kept_counts_agree(conn)
    conn.execute("DROP TABLE quadplan_run_counts")  # what a version 6 quadplan wrote
    conn.execute("UPDATE quadplan_meta SET value = '6' WHERE key = 'schema_version'")
    conn.execute("PRAGMA user_version = 6")
    conn.execute("DELETE FROM runs WHERE id = (SELECT MAX(runid) FROM quadplan_runs)")  # one run to do again
    conn.execute("DELETE FROM quadplan_runs WHERE runid NOT IN (SELECT id FROM runs)")
    conn.commit()
    connect(db).close()
    assert conn.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
    _kept_counts_agree(conn)
    c = bench(f, db, workers=2, quiet=True, resume=True)
    assert c["done"] == 1
    _kept_counts_agree(conn)


def test_two_sweeps_on_one_database_share_the_work(tmp_path):
    f = sweep(tmp_path, "shared", runs=6, tl=0.2)
    db = tmp_path / "s.db"
    cmd = [sys.executable, "-m", "quadplan.cli", "bench", str(f), "--db", str(db), "--workers", "1", "--quiet",
           "--resume"]
    a = subprocess.Popen(cmd, cwd=ROOT, stderr=subprocess.PIPE, text=True)
    b = subprocess.Popen(cmd, cwd=ROOT, stderr=subprocess.PIPE, text=True)
    ea, eb = a.communicate(timeout=300)[1], b.communicate(timeout=300)[1]
    assert a.returncode == 0 and b.returncode == 0, ea + eb
    conn = sqlite3.connect(db)
    keys = [r[0] for r in conn.execute("SELECT key FROM quadplan_runs")]
    assert len(keys) == len(set(keys)) == 12 == len(load_sweep(f).runs)
    assert conn.execute("SELECT COUNT(*) FROM quadplan_claims").fetchone()[0] == 0


@pytest.mark.skipif(not hasattr(signal, "SIGINT"), reason="needs SIGINT")
def test_ctrl_c_stops_within_2_s_keeps_what_finished_and_says_how_to_resume(tmp_path):
    f = sweep(tmp_path, "long", runs=40, tl=1.0, planners='"RRTstar"')
    db = tmp_path / "c.db"
    p = subprocess.Popen([sys.executable, "-m", "quadplan.cli", "bench", str(f), "--db", str(db), "--workers", "2"],
                         cwd=ROOT, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    n = 0
    while time.time() < deadline and n < 2:
        time.sleep(0.2)
        try:
            n = sqlite3.connect(db).execute("SELECT COUNT(*) FROM runs").fetchone()[0]
        except sqlite3.Error:
            continue
    os.kill(p.pid, signal.SIGINT)
    t0 = time.time()
    _, err = p.communicate(timeout=30)
    assert time.time() - t0 < 2.0, "Ctrl-C took longer than 2 s"
    assert p.returncode == 130 and "--resume" in err, err
    stored = sqlite3.connect(db).execute("SELECT COUNT(*) FROM runs").fetchone()[0]
    assert 2 <= stored < 40
    outcomes = {r[0] for r in sqlite3.connect(db).execute("SELECT outcome FROM quadplan_runs")}
    assert outcomes == {"ok"}  # the runs cut short are not stored as crashes


def _open_and_close(path, out):
    from quadplan.bench.store import connect

    try:
        connect(path).close()
        out.put("ok")
    except Exception as e:  # noqa: BLE001 - the message is the result
        out.put(str(e))


def test_sweeps_opening_a_new_database_at_once_all_get_it(tmp_path):
    # CI failure of stop 18: two sweeps starting together on a new database, one refused with "database is
    # locked" (SQLite answers a lock upgrade that would deadlock at once, without the busy handler; here
    # 1 connect in 600 failed). Four processes open each of 40 new databases together.
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    failures = []
    for i in range(40):
        out = ctx.Queue()
        procs = [ctx.Process(target=_open_and_close, args=(tmp_path / f"{i}.db", out)) for _ in range(4)]
        for p in procs:
            p.start()
        for p in procs:
            p.join(60)
        failures += [r for r in (out.get(timeout=10) for _ in procs) if r != "ok"]
    assert failures == []


def test_connect_retries_a_locked_database_and_names_it_when_it_gives_up(tmp_path, monkeypatch):
    from quadplan.bench import store
    from quadplan.errors import QuadplanError

    real, calls = store._open, []

    def flaky(path, any_thread):
        calls.append(path)
        if len(calls) < 3:
            raise sqlite3.OperationalError("database is locked")
        return real(path, any_thread)

    monkeypatch.setattr(store, "_open", flaky)
    store.connect(tmp_path / "a.db").close()
    assert len(calls) == 3
    monkeypatch.setattr(store, "_open", lambda p, a: (_ for _ in ()).throw(sqlite3.OperationalError("disk I/O error")))
    with pytest.raises(QuadplanError, match="a.db: cannot open the database"):
        store.connect(tmp_path / "a.db")


def test_a_read_only_database_is_called_read_only(tmp_path, monkeypatch):
    # as root a chmod does not make a file read-only, so the connection is opened read-only (mode=ro)
    from quadplan.bench import store
    from quadplan.errors import QuadplanError

    db = tmp_path / "ro.db"
    store.connect(db).close()
    sqlite3.connect(db).execute("PRAGMA journal_mode=DELETE").close()
    real = sqlite3.connect
    monkeypatch.setattr(store.sqlite3, "connect", lambda p, **kw: real(
        p if str(p).startswith("file:") else f"file:{p}?mode=ro", **{**kw, "uri": True}))
    with pytest.raises(QuadplanError, match=r"ro.db: the database is read-only .*make it writable"):
        store.connect(db)
