"""The benchmark database: the planning stage in the OMPL / Planner Arena schema, trajectory and flight stages in
tables of their own keyed by runs.id, one transaction per run (WAL), and a key per run for --resume."""

from __future__ import annotations

import json
import platform
import re
import sqlite3
import time
from functools import cache
from pathlib import Path

from .. import __version__
from ..errors import ConfigError, QuadplanError
from ..outputs import NAME_MAX, check_out
from ..planning.registry import config_name as name_of
from ..status import PLAN_CODES, PlanStatus, RunOutcome
from .variant import grid_label

SCHEMA_VERSION = 8  # 2: trajectories.time_allocation, time_weight, resolves, allocation_time; 3: experiments keyed
# by their problem (experiments.setup), quadplan_runs.stage, quadplan_claims; 4: experiments keep OMPL's 12 columns
# only (Planner Arena's Progress tab filters the progress rows by every experiment column past the 12th, which
# its progress query does not carry: 'unable to find column "map"'), the problem's map, margin, robot size, start
# and goal move to quadplan_experiments; runcount is runs per planner (OMPL's meaning); the seed is the
# experiment's smallest run seed (not whichever run was stored first)
# 5: sweep grid axes (any scenario key): quadplan_runs.grid, trajectories.settings, flights.settings (JSON)
# 6: certificates: trajectories.certified, rel_gap, primal_residual (the final QP answer checked against its model,
# trajectory/certificate.py), solver_status (what the back end said), instance (the QP instance's key: rows with
# one key solved the identical problem)
# 7: quadplan_run_counts, the runs per experiment and planner configuration, kept by write_run (the experiment's
# runcount and seed were recounted over all its runs at every stored run: 5.5 ms a run at 10,000 runs, 54 ms at
# 100,000, quadratic in a sweep); an older quadplan refuses a version 7 file, so no writer leaves them stale
# 8: the problem's parameters are experiment columns again, as OMPL's own log parser (ompl_benchmark_statistics)
# writes the "experiment properties" of a log: goal, map, margin, robot_size, start after the 12 fixed columns (in
# name order, as its ALTER TABLEs add them), so Planner Arena shows and filters by them; the progress rows carry
# the same columns, because Planner Arena's Progress tab filters its progress rows by every parameter whose widget
# holds one value (the progress query drops the experiment's columns, so a parameter only in experiments was
# 'unable to find column'); quadplan_experiments keeps them as before
PARAMETERS = [("goal", "TEXT"), ("map", "TEXT"), ("margin", "REAL"), ("robot_size", "TEXT"), ("start", "TEXT")]
ADDED_COLUMNS = {"quadplan_runs": [("stage", "TEXT"), ("grid", "TEXT")],
                 "flights": [("settings", "TEXT"), ("stage_settings", "TEXT")]}
RUN_ATTRIBUTES = [  # (name, type) after id, experimentid, plannerid; Planner Arena plots runs.columns[3:]
    ("time", "REAL"), ("memory", "REAL"), ("status", "INTEGER"), ("solved", "INTEGER"),
    ("approximate_solution", "INTEGER"), ("solution_length", "REAL"), ("solution_segments", "INTEGER"),
    ("simplified_solution_length", "REAL"), ("simplified_solution_segments", "INTEGER"),
    ("simplification_time", "REAL"), ("best_cost", "REAL"), ("iterations", "INTEGER"),
    ("state_checks", "INTEGER"), ("edge_checks", "INTEGER"), ("query", "INTEGER"), ("seed", "INTEGER"),
    ("run_index", "INTEGER"), ("wall_time", "REAL"),
]
# a stage's columns: one per settings record of its settings class (schema.records: a new setting is a new column,
# added to an older database on open), then its outcome's
TRAJ_RESULTS = [("status", "TEXT"), ("cost", "REAL"), ("solve_time", "REAL"), ("model_time", "REAL"),
                ("iterations", "INTEGER"), ("duration", "REAL"), ("max_violation_mm", "REAL"), ("collides", "INTEGER"),
                ("max_speed", "REAL"), ("max_acceleration", "REAL"), ("segments", "INTEGER"), ("resolves", "INTEGER"),
                ("allocation_time", "REAL"), ("settings", "TEXT"), ("certified", "INTEGER"), ("rel_gap", "REAL"),
                ("primal_residual", "REAL"), ("solver_status", "TEXT"), ("instance", "TEXT"),
                ("stage_settings", "TEXT"), ("duration_lower_bound", "REAL"), ("duration_gap", "REAL"),
                ("length_lower_bound", "REAL"), ("length_upper_bound", "REAL")]
