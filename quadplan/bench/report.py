"""`quadplan report`: an HTML (single file, figures embedded) and a Markdown report of a benchmark database.

Per experiment (map x robot): success with Clopper-Pearson 95 % intervals, time and cost distributions (box
plots), median best cost over time with a 95 % order-statistic band, trajectory and flight tables, and the
comparison with a baseline planner (two-sided Mann-Whitney U, Holm-corrected, rank-biserial effect size).
Missing data (crashes, timeouts, no solution) is counted and shown, never dropped silently."""

from __future__ import annotations

import base64
import html
import io
from pathlib import Path

import numpy as np
from scipy import stats

from .._lazy import lazy
from ..errors import ConfigError
from ..outputs import final, staged
from ..status import FlightStatus, RunOutcome, TrajectoryStatus
from .results import baseline_variant
from .results import load as load_results
from .store import check_database, software_rows


def clopper_pearson(k: int, n: int, alpha: float = 0.05) -> tuple[float, float]:
    """Exact binomial confidence interval for k successes in n trials (scipy.stats.binomtest)."""
    if n == 0:
        return (float("nan"), float("nan"))
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=1 - alpha, method="exact")
    return float(ci.low), float(ci.high)


def holm(pvalues: list[float]) -> list[float]:
    """Holm-Bonferroni adjusted p-values, same order as given (statsmodels' multipletests)."""
    if not len(pvalues):
        return []
    from statsmodels.stats.multitest import multipletests

    return multipletests(np.asarray(pvalues, float), method="holm")[1].tolist()


def median_band(values: np.ndarray, alpha: float = 0.05) -> tuple[float, float, float]:
    """Median and a distribution-free confidence interval from order statistics."""
    v = np.sort(values[np.isfinite(values)])
    n = len(v)
    if n == 0:
        return (float("nan"),) * 3
    lo_i = int(stats.binom.ppf(alpha / 2, n, 0.5))
    hi_i = min(n - 1, int(stats.binom.ppf(1 - alpha / 2, n, 0.5)))
    return float(np.median(v)), float(v[max(lo_i - 1, 0)]), float(v[hi_i])


def _png(fig) -> str:
    plt = lazy.pyplot

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode()


def _table(headers, rows) -> tuple[str, str]:
    h = "<table><tr>" + "".join(f"<th>{html.escape(str(c))}</th>" for c in headers) + "</tr>" + "".join(
        "<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>" for r in rows) + "</table>"
    m = "| " + " | ".join(map(str, headers)) + " |\n|" + "---|" * len(headers) + "\n" + "".join(
        "| " + " | ".join(map(str, r)) + " |\n" for r in rows)
    return h, m


def _fmt(v, f=".3g"):
    return "-" if v is None or (isinstance(v, float) and not np.isfinite(v)) else format(v, f)


def software_table(db: str | Path) -> list[list[str]]:
    """One row per sweep started on the database: sweep, start, host, CPU model, Python, package versions."""
    import json
    import sqlite3

    conn = sqlite3.connect(f"file:{Path(db)}?mode=ro", uri=True)
    try:
        rows = software_rows(conn)
    finally:
        conn.close()
    out = []
    for r in rows:
        pk = json.loads(r["packages"] or "{}")
        out.append([r["sweep"], r["started"], r["host"], r["cpu"], r["python"],
                    ", ".join(f"{k} {v}" for k, v in pk.items() if v)])
    return out


def write_report(db: str | Path, out: str | Path, baseline: str | None = None) -> list[Path]:
    """Write report.html and report.md (with its figures as PNG files) under out, all or none. baseline: the
    planner the others are compared with (None: report-rrtstar where the database has it); a baseline the
    database does not have is refused before anything is written."""
    check_database(db, create=False)  # before --out is made: a foreign, corrupt or newer file is refused
    if baseline is not None:
        import sqlite3

        conn = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
        try:
            names = sorted({str(r[0]).removeprefix("geometric_") for r in
                            conn.execute("SELECT name FROM plannerConfigs").fetchall()})
        finally:
            conn.close()
        if baseline not in names:
            raise ConfigError(f"--baseline {baseline!r}: no such planner in {db}; its planners: {', '.join(names)}")
    baseline = "report-rrtstar" if baseline is None else baseline
    with staged(Path(out)) as tmp:
        files = _write_report(db, tmp, baseline)
    return final(files, Path(out))


