"""Writing planning results: path.csv, raw_path.csv, plan.json, tree.csv."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import QuadplanError
from ..files_in import read_regular_bytes
from ..outputs import final, json_text, staged
from .result import PlanResult


def write_points_csv(path: Path, points: np.ndarray, header: str = "x,y,z") -> None:
    """Points (n, k) m as CSV with a header line, each value at full precision (%.17g: read back, it is the same
    double, so a path whose corners lie on the margin's surface, as the boxes planner's do, stays free when
    `traj --path` or `fly --path` reads it; 9 digits put them up to 1e-15 m inside)."""
    cols = header.count(",") + 1
    np.savetxt(path, np.asarray(points, float).reshape(-1, cols), delimiter=",", header=header, comments="",
               fmt="%.17g")


def write_plan(result: PlanResult, out: Path, extra: dict | None = None) -> list[Path]:
    """Write a PlanResult under `out`, all files or none (outputs.staged); returns the files written."""
    with staged(out) as tmp:
        files = [tmp / "path.csv", tmp / "raw_path.csv", tmp / "plan.json"]
        write_points_csv(files[0], result.path)
        if result.orientations is not None:
            write_points_csv(files[1], np.hstack([result.raw_path, result.orientations]), "x,y,z,qw,qx,qy,qz")
        else:
            write_points_csv(files[1], result.raw_path)
        summary = {**result.summary(), **(extra or {})}
        files[2].write_text(json_text(summary, default=_json_default))  # strict: an infeasible plan's NaN is null
        if result.tree_vertices is not None:
            v, e = result.tree_vertices, result.tree_edges
            rows = np.hstack([v[e[:, 0]], v[e[:, 1]]]) if len(e) else np.zeros((0, 6))
            write_points_csv(tmp / "tree.csv", rows, "x0,y0,z0,x1,y1,z1")
            files.append(tmp / "tree.csv")
    return final(files, out)


def read_path_csv(path: Path) -> np.ndarray:
    """A path.csv (header x,y,z) -> (n, 3) m."""
    import io

    raw = read_regular_bytes(path, "path CSV (x,y,z)", QuadplanError)
    head = raw.split(b"\n", 1)[0].decode("utf-8-sig", errors="replace")
    columns = [c.strip().lower() for c in head.split(",")]
    if columns[:3] != ["x", "y", "z"]:  # the first row is the header: a file without one would lose its start
        raise QuadplanError(f"{path}:1: the header is {head.strip()[:60]!r}, expected x,y,z (path.csv's own first "
                            "line); add it, with the columns in that order")
    import warnings

    try:
        with warnings.catch_warnings():  # an empty file: numpy's warning, then our one line
            warnings.simplefilter("ignore", UserWarning)
            data = np.loadtxt(io.BytesIO(raw), delimiter=",", skiprows=1, ndmin=2)
    except (OSError, ValueError) as e:
        raise QuadplanError(f"{path}: cannot read a path ({e}); expected a CSV with header x,y,z") from None
    if data.shape[1] < 3 or len(data) < 2 or not np.all(np.isfinite(data[:, :3])):
        raise QuadplanError(f"{path}: expected at least 2 rows of finite x,y,z values")
    return data[:, :3]


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)
