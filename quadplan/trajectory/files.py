"""Writing trajectory results: trajectory.json, samples.csv, corridor.json and traj.json."""

from __future__ import annotations

from pathlib import Path

from ..outputs import final, json_text, staged
from .optimise import TrajectoryResult


def write_traj(res: TrajectoryResult, out: Path, rate: float = 100.0) -> list[Path]:
    """The trajectory stage's files under out (samples at `rate` Hz), all or none; returns the files."""
    with staged(out) as tmp:
        files = [tmp / "corridor.json", tmp / "traj.json"]
        files[0].write_text(json_text(res.corridor.to_dict(), indent=None))
        files[1].write_text(json_text(res.summary()))
        if res.trajectory is not None:
            data = res.trajectory.to_dict()
            if res.qp_instance is not None:  # what `traj --durations trajectory.json` re-solves
                data["instance"] = res.qp_instance.to_dict()
            (tmp / "trajectory.json").write_text(json_text(data, indent=None))
            res.trajectory.write_samples_csv(tmp / "samples.csv", rate)
            files += [tmp / "trajectory.json", tmp / "samples.csv"]
    return final(files, out)