class _Page:
    """The report as it is written: HTML and Markdown side by side, figures as files and embedded."""

    def __init__(self, out: Path):
        self.out, self.H, self.M, self.figures = out, [], [], 0

    def section(self, title: str, headers, rows, note: str = "") -> None:
        h, m = _table(headers, rows)
        self.H.append(f"<h3>{html.escape(title)}</h3>" + (f"<p>{html.escape(note)}</p>" if note else "") + h)
        self.M.append(f"### {title}\n\n" + (f"{note}\n\n" if note else "") + m)

    def figure(self, fig, caption: str) -> None:
        self.figures += 1
        data = _png(fig)
        name = f"figure{self.figures}.png"
        (self.out / name).write_bytes(base64.b64decode(data))
        self.H.append(f"<figure><img src='data:image/png;base64,{data}'/><figcaption>{html.escape(caption)}"
                      "</figcaption></figure>")
        self.M.append(f"![{caption}]({name})\n")


def _write_report(db: str | Path, out: Path, baseline: str) -> list[Path]:
    res = load_results(db)
    runs = res.runs
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    page = _Page(out)
    page.H += ["<html><head><meta charset='utf-8'><title>quadplan benchmark report</title><style>body{font-family:"
               "sans-serif;max-width:1100px;margin:auto}table{border-collapse:collapse;margin:8px 0}td,th{border:"
               "1px solid #ccc;padding:3px 8px;font-size:13px}th{background:#eee}img{max-width:100%;height:auto}"
               "</style></head><body>",
               f"<h1>quadplan benchmark report</h1><p>{html.escape(str(db))}: {len(runs)} runs, "
               f"{runs['experiment'].nunique()} experiments, planners: "
               f"{html.escape(', '.join(sorted(runs['planner'].unique())))}. A row is one configuration: runs "
               "share it only when every setting is equal.</p>"]
    page.M.append(f"# quadplan benchmark report\n\n{db}: {len(runs)} runs, {runs['experiment'].nunique()} "
                  "experiments. A row is one configuration: runs share it only when every setting is equal.\n")
    soft = software_table(db)
    if soft:
        h, m = _table(["sweep", "started", "host", "CPU", "Python", "packages"], soft)
        page.H.append("<h2>Software</h2><p>What each sweep ran on (compare databases only where these agree).</p>"
                      + h)
        page.M.append("\n## Software\n\nWhat each sweep ran on (compare databases only where these agree).\n\n"
                      + m)
    for exp_id, er in runs.groupby("experiment", sort=True):
        page.H.append(f"<h2>{html.escape(exp_id)}</h2>")
        page.M.append(f"\n## {exp_id}\n")
        _planning(page, exp_id, er, res.progress)
        _baseline(page, er, baseline)
        _trajectories(page, res.trajectories[res.trajectories["experiment"] == exp_id])
        _flights(page, res.flights[res.flights["experiment"] == exp_id])
    page.H.append("</body></html>")
    (out / "report.html").write_text("\n".join(page.H))
    (out / "report.md").write_text("\n".join(page.M))
    return [out / "report.html", out / "report.md"]


