"""`quadplan export`: a benchmark database as an OMPL benchmark log (what ompl_benchmark_statistics reads) or as
tidy CSV / Parquet tables through pandas."""

from __future__ import annotations

import json
import re
import sqlite3
from pathlib import Path

from ..errors import QuadplanError
from ..outputs import final, staged
from .results import load as load_results
from .store import RUN_ATTRIBUTES, check_database


def export(db: str | Path, fmt: str, out: str | Path) -> list[Path]:
    """Write the database in `fmt` (ompl-log, csv, parquet) under out, all files or none; returns the files."""
    check_database(db, create=False)  # before --out is made: a foreign, corrupt or newer file is refused
    with staged(Path(out)) as tmp:
        files = _export(db, fmt, tmp)
    return final(files, Path(out))


def _export(db: str | Path, fmt: str, out: Path) -> list[Path]:
    db, out = Path(db), Path(out)
    out.mkdir(parents=True, exist_ok=True)
    conn = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    try:
        conn.execute("SELECT id FROM runs LIMIT 1")
    except sqlite3.DatabaseError as e:
        conn.close()
        raise QuadplanError(f"{db}: not a quadplan benchmark database ({e})") from None
    try:
        if fmt == "ompl-log":
            return _ompl_logs(conn, out)
    finally:
        conn.close()
    # the tidy tables of quadplan.results (one row per run / trajectory / flight, units in the column names, the
    # status as text, joined with the experiment and the planner), not the raw database columns

    res = load_results(db)
    tables = {"runs": res.runs, "progress": res.progress, "trajectories": res.trajectories, "flights": res.flights}
    files = []
    for name, df in tables.items():
        path = out / f"{name}.{'csv' if fmt == 'csv' else 'parquet'}"
        if fmt == "csv":
            df.to_csv(path, index=False)
        else:
            df.to_parquet(path, index=False)
        files.append(path)
    return files


def safe_name(text: str) -> str:
    """A file name from text stored in a database: letters, digits, '.', '-', '_' only, never a path or a
    hidden file (a crafted experiment name cannot write outside --out)."""
    name = re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("._") or "experiment"
    return name[:120]


def _setup_block(setup: str | None, time_limit) -> str:
    """The problem as OMPL's setup block says it (its setup text; here the problem identity): world, start, goal,
    robot box, margin, time limit, iterations and stages, one 'key = value' per line."""
    try:
        d = json.loads(setup or "{}")
    except ValueError:
        return setup or ""
    if not isinstance(d, dict) or not d:
        return setup or ""
    return "\n".join(f"{k} = {json.dumps(v) if isinstance(v, list) else v}" for k, v in d.items())


def _ompl_logs(conn, out: Path) -> list[Path]:
    """One OMPL text log per experiment (the format of ompl::tools::Benchmark::saveResultsToFile)."""
    files = []
    attrs = [(n, "REAL" if t == "REAL" else "INTEGER") for n, t in RUN_ATTRIBUTES]
    for exp in conn.execute("SELECT id, name, version, hostname, cpuinfo, date, seed, timelimit, totaltime, "
                            "runcount, setup FROM experiments").fetchall():
        eid, name, version, host, cpu, date, seed, tl, total, _, setup = exp
        # OMPL's "runs per planner": the most runs any planner (configuration) has in the experiment
        per_planner = conn.execute("SELECT MAX(n) FROM (SELECT COUNT(*) AS n FROM runs WHERE experimentid = ? "
                                   "GROUP BY plannerid)", (eid,)).fetchone()[0] or 0
        props = conn.execute("SELECT map, margin, robot_size, start, goal FROM quadplan_experiments WHERE "
                             "experimentid = ?", (eid,)).fetchone() or (None,) * 5
        statuses = [d for _, d in conn.execute("SELECT value, description FROM enums WHERE name = 'status' "
                                               "ORDER BY value")]
        # OMPL's reader takes the last word of the Experiment line: a name is one word (quadplan writes them so;
        # an older database's spaces become '_')
        word = re.sub(r"\s+", "_", name)
        lines = [f"{version.replace(' ', ' version ', 1)}", f"Experiment {word}",
                 "5 experiment properties", f"map TEXT = {props[0]}", f"margin REAL = {props[1]}",
                 f"robot_size TEXT = {props[2]}", f"start TEXT = {props[3]}", f"goal TEXT = {props[4]}",
                 f"Running on {host}", f"Starting at {date}", "<<<|", _setup_block(setup, tl), "|>>>", "<<<|",
                 cpu or "", "|>>>", f"{seed} is the random seed", f"{tl} seconds per run", "0 MB per run",
                 f"{per_planner} runs per planner", f"{total} seconds spent to collect the data", "1 enum type",
                 "status|" + "|".join(statuses)]
        planners = conn.execute("SELECT DISTINCT plannerConfigs.id, plannerConfigs.name, plannerConfigs.settings "
                                "FROM runs JOIN plannerConfigs ON runs.plannerid = plannerConfigs.id WHERE "
                                "experimentid = ?", (eid,)).fetchall()
        lines.append(f"{len(planners)} planners")
        for pid, pname, settings in planners:
            lines += [pname, "1 common properties", f"settings = {settings}", f"{len(attrs)} properties for each run"]
            lines += [f"{n.replace('_', ' ')} {t}" for n, t in attrs]
            rows = conn.execute(f"SELECT id, {', '.join(n for n, _ in attrs)} FROM runs WHERE experimentid = ? "
                                "AND plannerid = ? ORDER BY id", (eid, pid)).fetchall()
            lines.append(f"{len(rows)} runs")
            lines += ["; ".join("" if v is None else str(v) for v in r[1:]) + "; " for r in rows]
            # the cost-over-time progress, as Benchmark::saveResultsToFile writes it (properties in name order)
            prog = [conn.execute("SELECT best_cost, time FROM progress WHERE runid = ? ORDER BY time",
                                 (r[0],)).fetchall() for r in rows]
            if any(prog):
                lines += ["2 progress properties for each run", "best cost REAL", "time REAL", f"{len(prog)} runs"]
                lines += ["".join(f"{'' if c is None else c},{t},;" for c, t in pr) for pr in prog]
            lines.append(".")
        path = out / f"{eid:04d}_{safe_name(name)}.log"
        path.write_text("\n".join(lines) + "\n")
        files.append(path)
    return files