FLIGHT_RESULTS = [("status", "TEXT"), ("rmse", "REAL"), ("max_error", "REAL"), ("final_error", "REAL"),
                  ("time_to_goal", "REAL"), ("collided", "INTEGER"), ("min_clearance", "REAL"),
                  ("saturation_time", "REAL"), ("control_effort", "REAL"), ("wall_time", "REAL"), ("settings", "TEXT"),
                  ("stage_settings", "TEXT")]


def _columns(settings_cls, results) -> list[tuple[str, str]]:
    from ..schema import records

    own = [(r.column, r.sql_type) for r in records(settings_cls) if r.column]
    clash = {n for n, _ in own} & {n for n, _ in results}
    if clash:
        raise ConfigError(f"{settings_cls.__name__}: the setting column(s) {', '.join(sorted(clash))} are also outcome "
                          "columns of its table; give the field another column= in its setting()")
    return own + results


@cache
def traj_columns() -> list[tuple[str, str]]:
    """The trajectories table's (column, SQLite type): TrajectorySettings' records, then TRAJ_RESULTS."""
    from ..trajectory.optimise import TrajectorySettings

    return _columns(TrajectorySettings, TRAJ_RESULTS)


@cache
def flight_columns() -> list[tuple[str, str]]:
    """The flights table's (column, SQLite type): FlightSettings' records, then FLIGHT_RESULTS."""
    from ..flight import FlightSettings

    return _columns(FlightSettings, FLIGHT_RESULTS)


def __getattr__(name: str):
    """TRAJ_COLUMNS and FLIGHT_COLUMNS, generated when first read (they import the stages' settings)."""
    if name == "TRAJ_COLUMNS":
        return traj_columns()
    if name == "FLIGHT_COLUMNS":
        return flight_columns()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@cache
def _schema() -> str:
    """The database's CREATE statements."""
    return f"""
CREATE TABLE IF NOT EXISTS experiments (id INTEGER PRIMARY KEY AUTOINCREMENT, name VARCHAR(512), totaltime REAL,
  timelimit REAL, memorylimit REAL, runcount INTEGER, version VARCHAR(128), hostname VARCHAR(1024), cpuinfo TEXT,
  date DATETIME, seed VARCHAR(24), setup TEXT, {", ".join(f"{n} {t}" for n, t in PARAMETERS)});
CREATE TABLE IF NOT EXISTS quadplan_experiments (experimentid INTEGER PRIMARY KEY, map TEXT, margin REAL,
  robot_size TEXT, start TEXT, goal TEXT, FOREIGN KEY(experimentid) REFERENCES experiments(id) ON DELETE CASCADE);
CREATE TABLE IF NOT EXISTS plannerConfigs (id INTEGER PRIMARY KEY AUTOINCREMENT, name VARCHAR(512) NOT NULL,
  settings TEXT);
CREATE TABLE IF NOT EXISTS enums (name VARCHAR(512), value INTEGER, description TEXT, PRIMARY KEY (name, value));
CREATE TABLE IF NOT EXISTS runs (id INTEGER PRIMARY KEY AUTOINCREMENT, experimentid INTEGER, plannerid INTEGER,
  {", ".join(f"{n} {t}" for n, t in RUN_ATTRIBUTES)},
  FOREIGN KEY(experimentid) REFERENCES experiments(id) ON DELETE CASCADE,
  FOREIGN KEY(plannerid) REFERENCES plannerConfigs(id) ON DELETE CASCADE);
CREATE TABLE IF NOT EXISTS progress (runid INTEGER, time REAL, best_cost REAL,
  {", ".join(f"{n} {t}" for n, t in PARAMETERS)}, PRIMARY KEY (runid, time),
  FOREIGN KEY(runid) REFERENCES runs(id) ON DELETE CASCADE);
CREATE TABLE IF NOT EXISTS trajectories (id INTEGER PRIMARY KEY AUTOINCREMENT, runid INTEGER,
  {", ".join(f"{n} {t}" for n, t in traj_columns())}, FOREIGN KEY(runid) REFERENCES runs(id) ON DELETE CASCADE);
CREATE TABLE IF NOT EXISTS flights (id INTEGER PRIMARY KEY AUTOINCREMENT, runid INTEGER, trajectoryid INTEGER,
  {", ".join(f"{n} {t}" for n, t in flight_columns())}, FOREIGN KEY(runid) REFERENCES runs(id) ON DELETE CASCADE,
  FOREIGN KEY(trajectoryid) REFERENCES trajectories(id) ON DELETE CASCADE);
CREATE TABLE IF NOT EXISTS quadplan_runs (runid INTEGER PRIMARY KEY, sweep TEXT, key TEXT UNIQUE, outcome TEXT,
  error TEXT, stage TEXT, FOREIGN KEY(runid) REFERENCES runs(id) ON DELETE CASCADE);
CREATE TABLE IF NOT EXISTS quadplan_meta (key TEXT PRIMARY KEY, value TEXT);
CREATE TABLE IF NOT EXISTS quadplan_claims (key TEXT PRIMARY KEY, owner TEXT, claimed REAL);
CREATE TABLE IF NOT EXISTS quadplan_run_counts (experimentid INTEGER, plannerid INTEGER, runs INTEGER NOT NULL,
  PRIMARY KEY (experimentid, plannerid));
CREATE TABLE IF NOT EXISTS quadplan_software (id INTEGER PRIMARY KEY AUTOINCREMENT, sweep TEXT, started TEXT,
  host TEXT, cpu TEXT, python TEXT, platform TEXT, packages TEXT);
CREATE VIEW IF NOT EXISTS bestPlannerConfigsPerExperiment AS SELECT plannerid, experimentid,
  MIN(avg_solved) AS avg_solved, avg_time FROM (SELECT plannerConfigs.name AS plannerName, plannerid, experimentid,
  AVG(solved) AS avg_solved, AVG(time) AS avg_time FROM plannerConfigs INNER JOIN runs
  ON plannerConfigs.id = runs.plannerid GROUP BY plannerid, experimentid) GROUP BY plannerName, experimentid
  ORDER BY avg_solved DESC, avg_time ASC;
CREATE VIEW IF NOT EXISTS bestPlannerConfigs AS SELECT plannerid, MIN(avg_solved) AS avg_solved, avg_time FROM
  (SELECT plannerConfigs.name AS plannerName, plannerid, AVG(solved) AS avg_solved, AVG(time) AS avg_time FROM
  plannerConfigs INNER JOIN runs ON plannerConfigs.id = runs.plannerid GROUP BY plannerid) GROUP BY plannerName
  ORDER BY avg_solved DESC, avg_time ASC;
"""