def _planning(page: _Page, name: str, er, progress) -> None:
    """The planning table, the time and cost box plots and the cost-over-time figure of one experiment."""
    plt = lazy.pyplot  # no matplotlib.use(): a caller's backend (a notebook's) stays as it is

    configs = sorted(er["configuration"].unique())
    rows = []
    for p in configs:
        r = er[er["configuration"] == p]
        n, k = len(r), int(r["solved"].fillna(0).sum())
        lo, hi = clopper_pearson(k, n)
        t = r["time_s"].to_numpy(float)
        c = r.loc[r["solved"] == 1, "best_cost"].to_numpy(float)
        crashed = int((r["outcome"] == RunOutcome.CRASH).sum())
        hung = int((r["outcome"] == RunOutcome.TIMEOUT).sum())
        rows.append([p, n, f"{k}/{n} ({100 * k / n:.0f} %)", f"[{100 * lo:.0f}, {100 * hi:.0f}] %",
                     _fmt(np.nanmedian(t)) if n else "-", _fmt(np.median(c)) if len(c) else "-",
                     _fmt(np.percentile(c, 25)) + " - " + _fmt(np.percentile(c, 75)) if len(c) else "-",
                     n - len(c), crashed, hung])
    page.section("Planning", ["configuration", "runs", "solved", "95 % CI", "median time (s)",
                              "median best cost (m)", "cost IQR", "no cost (missing)", "crashed", "hung"], rows)
    fig, axes = plt.subplots(1, 2, figsize=(10.8, 4.5))  # 1,080 px at 100 dpi: fits the 1,100 px page
    for ax, col, label in ((axes[0], "time_s", "time (s)"), (axes[1], "best_cost", "best cost (m)")):
        data = [er.loc[(er["configuration"] == p) & ((er["solved"] == 1) | (col == "time_s")), col].dropna()
                .to_numpy(float) for p in configs]
        ax.boxplot([d if len(d) else [np.nan] for d in data],
                   tick_labels=[f"{p} ({len(d)})" for p, d in zip(configs, data, strict=True)])
        ax.set_ylabel(label)
        ax.tick_params(axis="x", rotation=45, labelsize=8)
        for lbl in ax.get_xticklabels():
            lbl.set_horizontalalignment("right")
        ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    page.figure(fig, f"{name}: time and best-cost distributions (box plots; in brackets: runs with a value)")
    pr = progress[progress["run_id"].isin(er["run_id"])]
    if len(pr):
        _progress_figure(page, name, er, pr, configs)


