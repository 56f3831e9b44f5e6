"""Writing trajectory results: trajectory.json, samples.csv, corridor.json and traj.json."""

from __future__ import annotations

import json
from pathlib import Path

from .optimise import TrajectoryResult


def write_traj(res: TrajectoryResult, out: Path, rate: float = 100.0) -> list[Path]:
    """The trajectory stage's files under out (samples at `rate` Hz); returns the files written."""
    out.mkdir(parents=True, exist_ok=True)
    files = [out / "corridor.json", out / "traj.json"]
    files[0].write_text(json.dumps(res.corridor.to_dict()) + "\n")
    files[1].write_text(json.dumps(res.summary(), indent=2, default=float) + "\n")
    if res.trajectory is not None:
        res.trajectory.save(out / "trajectory.json")
        res.trajectory.write_samples_csv(out / "samples.csv", rate)
        files += [out / "trajectory.json", out / "samples.csv"]
    return files