APPLICATION_ID = 0x51504C4E  # 'QPLN' in SQLite's header (PRAGMA application_id): a quadplan benchmark database


def check_database(path: str | Path, create: bool = True) -> None:
    """Refuse, before anything is written, a file that is not a quadplan benchmark database (QuadplanError naming
    the file and why): not a regular file, not SQLite, another application's (its application id, or tables
    without quadplan's), newer than this quadplan's schema, or failing SQLite's quick_check (a corrupt page).
    A missing or empty file is a new database when create is True (bench), 'no such database' otherwise
    (report, export, results). A database quadplan wrote before it stamped its id (schema <= 5) is taken."""
    import os

    p = Path(path)
    long = [c for c in p.parts if len(os.fsencode(c)) > NAME_MAX]
    if long:
        raise ConfigError(f"{p}: the name {long[0][:40]}... is longer than {NAME_MAX} bytes; give a shorter one")
    try:
        st = os.stat(p)
    except (FileNotFoundError, NotADirectoryError):
        st = None
    except OSError as e:
        raise QuadplanError(f"{p}: {e.strerror}; give another database file") from None
    if st is None or (p.is_file() and st.st_size == 0):
        if create:  # a new database: its folder must be one this process can make and write in
            check_out(p.parent if str(p.parent) else Path("."), f"the database {p}: its folder")
            return
        raise QuadplanError(f"{p}: no such database (run `quadplan bench` to make one)")
    if create and p.is_file():  # a sweep writes the file, its -wal and -shm beside it
        check_out(p.parent if str(p.parent) else Path("."), f"the database {p}: its folder")
    if not p.is_file():
        raise QuadplanError(f"{p}: not a regular file (a directory, device or FIFO); give a database file")
    # read through SQLite only: a plain open() and close() of the file in this process would drop the POSIX locks
    # of this process's own connections to it (fcntl locks are per process), and on Python 3.10 a sweep's commits
    # then stayed invisible to other processes until it ended
    try:
        conn = sqlite3.connect(f"file:{p}?mode=ro", uri=True, timeout=2)
    except sqlite3.DatabaseError as e:
        raise QuadplanError(f"{p}: cannot open the database ({e}); give another --db") from None
    try:
        try:
            app = int(conn.execute("PRAGMA application_id").fetchall()[0][0])
        except sqlite3.DatabaseError as e:
            if "locked" in str(e) or "busy" in str(e):
                raise QuadplanError(f"{p}: the database is locked by another process ({e}); wait for it or give "
                                    "another --db") from None
            if "not a database" in str(e) or "encrypted" in str(e):
                raise QuadplanError(f"{p}: not an SQLite database ({e}); give another --db") from None
            raise QuadplanError(f"{p}: a corrupt database ({e}); nothing was written; give another --db") from None
        try:
            # every statement read to its end (fetchall): an unfinished one keeps a read transaction open in a
            # closed connection on Python 3.10's sqlite3, and the sweep's commits then stayed invisible to
            # other processes until it ended
            names = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'").fetchall()}
            check = conn.execute("PRAGMA quick_check").fetchall()[0][0]
        except sqlite3.OperationalError as e:
            if "locked" in str(e) or "busy" in str(e):
                raise QuadplanError(f"{p}: the database is locked by another process ({e}); wait for it or give "
                                    "another --db") from None
            raise QuadplanError(f"{p}: cannot read the database ({e}); give another --db") from None
        except sqlite3.DatabaseError as e:
            raise QuadplanError(f"{p}: a corrupt database ({e}); nothing was written; give another --db") from None
        if check != "ok":
            raise QuadplanError(f"{p}: the database fails SQLite's integrity check ({str(check)[:120]}); nothing "
                                "was written; give another --db")
        if app not in (0, APPLICATION_ID):
            raise QuadplanError(f"{p}: another application's SQLite database (application id {app:#x}); give "
                                "another --db")
        if app == 0 and names and "quadplan_meta" not in names:
            shown = ", ".join(sorted(names)[:5]) + (", ..." if len(names) > 5 else "")
            raise QuadplanError(f"{p}: another application's SQLite database (tables {shown}; no quadplan_meta); "
                                "give another --db")
        if "quadplan_meta" in names:
            rows = conn.execute("SELECT value FROM quadplan_meta WHERE key = 'schema_version'").fetchall()
            row = rows[0] if rows else None
            try:
                version = int(row[0]) if row else 0
            except (TypeError, ValueError):
                raise QuadplanError(f"{p}: its schema_version {row[0]!r} is not a number; a damaged quadplan "
                                    "database") from None
            if version > SCHEMA_VERSION:
                raise QuadplanError(f"{p}: written by a newer quadplan (schema {version}; this one reads up to "
                                    f"{SCHEMA_VERSION}); upgrade quadplan or give another --db")
    finally:
        conn.close()