def _progress_figure(page: _Page, name: str, er, pr, configs) -> None:
    plt = lazy.pyplot

    fig, ax = plt.subplots(figsize=(8, 4))
    grid = np.linspace(0, float(er["time_s"].max()), 100)
    colors = plt.get_cmap("tab20")(np.linspace(0, 1, max(len(configs), 2)))[: len(configs)]
    for p, color in zip(configs, colors, strict=True):
        curves = []
        for rid in er.loc[er["configuration"] == p, "run_id"]:
            g = pr[pr["run_id"] == rid].sort_values("time_s")
            if len(g) == 0:
                curves.append(np.full(len(grid), np.nan))
                continue
            idx = np.searchsorted(g["time_s"].to_numpy(), grid, side="right") - 1
            curves.append(np.where(idx >= 0, g["best_cost"].to_numpy()[np.maximum(idx, 0)], np.nan))
        bands = np.array([median_band(np.array(curves)[:, j]) for j in range(len(grid))])
        if np.all(np.isnan(bands[:, 0])):
            continue  # no cost history (not an anytime planner)
        ax.plot(grid, bands[:, 0], label=p, color=color)
        ax.fill_between(grid, bands[:, 1], bands[:, 2], color=color, alpha=0.15)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("best cost (m)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    page.figure(fig, f"{name}: median best cost over time with 95 % order-statistic bands (runs without a "
                     "solution yet are missing at that time)")


def _baseline(page: _Page, er, baseline: str) -> None:
    """Each configuration against the baseline planner with the same other settings (Mann-Whitney U, Holm)."""
    if baseline not in set(er["planner"]):
        return
    rows, pvals = [], []
    for p in sorted(er["configuration"].unique()):
        other = er[er["configuration"] == p]
        if other["planner"].iloc[0] == baseline:
            continue
        base = er[er["variant"] == baseline_variant(other["variant"].iloc[0], baseline)]
        if not len(base):
            continue  # no baseline run with this configuration's other settings: nothing like to compare
        for col in ("time_s", "best_cost"):
            a = other.loc[other["solved"] == 1, col].dropna().to_numpy(float)
            b = base.loc[base["solved"] == 1, col].dropna().to_numpy(float)
            if len(a) and len(b):
                u, pv = stats.mannwhitneyu(a, b, alternative="two-sided")
                rb = 2 * u / (len(a) * len(b)) - 1  # rank-biserial: -1 all lower, +1 all higher
            else:
                pv, rb = float("nan"), float("nan")
            rows.append([p, col, len(a), len(b), _fmt(np.median(a)) if len(a) else "-",
                         _fmt(np.median(b)) if len(b) else "-", rb, pv])
            pvals.append(pv)
    finite = [i for i, v in enumerate(pvals) if np.isfinite(v)]
    adj = [float("nan")] * len(pvals)
    for i, v in zip(finite, holm([pvals[i] for i in finite]), strict=True):
        adj[i] = v
    table = [[*r[:6], _fmt(r[6], "+.2f"), _fmt(r[7]), _fmt(adj[i])] for i, r in enumerate(rows)]
    page.section(f"Compared with {baseline}", ["configuration", "metric", "n", f"n {baseline}", "median",
                                              f"median {baseline}", "rank-biserial r (negative: lower than "
                                              "baseline)", "p", "p (Holm)"], table,
                 "each configuration against the baseline's runs with the same other settings")


def _trajectories(page: _Page, t) -> None:
    """One row per trajectory configuration (every setting equal): certified counts, durations, gaps, costs."""
    if not len(t):
        return
    rows = []
    for label, g in t.groupby("configuration", sort=True):
        # certified optimal only (schema 6); an older row counts by its status "optimal"
        cert = g["certified"] if "certified" in g else None
        ok = (cert.fillna(g["status"].astype(str).eq(TrajectoryStatus.OPTIMAL)).astype(bool) if cert is not None
              else g["status"].astype(str).eq(TrajectoryStatus.OPTIMAL))
        made = g["duration_s"].notna()
        gap = g["duration_gap"] if "duration_gap" in g else g["duration_s"] * np.nan
        rows.append([label, len(g), int(ok.sum()), int((made & ~ok).sum()),
                     _fmt(g["rel_gap"].max() if "rel_gap" in g else float("nan")),
                     _fmt(g["duration_s"].median()), _fmt(gap.median()), _fmt(g["resolves"].median()),
                     _fmt(1e3 * g["solve_time_s"].median()), _fmt(1e3 * g["model_time_s"].median()),
                     _fmt(g["cost"].median()), _fmt(g["max_violation_mm"].max()),
                     int(g["collides"].fillna(0).sum())])
    page.section("Trajectories", ["configuration", "runs", "certified optimal", "uncertified (not ranked)",
                                  "max relative gap", "median duration (s)",
                                  "median duration / certified lower bound", "median QP solves",
                                  "median solver (ms)", "median modelling (ms)",
                                  "median cost (m^2/s^(2r-1), r: minimise)", "max violation (mm)", "collisions"],
                 rows, "a configuration names the settings in which this database's trajectories differ")


def _flights(page: _Page, f) -> None:
    """One row per flight configuration (its trajectory's settings and every flight setting equal)."""
    if not len(f):
        return
    rows = []
    for label, g in f.groupby("configuration", sort=True):
        rows.append([label, len(g), _fmt(100 * g["rmse_m"].median()), _fmt(100 * g["rmse_m"].max()),
                     _fmt(100 * g["max_error_m"].max()), int(g["collided"].sum()),
                     int((g["status"] != FlightStatus.GOAL_REACHED).sum())])
    page.section("Flights", ["configuration", "flights", "median RMSE (cm)", "worst RMSE (cm)",
                             "worst max error (cm)", "collisions", "goal not reached"], rows)