def connect(path: str | Path, any_thread: bool = False) -> sqlite3.Connection:
    """Open (creating it and its folder if needed) a benchmark database in WAL mode; any_thread: the connection
    may be used from other threads (the caller serialises its use).

    Several sweeps may open one database at once: switching it to WAL and creating the schema are retried for
    up to 60 s while another process holds the lock (SQLite returns "database is locked" at once, without its
    busy handler, when two connections would otherwise deadlock on a lock upgrade)."""

    path = Path(path)
    check_database(path, create=True)
    new = not path.exists()
    try:
        return _connect_retrying(path, any_thread)
    except QuadplanError:
        if new:  # a database this call began and could not set up (a full disk): not left behind
            for suffix in ("", "-wal", "-shm", "-journal"):
                Path(str(path) + suffix).unlink(missing_ok=True)
        raise


LOCK_WAIT = 10.0  # s: how long a sweep waits for another process's lock on its database (a run's write takes ms)


def _connect_retrying(path: Path, any_thread: bool) -> sqlite3.Connection:
    deadline, pause, said = time.monotonic() + LOCK_WAIT, 0.005, False
    while True:
        try:
            return _open(path, any_thread)
        except sqlite3.OperationalError as e:
            text = str(e)
            if "readonly" in text or "read-only" in text:
                raise QuadplanError(f"{path}: the database is read-only ({text}); make it writable or give "
                                    "another --db") from None
            if "locked" not in text and "busy" not in text:
                raise QuadplanError(f"{path}: cannot open the database ({text}); give another --db") from None
            if time.monotonic() > deadline:
                raise QuadplanError(f"{path}: the database is locked by another process (held for more than "
                                    f"{LOCK_WAIT:g} s); wait for it to finish or give another --db") from None
            if not said and pause >= 0.1:  # locked for more than a moment: say so at once, then wait a little
                import sys

                print(f"note: {path} is locked by another process; waiting up to {LOCK_WAIT:g} s", file=sys.stderr)
                said = True
        time.sleep(pause)
        pause = min(2 * pause, 0.25)


def _open(path: Path, any_thread: bool) -> sqlite3.Connection:
    """One attempt of connect: sqlite3.OperationalError "database is locked" means try again."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        # a short busy wait while setting up (the caller retries and says that the file is locked); the
        # sweep's own writes wait up to 60 s for another sweep's
        conn = sqlite3.connect(str(path), timeout=0.1, isolation_level=None, check_same_thread=not any_thread)
    except (OSError, sqlite3.DatabaseError) as e:
        raise QuadplanError(f"{path}: cannot open the database ({e}); give another --db") from None
    try:
        conn.execute("PRAGMA journal_mode=WAL")
        conn.execute("PRAGMA foreign_keys=ON")
    except sqlite3.OperationalError:
        conn.close()
        raise
    except sqlite3.DatabaseError as e:
        conn.close()
        raise QuadplanError(f"{path}: cannot open the database ({e}); give another --db") from None
    try:
        # one write transaction for the whole set-up (executescript commits what is pending first, so the
        # BEGIN is part of the script)
        conn.executescript("BEGIN IMMEDIATE;\n" + _schema())
        _migrate_experiments(conn)
        _add_parameters(conn)
        _count_runs(conn)
        # an older database gains the new columns (NULL for its old rows)
        for table, cols in {"trajectories": traj_columns(), **ADDED_COLUMNS, "flights": flight_columns()}.items():
            have = {r[1] for r in conn.execute(f"PRAGMA table_info({table})")}
            for name, kind in cols:
                if name not in have:
                    conn.execute(f"ALTER TABLE {table} ADD COLUMN {name} {kind}")
        conn.execute("INSERT OR REPLACE INTO quadplan_meta VALUES ('schema_version', ?)", (str(SCHEMA_VERSION),))
        conn.execute(f"PRAGMA application_id = {APPLICATION_ID}")
        conn.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
        conn.executemany("INSERT OR IGNORE INTO enums VALUES ('status', ?, ?)",
                         [(v, k[0].upper() + k[1:]) for k, v in PLAN_CODES.items()])
        conn.execute("COMMIT")
        conn.execute("PRAGMA busy_timeout = 60000")
    except sqlite3.OperationalError as e:
        if conn.in_transaction:
            conn.execute("ROLLBACK")
        conn.close()
        if any(word in str(e) for word in ("locked", "busy", "readonly", "read-only")):
            raise
        raise QuadplanError(f"{path}: {_db_problem(e)}; give another --db") from None
    except sqlite3.DatabaseError as e:
        if conn.in_transaction:
            conn.execute("ROLLBACK")
        conn.close()
        raise QuadplanError(f"{path}: {_db_problem(e)}; give another --db") from None
    return conn


def _add_parameters(conn: sqlite3.Connection) -> None:
    """A database older than version 8 gains the parameter columns in experiments and progress, filled from
    quadplan_experiments (inside the set-up transaction)."""
    for table in ("experiments", "progress"):
        have = {r[1] for r in conn.execute(f"PRAGMA table_info({table})")}
        missing = [(n, t) for n, t in PARAMETERS if n not in have]
        for n, t in missing:
            conn.execute(f"ALTER TABLE {table} ADD COLUMN {n} {t}")
        if missing:
            key = "experiments.id" if table == "experiments" else \
                "(SELECT experimentid FROM runs WHERE runs.id = progress.runid)"
            sets = ", ".join(f"{n} = (SELECT q.{n} FROM quadplan_experiments q WHERE q.experimentid = {key})"
                             for n, _ in PARAMETERS)
            conn.execute(f"UPDATE {table} SET {sets}")


def _count_runs(conn: sqlite3.Connection) -> None:
    """quadplan_run_counts from the runs themselves when it does not add up to them (a database older than
    version 7, inside the set-up transaction); one COUNT per connection, none per stored run."""
    n, counted = conn.execute("SELECT (SELECT COUNT(*) FROM runs), (SELECT COALESCE(SUM(runs), 0) FROM "
                              "quadplan_run_counts)").fetchone()
    if n != counted:
        conn.execute("DELETE FROM quadplan_run_counts")
        conn.execute("INSERT INTO quadplan_run_counts SELECT experimentid, plannerid, COUNT(*) FROM runs GROUP BY "
                     "experimentid, plannerid")


def _db_problem(e: Exception) -> str:
    """What an SQLite error means for the user: a full disk and an I/O error are not a foreign database."""
    text = str(e)
    if "full" in text or "disk I/O" in text:
        return f"cannot write the database ({text}: the disk is full or failing); free some space"
    return f"not a quadplan benchmark database ({text})"


def _migrate_experiments(conn: sqlite3.Connection) -> None:
    """A version 3 database: its experiments' map, margin and robot_size columns move to quadplan_experiments
    (inside the set-up transaction)."""
    have = [r[1] for r in conn.execute("PRAGMA table_info(experiments)")]
    extra = [c for c in ("map", "margin", "robot_size") if c in have]
    if not extra or "goal" in have:  # none, or a version 8 database's parameter columns
        return
    if len(extra) == 3:
        conn.execute("INSERT OR IGNORE INTO quadplan_experiments (experimentid, map, margin, robot_size) "
                     "SELECT id, map, margin, robot_size FROM experiments")
    for c in extra:
        conn.execute(f"ALTER TABLE experiments DROP COLUMN {c}")


SOFTWARE = ("quadplan", "ompl", "python-fcl", "cvxpy", "clarabel", "numpy", "scipy", "numba", "dask", "distributed")


def software_versions() -> dict[str, str]:
    """The installed versions of the packages whose behaviour a sweep's numbers depend on (None if absent)."""
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for name in SOFTWARE:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def record_software(conn: sqlite3.Connection, sweep: str) -> None:
    """Store what this sweep process runs on (packages, Python, platform, CPU model, host), one row per
    sweep started, so two databases can be compared honestly (`quadplan report` prints them)."""
    conn.execute("INSERT INTO quadplan_software (sweep, started, host, cpu, python, platform, packages) VALUES "
                 "(?, ?, ?, ?, ?, ?, ?)", (sweep, time.strftime("%Y-%m-%d %H:%M:%S"), platform.node(), cpu_model(),
                                           platform.python_version(), platform.platform(),
                                           json.dumps(software_versions(), sort_keys=True)))


def software_rows(conn: sqlite3.Connection) -> list[dict]:
    """The stored software rows (an older database without the table: none)."""
    if not conn.execute("SELECT 1 FROM sqlite_master WHERE name = 'quadplan_software'").fetchone():
        return []
    cols = ("sweep", "started", "host", "cpu", "python", "platform", "packages")
    return [dict(zip(cols, r, strict=True)) for r in conn.execute(f"SELECT {', '.join(cols)} FROM "
                                                                  "quadplan_software ORDER BY id")]


def done_keys(conn: sqlite3.Connection, retry_failed: bool = False) -> set[str]:
    """Keys of the runs already stored (what --resume skips); with retry_failed, crashed and timed-out runs
    are not counted as done (they run again and their rows are replaced)."""
    if retry_failed:
        return {r[0] for r in conn.execute("SELECT key FROM quadplan_runs WHERE outcome = 'ok'")}
    return {r[0] for r in conn.execute("SELECT key FROM quadplan_runs")}


def config_name(label: str) -> str:
    """The plannerConfigs name of a planner label: 'geometric_' + planning.registry.config_name, e.g.
    'RRTstar:range=1' -> 'geometric_RRTstar[range=1]' (Planner Arena and the report show them apart)."""
    return "geometric_" + name_of(label)


def problem_identity(spec) -> dict:
    """Everything that changes the problem a run solves: an experiment is one of these."""
    return {"map": str(Path(spec.map).resolve()), "robot": list(spec.half_extents), "margin": spec.margin,
            "start": list(spec.start), "goal": list(spec.goal), "time_limit": spec.time_limit,
            "iterations": spec.iterations, "stages": list(spec.stages),
            **({"grid": json.loads(spec.grid)} if getattr(spec, "grid", "") else {})}


def _experiment(conn, spec, timelimit) -> int:
    """The experiment of the run's problem (problem_identity, kept as JSON in experiments.setup): runs of the
    same problem share it, whichever sweep stored them; any change of map, robot, query, budget or stages
    makes another."""
    setup = json.dumps(problem_identity(spec), sort_keys=True)
    row = conn.execute("SELECT id FROM experiments WHERE setup = ?", (setup,)).fetchone()
    if row:
        return row[0]
    size = ",".join(f"{2 * h:g}" for h in spec.half_extents)
    budget = " ".join(filter(None, [f"{spec.time_limit:g} s" if spec.time_limit else "",
                                    f"{spec.iterations} it" if spec.iterations else ""]))
    stages = "" if tuple(spec.stages) == ("plan",) else " " + "+".join(spec.stages)
    # one word (OMPL's log reader keeps the last word of its Experiment line), the same in the database and logs
    grid = getattr(spec, "grid", "")
    if grid:  # a [grid] point's keys make another problem: the name says which

        stages += " " + grid_label(grid)
    name = re.sub(r"\s+", "_", f"{Path(spec.map).stem} q{spec.query_index} robot-{size.replace(',', 'x')} "
                  f"margin-{spec.margin:g} {budget.replace(' ', '')}{stages}")
    params = {"goal": json.dumps(list(spec.goal)), "map": Path(spec.map).name, "margin": spec.margin,
              "robot_size": size, "start": json.dumps(list(spec.start))}
    names = ", ".join(n for n, _ in PARAMETERS)
    cur = conn.execute(
        "INSERT INTO experiments (name, totaltime, timelimit, memorylimit, runcount, version, hostname, cpuinfo, "
        f"date, seed, setup, {names}) VALUES (?, 0, ?, 0, 0, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
        (name, timelimit, f"quadplan {__version__}", platform.node(), cpu_model(),
         time.strftime("%Y-%m-%d %H:%M:%S"), str(spec.seed), setup, *[params[n] for n, _ in PARAMETERS]))
    conn.execute("INSERT INTO quadplan_experiments VALUES (?, ?, ?, ?, ?, ?)",
                 (cur.lastrowid, params["map"], spec.margin, size, params["start"], params["goal"]))
    return cur.lastrowid


def cpu_model() -> str:
    """The CPU's model name (/proc/cpuinfo where there is one), else what platform says."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _planner(conn, label: str, settings: dict | None) -> int:
    name = config_name(label)
    text = json.dumps(settings or {"label": label}, sort_keys=True, default=str)
    row = conn.execute("SELECT id FROM plannerConfigs WHERE name = ? AND settings = ?", (name, text)).fetchone()
    if row:
        return row[0]
    return conn.execute("INSERT INTO plannerConfigs (name, settings) VALUES (?, ?)", (name, text)).lastrowid


def claim(conn: sqlite3.Connection, key: str, owner: str) -> bool:
    """Claim a run for this sweep process (a lease row); False if it is stored already or claimed by a sweep
    process that is still alive, so two sweeps on one database never do a run twice."""
    conn.execute("BEGIN IMMEDIATE")
    try:
        if conn.execute("SELECT 1 FROM quadplan_runs WHERE key = ? AND outcome = 'ok'", (key,)).fetchone():
            conn.execute("ROLLBACK")
            return False
        row = conn.execute("SELECT owner FROM quadplan_claims WHERE key = ?", (key,)).fetchone()
        if row and row[0] != owner and _alive(row[0]):
            conn.execute("ROLLBACK")
            return False
        conn.execute("INSERT OR REPLACE INTO quadplan_claims VALUES (?, ?, ?)", (key, owner, time.time()))
        conn.execute("COMMIT")
        return True
    except BaseException:
        conn.execute("ROLLBACK")
        raise


def owner_id() -> str:
    """host:pid of this sweep process (what a claim records)."""
    import os

    return f"{platform.node()}:{os.getpid()}"


def _alive(owner: str) -> bool:
    """Whether the sweep process that made a claim still runs (a claim from another host counts as alive)."""
    import os

    host, _, pid = owner.rpartition(":")
    if host != platform.node():
        return True
    try:
        os.kill(int(pid), 0)
    except (ProcessLookupError, ValueError):
        return False
    except PermissionError:
        return True
    return True


PROGRESS_SAMPLES = 100  # regular progress rows per run, beside the improvements themselves


def progress_samples(events, run_time: float | None) -> list[tuple[float, float | None]]:
    """A run's best cost over time as progress rows: every improvement (time s, cost) as the planner reported it,
    and the best cost so far sampled at PROGRESS_SAMPLES regular times from the first improvement to the end of
    the run (run_time s), as OMPL's benchmark samples its progress properties at a fixed period. Planner Arena's
    Progress tab fits a loess curve (span 0.1) per planner to these rows: from the improvements alone a small
    sweep has too few points ('There are other near singularities as well'). One row per time."""
    rows = {}
    for t, c in events:
        rows.setdefault(float(t), c)
    if rows and run_time is not None and run_time > min(rows):
        times = sorted(rows)
        t0, i, best = times[0], 0, None
        for k in range(1, PROGRESS_SAMPLES + 1):
            t = t0 + (run_time - t0) * k / PROGRESS_SAMPLES
            while i < len(times) and times[i] <= t:
                best = rows[times[i]] if rows[times[i]] is not None else best
                i += 1
            rows.setdefault(t, best)
    return sorted(rows.items())


def write_run(conn: sqlite3.Connection, sweep: str, spec, outcome: dict) -> int:
    """Store one run (all its stages) in a single transaction; returns runs.id."""
    res = outcome.get("result")
    conn.execute("BEGIN IMMEDIATE")
    try:
        old = conn.execute("SELECT runid, outcome FROM quadplan_runs WHERE key = ?", (spec.key,)).fetchone()
        if old and old[1] == RunOutcome.OK:  # stored by another sweep in the meantime: keep the first
            conn.execute("ROLLBACK")
            return old[0]
        if old:  # --retry-failed: the new attempt replaces the crashed or timed-out one
            conn.execute("UPDATE quadplan_run_counts SET runs = runs - 1 WHERE (experimentid, plannerid) = "
                         "(SELECT experimentid, plannerid FROM runs WHERE id = ?)", (old[0],))
            conn.execute("DELETE FROM runs WHERE id = ?", (old[0],))
            conn.execute("DELETE FROM quadplan_runs WHERE runid = ?", (old[0],))
        exp = _experiment(conn, spec, spec.time_limit or 0.0)
        if res is None:
            status = (PlanStatus.TIMEOUT if outcome["outcome"] == RunOutcome.TIMEOUT else PlanStatus.CRASH).code
            plan = {"status": status, "solved": 0, "approximate_solution": 0}
            pid = _planner(conn, spec.planner, None)
        else:
            plan = res["plan"]
            pid = _planner(conn, spec.planner, plan.get("settings"))
        values = {n: plan.get(n) for n, _ in RUN_ATTRIBUTES}
        # a crash or timeout has no planning time (the run's wall time is in wall_time); memory is the run's
        # peak resident set (MB) where the isolation measures it
        values.update(time=plan.get("time"), query=spec.query_index, seed=spec.seed, run_index=spec.run_index,
                      wall_time=outcome.get("wall"), memory=outcome.get("memory_mb"))
        cols = ", ".join(n for n, _ in RUN_ATTRIBUTES)
        marks = ", ".join("?" for _ in RUN_ATTRIBUTES)
        runid = conn.execute(f"INSERT INTO runs (experimentid, plannerid, {cols}) VALUES (?, ?, {marks})",
                             (exp, pid, *[values[n] for n, _ in RUN_ATTRIBUTES])).lastrowid
        if res is not None:
            names = ", ".join(n for n, _ in PARAMETERS)
            rows = progress_samples(res["progress"], plan.get("time"))
            problem = conn.execute(f"SELECT {names} FROM experiments WHERE id = ?", (exp,)).fetchone() \
                if rows else ()
            conn.executemany(f"INSERT INTO progress (runid, time, best_cost, {names}) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                             [(runid, t, c, *problem) for t, c in rows])
            for tr in res["trajectories"]:
                tc = traj_columns()
                tid = conn.execute(f"INSERT INTO trajectories (runid, {', '.join(n for n, _ in tc)}) VALUES (?, "
                                   + ", ".join("?" for _ in tc) + ")", (runid, *[tr.get(n) for n, _ in tc])).lastrowid
                fc = flight_columns()
                for fl in tr.get("flights", []):
                    conn.execute(f"INSERT INTO flights (runid, trajectoryid, {', '.join(n for n, _ in fc)}) VALUES "
                                 "(?, ?, " + ", ".join("?" for _ in fc) + ")",
                                 (runid, tid, *[fl.get(n) for n, _ in fc]))
        conn.execute("INSERT INTO quadplan_runs (runid, sweep, key, outcome, error, stage, grid) VALUES "
                     "(?, ?, ?, ?, ?, ?, ?)", (runid, sweep, spec.key, outcome["outcome"], outcome.get("error"),
                                              outcome.get("stage"), getattr(spec, "grid", "") or None))
        conn.execute("DELETE FROM quadplan_claims WHERE key = ?", (spec.key,))
        # OMPL's runcount is the runs per planner (configuration), from the kept counts (not a recount of the
        # experiment's runs: quadratic in a sweep); the seed, the experiment's smallest run seed (a replaced run
        # had this run's seed)
        conn.execute("INSERT INTO quadplan_run_counts VALUES (?, ?, 1) ON CONFLICT (experimentid, plannerid) DO "
                     "UPDATE SET runs = runs + 1", (exp, pid))
        conn.execute("UPDATE experiments SET runcount = (SELECT MAX(runs) FROM quadplan_run_counts WHERE "
                     "experimentid = ?1), seed = CASE WHEN ?3 IS NOT NULL AND (seed IS NULL OR CAST(seed AS INTEGER) "
                     "> ?3) THEN CAST(?3 AS TEXT) ELSE seed END, totaltime = totaltime + ?2 WHERE id = ?1",
                     (exp, outcome.get("wall") or 0.0, spec.seed))
        conn.execute("COMMIT")
    except BaseException:
        if conn.in_transaction:  # SQLite rolls back by itself on a full disk ('no transaction is active')
            conn.execute("ROLLBACK")
        raise
    return runid
